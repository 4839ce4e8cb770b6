"""The robot emulator's timing on a fake clock: its serve loop over a real pseudo-terminal, no wall-clock rule.

:class:`~ballbotnav.emulator.firmware.RobotEmulator` reads its wall clock
through ``clock``; here it is a :class:`~fake_clock.FakeClock` that moves only
when the test moves it, so the report period, the robot clock (time scale and
slips), the watchdog and ``vanish_after_s`` are checked at the last instant
they must not act and the first instant they must. The emulator serves from
its background thread as in service; the test waits (wall clock, bounded by
:data:`WAIT_S`) only for its serve loop to take a turn. The firmware's rules
with explicit times are in ``test_emulator_firmware.py``; the emulator
against the serial driver on the wall clock in ``test_emulator.py``
(``realtime``).
"""

from __future__ import annotations

import dataclasses
import os
import time
from collections.abc import Callable, Iterator

import pytest
from fake_clock import FakeClock, before, first_instant

from ballbotnav.drivers.serial.messages import Heartbeat, Message, Mode, ModeCommand
from ballbotnav.drivers.serial.protocol import ROBOT_WATCHDOG_TIMEOUT_S, encode
from ballbotnav.emulator.firmware import RobotEmulator, next_due
from ballbotnav.emulator.settings import EmulatorConfig, LinkFaults

WAIT_S = 10.0
"""Longest a test waits (wall clock) for the serve loop; only a stalled machine gets near it."""
POLL_S = 0.001
START = 8.0
PERIOD = 2.0**-7
"""The StateReport period (a power of two, so the report times below are exact)."""


@dataclasses.dataclass
class Emulated:
    emulator: RobotEmulator
    clock: FakeClock
    host: int  # the host's end of the pseudo-terminal
    seq: int = 0

    def settle(self) -> None:
        """Wait until the serve loop has run a whole pass after now (it reads the clock twice a pass)."""
        start = self.clock.reads
        self.wait_for(lambda: self.clock.reads >= start + 3, "the serve loop did not run")
        self.drain()

    def at(self, now: float) -> None:
        """Move the clock to ``now`` and let the emulator run a pass there."""
        self.clock.set(now)
        self.settle()

    def wait_for(self, condition: Callable[[], bool], what: str) -> None:
        deadline = time.monotonic() + WAIT_S
        while not condition():
            assert time.monotonic() < deadline, what
            time.sleep(POLL_S)

    def send(self, message: Message) -> None:
        """A host frame onto the link."""
        os.write(self.host, encode(message, self.seq))
        self.seq += 1

    def drain(self) -> None:
        """Read what the robot sent (so the pseudo-terminal never fills up)."""
        try:
            while os.read(self.host, 4096):
                pass
        except (BlockingIOError, OSError):
            pass

    def reports(self) -> int:
        return self.emulator.status().reports_sent


def emulated(config: EmulatorConfig, start: float = START) -> Iterator[Emulated]:
    clock = FakeClock(start)
    emulator = RobotEmulator(config=config, clock=clock)
    path = emulator.open()
    host = os.open(path, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
    emulator.start()
    link = Emulated(emulator, clock, host)
    try:
        link.wait_for(lambda: link.reports() >= 1, "the emulator sent no report")
        link.settle()
        yield link
    finally:
        emulator.stop()
        os.close(host)


@pytest.fixture
def link() -> Iterator[Emulated]:
    yield from emulated(EmulatorConfig(report_period_s=PERIOD, time_scale=0.5, max_lag_s=0.05))


@pytest.fixture
def link_from_zero() -> Iterator[Emulated]:
    """The clock starts at 0: a timer armed there is due at exactly its timeout (``0.1 - 0 == 0.1``)."""
    yield from emulated(EmulatorConfig(report_period_s=PERIOD), start=0.0)


@pytest.fixture
def vanishing_link() -> Iterator[Emulated]:
    yield from emulated(EmulatorConfig(report_period_s=PERIOD, faults=LinkFaults(vanish_after_s=0.25)))


def test_state_reports_go_out_every_report_period_and_restart_after_a_stall(link: Emulated) -> None:
    assert link.reports() == 1  # the first at once, at START
    link.at(before(START + PERIOD))
    assert link.reports() == 1
    link.at(START + PERIOD)
    assert link.reports() == 2
    link.at(START + 5.5 * PERIOD)  # a stall of three and a half periods
    link.settle()
    link.settle()
    assert link.reports() == 3  # the late one only: not the three missed, nor a second one at once
    link.at(before(START + 6.5 * PERIOD))  # the schedule restarted at the stall
    assert link.reports() == 3
    link.at(START + 6.5 * PERIOD)
    assert link.reports() == 4


def test_the_robot_clock_follows_the_scaled_clock_and_slips_past_the_lag_bound(link: Emulated) -> None:
    emulator, step = link.emulator, link.emulator.robot.step_s

    def robot_time() -> float:
        return emulator.status().robot_time_s

    def runs_to(target: float) -> None:
        """The robot steps up to the last step not past ``target`` (robot time), and no further."""
        link.wait_for(lambda: robot_time() + step > target + 1e-9, "the physics did not catch up")
        link.settle()
        assert target - step < robot_time() <= target + 1e-9

    assert robot_time() == 0.0
    link.clock.set(START + 0.078125)
    runs_to(0.078125 * 0.5)  # time_scale 0.5: robot seconds per wall-clock second
    assert emulator.status().clock_slips == 0
    behind = robot_time()
    link.at(START + 0.078125 + 0.25)  # 0.125 robot-s behind at once, beyond max_lag_s = 0.05
    assert emulator.status().clock_slips == 1
    assert robot_time() == behind  # the robot clock slipped: no burst of physics
    link.clock.set(START + 0.078125 + 0.25 + 0.03125)
    runs_to(behind + 0.03125 * 0.5)  # and runs on at the time scale from there
    assert emulator.status().clock_slips == 1


@pytest.mark.parametrize("armed", [0.0, 0.375])
def test_the_watchdog_falls_back_exactly_100_ms_after_navigate_without_a_lean(
    link_from_zero: Emulated, armed: float
) -> None:
    link = link_from_zero
    link.at(armed)  # every pass from here reads this time, whenever it reads the frame
    link.send(ModeCommand(0.0, Mode.NAVIGATE))
    link.wait_for(lambda: link.emulator.status().mode is Mode.NAVIGATE, "NAVIGATE was not accepted")
    due = first_instant(armed, ROBOT_WATCHDOG_TIMEOUT_S)  # 0.1 itself when armed at 0
    link.at(before(due))
    assert link.emulator.status().mode is Mode.NAVIGATE
    link.at(due)
    assert link.emulator.status().mode is Mode.BALANCE
    assert link.emulator.history().watchdog_trips == ((armed, due),)


def test_the_port_vanishes_exactly_vanish_after_s_into_the_session(vanishing_link: Emulated) -> None:
    link = vanishing_link
    started = START + 0.5  # the session starts with the host's first frame, not with the emulator
    link.at(started)
    link.send(Heartbeat(0.0))
    link.wait_for(lambda: link.emulator.status().session_started, "the session did not start")
    link.at(before(started + 0.25))
    assert not link.emulator.status().vanished
    link.clock.set(started + 0.25)
    link.wait_for(lambda: link.emulator.status().vanished, "the port did not vanish")


def test_a_late_message_restarts_the_schedule_and_an_early_one_keeps_it() -> None:
    assert next_due(1.0, 0.1, 1.001) == pytest.approx(1.1)  # sent a little late: the schedule holds
    assert next_due(1.0, 0.1, 1.35) == pytest.approx(1.45)  # after a stall: one period from now
    assert next_due(1.0, 0.1, 1.1) == pytest.approx(1.2)  # due again right now: not twice at once
