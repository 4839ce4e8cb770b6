"""The minimum-time limit against independent references.

References, none of them from the module under test:

* the closed-form time-optimal law of a lean-rate-limited steady-lean model
  (acceleration ``k phi`` with ``k = b g / (a + b)``: the lean is a trapezoid,
  the "jerk-limited bang-bang" profile), exact for the linearised planar model;
* the bang-bang bound ``2 sqrt(D / e_max)`` with ``e_max`` the bound on the
  effective acceleration, derived here from the planar constants;
* the planar model itself, integrated by scipy's ``solve_ivp`` under the
  solution's torque.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from ballbotnav.model.params import BallbotParams
from ballbotnav.model.planar import PlanarBallbot
from ballbotnav.primitives.minimum_time import (
    MinimumTimeProblem,
    MinimumTimeSolution,
    MinimumTimeSolver,
)

LEAN = math.radians(5.0)
RATE = math.radians(20.0)

MESH_REL_TOL = 0.01
"""The discrete optimum is at most this fraction above the continuous one (first order in T / N)."""
BELOW_REL_TOL = 1e-6
"""A discrete optimum may undercut a continuous bound only by round-off."""
NONLINEAR_REL_TOL = 0.01
"""At 5° and 20°/s the nonlinear model's time differs from the linear law by less than this."""
BOUND_APPROACH_REL_TOL = 0.02
"""At 2000°/s the linearised model's time is within this of the steady-lean bang-bang bound."""
LIMIT_ABS_TOL = 1e-6
"""Lean, lean rate and speed exceed their bounds by at most this (SI units)."""
END_ABS_TOL = 1e-9
"""The ends are fixed variables: rest, at 0 and at D, to round-off."""
RESIM_POSITION_TOL_M = 1e-3
RESIM_VELOCITY_TOL_M_S = 1e-3
RESIM_LEAN_TOL_RAD = 1e-4
"""The re-simulated end state is D at rest to these (the open-loop model is unstable: errors grow ~e^{5 T})."""
INTERVAL_EDGE = 1e-9
"""The re-simulation evaluates an interval's torque this fraction inside its ends (the torque jumps at knots)."""
AXIS_REL_TOL = 1e-3
"""The x and y planes' minimum times differ by less than this (they differ only in body inertia)."""


@pytest.fixture(scope="module")
def params() -> BallbotParams:
    return BallbotParams()


@pytest.fixture(scope="module")
def solver(params: BallbotParams) -> MinimumTimeSolver:
    return MinimumTimeSolver(params)


@pytest.fixture(scope="module")
def linear_solver(params: BallbotParams) -> MinimumTimeSolver:
    return MinimumTimeSolver(params, dynamics="linear")


@pytest.fixture(scope="module")
def one_metre(solver: MinimumTimeSolver) -> MinimumTimeSolution:
    return solver.solve(MinimumTimeProblem(1.0, LEAN, RATE))


def planar_constants(params: BallbotParams) -> tuple[float, float, float]:
    """``a, b, c`` of the x plane, written out from the masses, inertias and lengths."""
    r, l, m_w, m_b = params.ball_radius_m, params.com_height_m, params.ball_mass_kg, params.body_mass_kg
    return (
        params.ball_inertia_kgm2 + (m_w + m_b) * r**2,
        m_b * r * l,
        params.body_inertia_yy_kgm2 + m_b * l**2,
    )


def steady_gain(params: BallbotParams) -> float:
    """``b g / (a + b)``: the steady ball acceleration per radian of lean."""
    a, b, _ = planar_constants(params)
    return b * params.gravity_m_s2 / (a + b)


def trapezoid_time(distance: float, acceleration: float, jerk: float) -> float:
    """Time-optimal rest-to-rest time with ``|acc| <= A`` and ``|jerk| <= J`` (no speed cap)."""
    ramp = acceleration / jerk
    if distance <= 2.0 * acceleration**3 / jerk**2:  # A is never reached: four jerk pulses
        return 4.0 * (distance / (2.0 * jerk)) ** (1.0 / 3.0)
    # D = A (hold + ramp)(hold + 2 ramp), T = 2 (hold + 2 ramp)
    p, q = 3.0 * ramp, 2.0 * ramp**2 - distance / acceleration
    hold = 0.5 * (-p + math.sqrt(p * p - 4.0 * q))
    return 2.0 * (hold + 2.0 * ramp)


def effective_acceleration_bound(params: BallbotParams, lean: float, rate: float) -> float:
    """``k(L) + h(L) R^2`` of the nonlinear planar model (docs/limits.md)."""
    a, b, c = planar_constants(params)
    r = params.ball_radius_m
    denominator = a + b * math.cos(lean)
    steady = b * params.gravity_m_s2 * math.sin(lean) / denominator
    return steady + r * b * math.sin(lean) * (c + b * math.cos(lean)) / denominator**2 * rate**2


@pytest.mark.parametrize("distance", [0.2, 1.0, 4.0])
def test_linearised_time_is_the_closed_form_lean_rate_limited_law(
    linear_solver: MinimumTimeSolver, params: BallbotParams, distance: float
) -> None:
    k = steady_gain(params)
    reference = trapezoid_time(distance, k * LEAN, k * RATE)
    found = linear_solver.solve(MinimumTimeProblem(distance, LEAN, RATE)).duration_s
    assert reference * (1.0 - BELOW_REL_TOL) <= found <= reference * (1.0 + MESH_REL_TOL)


def test_time_falls_to_the_bang_bang_bound_as_the_lean_rate_grows(
    linear_solver: MinimumTimeSolver, params: BallbotParams
) -> None:
    bound = 2.0 * math.sqrt(1.0 / (steady_gain(params) * LEAN))
    times = [
        linear_solver.solve(MinimumTimeProblem(1.0, LEAN, math.radians(rate))).duration_s for rate in (20, 200, 2000)
    ]
    assert times[0] > times[1] > times[2] >= bound * (1.0 - BELOW_REL_TOL)
    assert times[2] <= bound * (1.0 + BOUND_APPROACH_REL_TOL)


@pytest.mark.parametrize("distance", [1.0, 4.0])
def test_nonlinear_time_obeys_its_bound_and_is_close_to_the_linear_law(
    solver: MinimumTimeSolver, params: BallbotParams, distance: float
) -> None:
    solution = solver.solve(MinimumTimeProblem(distance, LEAN, RATE))
    bound = 2.0 * math.sqrt(distance / effective_acceleration_bound(params, LEAN, RATE))
    assert solution.duration_s >= bound
    assert solution.bound_s == pytest.approx(bound, rel=1e-12)
    k = steady_gain(params)
    assert solution.duration_s == pytest.approx(trapezoid_time(distance, k * LEAN, k * RATE), rel=NONLINEAR_REL_TOL)


def test_a_speed_cap_makes_the_time_grow_as_distance_over_cap(solver: MinimumTimeSolver) -> None:
    cap = 0.8
    short, long = (solver.solve(MinimumTimeProblem(d, LEAN, RATE, speed_limit_m_s=cap)) for d in (4.0, 8.0))
    assert max(short.peak_speed_m_s, long.peak_speed_m_s) <= cap + LIMIT_ABS_TOL
    assert long.duration_s - short.duration_s == pytest.approx(4.0 / cap, rel=MESH_REL_TOL)
    assert short.duration_s >= 4.0 / cap
    uncapped = solver.solve(MinimumTimeProblem(4.0, LEAN, RATE))
    assert uncapped.peak_speed_m_s > cap and uncapped.duration_s < short.duration_s


def test_profile_keeps_the_limits_and_ends_at_rest(one_metre: MinimumTimeSolution) -> None:
    sol = one_metre
    dense = np.linspace(0.0, sol.duration_s, 20 * sol.t.size)
    lean, lean_rate, _ = sol.lean_state(dense)
    assert np.max(np.abs(lean)) <= LEAN + LIMIT_ABS_TOL
    assert np.max(np.abs(lean_rate)) <= RATE + LIMIT_ABS_TOL
    assert np.max(np.abs(lean)) >= LEAN - LIMIT_ABS_TOL  # the optimum uses the whole lean
    assert sol.t[0] == 0.0 and sol.t[-1] == pytest.approx(sol.duration_s)
    for profile, end in ((sol.position, 1.0), (sol.velocity, 0.0), (sol.lean, 0.0), (sol.lean_rate, 0.0)):
        assert abs(profile[0]) <= END_ABS_TOL and abs(profile[-1] - end) <= END_ABS_TOL
    # Non-minimum phase: the ball rolls back to tip the body forward, and past the goal to stop it.
    assert sol.position.min() < 0.0 and sol.position.max() > 1.0


def test_torque_profile_moves_the_planar_model_to_rest_at_the_goal(
    solver: MinimumTimeSolver, one_metre: MinimumTimeSolution, params: BallbotParams
) -> None:
    model = PlanarBallbot(params, "x")
    sol, r = one_metre, params.ball_radius_m
    z = np.zeros(4)
    leans = [0.0]
    for start, stop in zip(sol.t[:-1], sol.t[1:], strict=True):  # the torque is smooth inside each interval
        inside = INTERVAL_EDGE * (stop - start)

        def rhs(t: float, state: np.ndarray, start: float = start, stop: float = stop, inside: float = inside):
            t = min(max(t, start + inside), stop - inside)  # this interval's torque at its own ends
            return model.f(state, float(solver.torque(sol, np.array([t]))[0]))

        z = solve_ivp(rhs, (start, stop), z, method="DOP853", rtol=1e-11, atol=1e-13).y[:, -1]
        leans.append(z[1])
    position, velocity = r * (z[0] + z[1]), r * (z[2] + z[3])
    assert abs(position - 1.0) <= RESIM_POSITION_TOL_M
    assert abs(velocity) <= RESIM_VELOCITY_TOL_M_S
    assert abs(z[1]) <= RESIM_LEAN_TOL_RAD and abs(z[3]) <= RESIM_LEAN_TOL_RAD
    np.testing.assert_allclose(leans, sol.lean, atol=RESIM_LEAN_TOL_RAD)


def test_the_two_planes_give_nearly_the_same_time(params: BallbotParams, one_metre: MinimumTimeSolution) -> None:
    other = MinimumTimeSolver(params, axis="y").solve(MinimumTimeProblem(1.0, LEAN, RATE))
    assert other.duration_s == pytest.approx(one_metre.duration_s, rel=AXIS_REL_TOL)
