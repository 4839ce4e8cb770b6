"""Benchmark of ``instantiate`` + ``graph`` on the lab map and on a generated 30 m x 30 m warehouse.

The default palette is designed and synthesized once (not timed) and its trim
domains resized to ``--domain-scale`` (verification sizes them in the real
pipeline; 0 keeps the synthesized size). Then, medians of several runs:

* lab map (``maps/lab.yaml``): instantiate + graph with a fresh
  :class:`~ballbotnav.library.footprint.Footprints` per run ("cold": every
  footprint is rasterised, as in a fresh ``ballbotnav instantiate`` process)
  and with one kept from a previous run ("warm"); target <= 0.25 s (the paper:
  2.5 s for 4521 policies on the robot's dual-core computer);
* lab map, multi-scale: the palette at the rungs of the default scale ladder
  (:data:`DEFAULT_LADDER_TOP_M` down to :data:`DEFAULT_LADDER_BOTTOM_M`, a goal ratio apart,
  :func:`~ballbotnav.policies.sizing.rung_scales`; the default
  ``instantiate.scales: ladder`` tiles them all) with the default
  :class:`~ballbotnav.library.settings.InstantiateConfig`, cold and warm (a
  :class:`~ballbotnav.library.footprint.ScaledFootprints` kept), target
  <= 0.5 s (issue #14);
* warehouse (:func:`ballbotnav.bench.warehouse.warehouse_map`, 30 m x 30 m, 0.05 m
  cells): cold instantiate + graph, target <= 15 s, and the peak memory of one
  run traced with :mod:`tracemalloc` (numpy reports its buffers to it), target
  <= 4 GB; the process's peak resident size is reported too. With
  ``--warehouse-ladder`` the multi-scale palette is run there too (one timed
  and one traced run), with the graph in junction form (``graph.form:
  junction``, the form for large maps: 14 M stored edges) unless
  ``--warehouse-ladder-form explicit`` asks for every edge (346 M edges,
  about 4 GB and half a minute).

Run::

    python -m benchmarks.bench_library  (or: ballbotnav bench --suite library) [--repeat 5] [--iterations N] [--domain-scale 0.15] [--no-ladder] [--warehouse-ladder] [--warehouse-ladder-form junction|explicit] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import time
import tracemalloc
from collections.abc import Callable
from typing import Any, Literal

from ballbotnav.bench.palettes import synthesized_palette
from ballbotnav.bench.timing import median_time
from ballbotnav.bench.warehouse import warehouse_map
from ballbotnav.graph.build import PolicyGraph, build_graph
from ballbotnav.graph.junction import build_junction_graph
from ballbotnav.graph.policy_graph import JunctionGraph
from ballbotnav.graph.settings import GraphConfig
from ballbotnav.library.footprint import Footprints, ScaledFootprints
from ballbotnav.library.instances import Library
from ballbotnav.library.instantiation import instantiate
from ballbotnav.library.scales import ScaledPalette
from ballbotnav.library.settings import InstantiateConfig
from ballbotnav.maps.occupancy import OccupancyMap
from ballbotnav.maps.ros_map import load_map
from ballbotnav.policies.policy import PolicySet
from ballbotnav.policies.sizing import rung_scales
from ballbotnav.resources import bundled_path

LAB_MAP = ("maps", "lab.yaml")
"""The bundled lab map (resolved when a suite runs, see :func:`ballbotnav.resources.bundled_path`)."""
LAB_TARGET_S = 0.25
LAB_MULTI_SCALE_TARGET_S = 0.5
WAREHOUSE_TARGET_S = 15.0
WAREHOUSE_MEMORY_TARGET_GB = 4.0

DEFAULT_LADDER_TOP_M = 0.727
"""Top rung of the scale ladder ``verify`` finds for the default palette (m): nine rungs down to 0.15 m."""
DEFAULT_LADDER_BOTTOM_M = 0.106
"""Bottom rung of that ladder (m): two rungs below 0.15 m (0.126, 0.106), tiled where 0.15 m does not fit."""


def default_policies(domain_scale_m: float) -> PolicySet:
    """The default palette, designed and synthesized, with trim domains of ``domain_scale_m`` (0: as synthesized)."""
    policies = synthesized_palette()
    return policies.rescaled(domain_scale_m) if domain_scale_m > 0.0 else policies


def default_ladder(
    policies: PolicySet, top_m: float = DEFAULT_LADDER_TOP_M, bottom_m: float = DEFAULT_LADDER_BOTTOM_M
) -> ScaledPalette:
    """``policies`` at the rungs from ``top_m`` down to their domain scale and on down to ``bottom_m``.

    Spaced as ``verify`` spaces them (:func:`~ballbotnav.policies.sizing.rung_scales`
    on either side of the domain scale).
    """
    base = policies.domain_scale_m
    up = rung_scales(max(top_m, base), base, policies.goal_ratio)
    down = rung_scales(base, min(bottom_m, base), policies.goal_ratio)[1:]
    return ScaledPalette.build(policies, up + down)


GraphForm = Literal["explicit", "junction"]
"""``graph.form`` of a measurement: every edge stored, or through junction states."""

DEFAULT_FORM: GraphForm = GraphConfig().form
"""The graph form the pipeline builds by default (``graph.form``): what the lab figures measure."""


def default_graph(library: Library, form: GraphForm = DEFAULT_FORM) -> PolicyGraph | JunctionGraph:
    """The library's gracefully-prepares graph in ``form`` (the pipeline's default unless given)."""
    return build_graph(library) if form == "explicit" else build_junction_graph(library)


def _pipeline(
    policies: PolicySet | ScaledPalette,
    occupancy: OccupancyMap,
    config: InstantiateConfig,
    footprints: Footprints | ScaledFootprints | None,
    form: GraphForm = DEFAULT_FORM,
) -> tuple[Library, PolicyGraph | JunctionGraph]:
    library = instantiate(policies, occupancy, config, footprints=footprints)
    return library, default_graph(library, form)


def _summary(library: Library, graph: PolicyGraph | JunctionGraph) -> dict[str, Any]:
    return {
        "instances": len(library),
        "edges": graph.edges,
        "graph_form": "junction" if isinstance(graph, JunctionGraph) else "explicit",
        "grid_spacing_m": library.grid_spacing_m,
        "coverage": library.coverage,
        "iterations": [
            {"grid_spacing_m": r.grid_spacing_m, "instances": r.instances, "coverage": r.coverage}
            for r in library.history
        ],
    }


def _traced_peak_gb(work: Callable[[], object]) -> float:
    tracemalloc.start()
    try:
        work()
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    return peak / 1e9


def _median_cpu(fn: Callable[[], object], repeat: int) -> float:
    """Median process CPU time (s) of ``repeat`` runs of ``fn``: steadier than wall time on a shared machine."""
    times = []
    for _ in range(repeat):
        start = time.process_time()
        fn()
        times.append(time.process_time() - start)
    return statistics.median(times)


def _lab_multi_scale(scales: ScaledPalette, lab: OccupancyMap, config: InstantiateConfig, repeat: int) -> dict:
    """Cold and warm instantiate + graph of the palette at several scales on the lab map (wall and CPU time)."""
    cold_s, (library, graph) = median_time(lambda: _pipeline(scales, lab, config, None), repeat)
    cold_cpu_s = _median_cpu(lambda: _pipeline(scales, lab, config, None), repeat)
    warm = ScaledFootprints(scales, config.collision_domain)
    _pipeline(scales, lab, config, warm)
    warm_s, _ = median_time(lambda: _pipeline(scales, lab, config, warm), repeat)
    warm_cpu_s = _median_cpu(lambda: _pipeline(scales, lab, config, warm), repeat)
    instantiate_s, library = median_time(lambda: instantiate(scales, lab, config, footprints=warm), repeat)
    graph_s, graph = median_time(lambda: default_graph(library), repeat)
    other: GraphForm = "junction" if DEFAULT_FORM == "explicit" else "explicit"
    other_cold_s, _ = median_time(lambda: _pipeline(scales, lab, config, None, other), repeat)
    return {
        **_summary(library, graph),
        "rungs_m": list(scales.scales_m),
        "cold_s": cold_s,
        f"{other}_cold_s": other_cold_s,
        "warm_s": warm_s,
        "cold_cpu_s": cold_cpu_s,
        "warm_cpu_s": warm_cpu_s,
        "instantiate_warm_s": instantiate_s,
        "graph_s": graph_s,
        "target_s": LAB_MULTI_SCALE_TARGET_S,
        "cold_within_target": cold_s <= LAB_MULTI_SCALE_TARGET_S,
        "warm_within_target": warm_s <= LAB_MULTI_SCALE_TARGET_S,
    }


def _warehouse(
    policies: PolicySet | ScaledPalette,
    hall: OccupancyMap,
    config: InstantiateConfig,
    runs: int,
    form: GraphForm = DEFAULT_FORM,
) -> dict:
    """Cold instantiate + graph (of ``form``) on the warehouse, and the traced peak memory of one more run."""
    wh_s, (library, graph) = median_time(lambda: _pipeline(policies, hall, config, None, form), runs)
    summary = _summary(library, graph)
    del library, graph
    peak_gb = _traced_peak_gb(lambda: _pipeline(policies, hall, config, None, form))
    return {
        **summary,
        "map_shape": list(hall.shape),
        "cold_s": wh_s,
        "target_s": WAREHOUSE_TARGET_S,
        "within_target": wh_s <= WAREHOUSE_TARGET_S,
        "traced_peak_gb": peak_gb,
        "memory_target_gb": WAREHOUSE_MEMORY_TARGET_GB,
        "memory_within_target": peak_gb <= WAREHOUSE_MEMORY_TARGET_GB,
        "runs": runs,
    }


def run(
    repeat: int = 5,
    iterations: int | None = None,
    domain_scale_m: float = 0.15,
    warehouse: bool = True,
    ladder: bool = True,
    warehouse_ladder: bool = False,
    warehouse_ladder_form: GraphForm = "junction",
) -> dict:
    """Run every measurement and return the figures (``warehouse_ladder_form``: the multi-scale warehouse's graph)."""
    start = time.perf_counter()
    policies = default_policies(domain_scale_m)
    setup_s = time.perf_counter() - start
    config = InstantiateConfig() if iterations is None else InstantiateConfig(max_iterations=iterations)
    figures: dict[str, Any] = {
        "palette_policies": len(policies),
        "domain_scale_m": policies.domain_scale_m,
        "max_iterations": config.max_iterations,
        "palette_setup_s": setup_s,
        "repeat": repeat,
    }

    lab = load_map(bundled_path(*LAB_MAP))
    cold_s, (library, graph) = median_time(lambda: _pipeline(policies, lab, config, None), repeat)
    warm = Footprints(policies, config.collision_domain)
    _pipeline(policies, lab, config, warm)
    warm_s, _ = median_time(lambda: _pipeline(policies, lab, config, warm), repeat)
    instantiate_s, library = median_time(lambda: instantiate(policies, lab, config, footprints=warm), repeat)
    graph_s, graph = median_time(lambda: default_graph(library), repeat)
    figures["lab"] = {
        **_summary(library, graph),
        "cold_s": cold_s,
        "warm_s": warm_s,
        "instantiate_warm_s": instantiate_s,
        "graph_s": graph_s,
        "target_s": LAB_TARGET_S,
        "cold_within_target": cold_s <= LAB_TARGET_S,
    }

    scales = default_ladder(policies) if ladder or warehouse_ladder else None
    if ladder and scales is not None:
        figures["lab_multi_scale"] = _lab_multi_scale(scales, lab, config, repeat)

    if warehouse or warehouse_ladder:
        hall = warehouse_map(30.0, 30.0, 0.05, seed=0)
        if warehouse:
            figures["warehouse"] = _warehouse(policies, hall, config, max(1, min(repeat, 3)))
        if warehouse_ladder and scales is not None:
            figures["warehouse_multi_scale"] = _warehouse(scales, hall, config, 1, warehouse_ladder_form)
    figures["load_average"] = list(os.getloadavg())
    figures["process_peak_rss_gb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024 / 1e9
    return figures


def main(argv: list[str] | None = None) -> None:
    """Command-line entry point."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5, help="runs per measurement (median reported)")
    parser.add_argument("--iterations", type=int, default=None, help="max instantiation grids (default: the config's)")
    parser.add_argument(
        "--domain-scale", type=float, default=0.15, help="trim-domain radius (m); 0 keeps the synthesized one"
    )
    parser.add_argument("--no-warehouse", action="store_true", help="skip the warehouse map")
    parser.add_argument("--no-ladder", action="store_true", help="skip the multi-scale lab case")
    parser.add_argument(
        "--warehouse-ladder", action="store_true", help="also run the multi-scale palette on the warehouse (slow, GBs)"
    )
    parser.add_argument(
        "--warehouse-ladder-form", choices=["junction", "explicit"], default="junction",
        help="graph form of the multi-scale warehouse (explicit: every edge, ~4 GB)",
    )
    parser.add_argument("--json", action="store_true", help="print machine-readable JSON")
    args = parser.parse_args(argv)
    figures = run(
        args.repeat, args.iterations, args.domain_scale, not args.no_warehouse, not args.no_ladder, args.warehouse_ladder,
        args.warehouse_ladder_form,
    )
    if args.json:
        print(json.dumps(figures, indent=2))
        return
    print(
        f"palette: {figures['palette_policies']} policies, trim domains {figures['domain_scale_m']:g} m, "
        f"up to {figures['max_iterations']} grids (setup {figures['palette_setup_s']:.1f} s, not timed)"
    )
    for name in ("lab", "lab_multi_scale", "warehouse", "warehouse_multi_scale"):
        if name not in figures:
            continue
        f = figures[name]
        grids = ", ".join(
            f"{r['grid_spacing_m']:g} m: {r['instances']} ({100 * r['coverage']:.1f} %)" for r in f["iterations"]
        )
        print(f"{name}: {f['instances']} instances, {f['edges']} edges ({f['graph_form']} graph); grids {grids}")
        if "rungs_m" in f:
            print(
                f"  rungs {len(f['rungs_m'])}: {f['rungs_m'][-1]:.3g}-{f['rungs_m'][0]:.3g} m; CPU time: "
                f"cold {f['cold_cpu_s'] * 1e3:.1f} ms, warm {f['warm_cpu_s'] * 1e3:.1f} ms"
            )
        if name.startswith("lab"):
            print(
                f"  instantiate + graph: cold {f['cold_s'] * 1e3:.1f} ms, warm {f['warm_s'] * 1e3:.1f} ms "
                f"(target <= {f['target_s'] * 1e3:.0f} ms); instantiate (warm) {f['instantiate_warm_s'] * 1e3:.1f} ms, "
                f"graph {f['graph_s'] * 1e3:.1f} ms"
            )
        else:
            print(
                f"  instantiate + graph: {f['cold_s']:.2f} s (target <= {f['target_s']:g} s); "
                f"traced peak {f['traced_peak_gb']:.2f} GB (target <= {f['memory_target_gb']:g} GB)"
            )
    print(f"load average (1, 5, 15 min): {', '.join(f'{x:.2f}' for x in figures['load_average'])}")
    print(f"process peak resident size: {figures['process_peak_rss_gb']:.2f} GB")


if __name__ == "__main__":
    main()
