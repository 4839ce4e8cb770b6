"""Table-driven cyclic redundancy checks for the serial protocol.

A CRC is described by the Rocksoft/Williams parameter model used by the
public CRC catalogues: register width, generator polynomial (normal form,
top bit implied), initial register value, whether input bytes and the
output are bit-reflected, and a final XOR. :class:`CrcAlgorithm` builds the
256-entry lookup table for one parameter set once, when the algorithm object
is made, and then processes one byte per table look-up.

Two catalogue algorithms are provided:

:data:`CRC32`
    CRC-32 (ISO-HDLC, IEEE 802.3, zlib, PNG): the check of the serial frames
    (see ``docs/serial-protocol.md`` for why).
:data:`CRC16_CCITT_FALSE`
    CRC-16/CCITT-FALSE (also catalogued as CRC-16/IBM-3740), kept for tools
    and tests that compare the two.

Every algorithm carries its catalogue *check* value, the CRC of the ASCII
bytes ``b"123456789"``, so an implementation can test itself.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TypeAlias

BytesLike: TypeAlias = bytes | bytearray | memoryview
"""What the CRC functions accept."""

CHECK_INPUT = b"123456789"
"""The input whose CRC is every catalogue algorithm's ``check`` value."""


def _reflect(value: int, width: int) -> int:
    """Reverse the order of the lowest ``width`` bits of ``value``."""
    result = 0
    for _ in range(width):
        result = (result << 1) | (value & 1)
        value >>= 1
    return result


def _build_table(width: int, poly: int, reflected: bool) -> tuple[int, ...]:
    """The 256 register updates for one input byte, MSB-first or reflected."""
    mask = (1 << width) - 1
    table = []
    if reflected:
        rpoly = _reflect(poly, width)
        for byte in range(256):
            reg = byte
            for _ in range(8):
                reg = (reg >> 1) ^ rpoly if reg & 1 else reg >> 1
            table.append(reg)
    else:
        top = 1 << (width - 1)
        for byte in range(256):
            reg = byte << (width - 8)
            for _ in range(8):
                reg = ((reg << 1) ^ poly) & mask if reg & top else (reg << 1) & mask
            table.append(reg)
    return tuple(table)


@dataclass(frozen=True)
class CrcAlgorithm:
    """One CRC parameter set and its precomputed lookup table.

    Parameters
    ----------
    name : str
        Catalogue name, e.g. ``"CRC-32"``.
    width : int
        Register width in bits, a multiple of 8 between 8 and 64.
    poly : int
        Generator polynomial in normal (MSB-first) form without the top bit.
    init : int
        Register value before the first byte (unreflected).
    reflect_in : bool
        Process each input byte least significant bit first.
    reflect_out : bool
        Reflect the register before the final XOR.
    xor_out : int
        Value XORed into the result.
    check : int
        Catalogue CRC of :data:`CHECK_INPUT`; verified on construction.

    Raises
    ------
    ValueError
        If the width is unsupported, a parameter does not fit the width, or
        the table-driven CRC of :data:`CHECK_INPUT` differs from ``check``.
    """

    name: str
    width: int
    poly: int
    init: int
    reflect_in: bool
    reflect_out: bool
    xor_out: int
    check: int
    table: tuple[int, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.width % 8 or not 8 <= self.width <= 64:
            raise ValueError(f"{self.name}: width must be a multiple of 8 in [8, 64], got {self.width}")
        mask = (1 << self.width) - 1
        for key in ("poly", "init", "xor_out", "check"):
            value = getattr(self, key)
            if not 0 <= value <= mask:
                raise ValueError(f"{self.name}: {key}=0x{value:X} does not fit in {self.width} bits")
        object.__setattr__(self, "table", _build_table(self.width, self.poly, self.reflect_in))
        got = self.compute(CHECK_INPUT)
        if got != self.check:
            raise ValueError(f"{self.name}: check value 0x{got:X} differs from catalogue 0x{self.check:X}")

    @property
    def size(self) -> int:
        """Number of bytes the CRC occupies on the wire."""
        return self.width // 8

    def compute(self, data: BytesLike) -> int:
        """Return the CRC of ``data``.

        Parameters
        ----------
        data : bytes-like
            The bytes to check (``bytes``, ``bytearray``, ``memoryview``).

        Returns
        -------
        int
            The CRC, an unsigned integer of :attr:`width` bits.
        """
        table = self.table
        width = self.width
        mask = (1 << width) - 1
        if self.reflect_in:
            reg = _reflect(self.init, width)
            for byte in bytes(data):
                reg = table[(reg ^ byte) & 0xFF] ^ (reg >> 8)
            if not self.reflect_out:
                reg = _reflect(reg, width)
        else:
            shift = width - 8
            reg = self.init
            for byte in bytes(data):
                reg = table[((reg >> shift) ^ byte) & 0xFF] ^ ((reg << 8) & mask)
            if self.reflect_out:
                reg = _reflect(reg, width)
        return reg ^ self.xor_out


CRC32 = CrcAlgorithm(
    name="CRC-32",
    width=32,
    poly=0x04C11DB7,
    init=0xFFFFFFFF,
    reflect_in=True,
    reflect_out=True,
    xor_out=0xFFFFFFFF,
    check=0xCBF43926,
)
"""CRC-32/ISO-HDLC, bit-for-bit the CRC of :func:`zlib.crc32`."""

CRC16_CCITT_FALSE = CrcAlgorithm(
    name="CRC-16/CCITT-FALSE",
    width=16,
    poly=0x1021,
    init=0xFFFF,
    reflect_in=False,
    reflect_out=False,
    xor_out=0x0000,
    check=0x29B1,
)
"""CRC-16/CCITT-FALSE (CRC-16/IBM-3740): polynomial 0x1021, init 0xFFFF."""


def crc32(data: BytesLike) -> int:
    """CRC-32 (IEEE 802.3 / zlib) of ``data``, from the lookup table of :data:`CRC32`."""
    return CRC32.compute(data)


def crc16_ccitt_false(data: BytesLike) -> int:
    """CRC-16/CCITT-FALSE of ``data``, from the lookup table of :data:`CRC16_CCITT_FALSE`."""
    return CRC16_CCITT_FALSE.compute(data)
