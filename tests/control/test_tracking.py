"""The time-varying LQR tracking law: reduced model, Riccati sweep, gain pinning, feed-forward, turns."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest
import reference_numbers as ref
import scipy.integrate
import scipy.linalg

from ballbotnav.config import parse_section
from ballbotnav.control.balancing import BalancingController
from ballbotnav.control.settings import TrackingConfig
from ballbotnav.control.tracking import (
    design_tracking_law,
    feedforward_lean,
    lean_quarter_turn,
    linearize_reduced,
    lqr,
    plan_torque,
    riccati_backward,
    smoothstep_down,
    trim_jacobians,
)
from ballbotnav.errors import ConfigError
from ballbotnav.model.dynamics3d import Ballbot3D
from ballbotnav.model.params import BallbotParams

PARAMS = BallbotParams()
LEAN_GAIN_REFERENCE = ref.LEAN_ACCELERATION_PER_RAD  # m/s² per rad, docs/method.md §2.2
LEAN_GAIN_RTOL = 1e-3
JACOBIAN_ATOL = 1e-12
ARE_RTOL = 1e-7  # long backward sweep vs the algebraic solution
FIXED_POINT_RTOL = 1e-10
ODE_RTOL = 5e-6  # sweep on data sampled every 5 ms vs DOP853 on the analytic system (relative to max |P|)
SYMMETRY_ATOL = 1e-12
INVERSE_ATOL = 1e-9  # N·m
TORQUE_ATOL = 1e-8  # N·m


@pytest.fixture(scope="module")
def model() -> Ballbot3D:
    return Ballbot3D(PARAMS)


@pytest.fixture(scope="module")
def trim_model(model: Ballbot3D) -> tuple[np.ndarray, np.ndarray]:
    return trim_jacobians(model)


def test_trim_linearisation_is_the_lean_driven_double_integrator(model: Ballbot3D) -> None:
    a, b, _ = PARAMS.planar_constants("x")
    k = b * PARAMS.gravity_m_s2 / (a + b)
    assert k == pytest.approx(LEAN_GAIN_REFERENCE, rel=LEAN_GAIN_RTOL)
    double_integrator = np.block([[np.zeros((2, 2)), np.eye(2)], [np.zeros((2, 4))]])
    # pitch (column 1) drives x'' (row 2), roll (column 0) drives y'' (row 3)
    lean_input = np.array([[0.0, 0.0], [0.0, 0.0], [0.0, k], [k, 0.0]])
    for velocity in ([0.0, 0.0], [0.5, 0.0], [0.0, -0.25], [0.3, 0.3]):
        a_trim, b_trim = trim_jacobians(model, velocity)
        np.testing.assert_allclose(a_trim, double_integrator, atol=JACOBIAN_ATOL)
        np.testing.assert_allclose(b_trim, lean_input, rtol=1e-12, atol=JACOBIAN_ATOL)


def test_linearisation_along_a_lean_sees_the_cosine(model: Ballbot3D) -> None:
    """At a steady lean dx''/dlean follows the planar law x'' = b g sin(phi) / (a + b cos(phi))."""
    lean = math.radians(4.0)
    a_, b_, _ = PARAMS.planar_constants("x")
    g = PARAMS.gravity_m_s2

    def steady_acceleration(phi: float) -> float:  # unactuated row with phi' = phi'' = 0
        return b_ * g * math.sin(phi) / (a_ + b_ * math.cos(phi))

    x = np.zeros(8)
    x[5] = lean
    xdot = np.zeros(8)
    xdot[2] = steady_acceleration(lean)  # a consistent state derivative
    _, b = linearize_reduced(model, x[None], xdot[None])

    step = 1e-6
    slope = (steady_acceleration(lean + step) - steady_acceleration(lean - step)) / (2 * step)
    assert b[0, 2, 1] == pytest.approx(slope, rel=1e-6)
    assert b[0, 2, 1] > b_ * g / (a_ + b_)  # stronger than at zero lean


def test_backward_riccati_converges_to_the_are_solution(trim_model: tuple[np.ndarray, np.ndarray]) -> None:
    a, b = trim_model
    config = TrackingConfig()
    t = np.linspace(0.0, 20.0, 401)
    p = riccati_backward(t, np.broadcast_to(a, (t.size, 4, 4)), np.broadcast_to(b, (t.size, 4, 2)),
                         config.Q, config.R, np.zeros((4, 4)))
    reference = scipy.linalg.solve_continuous_are(a, b, config.Q, config.R)
    np.testing.assert_allclose(p[0], reference, rtol=ARE_RTOL, atol=ARE_RTOL * np.abs(reference).max())
    gain, _, _ = control.lqr(a, b, config.Q, config.R)
    np.testing.assert_allclose(np.linalg.solve(config.R, b.T @ p[0]), gain, rtol=ARE_RTOL, atol=1e-9)
    assert np.all(np.linalg.eigvalsh(p[-1]) == 0.0)  # terminal condition kept


def test_are_solution_is_a_fixed_point_of_the_sweep(trim_model: tuple[np.ndarray, np.ndarray]) -> None:
    a, b = trim_model
    config = TrackingConfig()
    _, p_are = lqr(a, b, config.Q, config.R)
    t = np.linspace(0.0, 3.0, 31)
    p = riccati_backward(t, np.broadcast_to(a, (t.size, 4, 4)), np.broadcast_to(b, (t.size, 4, 2)),
                         config.Q, config.R, p_are)
    np.testing.assert_allclose(p, np.broadcast_to(p_are, p.shape), rtol=FIXED_POINT_RTOL, atol=1e-12)


def _time_varying_system(t: np.ndarray, b_trim: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A smooth time-varying A(t), B(t): a lean gain that breathes and a weak coupling."""
    a = np.zeros((t.size, 4, 4))
    a[:, 0, 2] = a[:, 1, 3] = 1.0
    a[:, 2, 3] = 0.3 * np.sin(1.3 * t)
    b = b_trim[None] * (1.0 + 0.25 * np.sin(2.0 * t))[:, None, None]
    b[:, 3, 1] = 0.8 * np.cos(t)
    return a, b


def test_riccati_sweep_matches_an_adaptive_ode_solver(trim_model: tuple[np.ndarray, np.ndarray]) -> None:
    """Against DOP853 on the analytic A(t), B(t): small error, shrinking as h² (the data interpolation)."""
    _, b_trim = trim_model
    config = TrackingConfig()
    p_final = np.diag([3.0, 2.0, 1.0, 0.5])
    r_inv = np.linalg.inv(config.R)
    compare = np.linspace(0.0, 4.0, 9)

    def rhs(time: float, flat: np.ndarray) -> np.ndarray:  # forward time, analytic A(t), B(t)
        at, bt = (m[0] for m in _time_varying_system(np.array([time]), b_trim))
        pm = flat.reshape(4, 4)
        return -(at.T @ pm + pm @ at - pm @ bt @ r_inv @ bt.T @ pm + config.Q).reshape(-1)

    sol = scipy.integrate.solve_ivp(rhs, (4.0, 0.0), p_final.reshape(-1), method="DOP853",
                                    t_eval=compare[::-1], rtol=1e-12, atol=1e-12)
    reference = sol.y.T.reshape(-1, 4, 4)[::-1]
    errors = []
    for samples in (401, 801):
        t = np.linspace(0.0, 4.0, samples)
        p = riccati_backward(t, *_time_varying_system(t, b_trim), config.Q, config.R, p_final)
        index = np.searchsorted(t, compare - 1e-12)
        errors.append(np.abs(p[index] - reference).max() / np.abs(reference).max())
    assert errors[1] < ODE_RTOL
    assert 3.0 < errors[0] / errors[1] < 5.0


def test_riccati_solution_is_symmetric_positive_definite(trim_model: tuple[np.ndarray, np.ndarray]) -> None:
    _, b_trim = trim_model
    config = TrackingConfig()
    t = np.linspace(0.0, 4.0, 401)
    a, b = _time_varying_system(t, b_trim)
    p = riccati_backward(t, a, b, config.Q, config.R, np.zeros((4, 4)))
    np.testing.assert_allclose(p, np.swapaxes(p, 1, 2), atol=SYMMETRY_ATOL)
    assert np.all(np.linalg.eigvalsh(p[:-1])[:, 0] > 0.0)
    assert np.all(np.linalg.eigvalsh(p[-1]) >= 0.0)


def test_design_pins_both_ends_and_blends_smoothly(trim_model: tuple[np.ndarray, np.ndarray]) -> None:
    a_trim, b_trim = trim_model
    config = TrackingConfig(start_blend_s=0.4)
    t = np.linspace(0.0, 3.0, 601)
    # a maneuver-like system: the trim model at both ends, time-varying in between
    bump = np.sin(np.pi * t / t[-1]) ** 2
    a = np.broadcast_to(a_trim, (t.size, 4, 4)).copy()
    a[:, 2, 3] = 0.3 * bump
    b = b_trim[None] * (1.0 + 0.3 * bump)[:, None, None]
    trim = lqr(a_trim, b_trim, config.Q, config.R)
    perturbed = (trim[0] + 0.01, trim[1])  # a start gain the Riccati sweep does not reach by itself
    law = design_tracking_law(t, a, b, config, perturbed, trim)
    assert np.array_equal(law.gain[0], perturbed[0])
    assert np.array_equal(law.gain[-1], trim[0])
    assert np.array_equal(law.cost[0], trim[1])
    riccati_gain = np.linalg.solve(config.R, np.swapaxes(b, 1, 2) @ law.riccati)
    np.testing.assert_allclose(riccati_gain[-1], trim[0], rtol=1e-12, atol=1e-15)  # terminal condition
    after = t >= config.start_blend_s
    np.testing.assert_allclose(law.gain[after], riccati_gain[after], rtol=1e-12, atol=1e-15)
    assert np.abs(riccati_gain[0] - trim[0]).max() > 1e-4  # the time variation shows at t = 0
    step = np.abs(np.diff(law.gain, axis=0)).max()
    assert step < 0.01 * np.abs(law.gain).max()
    assert np.all(np.linalg.eigvalsh(law.cost)[:, 0] > 0.0)


def test_smoothstep_is_c2_and_monotone() -> None:
    width = 0.5
    t = np.linspace(-0.1, 0.6, 7001)
    w = smoothstep_down(t, width)
    assert w[0] == 1.0 and w[-1] == 0.0
    assert np.all(np.diff(w) <= 0.0)
    h = t[1] - t[0]
    rate = np.gradient(w, h)
    curvature = np.gradient(rate, h)
    for edge in (0.0, width):
        near = np.abs(t - edge) < 5 * h
        assert np.abs(rate[near]).max() < 1e-2
        assert np.abs(curvature[near]).max() < 1.0


def test_lean_turn_follows_the_lean_direction() -> None:
    # pitch leans towards +x; a quarter turn makes it a lean towards +y (roll)
    np.testing.assert_array_equal(lean_quarter_turn(1) @ [0.0, 1.0], [1.0, 0.0])
    np.testing.assert_array_equal(lean_quarter_turn(1) @ [1.0, 0.0], [0.0, -1.0])  # +y lean -> -x lean
    np.testing.assert_array_equal(lean_quarter_turn(2), -np.eye(2))
    for k1 in range(4):
        for k2 in range(4):
            np.testing.assert_array_equal(lean_quarter_turn(k1) @ lean_quarter_turn(k2), lean_quarter_turn(k1 + k2))


def test_feedforward_inverts_the_lean_tracking_law() -> None:
    controller = BalancingController(PARAMS)
    rng = np.random.default_rng(5)
    x = np.zeros((50, 8))
    x[:, :4] = rng.normal(size=(50, 4))
    x[:, 4:6] = rng.uniform(-0.08, 0.08, size=(50, 2))
    x[:, 6:8] = rng.normal(scale=0.3, size=(50, 2))
    torque = rng.uniform(-40.0, 40.0, size=(50, 2))
    ref = feedforward_lean(controller, x, torque)
    np.testing.assert_allclose(controller.torque(x, ref), torque, atol=INVERSE_ATOL)
    # zero torque at an upright state asks for zero lean
    np.testing.assert_allclose(feedforward_lean(controller, np.zeros((1, 8)), np.zeros((1, 2))), 0.0, atol=1e-15)


def test_plan_torque_recovers_the_applied_torque(model: Ballbot3D) -> None:
    rng = np.random.default_rng(7)
    x = np.zeros((20, 8))
    x[:, 2:4] = rng.normal(scale=0.4, size=(20, 2))
    x[:, 4:6] = rng.uniform(-0.08, 0.08, size=(20, 2))
    x[:, 6:8] = rng.normal(scale=0.3, size=(20, 2))
    u = rng.uniform(-30.0, 30.0, size=(20, 2))
    np.testing.assert_allclose(plan_torque(model, x, model.f(x, u)), u, atol=TORQUE_ATOL)


def test_tracking_config_parses_and_rejects() -> None:
    config = parse_section(TrackingConfig, {"position_weight": 4.0, "lean_weight": 100.0}, source="test.yaml",
                           path="policies.tracking")
    np.testing.assert_array_equal(config.Q, np.diag([4.0, 4.0, 5.0, 5.0]))
    np.testing.assert_array_equal(config.R, 100.0 * np.eye(2))
    with pytest.raises(ConfigError, match="policies.tracking.lean_weight"):
        parse_section(TrackingConfig, {"lean_weight": 0.0}, source="test.yaml", path="policies.tracking")
    with pytest.raises(ConfigError, match="feedforward"):
        parse_section(TrackingConfig, {"feedforward": "magic"}, source="test.yaml", path="policies.tracking")
