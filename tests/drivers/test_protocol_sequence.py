"""Sequence numbers: sender counter, receiver classification with wrap-around, decoder statistics."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from ballbotnav.drivers.serial.protocol import (
    SEQ_HALF_RANGE,
    SEQ_MODULUS,
    FrameDecoder,
    Heartbeat,
    LeanCommand,
    SequenceCounter,
    SequenceStatus,
    SequenceTracker,
    encode,
)

NEW, GAP, DUPLICATE, RESET = (
    SequenceStatus.NEW,
    SequenceStatus.GAP,
    SequenceStatus.DUPLICATE,
    SequenceStatus.RESET,
)


def test_counter_wraps() -> None:
    counter = SequenceCounter(start=65534)
    assert [counter.next() for _ in range(4)] == [65534, 65535, 0, 1]
    assert counter.peek == 2
    with pytest.raises(ValueError):
        SequenceCounter(start=SEQ_MODULUS)


@pytest.mark.parametrize(
    ("last", "seq", "expected"),
    [
        (5, 6, (NEW, 0)),
        (65535, 0, (NEW, 0)),
        (5, 5, (DUPLICATE, 0)),
        (0, 0, (DUPLICATE, 0)),
        (5, 7, (GAP, 1)),
        (65534, 1, (GAP, 2)),
        (0, SEQ_HALF_RANGE, (GAP, SEQ_HALF_RANGE - 1)),
        (0, SEQ_HALF_RANGE + 1, (RESET, 0)),
        (500, 0, (RESET, 0)),
        (3, 65535, (RESET, 0)),
        (5, 4, (RESET, 0)),
    ],
)
def test_classification_boundaries(last: int, seq: int, expected: tuple[SequenceStatus, int]) -> None:
    tracker = SequenceTracker()
    assert tracker.classify(last) == (NEW, 0)
    assert tracker.classify(seq) == expected
    assert tracker.last == (last if expected[0] is DUPLICATE else seq)


def test_sender_restart_is_followed_at_once() -> None:
    tracker = SequenceTracker()
    for seq in range(100, 110):
        tracker.classify(seq)
    assert tracker.classify(0) == (RESET, 0)
    assert [tracker.classify(s) for s in (1, 2, 3)] == [(NEW, 0)] * 3


def transmit(start: int, fates: list[str]) -> tuple[list[int], list[tuple[SequenceStatus, int]]]:
    """Brute-force model: received numbers and their expected classes, from per-frame fates.

    ``fates[k]`` is what happens to the k-th frame sent: ``"ok"`` arrives once,
    ``"lost"`` never arrives, ``"dup"`` arrives twice in a row. Numbers are
    tracked unwrapped here and wrapped only on the wire.
    """
    received, expected = [], []
    previous = None
    for k, fate in enumerate(fates):
        if fate == "lost":
            continue
        arrivals = 2 if fate == "dup" else 1
        for copy in range(arrivals):
            received.append((start + k) % SEQ_MODULUS)
            if copy:
                expected.append((DUPLICATE, 0))
            elif previous is None or k == previous + 1:
                expected.append((NEW, 0))
            else:
                expected.append((GAP, k - previous - 1))
        previous = k
    return received, expected


fates = st.lists(st.sampled_from(["ok", "ok", "ok", "lost", "dup"]), max_size=200)
starts = st.one_of(st.integers(0, SEQ_MODULUS - 1), st.integers(SEQ_MODULUS - 50, SEQ_MODULUS - 1))


@given(starts, fates)
def test_tracker_matches_brute_force_model(start: int, frame_fates: list[str]) -> None:
    received, expected = transmit(start, frame_fates)
    tracker = SequenceTracker()
    assert [tracker.classify(seq) for seq in received] == expected


@given(starts, fates, st.data())
def test_decoder_classifies_drops_and_duplicates(
    start: int, frame_fates: list[str], data: st.DataObject
) -> None:
    received, expected = transmit(start, frame_fates)
    stream = b"".join(encode(LeanCommand(float(i), (0.0, 0.0)), seq) for i, seq in enumerate(received))
    cuts = sorted(data.draw(st.lists(st.integers(0, len(stream)), max_size=30)))
    decoder = FrameDecoder()
    frames = []
    for a, b in zip([0, *cuts], [*cuts, len(stream)]):
        frames.extend(decoder.feed(stream[a:b]))
    assert [(f.status, f.missed) for f in frames] == expected
    assert [f.seq for f in frames] == received
    stats = decoder.stats
    assert stats.duplicates == frame_fates.count("dup")
    assert stats.gaps == sum(1 for status, _ in expected if status is GAP)
    # losses before the first arrival and after the last one are invisible to the receiver
    arrived = [k for k, fate in enumerate(frame_fates) if fate != "lost"]
    visible_losses = arrived[-1] - arrived[0] + 1 - len(arrived) if arrived else 0
    assert stats.frames_missed == visible_losses
    assert stats.sequence_resets == 0


def test_decoder_counts_a_restart_of_the_sender() -> None:
    decoder = FrameDecoder()
    frames = decoder.feed(b"".join(encode(Heartbeat(0.0), s) for s in (700, 701, 0, 1)))
    assert [f.status for f in frames] == [NEW, NEW, RESET, NEW]
    assert decoder.stats.sequence_resets == 1 and decoder.stats.frames_missed == 0
