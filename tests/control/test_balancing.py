"""Balancing LQR: reference gains, the control law's modes, vectorisation, config."""

from __future__ import annotations

import dataclasses

import control
import numpy as np
import pytest
import reference_numbers as ref

from ballbotnav.config import parse_section
from ballbotnav.control.balancing import BalancingController
from ballbotnav.control.settings import BalancingConfig
from ballbotnav.errors import ConfigError
from ballbotnav.model.dynamics3d import Ballbot3D
from ballbotnav.model.params import BallbotParams
from ballbotnav.model.planar import PlanarBallbot, planar_from_full

GAIN_RTOL = 1e-3
EIG_ATOL = 1e-3
EXACT_ATOL = 1e-9
REFERENCE_INERTIA = ref.REFERENCE_INERTIA_KGM2
REF_K = np.array(ref.BALANCING_GAIN)
REF_CLOSED_EIG = np.array(ref.CLOSED_LOOP_EIGENVALUES)

PARAMS = BallbotParams()
R = PARAMS.ball_radius_m


def sort_eig(values: np.ndarray) -> np.ndarray:
    values = np.asarray(values, dtype=complex)
    return values[np.lexsort((-values.imag, -values.real))]


@pytest.mark.parametrize("axis", ["x", "y"])
def test_reference_gain_for_identity_weights(axis: str) -> None:
    params = dataclasses.replace(
        PARAMS, body_inertia_xx_kgm2=REFERENCE_INERTIA, body_inertia_yy_kgm2=REFERENCE_INERTIA
    )
    gain = BalancingController(params, BalancingConfig()).gains[axis]
    np.testing.assert_allclose(gain.K, REF_K, rtol=GAIN_RTOL)
    np.testing.assert_allclose(sort_eig(gain.closed_loop_eigenvalues), REF_CLOSED_EIG, atol=EIG_ATOL)


@pytest.mark.parametrize("axis", ["x", "y"])
def test_gain_agrees_with_python_control(axis: str) -> None:
    config = BalancingConfig(q_diag=(2.0, 50.0, 0.5, 3.0), r_weight=0.2)
    gain = BalancingController(PARAMS, config).gains[axis]
    k, s, e = control.lqr(gain.A, gain.B.reshape(4, 1), np.diag(config.q_diag), config.r_weight)
    np.testing.assert_allclose(gain.K, np.asarray(k).ravel(), rtol=1e-8)
    np.testing.assert_allclose(gain.riccati, s, rtol=1e-8)
    np.testing.assert_allclose(sort_eig(gain.closed_loop_eigenvalues), sort_eig(e), atol=1e-8)
    a, _ = PlanarBallbot(PARAMS, axis).linearize()
    np.testing.assert_allclose(gain.A, a, atol=0)


@pytest.fixture(scope="module")
def controller() -> BalancingController:
    return BalancingController(PARAMS)


def random_states(n: int, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).normal(size=(n, 8)) * [1, 1, 0.3, 0.3, 0.05, 0.05, 0.2, 0.2]


def test_balancing_mode_is_the_full_lqr(controller: BalancingController) -> None:
    x = random_states(50)
    hold = np.random.default_rng(1).normal(size=(50, 2))
    tau = controller.torque(x, np.zeros(2), hold)
    for row, axis in enumerate("xy"):
        shifted = x.copy()
        shifted[:, row] -= hold[:, row]
        z = planar_from_full(shifted, R, axis)
        np.testing.assert_allclose(tau[:, row], -z @ controller.gains[axis].K, atol=EXACT_ATOL)


def test_tracking_mode_ignores_position_and_speed(controller: BalancingController) -> None:
    x = random_states(20)
    moved = x.copy()
    moved[:, :4] += np.random.default_rng(2).normal(size=(20, 4))
    ref = np.random.default_rng(3).normal(size=(20, 2)) * 0.03
    np.testing.assert_allclose(controller.torque(x, ref), controller.torque(moved, ref), atol=EXACT_ATOL)


@pytest.mark.parametrize("friction", [False, True], ids=["plain", "friction-compensated"])
def test_numpy_and_casadi_laws_agree(friction: bool) -> None:
    controller = BalancingController(PARAMS, friction=friction)
    x = random_states(30, seed=4)
    ref = np.random.default_rng(5).normal(size=(30, 2)) * 0.05
    hold = np.random.default_rng(6).normal(size=(30, 2))
    fn = controller.torque_function
    for weight, h in ((0.0, None), (1.0, hold)):
        sx = np.asarray(fn(x.T, ref.T, hold.T, weight)).T
        np.testing.assert_allclose(controller.torque(x, ref, h), sx, atol=EXACT_ATOL)


@pytest.mark.parametrize("axis", ["x", "y"])
def test_trim_torque_holds_a_constant_lean(controller: BalancingController, axis: str) -> None:
    plane = PlanarBallbot(PARAMS, axis)
    leans = np.radians([-5.0, -1.0, 0.5, 3.0, 8.0])
    z = np.zeros((5, 4))
    z[:, 1] = leans
    z[:, 2] = np.linspace(-4, 4, 5)  # any ball speed
    zdot = plane.f(z, controller.trim_torque(leans, axis))
    np.testing.assert_allclose(zdot[:, 3], 0.0, atol=EXACT_ATOL)
    # and the law itself returns exactly the trim torque at the reference
    model = Ballbot3D(PARAMS)
    x = np.zeros((5, 8))
    lean_index, ref_index = (5, 1) if axis == "x" else (4, 0)
    x[:, lean_index] = leans
    ref = np.zeros((5, 2))
    ref[:, ref_index] = leans
    tau = controller.torque(x, ref)
    xdot = model.f(x, tau)
    np.testing.assert_allclose(xdot[:, 7 if axis == "x" else 6], 0.0, atol=EXACT_ATOL)
    accel = xdot[:, 2 if axis == "x" else 3]
    a, b, _ = PARAMS.planar_constants(axis)
    np.testing.assert_allclose(accel, PARAMS.gravity_m_s2 * b * np.sin(leans) / (a + b * np.cos(leans)), rtol=1e-9)


def test_vectorised_shapes_and_limit() -> None:
    limited = BalancingController(PARAMS, BalancingConfig(torque_limit_nm=5.0))
    x = random_states(24).reshape(2, 3, 4, 8) * 10
    tau = limited.torque(x, np.zeros(2), np.zeros(2))
    assert tau.shape == (2, 3, 4, 2)
    assert np.abs(tau).max() <= 5.0
    np.testing.assert_allclose(limited.torque(x[1, 2, 3]), limited.torque(x)[1, 2, 3], atol=0)


def test_config_section_validation() -> None:
    cfg = parse_section(BalancingConfig, {"q_diag": [1, 10, 1, 1], "r_weight": 0.5}, source="c.yaml", path="balancing")
    assert cfg.q_diag == (1.0, 10.0, 1.0, 1.0)
    with pytest.raises(ConfigError, match="balancing.r_weight"):
        parse_section(BalancingConfig, {"r_weight": 0}, source="c.yaml", path="balancing")
    with pytest.raises(ConfigError, match="q_diag"):
        parse_section(BalancingConfig, {"q_diag": [0, 0, 0, 0]}, source="c.yaml", path="balancing")
    with pytest.raises(ConfigError, match="exactly 4"):
        parse_section(BalancingConfig, {"q_diag": [1, 1]}, source="c.yaml", path="balancing")
