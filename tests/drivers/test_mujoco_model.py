"""The MuJoCo ballbot against the project's Lagrangian model: parameters, linearisation, falling time.

The Lagrangian models (:mod:`ballbotnav.model.planar`, :mod:`ballbotnav.model.dynamics3d`)
are the independent reference: they are derived from the energies by CasADi,
the MuJoCo model is the engine's own multibody dynamics with a soft rolling
contact. Without control and joint friction both must describe the same robot.
"""

from __future__ import annotations

import math
import sys

import numpy as np
import pytest
import scipy.integrate
import scipy.linalg

from ballbotnav.drivers.mujoco_model import (
    MujocoConfig,
    body_world_omega,
    heading,
    lean_from_axis,
    lean_rotation,
    mjcf,
)
from ballbotnav.errors import DriverError
from ballbotnav.model.dynamics3d import Ballbot3D
from ballbotnav.model.params import BallbotParams
from ballbotnav.model.planar import PlanarBallbot, full_from_planar, planar_from_full

PARAMS = BallbotParams()
R = PARAMS.ball_radius_m

TRANSITION_HORIZON_S = 0.02
"""Horizon of the finite-difference transition map (10 inner periods)."""
STATE_STEP = 1e-4
"""Central-difference step on the planar state (rad, rad/s)."""
TORQUE_STEP_NM = 1e-2
"""Central-difference step on the drive torque (N·m)."""
TRANSITION_RTOL = 5e-3
"""MuJoCo's transition map is within 0.5 % (Frobenius) of the planar linearisation's (measured 0.11 %)."""
INPUT_RTOL = 5e-3
"""Same for the input column (measured 0.04 %)."""
UNSTABLE_POLE_RTOL = 0.02
"""The falling pole from MuJoCo's map within 2 % of the planar model's (measured 0.9 %)."""
FALL_TIME_RTOL = 0.01
"""Falling time from a small lean within 1 % of the 3D Lagrangian model's."""
FALL_START_RAD = math.radians(1.0)
FALL_END_RAD = math.radians(10.0)
STATE_MAP_TOL = 1e-10
MASS_RTOL = 1e-12


def _zoh(axis: str, horizon: float) -> tuple[np.ndarray, np.ndarray]:
    a, b = PlanarBallbot(PARAMS, axis).linearize()  # type: ignore[arg-type]
    block = np.zeros((5, 5))
    block[:4, :4], block[:4, 4] = a, b
    e = scipy.linalg.expm(block * horizon)
    return e[:4, :4], e[:4, 4]


def _plant():  # type: ignore[no-untyped-def]
    pytest.importorskip("mujoco")
    from ballbotnav.drivers.mujoco_driver import MujocoPlant

    return MujocoPlant(PARAMS, MujocoConfig(), joint_friction=False)


def test_mjcf_carries_the_model_section() -> None:
    mujoco = pytest.importorskip("mujoco")
    model = mujoco.MjModel.from_xml_string(mjcf(PARAMS, MujocoConfig()))
    ball = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "ball")
    body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "body")
    np.testing.assert_allclose(model.body_mass[[ball, body]], [PARAMS.ball_mass_kg, PARAMS.body_mass_kg], rtol=MASS_RTOL)
    np.testing.assert_allclose(model.body_inertia[ball], [PARAMS.ball_inertia_kgm2] * 3, rtol=MASS_RTOL)
    np.testing.assert_allclose(
        model.body_inertia[body],
        [PARAMS.body_inertia_xx_kgm2, PARAMS.body_inertia_yy_kgm2, PARAMS.body_inertia_zz_kgm2], rtol=MASS_RTOL,
    )
    np.testing.assert_allclose(model.body_ipos[body], [0.0, 0.0, PARAMS.com_height_m], rtol=MASS_RTOL)
    floor = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "floor")
    assert model.geom_friction[floor][0] == MujocoConfig().friction
    assert model.geom_condim[floor] == MujocoConfig().condim
    drive = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "drive")
    dof = model.jnt_dofadr[drive]
    np.testing.assert_allclose(model.dof_damping[dof : dof + 3], PARAMS.viscous_friction_nms)
    np.testing.assert_allclose(model.dof_frictionloss[dof : dof + 3], 0.0)  # the tanh law, applied per step
    assert model.nu == 3
    sticking = mujoco.MjModel.from_xml_string(mjcf(PARAMS, MujocoConfig(drive_friction="stiction")))
    np.testing.assert_allclose(sticking.dof_frictionloss[dof : dof + 3], PARAMS.coulomb_friction_nm)


def test_config_rejects_a_contact_stiffer_than_the_time_step() -> None:
    with pytest.raises(ValueError, match="contact_timeconst_s"):
        MujocoConfig(timestep_s=0.002, contact_timeconst_s=0.002)
    with pytest.raises(ValueError, match="timestep_s"):
        MujocoConfig(timestep_s=0.0015).substeps(PARAMS.inner_period_s)
    assert MujocoConfig().substeps(PARAMS.inner_period_s) == 2


@pytest.mark.parametrize("yaw", [0.0, 0.7, -2.5])
def test_lean_from_the_body_axis_inverts_the_lean_rotation(yaw: float) -> None:
    rng = np.random.default_rng(3)
    for _ in range(20):
        x = np.zeros(8)
        x[4:8] = rng.uniform(-0.3, 0.3, 4)
        rotation = lean_rotation(x[4], x[5], yaw)
        omega = body_world_omega(x)  # a yaw about the world vertical leaves the world rates as they are
        np.testing.assert_allclose(lean_from_axis(rotation[:, 2], omega), x[4:8], atol=STATE_MAP_TOL)
        assert heading(rotation) == pytest.approx(yaw, abs=STATE_MAP_TOL)


def test_the_plant_reads_back_the_state_it_was_given() -> None:
    plant = _plant()
    rng = np.random.default_rng(4)
    for _ in range(10):
        x = np.concatenate([rng.uniform(-3, 3, 2), rng.uniform(-1, 1, 2), rng.uniform(-0.2, 0.2, 4)])
        yaw = float(rng.uniform(-3, 3))
        plant.set_state(x, yaw)
        np.testing.assert_allclose(plant.full_state(), x, atol=STATE_MAP_TOL)
        assert plant.yaw() == pytest.approx(yaw, abs=STATE_MAP_TOL)
        np.testing.assert_allclose(plant.slip_velocity(), 0.0, atol=STATE_MAP_TOL)  # placed rolling


@pytest.mark.parametrize("axis", ["x", "y"])
def test_linearisation_about_upright_matches_the_planar_model(axis: str) -> None:
    """Finite differences of MuJoCo's map over 20 ms against ``expm`` of the planar (A, B)."""
    plant = _plant()
    steps = int(round(TRANSITION_HORIZON_S / plant.config.timestep_s))
    row = 0 if axis == "x" else 1

    def flow(z: np.ndarray, torque: float) -> np.ndarray:
        plant.set_state(full_from_planar(z, R, axis))  # type: ignore[arg-type]
        u = np.zeros(2)
        u[row] = torque
        plant.step(u, 0.0, np.zeros(2), steps)
        return planar_from_full(plant.full_state(), R, axis)  # type: ignore[arg-type]

    basis = np.eye(4) * STATE_STEP
    transition = np.column_stack([(flow(e, 0.0) - flow(-e, 0.0)) / (2 * STATE_STEP) for e in basis])
    column = (flow(np.zeros(4), TORQUE_STEP_NM) - flow(np.zeros(4), -TORQUE_STEP_NM)) / (2 * TORQUE_STEP_NM)
    phi, gamma = _zoh(axis, TRANSITION_HORIZON_S)
    assert np.linalg.norm(transition - phi) <= TRANSITION_RTOL * np.linalg.norm(phi)
    assert np.linalg.norm(column - gamma) <= INPUT_RTOL * np.linalg.norm(gamma)
    pole = np.log(np.abs(np.linalg.eigvals(transition))).max() / TRANSITION_HORIZON_S
    a, _ = PlanarBallbot(PARAMS, axis).linearize()  # type: ignore[arg-type]
    np.testing.assert_allclose(pole, np.linalg.eigvals(a).real.max(), rtol=UNSTABLE_POLE_RTOL)


def _lagrangian_fall_time(x0: np.ndarray) -> float:
    model = Ballbot3D(PARAMS)

    def leaned(_t: float, x: np.ndarray) -> float:
        return float(np.hypot(x[4], x[5]) - FALL_END_RAD)

    leaned.terminal = True  # type: ignore[attr-defined]
    solution = scipy.integrate.solve_ivp(
        lambda _t, x: model.f(x, np.zeros(2)), (0.0, 5.0), x0, events=leaned, rtol=1e-10, atol=1e-12
    )
    return float(solution.t_events[0][0])


@pytest.mark.parametrize("lean", [(0.0, 1.0), (1.0, 0.0), (-0.7071, 0.7071)])
def test_falling_time_from_a_small_lean_matches_the_lagrangian_model(lean: tuple[float, float]) -> None:
    plant = _plant()
    x0 = np.zeros(8)
    x0[4:6] = np.asarray(lean) * FALL_START_RAD
    expected = _lagrangian_fall_time(x0)
    plant.set_state(x0)
    dt = plant.config.timestep_s
    while math.hypot(*plant.full_state()[4:6]) < FALL_END_RAD:
        plant.step(np.zeros(2), 0.0, np.zeros(2), 1)
        assert plant.time_s < 5.0
    np.testing.assert_allclose(plant.time_s, expected, rtol=FALL_TIME_RTOL, atol=dt)


def test_a_missing_mujoco_is_a_driver_error(monkeypatch: pytest.MonkeyPatch) -> None:
    from ballbotnav.drivers.mujoco_driver import import_mujoco

    monkeypatch.setitem(sys.modules, "mujoco", None)
    with pytest.raises(DriverError, match=r"pip install -e '\.\[mujoco\]'"):
        import_mujoco()
