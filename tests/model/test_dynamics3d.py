"""3D model: reduction to the planar model, linearisation, residual, energy, vectorisation."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from ballbotnav.model.dynamics3d import Ballbot3D
from ballbotnav.model.integrate import rk4_function
from ballbotnav.model.params import BallbotParams
from ballbotnav.model.planar import PlanarBallbot, full_from_planar

REDUCTION_ATOL = 1e-9  # same accelerations as the planar model
LINEAR_ATOL = 1e-9
RESIDUAL_ATOL = 1e-9  # N·m, residual along the model's own accelerations
ENERGY_RTOL = 1e-6  # over 10 s with no input and no friction
ENERGY_DT = 2e-4  # "fine step" for the energy check
FD_STEP = 1e-6
FD_ATOL = 1e-5

PARAMS = BallbotParams()
R = PARAMS.ball_radius_m


@pytest.fixture(scope="module")
def model() -> Ballbot3D:
    return Ballbot3D(PARAMS)


@pytest.fixture(scope="module")
def rough() -> Ballbot3D:
    return Ballbot3D(PARAMS, friction=True)


def random_states(rng: np.random.Generator, n: int, lean: float = 0.6) -> np.ndarray:
    return rng.normal(size=(n, 8)) * [3, 3, 1, 1, lean, lean, 2, 2]


@pytest.mark.parametrize("axis", ["x", "y"])
@pytest.mark.parametrize("friction", [False, True], ids=["frictionless", "friction"])
def test_single_axis_motion_reduces_to_planar(axis: str, friction: bool) -> None:
    model = Ballbot3D(PARAMS, friction=friction)
    plane = PlanarBallbot(PARAMS, axis, friction=friction)
    rng = np.random.default_rng(11)
    z = rng.normal(size=(300, 4)) * [5.0, 0.7, 5.0, 3.0]
    tau = rng.normal(size=300) * 30
    x = full_from_planar(z, R, axis)
    u = np.zeros((300, 2))
    u[:, 0 if axis == "x" else 1] = tau
    xdot = model.f(x, u)
    if axis == "x":
        acc = np.stack([xdot[:, 2] / R - xdot[:, 7], xdot[:, 7]], axis=-1)
        other = xdot[:, [1, 3, 4, 6]]
    else:
        acc = np.stack([xdot[:, 3] / R - xdot[:, 6], xdot[:, 6]], axis=-1)
        other = xdot[:, [0, 2, 5, 7]]
    np.testing.assert_allclose(acc, plane.f(z, tau)[:, 2:], atol=REDUCTION_ATOL, rtol=0)
    np.testing.assert_allclose(other, 0.0, atol=REDUCTION_ATOL)


def planar_projection(axis: str) -> np.ndarray:
    """z = P x for the planar state of ``axis`` (linear in x)."""
    p = np.zeros((4, 8))
    pos, vel, lean, rate = (0, 2, 5, 7) if axis == "x" else (1, 3, 4, 6)
    p[0, pos], p[0, lean] = 1 / R, -1
    p[1, lean] = 1
    p[2, vel], p[2, rate] = 1 / R, -1
    p[3, rate] = 1
    return p


@pytest.mark.parametrize("axis", ["x", "y"])
def test_linearisation_at_rest_equals_planar(model: Ballbot3D, axis: str) -> None:
    a3, b3 = model.linearize()
    ap, bp = PlanarBallbot(PARAMS, axis).linearize()
    proj = planar_projection(axis)
    np.testing.assert_allclose(proj @ a3, ap @ proj, atol=LINEAR_ATOL)
    column = 0 if axis == "x" else 1
    np.testing.assert_allclose(proj @ b3[:, column], bp, atol=LINEAR_ATOL)
    np.testing.assert_allclose(proj @ b3[:, 1 - column], 0.0, atol=LINEAR_ATOL)


def test_linearisation_matches_finite_differences(model: Ballbot3D) -> None:
    rng = np.random.default_rng(5)
    x0, u0 = random_states(rng, 1, lean=0.2)[0], rng.normal(size=2)
    a, b = model.linearize(x0, u0)
    eye8, eye2 = np.eye(8), np.eye(2)
    fd_a = np.stack(
        [(model.f(x0 + FD_STEP * e, u0) - model.f(x0 - FD_STEP * e, u0)) / (2 * FD_STEP) for e in eye8], axis=1
    )
    fd_b = np.stack(
        [(model.f(x0, u0 + FD_STEP * e) - model.f(x0, u0 - FD_STEP * e)) / (2 * FD_STEP) for e in eye2], axis=1
    )
    np.testing.assert_allclose(a, fd_a, atol=FD_ATOL)
    np.testing.assert_allclose(b, fd_b, atol=FD_ATOL)


@pytest.mark.parametrize("which", ["frictionless", "friction"])
def test_shape_residual_vanishes_on_the_dynamics(model: Ballbot3D, rough: Ballbot3D, which: str) -> None:
    m = model if which == "frictionless" else rough
    rng = np.random.default_rng(7)
    x = random_states(rng, 200)
    u = rng.normal(size=(200, 2)) * 30
    np.testing.assert_allclose(m.residual(x, m.f(x, u)), 0.0, atol=RESIDUAL_ATOL)
    # and is the same Function usable symbolically
    xs = ca.SX.sym("x", 8)
    us = ca.SX.sym("u", 2)
    expr = m.shape_residual(xs, m.ode(xs, us))
    assert ca.Function("chk", [xs, us], [expr])(x[0], u[0]).full() == pytest.approx(np.zeros((2, 1)), abs=RESIDUAL_ATOL)


def test_shape_residual_is_the_planar_constraint_row(model: Ballbot3D) -> None:
    """For single-axis motion the pitch row is the unactuated row of docs/method.md §2.2, at any accelerations."""
    a, b, c = PARAMS.planar_constants("x")
    g = PARAMS.gravity_m_s2
    rng = np.random.default_rng(9)
    x = np.zeros((100, 8))
    x[:, [0, 2, 5, 7]] = rng.normal(size=(100, 4)) * [1, 1, 0.5, 2]
    xdot = np.zeros((100, 8))
    xdot[:, [2, 7]] = rng.normal(size=(100, 2)) * 5
    phi, phid = x[:, 5], x[:, 7]
    psidd, phidd = xdot[:, 2] / R, xdot[:, 7]
    expected = (a + b * np.cos(phi)) * psidd + (c + b * np.cos(phi)) * phidd - b * np.sin(phi) * phid**2 - (
        b * g / R
    ) * np.sin(phi)
    res = model.residual(x, xdot)
    np.testing.assert_allclose(res[:, 1], expected, atol=RESIDUAL_ATOL)
    np.testing.assert_allclose(res[:, 0], 0.0, atol=RESIDUAL_ATOL)
    assert model.gravity_torque_scale == pytest.approx(PARAMS.body_mass_kg * g * PARAMS.com_height_m)


def test_energy_is_conserved_without_input_or_friction(model: Ballbot3D) -> None:
    steps_per_call = 500
    step = rk4_function(model.ode, ENERGY_DT, steps_per_call)
    x = np.array([0.0, 0.0, 0.1, -0.05, 0.02, 0.03, 0.1, -0.1])
    e0 = float(model.energy(x))
    energies = []
    for _ in range(int(round(10.0 / (ENERGY_DT * steps_per_call)))):
        x = np.asarray(step(x, np.zeros(2))).ravel()
        energies.append(float(model.energy(x)))
    assert np.degrees(np.abs(x[4:6])).max() > 20  # the robot really fell and swung
    np.testing.assert_allclose(energies, e0, rtol=ENERGY_RTOL)


def test_friction_dissipates_energy(rough: Ballbot3D) -> None:
    rng = np.random.default_rng(2)
    x = random_states(rng, 50, lean=0.3)
    xdot = rough.f(x, np.zeros(2))
    # dE/dt = grad E . xdot must be <= 0 with friction and no input
    eps = 1e-6
    grad = np.stack([(rough.energy(x + eps * e) - rough.energy(x - eps * e)) / (2 * eps) for e in np.eye(8)], -1)
    assert np.all(np.sum(grad * xdot, axis=-1) <= 1e-6)


def test_mass_matrix_symmetric_positive_definite(model: Ballbot3D) -> None:
    rng = np.random.default_rng(4)
    for q in rng.normal(size=(20, 4)):
        m = np.asarray(model.mass_matrix(q))
        np.testing.assert_allclose(m, m.T, atol=1e-12)
        assert np.linalg.eigvalsh(m).min() > 0


def test_vectorised_evaluation_matches_single(model: Ballbot3D) -> None:
    rng = np.random.default_rng(8)
    x = random_states(rng, 12).reshape(3, 4, 8)
    u = rng.normal(size=(3, 4, 2))
    out = model.f(x, u)
    assert out.shape == (3, 4, 8)
    np.testing.assert_allclose(out[1, 2], model.f(x[1, 2], u[1, 2]), atol=0)
    np.testing.assert_allclose(model.f(x, np.zeros(2))[0, 0], model.f(x[0, 0], [0.0, 0.0]), atol=0)
    assert model.energy(x).shape == (3, 4)
    assert model.residual(x, out).shape == (3, 4, 2)
    with pytest.raises(ValueError, match=r"\(\.\.\., 8\)"):
        model.f(np.zeros(7), np.zeros(2))


def test_push_force_enters_through_the_com(model: Ballbot3D) -> None:
    """A force at the COM does virtual work F . d(com): compare with the power balance."""
    rng = np.random.default_rng(6)
    x = random_states(rng, 1, lean=0.3)[0]
    force = np.array([15.0, -7.0])
    eps = 1e-6
    com = lambda s: np.asarray(model.com_position(s)).ravel()  # noqa: E731
    com_velocity = sum(
        (com(x + eps * np.eye(8)[i]) - com(x - eps * np.eye(8)[i])) / (2 * eps) * x[j]
        for i, j in ((0, 2), (1, 3), (4, 6), (5, 7))
    )
    grad = np.array([(model.energy(x + eps * e) - model.energy(x - eps * e)) / (2 * eps) for e in np.eye(8)])
    power = grad @ model.f(x, np.zeros(2), force)
    assert power == pytest.approx(force @ com_velocity[:2], abs=1e-4)


def test_body_kinematics_by_finite_differences(model: Ballbot3D) -> None:
    """skew(omega_body) = R^T dR/dt, and the lean directions follow the conventions."""
    rng = np.random.default_rng(13)
    eps = 1e-6
    for x in random_states(rng, 10):
        rates = np.zeros(8)
        rates[[0, 1, 4, 5]] = x[[2, 3, 6, 7]]
        rot = lambda s: np.asarray(model.body_rotation(s))  # noqa: E731
        rdot = (rot(x + eps * rates) - rot(x - eps * rates)) / (2 * eps)
        skew = rot(x).T @ rdot
        omega = np.asarray(model.body_angular_velocity(x)).ravel()
        np.testing.assert_allclose([skew[2, 1], skew[0, 2], skew[1, 0]], omega, atol=1e-7)
        np.testing.assert_allclose(skew, -skew.T, atol=1e-7)
    lean = np.zeros(8)
    lean[5] = 0.1  # pitch leans towards +x
    assert np.asarray(model.com_position(lean)).ravel()[0] > 0
    lean[[4, 5]] = [0.1, 0.0]  # roll leans towards +y
    assert np.asarray(model.com_position(lean)).ravel()[1] > 0
