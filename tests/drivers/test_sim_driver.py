"""The driver interface and the sim driver: modes, lean tracking, holding, pushes, drags, noise."""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np
import pytest
import reference_numbers as ref

from ballbotnav.config import parse_section
from ballbotnav.control.settings import SensorNoise
from ballbotnav.drivers.settings import PlantConfig, ScriptedForce, SimDriverConfig
from ballbotnav.drivers.sim import SimDriver
from ballbotnav.errors import ConfigError, DriverError
from ballbotnav.model.params import BallbotParams
from ballbotnav.runtime.driver import Driver, DriverMode, RobotState, as_lean

PARAMS = BallbotParams()
LEAN_ACCEL_PER_RAD = ref.LEAN_ACCELERATION_PER_RAD  # m/s^2 per rad of steady lean (docs/method.md §2.2, linearised)
LEAN_ACCEL_RTOL = 0.02  # the 3D model at 1 degree is within 2 % of the linearisation
UPRIGHT_TOL_RAD = math.radians(0.05)
AT_REST_TOL = 2e-3  # m/s, rad/s
HOLD_TOL_M = 0.01
FORCE_INTEGRAL_RTOL = 1e-12
NOISE_STD_RTOL = 0.1  # sample std of 500 draws within 10 %


def sim(**config: object) -> SimDriver:
    plant = config.pop("plant", PlantConfig())
    return SimDriver(PARAMS, config=SimDriverConfig(plant=plant, **config))  # type: ignore[arg-type]


def ticks(driver: SimDriver, n: int, lean: tuple[float, float] | None = None) -> list[RobotState]:
    states = []
    for _ in range(n):
        if lean is not None:
            driver.send_lean_reference(np.asarray(lean))
        states.append(driver.wait_next_tick())
    return states


# --------------------------------------------------------------------------- interface


def test_robot_state_is_immutable_and_checked() -> None:
    state = RobotState(1.0, [1, 2, 3, 4], [0.1, 0.2, 0.3, 0.4], DriverMode.NAVIGATE)
    np.testing.assert_array_equal(state.full_state, [1, 2, 3, 4, 0.1, 0.2, 0.3, 0.4])
    np.testing.assert_array_equal(state.lean, [0.1, 0.2])
    assert state.navigating and state.link_ok and state.faults == frozenset()
    with pytest.raises(ValueError):
        state.position[0] = 5.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        state.time_s = 2.0  # type: ignore[misc]
    assert not dataclasses.replace(state, link_ok=False).navigating
    assert not dataclasses.replace(state, mode=DriverMode.BALANCE).navigating
    with pytest.raises(ValueError, match="position"):
        RobotState(0.0, [1, 2, 3], [0, 0, 0, 0], DriverMode.STOP)
    with pytest.raises(ValueError, match="shape"):
        RobotState(0.0, [0, 0, 0, 0], [0, 0, math.nan, 0], DriverMode.STOP)
    with pytest.raises(ValueError, match="mode"):
        RobotState(0.0, [0, 0, 0, 0], [0, 0, 0, 0], "navigate")  # type: ignore[arg-type]


def test_as_lean_checks_shape_and_finiteness() -> None:
    np.testing.assert_array_equal(as_lean((0.1, -0.2)), [0.1, -0.2])
    for bad in ([0.1], [0.1, 0.2, 0.3], [math.inf, 0.0]):
        with pytest.raises(ValueError, match="lean reference"):
            as_lean(bad)


def test_sim_driver_is_a_driver_and_a_context_manager() -> None:
    driver = sim()
    assert isinstance(driver, Driver)
    assert driver.period_s == pytest.approx(0.01)
    with driver as entered:
        assert entered is driver
    with pytest.raises(DriverError, match="after close"):
        driver.read_state()


# --------------------------------------------------------------------------- modes and motion


def test_starts_balancing_at_rest_and_stays_exactly_there() -> None:
    driver = sim()
    state = driver.read_state()
    assert state.mode is DriverMode.BALANCE and state.time_s == 0.0
    last = ticks(driver, 100)[-1]
    assert last.time_s == pytest.approx(1.0)
    np.testing.assert_array_equal(last.full_state, np.zeros(8))


def test_steady_pitch_accelerates_towards_plus_x_at_the_reference_rate() -> None:
    driver = sim()
    assert driver.set_mode(DriverMode.NAVIGATE)
    lean = math.radians(1.0)
    states = ticks(driver, 300, lean=(0.0, lean))
    v = np.array([s.position[2] for s in states])
    accel = (v[-1] - v[-101]) / 1.0  # the last second, after the lean settled
    assert accel == pytest.approx(LEAN_ACCEL_PER_RAD * lean, rel=LEAN_ACCEL_RTOL)
    assert states[-1].shape[1] == pytest.approx(lean, abs=math.radians(0.01))
    assert abs(states[-1].position[1]) < 1e-9 and abs(states[-1].position[3]) < 1e-9


def test_steady_roll_accelerates_towards_plus_y() -> None:
    driver = sim()
    driver.set_mode(DriverMode.NAVIGATE)
    last = ticks(driver, 200, lean=(math.radians(1.0), 0.0))[-1]
    assert last.position[3] > 0.1 and last.position[1] > 0.0
    assert abs(last.position[0]) < 1e-9


def test_balance_holds_the_position_where_it_was_entered() -> None:
    driver = sim()
    driver.set_mode(DriverMode.NAVIGATE)
    ticks(driver, 200, lean=(math.radians(-0.5), math.radians(1.0)))
    entered = driver.true_state[:2]
    assert np.hypot(*entered) > 0.05
    assert driver.set_mode(DriverMode.BALANCE)
    np.testing.assert_array_equal(driver.robot.hold_position, entered)
    last = ticks(driver, 1500, lean=(0.0, math.radians(3.0)))[-1]  # leans are ignored while balancing
    np.testing.assert_allclose(last.position[:2], entered, atol=HOLD_TOL_M)
    assert np.abs(last.position[2:]).max() < AT_REST_TOL
    assert np.abs(last.shape).max() < AT_REST_TOL


def test_stop_balances_in_place_and_refuses_navigate() -> None:
    driver = sim()
    driver.set_mode(DriverMode.NAVIGATE)
    ticks(driver, 50, lean=(0.0, math.radians(1.0)))
    assert driver.set_mode(DriverMode.STOP)
    assert not driver.set_mode(DriverMode.NAVIGATE)
    assert driver.read_state().mode is DriverMode.STOP
    last = ticks(driver, 1000)[-1]
    assert np.abs(last.position[2:]).max() < AT_REST_TOL
    assert driver.set_mode(DriverMode.BALANCE) and driver.set_mode(DriverMode.NAVIGATE)


def test_asking_for_the_current_mode_changes_nothing() -> None:
    driver = sim(plant=PlantConfig(initial_state=(1.0, 2.0, 0, 0, 0, 0, 0, 0)))
    assert driver.set_mode(DriverMode.BALANCE)
    np.testing.assert_array_equal(driver.robot.hold_position, [1.0, 2.0])


def test_lean_references_are_clipped_to_the_robot_limit() -> None:
    driver = sim(plant=PlantConfig(lean_limit_deg=2.0))
    driver.set_mode(DriverMode.NAVIGATE)
    driver.send_lean_reference(np.radians([3.0, 4.0]))
    np.testing.assert_allclose(np.hypot(*driver.robot.lean_reference), math.radians(2.0))
    np.testing.assert_allclose(driver.robot.lean_reference / np.hypot(*driver.robot.lean_reference), [0.6, 0.8])
    assert "LEAN_LIMITED" in driver.read_state().faults
    driver.send_lean_reference(np.radians([0.5, 0.5]))
    assert "LEAN_LIMITED" not in driver.read_state().faults


def test_robots_with_the_same_settings_share_one_compiled_loop_and_stay_independent() -> None:
    first, second = sim(), sim()
    assert first.robot._sim is second.robot._sim  # built once: the CasADi step and the LQR take 0.2 s
    assert sim(plant=PlantConfig(friction=False)).robot._sim is not first.robot._sim
    first.set_mode(DriverMode.NAVIGATE)
    ticks(first, 50, lean=(0.0, math.radians(2.0)))
    ticks(second, 50)
    assert np.hypot(*first.true_state[:2]) > HOLD_TOL_M
    np.testing.assert_array_equal(second.true_state, np.zeros(8))


def test_watchdog_falls_back_to_balance_when_leans_stop() -> None:
    driver = sim()
    driver.set_mode(DriverMode.NAVIGATE)
    ticks(driver, 20, lean=(0.0, math.radians(1.0)))
    states = ticks(driver, 12)  # no lean for 120 ms of simulated time
    modes = [s.mode for s in states]
    assert modes[:9] == [DriverMode.NAVIGATE] * 9 and modes[-1] is DriverMode.BALANCE
    assert "WATCHDOG" in states[-1].faults
    assert driver.set_mode(DriverMode.NAVIGATE)
    assert "WATCHDOG" not in driver.read_state().faults


def test_watchdog_can_be_disabled() -> None:
    driver = sim(watchdog_s=None)
    driver.set_mode(DriverMode.NAVIGATE)
    assert ticks(driver, 50)[-1].mode is DriverMode.NAVIGATE


# --------------------------------------------------------------------------- pushes and drags


def test_scripted_force_profile_integrates_to_its_impulse() -> None:
    dt = 0.002
    t0 = dt * np.arange(2000)
    for force in (
        ScriptedForce(start_s=0.5011, duration_s=0.2, force_xy=(30.0, -10.0)),
        ScriptedForce(kind="drag", start_s=1.0, duration_s=2.0, force_xy=(0.0, 15.0), ramp_s=0.5),
    ):
        mean = force.mean_force(t0, dt)
        np.testing.assert_allclose(mean.sum(axis=0) * dt, force.impulse_ns, rtol=FORCE_INTEGRAL_RTOL, atol=1e-12)
        assert np.all(np.abs(mean) <= np.abs(force.force_xy) + 1e-12)
    ramped = ScriptedForce(start_s=0.0, duration_s=1.0, force_xy=(10.0, 0.0), ramp_s=0.25)
    np.testing.assert_allclose(ramped.mean_force(np.array([0.1249, 0.5]), 0.0002)[:, 0], [5.0, 10.0], rtol=1e-3)
    with pytest.raises(ValueError, match="ramp_s"):
        ScriptedForce(duration_s=1.0, ramp_s=0.6)


def test_push_while_balancing_is_recovered_at_the_hold_position() -> None:
    push = ScriptedForce(start_s=0.5, duration_s=0.2, force_xy=(40.0, -20.0))
    driver = sim(plant=PlantConfig(forces=(push,)))
    states = ticks(driver, 1200)
    peak = max(np.abs(s.shape[:2]).max() for s in states)
    assert peak > math.radians(0.2)
    assert peak < PARAMS.balancing_lean_limit_rad
    np.testing.assert_allclose(states[-1].position[:2], [0.0, 0.0], atol=HOLD_TOL_M)
    assert np.abs(states[-1].shape).max() < AT_REST_TOL


def test_sideways_drag_moves_a_navigating_robot_and_balancing_brings_it_back() -> None:
    drag = ScriptedForce(kind="drag", start_s=0.2, duration_s=1.5, force_xy=(0.0, 25.0), ramp_s=0.3)
    navigating = sim(plant=PlantConfig(forces=(drag,)), watchdog_s=None)
    navigating.set_mode(DriverMode.NAVIGATE)
    moved = ticks(navigating, 200, lean=(0.0, 0.0))[-1]
    assert moved.position[1] > 0.1  # zero lean reference and no position feedback: dragged along +y
    balancing = sim(plant=PlantConfig(forces=(drag,)))
    states = ticks(balancing, 1500)
    assert max(s.position[1] for s in states) > 0.005  # it gave way...
    np.testing.assert_allclose(states[-1].position[:2], [0.0, 0.0], atol=HOLD_TOL_M)  # ...and came back


def test_a_hard_shove_tips_the_robot_and_freezes_the_simulation() -> None:
    shove = ScriptedForce(start_s=0.1, duration_s=0.5, force_xy=(600.0, 0.0))
    driver = sim(plant=PlantConfig(forces=(shove,)))
    last = ticks(driver, 150)[-1]
    assert driver.robot.fallen and last.mode is DriverMode.STOP
    assert "TILT_LIMIT" in last.faults
    assert np.all(np.isfinite(last.full_state))
    assert not driver.set_mode(DriverMode.NAVIGATE)


# --------------------------------------------------------------------------- noise and pacing


NOISY = PlantConfig(noise=SensorNoise(position_std=(0.002, 0.002, 0.01, 0.01), shape_std=(1e-3, 1e-3, 5e-3, 5e-3)))


def test_noise_is_seeded_and_measurements_scatter_around_the_truth() -> None:
    def run(seed: int) -> tuple[np.ndarray, np.ndarray]:
        driver = sim(plant=dataclasses.replace(NOISY, seed=seed))
        measured, true = [], []
        for _ in range(500):
            measured.append(driver.wait_next_tick().full_state)
            true.append(driver.true_state)
        return np.array(measured), np.array(true)

    a, truth = run(1)
    b, _ = run(1)
    c, _ = run(2)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    np.testing.assert_allclose((a - truth).std(axis=0), NOISY.noise.std, rtol=NOISE_STD_RTOL)
    assert np.abs(truth[:, 4:6]).max() < math.radians(0.5)  # the noisy robot still balances


def test_read_state_does_not_advance_or_redraw() -> None:
    driver = sim(plant=NOISY)
    first = driver.read_state()
    np.testing.assert_array_equal(driver.read_state().full_state, first.full_state)
    assert driver.read_state().time_s == first.time_s


def test_real_time_ticks_never_run_ahead_of_the_wall_clock() -> None:
    driver = sim(real_time=True)
    n = 20
    start = time.monotonic()
    ticks(driver, n)
    assert time.monotonic() - start >= (n - 1) * driver.period_s  # pacing only ever waits


def test_sim_config_section_parses_forces_and_rejects_bad_keys() -> None:
    config = parse_section(
        SimDriverConfig,
        {
            "outer_period_s": 0.004,
            "plant": {"seed": 3, "forces": [{"kind": "drag", "start_s": 1, "duration_s": 2, "force_xy": [0, 20]}]},
        },
        source="run.yaml",
        path="sim",
    )
    assert config.plant.forces[0].force_xy == (0.0, 20.0)
    assert SimDriver(PARAMS, config=config).period_s == pytest.approx(0.004)
    with pytest.raises(ConfigError, match=r"sim\.outer_period_s"):
        parse_section(SimDriverConfig, {"outer_period_s": 0.02}, source="run.yaml", path="sim")
    with pytest.raises(ConfigError, match=r"sim\.plant\.forces\[0\]"):
        parse_section(
            SimDriverConfig, {"plant": {"forces": [{"duration_s": 1, "ramp_s": 0.9}]}}, source="run.yaml", path="sim"
        )
    with pytest.raises(ValueError, match="multiple"):
        SimDriver(PARAMS, config=SimDriverConfig(outer_period_s=0.003))
