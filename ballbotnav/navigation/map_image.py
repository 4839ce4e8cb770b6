"""Decoding and encoding the raster images of occupancy maps.

Netpbm images (PGM ``P5``/``P2`` and PPM ``P6``/``P3``) are read here with
numpy alone. Other formats (PNG, BMP, ...) are decoded with Pillow when it is
importable (matplotlib depends on it, so it usually is); without it they are
refused with a :class:`~ballbotnav.errors.MapError`. Every malformed,
truncated or unsupported file raises :class:`MapError` with one line naming
the file.

A decoded image is a :class:`Raster`: per-pixel channel intensities scaled to
[0, 1] in image order (row 0 = the top), plus an optional alpha channel.
"""

from __future__ import annotations

import dataclasses
import io
import re
import warnings
from pathlib import Path
from types import MappingProxyType

import numpy as np
from numpy.typing import NDArray

from ballbotnav.errors import MapError
from ballbotnav.types import FloatArray

_PNM_MAGIC = MappingProxyType({b"P2": (1, False), b"P3": (3, False), b"P5": (1, True), b"P6": (3, True)})
"""Supported Netpbm magic numbers: (channels, binary raster)."""

_PNM_HEADER_FIELDS = 3
"""width, height, maxval."""

_MAX_PNM_MAXVAL = 65535

MAX_DECODED_PIXELS = 100_000_000
"""Largest image Pillow may decompress (a 500 m x 500 m map at 0.05 m/pixel).

Netpbm rasters are uncompressed, so their size is bounded by the file itself.
"""
_TOKEN = re.compile(rb"\s*(?:#[^\n\r]*[\n\r]\s*)*(\d+)")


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


def _pnm_header(data: bytes, source: str | Path) -> tuple[int, int, int, int]:
    """Parse width, height and maxval; return them and the raster offset."""
    values: list[int] = []
    position = 2
    for _ in range(_PNM_HEADER_FIELDS):
        match = _TOKEN.match(data, position)
        if match is None:
            if position >= len(data) or data[position:].strip() == b"":
                raise _fail(source, "truncated image header")
            raise _fail(source, "malformed image header (width, height and maxval must be decimal numbers)")
        values.append(int(match.group(1)))
        position = match.end()
    if position >= len(data) or data[position : position + 1] not in (b" ", b"\t", b"\n", b"\r", b"\v", b"\f"):
        raise _fail(source, "truncated image header" if position >= len(data) else "malformed image header")
    width, height, maxval = values
    if width == 0 or height == 0:
        raise _fail(source, f"image has zero size ({width} x {height} pixels)")
    if not 1 <= maxval <= _MAX_PNM_MAXVAL:
        raise _fail(source, f"image maxval {maxval} is outside 1..{_MAX_PNM_MAXVAL}")
    return width, height, maxval, position + 1


def decode_pnm(data: bytes, source: str | Path = "<bytes>") -> Raster:
    """Decode a PGM (P5, P2) or PPM (P6, P3) image.

    Parameters
    ----------
    data
        The whole file.
    source
        Name used in error messages.

    Returns
    -------
    Raster
        Intensities ``sample / maxval``; no alpha.

    Raises
    ------
    MapError
        If the magic number is not P2/P3/P5/P6, the header is malformed, the
        size is zero, the raster is truncated or a sample exceeds maxval.
    """
    magic = data[:2]
    if magic not in _PNM_MAGIC:
        raise _fail(source, "not a PGM/PPM image (expected magic P5, P2, P6 or P3)")
    channels, binary = _PNM_MAGIC[magic]
    if len(data) > 2 and not (data[2:3].isspace() or data[2:3] == b"#"):
        raise _fail(source, "malformed image header (no whitespace after the magic number)")
    width, height, maxval, offset = _pnm_header(data, source)
    count = width * height * channels
    if binary:
        sample_bytes = 1 if maxval < 256 else 2
        needed = count * sample_bytes
        if len(data) - offset < needed:
            raise _fail(
                source, f"truncated image: {len(data) - offset} raster bytes, {width} x {height} needs {needed}"
            )
        dtype = np.dtype(np.uint8) if sample_bytes == 1 else np.dtype(">u2")
        samples = np.frombuffer(data, dtype=dtype, count=count, offset=offset)
    else:
        body = data[offset:]
        if re.search(rb"[^0-9\s]", body):
            body = re.sub(rb"#[^\n\r]*", b"", body)
            if re.search(rb"[^0-9\s]", body):
                raise _fail(source, "malformed ASCII raster (samples must be decimal numbers)")
        tokens = body.split()
        if len(tokens) < count:
            raise _fail(source, f"truncated image: {len(tokens)} samples, {width} x {height} needs {count}")
        if any(len(token.lstrip(b"0")) > 6 for token in tokens[:count]):
            raise _fail(source, f"image sample exceeds maxval {maxval}")
        samples = np.array(tokens[:count], dtype=np.int64)
    if int(samples.max()) > maxval:
        raise _fail(source, f"image sample {int(samples.max())} exceeds maxval {maxval}")
    colour = samples.astype(float).reshape(height, width, channels) / maxval
    return Raster(colour=colour)


def _decode_with_pillow(data: bytes, source: str | Path) -> Raster:
    try:
        from PIL import Image  # noqa: PLC0415 - optional dependency, imported only when needed
    except ImportError:
        raise _fail(
            source, "not a PGM/PPM image, and Pillow (needed for PNG and other formats) is not installed"
        ) from None
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)
            image = Image.open(io.BytesIO(data))
        with image:
            width, height = image.size
            if width == 0 or height == 0:
                raise _fail(source, f"image has zero size ({width} x {height} pixels)")
            if width * height > MAX_DECODED_PIXELS:
                raise _fail(source, f"image of {width} x {height} pixels exceeds the {MAX_DECODED_PIXELS} pixel limit")
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", Image.DecompressionBombWarning)
                image.load()
            mode = image.mode
            if mode in ("I;16", "I;16L", "I;16B", "I;16N", "I"):
                samples = np.asarray(image, dtype=float)
                if samples.size and (samples.min() < 0 or samples.max() > _MAX_PNM_MAXVAL):
                    raise _fail(source, f"image mode {mode} has samples outside 0..{_MAX_PNM_MAXVAL}")
                return Raster(colour=(samples / _MAX_PNM_MAXVAL)[..., np.newaxis])
            has_alpha = "A" in image.getbands() or "transparency" in image.info
            converted = np.asarray(image.convert("RGBA" if has_alpha else "RGB"), dtype=float) / 255.0
    except MapError:
        raise
    except Image.UnidentifiedImageError:
        raise _fail(source, "not an image file (neither PGM/PPM nor a format Pillow recognises)") from None
    except Exception as exc:  # noqa: BLE001 - Pillow raises many unrelated types for bad files
        text = " ".join(str(exc).split())[:200] or type(exc).__name__
        raise _fail(source, f"not a readable image ({text})") from None
    if has_alpha:
        return Raster(colour=converted[..., :3], alpha=converted[..., 3])
    return Raster(colour=converted)


def decode_image(data: bytes, source: str | Path = "<bytes>") -> Raster:
    """Decode a map image: Netpbm with numpy, anything else with Pillow.

    Parameters
    ----------
    data
        The whole file.
    source
        Name used in error messages.

    Returns
    -------
    Raster

    Raises
    ------
    MapError
        If the file is empty, truncated, of zero size or not an image that
        can be read (PNG, PBM and other formats need Pillow).
    """
    if len(data) == 0:
        raise _fail(source, "image file is empty")
    if data[:2] in _PNM_MAGIC:
        return decode_pnm(data, source)
    return _decode_with_pillow(data, source)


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
