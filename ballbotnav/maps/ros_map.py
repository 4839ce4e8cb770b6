"""Loading and saving occupancy maps in the ROS map_server convention.

A map is a YAML file naming an image and saying how to read it::

    image: lab.pgm            # relative to the YAML file's folder, or absolute
    resolution: 0.05          # m per pixel, > 0
    origin: [-0.5, -0.5, 0.0] # [x, y, yaw] of the lower-left pixel's corner; yaw must be 0
    negate: 0                 # 0/1 or false/true
    occupied_thresh: 0.65     # in [0, 1]
    free_thresh: 0.196        # in [0, 1], < occupied_thresh
    mode: trinary             # optional: trinary (default), scale or raw

``image``, ``resolution``, ``origin``, ``negate``, ``occupied_thresh`` and
``free_thresh`` are required, as in map_server; other keys are ignored. A
bare image with an explicit resolution works too (:func:`load_image_map`).

Pixel rules (:func:`classify_pixels`), as map_server implements them: the
channel average gives ``shade`` in [0, 1] (in trinary mode an alpha channel
is averaged in), ``occ = 1 − shade`` (``occ = shade`` with ``negate``).

* trinary: ``occ > occupied_thresh`` → occupied, ``occ < free_thresh`` →
  free, otherwise unknown (strict inequalities);
* scale: transparent pixels are unknown, the same cut-offs apply, and
  pixels in between are partly occupied;
* raw: the grey value ``round(255·shade)`` is the occupancy in percent
  (negate ignored, values over 100 unknown); a cell is free when
  ``value / 100 < free_thresh``.

Only free cells are free: unknown and partly occupied cells are obstacles.
The image's top row is the map's highest y; the grid is flipped so that row 0
of :attr:`OccupancyMap.occupied` is the lowest y.

Every problem with a map file raises :class:`~ballbotnav.errors.MapError`
with one line naming the file and what is wrong.
"""

from __future__ import annotations

import dataclasses
import hashlib
import io
import math
import os
import stat
import warnings
from collections.abc import Mapping
from pathlib import Path
from types import MappingProxyType
from typing import Any, Literal, get_args

import numpy as np
import yaml
from numpy.typing import NDArray

from ballbotnav.errors import MapError
from ballbotnav.maps.image import Raster, decode_image, encode_pgm
from ballbotnav.maps.occupancy import BoolGrid, OccupancyMap
from ballbotnav.safe_yaml import YamlProblem, load_yaml, short_repr

MapMode = Literal["trinary", "scale", "raw"]
MAP_MODES: tuple[str, ...] = get_args(MapMode)

YAML_SUFFIXES = (".yaml", ".yml")
"""File name endings read as map YAML files; anything else is a bare image."""

DEFAULT_OCCUPIED_THRESH = 0.65
"""Occupied threshold map savers write."""

DEFAULT_FREE_THRESH = 0.196
"""Free threshold the ROS map_saver writes; it makes its unknown grey (205) unknown."""

# Grey values map_saver writes for free, occupied and unknown cells.
SAVED_FREE_GREY = 254
SAVED_OCCUPIED_GREY = 0
SAVED_UNKNOWN_GREY = 205

MIN_RESOLUTION_M = 1e-4
"""Finest map resolution accepted (m/pixel): a tenth of a millimetre."""

MAX_RESOLUTION_M = 100.0
"""Coarsest map resolution accepted (m/pixel)."""

MAX_ORIGIN_M = 1e7
"""Largest distance of a map's origin from (0, 0) along an axis (m): beyond Earth's size."""

MAX_MAP_EXTENT_M = 1e5
"""Longest side of a map (m): 100 km."""

BYTES_PER_PIXEL = 64
"""Memory one pixel takes while a map is decoded and classified (float64 colour, shade and grids)."""

MAX_MAP_MEMORY_BYTES = 1 << 30
"""Memory a map image may take while loading (1 GiB)."""

MAX_MAP_PIXELS = MAX_MAP_MEMORY_BYTES // BYTES_PER_PIXEL
"""Largest map image (pixels): 16 777 216, e.g. 4096 x 4096 (205 m x 205 m at 0.05 m/pixel)."""

MAX_MAP_YAML_BYTES = 1 << 20
"""Largest map YAML file (bytes)."""

MAX_IMAGE_FILE_BYTES = 1 << 28
"""Largest map image file (bytes): 256 MiB, more than any image under the pixel limit needs."""

_REQUIRED_KEYS = ("image", "resolution", "origin", "negate", "occupied_thresh", "free_thresh")
_RAW_PERCENT_MAX = 100
_NEGATE_WORDS = MappingProxyType({"0": False, "1": True, "false": False, "true": True})


@dataclasses.dataclass(frozen=True)
class MapMetadata:
    """The validated contents of a map YAML file.

    Parameters
    ----------
    image
        Path of the image, resolved against the YAML file's folder.
    resolution_m
        Side of a pixel (m), > 0.
    origin
        ``(x, y, yaw)`` of the lower-left corner of the lower-left pixel
        (m, m, rad); the yaw is always 0 (a rotated map is refused).
    negate
        True if dark pixels are free.
    occupied_thresh, free_thresh
        Cut-offs on the occupancy value, ``0 <= free < occupied <= 1``.
    mode
        ``"trinary"``, ``"scale"`` or ``"raw"``.
    """

    image: Path
    resolution_m: float
    origin: tuple[float, float, float]
    negate: bool
    occupied_thresh: float
    free_thresh: float
    mode: MapMode = "trinary"


# ---------------------------------------------------------------------------- validation
def _number(value: Any, key: str, source: str | Path) -> float:
    # A string is accepted if it spells a number: YAML 1.1 (PyYAML) reads ``5e-2``
    # as a string, where map_server's YAML parser reads a number.
    if isinstance(value, bool) or not isinstance(value, (int, float, str)):
        raise MapError(f"{source}: {key} must be a number, got {short_repr(value)}")
    try:
        number = float(value)
    except OverflowError:
        number = math.inf
    except ValueError:
        raise MapError(f"{source}: {key} must be a number, got {short_repr(value)}") from None
    if not math.isfinite(number):
        raise MapError(f"{source}: {key} must be a finite number, got {short_repr(value)}")
    return number


def _check_resolution(value: Any, source: str | Path) -> float:
    resolution = _number(value, "resolution", source)
    if not MIN_RESOLUTION_M <= resolution <= MAX_RESOLUTION_M:
        bounds = f"[{MIN_RESOLUTION_M:g}, {MAX_RESOLUTION_M:g}]"
        raise MapError(f"{source}: resolution must lie in {bounds} m/pixel, got {short_repr(value)}")
    return resolution


def _check_origin(origin: tuple[float, float], source: str | Path) -> None:
    for index, value in enumerate(origin):
        if abs(value) > MAX_ORIGIN_M:
            raise MapError(f"{source}: origin[{index}] = {value:g} m lies beyond ±{MAX_ORIGIN_M:g} m")


def check_image_size(width: int, height: int, source: str | Path, resolution_m: float | None = None) -> None:
    """Refuse an image too large to decode and classify, or a map too large, before any decoding.

    Any decoder calls this with the size from the image's header.

    Parameters
    ----------
    width, height
        Pixels, from the image header.
    source
        The image, for the message.
    resolution_m
        The map's pixel side (m), if known: the map's extent is checked too.

    Raises
    ------
    MapError
        If a side is zero, the pixels take more than :data:`MAX_MAP_MEMORY_BYTES`
        at :data:`BYTES_PER_PIXEL` (at most :data:`MAX_MAP_PIXELS` pixels), or
        a side of the map is longer than :data:`MAX_MAP_EXTENT_M`.
    """
    if width <= 0 or height <= 0:
        raise MapError(f"{source}: image has zero size ({width} x {height} pixels)")
    if width * height * BYTES_PER_PIXEL > MAX_MAP_MEMORY_BYTES:
        raise MapError(
            f"{source}: image of {width} x {height} pixels exceeds the {MAX_MAP_PIXELS} pixel limit "
            f"({BYTES_PER_PIXEL} bytes per pixel while loading, at most {MAX_MAP_MEMORY_BYTES >> 20} MiB)"
        )
    if resolution_m is not None and max(width, height) * resolution_m > MAX_MAP_EXTENT_M:
        raise MapError(
            f"{source}: {width} x {height} pixels of {resolution_m:g} m make a map wider than {MAX_MAP_EXTENT_M:g} m"
        )


def check_image_header(data: bytes, source: str | Path, resolution_m: float | None = None) -> None:
    """:func:`check_image_size` on the size an image's header states (only the header is read).

    An image whose header cannot be read is left to the decoder, which says why.
    """
    size = _header_size(data)
    if size is not None:
        check_image_size(size[0], size[1], source, resolution_m)


def _header_size(data: bytes) -> tuple[int, int] | None:
    try:
        from PIL import Image  # noqa: PLC0415 - optional dependency, imported only when needed
    except ImportError:
        return None
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            with Image.open(io.BytesIO(data)) as image:  # reads the header only, until .load()
                return int(image.size[0]), int(image.size[1])
    except Exception:  # noqa: BLE001 - not an image Pillow knows: the decoder reports it
        return None


def _check_thresholds(occupied: Any, free: Any, source: str | Path) -> tuple[float, float]:
    occ = _number(occupied, "occupied_thresh", source)
    fre = _number(free, "free_thresh", source)
    for key, number in (("occupied_thresh", occ), ("free_thresh", fre)):
        if not 0.0 <= number <= 1.0:
            raise MapError(f"{source}: {key} must be in [0, 1], got {number!r}")
    if fre >= occ:
        raise MapError(f"{source}: free_thresh ({fre!r}) must be less than occupied_thresh ({occ!r})")
    return occ, fre


def _check_mode(value: Any, source: str | Path) -> MapMode:
    if not isinstance(value, str) or value not in MAP_MODES:
        raise MapError(f"{source}: mode must be one of {', '.join(MAP_MODES)}, got {short_repr(value)}")
    return value  # type: ignore[return-value]


def _check_negate(value: Any, source: str | Path) -> bool:
    if isinstance(value, bool):
        return value
    if isinstance(value, int) and value in (0, 1):
        return bool(value)
    if isinstance(value, str) and value.strip().lower() in _NEGATE_WORDS:
        return _NEGATE_WORDS[value.strip().lower()]
    raise MapError(f"{source}: negate must be 0, 1, true or false, got {short_repr(value)}")


def parse_map_metadata(mapping: Any, source: str | Path) -> MapMetadata:
    """Validate the mapping read from a map YAML file.

    Parameters
    ----------
    mapping
        What ``yaml.safe_load`` returned for the file.
    source
        Path of the YAML file; a relative ``image`` is resolved against its
        folder, and it names the file in error messages.

    Returns
    -------
    MapMetadata

    Raises
    ------
    MapError
        If the top level is not a mapping, a required key is missing, or a
        value has the wrong type or is out of range.
    """
    if not isinstance(mapping, Mapping):
        raise MapError(f"{source}: a map YAML file must be a mapping of keys, got {type(mapping).__name__}")
    for key in _REQUIRED_KEYS:
        if key not in mapping:
            raise MapError(f"{source}: required key '{key}' is missing")
    image = mapping["image"]
    if not isinstance(image, str) or not image.strip():
        raise MapError(f"{source}: image must be a non-empty file name, got {short_repr(image)}")
    image_path = Path(image)
    if not image_path.is_absolute():
        image_path = Path(source).parent / image_path
    origin = mapping["origin"]
    if not isinstance(origin, (list, tuple)) or len(origin) != 3:
        raise MapError(f"{source}: origin must be a list of exactly 3 numbers [x, y, yaw], got {short_repr(origin)}")
    ox, oy, yaw = (_number(value, f"origin[{k}]", source) for k, value in enumerate(origin))
    if yaw != 0.0:
        raise MapError(f"{source}: origin yaw {short_repr(origin[2])} is not 0; rotated maps are not supported (rotate the image instead)")
    _check_origin((ox, oy), source)
    occupied, free = _check_thresholds(mapping["occupied_thresh"], mapping["free_thresh"], source)
    return MapMetadata(
        image=image_path,
        resolution_m=_check_resolution(mapping["resolution"], source),
        origin=(ox, oy, yaw),
        negate=_check_negate(mapping["negate"], source),
        occupied_thresh=occupied,
        free_thresh=free,
        mode=_check_mode(mapping.get("mode", "trinary"), source),
    )


def _read_bytes(path: Path, what: str, limit: int) -> bytes:
    """The bytes of a regular file of at most ``limit`` bytes (never a device: /dev/zero never ends)."""
    try:
        info = path.stat()
        if stat.S_ISDIR(info.st_mode):
            raise IsADirectoryError
        if not stat.S_ISREG(info.st_mode):
            raise MapError(f"{path}: {what} is not a regular file (a device, pipe or socket)")
        if info.st_size > limit:
            raise MapError(f"{path}: {what} has {info.st_size} bytes, more than the {limit} allowed")
        with open(path, "rb") as handle:
            return handle.read(info.st_size + 1)[:limit]  # a buffer of the file's size, not of the limit
    except FileNotFoundError:
        raise MapError(f"{path}: {what} does not exist") from None
    except IsADirectoryError:
        raise MapError(f"{path}: {what} is a directory, not a file") from None
    except (OSError, ValueError) as exc:
        reason = getattr(exc, "strerror", None) or " ".join(str(exc).split())
        raise MapError(f"{path}: cannot read {what}: {reason}") from None


def _parse_yaml(data: bytes, source: Path) -> Any:
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise MapError(f"{source}: not a map YAML file (not UTF-8 text)") from None
    try:
        return load_yaml(text)
    except YamlProblem as exc:
        raise MapError(f"{source}: {exc}") from None


def read_map_metadata(path: str | os.PathLike[str]) -> MapMetadata:
    """Read and validate a map YAML file (without loading the image).

    Parameters
    ----------
    path
        The YAML file.

    Returns
    -------
    MapMetadata

    Raises
    ------
    MapError
        If the file is missing, not YAML, or its keys are missing or invalid.
    """
    source = Path(path)
    return parse_map_metadata(_parse_yaml(_read_bytes(source, "map file", MAX_MAP_YAML_BYTES), source), source)


# ---------------------------------------------------------------------------- pixel rules
def classify_pixels(
    raster: Raster,
    *,
    mode: MapMode,
    negate: bool,
    occupied_thresh: float,
    free_thresh: float,
) -> tuple[BoolGrid, BoolGrid]:
    """Apply the map_server pixel rules.

    Parameters
    ----------
    raster
        The decoded image (row 0 = top).
    mode
        ``"trinary"``, ``"scale"`` or ``"raw"``.
    negate
        True if dark pixels are free (ignored in raw mode).
    occupied_thresh, free_thresh
        Cut-offs on the occupancy value ``occ`` (raw: on ``value / 100``).

    Returns
    -------
    free, unknown : numpy.ndarray
        (height, width) bool in image order. Cells that are neither are
        occupied or partly occupied.
    """
    colour = raster.colour
    channels = colour.shape[-1]
    if mode == "raw":
        value = np.floor(colour.sum(axis=-1) / channels * 255.0 + 0.5)
        unknown = value > _RAW_PERCENT_MAX
        free = ~unknown & (value / 100.0 < free_thresh)
        return free, unknown
    if mode == "trinary" and raster.alpha is not None:
        shade = (colour.sum(axis=-1) + raster.alpha) / (channels + 1)
    else:
        shade = colour.sum(axis=-1) / channels
    occ = shade if negate else 1.0 - shade
    if mode == "trinary":
        occupied = occ > occupied_thresh
        free = occ < free_thresh
        return free & ~occupied, ~free & ~occupied
    if mode == "scale":
        transparent = np.zeros(shade.shape, dtype=bool) if raster.alpha is None else raster.alpha < 1.0
        return ~transparent & (occ < free_thresh), transparent
    raise ValueError(f"unknown map mode {mode!r}")


def _occupancy_from_raster(
    raster: Raster,
    *,
    mode: MapMode,
    negate: bool,
    occupied_thresh: float,
    free_thresh: float,
    resolution_m: float,
    origin_xy: tuple[float, float],
    sha256: str,
    source: Path,
) -> OccupancyMap:
    free, unknown = classify_pixels(
        raster, mode=mode, negate=negate, occupied_thresh=occupied_thresh, free_thresh=free_thresh
    )
    return OccupancyMap(
        occupied=~free[::-1],
        resolution_m=resolution_m,
        origin_xy=origin_xy,
        sha256=sha256,
        source=str(source),
        unknown=unknown[::-1],
    )


# ---------------------------------------------------------------------------- loading
def load_map_yaml(path: str | os.PathLike[str]) -> OccupancyMap:
    """Load a map from a map_server YAML file and its image.

    Parameters
    ----------
    path
        The YAML file.

    Returns
    -------
    OccupancyMap
        ``sha256`` is the SHA-256 of the YAML file's bytes followed by the
        image file's bytes; ``source`` is the YAML path.

    Raises
    ------
    MapError
        If either file is missing, malformed or unusable.
    """
    source = Path(path)
    yaml_bytes = _read_bytes(source, "map file", MAX_MAP_YAML_BYTES)
    meta = parse_map_metadata(_parse_yaml(yaml_bytes, source), source)
    image_bytes = _read_bytes(meta.image, f"image named by {source}", MAX_IMAGE_FILE_BYTES)
    check_image_header(image_bytes, meta.image, meta.resolution_m)
    raster = decode_image(image_bytes, meta.image)
    digest = hashlib.sha256(yaml_bytes)
    digest.update(image_bytes)
    return _occupancy_from_raster(
        raster,
        mode=meta.mode,
        negate=meta.negate,
        occupied_thresh=meta.occupied_thresh,
        free_thresh=meta.free_thresh,
        resolution_m=meta.resolution_m,
        origin_xy=meta.origin[:2],
        sha256=digest.hexdigest(),
        source=source,
    )


def load_image_map(
    path: str | os.PathLike[str],
    resolution_m: float,
    origin_xy: tuple[float, float] = (0.0, 0.0),
    *,
    negate: bool = False,
    occupied_thresh: float = DEFAULT_OCCUPIED_THRESH,
    free_thresh: float = DEFAULT_FREE_THRESH,
    mode: MapMode = "trinary",
) -> OccupancyMap:
    """Load a bare image (PGM, or PNG with Pillow) as a map.

    Parameters
    ----------
    path
        The image file.
    resolution_m
        Side of a pixel (m), > 0.
    origin_xy
        World position of the lower-left corner of the lower-left pixel (m).
    negate, occupied_thresh, free_thresh, mode
        As the map YAML keys; the defaults read map_saver output.

    Returns
    -------
    OccupancyMap
        ``sha256`` is the SHA-256 of the image bytes followed by one line
        recording the arguments above, so another resolution gives another
        hash; ``source`` is the image path.

    Raises
    ------
    MapError
        If the file is missing or unusable, or an argument is out of range.
    """
    source = Path(path)
    resolution = _check_resolution(resolution_m, source)
    if not isinstance(origin_xy, (tuple, list)) or len(origin_xy) != 2:
        raise MapError(f"{source}: origin must be two numbers (x, y), got {short_repr(origin_xy)}")
    origin = (_number(origin_xy[0], "origin[0]", source), _number(origin_xy[1], "origin[1]", source))
    _check_origin(origin, source)
    occupied, free = _check_thresholds(occupied_thresh, free_thresh, source)
    checked_mode = _check_mode(mode, source)
    checked_negate = _check_negate(negate, source)
    image_bytes = _read_bytes(source, "image", MAX_IMAGE_FILE_BYTES)
    check_image_header(image_bytes, source, resolution)
    raster = decode_image(image_bytes, source)
    digest = hashlib.sha256(image_bytes)
    digest.update(
        f"\nresolution={resolution!r} origin={origin[0]!r},{origin[1]!r} negate={int(checked_negate)}"
        f" occupied_thresh={occupied!r} free_thresh={free!r} mode={checked_mode}\n".encode("ascii")
    )
    return _occupancy_from_raster(
        raster,
        mode=checked_mode,
        negate=checked_negate,
        occupied_thresh=occupied,
        free_thresh=free,
        resolution_m=resolution,
        origin_xy=origin,
        sha256=digest.hexdigest(),
        source=source,
    )


def load_map(
    path: str | os.PathLike[str],
    *,
    resolution_m: float | None = None,
    origin_xy: tuple[float, float] | None = None,
) -> OccupancyMap:
    """Load a map: a map_server YAML file, or a bare image with a resolution.

    Parameters
    ----------
    path
        A ``.yaml``/``.yml`` file, or an image file (PGM; PNG with Pillow).
    resolution_m
        Pixel side (m) of a bare image; required for an image, refused for a
        YAML file (which gives its own).
    origin_xy
        Lower-left corner (m) of a bare image, default (0, 0); refused for a
        YAML file.

    Returns
    -------
    OccupancyMap
        The raw (uninflated) map; see :func:`load_map_yaml` and
        :func:`load_image_map` for ``sha256``.

    Raises
    ------
    MapError
        If the files are missing, malformed or unusable, or the arguments do
        not fit the kind of file.
    """
    source = Path(path)
    if source.suffix.lower() in YAML_SUFFIXES:
        if resolution_m is not None or origin_xy is not None:
            raise MapError(f"{source}: a map YAML file sets its own resolution and origin; do not pass them")
        return load_map_yaml(source)
    if resolution_m is None:
        raise MapError(f"{source}: a bare image map needs a resolution (m/pixel); or give a map YAML file")
    return load_image_map(source, resolution_m, (0.0, 0.0) if origin_xy is None else origin_xy)


# ---------------------------------------------------------------------------- saving
def map_to_pgm(occupancy: OccupancyMap) -> bytes:
    """Render a map as map_saver does: free 254, occupied 0, unknown 205.

    Parameters
    ----------
    occupancy
        The map; its top row (highest y) becomes the image's first row.

    Returns
    -------
    bytes
        A binary PGM (P5) file.
    """
    grey: NDArray[np.uint8] = np.full(occupancy.shape, SAVED_FREE_GREY, dtype=np.uint8)
    grey[occupancy.occupied] = SAVED_OCCUPIED_GREY
    if occupancy.unknown is not None:
        grey[occupancy.unknown] = SAVED_UNKNOWN_GREY
    return encode_pgm(grey[::-1], comment=f"ballbotnav map, {occupancy.resolution_m!r} m/pixel")


def format_map_yaml(
    image: str,
    resolution_m: float,
    origin_xy: tuple[float, float],
    *,
    negate: bool = False,
    occupied_thresh: float = DEFAULT_OCCUPIED_THRESH,
    free_thresh: float = DEFAULT_FREE_THRESH,
    mode: MapMode = "trinary",
) -> str:
    """The text of a map_server YAML file.

    Parameters
    ----------
    image
        Image path as it should appear (relative to the YAML file's folder).
    resolution_m, origin_xy, negate, occupied_thresh, free_thresh, mode
        As the YAML keys; the yaw is written as 0.

    Returns
    -------
    str
    """
    return (
        f"image: {yaml.safe_dump(image, width=math.inf).splitlines()[0]}\n"
        f"mode: {mode}\n"
        f"resolution: {float(resolution_m)!r}\n"
        f"origin: [{float(origin_xy[0])!r}, {float(origin_xy[1])!r}, 0.0]\n"
        f"negate: {int(bool(negate))}\n"
        f"occupied_thresh: {float(occupied_thresh)!r}\n"
        f"free_thresh: {float(free_thresh)!r}\n"
    )


def save_map(
    occupancy: OccupancyMap, yaml_path: str | os.PathLike[str], *, image_name: str | None = None
) -> Path:
    """Write a map as a map_server YAML file and a PGM beside it.

    Parameters
    ----------
    occupancy
        The map to write (free 254, occupied 0, unknown 205; thresholds
        0.65 / 0.196, trinary, so it loads back to the same cells).
    yaml_path
        Where to write the YAML file.
    image_name
        File name of the PGM, in the YAML file's folder; default: the YAML
        file's name with ``.pgm``.

    Returns
    -------
    pathlib.Path
        The YAML path.
    """
    target = Path(yaml_path)
    name = image_name if image_name is not None else target.with_suffix(".pgm").name
    (target.parent / name).write_bytes(map_to_pgm(occupancy))
    target.write_text(format_map_yaml(name, occupancy.resolution_m, occupancy.origin_xy), encoding="utf-8")
    return target
