"""The serial driver end to end against the robot emulator on a pseudo-terminal.

Timing assertions are only the protocol's own bounds plus a named scheduling
slack, measured on the host's clock by the driver itself; waits for events use
generous named timeouts, so a loaded machine makes the tests slower, not red.
"""

from __future__ import annotations

import ast
import math
import os
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pytest

from ballbotnav.drivers.serial.driver import SerialDriver
from ballbotnav.drivers.serial.protocol import (
    HOST_LINK_TIMEOUT_S,
    MODE_MAX_ATTEMPTS,
    AckStatus,
    LeanCommand,
    Mode,
    ModeCommand,
    encode,
)
from ballbotnav.drivers.settings import SerialDriverConfig
from ballbotnav.emulator.firmware import RobotEmulator
from ballbotnav.emulator.settings import EmulatorConfig
from ballbotnav.errors import DriverError
from ballbotnav.model.params import BallbotParams
from ballbotnav.runtime.driver import Driver, DriverMode

pytestmark = pytest.mark.realtime  # real pseudo-terminals against the wall clock

PARAMS = BallbotParams()
TIME_SCALE = 0.5  # physics in slow motion, so a loaded machine keeps up
SCHEDULING_SLACK_S = 0.05  # how late a thread may wake up on a loaded 2-core machine
EVENT_TIMEOUT_S = 10.0  # generous bound for anything we wait for
CONNECT_TIMEOUT_S = 10.0
POLL_S = 0.005
LEAN = math.radians(1.0)


def wait_for(condition: Callable[[], bool], timeout_s: float = EVENT_TIMEOUT_S) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(POLL_S)
    return condition()


@pytest.fixture
def emulator() -> Iterator[RobotEmulator]:
    emu = RobotEmulator(PARAMS, config=EmulatorConfig(time_scale=TIME_SCALE))
    emu.start()
    yield emu
    emu.stop()


@pytest.fixture
def driver(emulator: RobotEmulator) -> Iterator[SerialDriver]:
    assert emulator.device_path is not None
    drv = SerialDriver(emulator.device_path, SerialDriverConfig(connect_timeout_s=CONNECT_TIMEOUT_S))
    yield drv
    drv.close()


def ensure_mode(driver: SerialDriver, mode: DriverMode) -> bool:
    """set_mode, retried: a stall of a loaded machine may cost an attempt (a legitimate link loss)."""
    return wait_for(lambda: driver.set_mode(mode))


def navigate(driver: SerialDriver, n: int, lean: tuple[float, float] = (0.0, LEAN)) -> None:
    for _ in range(n):
        driver.send_lean_reference(np.asarray(lean))
        driver.wait_next_tick()


# --------------------------------------------------------------------------- opening


def test_a_missing_port_is_a_one_line_driver_error() -> None:
    with pytest.raises(DriverError) as info:
        SerialDriver("/dev/does-not-exist-ballbot")
    message = str(info.value)
    assert "/dev/does-not-exist-ballbot" in message and "cannot open" in message and "\n" not in message


def test_no_port_given_is_a_driver_error() -> None:
    with pytest.raises(DriverError, match="no port"):
        SerialDriver(config=SerialDriverConfig())


def test_a_silent_robot_is_a_driver_error() -> None:
    master, slave = os.openpty()
    try:
        with pytest.raises(DriverError, match="no state report"):
            SerialDriver(os.ttyname(slave), SerialDriverConfig(connect_timeout_s=0.2))
    finally:
        os.close(master)
        os.close(slave)


def test_connects_and_reads_the_balancing_robot(driver: SerialDriver, emulator: RobotEmulator) -> None:
    assert isinstance(driver, Driver)
    state = driver.read_state()
    assert state.mode is DriverMode.BALANCE and state.link_ok and not state.navigating
    np.testing.assert_array_equal(state.full_state, np.zeros(8))
    assert wait_for(lambda: emulator.status().frames_received.get("Heartbeat", 0) > 0)
    assert wait_for(lambda: "NO_COMMAND" not in driver.read_state().faults)


def test_a_robot_left_navigating_is_made_to_balance_on_connect(emulator: RobotEmulator) -> None:
    assert emulator.device_path is not None
    other_host = os.open(emulator.device_path, os.O_WRONLY | os.O_NOCTTY)
    stop = threading.Event()

    def keep_navigating() -> None:  # a previous host that is still sending lean commands
        os.write(other_host, encode(ModeCommand(0.0, Mode.NAVIGATE), 0))
        seq = 1
        while not stop.is_set():
            os.write(other_host, encode(LeanCommand(0.0, (0.0, 0.0)), seq))
            seq += 1
            time.sleep(POLL_S)

    thread = threading.Thread(target=keep_navigating)
    thread.start()
    try:
        assert wait_for(lambda: emulator.status().mode is Mode.NAVIGATE)
        with SerialDriver(emulator.device_path, SerialDriverConfig(connect_timeout_s=CONNECT_TIMEOUT_S)) as drv:
            assert drv.commanded_mode is DriverMode.BALANCE
            assert wait_for(lambda: emulator.status().mode is Mode.BALANCE)
            assert (Mode.BALANCE, AckStatus.ACCEPTED) in [(m, a) for _, m, a in emulator.history().mode_commands]
    finally:
        stop.set()
        thread.join()
        os.close(other_host)


# --------------------------------------------------------------------------- navigating


def test_navigates_with_the_leans_it_sends(driver: SerialDriver, emulator: RobotEmulator) -> None:
    assert driver.set_mode(DriverMode.NAVIGATE)
    assert driver.read_state().mode is DriverMode.NAVIGATE  # set_mode returns once a report shows it
    transmitted = []
    for k in range(150):
        lean = (math.radians(0.2) * math.sin(0.1 * k), LEAN)
        before = driver.link_stats().leans_sent
        driver.send_lean_reference(np.asarray(lean))
        if driver.link_stats().leans_sent > before:
            transmitted.append(tuple(np.float32(lean).tolist()))
        driver.wait_next_tick()
    assert len(transmitted) > 0
    stats = driver.link_stats()
    if not (stats.link_losses or stats.fallbacks):  # no stall of a loaded machine interrupted navigation
        assert len(transmitted) == 150
        assert wait_for(lambda: len(emulator.history().applied_leans) == len(transmitted))
    applied = [lean for _, lean in emulator.history().applied_leans]
    assert applied == transmitted[: len(applied)]  # in order, bit for bit
    state = driver.read_state()
    assert state.position[0] > 0.0  # positive pitch drives the ball towards +x
    assert state.navigating or "WATCHDOG" in state.faults or not state.link_ok


def test_stop_refuses_navigate_and_the_driver_reports_it(driver: SerialDriver, emulator: RobotEmulator) -> None:
    assert ensure_mode(driver, DriverMode.STOP)
    assert not driver.set_mode(DriverMode.NAVIGATE)
    assert emulator.status().mode is Mode.STOP
    assert driver.read_state().mode is DriverMode.STOP
    assert [status.name for _, mode, status in emulator.history().mode_commands if mode is Mode.NAVIGATE][-1] == (
        "REJECTED_STATE"
    )
    assert ensure_mode(driver, DriverMode.BALANCE)


def test_leans_outside_navigate_are_not_sent(driver: SerialDriver) -> None:
    navigate(driver, 10)
    assert driver.link_stats().leans_sent == 0


def test_follows_the_robot_when_its_watchdog_fires(driver: SerialDriver, emulator: RobotEmulator) -> None:
    assert driver.set_mode(DriverMode.NAVIGATE)
    navigate(driver, 10)
    # the supervisor stalls: no leans for well over the watchdog timeout
    assert wait_for(lambda: driver.read_state().mode is DriverMode.BALANCE)
    state = driver.read_state()
    assert "WATCHDOG" in state.faults and state.link_ok
    assert driver.commanded_mode is DriverMode.BALANCE
    assert driver.link_stats().fallbacks >= 1
    sent = driver.link_stats().leans_sent
    navigate(driver, 5)
    assert driver.link_stats().leans_sent == sent  # it does not resume on its own
    assert ensure_mode(driver, DriverMode.NAVIGATE)
    assert "WATCHDOG" not in driver.read_state().faults


def test_mode_commands_are_retried_through_a_short_outage(driver: SerialDriver, emulator: RobotEmulator) -> None:
    emulator.blackout(0.03, direction="to_robot", action="drop")
    assert ensure_mode(driver, DriverMode.NAVIGATE)
    assert emulator.status().mode is Mode.NAVIGATE


def test_five_unanswered_mode_commands_mean_link_loss(driver: SerialDriver, emulator: RobotEmulator) -> None:
    emulator.blackout(1.0, direction="to_robot", action="drop")
    sent_before = driver.link_stats().mode_frames_sent
    assert not driver.set_mode(DriverMode.NAVIGATE)
    stats = driver.link_stats()
    assert stats.mode_frames_sent - sent_before >= MODE_MAX_ATTEMPTS
    assert not driver.read_state().link_ok  # reports still arrive, but the robot does not hear us
    assert wait_for(lambda: driver.read_state().link_ok)  # restored once the robot hears us again
    assert ensure_mode(driver, DriverMode.NAVIGATE)


# --------------------------------------------------------------------------- link loss


def test_detects_link_loss_within_100_ms_and_commands_balance(driver: SerialDriver, emulator: RobotEmulator) -> None:
    assert ensure_mode(driver, DriverMode.NAVIGATE)
    navigate(driver, 10)
    emulator.blackout(1.0, direction="to_host", action="drop")  # reports stop; the robot still hears us
    deadline = time.monotonic() + EVENT_TIMEOUT_S
    while driver.read_state().link_ok and time.monotonic() < deadline:
        navigate(driver, 1)
    state = driver.read_state()
    assert not state.link_ok and not state.navigating
    for last_valid, detected in driver.link_stats().link_losses:
        assert HOST_LINK_TIMEOUT_S <= detected - last_valid <= HOST_LINK_TIMEOUT_S + SCHEDULING_SLACK_S
    sent = driver.link_stats().leans_sent
    navigate(driver, 5)
    assert driver.link_stats().leans_sent == sent  # no lean commands while the link is lost
    assert wait_for(lambda: emulator.status().mode is Mode.BALANCE)
    assert any(mode is Mode.BALANCE for _, mode, _ in emulator.history().mode_commands)
    assert wait_for(lambda: driver.read_state().link_ok)  # reports are back after the blackout
    assert driver.read_state().mode is DriverMode.BALANCE and driver.link_stats().restorations >= 1


def test_a_vanishing_port_is_a_one_line_driver_error(driver: SerialDriver, emulator: RobotEmulator) -> None:
    assert ensure_mode(driver, DriverMode.NAVIGATE)
    navigate(driver, 5)
    emulator.vanish()
    assert emulator.device_path is not None and not Path(emulator.device_path).exists()

    def raises() -> bool:
        try:
            driver.read_state()
            driver.send_lean_reference(np.zeros(2))
        except DriverError as exc:
            assert "\n" not in str(exc) and emulator.device_path in str(exc)
            return True
        return False

    assert wait_for(raises)
    with pytest.raises(DriverError):
        driver.wait_next_tick()
    driver.close()  # closing a failed driver is fine


def test_close_leaves_the_robot_balancing(emulator: RobotEmulator) -> None:
    assert emulator.device_path is not None
    with SerialDriver(emulator.device_path, SerialDriverConfig(connect_timeout_s=CONNECT_TIMEOUT_S)) as drv:
        assert ensure_mode(drv, DriverMode.NAVIGATE)
        navigate(drv, 5)
    assert wait_for(lambda: emulator.status().mode is Mode.BALANCE)  # at once, or by the watchdog
    with pytest.raises(DriverError, match="after close"):
        drv.read_state()


def test_reconnecting_after_close_works(emulator: RobotEmulator) -> None:
    assert emulator.device_path is not None
    config = SerialDriverConfig(connect_timeout_s=CONNECT_TIMEOUT_S)
    with SerialDriver(emulator.device_path, config):
        pass
    with SerialDriver(emulator.device_path, config) as again:
        assert ensure_mode(again, DriverMode.NAVIGATE)


# --------------------------------------------------------------------------- architecture


def test_only_the_serial_driver_imports_pyserial() -> None:
    package = Path(__file__).resolve().parents[2] / "ballbotnav"
    importers = []
    for path in package.rglob("*.py"):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            names = []
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module]
            if any(name == "serial" or name.startswith("serial.") for name in names):
                importers.append(path.relative_to(package).as_posix())
    assert sorted(set(importers)) == ["drivers/serial/driver.py"]
