"""The serial driver's timing rules on a fake clock, over an in-memory port: exact and without waiting.

The driver's I/O thread runs as in service, but its host clock is a
:class:`~fake_clock.FakeClock` that moves only when the test moves it, and its
port is :class:`FakePort` (the test plays the robot: it writes the robot's
frames and decodes the host's). Each rule is checked at the last instant it
must not fire and the first instant it must: the link is lost on the first
instant *after* 100 ms without a StateReport, a ModeCommand is retried
exactly every 20 ms and five unanswered ones mean link loss, a Heartbeat goes
out once nothing was sent for ``heartbeat_period_s``, an obstacle track is
forgotten once the robot clock is past ``obstacle_timeout_s`` after its last
report. The end-to-end tests against the emulator (``test_serial_driver.py``,
``test_obstacle_reports.py``, marked ``realtime``) check the same link on the
wall clock.

The only real waiting is for the I/O thread to take its turn
(:meth:`FakePort.settle`, bounded by :data:`WAIT_S`).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass

import pytest
from fake_clock import FakeClock, after, before

import ballbotnav.drivers.serial.driver as serial_driver
from ballbotnav.drivers.serial.driver import SerialDriver
from ballbotnav.drivers.serial.messages import (
    FaultFlag,
    Heartbeat,
    Message,
    Mode,
    ModeCommand,
    ObstacleReport,
    ObstacleShape,
    StateReport,
)
from ballbotnav.drivers.serial.protocol import (
    HOST_LINK_TIMEOUT_S,
    MODE_MAX_ATTEMPTS,
    MODE_RETRY_PERIOD_S,
    Direction,
    FrameDecoder,
    encode,
)
from ballbotnav.drivers.settings import SerialDriverConfig
from ballbotnav.runtime.driver import DriverMode

WAIT_S = 10.0
"""Longest a test waits (wall clock) for the I/O thread to take its turn; only a stalled machine gets near it."""
READ_BLOCK_S = 0.001
"""How long a read of the fake port blocks when there is nothing to read (a real port blocks up to its timeout)."""
CONFIG = SerialDriverConfig(heartbeat_period_s=0.02, obstacle_timeout_s=0.5)
NO_FAULTS = FaultFlag(0)


class FakePort:
    """A serial port in memory: :meth:`feed` queues the robot's bytes, the host's writes are decoded."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._incoming = bytearray()
        self._decoder = FrameDecoder(accept=Direction.HOST_TO_ROBOT)
        self._sent: list[Message] = []
        self.reads = 0

    @property
    def in_waiting(self) -> int:
        with self._lock:
            return len(self._incoming)

    def read(self, size: int) -> bytes:
        with self._lock:
            self.reads += 1
            data = bytes(self._incoming[:size])
            del self._incoming[:size]
        if not data:
            time.sleep(READ_BLOCK_S)
        return data

    def write(self, data: bytes) -> int:
        with self._lock:
            self._sent.extend(frame.message for frame in self._decoder.feed(bytes(data)))
        return len(data)

    def feed(self, data: bytes) -> None:
        with self._lock:
            self._incoming += data

    def reset_input_buffer(self) -> None:
        """Kept: the test queues the robot's first report before the driver opens the port."""

    def cancel_read(self) -> None:
        pass

    def close(self) -> None:
        pass

    def sent(self, kind: type) -> list[Message]:
        """The host's messages of one type so far, in order."""
        with self._lock:
            return [m for m in self._sent if isinstance(m, kind)]

    def settle(self) -> None:
        """Wait until the I/O thread has run a whole turn (read, timers) after now, and the robot's bytes are read."""
        with self._lock:
            start = self.reads
        deadline = time.monotonic() + WAIT_S
        while True:
            with self._lock:
                if self.reads >= start + 2 and not self._incoming:
                    return
            assert time.monotonic() < deadline, "the driver's I/O thread did not run"
            time.sleep(READ_BLOCK_S)


class FakeRobot:
    """The robot's side of the fake link: numbered frames into the port."""

    def __init__(self, port: FakePort) -> None:
        self.port = port
        self.seq = 0

    def send(self, message: Message) -> None:
        self.port.feed(encode(message, self.seq))
        self.seq += 1

    def report(self, robot_time: float, *, ack_seq: int = 0, faults: FaultFlag = NO_FAULTS) -> None:
        self.send(StateReport(robot_time, (0.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 0.0), Mode.BALANCE, ack_seq, faults))

    def obstacle(self, robot_time: float, track: int, *, gone: bool = False) -> None:
        self.send(ObstacleReport(robot_time, track, ObstacleShape.DISC, gone, (1.0, 1.0), (0.2, 0.2)))


@dataclass
class Link:
    driver: SerialDriver
    port: FakePort
    robot: FakeRobot
    clock: FakeClock

    def at(self, now: float) -> None:
        """Move the host clock to ``now`` and let the I/O thread run its timers there."""
        self.clock.set(now)
        self.port.settle()

    def report_at(self, now: float, robot_time: float, **fields: object) -> None:
        """A StateReport received at host time ``now``."""
        self.clock.set(now)
        self.robot.report(robot_time, **fields)  # type: ignore[arg-type]
        self.port.settle()


@pytest.fixture
def link(monkeypatch: pytest.MonkeyPatch) -> Iterator[Link]:
    clock = FakeClock(0.0)
    port = FakePort()
    robot = FakeRobot(port)
    monkeypatch.setattr(serial_driver.serial, "serial_for_url", lambda *args, **kwargs: port)
    robot.report(0.0)  # the report the driver connects on, received at host time 0
    driver = SerialDriver("fake://robot", CONFIG, clock=clock, sleep=clock.sleep)
    port.settle()
    yield Link(driver, port, robot, clock)
    driver.close()


# --------------------------------------------------------------------------- link loss


def test_the_link_is_lost_only_after_100_ms_without_a_report(link: Link) -> None:
    link.at(HOST_LINK_TIMEOUT_S)  # exactly the timeout since the last report: still up
    assert link.driver.read_state().link_ok
    assert link.port.sent(ModeCommand) == []
    link.at(after(HOST_LINK_TIMEOUT_S))
    state = link.driver.read_state()
    assert not state.link_ok and not state.navigating
    assert link.driver.link_stats().link_losses == ((0.0, after(HOST_LINK_TIMEOUT_S)),)
    # on the loss the driver commands BALANCE (best effort)
    assert [m.mode for m in link.port.sent(ModeCommand)] == [Mode.BALANCE]
    assert link.driver.commanded_mode is DriverMode.BALANCE


def test_each_report_restarts_the_link_timeout(link: Link) -> None:
    link.report_at(0.0625, 0.0625)
    link.at(0.0625 + HOST_LINK_TIMEOUT_S)  # 100 ms after the second report, 162.5 ms after the first
    assert link.driver.read_state().link_ok
    link.at(after(0.0625 + HOST_LINK_TIMEOUT_S))
    assert not link.driver.read_state().link_ok
    assert link.driver.link_stats().link_losses == ((0.0625, after(0.0625 + HOST_LINK_TIMEOUT_S)),)


def test_a_report_after_a_timeout_loss_restores_the_link(link: Link) -> None:
    link.at(0.25)
    assert not link.driver.read_state().link_ok
    link.report_at(0.375, 0.375)
    assert link.driver.read_state().link_ok
    assert link.driver.link_stats().restorations == 1


# --------------------------------------------------------------------------- mode commands


def test_mode_commands_are_retried_every_20_ms_and_five_unanswered_mean_link_loss(link: Link) -> None:
    answer: list[bool] = []
    caller = threading.Thread(target=lambda: answer.append(link.driver.set_mode(DriverMode.NAVIGATE)))
    caller.start()
    deadline = time.monotonic() + WAIT_S
    while not link.port.sent(ModeCommand):
        assert time.monotonic() < deadline, "set_mode sent no ModeCommand"
        time.sleep(READ_BLOCK_S)
    now = 0.0  # the first ModeCommand went out at once, at host time 0
    for attempt in range(1, MODE_MAX_ATTEMPTS + 1):
        assert [m.mode for m in link.port.sent(ModeCommand)] == [Mode.NAVIGATE] * attempt
        due = now + MODE_RETRY_PERIOD_S  # the driver's own arithmetic for the next attempt
        link.report_at(before(due), before(due))  # reports keep arriving; the robot just does not hear us
        assert len(link.port.sent(ModeCommand)) == attempt  # not retried early
        now = due
        link.at(now)
    caller.join(WAIT_S)
    assert answer == [False]  # the fifth went unanswered for 20 ms: the request failed
    assert not link.driver.read_state().link_ok
    assert link.driver.link_stats().link_losses == ((before(now), now),)  # (last valid report, detection)
    commands = link.port.sent(ModeCommand)
    assert [m.mode for m in commands] == [Mode.NAVIGATE] * MODE_MAX_ATTEMPTS + [Mode.BALANCE]


def test_after_unanswered_mode_commands_only_a_report_that_heard_us_restores_the_link(link: Link) -> None:
    test_mode_commands_are_retried_every_20_ms_and_five_unanswered_mean_link_loss(link)
    now = link.clock()
    link.report_at(now + 0.001, now + 0.001, ack_seq=0)  # acknowledges nothing sent since the loss
    assert not link.driver.read_state().link_ok
    balance_seq = MODE_MAX_ATTEMPTS  # the host's frames so far: five NAVIGATE commands (seq 0-4), then BALANCE
    link.report_at(now + 0.002, now + 0.002, ack_seq=balance_seq, faults=FaultFlag.NO_COMMAND)
    assert not link.driver.read_state().link_ok  # a robot that says it heard nothing has not heard us
    link.report_at(now + 0.003, now + 0.003, ack_seq=balance_seq)
    assert link.driver.read_state().link_ok
    assert link.driver.link_stats().restorations == 1


# --------------------------------------------------------------------------- heartbeats


def test_a_heartbeat_goes_out_once_nothing_was_sent_for_the_heartbeat_period(link: Link) -> None:
    period = CONFIG.heartbeat_period_s
    link.report_at(before(period), before(period))
    assert link.port.sent(Heartbeat) == []
    link.report_at(period, period)
    assert [m.host_time for m in link.port.sent(Heartbeat)] == [period]
    link.report_at(before(2 * period), before(2 * period))
    assert len(link.port.sent(Heartbeat)) == 1
    link.report_at(2 * period, 2 * period)
    assert len(link.port.sent(Heartbeat)) == 2


# --------------------------------------------------------------------------- obstacle tracks (robot clock)


def test_a_silent_track_is_forgotten_once_the_robot_clock_is_past_the_timeout(link: Link) -> None:
    timeout = CONFIG.obstacle_timeout_s
    link.robot.obstacle(1.0, 7)
    link.report_at(0.01, 1.0)
    assert [o.center for o in link.driver.read_state().obstacles] == [(1.0, 1.0)]
    link.report_at(0.02, 1.0 + timeout)  # exactly the timeout since the track's report: kept
    assert len(link.driver.read_state().obstacles) == 1
    link.report_at(0.03, after(1.0 + timeout))
    assert link.driver.read_state().obstacles == ()


def test_the_track_timeout_follows_the_robot_clock_not_the_host_clock(link: Link) -> None:
    link.robot.obstacle(1.0, 3)
    link.report_at(0.01, 1.0)
    link.report_at(0.09, 1.25)  # 80 ms of host time, 250 ms of robot time
    assert len(link.driver.read_state().obstacles) == 1
    link.report_at(0.095, 1.5625)
    assert link.driver.read_state().obstacles == ()


def test_a_gone_report_hides_the_track_and_an_older_report_does_not_revive_it(link: Link) -> None:
    link.robot.obstacle(1.0, 2)
    link.report_at(0.01, 1.0)
    assert len(link.driver.read_state().obstacles) == 1
    link.robot.obstacle(1.125, 2, gone=True)
    link.robot.obstacle(1.0625, 2)  # reordered on the link: older than the gone report
    link.report_at(0.02, 1.125)
    assert link.driver.read_state().obstacles == ()
    link.robot.obstacle(1.25, 2)  # seen again later: back
    link.report_at(0.03, 1.25)
    assert len(link.driver.read_state().obstacles) == 1


# --------------------------------------------------------------------------- tick pacing


def test_wait_next_tick_sleeps_to_the_next_tick_of_the_host_clock(link: Link) -> None:
    period = CONFIG.tick_period_s
    link.report_at(0.003, 0.003)
    link.driver.wait_next_tick()
    assert link.clock.sleeps == [pytest.approx(period)]
    link.clock.advance(0.004)  # the supervisor's work
    link.driver.wait_next_tick()
    assert link.clock.sleeps[1] == pytest.approx(period - 0.004)
    assert link.clock() == pytest.approx(0.003 + 2 * period)
    assert link.driver.link_stats().overruns == 0
    link.clock.advance(2.5 * period)  # a stall beyond a period: counted, not caught up
    link.driver.wait_next_tick()
    assert len(link.clock.sleeps) == 2 and link.driver.link_stats().overruns == 1
