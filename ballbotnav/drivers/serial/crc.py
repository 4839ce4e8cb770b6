"""Cyclic redundancy checks for the serial protocol, computed by the standard library.

:data:`CRC32`
    CRC-32 (ISO-HDLC, IEEE 802.3, zlib, PNG): the check of the serial frames
    (see ``docs/serial-protocol.md`` for why), computed by :func:`zlib.crc32`.
:data:`CRC16_CCITT_FALSE`
    CRC-16/CCITT-FALSE (also catalogued as CRC-16/IBM-3740), kept for tools
    and tests that compare the two; :func:`binascii.crc_hqx` with init 0xFFFF.

Every algorithm carries its catalogue *check* value, the CRC of the ASCII
bytes ``b"123456789"``, verified when the algorithm object is made.
"""

from __future__ import annotations

import binascii
import zlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import TypeAlias

BytesLike: TypeAlias = bytes | bytearray | memoryview
"""What the CRC functions accept."""

CHECK_INPUT = b"123456789"
"""The input whose CRC is every catalogue algorithm's ``check`` value."""

CCITT_FALSE_INIT = 0xFFFF
"""Initial register of CRC-16/CCITT-FALSE (``binascii.crc_hqx`` is CRC-16/XMODEM with a chosen init)."""


@dataclass(frozen=True)
class CrcAlgorithm:
    """One catalogue CRC: its Rocksoft/Williams parameters, check value and implementation.

    The parameters describe the algorithm (``docs/serial-protocol.md`` lists
    them); ``function`` computes it.

    Parameters
    ----------
    name : str
        Catalogue name, e.g. ``"CRC-32"``.
    width : int
        Register width in bits (a multiple of 8).
    poly : int
        Generator polynomial in normal (MSB-first) form without the top bit.
    init : int
        Register value before the first byte (unreflected).
    reflect_in, reflect_out : bool
        Whether input bytes, and the register before the final XOR, are bit-reflected.
    xor_out : int
        Value XORed into the result.
    check : int
        Catalogue CRC of :data:`CHECK_INPUT`; verified on construction.
    function : callable
        ``bytes-like -> int``, the CRC of the whole input.

    Raises
    ------
    ValueError
        If the width is not a whole number of bytes or the CRC of
        :data:`CHECK_INPUT` differs from ``check``.
    """

    name: str
    width: int
    poly: int
    init: int
    reflect_in: bool
    reflect_out: bool
    xor_out: int
    check: int
    function: Callable[[BytesLike], int]

    def __post_init__(self) -> None:
        if self.width <= 0 or self.width % 8:
            raise ValueError(f"{self.name}: width must be a positive multiple of 8, got {self.width}")
        got = self.compute(CHECK_INPUT)
        if got != self.check:
            raise ValueError(f"{self.name}: check value 0x{got:X} differs from catalogue 0x{self.check:X}")

    @property
    def size(self) -> int:
        """Number of bytes the CRC occupies on the wire."""
        return self.width // 8

    def compute(self, data: BytesLike) -> int:
        """Return the CRC of ``data`` (``bytes``, ``bytearray`` or ``memoryview``), an unsigned ``width``-bit int."""
        return self.function(data)


def crc32(data: BytesLike) -> int:
    """CRC-32 (IEEE 802.3 / zlib) of ``data``."""
    return zlib.crc32(data)


def crc16_ccitt_false(data: BytesLike) -> int:
    """CRC-16/CCITT-FALSE of ``data``: polynomial 0x1021, init 0xFFFF, no reflection, no final XOR."""
    return binascii.crc_hqx(data, CCITT_FALSE_INIT)


CRC32 = CrcAlgorithm(
    name="CRC-32", width=32, poly=0x04C11DB7, init=0xFFFFFFFF, reflect_in=True, reflect_out=True,
    xor_out=0xFFFFFFFF, check=0xCBF43926, function=crc32,
)
"""CRC-32/ISO-HDLC, :func:`zlib.crc32`."""

CRC16_CCITT_FALSE = CrcAlgorithm(
    name="CRC-16/CCITT-FALSE", width=16, poly=0x1021, init=CCITT_FALSE_INIT, reflect_in=False, reflect_out=False,
    xor_out=0x0000, check=0x29B1, function=crc16_ccitt_false,
)
"""CRC-16/CCITT-FALSE (CRC-16/IBM-3740): polynomial 0x1021, init 0xFFFF."""
