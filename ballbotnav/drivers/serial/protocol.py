"""Framing of the host-robot serial protocol: encoder, decoder, sequence numbers.

This module is the wire format and nothing else. It does no I/O and knows no
serial port; the serial driver and the robot emulator both build on it, and
``docs/serial-protocol.md`` is its normative description (the tests check the
two agree). The message value types live in :mod:`ballbotnav.drivers.serial.messages`
and are re-exported here, so ``from ballbotnav.drivers.serial.protocol import ...``
gives the whole protocol API.

Frame (little-endian)::

    offset  size  field
    0       2     sync      0xBA 0x11
    2       1     version   PROTOCOL_VERSION
    3       1     type      MessageType
    4       2     seq       u16, per direction, +1 per frame, wraps 65535 -> 0
    6       2     length    payload bytes, fixed per type
    8       N     payload
    8+N     4     crc       CRC-32 (zlib) of bytes 2 .. 8+N-1
"""

from __future__ import annotations

import enum
import struct
from dataclasses import dataclass, field, fields

from ballbotnav.drivers.serial.crc import CRC32
from ballbotnav.drivers.serial.messages import (
    BLOCKING_FAULTS,
    FAULT_MASK,
    MESSAGE_CLASSES,
    U16_LIMIT,
    Ack,
    AckStatus,
    Direction,
    Fault,
    FaultFlag,
    Heartbeat,
    LeanCommand,
    Message,
    MessageType,
    Mode,
    ModeCommand,
    ObstacleReport,
    ObstacleShape,
    StateReport,
    check_u16,
)

__all__ = [
    "BLOCKING_FAULTS",
    "CRC_SIZE",
    "FAULT_MASK",
    "HEADER_FORMAT",
    "HEADER_SIZE",
    "HEARTBEAT_MAX_PERIOD_S",
    "HOST_LINK_TIMEOUT_S",
    "LEAN_COMMAND_MAX_PERIOD_S",
    "MAX_FRAME_SIZE",
    "MESSAGE_CLASSES",
    "MODE_MAX_ATTEMPTS",
    "MODE_RETRY_PERIOD_S",
    "PROTOCOL_VERSION",
    "ROBOT_WATCHDOG_TIMEOUT_S",
    "SEQ_HALF_RANGE",
    "SEQ_MODULUS",
    "STATE_REPORT_MAX_PERIOD_S",
    "SYNC",
    "Ack",
    "AckStatus",
    "DecodedFrame",
    "DecoderStats",
    "Direction",
    "Fault",
    "FaultFlag",
    "FrameDecoder",
    "Heartbeat",
    "LeanCommand",
    "Message",
    "MessageType",
    "Mode",
    "ModeCommand",
    "ObstacleReport",
    "ObstacleShape",
    "SequenceCounter",
    "SequenceStatus",
    "SequenceTracker",
    "StateReport",
    "decode_frame",
    "encode",
    "frame_size",
]

PROTOCOL_VERSION = 1
SYNC = b"\xba\x11"
HEADER_SIZE = 8
CRC_SIZE = CRC32.size
SEQ_MODULUS = U16_LIMIT
SEQ_HALF_RANGE = SEQ_MODULUS // 2

LEAN_COMMAND_MAX_PERIOD_S = 0.010
"""In NAVIGATE mode the host sends a LeanCommand at least this often (>= 100 Hz)."""
STATE_REPORT_MAX_PERIOD_S = 0.010
"""The robot sends a StateReport at least this often (>= 100 Hz), in every mode."""
HEARTBEAT_MAX_PERIOD_S = 0.050
"""When it sends no LeanCommand, the host sends a Heartbeat at least this often."""
ROBOT_WATCHDOG_TIMEOUT_S = 0.100
"""In NAVIGATE mode the robot falls back to BALANCE this long after the last valid LeanCommand."""
HOST_LINK_TIMEOUT_S = 0.100
"""The host declares the link lost this long after the last valid StateReport."""
MODE_RETRY_PERIOD_S = 0.020
"""The host resends an unacknowledged ModeCommand after this long."""
MODE_MAX_ATTEMPTS = 5
"""The host gives up (link lost) after this many unacknowledged ModeCommand frames."""

HEADER_FORMAT = "<2sBBHH"
"""struct format of the header: sync, version, type, seq, length."""
_HEADER = struct.Struct(HEADER_FORMAT)
_CRC = struct.Struct("<I")

MAX_FRAME_SIZE = HEADER_SIZE + max(cls.WIRE.size for cls in MESSAGE_CLASSES.values()) + CRC_SIZE
"""Largest frame in bytes; the decoder never buffers more."""


def frame_size(message_type: MessageType) -> int:
    """Total bytes on the wire (header, payload, CRC) of one frame of ``message_type``."""
    return HEADER_SIZE + MESSAGE_CLASSES[message_type].WIRE.size + CRC_SIZE


def encode(message: Message, seq: int) -> bytes:
    """Encode one message as a complete frame.

    Parameters
    ----------
    message : Message
        The message to send.
    seq : int
        The sender's sequence number for this frame, in [0, 65535].

    Returns
    -------
    bytes
        Sync, header, payload and CRC-32, ready to write to the link.

    Raises
    ------
    TypeError
        If ``message`` is not a protocol message.
    ValueError
        If ``seq`` is out of range.
    """
    cls = type(message)
    if MESSAGE_CLASSES.get(getattr(cls, "TYPE", None)) is not cls:  # type: ignore[arg-type]
        raise TypeError(f"cannot encode {cls.__name__}: not a protocol message")
    payload = cls.WIRE.pack(*message.wire_values())
    header = _HEADER.pack(SYNC, PROTOCOL_VERSION, cls.TYPE, check_u16("seq", seq), len(payload))
    body = header[len(SYNC) :] + payload
    return header + payload + _CRC.pack(CRC32.compute(body))


# --------------------------------------------------------------------------- sequence numbers


class SequenceCounter:
    """Sender side: hands out one sequence number per frame, wrapping at 65536.

    Parameters
    ----------
    start : int
        The first number handed out.
    """

    def __init__(self, start: int = 0) -> None:
        self._next = check_u16("start", start)

    @property
    def peek(self) -> int:
        """The number the next call of :meth:`next` returns."""
        return self._next

    def next(self) -> int:
        """Return the number for the next frame and advance."""
        seq = self._next
        self._next = (seq + 1) % SEQ_MODULUS
        return seq


class SequenceStatus(enum.Enum):
    """How a received frame's sequence number relates to the previous one."""

    NEW = "new"
    """The successor of the previous frame (or the first frame)."""
    GAP = "gap"
    """Ahead by 2 .. 32768: ``missed`` frames were lost in between."""
    DUPLICATE = "duplicate"
    """The same number as the previous frame: a repeat, to be ignored."""
    RESET = "reset"
    """Behind the previous frame: the sender restarted its counter."""



class SequenceTracker:
    """Receiver side: classifies sequence numbers of one direction, with wrap-around.

    With ``d = (seq - last) mod 65536``: ``d == 1`` is NEW, ``d == 0`` is a
    DUPLICATE, ``2 <= d <= 32768`` is a GAP of ``d - 1`` missed frames, and
    ``d > 32768`` (the number went backwards) is a RESET. Every class except
    DUPLICATE makes ``seq`` the new reference.
    """

    def __init__(self) -> None:
        self._last: int | None = None

    @property
    def last(self) -> int | None:
        """The reference number (last accepted frame), or None before the first."""
        return self._last

    def reset(self) -> None:
        """Forget the reference: the next frame is NEW."""
        self._last = None

    def classify(self, seq: int) -> tuple[SequenceStatus, int]:
        """Classify one received sequence number and update the reference.

        Parameters
        ----------
        seq : int
            The received number, in [0, 65535].

        Returns
        -------
        status : SequenceStatus
            The class of the frame.
        missed : int
            Frames lost between the reference and ``seq`` (non-zero only for GAP).
        """
        seq = check_u16("seq", seq)
        last = self._last
        if last is None:
            self._last = seq
            return SequenceStatus.NEW, 0
        ahead = (seq - last) % SEQ_MODULUS
        if ahead == 0:
            return SequenceStatus.DUPLICATE, 0
        self._last = seq
        if ahead == 1:
            return SequenceStatus.NEW, 0
        if ahead <= SEQ_HALF_RANGE:
            return SequenceStatus.GAP, ahead - 1
        return SequenceStatus.RESET, 0


# --------------------------------------------------------------------------- decoding


@dataclass(frozen=True)
class DecodedFrame:
    """One CRC-valid frame out of :meth:`FrameDecoder.feed`.

    Attributes
    ----------
    message : Message
        The decoded message.
    seq : int
        The sender's sequence number.
    status : SequenceStatus
        Its class relative to the previous frame; ignore DUPLICATE frames.
    missed : int
        Frames lost just before this one (GAP only).
    raw : bytes
        The exact frame bytes, sync to CRC.
    """

    message: Message
    seq: int
    status: SequenceStatus
    missed: int
    raw: bytes = field(repr=False)

    @property
    def type(self) -> MessageType:
        """The message type code."""
        return self.message.TYPE


@dataclass(frozen=True)
class DecoderStats:
    """A snapshot of a :class:`FrameDecoder`'s counters (all since its creation).

    ``bytes_received == bytes_dropped + sum(len(f.raw) for delivered f) + buffered``.
    The header counters (``bad_version``, ``unknown_type``, ``wrong_direction``,
    ``bad_length``) and ``crc_errors`` count rejected candidate frame starts;
    noise that happens to contain the sync bytes increments them too.
    """

    bytes_received: int = 0
    """Bytes passed to feed()."""
    bytes_dropped: int = 0
    """Bytes discarded: noise, rejected candidates and frames with invalid content."""
    frames: int = 0
    """CRC-valid frames delivered (duplicates included)."""
    crc_errors: int = 0
    bad_version: int = 0
    unknown_type: int = 0
    wrong_direction: int = 0
    """Known type travelling the other way (e.g. an echo of the sender's own frames)."""
    bad_length: int = 0
    """Length field differs from the fixed payload size of the type."""
    bad_payload: int = 0
    """CRC-valid frame whose content is invalid (non-finite float, bad enum or bits)."""
    duplicates: int = 0
    gaps: int = 0
    """GAP events."""
    frames_missed: int = 0
    """Sum of ``missed`` over GAP events."""
    sequence_resets: int = 0

    @property
    def rejected(self) -> int:
        """All rejected candidate frames (CRC, header and payload errors)."""
        return (
            self.crc_errors
            + self.bad_version
            + self.unknown_type
            + self.wrong_direction
            + self.bad_length
            + self.bad_payload
        )


_COUNTERS = tuple(f.name for f in fields(DecoderStats))


class FrameDecoder:
    """Incremental decoder: bytes in, CRC-valid frames out, resynchronising after garbage.

    Feed it whatever the link delivers, in chunks of any size. A candidate
    frame starts at each sync pattern; its header is checked as soon as its
    bytes arrive (version, type, direction, length equal to the type's fixed
    payload size), then its CRC, then its content. On any failure one byte is
    dropped and the hunt for the next sync pattern resumes from there, so a
    real frame right after (or inside) a corrupted one is still found. At most
    ``MAX_FRAME_SIZE - 1`` bytes stay buffered between calls.

    Parameters
    ----------
    accept : Direction or None
        Deliver only messages travelling this way (the host decodes
        ``ROBOT_TO_HOST``); frames of the other direction count as
        ``wrong_direction``. None accepts both.
    """

    def __init__(self, accept: Direction | None = None) -> None:
        self._accept = accept
        self._buffer = bytearray()
        self._tracker = SequenceTracker()
        self._counts = dict.fromkeys(_COUNTERS, 0)

    @property
    def stats(self) -> DecoderStats:
        """A snapshot of the counters."""
        return DecoderStats(**self._counts)

    @property
    def buffered(self) -> int:
        """Bytes held back waiting for the rest of a frame."""
        return len(self._buffer)

    @property
    def tracker(self) -> SequenceTracker:
        """The sequence tracker of the incoming direction."""
        return self._tracker

    def reset(self) -> None:
        """Discard buffered bytes (counted as dropped) and forget the sequence reference."""
        self._counts["bytes_dropped"] += len(self._buffer)
        self._buffer.clear()
        self._tracker.reset()

    def feed(self, data: bytes | bytearray | memoryview) -> list[DecodedFrame]:
        """Add received bytes; return the frames they complete, in order.

        Parameters
        ----------
        data : bytes-like
            The next bytes from the link (any length, possibly empty).

        Returns
        -------
        list of DecodedFrame
            Every CRC-valid, well-formed frame completed by ``data``.
        """
        counts = self._counts
        buf = self._buffer
        buf += data
        counts["bytes_received"] += len(data)
        frames: list[DecodedFrame] = []
        pos = 0
        end_of_data = len(buf)
        while pos < end_of_data:
            start = buf.find(SYNC, pos)
            if start < 0:
                keep = 1 if buf[end_of_data - 1] == SYNC[0] else 0
                counts["bytes_dropped"] += end_of_data - keep - pos
                pos = end_of_data - keep
                break
            counts["bytes_dropped"] += start - pos
            pos = start
            error, size = self._check_header(buf, pos, end_of_data - pos)
            if error is None:
                if not size or pos + size > end_of_data:
                    break  # a plausible frame start whose remaining bytes have not arrived yet
                error, frame = self._parse(bytes(buf[pos : pos + size]))
                if frame is not None:
                    frames.append(frame)
                    counts["frames"] += 1
                    pos += size
                    continue
                if error == "bad_payload":  # a real frame (CRC good) with invalid content: drop it whole
                    counts[error] += 1
                    counts["bytes_dropped"] += size
                    pos += size
                    continue
            counts[error] += 1
            counts["bytes_dropped"] += 1
            pos += 1
        del buf[:pos]
        return frames

    def _check_header(self, buf: bytearray, pos: int, available: int) -> tuple[str | None, int]:
        """Check the header bytes present so far; return (error counter or None, frame size or 0)."""
        if available > 2 and buf[pos + 2] != PROTOCOL_VERSION:
            return "bad_version", 0
        if available <= 3:
            return None, 0
        code = buf[pos + 3]
        if code not in MESSAGE_CLASSES:
            return "unknown_type", 0
        cls = MESSAGE_CLASSES[code]  # type: ignore[index]
        if self._accept is not None and cls.TYPE.direction is not self._accept:
            return "wrong_direction", 0
        if available < HEADER_SIZE:
            return None, 0
        (length,) = struct.unpack_from("<H", buf, pos + 6)
        if length != cls.WIRE.size:
            return "bad_length", 0
        return None, HEADER_SIZE + length + CRC_SIZE

    def _parse(self, raw: bytes) -> tuple[str | None, DecodedFrame | None]:
        """Check the CRC and content of one complete candidate frame."""
        body = raw[len(SYNC) : -CRC_SIZE]
        (received,) = _CRC.unpack_from(raw, len(raw) - CRC_SIZE)
        if CRC32.compute(body) != received:
            return "crc_errors", None
        _, _, code, seq, _ = _HEADER.unpack_from(raw)
        cls = MESSAGE_CLASSES[code]  # type: ignore[index]
        try:
            message = cls.from_wire_values(cls.WIRE.unpack_from(raw, HEADER_SIZE))
        except ValueError:
            return "bad_payload", None
        status, missed = self._tracker.classify(seq)
        if status is SequenceStatus.DUPLICATE:
            self._counts["duplicates"] += 1
        elif status is SequenceStatus.GAP:
            self._counts["gaps"] += 1
            self._counts["frames_missed"] += missed
        elif status is SequenceStatus.RESET:
            self._counts["sequence_resets"] += 1
        return None, DecodedFrame(message, seq, status, missed, raw)


def decode_frame(frame: bytes | bytearray | memoryview) -> tuple[Message, int]:
    """Decode exactly one complete frame, strictly.

    Parameters
    ----------
    frame : bytes-like
        One frame, sync to CRC, nothing before or after.

    Returns
    -------
    message : Message
        The decoded message.
    seq : int
        Its sequence number.

    Raises
    ------
    ValueError
        If ``frame`` is not exactly one valid frame; the message names the
        first check that failed.
    """
    decoder = FrameDecoder()
    frames = decoder.feed(frame)
    stats = decoder.stats
    if len(frames) == 1 and stats.bytes_dropped == 0 and decoder.buffered == 0:
        return frames[0].message, frames[0].seq
    if frames:
        raise ValueError(
            f"expected exactly one frame, found {len(frames)} frame(s) and other bytes in {len(frame)} bytes"
        )
    for name in ("bad_version", "unknown_type", "bad_length", "crc_errors", "bad_payload"):
        if getattr(stats, name):
            raise ValueError(f"invalid frame: {name.replace('_', ' ')} ({len(frame)} bytes)")
    if decoder.buffered:
        raise ValueError(f"incomplete frame: {len(frame)} bytes, header announces more")
    raise ValueError(f"no frame found: sync bytes {SYNC.hex(' ')} missing ({len(frame)} bytes)")
