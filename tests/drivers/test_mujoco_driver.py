"""The mujoco driver: the sim driver's interface and robot on MuJoCo physics.

References: the sim driver on the Lagrangian model (same balancing loop, same
config), the linearised steady-lean acceleration of docs/method.md §2.2, and
conservation of angular momentum about the vertical for the yaw drive.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import reference_numbers as ref

from ballbotnav.control.settings import SensorNoise
from ballbotnav.drivers.mujoco_model import MujocoConfig
from ballbotnav.drivers.settings import PlantConfig, ScriptedForce, SimDriverConfig
from ballbotnav.drivers.sim import SimDriver
from ballbotnav.errors import DriverError
from ballbotnav.model.params import BallbotParams
from ballbotnav.runtime.driver import Driver, DriverMode

pytest.importorskip("mujoco")

from ballbotnav.drivers.mujoco_driver import MujocoDriver  # noqa: E402  (after the skip)

PARAMS = BallbotParams()
START_LEAN_RAD = math.radians(2.0)
SIM_TO_SIM_POSITION_TOL_M = 2e-3
"""Balancing from a 2° lean, MuJoCo and the Lagrangian model stay within 2 mm (measured 0.7 mm over 2 s)."""
SIM_TO_SIM_LEAN_TOL_RAD = math.radians(0.05)
"""... and within 0.05° of lean (measured 0.007°)."""
HOLD_TOL_M = 0.01
AT_REST_TOL = 2e-3  # m/s, rad/s
LEAN_ACCEL_RTOL = 0.03
"""A steady 1° lean accelerates the ball within 3 % of the linearisation (slip and 3D coupling)."""
ROLLING_SLIP_TOL_M_S = 0.01
"""On the default floor (mu = 1) the contact slides at most 1 cm/s while the robot accelerates."""
SLIPPING_MIN_M_S = 0.5
"""On ice (mu = 0.02) the same lean makes the ball spin through: more than 0.5 m/s of slip."""
FRICTION_USE_RTOL = 0.02
"""Contact force ratio against the measured acceleration over g (finite differences of the speed)."""
STICK_SLIP_MIN_M = 0.04
"""With stiction the robot rocks through more than 4 cm where it should rest (measured 8 cm peak to peak)."""
YAW_HOLD_TOL_RAD = math.radians(1.0)
YAW_KICK_RAD_S = 1.0


def mujoco_driver(plant: PlantConfig | None = None, mujoco: MujocoConfig | None = None, **kw: object) -> MujocoDriver:
    return MujocoDriver(PARAMS, config=SimDriverConfig(plant=plant or PlantConfig()), mujoco=mujoco, **kw)  # type: ignore[arg-type]


def ticks(driver: SimDriver, n: int, lean: tuple[float, float] | None = None) -> np.ndarray:
    states = []
    for _ in range(n):
        if lean is not None:
            driver.send_lean_reference(np.asarray(lean))
        states.append(driver.wait_next_tick().full_state)
    return np.array(states)


def test_mujoco_driver_is_a_driver_and_a_context_manager() -> None:
    driver = mujoco_driver()
    assert isinstance(driver, Driver)
    assert driver.period_s == pytest.approx(0.01)
    assert driver.read_state().mode is DriverMode.BALANCE
    with driver as entered:
        assert entered is driver
    with pytest.raises(DriverError, match="mujoco driver: used after close"):
        driver.read_state()


@pytest.mark.parametrize("friction", [False, True])
def test_balancing_matches_the_sim_driver(friction: bool) -> None:
    """Same loop, same start: MuJoCo and the Lagrangian model trace the same recovery from a 2° lean."""
    x0 = np.zeros(8)
    x0[5] = START_LEAN_RAD
    plant = PlantConfig(friction=friction)
    lagrangian = ticks(SimDriver(PARAMS, config=SimDriverConfig(plant=plant), initial_state=x0), 200)
    mujoco = ticks(mujoco_driver(plant, initial_state=x0), 200)
    assert np.abs(mujoco[:, :2] - lagrangian[:, :2]).max() < SIM_TO_SIM_POSITION_TOL_M
    assert np.abs(mujoco[:, 4:6] - lagrangian[:, 4:6]).max() < SIM_TO_SIM_LEAN_TOL_RAD


@pytest.mark.parametrize("heading_deg", [90.0, -30.0])
def test_a_turned_robot_tracks_leans_in_map_axes(heading_deg: float) -> None:
    """The loop runs in the robot's own axes (drive, friction, sensors) and the result is the same on the map."""
    lean = (math.radians(2.0), math.radians(-1.0))
    plant = PlantConfig()
    lagrangian = SimDriver(PARAMS, config=SimDriverConfig(plant=plant))
    turned = mujoco_driver(plant, MujocoConfig(start_heading_deg=heading_deg))
    for driver in (lagrangian, turned):
        assert driver.set_mode(DriverMode.NAVIGATE)
    expected, states = ticks(lagrangian, 150, lean), ticks(turned, 150, lean)
    assert np.abs(states[:, :2] - expected[:, :2]).max() < SIM_TO_SIM_POSITION_TOL_M
    assert np.abs(states[:, 4:6] - expected[:, 4:6]).max() < SIM_TO_SIM_LEAN_TOL_RAD
    assert abs(turned.robot.yaw) < YAW_HOLD_TOL_RAD


def test_balance_mode_comes_back_to_rest_at_the_hold_position() -> None:
    x0 = np.zeros(8)
    x0[0], x0[4] = 1.0, START_LEAN_RAD
    states = ticks(mujoco_driver(initial_state=x0), 1000)
    np.testing.assert_allclose(states[-1, :2], [1.0, 0.0], atol=HOLD_TOL_M)
    np.testing.assert_allclose(states[-1, 2:], 0.0, atol=AT_REST_TOL)


def test_a_steady_lean_accelerates_the_ball_as_linearised() -> None:
    driver = mujoco_driver()
    assert driver.set_mode(DriverMode.NAVIGATE)
    lean = math.radians(1.0)
    states = ticks(driver, 150, (0.0, lean))
    accel = (states[-1, 2] - states[-51, 2]) / 0.5
    np.testing.assert_allclose(accel, ref.LEAN_ACCELERATION_PER_RAD * lean, rtol=LEAN_ACCEL_RTOL)
    assert driver.robot.slip.max_slip_m_s < ROLLING_SLIP_TOL_M_S


def test_on_ice_the_ball_slips_and_the_robot_falls() -> None:
    """With little friction the drive spins the ball through instead of rolling it: a fall, frozen in STOP."""
    driver = mujoco_driver(mujoco=MujocoConfig(friction=0.02))
    assert driver.set_mode(DriverMode.NAVIGATE)
    states = ticks(driver, 200, (0.0, math.radians(5.0)))
    slip = driver.robot.slip
    assert slip.max_slip_m_s > SLIPPING_MIN_M_S
    assert slip.slip_distance_m > 0.1 * slip.travel_m
    assert driver.robot.fallen
    last = driver.read_state()
    assert last.mode is DriverMode.STOP and "TILT_LIMIT" in last.faults
    assert not driver.set_mode(DriverMode.NAVIGATE)
    assert np.all(np.isfinite(states))


def test_the_yaw_drive_holds_the_start_heading() -> None:
    driver = mujoco_driver()
    physics = driver.robot.physics
    physics.data.qvel[8] += YAW_KICK_RAD_S  # the body turns about its axis relative to the ball
    import mujoco

    mujoco.mj_forward(physics.model, physics.data)
    peak = 0.0
    for _ in range(300):
        driver.wait_next_tick()
        peak = max(peak, abs(driver.robot.yaw))
    assert peak > math.radians(2.0)  # the kick turned it
    assert abs(driver.robot.yaw) < YAW_HOLD_TOL_RAD


def test_without_torsional_contact_friction_the_yaw_drive_cannot_hold_the_heading() -> None:
    """condim 3: the ball spins freely on the floor, so the yaw drive only trades spin with it."""
    driver = mujoco_driver(mujoco=MujocoConfig(condim=3))
    physics = driver.robot.physics
    physics.data.qvel[8] += YAW_KICK_RAD_S
    import mujoco

    mujoco.mj_forward(physics.model, physics.data)
    ticks(driver, 300)
    assert abs(driver.robot.yaw) > YAW_HOLD_TOL_RAD


def test_a_push_is_recovered_and_a_shove_topples_it() -> None:
    push = ScriptedForce(start_s=0.5, duration_s=0.2, force_xy=(40.0, 0.0))
    states = ticks(mujoco_driver(PlantConfig(forces=(push,))), 300)
    peak = np.degrees(np.hypot(states[:, 4], states[:, 5])).max()
    assert 0.5 < peak < PARAMS.balancing_lean_limit_deg
    shove = ScriptedForce(start_s=0.5, duration_s=0.5, force_xy=(0.0, 1000.0))  # topples the Lagrangian model too
    plant = PlantConfig(forces=(shove,))
    lagrangian = SimDriver(PARAMS, config=SimDriverConfig(plant=plant))
    driver = mujoco_driver(plant)
    ticks(lagrangian, 300)
    ticks(driver, 300)
    assert lagrangian.robot.fallen
    assert driver.robot.fallen and driver.read_state().mode is DriverMode.STOP


def test_noise_is_seeded() -> None:
    noise = SensorNoise(shape_std=(1e-3, 1e-3, 1e-2, 1e-2))
    runs = [ticks(mujoco_driver(PlantConfig(noise=noise, seed=seed)), 20) for seed in (1, 1, 2)]
    np.testing.assert_array_equal(runs[0], runs[1])
    assert not np.array_equal(runs[0], runs[2])


def test_watchdog_and_mode_rules_are_the_sim_drivers() -> None:
    driver = MujocoDriver(PARAMS, config=dataclasses.replace(SimDriverConfig(), watchdog_s=0.05))
    assert driver.set_mode(DriverMode.NAVIGATE)
    ticks(driver, 10)
    state = driver.read_state()
    assert state.mode is DriverMode.BALANCE and "WATCHDOG" in state.faults
    assert driver.set_mode(DriverMode.STOP)
    assert not driver.set_mode(DriverMode.NAVIGATE)


def test_the_friction_used_is_the_push_that_accelerates_the_robot() -> None:
    """The floor's push is the robot's momentum rate, m_w a_ball + m_b a_com: mu used is that over the weight."""
    driver = mujoco_driver(PlantConfig(friction=False))
    assert driver.set_mode(DriverMode.NAVIGATE)
    states = ticks(driver, 150, (0.0, math.radians(2.0)))
    com_x = states[:, 0] + PARAMS.com_height_m * np.sin(states[:, 5])  # roll stays zero
    ball_accel = np.gradient(states[:, 2], driver.period_s)
    com_accel = np.gradient(np.gradient(com_x, driver.period_s), driver.period_s)
    push = PARAMS.ball_mass_kg * ball_accel + PARAMS.body_mass_kg * com_accel
    expected = np.abs(push) / (PARAMS.total_mass_kg * PARAMS.gravity_m_s2)
    use = driver.robot.slip.friction_use[1:]  # sample k is the state after tick k
    np.testing.assert_allclose(use[50:-2], expected[50:-2], rtol=FRICTION_USE_RTOL)


def test_sticking_drive_friction_makes_the_balancing_loop_limit_cycle() -> None:
    """MuJoCo's dry friction sticks at zero speed, which the loop's tanh feed-forward cannot cancel."""
    x0 = np.zeros(8)
    x0[5] = START_LEAN_RAD
    smooth = ticks(mujoco_driver(initial_state=x0), 1000)[500:]
    sticking = ticks(mujoco_driver(mujoco=MujocoConfig(drive_friction="stiction"), initial_state=x0), 1000)[500:]
    assert np.ptp(smooth[:, 0]) < HOLD_TOL_M  # the model's law: it comes to rest
    assert np.ptp(sticking[:, 0]) > STICK_SLIP_MIN_M  # stick-slip: it keeps rocking
    assert np.degrees(np.ptp(sticking[:, 5])) > 1.0


def test_obstacles_are_perceived_as_by_the_sim_driver() -> None:
    from ballbotnav.maps.obstacles import Obstacle

    obstacle = Obstacle.parse("0.05:1,0:0.2:0.5,0")  # appears at 0.05 s at (1, 0), moving at 0.5 m/s along x
    lagrangian = SimDriver(PARAMS, obstacles=(obstacle,))
    driver = MujocoDriver(PARAMS, obstacles=(obstacle,))
    assert driver.read_state().obstacles == ()
    for robot in (lagrangian, driver):
        ticks(robot, 20)
    seen, expected = driver.read_state().obstacles, lagrangian.read_state().obstacles
    assert len(seen) == 1 and seen[0].center == pytest.approx(expected[0].center)
    assert seen[0].center[0] == pytest.approx(1.0 + 0.5 * (0.2 - 0.05))
