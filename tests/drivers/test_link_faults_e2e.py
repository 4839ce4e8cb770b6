"""Issue 9 end to end: the serial link under bit flips, drops, duplicates, long delays and a dead host.

The invariants checked here do not depend on timing: the robot only ever
applies leans the host sent, the host only ever reads states the robot sent.
The timing checks are the protocol's bounds plus a named scheduling slack,
measured by the driver and the emulator on their own clocks.
"""

from __future__ import annotations

import math
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator

import numpy as np
import pytest

from ballbotnav.drivers.serial.driver import SerialDriver
from ballbotnav.drivers.serial.protocol import (
    HOST_LINK_TIMEOUT_S,
    ROBOT_WATCHDOG_TIMEOUT_S,
    FaultFlag,
    Mode,
)
from ballbotnav.drivers.settings import SerialDriverConfig
from ballbotnav.emulator.firmware import RobotEmulator
from ballbotnav.emulator.settings import EmulatorConfig, LinkFaults
from ballbotnav.errors import DriverError
from ballbotnav.model.params import BallbotParams
from ballbotnav.runtime.driver import DriverMode, RobotState

pytestmark = pytest.mark.realtime  # real pseudo-terminals against the wall clock

PARAMS = BallbotParams()
TIME_SCALE = 0.5
SCHEDULING_SLACK_S = 0.05  # how late a thread may wake up on a loaded 2-core machine
EVENT_TIMEOUT_S = 10.0
PROCESS_START_TIMEOUT_S = 60.0
POLL_S = 0.005
FLIP_PROBABILITY = 2e-3  # per byte: about 5 % of lean commands and 11 % of state reports corrupted
SETTLE_S = 5.0  # robot-clock time for the balancing robot to come to rest after a fallback
AT_REST_TOL = 2e-3  # m/s and rad/s
UPRIGHT_TOL_RAD = math.radians(0.05)


def wait_for(condition: Callable[[], bool], timeout_s: float = EVENT_TIMEOUT_S) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(POLL_S)
    return condition()


def serving(faults: LinkFaults = LinkFaults(), time_scale: float = TIME_SCALE) -> RobotEmulator:
    emulator = RobotEmulator(PARAMS, config=EmulatorConfig(time_scale=time_scale, faults=faults))
    emulator.start()
    return emulator


@pytest.fixture
def stack(request: pytest.FixtureRequest) -> Iterator[tuple[RobotEmulator, SerialDriver]]:
    faults = getattr(request, "param", LinkFaults())
    emulator = serving(faults)
    assert emulator.device_path is not None
    try:
        driver = SerialDriver(emulator.device_path, SerialDriverConfig(connect_timeout_s=EVENT_TIMEOUT_S))
    except BaseException:
        emulator.stop()
        raise
    yield emulator, driver
    driver.close()
    emulator.stop()


def navigate_distinctly(driver: SerialDriver, n: int) -> tuple[set[tuple[float, float]], list[RobotState]]:
    """Send a different lean every tick (float32-exact); return the leans sent and the states read."""
    sent, states = set(), []
    for k in range(n):
        lean = np.float32([1e-4 * (k % 97), 2e-4 * (k % 89) + 1e-3])
        driver.send_lean_reference(lean.astype(float))
        sent.add(tuple(lean.tolist()))
        states.append(driver.wait_next_tick())
    return sent, states


def state_key(values: tuple[float, ...] | np.ndarray) -> tuple[float, ...]:
    return tuple(float(v) for v in values)


def ensure_navigating(driver: SerialDriver) -> None:
    assert wait_for(lambda: driver.set_mode(DriverMode.NAVIGATE), EVENT_TIMEOUT_S)


@pytest.mark.parametrize("stack", [LinkFaults(bit_flip_probability=FLIP_PROBABILITY, seed=11)], indirect=True)
def test_bit_flips_never_reach_either_side(stack: tuple[RobotEmulator, SerialDriver]) -> None:
    emulator, driver = stack
    ensure_navigating(driver)
    sent, states = navigate_distinctly(driver, 200)
    applied = {lean for _, lean in emulator.history().applied_leans}
    assert applied and applied <= sent  # the robot never applied a lean the host did not send
    reports = {state_key((r.robot_time, *r.position, *r.shape)) for r in emulator.history().reports}
    read = {state_key((s.time_s, *s.position, *s.shape)) for s in states}
    assert read <= reports  # the host never read a state the robot did not send
    status, link = emulator.status(), driver.link_stats()
    assert status.to_robot.corrupted > 0 and status.to_host.corrupted > 0  # the flips did happen...
    assert status.decoder.rejected > 0  # ...and were caught on both sides
    assert link.decoder.rejected > 0


@pytest.mark.parametrize(
    "stack", [LinkFaults(drop_probability=0.05, duplicate_probability=0.1, seed=5)], indirect=True
)
def test_drops_and_duplicates_are_survived(stack: tuple[RobotEmulator, SerialDriver]) -> None:
    emulator, driver = stack
    ensure_navigating(driver)
    sent, _ = navigate_distinctly(driver, 200)
    history = emulator.history()
    seqs = [seq for seq, _ in history.applied_leans]
    assert len(seqs) == len(set(seqs))  # a duplicated command is applied once
    assert {lean for _, lean in history.applied_leans} <= sent
    status, link = emulator.status(), driver.link_stats()
    assert status.decoder.duplicates > 0 and link.decoder.duplicates > 0
    assert status.decoder.gaps > 0 and link.decoder.gaps > 0
    assert 0 < link.reports <= link.decoder.frames - link.decoder.duplicates  # duplicates not counted


def test_delays_beyond_the_watchdog_make_both_sides_balance(stack: tuple[RobotEmulator, SerialDriver]) -> None:
    emulator, driver = stack
    ensure_navigating(driver)
    navigate_distinctly(driver, 20)
    emulator.blackout(0.4, direction="both", action="delay")
    deadline = time.monotonic() + EVENT_TIMEOUT_S
    while driver.read_state().link_ok and time.monotonic() < deadline:
        navigate_distinctly(driver, 1)
    # the host: link loss within 100 ms of the last valid report (host clock), then balance
    losses = driver.link_stats().link_losses
    assert losses
    for last_valid, detected in losses:
        assert HOST_LINK_TIMEOUT_S <= detected - last_valid <= HOST_LINK_TIMEOUT_S + SCHEDULING_SLACK_S
    assert driver.commanded_mode is DriverMode.BALANCE
    # the robot: its own watchdog, 100 ms after the last lean it received (robot's wall clock)
    assert wait_for(lambda: len(emulator.history().watchdog_trips) >= 1)
    for last_lean, fired in emulator.history().watchdog_trips:
        assert ROBOT_WATCHDOG_TIMEOUT_S <= fired - last_lean <= ROBOT_WATCHDOG_TIMEOUT_S + SCHEDULING_SLACK_S
    applied_at_trip = len(emulator.history().applied_leans)
    # after the blackout the late frames arrive: the robot stays balancing and applies none of them
    assert wait_for(lambda: driver.read_state().link_ok)
    navigate_distinctly(driver, 20)
    assert emulator.status().mode is Mode.BALANCE
    assert len(emulator.history().applied_leans) == applied_at_trip
    state = driver.read_state()
    assert state.mode is DriverMode.BALANCE and "WATCHDOG" in state.faults


@pytest.mark.parametrize("stack", [LinkFaults(vanish_after_s=0.3)], indirect=True)
def test_a_scheduled_vanishing_port_is_a_driver_error(stack: tuple[RobotEmulator, SerialDriver]) -> None:
    emulator, driver = stack
    ensure_navigating(driver)

    def failed() -> bool:
        try:
            navigate_distinctly(driver, 1)
        except DriverError:
            return True
        return False

    assert wait_for(failed)
    assert emulator.status().vanished


HOST_SCRIPT = """
import math, sys
import numpy as np
from ballbotnav.drivers.serial.driver import SerialDriver
from ballbotnav.runtime.driver import DriverMode

driver = SerialDriver(sys.argv[1])
while not driver.set_mode(DriverMode.NAVIGATE):
    pass
print("navigating", flush=True)
while True:
    driver.send_lean_reference(np.array([0.0, math.radians(0.5)]))
    if not driver.wait_next_tick().navigating:  # a stalled machine made the robot fall back: resume
        driver.set_mode(DriverMode.NAVIGATE)
"""


@pytest.mark.slow
def test_a_killed_host_leaves_the_robot_balancing() -> None:
    emulator = serving(time_scale=1.0)
    assert emulator.device_path is not None
    host = subprocess.Popen(
        [sys.executable, "-c", HOST_SCRIPT, emulator.device_path], stdout=subprocess.PIPE, text=True
    )
    try:
        assert host.stdout is not None
        assert wait_for(lambda: len(emulator.history().applied_leans) > 30, PROCESS_START_TIMEOUT_S)
        assert emulator.status().mode is Mode.NAVIGATE
        host.send_signal(signal.SIGKILL)
        host.wait(EVENT_TIMEOUT_S)
        assert wait_for(lambda: emulator.status().mode is Mode.BALANCE)
        status = emulator.status()
        assert status.faults & FaultFlag.WATCHDOG
        for last_lean, fired in emulator.history().watchdog_trips:
            assert ROBOT_WATCHDOG_TIMEOUT_S <= fired - last_lean <= ROBOT_WATCHDOG_TIMEOUT_S + SCHEDULING_SLACK_S
        hold = status.hold_position
        fallback_time = status.robot_time_s
        assert wait_for(lambda: emulator.status().robot_time_s >= fallback_time + SETTLE_S, 4 * SETTLE_S)
        final = emulator.status()
        assert final.mode is Mode.BALANCE
        assert np.abs(final.true_state[2:4]).max() < AT_REST_TOL
        assert np.abs(final.true_state[4:6]).max() < UPRIGHT_TOL_RAD
        assert hold is not None and np.abs(final.true_state[:2] - hold).max() < 0.01
        leans = np.array([r.shape[:2] for r in emulator.history().reports])
        assert np.abs(leans).max() < PARAMS.balancing_lean_limit_rad
    finally:
        if host.poll() is None:
            host.kill()
            host.wait()
        if host.stdout is not None:
            host.stdout.close()
        emulator.stop()
