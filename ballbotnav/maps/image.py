"""Decoding and encoding the raster images of occupancy maps.

Every format — Netpbm (PGM ``P5``/``P2``, PPM ``P6``/``P3``, PBM), PNG, BMP,
... — is decoded by Pillow. Every malformed, truncated or unsupported file
raises :class:`~ballbotnav.errors.MapError` with one line naming the file.
Pillow reads a Netpbm image whose ``maxval`` is not 255 (or 65535) rescaled to
8 (or 16) bits, as map_server's image loader does; a binary sample above
``maxval`` is read as full intensity.

A decoded image is a :class:`Raster`: per-pixel channel intensities scaled to
[0, 1] in image order (row 0 = the top), plus an optional alpha channel.
"""

from __future__ import annotations

import dataclasses
import io
import warnings
from pathlib import Path
from types import MappingProxyType
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from ballbotnav.errors import MapError
from ballbotnav.types import FloatArray

if TYPE_CHECKING:
    from PIL.Image import Image as PillowImage

_PNM_MAGIC = (b"P1", b"P2", b"P3", b"P4", b"P5", b"P6")
"""Netpbm magic numbers: a file starting so that Pillow cannot identify has a bad header."""

_MAX_8_BIT = 255
_MAX_16_BIT = 65535
_WIDE_MODES = ("I;16", "I;16L", "I;16B", "I;16N", "I")
"""Pillow modes of 16-bit (and 32-bit integer) greyscale images."""

MAX_DECODED_PIXELS = 100_000_000
"""Largest image Pillow may decompress (a 500 m x 500 m map at 0.05 m/pixel)."""

_PILLOW_PROBLEMS = MappingProxyType(
    {
        "reached eof": "truncated image header",
        "truncated": "truncated image",
        "not enough image data": "truncated image",
        "maxval": "image maxval is outside 1..65535",
        "too large": "image sample exceeds maxval",
        "token too long": "image sample exceeds maxval",
        "invalid literal": "malformed image (header fields and ASCII samples must be decimal numbers)",
        "non-decimal": "malformed image (header fields and ASCII samples must be decimal numbers)",
        "negative": "malformed image (an ASCII sample is negative)",
    }
)
"""Pillow's error texts (lower case, by fragment) and the one-line problem reported for each."""


@dataclasses.dataclass(frozen=True, eq=False)
class Raster:
    """A decoded image in image order (row 0 = top).

    Parameters
    ----------
    colour
        (height, width, channels) intensities in [0, 1]; 1 or 3 channels.
    alpha
        (height, width) opacity in [0, 1] (1 = opaque), or None if the image
        has no alpha channel.
    """

    colour: FloatArray
    alpha: FloatArray | None = None

    @property
    def height(self) -> int:
        """Number of pixel rows."""
        return int(self.colour.shape[0])

    @property
    def width(self) -> int:
        """Number of pixel columns."""
        return int(self.colour.shape[1])


def _fail(source: str | Path, problem: str) -> MapError:
    return MapError(f"{source}: {problem}")


def _pillow_problem(exc: Exception, data: bytes) -> str:
    """One line for an error Pillow raised while reading ``data``."""
    text = " ".join(str(exc).split())
    lowered = text.lower()
    for fragment, problem in _PILLOW_PROBLEMS.items():
        if fragment in lowered:
            return problem
    if "cannot identify" in lowered:
        if data[:2] in _PNM_MAGIC:
            return "malformed image header or zero size (expected magic, width, height, maxval)"
        return "not an image file (not a format Pillow recognises)"
    return f"not a readable image ({text[:200] or type(exc).__name__})"


def _raster(image: PillowImage, source: str | Path) -> Raster:
    """The :class:`Raster` of a loaded Pillow image."""
    mode = image.mode
    if mode in _WIDE_MODES:
        samples = np.asarray(image, dtype=float)
        if samples.size and (samples.min() < 0 or samples.max() > _MAX_16_BIT):
            raise _fail(source, f"image mode {mode} has samples outside 0..{_MAX_16_BIT}")
        return Raster(colour=(samples / _MAX_16_BIT)[..., np.newaxis])
    if mode == "L":
        return Raster(colour=(np.asarray(image, dtype=float) / _MAX_8_BIT)[..., np.newaxis])
    has_alpha = "A" in image.getbands() or "transparency" in image.info
    converted = np.asarray(image.convert("RGBA" if has_alpha else "RGB"), dtype=float) / _MAX_8_BIT
    if has_alpha:
        return Raster(colour=converted[..., :3], alpha=converted[..., 3])
    return Raster(colour=converted)


def decode_image(data: bytes, source: str | Path = "<bytes>") -> Raster:
    """Decode a map image (PGM, PPM, PNG, or any format Pillow reads).

    Parameters
    ----------
    data
        The whole file.
    source
        Name used in error messages.

    Returns
    -------
    Raster
        Intensities in [0, 1]: ``sample / 255`` (8-bit), ``sample / 65535`` (16-bit).

    Raises
    ------
    MapError
        If the file is empty, truncated, of zero size, too large, not an image
        that Pillow reads, or Pillow is not installed.
    """
    if len(data) == 0:
        raise _fail(source, "image file is empty")
    try:
        from PIL import Image  # noqa: PLC0415 - imported when a map is read, not at start-up
    except ImportError:
        raise _fail(source, "Pillow (needed to read map images) is not installed") from None
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)
            image = Image.open(io.BytesIO(data))
            with image:
                width, height = image.size
                if width == 0 or height == 0:
                    raise _fail(source, f"image has zero size ({width} x {height} pixels)")
                if width * height > MAX_DECODED_PIXELS:
                    raise _fail(
                        source, f"image of {width} x {height} pixels exceeds the {MAX_DECODED_PIXELS} pixel limit"
                    )
                image.load()
                return _raster(image, source)
    except MapError:
        raise
    except Exception as exc:  # noqa: BLE001 - Pillow raises many unrelated types for bad files
        raise _fail(source, _pillow_problem(exc, data)) from None


def encode_pgm(pixels: NDArray[np.uint8], comment: str = "") -> bytes:
    """Encode a greyscale image as binary PGM (P5, maxval 255).

    Parameters
    ----------
    pixels
        (height, width) uint8 grey values in image order (row 0 = top).
    comment
        Optional one-line comment written into the header.

    Returns
    -------
    bytes
        The file contents.
    """
    grey = np.asarray(pixels)
    if grey.ndim != 2 or grey.size == 0 or grey.dtype != np.uint8:
        raise ValueError(f"pixels must be a non-empty 2D uint8 array, got {grey.dtype} {grey.shape}")
    note = "".join(f"# {line}\n" for line in comment.splitlines())
    header = f"P5\n{note}{grey.shape[1]} {grey.shape[0]}\n255\n".encode("ascii")
    return header + np.ascontiguousarray(grey).tobytes()
