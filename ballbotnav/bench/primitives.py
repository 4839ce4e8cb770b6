"""Benchmark of the ``design-primitives`` stage on the default palette.

Measures (medians of several runs, each a fresh :func:`design_palette` call,
so NLP construction is included):

* the whole default palette with worker processes (default: one per CPU) and
  in a single process (target: at most 60 s on a 2-core machine);
* one compiled NLP build and one solve of a 2 s rest-to-rest move;
* solver figures of the palette: total IPOPT iterations, worst residual and
  peak lean.

Run::

    python -m benchmarks.bench_primitives  (or: ballbotnav bench --suite primitives) [--repeat 3] [--workers N] [--json]
"""

from __future__ import annotations

import argparse
import json
import math
import os

import numpy as np

from ballbotnav.bench.timing import median_time
from ballbotnav.model.dynamics3d import Ballbot3D
from ballbotnav.model.params import BallbotParams
from ballbotnav.primitives import (
    PaletteConfig,
    PrimitiveSet,
    ShapePlanner,
    design_palette,
)
from ballbotnav.primitives.planner import Boundary

PALETTE_TARGET_S = 60.0


def run(repeat: int = 3, workers: int | None = None) -> dict[str, float]:
    """Run every measurement and return the figures."""
    params = BallbotParams()
    config = PaletteConfig()
    workers = workers if workers is not None else (os.cpu_count() or 1)
    parallel_s, palette = median_time(lambda: design_palette(config, params, workers=workers), repeat)
    serial_s, _ = median_time(lambda: design_palette(config, params, workers=1), repeat)
    assert isinstance(palette, PrimitiveSet)

    model = Ballbot3D(params)
    planner = ShapePlanner(model, config.planner, params.primitive_lean_limit_rad)
    boundary = Boundary(np.array([0.5, 0.0]), np.zeros(2), np.zeros(2), 2.0)
    intervals = config.planner.mesh_intervals(boundary.duration_s)
    def build() -> object:
        return ShapePlanner(model, config.planner, params.primitive_lean_limit_rad).transcription(intervals)

    build_s, _ = median_time(build, repeat)
    planner.transcription(intervals)
    solve_s, _ = median_time(lambda: planner.solve("move_2s", boundary), repeat)

    maneuvers = palette.maneuvers
    return {
        "primitives": len(palette),
        "maneuvers": len(maneuvers),
        "workers": workers,
        "palette_parallel_s": parallel_s,
        "palette_serial_s": serial_s,
        "palette_target_s": PALETTE_TARGET_S,
        "nlp_build_s": build_s,
        "nlp_intervals": intervals,
        "solve_2s_move_s": solve_s,
        "ipopt_iterations_total": sum(p.report.iterations for p in maneuvers),
        "ipopt_solve_s_total": sum(p.report.solve_time_s for p in maneuvers),
        "worst_residual_ratio": max(p.report.max_residual_ratio for p in palette),
        "peak_lean_deg": math.degrees(max(p.peak_lean_rad for p in palette)),
        "repeat": repeat,
    }


def main(argv: list[str] | None = None) -> None:
    """Command-line entry point."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3, help="runs per measurement (median reported)")
    parser.add_argument("--workers", type=int, default=None, help="worker processes (default: CPU count)")
    parser.add_argument("--json", action="store_true", help="print machine-readable JSON")
    args = parser.parse_args(argv)
    figures = run(args.repeat, args.workers)
    if args.json:
        print(json.dumps(figures, indent=2))
        return
    print(f"default palette:                {figures['primitives']} primitives ({figures['maneuvers']} maneuvers)")
    print(
        f"design, {figures['workers']} workers:             {figures['palette_parallel_s']:8.2f} s "
        f"(target <= {PALETTE_TARGET_S:g} s)"
    )
    print(f"design, 1 process:              {figures['palette_serial_s']:8.2f} s")
    print(f"NLP build ({figures['nlp_intervals']} intervals):        {figures['nlp_build_s'] * 1e3:8.1f} ms")
    print(f"solve, 0.5 m in 2 s:            {figures['solve_2s_move_s'] * 1e3:8.1f} ms")
    print(
        f"IPOPT over the palette:         {figures['ipopt_iterations_total']} iterations, "
        f"{figures['ipopt_solve_s_total']:.2f} s"
    )
    print(f"worst shape residual:           {figures['worst_residual_ratio']:.2e} of m_b g l")
    print(f"peak lean:                      {figures['peak_lean_deg']:8.2f} deg")


if __name__ == "__main__":
    main()
