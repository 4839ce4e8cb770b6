"""Benchmark of the minimum-time limit (``ballbotnav limit``).

Measures, for the distances of issue #17 (1, 2, 4 and 5.66 m; default model,
|lean| <= 5°, |lean rate| <= 20°/s, no speed cap): the median wall time of
one solve (one NLP built once, timed and reported, not a target) and the
minimum times T themselves, beside the issue's reference figures and the
bang-bang bound.

Run::

    ballbotnav bench --suite limit [--repeat 3] [--json]
"""

from __future__ import annotations

import math
import time
from typing import Any

from ballbotnav.bench.timing import median_time
from ballbotnav.model.params import BallbotParams
from ballbotnav.primitives.minimum_time import MinimumTimeProblem, MinimumTimeSolver

DISTANCES_M = (1.0, 2.0, 4.0, 5.66)
"""The moves of issue #17 (5.66 m: the diagonal of a 4 m square)."""

ISSUE_REFERENCE_S = {1.0: 2.61, 2.0: 3.59, 4.0: 4.96, 5.66: 5.8}
"""Issue #17's minimum times of those moves (s)."""


def run(repeat: int = 3) -> dict[str, Any]:
    """Solve each move ``repeat`` times; return the figures."""
    params = BallbotParams()
    start = time.perf_counter()
    solver = MinimumTimeSolver(params)
    figures: dict[str, Any] = {"build_s": time.perf_counter() - start, "intervals": solver.intervals}
    for distance in DISTANCES_M:
        problem = MinimumTimeProblem(distance, params.primitive_lean_limit_rad)
        wall_s, solution = median_time(lambda problem=problem: solver.solve(problem), repeat)
        key = f"{distance:g}m"
        figures[f"{key}_minimum_time_s"] = solution.duration_s
        figures[f"{key}_issue_reference_s"] = ISSUE_REFERENCE_S[distance]
        figures[f"{key}_bound_s"] = solution.bound_s
        figures[f"{key}_solve_wall_s"] = wall_s
        figures[f"{key}_iterations"] = solution.iterations
    figures["lean_limit_deg"] = math.degrees(params.primitive_lean_limit_rad)
    figures["lean_rate_limit_deg_s"] = math.degrees(problem.lean_rate_limit_rad_s)
    return figures

