"""Message value types: validation, wire precision, conventions, single-frame round trips."""

from __future__ import annotations

import dataclasses
import math
import struct

import numpy as np
import pytest

from ballbotnav.drivers.serial.crc import crc32
from ballbotnav.drivers.serial.protocol import (
    BLOCKING_FAULTS,
    FAULT_MASK,
    HEADER_SIZE,
    MAX_FRAME_SIZE,
    MESSAGE_CLASSES,
    SYNC,
    Ack,
    AckStatus,
    Direction,
    Fault,
    FaultFlag,
    Heartbeat,
    LeanCommand,
    MessageType,
    Mode,
    ModeCommand,
    ObstacleReport,
    ObstacleShape,
    StateReport,
    decode_frame,
    encode,
    frame_size,
)

FLOAT32_MAX = float(np.finfo(np.float32).max)

EXAMPLES = (
    LeanCommand(host_time=1.25, lean=(0.01, -0.02)),
    ModeCommand(host_time=2.5, mode=Mode.NAVIGATE),
    Heartbeat(host_time=3.75),
    StateReport(
        robot_time=4.0,
        position=(1.0, -2.0, 0.3, -0.4),
        shape=(0.05, -0.06, 0.7, -0.8),
        mode=Mode.BALANCE,
        ack_seq=65535,
        faults=FaultFlag.WATCHDOG | FaultFlag.RX_ERRORS,
    ),
    Ack(
        robot_time=5.0,
        host_time=2.5,
        acked_seq=17,
        acked_type=MessageType.MODE_COMMAND,
        status=AckStatus.REJECTED_FAULT,
    ),
    Fault(
        robot_time=6.0,
        faults=FaultFlag.WATCHDOG | FaultFlag.LOW_BATTERY,
        raised=FaultFlag.WATCHDOG,
        mode=Mode.BALANCE,
    ),
    ObstacleReport(
        robot_time=7.0,
        obstacle_id=65535,
        shape=ObstacleShape.BOX,
        gone=False,
        center=(2.5, -1.25),
        half_size=(0.3, 0.1),
        velocity=(-1.0, 0.2),
    ),
)


@pytest.mark.parametrize("message", EXAMPLES, ids=lambda m: type(m).__name__)
def test_round_trip_through_one_frame(message) -> None:
    frame = encode(message, seq=513)
    assert frame[:2] == SYNC
    assert len(frame) == frame_size(message.TYPE) <= MAX_FRAME_SIZE
    decoded, seq = decode_frame(frame)
    assert decoded == message and type(decoded) is type(message)
    assert seq == 513
    assert encode(decoded, seq) == frame


def test_every_type_has_an_example_and_a_distinct_payload_size() -> None:
    assert {type(m) for m in EXAMPLES} == set(MESSAGE_CLASSES.values())
    sizes = [cls.WIRE.size for cls in MESSAGE_CLASSES.values()]
    assert len(set(sizes)) == len(sizes)
    assert all(cls.WIRE.format.startswith("<") for cls in MESSAGE_CLASSES.values())


def test_directions() -> None:
    host = {t for t in MessageType if t.direction is Direction.HOST_TO_ROBOT}
    assert host == {MessageType.LEAN_COMMAND, MessageType.MODE_COMMAND, MessageType.HEARTBEAT}


def test_lean_convention_and_float32_storage() -> None:
    command = LeanCommand(host_time=0.0, lean=np.array([0.1, -0.2]))
    assert command.roll == float(np.float32(0.1))
    assert command.pitch == float(np.float32(-0.2))
    expected = np.array([0.1, -0.2], dtype=np.float32).astype(np.float64)
    np.testing.assert_array_equal(command.lean_array, expected)
    assert command.lean_array.dtype == np.float64
    assert isinstance(command.lean, tuple) and all(type(v) is float for v in command.lean)


def test_host_time_keeps_float64_precision() -> None:
    stamp = 86400.123456789
    assert LeanCommand(host_time=stamp, lean=(0, 0)).host_time == stamp
    decoded, _ = decode_frame(encode(Heartbeat(stamp), 0))
    assert decoded.host_time == stamp


def test_state_report_arrays_follow_the_state_orderings() -> None:
    report = EXAMPLES[3]
    stacked = np.concatenate([report.position_array, report.shape_array])
    np.testing.assert_array_equal(report.full_state, stacked)
    assert report.full_state.shape == (8,)
    assert report.position_array[0] == 1.0 and report.shape_array[1] == float(np.float32(-0.06))


def test_messages_are_frozen_and_hashable() -> None:
    for message in EXAMPLES:
        with pytest.raises(dataclasses.FrozenInstanceError):
            message.robot_time = 0.0  # type: ignore[misc]
        assert hash(message) == hash(dataclasses.replace(message))


def test_negative_zero_survives_the_wire() -> None:
    decoded, _ = decode_frame(encode(LeanCommand(0.0, (-0.0, 0.0)), 0))
    assert math.copysign(1.0, decoded.roll) == -1.0


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_values_are_refused(bad: float) -> None:
    with pytest.raises(ValueError, match="lean\\[1\\] must be finite"):
        LeanCommand(0.0, (0.0, bad))
    with pytest.raises(ValueError, match="host_time must be finite"):
        Heartbeat(bad)
    with pytest.raises(ValueError, match="shape\\[3\\]"):
        StateReport(0.0, (0, 0, 0, 0), (0, 0, 0, bad), Mode.BALANCE, 0)


def test_float32_overflow_is_refused() -> None:
    LeanCommand(0.0, (FLOAT32_MAX, -FLOAT32_MAX))
    with pytest.raises(ValueError, match="float32 range"):
        LeanCommand(0.0, (0.0, 1e39))


def test_vector_shapes_are_checked() -> None:
    with pytest.raises(ValueError, match="lean must have shape \\(2,\\)"):
        LeanCommand(0.0, (0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="position must have shape \\(4,\\)"):
        StateReport(0.0, np.zeros((2, 2)), (0, 0, 0, 0), Mode.BALANCE, 0)


def test_enums_and_integers_are_checked() -> None:
    assert ModeCommand(0.0, 2).mode is Mode.NAVIGATE
    with pytest.raises(ValueError, match="mode=0 is not a valid Mode"):
        ModeCommand(0.0, 0)
    with pytest.raises(ValueError, match="ack_seq must be in"):
        StateReport(0.0, (0, 0, 0, 0), (0, 0, 0, 0), Mode.BALANCE, 65536)
    with pytest.raises(TypeError):
        StateReport(0.0, (0, 0, 0, 0), (0, 0, 0, 0), Mode.BALANCE, 1.5)
    with pytest.raises(ValueError, match="outside the defined FaultFlag mask"):
        StateReport(0.0, (0, 0, 0, 0), (0, 0, 0, 0), Mode.BALANCE, 0, faults=0x8000)
    with pytest.raises(ValueError, match="status=7 is not a valid AckStatus"):
        Ack(0.0, 0.0, 0, MessageType.HEARTBEAT, 7)


def test_ack_must_acknowledge_a_host_frame() -> None:
    with pytest.raises(ValueError, match="not a host-to-robot"):
        Ack(0.0, 0.0, 0, MessageType.STATE_REPORT)


def test_fault_raised_must_be_active() -> None:
    with pytest.raises(ValueError, match="not set in faults"):
        Fault(0.0, faults=FaultFlag.MOTOR, raised=FaultFlag.SENSOR, mode=Mode.STOP)


def test_fault_masks() -> None:
    assert FAULT_MASK == 0x00FF
    assert BLOCKING_FAULTS == FaultFlag.TILT_LIMIT | FaultFlag.MOTOR | FaultFlag.SENSOR
    assert all(bin(int(flag)).count("1") == 1 for flag in FaultFlag)


def test_encode_refuses_bad_arguments() -> None:
    with pytest.raises(ValueError, match="seq must be in"):
        encode(Heartbeat(0.0), seq=-1)
    with pytest.raises(TypeError, match="not a protocol message"):
        encode("hello", seq=0)  # type: ignore[arg-type]


def _with_payload(message_type: MessageType, payload: bytes, seq: int = 0) -> bytes:
    """A frame with a valid CRC around an arbitrary payload (bypassing message validation)."""
    body = struct.pack("<BBHH", 1, message_type, seq, len(payload)) + payload
    return SYNC + body + struct.pack("<I", crc32(body))


@pytest.mark.parametrize(
    ("message_type", "payload"),
    [
        (MessageType.LEAN_COMMAND, struct.pack("<dff", 0.0, math.nan, 0.0)),
        (MessageType.HEARTBEAT, struct.pack("<d", math.inf)),
        (MessageType.MODE_COMMAND, struct.pack("<dB", 0.0, 0)),
        (MessageType.MODE_COMMAND, struct.pack("<dB", 0.0, 9)),
        (MessageType.STATE_REPORT, struct.pack("<dffffffffHHB", 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0x0100, 1)),
        (MessageType.ACK, struct.pack("<ddHBB", 0, 0, 0, MessageType.ACK, 0)),
        (MessageType.FAULT, struct.pack("<dHHB", 0, 0x0001, 0x0002, 1)),
        (MessageType.OBSTACLE_REPORT, struct.pack("<dHBBffffff", 0, 1, 0, 0, 1, 1, 0.1, 0.1, 0, 0)),
        (MessageType.OBSTACLE_REPORT, struct.pack("<dHBBffffff", 0, 1, 1, 2, 1, 1, 0.1, 0.1, 0, 0)),
        (MessageType.OBSTACLE_REPORT, struct.pack("<dHBBffffff", 0, 1, 2, 0, 1, 1, -0.1, 0.1, 0, 0)),
        (MessageType.OBSTACLE_REPORT, struct.pack("<dHBBffffff", 0, 1, 1, 0, 1, 1, 0.1, 0.2, 0, 0)),
        (MessageType.OBSTACLE_REPORT, struct.pack("<dHBBffffff", 0, 1, 1, 0, math.nan, 1, 0.1, 0.1, 0, 0)),
    ],
)
def test_crc_valid_frames_with_invalid_content_are_rejected(message_type, payload) -> None:
    assert len(payload) + HEADER_SIZE + 4 == frame_size(message_type)
    with pytest.raises(ValueError, match="bad payload"):
        decode_frame(_with_payload(message_type, payload))


def test_decode_frame_names_the_failed_check() -> None:
    frame = bytearray(encode(Heartbeat(1.0), 5))
    with pytest.raises(ValueError, match="incomplete frame"):
        decode_frame(frame[:-1])
    with pytest.raises(ValueError, match="sync bytes ba 11 missing"):
        decode_frame(frame[1:])
    with pytest.raises(ValueError, match="exactly one frame"):
        decode_frame(frame + frame)
    corrupted = bytearray(frame)
    corrupted[-1] ^= 0x01
    with pytest.raises(ValueError, match="crc errors"):
        decode_frame(corrupted)
    corrupted = bytearray(frame)
    corrupted[2] = 2
    with pytest.raises(ValueError, match="bad version"):
        decode_frame(corrupted)
    corrupted = bytearray(frame)
    corrupted[3] = 0x7F
    with pytest.raises(ValueError, match="unknown type"):
        decode_frame(corrupted)
    corrupted = bytearray(frame)
    corrupted[6] = 9
    with pytest.raises(ValueError, match="bad length"):
        decode_frame(corrupted)
