"""A robot emulator: the simulated ballbot serving the serial protocol on a pseudo-terminal.

The emulator is the robot side of ``docs/serial-protocol.md`` running on the
simulated robot (:class:`~ballbotnav.drivers.sim.SimulatedRobot`, one 2 ms
inner step at a time, so a lean command takes effect at the next inner step
as on the robot). It opens a pseudo-terminal and serves the protocol on it:
the slave device path (``/dev/pts/N``) is what the host opens as its serial
port. :class:`RobotFirmware` is the protocol logic (modes, acknowledgements,
the command watchdog, fault flags) with time passed in, so it can be tested
without any I/O; :class:`RobotEmulator` is the I/O loop around it.

Clocks. The link runs on the wall clock: StateReports go out every
``report_period_s`` and the watchdog fires ``ROBOT_WATCHDOG_TIMEOUT_S`` after
the last valid LeanCommand, both in wall-clock seconds, as the protocol
specifies. The physics runs on the robot clock, which advances
``time_scale`` seconds per wall-clock second (0.5: slow motion, so a loaded
machine keeps up); ``robot_time`` in every frame is the robot clock. If the
physics falls more than ``max_lag_s`` behind, the robot clock slips instead
of catching up in a burst.

Link faults (:mod:`ballbotnav.emulator.link_faults`) are applied to the frames
of each direction between the pseudo-terminal and the protocol logic.
"""

from __future__ import annotations

import collections
import dataclasses
import errno
import os
import select
import threading
import time
import tty
from collections.abc import Sequence

import numpy as np

from ballbotnav.control.settings import BalancingConfig
from ballbotnav.drivers.serial.messages import U16_LIMIT
from ballbotnav.drivers.serial.protocol import (
    BLOCKING_FAULTS,
    ROBOT_WATCHDOG_TIMEOUT_S,
    Ack,
    AckStatus,
    DecodedFrame,
    DecoderStats,
    Direction,
    Fault,
    FaultFlag,
    FrameDecoder,
    Heartbeat,
    LeanCommand,
    Message,
    Mode,
    ModeCommand,
    ObstacleReport,
    ObstacleShape,
    SequenceCounter,
    SequenceStatus,
    StateReport,
    encode,
)
from ballbotnav.drivers.sim import SimulatedRobot
from ballbotnav.emulator.link_faults import FaultInjector, InjectorStats
from ballbotnav.emulator.settings import EmulatorConfig
from ballbotnav.maps.obstacles import Obstacle, perceive
from ballbotnav.model.params import BallbotParams
from ballbotnav.runtime.driver import DriverMode
from ballbotnav.runtime.pacing import Clock
from ballbotnav.types import FloatArray

__all__ = ["EmulatorConfig", "EmulatorHistory", "EmulatorStatus", "RobotEmulator", "RobotFirmware"]

MAX_SLEEP_S = 0.002
"""Longest the I/O loop waits for input before looking at its timers again."""
MAX_STEPS_PER_PASS = 10
"""Inner steps integrated before the loop serves the link again."""
READ_CHUNK = 4096


def next_due(due: float, period: float, now: float) -> float:
    """When a periodic message sent now, due at ``due``, is due next: one period on, or one after ``now`` if late.

    A firmware loop that overran (a stall) sends the late message once and
    starts its schedule again from then; it does not send the periods it
    missed, nor a second message at once to catch up.
    """
    following = due + period
    return following if following > now else now + period


@dataclasses.dataclass(frozen=True)
class EmulatorHistory:
    """What the robot did, newest last (bounded by ``history_limit``).

    Attributes
    ----------
    applied_leans : tuple of (int, (float, float))
        ``(seq, (roll, pitch))`` of every LeanCommand the robot acted on, as received.
    reports : tuple of StateReport
        Every StateReport sent (before link faults).
    mode_commands : tuple of (int, Mode, AckStatus)
        ``(seq, requested mode, status)`` of every ModeCommand processed.
    watchdog_trips : tuple of (float, float)
        ``(last lean command, fallback)`` wall-clock times (s, the emulator's clock).
    """

    applied_leans: tuple[tuple[int, tuple[float, float]], ...]
    reports: tuple[StateReport, ...]
    mode_commands: tuple[tuple[int, Mode, AckStatus], ...]
    watchdog_trips: tuple[tuple[float, float], ...]


@dataclasses.dataclass(frozen=True)
class EmulatorStatus:
    """A snapshot of the emulated robot and its link."""

    robot_time_s: float
    mode: Mode
    faults: FaultFlag
    true_state: FloatArray
    hold_position: FloatArray | None
    lean_reference: FloatArray
    frames_received: dict[str, int]
    """Valid, non-duplicate host frames processed, by message type name."""
    reports_sent: int
    obstacle_reports_sent: int
    """ObstacleReports sent (before link faults), ``gone`` ones included."""
    decoder: DecoderStats
    to_robot: InjectorStats
    to_host: InjectorStats
    bytes_unsent: int
    """Bytes the pseudo-terminal would not take (no reader, buffer full)."""
    clock_slips: int
    session_started: bool
    """A valid host frame has arrived (session time, for scheduled faults, runs from it)."""
    vanished: bool
    """The pseudo-terminal is closed (a vanish fault, :meth:`RobotEmulator.vanish` or stop)."""


class RobotFirmware:
    """The robot side of the protocol, without I/O: modes, Acks, watchdog and fault flags.

    Parameters
    ----------
    robot
        The simulated robot it drives.
    history_limit
        How many applied commands and reports to remember.

    Notes
    -----
    Times passed in (``now``) are wall-clock seconds for the watchdog; the
    ``robot_time`` of outgoing frames is the robot's simulated clock.
    Outgoing messages collect in an outbox (:meth:`take_outbox`).
    """

    def __init__(self, robot: SimulatedRobot, *, history_limit: int = 20000) -> None:
        self.robot = robot
        self._faults = FaultFlag.NO_COMMAND
        self._ack_seq = 0
        self._last_lean: float | None = None
        self._rx_dropped = 0
        self._outbox: list[Message] = []
        self._tracks: dict[int, ObstacleReport] = {}
        self.obstacle_reports_sent = 0
        self.frames_received: collections.Counter[str] = collections.Counter()
        self.reports_sent = 0
        limit = max(int(history_limit), 0)
        self._applied: collections.deque[tuple[int, tuple[float, float]]] = collections.deque(maxlen=limit)
        self._reports: collections.deque[StateReport] = collections.deque(maxlen=limit)
        self._modes: collections.deque[tuple[int, Mode, AckStatus]] = collections.deque(maxlen=limit)
        self._trips: collections.deque[tuple[float, float]] = collections.deque(maxlen=limit)

    @property
    def mode(self) -> Mode:
        """The robot's mode."""
        return Mode[self.robot.mode.name]

    @property
    def faults(self) -> FaultFlag:
        """Active fault flags."""
        return self._faults

    def history(self) -> EmulatorHistory:
        """A snapshot of what the robot did."""
        return EmulatorHistory(tuple(self._applied), tuple(self._reports), tuple(self._modes), tuple(self._trips))

    def take_outbox(self) -> list[Message]:
        """Remove and return the messages waiting to be sent."""
        out, self._outbox = self._outbox, []
        return out

    # ------------------------------------------------------------ faults
    def _raise(self, bits: FaultFlag) -> None:
        rising = bits & ~self._faults
        self._faults |= bits
        if rising:
            self._outbox.append(Fault(self.robot.time_s, self._faults, rising, self.mode))

    def _clear(self, bits: FaultFlag) -> None:
        self._faults &= ~bits

    def _fall_back(self) -> None:
        """Leave NAVIGATE for BALANCE (before the Fault that reports it is built)."""
        if self.robot.mode is DriverMode.NAVIGATE:
            self.robot.set_mode(DriverMode.BALANCE)

    # ------------------------------------------------------------ frames
    def handle(self, frame: DecodedFrame, now: float) -> None:
        """Process one CRC-valid host frame received at wall-clock time ``now`` (s)."""
        if frame.status is SequenceStatus.DUPLICATE:
            return
        message = frame.message
        self._clear(FaultFlag.NO_COMMAND)
        self._ack_seq = frame.seq
        self.frames_received[type(message).__name__] += 1
        if isinstance(message, LeanCommand):
            self._lean(frame.seq, message, now)
        elif isinstance(message, ModeCommand):
            status = self._switch(message.mode, now)
            self._modes.append((frame.seq, message.mode, status))
            self._outbox.append(Ack(self.robot.time_s, message.host_time, frame.seq, message.TYPE, status))
        elif isinstance(message, Heartbeat):
            self._outbox.append(Ack(self.robot.time_s, message.host_time, frame.seq, message.TYPE))

    def _lean(self, seq: int, message: LeanCommand, now: float) -> None:
        if self.robot.mode is not DriverMode.NAVIGATE:
            return
        clipped = self.robot.set_lean_reference(message.lean_array)
        self._last_lean = now
        self._applied.append((seq, message.lean))
        if clipped:
            self._raise(FaultFlag.LEAN_LIMITED)
        else:
            self._clear(FaultFlag.LEAN_LIMITED)

    def _switch(self, mode: Mode, now: float) -> AckStatus:
        current = self.mode
        if mode is current:
            return AckStatus.ACCEPTED
        if mode is Mode.NAVIGATE:
            if current is Mode.STOP:
                return AckStatus.REJECTED_STATE
            if self._faults & BLOCKING_FAULTS:
                return AckStatus.REJECTED_FAULT
        if not self.robot.set_mode(DriverMode[mode.name]):
            return AckStatus.REJECTED_FAULT
        if mode is Mode.NAVIGATE:
            self._clear(FaultFlag.WATCHDOG | FaultFlag.LEAN_LIMITED)
            self._last_lean = now  # armed: expires one timeout after the mode change
        return AckStatus.ACCEPTED

    # ------------------------------------------------------------ timers
    def poll(self, now: float) -> None:
        """Run the watchdog and the tilt check at wall-clock time ``now`` (s)."""
        robot = self.robot
        if (
            robot.mode is DriverMode.NAVIGATE
            and self._last_lean is not None
            and now - self._last_lean >= ROBOT_WATCHDOG_TIMEOUT_S
        ):
            self._fall_back()
            self._trips.append((self._last_lean, now))
            self._raise(FaultFlag.WATCHDOG)
        if robot.tilted or robot.fallen:
            self._fall_back()
            self._raise(FaultFlag.TILT_LIMIT)
        else:
            self._clear(FaultFlag.TILT_LIMIT)

    def watchdog_deadline(self) -> float | None:
        """Wall-clock time (s) at which the watchdog fires, or None if it is not armed."""
        if self.robot.mode is not DriverMode.NAVIGATE or self._last_lean is None:
            return None
        return self._last_lean + ROBOT_WATCHDOG_TIMEOUT_S

    def report_obstacles(self, script: Sequence[Obstacle], range_m: float | None) -> list[ObstacleReport]:
        """Queue an ObstacleReport per obstacle of ``script`` perceived now, and a ``gone`` one per obstacle lost.

        The robot perceives from its true position (perception is relative to
        the body, not to the state estimate); track numbers are indices in ``script``.
        """
        now = self.robot.time_s
        reports = [
            ObstacleReport(
                robot_time=now,
                obstacle_id=index,
                shape=ObstacleShape.BOX if seen.box else ObstacleShape.DISC,
                gone=False,
                center=seen.center,
                half_size=seen.half_size,
                velocity=seen.velocity,
            )
            for index, seen in perceive(script, now, self.robot.true_state[:2], range_m)
        ]
        tracked = {report.obstacle_id: report for report in reports}
        reports += [
            dataclasses.replace(last, robot_time=now, gone=True)
            for track, last in sorted(self._tracks.items())
            if track not in tracked
        ]
        self._tracks = tracked
        self._outbox.extend(reports)
        self.obstacle_reports_sent += len(reports)
        return reports

    def report(self, rx_dropped: int) -> StateReport:
        """Build the next StateReport; ``rx_dropped`` is the decoder's dropped-byte count so far."""
        if rx_dropped > self._rx_dropped:
            self._raise(FaultFlag.RX_ERRORS)
        else:
            self._clear(FaultFlag.RX_ERRORS)
        self._rx_dropped = rx_dropped
        measured = self.robot.measure()
        report = StateReport(
            robot_time=self.robot.time_s,
            position=measured[:4],
            shape=measured[4:],
            mode=self.mode,
            ack_seq=self._ack_seq,
            faults=self._faults,
        )
        self._reports.append(report)
        self._outbox.append(report)
        self.reports_sent += 1
        return report


class RobotEmulator:
    """The emulated robot serving the serial protocol on a pseudo-terminal.

    Parameters
    ----------
    params
        Physical parameters (default: the CMU ballbot).
    balancing
        Balancing LQR weights.
    config
        Clocks, report period, plant and link faults.
    obstacles
        Dynamic obstacles the robot perceives and reports.
    clock
        The wall clock the emulator serves on (default ``time.monotonic``):
        the robot clock (``time_scale``), report periods, the watchdog, link
        faults and blackouts all read it. A test passes a fake clock to check
        them exactly; the waits between passes stay real but short
        (at most ``MAX_SLEEP_S``).

    Examples
    --------
    In a test, serve from a background thread::

        with RobotEmulator(config=EmulatorConfig(time_scale=0.5)) as emulator:
            path = emulator.start()
            ...  # open `path` with the serial driver

    From the command line, ``robot-emulator`` calls :meth:`open`, prints the
    path and runs :meth:`serve` until SIGINT or SIGTERM.
    """

    def __init__(
        self,
        params: BallbotParams | None = None,
        balancing: BalancingConfig | None = None,
        config: EmulatorConfig | None = None,
        obstacles: Sequence[Obstacle] = (),
        *,
        clock: Clock = time.monotonic,
    ) -> None:
        self.config = EmulatorConfig() if config is None else config
        self._clock = clock
        self.obstacles = tuple(obstacles)
        if len(self.obstacles) > U16_LIMIT:
            raise ValueError(f"at most {U16_LIMIT} obstacles (track numbers are u16), got {len(self.obstacles)}")
        params = BallbotParams() if params is None else params
        self.robot = SimulatedRobot(
            params,
            BalancingConfig() if balancing is None else balancing,
            self.config.plant,
            step_s=params.inner_period_s,
        )
        self.firmware = RobotFirmware(self.robot, history_limit=self.config.history_limit)
        faults = self.config.faults
        seed = self.config.plant.seed if faults.seed is None else faults.seed
        to_robot_rng, to_host_rng = (np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(2))
        self._to_robot = FaultInjector(faults, "to_robot", to_robot_rng)
        self._to_host = FaultInjector(faults, "to_host", to_host_rng)
        self._splitter = FrameDecoder(accept=Direction.HOST_TO_ROBOT) if faults.affects("to_robot") else None
        self._decoder = FrameDecoder(accept=Direction.HOST_TO_ROBOT)
        self._seq = SequenceCounter()
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._vanish_requested = threading.Event()
        self._done = threading.Event()
        self._thread: threading.Thread | None = None
        self._master: int | None = None
        self._slave: int | None = None
        self._path: str | None = None
        self._session_start: float | None = None
        self._vanished = False
        self._unsent = 0
        self._slips = 0

    # ------------------------------------------------------------ lifecycle
    @property
    def device_path(self) -> str | None:
        """The pseudo-terminal slave path the host opens, once :meth:`open` ran."""
        return self._path

    def open(self) -> str:
        """Create the pseudo-terminal (raw mode) and return its slave device path."""
        if self._path is not None:
            return self._path
        master, slave = os.openpty()
        tty.setraw(slave)
        os.set_blocking(master, False)
        self._master, self._slave = master, slave
        self._path = os.ttyname(slave)
        return self._path

    def start(self) -> str:
        """Open the pseudo-terminal and serve it from a background thread; return its path."""
        path = self.open()
        if self._thread is None:
            self._thread = threading.Thread(target=self.serve, name="robot-emulator", daemon=True)
            self._thread.start()
        return path

    def stop(self, timeout_s: float = 5.0) -> None:
        """Stop serving, join the background thread and close the pseudo-terminal; idempotent."""
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout_s)
        self._close_pty()

    close = stop

    def __enter__(self) -> RobotEmulator:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.stop()

    def vanish(self, timeout_s: float = 5.0) -> None:
        """Make the port vanish now: close the pseudo-terminal and stop serving."""
        self._vanish_requested.set()
        if self._thread is not None and self._thread.is_alive():
            self._done.wait(timeout_s)
        else:
            self._close_pty()

    def blackout(self, duration_s: float, *, direction: str = "both", action: str = "delay") -> None:
        """Black out the link from now for ``duration_s`` (``action`` 'delay' or 'drop')."""
        if direction not in ("both", "to_robot", "to_host"):
            raise ValueError(f"direction must be 'both', 'to_robot' or 'to_host', got {direction!r}")
        now = self._clock()
        with self._lock:
            if direction in ("both", "to_robot"):
                if self._splitter is None:
                    self._splitter = FrameDecoder(accept=Direction.HOST_TO_ROBOT)
                self._to_robot.add_blackout(now, now + duration_s, action)  # type: ignore[arg-type]
            if direction in ("both", "to_host"):
                self._to_host.add_blackout(now, now + duration_s, action)  # type: ignore[arg-type]

    # ------------------------------------------------------------ inspection
    def status(self) -> EmulatorStatus:
        """A snapshot of the robot and the link (thread-safe)."""
        with self._lock:
            robot = self.robot
            return EmulatorStatus(
                robot_time_s=robot.time_s,
                mode=self.firmware.mode,
                faults=self.firmware.faults,
                true_state=robot.true_state,
                hold_position=robot.hold_position,
                lean_reference=robot.lean_reference,
                frames_received=dict(self.firmware.frames_received),
                reports_sent=self.firmware.reports_sent,
                obstacle_reports_sent=self.firmware.obstacle_reports_sent,
                decoder=self._decoder.stats,
                to_robot=self._to_robot.stats,
                to_host=self._to_host.stats,
                bytes_unsent=self._unsent,
                clock_slips=self._slips,
                session_started=self._session_start is not None,
                vanished=self._vanished,
            )

    def history(self) -> EmulatorHistory:
        """What the robot did so far (thread-safe)."""
        with self._lock:
            return self.firmware.history()

    # ------------------------------------------------------------ serving
    def serve(self, stop: threading.Event | None = None) -> None:
        """Serve the link until ``stop`` (or :meth:`stop`) is set or the port vanishes.

        Raises
        ------
        RuntimeError
            If the background thread of :meth:`start` is already serving.
        """
        thread = self._thread
        if thread is not None and thread.is_alive() and thread is not threading.current_thread():
            raise RuntimeError("the emulator is already serving from its background thread")
        self.open()
        stop_events = (self._stop,) if stop is None else (self._stop, stop)
        scale = self.config.time_scale
        dt = self.robot.step_s
        origin = self._clock() - self.robot.time_s / scale  # wall time of robot time 0
        next_report = next_obstacles = self._clock()
        try:
            while not any(event.is_set() for event in stop_events):
                now = self._clock()
                if self._should_vanish(now):
                    self._close_pty()
                    return
                with self._lock:
                    self._receive(self._read(), now)
                    origin = self._run_physics(origin, now)
                    self.firmware.poll(now)
                    if now >= next_report:
                        self.firmware.report(self._decoder.stats.bytes_dropped)
                        next_report = next_due(next_report, self.config.report_period_s, now)
                    if self.obstacles and now >= next_obstacles:
                        self.firmware.report_obstacles(self.obstacles, self.config.detection_range_m)
                        next_obstacles = next_due(next_obstacles, self.config.obstacle_report_period_s, now)
                    self._transmit(now)
                    wake = min(
                        t
                        for t in (
                            origin + (self.robot.time_s + dt) / scale,
                            next_report,
                            next_obstacles if self.obstacles else None,
                            self.firmware.watchdog_deadline(),
                            self._to_host.next_release(),
                            self._to_robot.next_release(),
                        )
                        if t is not None
                    )
                timeout = min(max(wake - self._clock(), 0.0), MAX_SLEEP_S)
                master = self._master
                if master is None:
                    return
                select.select([master], [], [], timeout)
        finally:
            self._done.set()

    def _should_vanish(self, now: float) -> bool:
        if self._vanish_requested.is_set():
            return True
        after = self.config.faults.vanish_after_s
        return after is not None and self._session_start is not None and now >= self._session_start + after

    def _close_pty(self) -> None:
        with self._lock:
            for fd in (self._master, self._slave):
                if fd is not None:
                    try:
                        os.close(fd)
                    except OSError:
                        pass
            if self._master is not None:
                self._vanished = True
            self._master = self._slave = None

    def _read(self) -> bytes:
        data = bytearray()
        master = self._master
        while master is not None:
            try:
                chunk = os.read(master, READ_CHUNK)
            except BlockingIOError:
                break
            except OSError as exc:
                if exc.errno == errno.EIO:  # no slave open: nothing to read
                    break
                raise
            if not chunk:
                break
            data += chunk
        return bytes(data)

    def _receive(self, data: bytes, now: float) -> None:
        if self._splitter is not None:
            for frame in self._splitter.feed(data):
                self._to_robot.push(frame.raw, now)
            data = self._to_robot.pop(now)
        for frame in self._decoder.feed(data):
            if self._session_start is None and frame.status is not SequenceStatus.DUPLICATE:
                self._session_start = now
                self._to_robot.start_session(now)
                self._to_host.start_session(now)
            self.firmware.handle(frame, now)

    def _run_physics(self, origin: float, now: float) -> float:
        scale = self.config.time_scale
        target = (now - origin) * scale
        if target - self.robot.time_s > self.config.max_lag_s:
            self._slips += 1
            origin = now - self.robot.time_s / scale
            target = self.robot.time_s
        for _ in range(MAX_STEPS_PER_PASS):
            if self.robot.time_s + self.robot.step_s > target + 1e-9:
                break
            self.robot.advance()
        return origin

    def _transmit(self, now: float) -> None:
        for message in self.firmware.take_outbox():
            self._to_host.push(encode(message, self._seq.next()), now)
        data = self._to_host.pop(now)
        if not data or self._master is None:
            return
        try:
            written = os.write(self._master, data)
        except BlockingIOError:
            written = 0
        except OSError as exc:
            if exc.errno != errno.EIO:
                raise
            written = 0
        self._unsent += len(data) - written
