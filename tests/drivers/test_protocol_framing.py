"""FrameDecoder: fuzzing, arbitrary chunking, corruption detection, resynchronisation, bounded buffer."""

from __future__ import annotations

import ast
import struct
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from ballbotnav.drivers.serial import protocol
from ballbotnav.drivers.serial.crc import crc32
from ballbotnav.drivers.serial.protocol import (
    CRC_SIZE,
    FAULT_MASK,
    MAX_FRAME_SIZE,
    PROTOCOL_VERSION,
    SEQ_MODULUS,
    SYNC,
    Ack,
    AckStatus,
    DecodedFrame,
    Direction,
    Fault,
    FaultFlag,
    FrameDecoder,
    Heartbeat,
    LeanCommand,
    MessageType,
    Mode,
    ModeCommand,
    SequenceStatus,
    StateReport,
    encode,
    frame_size,
)

f64 = st.floats(allow_nan=False, allow_infinity=False)
f32 = st.floats(width=32, allow_nan=False, allow_infinity=False)
f32x4 = st.tuples(f32, f32, f32, f32)
u16 = st.integers(0, SEQ_MODULUS - 1)
modes = st.sampled_from(Mode)
fault_bits = st.integers(0, FAULT_MASK)
host_types = st.sampled_from([t for t in MessageType if t.direction is Direction.HOST_TO_ROBOT])

messages = st.one_of(
    st.builds(LeanCommand, f64, st.tuples(f32, f32)),
    st.builds(ModeCommand, f64, modes),
    st.builds(Heartbeat, f64),
    st.builds(StateReport, f64, f32x4, f32x4, modes, u16, fault_bits),
    st.builds(Ack, f64, f64, u16, host_types, st.sampled_from(AckStatus)),
    fault_bits.flatmap(
        lambda active: st.builds(Fault, f64, st.just(active), fault_bits.map(lambda r: r & active), modes)
    ),
)

# noise that reaches deep into the decoder: sync bytes followed by plausible headers
sync_led_noise = st.builds(
    lambda version, code, rest: SYNC + bytes([version, code]) + rest,
    st.sampled_from([PROTOCOL_VERSION, PROTOCOL_VERSION, 0, 2]),
    st.sampled_from([int(t) for t in MessageType] + [0x00, 0x7F, 0xFF]),
    st.binary(max_size=60),
)
noise = st.one_of(st.binary(max_size=120), sync_led_noise)

PURE_IMPORTS = {
    "__future__", "ballbotnav", "binascii", "collections", "dataclasses", "enum", "functools",
    "math", "numpy", "operator", "struct", "types", "typing", "zlib",
}
"""What the protocol layer may import: no serial port, no I/O, no clock."""

FLUSH_FRAMES = -(-MAX_FRAME_SIZE // frame_size(MessageType.HEARTBEAT))
"""Heartbeats that together outlast the longest frame a candidate start can claim."""


def chunked(data: bytes, cuts: list[int]) -> list[bytes]:
    """Split ``data`` at the given cut positions (any order, repeats allowed)."""
    bounds = [0, *sorted(c % (len(data) + 1) for c in cuts), len(data)]
    return [data[a:b] for a, b in zip(bounds[:-1], bounds[1:])]


def feed_all(decoder: FrameDecoder, chunks: list[bytes]) -> list[DecodedFrame]:
    """Feed chunk by chunk, checking the buffer bound after every call."""
    frames: list[DecodedFrame] = []
    for chunk in chunks:
        frames.extend(decoder.feed(chunk))
        assert decoder.buffered < MAX_FRAME_SIZE
    return frames


def assert_frame_is_genuine(frame: DecodedFrame) -> None:
    raw = frame.raw
    assert raw[:2] == SYNC
    assert len(raw) == frame_size(frame.type)
    (received,) = struct.unpack_from("<I", raw, len(raw) - CRC_SIZE)
    assert crc32(raw[2:-CRC_SIZE]) == received
    assert encode(frame.message, frame.seq) == raw


def assert_byte_accounting(decoder: FrameDecoder, frames: list[DecodedFrame]) -> None:
    stats = decoder.stats
    assert stats.bytes_received == stats.bytes_dropped + sum(len(f.raw) for f in frames) + decoder.buffered
    assert stats.frames == len(frames)


# ----------------------------------------------------------------------------- fuzzing


@given(st.lists(noise, max_size=12), st.lists(st.integers(0, 2000), max_size=15))
def test_random_bytes_never_crash_nor_yield_a_bad_frame(pieces: list[bytes], cuts: list[int]) -> None:
    data = b"".join(pieces)
    decoder = FrameDecoder()
    frames = feed_all(decoder, chunked(data, cuts))
    for frame in frames:
        assert_frame_is_genuine(frame)
    assert_byte_accounting(decoder, frames)


@given(st.lists(st.tuples(messages, u16), min_size=1, max_size=8), st.data())
def test_messages_round_trip_through_arbitrary_chunking(items, data: st.DataObject) -> None:
    stream = b"".join(encode(message, seq) for message, seq in items)
    cuts = data.draw(st.lists(st.integers(0, len(stream)), max_size=len(stream)))
    decoder = FrameDecoder()
    frames = feed_all(decoder, chunked(stream, cuts))
    assert [(f.message, f.seq) for f in frames] == items
    assert decoder.buffered == 0
    assert decoder.stats.bytes_dropped == 0 and decoder.stats.rejected == 0
    assert_byte_accounting(decoder, frames)


@given(
    st.lists(st.one_of(messages.map(lambda m: ("frame", m)), noise.map(lambda b: ("noise", b))), max_size=12),
    st.integers(0, SEQ_MODULUS - 1),
    st.lists(st.integers(0, 5000), max_size=20),
)
def test_frames_between_garbage_are_all_recovered(segments, first_seq: int, cuts: list[int]) -> None:
    expected, parts, seq = [], [], first_seq
    for kind, value in segments:
        if kind == "frame":
            parts.append(encode(value, seq))
            expected.append((value, seq))
            seq = (seq + 1) % SEQ_MODULUS
        else:
            parts.append(value)
    for _ in range(FLUSH_FRAMES):  # trailing frames resolve any candidate the noise left open
        parts.append(encode(Heartbeat(0.0), seq))
        expected.append((Heartbeat(0.0), seq))
        seq = (seq + 1) % SEQ_MODULUS
    decoder = FrameDecoder()
    frames = feed_all(decoder, chunked(b"".join(parts), cuts))
    assert [(f.message, f.seq) for f in frames] == expected
    assert all(f.status is SequenceStatus.NEW for f in frames)
    assert_byte_accounting(decoder, frames)


# ----------------------------------------------------------------------------- corruption


def sample_frames() -> list[bytes]:
    return [
        encode(LeanCommand(12.5, (0.015625, -0.03125)), 42),
        encode(ModeCommand(1.0, Mode.STOP), 65535),
        encode(Heartbeat(-3.0), 0),
        encode(StateReport(9.0, (1, 2, 3, 4), (0.1, 0.2, 0.3, 0.4), Mode.NAVIGATE, 7, FaultFlag.SENSOR), 999),
        encode(Ack(1.0, 2.0, 3, MessageType.HEARTBEAT), 4),
        encode(Fault(1.0, FaultFlag.MOTOR, FaultFlag.MOTOR, Mode.STOP), 5),
    ]


FOLLOWER = encode(Heartbeat(99.0), 321)


@pytest.mark.parametrize("frame", sample_frames(), ids=lambda f: MessageType(f[3]).name)
def test_every_single_bit_flip_drops_the_frame_and_resyncs(frame: bytes) -> None:
    for bit in range(8 * len(frame)):
        corrupted = bytearray(frame)
        corrupted[bit // 8] ^= 1 << (bit % 8)
        decoder = FrameDecoder()
        frames = decoder.feed(bytes(corrupted) + FOLLOWER)
        assert [f.raw for f in frames] == [FOLLOWER], f"bit {bit}"
        assert decoder.stats.bytes_dropped == len(frame) and decoder.buffered == 0


@given(messages, u16, st.data())
def test_up_to_four_bit_flips_anywhere_are_always_detected(message, seq: int, data: st.DataObject) -> None:
    frame = encode(message, seq)
    flips = data.draw(st.sets(st.integers(0, 8 * len(frame) - 1), min_size=1, max_size=4))
    corrupted = bytearray(frame)
    for bit in flips:
        corrupted[bit // 8] ^= 1 << (bit % 8)
    stream = bytes(corrupted) + FOLLOWER
    cuts = data.draw(st.lists(st.integers(0, len(stream)), max_size=6))
    decoder = FrameDecoder()
    frames = feed_all(decoder, chunked(stream, cuts))
    assert [f.raw for f in frames] == [FOLLOWER]
    assert_byte_accounting(decoder, frames)


@given(messages, u16, st.data())
def test_bursts_of_up_to_32_bits_are_always_detected(message, seq: int, data: st.DataObject) -> None:
    frame = encode(message, seq)
    start = data.draw(st.integers(0, len(frame) - 4))
    burst = data.draw(st.binary(min_size=4, max_size=4).filter(lambda b: b != frame[start : start + 4]))
    corrupted = frame[:start] + burst + frame[start + 4 :]
    decoder = FrameDecoder()
    frames = decoder.feed(corrupted + FOLLOWER)
    assert [f.raw for f in frames] == [FOLLOWER]


def test_truncated_frame_followed_by_a_good_one() -> None:
    good = sample_frames()
    decoder = FrameDecoder()
    frames = decoder.feed(good[3][:30] + good[0])
    assert [f.raw for f in frames] == [good[0]]
    assert decoder.stats.crc_errors + decoder.stats.bad_length >= 1
    assert decoder.stats.bytes_dropped == 30


def test_header_errors_are_counted_by_kind() -> None:
    frame = encode(Heartbeat(1.0), 9)
    variants = {"bad_version": (2, 7), "unknown_type": (3, 0x44), "bad_length": (6, 99)}
    for counter, (offset, value) in variants.items():
        corrupted = bytearray(frame)
        corrupted[offset] = value
        decoder = FrameDecoder()
        assert decoder.feed(bytes(corrupted)) == []
        assert getattr(decoder.stats, counter) == 1, counter
        assert decoder.stats.rejected == 1


def test_header_error_is_detected_before_the_rest_arrives() -> None:
    decoder = FrameDecoder()
    assert decoder.feed(SYNC + bytes([PROTOCOL_VERSION, 0x81]) + b"\xff\xff\xff\xff") == []
    assert decoder.stats.bad_length == 1
    assert decoder.buffered == 0


def test_direction_filter() -> None:
    command = encode(LeanCommand(0.0, (0.0, 0.0)), 1)
    report = encode(StateReport(0.0, (0, 0, 0, 0), (0, 0, 0, 0), Mode.BALANCE, 1), 1)
    host_side = FrameDecoder(accept=Direction.ROBOT_TO_HOST)
    assert [f.raw for f in host_side.feed(command + report)] == [report]
    assert host_side.stats.wrong_direction == 1
    robot_side = FrameDecoder(accept=Direction.HOST_TO_ROBOT)
    assert [f.raw for f in robot_side.feed(command + report)] == [command]


@given(st.lists(st.binary(max_size=500), max_size=10))
def test_buffer_stays_bounded_on_endless_candidate_starts(chunks: list[bytes]) -> None:
    header = SYNC + bytes([PROTOCOL_VERSION, MessageType.STATE_REPORT, 0, 0, 45, 0])
    decoder = FrameDecoder()
    for chunk in chunks:
        decoder.feed(header + chunk + SYNC[:1])
        assert decoder.buffered < MAX_FRAME_SIZE


def test_large_garbage_block_is_consumed() -> None:
    garbage = (SYNC + bytes([PROTOCOL_VERSION, MessageType.STATE_REPORT, 0, 0, 45, 0]) + bytes(49)) * 2000
    decoder = FrameDecoder()
    frames = decoder.feed(garbage + FOLLOWER)
    assert [f.raw for f in frames] == [FOLLOWER]
    assert decoder.stats.crc_errors == 2000
    assert decoder.stats.bytes_dropped == len(garbage)


def test_trailing_first_sync_byte_is_kept() -> None:
    decoder = FrameDecoder()
    assert decoder.feed(b"\x00\x01" + SYNC[:1]) == []
    assert decoder.buffered == 1 and decoder.stats.bytes_dropped == 2
    assert [f.raw for f in decoder.feed(FOLLOWER[1:])] == [FOLLOWER]


def test_reset_discards_the_partial_frame_and_the_sequence_reference() -> None:
    decoder = FrameDecoder()
    decoder.feed(encode(Heartbeat(0.0), 10))
    decoder.feed(FOLLOWER[:10])
    decoder.reset()
    assert decoder.buffered == 0 and decoder.tracker.last is None
    assert decoder.stats.bytes_dropped == 10
    (frame,) = decoder.feed(encode(Heartbeat(0.0), 3))
    assert frame.status is SequenceStatus.NEW


def test_protocol_layer_does_no_io() -> None:
    package = Path(protocol.__file__).parent
    for name in ("protocol.py", "messages.py", "crc.py"):
        tree = ast.parse((package / name).read_text(encoding="utf-8"))
        imported = set()
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                imported |= {alias.name.split(".")[0] for alias in node.names}
            elif isinstance(node, ast.ImportFrom) and node.module:
                imported.add(node.module.split(".")[0])
        assert imported <= PURE_IMPORTS, (name, imported - PURE_IMPORTS)
