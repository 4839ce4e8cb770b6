"""Benchmark ``sim2sim``: the demo's experiments and a push campaign on the sim and mujoco drivers.

The default palette designed and synthesized in-process at one scale
(:func:`~ballbotnav.bench.palettes.single_scale`, as ``--suite arrival``),
tiled on the bundled lab and lab_loop maps (one grid, d = 0.5 m), then
:func:`ballbotnav.experiments.sim2sim.run_sim2sim` with the default configuration:
the four point-point starts to (2, 2) m, the 40 N drag, the five surveillance
loops, and :data:`PUSHES` seeded pushes up to 40 N on each driver. The
figures of the demo's own verified ladder come from ``ballbotnav sim2sim`` on
the demo's artifacts (README).

Run::

    ballbotnav bench --suite sim2sim [--json]
"""

from __future__ import annotations

import importlib.util
from typing import Any

from ballbotnav.bench.palettes import SCALE_M, single_scale, synthesized_palette
from ballbotnav.experiments import sim2sim
from ballbotnav.graph.build import build_graph
from ballbotnav.library.instantiation import instantiate
from ballbotnav.library.settings import InstantiateConfig
from ballbotnav.maps.ros_map import load_map
from ballbotnav.model.params import BallbotParams
from ballbotnav.planning.planner import Planner
from ballbotnav.resources import bundled_path
from ballbotnav.stages.settings import Config

PUSHES = 50
"""Pushed runs of the campaign on each driver (the issue's 50 seeded pushes)."""

SEED = 0
"""Seed of the pushes."""

LEAN_TARGET_DEG = 5.0
"""Issue #19: peak lean of the point-point runs on MuJoCo."""

DRAG_LEAN_TARGET_DEG = 8.0
"""Issue #19: peak lean of the dragged run on MuJoCo."""


def _planner(policies: Any, map_name: str) -> Planner:
    occupancy = load_map(bundled_path("maps", map_name))
    library = instantiate(policies, occupancy, InstantiateConfig(max_iterations=1))
    return Planner(library, build_graph(library), occupancy=occupancy)


def run(repeat: int = 1, pushes: int = PUSHES) -> dict[str, Any]:
    """Per-experiment rows, the campaigns of both drivers and the issue's checks (``repeat`` is ignored).

    Without the ``mujoco`` package the suite reports that it was skipped.
    """
    del repeat  # figures, not timings
    if importlib.util.find_spec("mujoco") is None:
        return {"skipped": "the mujoco package is not installed (pip install -e '.[mujoco]')"}
    config = Config()
    policies = single_scale(synthesized_palette(BallbotParams()))
    lab = _planner(policies, config.demo.map)
    loop = _planner(policies, config.demo.surveillance_map)
    tree = lab.tree(config.demo.goal)
    report = sim2sim.run_sim2sim(config, lab.library, tree, lab.occupancy, loop, pushes=pushes, seed=SEED)
    rows = []
    for experiment in report.experiments:
        sim, mj = experiment.runs["sim"], experiment.runs["mujoco"]
        rows.append({
            "experiment": experiment.name, "sim": sim.outcome, "mujoco": mj.outcome,
            "arrival_sim_s": sim.arrival_s, "arrival_mujoco_s": mj.arrival_s,
            "peak_lean_sim_deg": sim.peak_lean_deg, "peak_lean_mujoco_deg": mj.peak_lean_deg,
            "rms_deviation_mm": 1e3 * experiment.rms_deviation_m, "max_deviation_mm": 1e3 * experiment.max_deviation_m,
            "max_slip_mm_s": 1e3 * (mj.max_slip_m_s or 0.0), "slip_mm": 1e3 * (mj.slip_distance_m or 0.0),
            "travel_m": mj.travel_m, "max_friction_use": mj.max_friction_use,
            "max_yaw_deg": mj.max_yaw_deg,
        })
    campaigns = []
    for name, campaign in report.campaigns.items():
        overall = campaign.overall
        campaigns.append({"driver": name, "runs": overall.runs, "reached_goal": overall.successes,
                          "success_rate": overall.success_rate, "falls": overall.falls,
                          "peak_lean_deg": max((r.peak_lean_deg for r in campaign.rows), default=0.0)})
    mujoco_ok = all(
        e.runs["mujoco"].reached_goal
        and e.runs["mujoco"].peak_lean_deg <= (DRAG_LEAN_TARGET_DEG if e.name == "drag" else LEAN_TARGET_DEG)
        for e in report.experiments if e.name.startswith("point_point") or e.name == "drag"
    )
    return {
        "scale_m": SCALE_M,
        "experiments": rows,
        "campaigns": campaigns,
        "mujoco_point_point_and_drag_within_targets": "pass" if mujoco_ok else "FAIL",
        "all_reached_on_both": "pass" if report.success else "FAIL",
    }
