"""Message value types of the host-robot serial protocol.

One frozen dataclass per message type, with the enums its fields use. Every
message knows its type code (``TYPE``) and its fixed little-endian payload
layout (``WIRE``, a :class:`struct.Struct`); :mod:`ballbotnav.drivers.serial.protocol`
puts them into frames. ``docs/serial-protocol.md`` documents each layout.

Messages store their numbers at wire precision: float32 fields are rounded to
float32 on construction, so a decoded message equals the one encoded, exactly.
Values that cannot go on the wire (non-finite floats, integers out of range,
unknown enum values or fault bits) raise :class:`ValueError` on construction;
a received frame carrying one is dropped by the decoder.

Conventions: lean 2-vectors are ``[roll, pitch]``; positive pitch leans
towards +x, positive roll towards +y (see :mod:`ballbotnav.types`).
"""

from __future__ import annotations

import enum
import functools
import math
import operator
import struct
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, ClassVar, TypeAlias

import numpy as np

from ballbotnav.types import FloatArray

U16_LIMIT = 1 << 16
"""Sequence numbers and other u16 fields lie in [0, U16_LIMIT)."""

_F32 = struct.Struct("<f")


class Direction(enum.Enum):
    """Which way a message travels."""

    HOST_TO_ROBOT = "host_to_robot"
    ROBOT_TO_HOST = "robot_to_host"


class MessageType(enum.IntEnum):
    """The type byte; the high bit is set on robot-to-host messages."""

    LEAN_COMMAND = 0x01
    MODE_COMMAND = 0x02
    HEARTBEAT = 0x03
    STATE_REPORT = 0x81
    ACK = 0x82
    FAULT = 0x83
    OBSTACLE_REPORT = 0x84

    @property
    def direction(self) -> Direction:
        """The direction this type travels in."""
        return Direction.ROBOT_TO_HOST if self & 0x80 else Direction.HOST_TO_ROBOT


class Mode(enum.IntEnum):
    """Robot operating mode; 0 is deliberately not a mode."""

    BALANCE = 1
    """Inner controller holds the current position with zero lean reference."""
    NAVIGATE = 2
    """Inner controller tracks the latest LeanCommand (watchdog armed)."""
    STOP = 3
    """Robot comes to rest upright and disables its ball motors."""


class ObstacleShape(enum.IntEnum):
    """Outline of a reported obstacle; 0 is deliberately not a shape."""

    DISC = 1
    """A disc: ``half_size`` holds its radius twice."""
    BOX = 2
    """An axis-aligned box: ``half_size`` holds its half width and half height."""


class FaultFlag(enum.IntFlag):
    """Robot status and fault bits (u16); undefined bits must be zero."""

    NO_COMMAND = 0x0001
    """No valid host frame received since the robot started; ``ack_seq`` is meaningless."""
    WATCHDOG = 0x0002
    """The navigation watchdog expired and forced BALANCE; cleared by an accepted NAVIGATE."""
    TILT_LIMIT = 0x0004
    """Body lean beyond the robot's safe limit."""
    MOTOR = 0x0008
    """Motor amplifier or drive fault."""
    SENSOR = 0x0010
    """IMU or encoder fault."""
    LOW_BATTERY = 0x0020
    """Battery voltage below the warning threshold."""
    RX_ERRORS = 0x0040
    """The robot's decoder dropped bytes or frames since its previous StateReport."""
    LEAN_LIMITED = 0x0080
    """The last lean reference exceeded the robot's limit and was clipped."""


FAULT_MASK = functools.reduce(operator.or_, (int(f) for f in FaultFlag), 0)
"""All defined :class:`FaultFlag` bits."""
BLOCKING_FAULTS = FaultFlag.TILT_LIMIT | FaultFlag.MOTOR | FaultFlag.SENSOR
"""Faults that make the robot refuse NAVIGATE (Ack status REJECTED_FAULT)."""


class AckStatus(enum.IntEnum):
    """What the robot did with an acknowledged host frame."""

    ACCEPTED = 0
    REJECTED_FAULT = 1
    """A blocking fault is active."""
    REJECTED_STATE = 2
    """The transition is not allowed from the current mode (STOP -> NAVIGATE)."""


# --------------------------------------------------------------------------- field checks


def _f64(name: str, value: Any) -> float:
    number = float(value)
    if not math.isfinite(number):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return number


def _f32(name: str, value: Any) -> float:
    number = _f64(name, value)
    try:
        (rounded,) = _F32.unpack(_F32.pack(number))
    except OverflowError:
        raise ValueError(f"{name}={number!r} is outside the float32 range") from None
    return float(rounded)


def _f32_vector(name: str, value: Any, size: int) -> tuple[float, ...]:
    array = np.asarray(value, dtype=np.float64)
    if array.shape != (size,):
        raise ValueError(f"{name} must have shape ({size},), got {array.shape}")
    return tuple(_f32(f"{name}[{i}]", x) for i, x in enumerate(array))


def check_u16(name: str, value: Any) -> int:
    """Return ``value`` as an int in [0, 65535]; raise ValueError (naming ``name``) if it is not."""
    number = operator.index(value)
    if not 0 <= number < U16_LIMIT:
        raise ValueError(f"{name} must be in [0, 65535], got {number}")
    return number


def _faults(name: str, value: Any) -> FaultFlag:
    bits = operator.index(value)
    if bits < 0 or bits & ~FAULT_MASK:
        raise ValueError(f"{name}=0x{bits:X} has bits outside the defined FaultFlag mask 0x{FAULT_MASK:X}")
    return FaultFlag(bits)


def _member(enum_type: type[enum.IntEnum], name: str, value: Any) -> Any:
    try:
        return enum_type(operator.index(value))
    except ValueError:
        raise ValueError(f"{name}={value!r} is not a valid {enum_type.__name__}") from None


def _set(obj: object, **values: Any) -> None:
    for key, value in values.items():
        object.__setattr__(obj, key, value)


# --------------------------------------------------------------------------- messages


@dataclass(frozen=True)
class LeanCommand:
    """Host -> robot: the body-lean reference for the inner balancing controller.

    Parameters
    ----------
    host_time : float
        Host monotonic time stamp (s) when the reference was computed (float64).
    lean : (2,) array-like
        Lean reference ``[roll, pitch]`` (rad), stored as float32-rounded
        floats. Positive pitch leans towards +x, positive roll towards +y.
    """

    TYPE: ClassVar[MessageType] = MessageType.LEAN_COMMAND
    WIRE: ClassVar[struct.Struct] = struct.Struct("<dff")

    host_time: float
    lean: tuple[float, float]

    def __post_init__(self) -> None:
        _set(self, host_time=_f64("host_time", self.host_time), lean=_f32_vector("lean", self.lean, 2))

    @property
    def roll(self) -> float:
        """Roll reference (rad), the lean towards +y."""
        return self.lean[0]

    @property
    def pitch(self) -> float:
        """Pitch reference (rad), the lean towards +x."""
        return self.lean[1]

    @property
    def lean_array(self) -> FloatArray:
        """(2,) ``[roll, pitch]`` (rad) as a new float64 array."""
        return np.array(self.lean, dtype=np.float64)

    def wire_values(self) -> tuple[Any, ...]:
        """The payload fields in ``WIRE`` order."""
        return (self.host_time, *self.lean)

    @classmethod
    def from_wire_values(cls, values: tuple[Any, ...]) -> LeanCommand:
        """Build the message from ``WIRE.unpack`` output; ValueError if invalid."""
        return cls(values[0], values[1:3])


@dataclass(frozen=True)
class ModeCommand:
    """Host -> robot: switch operating mode; the robot answers with an :class:`Ack`.

    Parameters
    ----------
    host_time : float
        Host monotonic time stamp (s), echoed in the Ack.
    mode : Mode
        Requested mode.
    """

    TYPE: ClassVar[MessageType] = MessageType.MODE_COMMAND
    WIRE: ClassVar[struct.Struct] = struct.Struct("<dB")

    host_time: float
    mode: Mode

    def __post_init__(self) -> None:
        _set(self, host_time=_f64("host_time", self.host_time), mode=_member(Mode, "mode", self.mode))

    def wire_values(self) -> tuple[Any, ...]:
        """The payload fields in ``WIRE`` order."""
        return (self.host_time, self.mode)

    @classmethod
    def from_wire_values(cls, values: tuple[Any, ...]) -> ModeCommand:
        """Build the message from ``WIRE.unpack`` output; ValueError if invalid."""
        return cls(*values)


@dataclass(frozen=True)
class Heartbeat:
    """Host -> robot: keep-alive when no lean commands flow; answered by an :class:`Ack`.

    Parameters
    ----------
    host_time : float
        Host monotonic time stamp (s), echoed in the Ack (round-trip time).
    """

    TYPE: ClassVar[MessageType] = MessageType.HEARTBEAT
    WIRE: ClassVar[struct.Struct] = struct.Struct("<d")

    host_time: float

    def __post_init__(self) -> None:
        _set(self, host_time=_f64("host_time", self.host_time))

    def wire_values(self) -> tuple[Any, ...]:
        """The payload fields in ``WIRE`` order."""
        return (self.host_time,)

    @classmethod
    def from_wire_values(cls, values: tuple[Any, ...]) -> Heartbeat:
        """Build the message from ``WIRE.unpack`` output; ValueError if invalid."""
        return cls(*values)


@dataclass(frozen=True)
class StateReport:
    """Robot -> host: the measured state, sent at >= 100 Hz in every mode.

    Parameters
    ----------
    robot_time : float
        Robot clock (s since robot start) when the state was sampled (float64).
    position : (4,) array-like
        Position state ``[x, y, x', y']`` (m, m/s), float32-rounded.
    shape : (4,) array-like
        Shape state ``[roll, pitch, roll', pitch']`` (rad, rad/s), float32-rounded.
    mode : Mode
        The mode the robot is in.
    ack_seq : int
        Sequence number of the last valid host frame the robot processed.
    faults : FaultFlag
        Active status and fault bits.
    """

    TYPE: ClassVar[MessageType] = MessageType.STATE_REPORT
    WIRE: ClassVar[struct.Struct] = struct.Struct("<dffffffffHHB")

    robot_time: float
    position: tuple[float, float, float, float]
    shape: tuple[float, float, float, float]
    mode: Mode
    ack_seq: int
    faults: FaultFlag = FaultFlag(0)

    def __post_init__(self) -> None:
        _set(
            self,
            robot_time=_f64("robot_time", self.robot_time),
            position=_f32_vector("position", self.position, 4),
            shape=_f32_vector("shape", self.shape, 4),
            mode=_member(Mode, "mode", self.mode),
            ack_seq=check_u16("ack_seq", self.ack_seq),
            faults=_faults("faults", self.faults),
        )

    @property
    def position_array(self) -> FloatArray:
        """(4,) position state ``[x, y, x', y']`` as a new float64 array."""
        return np.array(self.position, dtype=np.float64)

    @property
    def shape_array(self) -> FloatArray:
        """(4,) shape state ``[roll, pitch, roll', pitch']`` as a new float64 array."""
        return np.array(self.shape, dtype=np.float64)

    @property
    def full_state(self) -> FloatArray:
        """(8,) full state: position state followed by shape state."""
        return np.array(self.position + self.shape, dtype=np.float64)

    def wire_values(self) -> tuple[Any, ...]:
        """The payload fields in ``WIRE`` order."""
        return (self.robot_time, *self.position, *self.shape, self.ack_seq, self.faults, self.mode)

    @classmethod
    def from_wire_values(cls, values: tuple[Any, ...]) -> StateReport:
        """Build the message from ``WIRE.unpack`` output; ValueError if invalid."""
        return cls(values[0], values[1:5], values[5:9], values[11], values[9], values[10])


@dataclass(frozen=True)
class Ack:
    """Robot -> host: answer to a :class:`ModeCommand` or :class:`Heartbeat`.

    Parameters
    ----------
    robot_time : float
        Robot clock (s) when the acknowledged frame was processed.
    host_time : float
        ``host_time`` of the acknowledged frame, echoed unchanged.
    acked_seq : int
        Sequence number of the acknowledged host frame.
    acked_type : MessageType
        Type of the acknowledged frame (a host-to-robot type).
    status : AckStatus
        Whether the command was carried out.
    """

    TYPE: ClassVar[MessageType] = MessageType.ACK
    WIRE: ClassVar[struct.Struct] = struct.Struct("<ddHBB")

    robot_time: float
    host_time: float
    acked_seq: int
    acked_type: MessageType
    status: AckStatus = AckStatus.ACCEPTED

    def __post_init__(self) -> None:
        acked_type = _member(MessageType, "acked_type", self.acked_type)
        if acked_type.direction is not Direction.HOST_TO_ROBOT:
            raise ValueError(f"acked_type={acked_type.name} is not a host-to-robot message type")
        _set(
            self,
            robot_time=_f64("robot_time", self.robot_time),
            host_time=_f64("host_time", self.host_time),
            acked_seq=check_u16("acked_seq", self.acked_seq),
            acked_type=acked_type,
            status=_member(AckStatus, "status", self.status),
        )

    def wire_values(self) -> tuple[Any, ...]:
        """The payload fields in ``WIRE`` order."""
        return (self.robot_time, self.host_time, self.acked_seq, self.acked_type, self.status)

    @classmethod
    def from_wire_values(cls, values: tuple[Any, ...]) -> Ack:
        """Build the message from ``WIRE.unpack`` output; ValueError if invalid."""
        return cls(*values)


@dataclass(frozen=True)
class Fault:
    """Robot -> host: sent at once when a fault bit rises (e.g. the watchdog fired).

    Parameters
    ----------
    robot_time : float
        Robot clock (s) when the fault was raised.
    faults : FaultFlag
        All active bits after the event.
    raised : FaultFlag
        The bits that rose in this event; a subset of ``faults``.
    mode : Mode
        The mode the robot is in after reacting to the fault.
    """

    TYPE: ClassVar[MessageType] = MessageType.FAULT
    WIRE: ClassVar[struct.Struct] = struct.Struct("<dHHB")

    robot_time: float
    faults: FaultFlag
    raised: FaultFlag
    mode: Mode

    def __post_init__(self) -> None:
        faults = _faults("faults", self.faults)
        raised = _faults("raised", self.raised)
        if raised & ~faults:
            raise ValueError(f"raised=0x{int(raised):X} has bits not set in faults=0x{int(faults):X}")
        _set(
            self,
            robot_time=_f64("robot_time", self.robot_time),
            faults=faults,
            raised=raised,
            mode=_member(Mode, "mode", self.mode),
        )

    def wire_values(self) -> tuple[Any, ...]:
        """The payload fields in ``WIRE`` order."""
        return (self.robot_time, self.faults, self.raised, self.mode)

    @classmethod
    def from_wire_values(cls, values: tuple[Any, ...]) -> Fault:
        """Build the message from ``WIRE.unpack`` output; ValueError if invalid."""
        return cls(*values)


@dataclass(frozen=True)
class ObstacleReport:
    """Robot -> host: one obstacle the robot's perception tracks, or the news that it lost one.

    A robot sends one report per tracked obstacle at its perception rate
    (the emulator: every ``obstacle_report_period_s``), and one report with
    ``gone`` set when it stops seeing an obstacle. The host forgets an
    obstacle on a ``gone`` report or when no report of it came for its
    ``obstacle_timeout_s``.

    Parameters
    ----------
    robot_time : float
        Robot clock (s) of the observation (float64).
    obstacle_id : int
        The robot's track number (u16); reports of one obstacle share it.
    shape : ObstacleShape
        Disc or axis-aligned box.
    gone : bool
        The robot no longer sees this obstacle (the other fields repeat its last report).
    center : (2,) array-like
        Centre ``[x, y]`` (m, map frame) at ``robot_time``, float32-rounded.
    half_size : (2,) array-like
        ``[r, r]`` for a disc, ``[hx, hy]`` for a box (m, > 0), float32-rounded.
    velocity : (2,) array-like
        Estimated velocity ``[vx, vy]`` (m/s), float32-rounded.
    """

    TYPE: ClassVar[MessageType] = MessageType.OBSTACLE_REPORT
    WIRE: ClassVar[struct.Struct] = struct.Struct("<dHBBffffff")

    robot_time: float
    obstacle_id: int
    shape: ObstacleShape
    gone: bool
    center: tuple[float, float]
    half_size: tuple[float, float]
    velocity: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        gone = operator.index(self.gone)
        if gone not in (0, 1):
            raise ValueError(f"gone must be 0 or 1, got {gone}")
        shape = _member(ObstacleShape, "shape", self.shape)
        half = _f32_vector("half_size", self.half_size, 2)
        if not all(h > 0.0 for h in half):
            raise ValueError(f"half_size must be > 0, got {list(half)}")
        if shape is ObstacleShape.DISC and half[0] != half[1]:
            raise ValueError(f"a disc has one radius, got half_size {list(half)}")
        _set(
            self,
            robot_time=_f64("robot_time", self.robot_time),
            obstacle_id=check_u16("obstacle_id", self.obstacle_id),
            shape=shape,
            gone=bool(gone),
            center=_f32_vector("center", self.center, 2),
            half_size=half,
            velocity=_f32_vector("velocity", self.velocity, 2),
        )

    def wire_values(self) -> tuple[Any, ...]:
        """The payload fields in ``WIRE`` order."""
        return (self.robot_time, self.obstacle_id, self.shape, int(self.gone), *self.center, *self.half_size,
                *self.velocity)

    @classmethod
    def from_wire_values(cls, values: tuple[Any, ...]) -> ObstacleReport:
        """Build the message from ``WIRE.unpack`` output; ValueError if invalid."""
        return cls(values[0], values[1], values[2], values[3], values[4:6], values[6:8], values[8:10])


Message: TypeAlias = LeanCommand | ModeCommand | Heartbeat | StateReport | Ack | Fault | ObstacleReport
"""Any protocol message."""

MESSAGE_CLASSES: Mapping[MessageType, type[Message]] = MappingProxyType(
    {cls.TYPE: cls for cls in (LeanCommand, ModeCommand, Heartbeat, StateReport, Ack, Fault, ObstacleReport)}
)
"""The message class of every type code."""
