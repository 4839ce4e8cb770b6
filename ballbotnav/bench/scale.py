"""Benchmark of large maps (issue #22): Nav2's planner-benchmark protocol on random-obstacle halls.

For each obstacle density, one child process (so that its peak resident size
is its own, read with :func:`resource.getrusage`):

1. draws the map (:func:`~ballbotnav.bench.random_map.random_obstacle_map`,
   ``size_m`` × ``size_m`` m, ``resolution`` m cells, seeded);
2. builds the library and its graph (``instantiate`` + ``graph``), timed, and
   reads its own peak resident size right after (``build_peak_rss_gb``);
3. draws ``pairs`` seeded start/goal pairs at rest (:func:`draw_pairs`): points
   of the ``d`` grid (the rest lattice, 0.5 m) free in the map inflated by the
   footprint, at least ``min_separation_m`` apart;
4. asks the grid-planner baseline
   (:class:`~ballbotnav.maps.grid_reach.GridComponents`: 8-connected
   free cells of the inflated map) which pairs are connectable, and A*
   (:meth:`~ballbotnav.planning.planner.Planner.path`) for a path of every
   pair, timed one by one. A start or goal too near an obstacle for any
   verified domain is served as a run serves it: the path begins with an
   approach move or ends with a final one (``plan.approach_leg_m``); how many
   did is reported;
5. computes one single-goal Dijkstra tree (the goal of the first pair found), twice.

The planner's goal-independent set-up (start and goal indexes, the A*
abstraction, the reversed graph or state graph) is timed once before the
queries (``planner_setup_s``), as a long-running planner pays it once.

Reported per density: instances, edges, build time, build and process peak
RSS, pairs connectable by the grid planner, found by A* (and of those the
grid planner connects), the same for a grid planner that also keeps the
smallest verified outer domain clear (the room an instance needs at a point:
``grid_connectable_with_domain``), why the others failed, A* median / p95 / max time
(of found pairs), path duration median, A* expansions, each pair's path cost
(``path_costs``, None where not found), and the tree times, with the
targets of issue #22. The machine's load average is reported too: the cores
are shared.

Run::

    python -m ballbotnav.bench.scale [--size 100] [--densities 0.1 0.2] [--verified verified.h5]

It prints its figures as JSON.

``ballbotnav bench --suite scale`` runs it with the defaults below (a
30 m × 30 m hall, the synthesized default palette at its default scale
ladder); the acceptance sizes (100 m) need ``--size 100`` and a few GB.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import multiprocessing
import os
import resource
import statistics
import time
from typing import Any

import numpy as np

from ballbotnav.maps.occupancy import OccupancyMap

TARGET_BUILD_S = 120.0
"""Issue #22: instantiate + graph of a 100 m × 100 m map, whole process (s)."""
TARGET_PEAK_GB = 8.0
"""Issue #22: peak resident size of that process (GB)."""
TARGET_ASTAR_MEDIAN_S = 0.1
TARGET_ASTAR_P95_S = 0.5
TARGET_TREE_S = 10.0

DEFAULT_SIZE_M = 30.0
"""Hall side of ``bench --suite scale`` (m); the acceptance figures need 100."""

REST_GRID_M = 0.5
"""Spacing of the rest lattice the pairs are drawn on (m): the palette's distance parameter d."""


@dataclasses.dataclass(frozen=True)
class ScaleCase:
    """One benchmark map and how its library is built.

    Attributes
    ----------
    size_m, resolution, density, seed
        The map (:func:`~ballbotnav.bench.random_map.random_obstacle_map`).
    pairs, min_separation_m, pair_seed
        The query protocol (:func:`draw_pairs`).
    verified
        A ``verified.h5`` to tile (its ladder, as ``instantiate`` does); None:
        the synthesized default palette at the default ladder.
    max_iterations
        ``instantiate.max_iterations`` (None: the default).
    refine_within_m
        ``instantiate.refine_within_m`` (None: the config's).
    representation
        ``"junction"`` (:func:`~ballbotnav.graph.junction.build_junction_graph`)
        or ``"explicit"`` (:func:`~ballbotnav.graph.build.build_graph`).
    """

    size_m: float = DEFAULT_SIZE_M
    resolution: float = 0.05
    density: float = 0.1
    seed: int = 0
    pairs: int = 100
    min_separation_m: float = 3.0
    pair_seed: int = 1
    verified: str | None = None
    max_iterations: int | None = None
    representation: str = "junction"
    refine_within_m: float | None = None


def draw_pairs(
    inflated: OccupancyMap, count: int, min_separation_m: float, seed: int, spacing_m: float = REST_GRID_M
) -> tuple[np.ndarray, np.ndarray]:
    """``count`` seeded (start, goal) pairs (count, 2) m of free rest-lattice points at least ``min_separation_m`` apart.

    The candidates are the points of the ``spacing_m`` grid whose cell is
    free in ``inflated``; pairs are drawn uniformly with replacement and
    those too close rejected, in seeded batches.

    Raises
    ------
    ValueError
        If the map has fewer than two free lattice points or no pair far enough apart is found.
    """
    x0, x1, y0, y1 = inflated.extent
    ix = np.arange(np.ceil(x0 / spacing_m), np.floor(x1 / spacing_m) + 1)
    iy = np.arange(np.ceil(y0 / spacing_m), np.floor(y1 / spacing_m) + 1)
    gx, gy = np.meshgrid(ix * spacing_m, iy * spacing_m)
    points = np.stack([gx.ravel(), gy.ravel()], axis=1)
    points = points[inflated.is_free(points)]
    if points.shape[0] < 2:
        raise ValueError("the map has fewer than two free rest-lattice points")
    rng = np.random.default_rng(seed)
    starts, goals = [], []
    found = 0
    for _ in range(1000):
        a = rng.integers(0, points.shape[0], size=4 * count)
        b = rng.integers(0, points.shape[0], size=4 * count)
        far = np.hypot(*(points[a] - points[b]).T) >= min_separation_m
        starts.append(points[a[far]])
        goals.append(points[b[far]])
        found += int(np.count_nonzero(far))
        if found >= count:
            break
    else:
        raise ValueError(f"no {count} pairs at least {min_separation_m:g} m apart on the map")
    return np.concatenate(starts)[:count], np.concatenate(goals)[:count]


def _palette(case: ScaleCase) -> Any:
    """The palette to tile: the verified artifact's ladder, or the synthesized default ladder."""
    if case.verified is None:
        from ballbotnav.bench.library import default_ladder, default_policies

        return default_ladder(default_policies(0.15)), None
    from ballbotnav.artifacts.policies_io import load_verified
    from ballbotnav.stages import library as library_stage
    from ballbotnav.stages.settings import sections_from_yaml

    policies, ladder, source = load_verified(case.verified)
    design = sections_from_yaml(source.provenance.config_yaml, source=f"{case.verified} (recorded config)")
    return library_stage.palette_to_tile(design, policies, ladder), design


def _peak_rss_gb(who: int = resource.RUSAGE_SELF) -> float:
    return resource.getrusage(who).ru_maxrss * 1024 / 1e9  # ru_maxrss is in KiB on Linux


def _quantile(values: list[float], q: float) -> float | None:
    return float(np.quantile(values, q)) if values else None


def _set_up(planner: Any, representation: str) -> None:
    """The planner's one-off, goal-independent set-up (timed apart from the queries): indexes and the abstraction."""
    planner.lookup, planner.goal_lookup, planner.node_cost  # noqa: B018 - cached properties
    if representation == "junction":
        planner.template_abstraction, planner.astar_workspace, planner.state_tree  # noqa: B018
    else:
        planner.abstraction, planner.astar_workspace, planner.reversed_graph  # noqa: B018


def measure_case(case: ScaleCase) -> dict[str, Any]:
    """Build, query and time one case in this process (see the module docstring); figures as a dict."""
    from ballbotnav.bench.random_map import random_obstacle_map
    from ballbotnav.errors import GoalError
    from ballbotnav.graph.build import build_graph
    from ballbotnav.graph.junction import build_junction_graph
    from ballbotnav.library.instantiation import instantiate
    from ballbotnav.library.settings import InstantiateConfig
    from ballbotnav.maps.grid_reach import GridComponents
    from ballbotnav.maps.occupancy import inflate
    from ballbotnav.model.params import BallbotParams
    from ballbotnav.planning.planner import Planner

    palette, design = _palette(case)
    occupancy = random_obstacle_map(case.size_m, case.size_m, case.resolution, case.density, case.seed)
    config = design.instantiate if design is not None else InstantiateConfig()
    if case.max_iterations is not None:
        config = dataclasses.replace(config, max_iterations=case.max_iterations)
    if case.refine_within_m is not None:
        config = dataclasses.replace(config, refine_within_m=case.refine_within_m)
    params = design.model if design is not None else BallbotParams()
    started = time.perf_counter()
    library = instantiate(palette, occupancy, config, params)
    instantiated = time.perf_counter()
    graph = build_junction_graph(library) if case.representation == "junction" else build_graph(library)
    built = time.perf_counter()
    build_rss = _peak_rss_gb()
    radius = config.footprint_radius_m or params.footprint_radius_m
    inflated = inflate(occupancy, radius)
    starts, goals = draw_pairs(inflated, case.pairs, case.min_separation_m, case.pair_seed)
    connectable = GridComponents.of(inflated).connectable(starts, goals)
    # the same with room for the smallest verified outer domain around the point (what an instance needs)
    room_m = library.smallest_outer_reach_m
    roomy = GridComponents.of(inflate(inflated, room_m)).connectable(starts, goals)
    planner = Planner(library, graph, occupancy=occupancy, footprint_radius_m=radius)
    begin = time.perf_counter()
    _set_up(planner, case.representation)
    setup_s = time.perf_counter() - begin
    times: list[float] = []
    durations: list[float] = []
    costs: list[float | None] = [None] * len(starts)
    expanded: list[int] = []
    found = np.zeros(len(starts), dtype=bool)
    with_approach = np.zeros(len(starts), dtype=bool)
    with_final_approach = np.zeros(len(starts), dtype=bool)
    failures: dict[str, int] = {}
    for k, (start, goal) in enumerate(zip(starts, goals)):
        begin = time.perf_counter()
        try:
            path = planner.path(start, goal)
        except GoalError as error:
            reason = "no start node" if "start domain" in str(error) else (
                "no goal node" if "goal domain" in str(error) else "not reached"
            )
            failures[reason] = failures.get(reason, 0) + 1
            continue
        times.append(time.perf_counter() - begin)
        durations.append(path.cost)
        costs[k] = path.cost
        expanded.append(path.expanded)
        found[k] = True
        with_approach[k] = path.approach_m > 0.0
        with_final_approach[k] = path.final_approach_m > 0.0
    tree_times = []
    tree_goal = goals[int(np.flatnonzero(found)[0])] if np.any(found) else None
    for _ in range(2 if tree_goal is not None else 0):
        begin = time.perf_counter()
        planner.tree(tree_goal)
        tree_times.append(time.perf_counter() - begin)
    missed = int(np.count_nonzero(connectable & ~found))
    return {
        "map": {"size_m": case.size_m, "resolution_m": case.resolution, "density": case.density, "seed": case.seed,
                "cells": list(occupancy.shape), "free_fraction_inflated": inflated.free_fraction},
        "max_iterations": config.max_iterations,
        "refine_within_m": config.refine_within_m,
        "instances": len(library),
        "representation": case.representation,
        "edges": graph.graph.edges if case.representation == "junction" else graph.edges,
        "junction_states": graph.states if case.representation == "junction" else None,
        "grid_spacing_m": library.grid_spacing_m,
        "coverage": library.coverage,
        "instantiate_s": instantiated - started,
        "graph_s": built - instantiated,
        "build_s": built - started,
        "build_peak_rss_gb": build_rss,
        "pairs": len(starts),
        "grid_connectable": int(np.count_nonzero(connectable)),
        "found": int(np.count_nonzero(found)),
        "found_of_connectable": int(np.count_nonzero(found & connectable)),
        "grid_connectable_with_domain": int(np.count_nonzero(roomy)),
        "domain_room_m": room_m,
        "found_of_connectable_with_domain": int(np.count_nonzero(found & roomy)),
        "found_with_approach_leg": int(np.count_nonzero(with_approach)),
        "found_with_final_approach": int(np.count_nonzero(with_final_approach)),
        "approach_leg_m": planner.approach_leg_m,
        "goal_tolerance_m": planner.goal_tolerance_m,
        "connectable_missed": missed,
        "failures": failures,
        "astar_median_s": _quantile(times, 0.5),
        "astar_p95_s": _quantile(times, 0.95),
        "astar_max_s": max(times) if times else None,
        "path_duration_median_s": statistics.median(durations) if durations else None,
        "expanded_median": statistics.median(expanded) if expanded else None,
        "expanded_max": max(expanded) if expanded else None,
        "path_costs": costs,
        "planner_setup_s": setup_s,
        "tree_first_s": tree_times[0] if tree_times else None,
        "tree_s": tree_times[1] if tree_times else None,
        "process_peak_rss_gb": _peak_rss_gb(),
    }


def _child(case: ScaleCase, pipe: Any) -> None:
    try:
        pipe.send(measure_case(case))
    except BaseException as error:  # noqa: BLE001 - reported to the parent, which re-raises
        pipe.send({"error": f"{type(error).__name__}: {error}"})
    finally:
        pipe.close()


def measure_in_child(case: ScaleCase) -> dict[str, Any]:
    """:func:`measure_case` in a fresh (spawned) process; adds its wall time and its peak RSS seen by the parent."""
    context = multiprocessing.get_context("spawn")
    receive, send = context.Pipe(duplex=False)
    before = _peak_rss_gb(resource.RUSAGE_CHILDREN)
    started = time.perf_counter()
    process = context.Process(target=_child, args=(case, send))
    process.start()
    send.close()
    try:
        figures = receive.recv()
    except EOFError:
        figures = {"error": "the benchmark process died without an answer"}
    process.join()
    figures["child_wall_s"] = time.perf_counter() - started
    figures["exit_code"] = process.exitcode
    after = _peak_rss_gb(resource.RUSAGE_CHILDREN)
    # RUSAGE_CHILDREN's maxrss is the largest of all waited-for children: it only tells if this one set it
    figures["children_peak_rss_gb"] = after if after > before else None
    return figures


def _targets(figures: dict[str, Any]) -> dict[str, Any]:
    if "error" in figures:
        return figures
    median, p95 = figures["astar_median_s"], figures["astar_p95_s"]
    figures["targets"] = {
        "build_s": TARGET_BUILD_S, "peak_gb": TARGET_PEAK_GB, "astar_median_s": TARGET_ASTAR_MEDIAN_S,
        "astar_p95_s": TARGET_ASTAR_P95_S, "tree_s": TARGET_TREE_S,
    }
    figures["within_targets"] = {
        "build": figures["build_s"] <= TARGET_BUILD_S,
        "peak": figures["process_peak_rss_gb"] <= TARGET_PEAK_GB,
        "all_connectable_found": figures["connectable_missed"] == 0,
        "astar_median": median is not None and median <= TARGET_ASTAR_MEDIAN_S,
        "astar_p95": p95 is not None and p95 <= TARGET_ASTAR_P95_S,
        "tree": figures["tree_s"] is not None and figures["tree_s"] <= TARGET_TREE_S,
    }
    return figures


def run(
    repeat: int = 1,
    size_m: float = DEFAULT_SIZE_M,
    densities: tuple[float, ...] = (0.1, 0.2),
    verified: str | None = None,
    pairs: int = 100,
    max_iterations: int | None = None,
    representation: str = "junction",
    refine_within_m: float | None = None,
) -> dict[str, Any]:
    """One child process per density (``repeat`` is ignored: one build per map takes long enough)."""
    cases = {
        f"density_{round(100 * d)}pct": ScaleCase(
            size_m=size_m, density=d, verified=verified, pairs=pairs, max_iterations=max_iterations,
            representation=representation, refine_within_m=refine_within_m,
        )
        for d in densities
    }
    figures: dict[str, Any] = {name: _targets(measure_in_child(case)) for name, case in cases.items()}
    figures["load_average"] = list(os.getloadavg())
    return figures


def main(argv: list[str] | None = None) -> None:
    """Command-line entry point."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", type=float, default=DEFAULT_SIZE_M, help="hall side (m)")
    parser.add_argument("--densities", type=float, nargs="+", default=[0.1, 0.2], help="obstacle densities")
    parser.add_argument("--verified", default=None, help="verified.h5 to tile (default: synthesized palette)")
    parser.add_argument("--pairs", type=int, default=100, help="random start/goal pairs")
    parser.add_argument("--iterations", type=int, default=None, help="instantiate.max_iterations")
    parser.add_argument("--representation", choices=("junction", "explicit"), default="junction", help="graph form")
    parser.add_argument("--refine-within", type=float, default=None, help="instantiate.refine_within_m (m)")
    args = parser.parse_args(argv)
    figures = run(
        1, args.size, tuple(args.densities), args.verified, args.pairs, args.iterations, args.representation,
        args.refine_within,
    )
    print(json.dumps(figures, indent=2, default=float))


if __name__ == "__main__":
    main()
