"""Benchmark of reach: on every bundled map, how much of the free space the tree serves, and real runs from it.

For each bundled map and its documented goal (:data:`GOALS`), two libraries
of the default palette are compared:

* ``single_scale``: the palette at the verified scale 0.15 m with the default
  verification's switch region (the full default verification passes with it:
  see CHANGELOG), one grid of d = 0.5 m (as the tests do) — the library before
  multi-scale domains;
* ``ladder``: the palette verified by the default verification (its scale
  ladder included; this takes minutes and is timed as ``verify_s``) and tiled
  at every rung that verified, with the default instantiation (grid
  refinement included).

For both the graph is built and the tree planned (goal sets). Reported:

* reach (:func:`ballbotnav.planning.reach.estimate_reach`, 3000 seeded free
  rest states): in a reaching start domain, enterable at once, with approach
  moves;
* point-point runs of the simulated robot from 20 seeded random free starts
  (free in the map inflated by the footprint plus 0.05 m), with the switch gate
  and approach moves: how many reach the goal, the largest lean and the largest
  lean-reference step at a graceful handover.

Run::

    ballbotnav bench --suite reach [--repeat 1] [--json]
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from ballbotnav.bench.palettes import SCALE_M, single_scale, synthesized_palette
from ballbotnav.control.settings import BalancingConfig
from ballbotnav.drivers.sim import SimDriver
from ballbotnav.graph.build import build_graph
from ballbotnav.library.coverage import sample_region
from ballbotnav.library.instantiation import instantiate
from ballbotnav.library.scales import ScaledPalette
from ballbotnav.library.settings import InstantiateConfig
from ballbotnav.maps.ros_map import load_map
from ballbotnav.model.params import BallbotParams
from ballbotnav.planning.approach import Approach
from ballbotnav.planning.planner import Planner
from ballbotnav.planning.reach import estimate_reach
from ballbotnav.planning.settings import ReachConfig
from ballbotnav.policies.settings import VerificationConfig
from ballbotnav.policies.verification import verify_policies
from ballbotnav.resources import bundled_path
from ballbotnav.runtime.execution import execute
from ballbotnav.runtime.supervisor import Supervisor

GOALS: dict[str, tuple[float, float]] = {
    "lab": (2.0, 2.0),
    "lab_loop": (1.0, 1.0),
    "cluttered": (3.0, 3.0),
    "office": (5.0, 2.0),
}
"""The goal of each bundled map (m, at rest): the lab's is the paper's; the others keep >= 0.45 m clearance."""
STARTS = 20
START_MARGIN_M = 0.05
REACH_SAMPLES = 3000
SEED = 0


def run(
    repeat: int = 1, maps: tuple[str, ...] = tuple(GOALS), starts: int = STARTS, ladder: bool = True
) -> dict[str, Any]:
    """Reach and point-point figures per bundled map (``repeat`` is accepted for the bench interface)."""
    del repeat  # figures, not timings
    params = BallbotParams()
    balancing = BalancingConfig()
    synthesized = synthesized_palette(params)
    single = single_scale(synthesized)
    figures: dict[str, Any] = {"scale_m": SCALE_M, "maps": {}}
    for name in maps:
        figures["maps"][name] = {
            "single_scale": _map_figures(name, single, params, starts, InstantiateConfig(max_iterations=1))
        }
    if ladder:
        started = time.perf_counter()
        verified = verify_policies(synthesized, VerificationConfig(), params, balancing)
        figures["verify_s"] = time.perf_counter() - started
        rungs = [t.scale_m for t in verified.ladder if t.passed]
        palette = ScaledPalette.build(verified.policies, [*rungs, verified.scale_m])
        figures["rungs_m"] = list(palette.scales_m)
        for name in maps:
            figures["maps"][name]["ladder"] = _map_figures(name, palette, params, starts, InstantiateConfig())
    return figures


def _map_figures(
    name: str, policies: Any, params: BallbotParams, starts: int, config: InstantiateConfig
) -> dict[str, Any]:
    occupancy = load_map(bundled_path("maps", f"{name}.yaml"))
    started = time.perf_counter()
    library = instantiate(policies, occupancy, config)
    instantiate_s = time.perf_counter() - started
    planner = Planner(library, build_graph(library), occupancy=occupancy)
    tree = planner.tree(GOALS[name])
    inflated = occupancy.inflated(params.footprint_radius_m)
    approach = Approach(library, inflated)
    reach = estimate_reach(library, tree, inflated, ReachConfig(samples=REACH_SAMPLES, seed=SEED), approach=approach)
    clear = occupancy.inflated(params.footprint_radius_m + START_MARGIN_M)
    points = sample_region(clear, (0.0, 0.0), starts, np.random.default_rng([SEED, len(name)]))
    reached, peak_lean, step = 0, 0.0, 0.0
    for start in points:
        supervisor = Supervisor(library, tree, lookup=planner.lookup, approach=approach)
        with SimDriver(initial_state=np.array([*start[:2], 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])) as driver:
            result = execute(driver, supervisor)
        reached += result.outcome == "reached_goal"
        peak_lean = max(peak_lean, float(np.max(np.hypot(result.state[:, 4], result.state[:, 5]))))
        jumps = result.jumps_at("handover")
        step = max(step, float(np.max(jumps, initial=0.0)))
    return {
        "goal": list(GOALS[name]),
        "instances": len(library),
        "instantiate_s": instantiate_s,
        "goal_nodes": int(tree.goal_nodes.size),
        "reaching_nodes": int(tree.reachable.sum()),
        "reach": reach.as_dict(),
        "starts": int(starts),
        "reached": int(reached),
        "peak_lean_deg": math.degrees(peak_lean),
        "max_handover_step_deg": math.degrees(step),
    }
