"""Benchmark of planning and supervision: Dijkstra trees, A* paths, supervisor ticks.

Measures (medians of several runs; designing and synthesizing the default
palette, instantiating and building graphs are set-up, timed once and
reported but not targets):

* the single-goal tree (Dijkstra) on the lab library (bundled ``lab.yaml``,
  default palette at the test scale 0.15 m, one grid of d = 0.5 m) to
  (2, 2) m at rest (target: at most 5 ms), and on the lab library of the
  default configuration: the palette at the rungs of the default scale ladder
  (:func:`ballbotnav.bench.library.default_ladder`), three grids, on the
  graph form the pipeline builds (``graph.form``, every edge explicit by
  default) and, for comparison, on the other form;
* one supervisor tick (:meth:`Supervisor.step`), replaying the measured
  states of a simulated point-point run from (0.5, 3) m — the longest of the
  paper's four — through a fresh supervisor (target: median at most 0.2 ms);
* A* on a large library: a 30 m × 30 m warehouse (the layout of
  ``benchmarks/warehouse.py``: shelf racks, aisles of at least 1.5 m) from
  (1.5, 1.5) to the opposite corner, both at rest, with the abstraction
  heuristic (target: at most 50 ms) and, for comparison, the Euclidean one;
  and Dijkstra on the same library.

Run::

    ballbotnav bench --suite planning  (or: python -m ballbotnav.bench.planning) [--repeat 5] [--json]
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import numpy as np

from ballbotnav.bench.library import DEFAULT_FORM, default_graph, default_ladder
from ballbotnav.bench.timing import median_time
from ballbotnav.bench.warehouse import warehouse_map
from ballbotnav.control.settings import BalancingConfig
from ballbotnav.drivers.sim import SimDriver
from ballbotnav.graph.build import build_graph
from ballbotnav.library.instantiation import instantiate
from ballbotnav.library.settings import InstantiateConfig
from ballbotnav.maps.ros_map import load_map
from ballbotnav.model.params import BallbotParams
from ballbotnav.planning.planner import Planner
from ballbotnav.policies.policy import PolicySet
from ballbotnav.policies.settings import PolicyConfig
from ballbotnav.policies.synthesis import synthesize_policies
from ballbotnav.primitives.design import design_palette
from ballbotnav.primitives.palette import PaletteConfig
from ballbotnav.resources import bundled_path
from ballbotnav.runtime.execution import execute
from ballbotnav.runtime.supervisor import Supervisor

TREE_TARGET_MS = 5.0
TICK_TARGET_MS = 0.2
ASTAR_TARGET_MS = 50.0

SCALE_M = 0.15
"""Trim-domain radius of the benchmark libraries (m): verified, and fits the lab's starts."""

LAB_MAP = ("maps", "lab.yaml")
"""The bundled lab map (resolved when a suite runs, see :func:`ballbotnav.resources.bundled_path`)."""
LAB_GOAL = (2.0, 2.0)
LAB_START = (0.5, 3.0)

WAREHOUSE_M = 30.0
"""Side of the warehouse hall (m)."""


def _policies() -> tuple[PolicySet, float]:
    params = BallbotParams()
    balancing = BalancingConfig()
    start = time.perf_counter()
    primitives = design_palette(PaletteConfig(), params, workers=1)
    policies = synthesize_policies(primitives, PolicyConfig(), params, balancing).rescaled(SCALE_M)
    return policies, time.perf_counter() - start


def _tick_times_ms(planner: Planner, repeat: int) -> list[float]:
    tree = planner.tree(LAB_GOAL)
    initial = np.array([*LAB_START, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    with SimDriver(initial_state=initial) as driver:
        run = execute(driver, Supervisor(planner.library, tree, lookup=planner.lookup))
    ticks: list[float] = []
    for _ in range(repeat):
        supervisor = Supervisor(planner.library, tree, lookup=planner.lookup)
        for t, state in zip(run.t.tolist(), run.state[:, :4]):
            begin = time.perf_counter()
            supervisor.step(t, state)
            ticks.append(1e3 * (time.perf_counter() - begin))
    return ticks


def run(repeat: int = 5) -> dict[str, object]:
    """Run every measurement and return the figures."""
    policies, setup_s = _policies()
    lab = load_map(bundled_path(*LAB_MAP))
    config = InstantiateConfig(max_iterations=1)
    build_s, library = median_time(lambda: instantiate(policies, lab, config), 1)
    graph_s, graph = median_time(lambda: build_graph(library), 1)
    planner = Planner(library, graph, occupancy=lab)
    planner.tree(LAB_GOAL)  # warm the cached reversed graph
    tree_s, _ = median_time(lambda: planner.tree(LAB_GOAL), max(repeat, 5))
    planner.path(LAB_START, LAB_GOAL)
    lab_astar_s, lab_path = median_time(lambda: planner.path(LAB_START, LAB_GOAL), max(repeat, 5))
    ticks = _tick_times_ms(planner, max(1, repeat // 2))
    scaled = instantiate(default_ladder(policies), lab, InstantiateConfig())
    scaled_graph = default_graph(scaled)  # the pipeline's default form
    scaled_planner = Planner(scaled, scaled_graph, occupancy=lab)
    scaled_planner.tree(LAB_GOAL)
    scaled_tree_s, _ = median_time(lambda: scaled_planner.tree(LAB_GOAL), max(repeat, 5))
    other = "junction" if DEFAULT_FORM == "explicit" else "explicit"
    other_planner = Planner(scaled, default_graph(scaled, other), occupancy=lab)
    other_planner.tree(LAB_GOAL)
    other_tree_s, _ = median_time(lambda: other_planner.tree(LAB_GOAL), max(repeat, 5))

    hall = warehouse_map()
    big_build_s, big = median_time(lambda: instantiate(policies, hall, config), 1)
    big_graph_s, big_graph = median_time(lambda: build_graph(big), 1)
    big_planner = Planner(big, big_graph, occupancy=hall)
    start, goal = (1.5, 1.5), (WAREHOUSE_M - 1.5, WAREHOUSE_M - 1.5)
    prepare_s, _ = median_time(
        lambda: (big_planner.lookup, big_planner.abstraction, big_planner.reversed_graph, big_planner.row_group_tree), 1
    )
    big_planner.path(start, goal)
    astar_s, path = median_time(lambda: big_planner.path(start, goal), repeat)
    euclid_s, euclid_path = median_time(lambda: big_planner.path(start, goal, "euclidean"), 1)
    big_tree_s, big_tree = median_time(lambda: big_planner.tree(goal), max(1, repeat // 2))
    tree_cost = float(np.min(big_tree.cost_to_go[big_planner.start_nodes(start)]))
    return {
        "policies": len(policies),
        "scale_m": SCALE_M,
        "setup_palette_s": setup_s,
        "lab_instances": len(library),
        "lab_edges": graph.edges,
        "lab_instantiate_s": build_s,
        "lab_graph_s": graph_s,
        "lab_tree_ms": 1e3 * tree_s,
        "lab_tree_target_ms": TREE_TARGET_MS,
        "lab_tree_within_target": 1e3 * tree_s <= TREE_TARGET_MS,
        "lab_multi_scale_instances": len(scaled),
        "lab_multi_scale_edges": scaled_planner.search_graph.edges,
        "lab_multi_scale_graph_form": DEFAULT_FORM,
        "lab_multi_scale_tree_ms": 1e3 * scaled_tree_s,
        "lab_multi_scale_tree_within_target": 1e3 * scaled_tree_s <= TREE_TARGET_MS,
        f"lab_multi_scale_{other}_tree_ms": 1e3 * other_tree_s,
        "lab_astar_ms": 1e3 * lab_astar_s,
        "lab_astar_expanded": lab_path.expanded,
        "tick_median_ms": statistics.median(ticks),
        "tick_p95_ms": float(np.percentile(ticks, 95)),
        "tick_max_ms": max(ticks),
        "tick_count": len(ticks),
        "tick_target_ms": TICK_TARGET_MS,
        "tick_within_target": statistics.median(ticks) <= TICK_TARGET_MS,
        "warehouse_m": WAREHOUSE_M,
        "warehouse_instances": len(big),
        "warehouse_edges": big_graph.edges,
        "warehouse_instantiate_s": big_build_s,
        "warehouse_graph_s": big_graph_s,
        "warehouse_planner_prepare_s": prepare_s,
        "warehouse_astar_ms": 1e3 * astar_s,
        "warehouse_astar_expanded": path.expanded,
        "warehouse_astar_target_ms": ASTAR_TARGET_MS,
        "warehouse_astar_within_target": 1e3 * astar_s <= ASTAR_TARGET_MS,
        "warehouse_astar_euclidean_ms": 1e3 * euclid_s,
        "warehouse_astar_euclidean_expanded": euclid_path.expanded,
        "warehouse_tree_ms": 1e3 * big_tree_s,
        "warehouse_path_cost_s": path.cost,
        "warehouse_tree_cost_s": tree_cost,
        "warehouse_costs_equal": bool(abs(path.cost - tree_cost) <= 1e-9 * max(1.0, tree_cost)),
    }


def main(argv: list[str] | None = None) -> None:
    """Command-line entry point."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5, help="runs per measurement (median reported)")
    parser.add_argument("--json", action="store_true", help="print machine-readable JSON")
    args = parser.parse_args(argv)
    figures = run(args.repeat)
    if args.json:
        print(json.dumps(figures, indent=2))
        return
    width = max(len(k) for k in figures)
    for key, value in figures.items():
        shown = f"{value:.4g}" if isinstance(value, float) else str(value)
        print(f"{key:<{width}}  {shown}")


if __name__ == "__main__":
    main()
