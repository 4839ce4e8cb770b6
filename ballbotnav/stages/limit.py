"""The ``limit`` report: the minimum time of a rest-to-rest move and its profile.

A pure function from the model section and the move's limits to a plain
dictionary (JSON-able), used by ``ballbotnav limit`` (docs/limits.md).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ballbotnav.model.params import BallbotParams
from ballbotnav.primitives.minimum_time import MinimumTimeProblem, MinimumTimeSolver

PROFILE_SAMPLES = 61
"""Knots of the profile in the report (evenly spaced, both ends included)."""

PROFILE_COLUMNS = ("t", "position", "velocity", "lean", "lean_rate", "torque")
PROFILE_UNITS = ("s", "m", "m/s", "deg", "deg/s", "N m")


def limit_report(
    params: BallbotParams,
    distance_m: float,
    lean_limit_deg: float,
    lean_rate_limit_deg_s: float,
    speed_limit_m_s: float | None = None,
    solver: MinimumTimeSolver | None = None,
) -> dict[str, Any]:
    """Solve one minimum-time move and summarise it.

    Parameters
    ----------
    params
        Physical parameters (``model`` section).
    distance_m
        Path length D (m).
    lean_limit_deg, lean_rate_limit_deg_s
        Bounds L (°) and R (°/s).
    speed_limit_m_s
        Speed cap V (m/s), or None.
    solver
        A solver to reuse (built for ``params`` on the x plane if None).

    Returns
    -------
    dict
        The limits, ``minimum_time_s``, ``bound_s`` (the bang-bang bound),
        ``peak_speed_m_s``, ``peak_lean_deg``, ``peak_lean_rate_deg_s``, the
        solver's ``status``, ``iterations``, ``solve_time_s`` and ``intervals``,
        and ``profile`` (``columns``, ``units`` and ``rows``, sampled at
        :data:`PROFILE_SAMPLES` knots).

    Raises
    ------
    InfeasibleError
        If IPOPT does not converge.
    """
    solver = MinimumTimeSolver(params) if solver is None else solver
    problem = MinimumTimeProblem(
        distance_m=distance_m,
        lean_limit_rad=math.radians(lean_limit_deg),
        lean_rate_limit_rad_s=math.radians(lean_rate_limit_deg_s),
        speed_limit_m_s=speed_limit_m_s,
    )
    solution = solver.solve(problem)
    knots = np.unique(np.round(np.linspace(0, solver.intervals, PROFILE_SAMPLES)).astype(int))
    rows = np.column_stack(
        [
            solution.t[knots],
            solution.position[knots],
            solution.velocity[knots],
            np.degrees(solution.lean[knots]),
            np.degrees(solution.lean_rate[knots]),
            solution.torque[knots],
        ]
    )
    return {
        "distance_m": distance_m,
        "lean_limit_deg": lean_limit_deg,
        "lean_rate_limit_deg_s": lean_rate_limit_deg_s,
        "speed_limit_m_s": speed_limit_m_s,
        "axis": solver.axis,
        "dynamics": solver.dynamics,
        "minimum_time_s": solution.duration_s,
        "bound_s": solution.bound_s,
        "peak_speed_m_s": solution.peak_speed_m_s,
        "peak_lean_deg": math.degrees(solution.peak_lean_rad),
        "peak_lean_rate_deg_s": math.degrees(solution.peak_lean_rate_rad_s),
        "status": solution.status,
        "iterations": solution.iterations,
        "solve_time_s": solution.solve_time_s,
        "intervals": solver.intervals,
        "profile": {"columns": list(PROFILE_COLUMNS), "units": list(PROFILE_UNITS), "rows": rows.tolist()},
    }
