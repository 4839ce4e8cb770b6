"""The ``serial`` driver: the host side of the serial protocol, over pyserial.

This is the only module of ballbotnav that imports pyserial. It opens the
port with :func:`serial.serial_for_url` (a device such as ``/dev/ttyUSB0``, a
pseudo-terminal served by the robot emulator, or any pyserial URL), and
implements the host rules of ``docs/serial-protocol.md``:

* a background I/O thread reads the port, decodes frames (corrupt frames are
  dropped by :class:`~ballbotnav.drivers.serial.protocol.FrameDecoder` before anyone
  sees them, duplicates are ignored), keeps the newest StateReport, sends a
  Heartbeat whenever nothing else went out for ``heartbeat_period_s``,
  retries unacknowledged ModeCommands every 20 ms, and watches the link;
* the supervisor's thread sends one LeanCommand per
  :meth:`SerialDriver.send_lean_reference` call and paces its ticks with
  :meth:`SerialDriver.wait_next_tick`. Lean commands are never repeated by
  the I/O thread: a stalled supervisor lets the robot's watchdog take over.

Link loss: 100 ms (``HOST_LINK_TIMEOUT_S``, host clock) without a valid
StateReport, or five ModeCommands without an Ack. The driver then stops
sending lean commands, commands BALANCE (best effort) and reports
``link_ok=False`` until the robot is heard again. When the robot falls back
on its own (watchdog or fault), the driver follows it out of NAVIGATE; only
:meth:`SerialDriver.set_mode` goes back. A port that cannot be opened or
vanishes raises :class:`~ballbotnav.errors.DriverError` from every call.
"""

from __future__ import annotations

import dataclasses
import threading
import time

import serial

from ballbotnav.drivers.serial.protocol import (
    HOST_LINK_TIMEOUT_S,
    MODE_MAX_ATTEMPTS,
    MODE_RETRY_PERIOD_S,
    SEQ_HALF_RANGE,
    SEQ_MODULUS,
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
    MessageType,
    Mode,
    ModeCommand,
    ObstacleReport,
    ObstacleShape,
    SequenceCounter,
    SequenceStatus,
    StateReport,
    encode,
)
from ballbotnav.drivers.settings import SerialDriverConfig
from ballbotnav.errors import DriverError
from ballbotnav.maps.obstacles import Obstacle
from ballbotnav.runtime.driver import Driver, DriverMode, RobotState, as_lean
from ballbotnav.runtime.pacing import Clock, Sleep, TickPacer
from ballbotnav.types import FloatArray

__all__ = ["SerialDriver", "SerialLinkStats"]

READ_TIMEOUT_S = 0.002
"""Longest the I/O thread blocks in one read before checking its timers."""
WRITE_TIMEOUT_S = 0.05
"""A write that cannot complete in this time is abandoned (the frame counts as lost)."""
JOIN_TIMEOUT_S = 2.0


@dataclasses.dataclass(frozen=True)
class SerialLinkStats:
    """Counters and events of a :class:`SerialDriver`'s link (host clock: the driver's ``clock``)."""

    decoder: DecoderStats
    reports: int
    """Valid, non-duplicate StateReports received."""
    leans_sent: int
    heartbeats_sent: int
    mode_frames_sent: int
    write_timeouts: int
    link_losses: tuple[tuple[float, float], ...]
    """``(last valid StateReport received, loss declared)`` per link loss."""
    restorations: int
    fallbacks: int
    """Times the robot left NAVIGATE on its own (watchdog, fault) and the driver followed."""
    round_trip_s: float | None
    """Latest Ack round-trip time."""
    obstacle_reports: int
    """Valid, non-duplicate ObstacleReports received."""
    overruns: int
    """Ticks that started more than one period late."""


@dataclasses.dataclass
class _ModeRequest:
    """A ModeCommand in flight (mutable, guarded by the driver lock)."""

    mode: DriverMode
    best_effort: bool
    seqs: set[int] = dataclasses.field(default_factory=set)
    attempts: int = 0
    next_send: float = 0.0
    accepted_at: float | None = None
    status: AckStatus | None = None
    done: bool = False


def _as_obstacle(report: ObstacleReport) -> Obstacle:
    """A reported obstacle as the supervisor sees it: observed at ``robot_time``, moving, no known end."""
    return Obstacle(
        center=report.center,
        half_size=report.half_size,
        box=report.shape is ObstacleShape.BOX,
        appear_s=max(report.robot_time, 0.0),
        velocity=report.velocity,
    )


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


def _not_before(seq: int, reference: int) -> bool:
    """``seq`` is ``reference`` or later, modulo 65536."""
    return (seq - reference) % SEQ_MODULUS < SEQ_HALF_RANGE


class SerialDriver(Driver):
    """A robot (or the robot emulator) behind a serial port.

    Parameters
    ----------
    port
        Device path or pyserial URL; default ``config.port``.
    config
        Rates and timeouts.
    clock, sleep
        The host clock that every timer of the driver reads (the link-loss
        timeout, mode retries, heartbeats, tick pacing, the connect timeout)
        and how :meth:`wait_next_tick` waits on it; default ``time.monotonic``
        and ``time.sleep``. A test's fake clock must move for the connect
        timeout and :meth:`set_mode`'s give-up bound to expire.

    Raises
    ------
    DriverError
        If no port is given, the port cannot be opened, or no StateReport
        arrives within ``config.connect_timeout_s``.
    """

    def __init__(
        self,
        port: str | None = None,
        config: SerialDriverConfig | None = None,
        *,
        clock: Clock = time.monotonic,
        sleep: Sleep = time.sleep,
    ) -> None:
        self.config = SerialDriverConfig() if config is None else config
        self._clock = clock
        self.port = self.config.port if port is None else port
        if not self.port:
            raise DriverError("serial driver: no port given (set serial.port to the robot's device)")
        try:
            port_object = serial.serial_for_url(
                self.port, baudrate=self.config.baud_rate, timeout=READ_TIMEOUT_S, write_timeout=WRITE_TIMEOUT_S
            )
        except (serial.SerialException, OSError, ValueError) as exc:
            raise DriverError(f"serial port {self.port}: cannot open: {_one_line(exc)}") from None
        try:
            port_object.reset_input_buffer()  # drop whatever the robot sent before we were listening
        except (serial.SerialException, OSError) as exc:
            port_object.close()
            raise DriverError(f"serial port {self.port}: cannot open: {_one_line(exc)}") from None
        self._serial = port_object
        self._cond = threading.Condition()
        self._decoder = FrameDecoder(accept=Direction.ROBOT_TO_HOST)
        self._seq = SequenceCounter()
        self._report: StateReport | None = None
        self._report_rx = 0.0
        self._reports = 0
        self._obstacles: dict[int, ObstacleReport] = {}
        self._obstacle_reports = 0
        # A session starts balancing: a robot found navigating (left so by a previous host) is
        # sent BALANCE by _follow at the first report; one found in STOP is followed there.
        self._commanded = DriverMode.BALANCE
        self._request: _ModeRequest | None = None
        self._link_lost = False
        self._restore_after: int | None = None
        self._losses: list[tuple[float, float]] = []
        self._restorations = 0
        self._fallbacks = 0
        self._failure: DriverError | None = None
        self._last_tx = 0.0
        self._counts = {"leans": 0, "heartbeats": 0, "modes": 0, "write_timeouts": 0}
        self._rtt: float | None = None
        self._pacer = TickPacer(clock, sleep)
        self._closing = threading.Event()
        self._closed = False
        self._thread = threading.Thread(target=self._run, name=f"serial-driver {self.port}", daemon=True)
        self._thread.start()
        self._connect()

    def _connect(self) -> None:
        deadline = self._clock() + self.config.connect_timeout_s
        with self._cond:
            while self._report is None and self._failure is None:
                left = deadline - self._clock()
                if left <= 0:
                    break
                self._cond.wait(left)
            failure, report = self._failure, self._report
        if report is None:
            self._shutdown()
            raise failure or DriverError(
                f"serial port {self.port}: no state report from the robot within {self.config.connect_timeout_s:g} s"
            )

    # ------------------------------------------------------------ interface
    @property
    def period_s(self) -> float:
        """Supervisor tick (s)."""
        return self.config.tick_period_s

    def read_state(self) -> RobotState:
        """The newest valid StateReport as a RobotState (``link_ok`` False if the link is lost)."""
        with self._cond:
            self._check()
            if not self._pending():  # bytes waiting are the I/O thread's to decode first
                self._watch_link(self._clock())
            report = self._report
            assert report is not None  # set before __init__ returns
            return RobotState(
                time_s=report.robot_time,
                position=report.position,
                shape=report.shape,
                mode=DriverMode[report.mode.name],
                link_ok=not self._link_lost,
                faults=frozenset(flag.name for flag in FaultFlag if flag in report.faults),
                obstacles=self._perceived(report.robot_time),
            )

    def send_lean_reference(self, lean: FloatArray) -> None:
        """Send one LeanCommand now, if navigating with the link up; otherwise do nothing."""
        lean = as_lean(lean)
        with self._cond:
            self._check()
            if self._commanded is DriverMode.NAVIGATE and not self._link_lost:
                self._send(LeanCommand(self._clock(), lean))
                self._counts["leans"] += 1

    def set_mode(self, mode: DriverMode) -> bool:
        """Send a ModeCommand, retrying every 20 ms, and wait for the Ack and the next report.

        Returns
        -------
        bool
            True when the robot accepted and reports the new mode; False when it
            refused, or did not answer five frames (the link is then lost).
        """
        if not isinstance(mode, DriverMode):
            raise ValueError(f"mode must be a DriverMode, got {mode!r}")
        give_up = self._clock() + (MODE_MAX_ATTEMPTS + 1) * MODE_RETRY_PERIOD_S + HOST_LINK_TIMEOUT_S + 1.0
        with self._cond:
            self._check()
            request = self._start_request(mode, best_effort=False, now=self._clock())
            while not request.done:
                self._check()
                left = give_up - self._clock()
                if left <= 0:  # the I/O thread is not keeping time (machine stalled): treat as lost
                    self._finish(request, None)
                    break
                self._cond.wait(min(left, MODE_RETRY_PERIOD_S))
            return request.status is AckStatus.ACCEPTED

    def wait_next_tick(self) -> RobotState:
        """Sleep until the next tick of the host clock and return the newest state."""
        self._pacer.wait(self.period_s)
        return self.read_state()

    def close(self) -> None:
        """Leave the robot balancing (if it was navigating), stop the I/O thread, close the port."""
        if self._closed:
            return
        with self._cond:
            navigating = self._failure is None and not self._link_lost and self._commanded is DriverMode.NAVIGATE
        if navigating:
            try:
                self.set_mode(DriverMode.BALANCE)
            except DriverError:
                pass
        self._shutdown()

    # --------------------------------------------------------------- extras
    def link_stats(self) -> SerialLinkStats:
        """A snapshot of the link's counters and events."""
        with self._cond:
            return SerialLinkStats(
                decoder=self._decoder.stats,
                reports=self._reports,
                leans_sent=self._counts["leans"],
                heartbeats_sent=self._counts["heartbeats"],
                mode_frames_sent=self._counts["modes"],
                write_timeouts=self._counts["write_timeouts"],
                link_losses=tuple(self._losses),
                restorations=self._restorations,
                fallbacks=self._fallbacks,
                round_trip_s=self._rtt,
                obstacle_reports=self._obstacle_reports,
                overruns=self._pacer.overruns,
            )

    @property
    def commanded_mode(self) -> DriverMode:
        """The mode the driver wants the robot in (after following any fallback)."""
        with self._cond:
            return self._commanded

    # ------------------------------------------------------- I/O thread
    def _run(self) -> None:
        try:
            self._serve()
        except BaseException as exc:  # the thread must never die silently: the driver fails instead
            with self._cond:
                self._fail(exc)
            raise

    def _serve(self) -> None:
        port = self._serial
        while not self._closing.is_set():
            try:
                data = port.read(port.in_waiting or 1)
            except (serial.SerialException, OSError) as exc:
                if not self._closing.is_set():
                    with self._cond:
                        self._fail(exc)
                return
            now = self._clock()
            with self._cond:
                try:
                    for frame in self._decoder.feed(data):
                        self._handle(frame, now)
                    self._watch_link(now)
                    self._service_request(now)
                    if now - self._last_tx >= self.config.heartbeat_period_s:
                        self._send(Heartbeat(now))
                        self._counts["heartbeats"] += 1
                except DriverError:
                    return

    def _handle(self, frame: DecodedFrame, now: float) -> None:
        if frame.status is SequenceStatus.DUPLICATE:
            return
        message: Message = frame.message
        if isinstance(message, StateReport):
            self._on_report(message, now)
        elif isinstance(message, Ack):
            self._rtt = now - message.host_time
            request = self._request
            if (
                request is not None
                and not request.done
                and message.acked_type is MessageType.MODE_COMMAND
                and message.acked_seq in request.seqs
                and request.status is None
            ):
                if message.status is AckStatus.ACCEPTED:
                    request.status = AckStatus.ACCEPTED
                    request.accepted_at = now
                    self._commanded = request.mode
                else:
                    self._finish(request, message.status)
        elif isinstance(message, Fault):
            self._follow(message.mode)
        elif isinstance(message, ObstacleReport):
            self._obstacle_reports += 1
            known = self._obstacles.get(message.obstacle_id)
            if known is None or message.robot_time >= known.robot_time:  # reordered: the newer report stands
                self._obstacles[message.obstacle_id] = message  # a gone report too, until it times out

    def _perceived(self, robot_time: float) -> tuple[Obstacle, ...]:
        """The obstacles reported within ``obstacle_timeout_s`` of ``robot_time``, by track number (lock held)."""
        oldest = robot_time - self.config.obstacle_timeout_s
        for track in [k for k, r in self._obstacles.items() if r.robot_time < oldest]:
            del self._obstacles[track]
        return tuple(
            _as_obstacle(self._obstacles[track]) for track in sorted(self._obstacles) if not self._obstacles[track].gone
        )

    def _on_report(self, report: StateReport, now: float) -> None:
        self._report = report
        self._report_rx = now
        self._reports += 1
        if self._link_lost:
            heard = self._restore_after is None or (
                not report.faults & FaultFlag.NO_COMMAND and _not_before(report.ack_seq, self._restore_after)
            )
            if heard:
                self._link_lost = False
                self._restore_after = None
                self._restorations += 1
        request = self._request
        if request is not None and not request.done and request.accepted_at is not None:
            self._finish(request, AckStatus.ACCEPTED)  # this report shows the mode the Ack confirmed
        self._follow(report.mode)
        self._cond.notify_all()

    def _follow(self, reported: Mode) -> None:
        """Reconcile the commanded mode with the robot's, in the safe direction only."""
        request = self._request
        if request is not None and not request.done:
            return
        mode = DriverMode[reported.name]
        if mode is self._commanded:
            return
        if self._commanded is DriverMode.NAVIGATE:
            self._commanded = mode  # the robot fell back on its own: follow it
            self._fallbacks += 1
        elif mode is DriverMode.NAVIGATE:
            self._start_request(self._commanded, best_effort=True, now=self._clock())
        else:
            self._commanded = mode  # BALANCE versus STOP (e.g. the robot restarted): its mode is the truth

    def _watch_link(self, now: float) -> None:
        if not self._link_lost and self._report is not None and now - self._report_rx > HOST_LINK_TIMEOUT_S:
            self._declare_lost(now, self._report_rx)

    def _declare_lost(self, now: float, last_valid: float, *, until_heard: bool = False) -> None:
        self._link_lost = True
        self._losses.append((last_valid, now))
        self._restore_after = self._seq.peek if until_heard else None
        self._commanded = DriverMode.BALANCE
        self._start_request(DriverMode.BALANCE, best_effort=True, now=now)
        self._cond.notify_all()

    # ----------------------------------------------------- mode requests
    def _start_request(self, mode: DriverMode, *, best_effort: bool, now: float) -> _ModeRequest:
        old = self._request
        if old is not None and not old.done:
            self._finish(old, None)
        request = _ModeRequest(mode, best_effort)
        self._request = request
        self._send_mode(request, now)
        return request

    def _send_mode(self, request: _ModeRequest, now: float) -> None:
        seq = self._send(ModeCommand(self._clock(), Mode[request.mode.name]))
        request.seqs.add(seq)
        request.attempts += 1
        request.next_send = now + MODE_RETRY_PERIOD_S
        self._counts["modes"] += 1

    def _service_request(self, now: float) -> None:
        request = self._request
        if request is None or request.done:
            return
        if request.accepted_at is not None:
            return  # acknowledged; waiting for the next report (or the link timeout)
        if now < request.next_send:
            return
        if request.attempts < MODE_MAX_ATTEMPTS:
            self._send_mode(request, now)
            return
        self._finish(request, None)
        if not request.best_effort and not self._link_lost:
            self._declare_lost(now, self._report_rx, until_heard=True)

    def _finish(self, request: _ModeRequest, status: AckStatus | None) -> None:
        request.status = status
        request.done = True
        self._cond.notify_all()

    # ---------------------------------------------------------- plumbing
    def _send(self, message: Message) -> int:
        """Encode and write one frame (lock held); return its seq. Raises DriverError if the port failed."""
        seq = self._seq.next()
        try:
            self._serial.write(encode(message, seq))
        except serial.SerialTimeoutException:
            self._counts["write_timeouts"] += 1
        except (serial.SerialException, OSError) as exc:
            self._fail(exc)
            raise DriverError(str(self._failure)) from None
        self._last_tx = self._clock()
        return seq

    def _fail(self, exc: BaseException) -> None:
        if self._failure is None:
            self._failure = DriverError(f"serial port {self.port}: failed or vanished: {_one_line(exc)}")
            self._link_lost = True
            self._losses.append((self._report_rx, self._clock()))
        self._cond.notify_all()

    def _pending(self) -> bool:
        """Whether received bytes wait in the port's buffer (lock held)."""
        try:
            return bool(self._serial.in_waiting)
        except (serial.SerialException, OSError) as exc:
            self._fail(exc)
            raise DriverError(str(self._failure)) from None

    def _check(self) -> None:
        if self._closed:
            raise DriverError(f"serial port {self.port}: driver used after close()")
        if self._failure is not None:
            raise DriverError(str(self._failure))
        if not self._thread.is_alive() and not self._closing.is_set():
            self._fail(RuntimeError("the I/O thread stopped"))
            raise DriverError(str(self._failure))

    def _shutdown(self) -> None:
        self._closing.set()
        try:
            self._serial.cancel_read()
        except (serial.SerialException, OSError, AttributeError):
            pass
        if self._thread is not threading.current_thread():
            self._thread.join(JOIN_TIMEOUT_S)
        try:
            self._serial.close()
        except (serial.SerialException, OSError):
            pass
        self._closed = True
