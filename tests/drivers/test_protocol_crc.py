"""CRC known answers, agreement with independent implementations, and error-detection power."""

from __future__ import annotations

import binascii
import zlib

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from ballbotnav.drivers.serial.crc import (
    CHECK_INPUT,
    CRC16_CCITT_FALSE,
    CRC32,
    CrcAlgorithm,
    crc16_ccitt_false,
    crc32,
)

LONGEST_CHECKED_BYTES = 51
"""Bytes under the CRC in the longest frame (StateReport: 6 header + 45 payload)."""
SHORTEST_CHECKED_BYTES = 14
"""Bytes under the CRC in the shortest frame (Heartbeat: 6 header + 8 payload)."""


def _reflect(value: int, width: int) -> int:
    return int(format(value, f"0{width}b")[::-1], 2)


def bitwise_crc(data: bytes, width: int, poly: int, init: int, refin: bool, refout: bool, xorout: int) -> int:
    """The Rocksoft model computed bit by bit, MSB first, with no table: the reference."""
    mask = (1 << width) - 1
    top = 1 << (width - 1)
    reg = init
    for byte in data:
        if refin:
            byte = _reflect(byte, 8)
        reg ^= byte << (width - 8)
        for _ in range(8):
            reg = ((reg << 1) ^ poly) & mask if reg & top else (reg << 1) & mask
    if refout:
        reg = _reflect(reg, width)
    return reg ^ xorout


# ----------------------------------------------------------------------------- known answers


def test_crc32_check_value() -> None:
    assert crc32(b"123456789") == 0xCBF43926 == zlib.crc32(b"123456789")


def test_crc16_ccitt_false_check_value() -> None:
    assert crc16_ccitt_false(b"123456789") == 0x29B1


@pytest.mark.parametrize(
    ("data", "expected"),
    [
        (b"", 0x00000000),
        (b"a", 0xE8B7BE43),
        (b"The quick brown fox jumps over the lazy dog", 0x414FA339),
        (bytes(32), 0x190A55AD),
    ],
)
def test_crc32_known_answers(data: bytes, expected: int) -> None:
    assert crc32(data) == expected == zlib.crc32(data)


@pytest.mark.parametrize(("data", "expected"), [(b"", 0xFFFF), (b"A", 0xB915)])
def test_crc16_known_answers(data: bytes, expected: int) -> None:
    assert crc16_ccitt_false(data) == expected


def test_sizes_and_check_values() -> None:
    assert CRC32.size == 4 and CRC16_CCITT_FALSE.size == 2
    assert CRC32.compute(CHECK_INPUT) == CRC32.check == 0xCBF43926
    assert CRC16_CCITT_FALSE.compute(CHECK_INPUT) == CRC16_CCITT_FALSE.check == 0x29B1


def _params(algorithm: CrcAlgorithm) -> tuple:
    a = algorithm
    return (a.width, a.poly, a.init, a.reflect_in, a.reflect_out, a.xor_out)


@pytest.mark.parametrize("algorithm", [CRC32, CRC16_CCITT_FALSE], ids=lambda a: a.name)
def test_parameters_describe_the_implementation(algorithm: CrcAlgorithm) -> None:
    assert bitwise_crc(CHECK_INPUT, *_params(algorithm)) == algorithm.check
    for data in (b"", b"a", bytes(range(256)), b"The quick brown fox jumps over the lazy dog"):
        assert algorithm.compute(data) == bitwise_crc(data, *_params(algorithm))


def test_wrong_check_value_is_refused() -> None:
    with pytest.raises(ValueError, match="check value"):
        CrcAlgorithm("bad", *_params(CRC32), check=0x12345678, function=crc32)


@pytest.mark.parametrize("width", [0, 12, -8])
def test_unsupported_width_is_refused(width: int) -> None:
    with pytest.raises(ValueError, match="width"):
        CrcAlgorithm("bad", width, 0x1, 0, False, False, 0, check=0, function=crc32)


# ----------------------------------------------------------------------------- independent references


@given(st.binary(max_size=300))
def test_crc32_matches_zlib(data: bytes) -> None:
    assert crc32(data) == zlib.crc32(data)
    assert CRC32.compute(bytearray(data)) == CRC32.compute(memoryview(data)) == zlib.crc32(data)


@given(st.binary(max_size=300))
def test_crc16_matches_binascii(data: bytes) -> None:
    # binascii.crc_hqx is CRC-16/XMODEM with a caller-chosen init: init 0xFFFF is CCITT-FALSE
    assert crc16_ccitt_false(data) == binascii.crc_hqx(data, 0xFFFF)


@given(st.binary(max_size=64))
def test_both_match_the_bitwise_reference(data: bytes) -> None:
    assert crc32(data) == bitwise_crc(data, 32, 0x04C11DB7, 0xFFFFFFFF, True, True, 0xFFFFFFFF)
    assert crc16_ccitt_false(data) == bitwise_crc(data, 16, 0x1021, 0xFFFF, False, False, 0x0000)


# ----------------------------------------------------------------------------- detection power


def single_bit_syndromes(algorithm: CrcAlgorithm, checked_bytes: int, include_crc_field: bool) -> np.ndarray:
    """CRC change caused by flipping each single bit of a frame (linear in the error pattern).

    For messages of equal length the CRC is affine, so a set of flips goes
    undetected exactly when the XOR of their syndromes is zero. Bits of the
    CRC field itself change the received CRC directly.
    """
    zero = algorithm.compute(bytes(checked_bytes))
    syndromes = []
    for position in range(checked_bytes):
        for bit in range(8):
            error = bytearray(checked_bytes)
            error[position] = 1 << bit
            syndromes.append(algorithm.compute(error) ^ zero)
    if include_crc_field:
        syndromes.extend(1 << k for k in range(algorithm.width))
    return np.array(syndromes, dtype=np.uint64)


def undetected_up_to_four_bits(syndromes: np.ndarray) -> tuple[int, ...] | None:
    """Brute force over all 1- to 4-bit error patterns: one undetected pattern, or None.

    1 bit: a zero syndrome; 2 bits: two equal syndromes; 3 bits: a pair XOR
    equal to a third syndrome; 4 bits: two pairs with equal XOR (the pairs are
    disjoint, else two syndromes would be equal).
    """
    zero = np.flatnonzero(syndromes == 0)
    if zero.size:
        return (int(zero[0]),)
    order = np.argsort(syndromes, kind="stable")
    equal = np.flatnonzero(syndromes[order][1:] == syndromes[order][:-1])
    if equal.size:
        return (int(order[equal[0]]), int(order[equal[0] + 1]))
    i, j = np.triu_indices(syndromes.size, 1)
    pairs = syndromes[i] ^ syndromes[j]
    hits = np.flatnonzero(np.isin(pairs, syndromes))
    if hits.size:
        h = hits[0]
        return (int(i[h]), int(j[h]), int(np.flatnonzero(syndromes == pairs[h])[0]))
    order = np.argsort(pairs, kind="stable")
    same = np.flatnonzero(pairs[order][1:] == pairs[order][:-1])
    if same.size:
        p, q = order[same[0]], order[same[0] + 1]
        return (int(i[p]), int(j[p]), int(i[q]), int(j[q]))
    return None


@pytest.mark.parametrize("checked_bytes", [SHORTEST_CHECKED_BYTES, LONGEST_CHECKED_BYTES])
def test_crc32_detects_every_error_of_up_to_four_bits(checked_bytes: int) -> None:
    syndromes = single_bit_syndromes(CRC32, checked_bytes, include_crc_field=True)
    assert undetected_up_to_four_bits(syndromes) is None


def test_crc16_misses_some_four_bit_error_in_a_state_report_sized_frame() -> None:
    # the justification in docs/serial-protocol.md for preferring CRC-32
    syndromes = single_bit_syndromes(CRC16_CCITT_FALSE, LONGEST_CHECKED_BYTES, include_crc_field=False)
    pattern = undetected_up_to_four_bits(syndromes)
    assert pattern is not None and len(pattern) == 4
    body = bytes(range(7, 7 + LONGEST_CHECKED_BYTES))
    corrupted = bytearray(body)
    for index in pattern:
        corrupted[index // 8] ^= 1 << (index % 8)
    assert bytes(corrupted) != body
    assert crc16_ccitt_false(corrupted) == crc16_ccitt_false(body)


@given(st.binary(min_size=LONGEST_CHECKED_BYTES, max_size=LONGEST_CHECKED_BYTES), st.data())
def test_syndromes_predict_real_crc_changes(body: bytes, data: st.DataObject) -> None:
    syndromes = single_bit_syndromes(CRC32, LONGEST_CHECKED_BYTES, include_crc_field=False)
    flips = data.draw(st.sets(st.integers(0, 8 * LONGEST_CHECKED_BYTES - 1), min_size=1, max_size=6))
    corrupted = bytearray(body)
    predicted = 0
    for index in flips:
        corrupted[index // 8] ^= 1 << (index % 8)
        predicted ^= int(syndromes[index])
    assert crc32(corrupted) ^ crc32(body) == predicted
