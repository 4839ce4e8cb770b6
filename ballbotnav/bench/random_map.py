"""Seeded benchmark maps like Nav2's planner benchmark: a square hall with random box obstacles.

Nav2's planner benchmark runs on 100 m × 100 m maps of 0.05 m cells with 10–20 %
of the area covered by random obstacles. :func:`random_obstacle_map` draws such
a map in the frame of the bundled maps (``maps/README.md``): the free interior
is ``[0, W] × [0, H]`` m, a :data:`WALL_M` wall surrounds it and a
:data:`UNKNOWN_BAND_M` band of unknown space lies outside the wall, so the map
origin is ``(-0.5, -0.5)`` m and the instantiation grid of spacing 0.5 m falls
on cell corners.

Obstacles are axis-aligned squares whose side is drawn uniformly from
``[min_side_m, max_side_m]`` (whole cells), at uniformly random cell positions
inside the interior, added until at least ``density`` of the interior's cells
are occupied (overlaps count once). Everything is drawn from one
:func:`numpy.random.default_rng` of ``seed``, so a map is reproducible bit for
bit from its parameters.

Use it from code (:func:`random_obstacle_map`, :func:`write_random_map`) or
write the files with ``python maps/make_random_map.py --size 100 --density 0.1
--seed 0 --out /tmp/maps``.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ballbotnav.maps.occupancy import OccupancyMap
from ballbotnav.maps.ros_map import save_map

WALL_M = 0.1
"""Thickness of the wall around the interior (m), as in the bundled maps."""

UNKNOWN_BAND_M = 0.4
"""Band of unknown cells outside the wall (m), as in the bundled maps."""

MARGIN_M = WALL_M + UNKNOWN_BAND_M
"""Distance from the interior to the image border (m)."""

DEFAULT_MIN_SIDE_M = 0.5
"""Smallest obstacle side (m)."""

DEFAULT_MAX_SIDE_M = 2.0
"""Largest obstacle side (m)."""

MAX_DENSITY = 0.6
"""Largest obstacle density accepted (beyond it the hall is mostly wall)."""

_BATCH = 256
"""Obstacles drawn per round before the density is measured again."""


def _cells(length_m: float, resolution: float, what: str) -> int:
    cells = length_m / resolution
    whole = round(cells)
    if whole < 1 or abs(cells - whole) > 1e-6:
        raise ValueError(f"{what} {length_m:g} m must be a positive whole number of {resolution:g} m cells")
    return int(whole)


def random_obstacle_map(
    width_m: float = 100.0,
    height_m: float = 100.0,
    resolution: float = 0.05,
    density: float = 0.1,
    seed: int = 0,
    *,
    min_side_m: float = DEFAULT_MIN_SIDE_M,
    max_side_m: float = DEFAULT_MAX_SIDE_M,
) -> OccupancyMap:
    """A hall of ``width_m`` × ``height_m`` m with random square obstacles covering ``density`` of it.

    Parameters
    ----------
    width_m, height_m
        Free interior (m); whole numbers of cells.
    resolution
        Cell side (m), > 0.
    density
        Fraction of the interior's cells to occupy, in ``[0, MAX_DENSITY]``
        (the result has at least this fraction, at most one obstacle more).
    seed
        Seed of the obstacle sizes and positions.
    min_side_m, max_side_m
        Range of the obstacle sides (m), ``0 < min <= max``, rounded to whole cells.

    Returns
    -------
    OccupancyMap
        Origin ``(-MARGIN_M, -MARGIN_M)``; the wall occupied, the band outside it unknown.

    Raises
    ------
    ValueError
        On a size, density or side range out of bounds.
    """
    if not resolution > 0.0 or not math.isfinite(resolution):
        raise ValueError(f"resolution must be finite and > 0, got {resolution}")
    if not 0.0 <= density <= MAX_DENSITY:
        raise ValueError(f"density must lie in [0, {MAX_DENSITY}], got {density}")
    if not 0.0 < min_side_m <= max_side_m:
        raise ValueError(f"obstacle sides need 0 < min_side_m <= max_side_m, got {min_side_m}, {max_side_m}")
    cols, rows = _cells(width_m, resolution, "width"), _cells(height_m, resolution, "height")
    margin = _cells(MARGIN_M, resolution, "the map margin")
    wall = _cells(WALL_M, resolution, "the wall")
    smallest = max(1, round(min_side_m / resolution))
    largest = max(smallest, round(max_side_m / resolution))
    rng = np.random.default_rng(seed)
    interior = np.zeros((rows, cols), dtype=bool)
    target = math.ceil(density * interior.size)
    occupied_cells = 0
    while occupied_cells < target:
        side = rng.integers(smallest, largest + 1, size=_BATCH)
        row = rng.integers(0, rows, size=_BATCH)
        col = rng.integers(0, cols, size=_BATCH)
        for s, r, c in zip(side.tolist(), row.tolist(), col.tolist()):
            block = interior[r : r + s, c : c + s]
            occupied_cells += block.size - int(np.count_nonzero(block))
            block[...] = True
            if occupied_cells >= target:
                break
    total_rows, total_cols = rows + 2 * margin, cols + 2 * margin
    unknown = np.ones((total_rows, total_cols), dtype=bool)
    band = margin - wall
    unknown[band:-band, band:-band] = False
    occupied = unknown.copy()
    occupied[band:-band, band:-band] = True
    occupied[margin:-margin, margin:-margin] = interior
    source = f"random_obstacle_map({width_m:g} x {height_m:g} m, {resolution:g} m, density {density:g}, seed {seed})"
    return OccupancyMap.from_array(
        occupied, resolution, (-margin * resolution, -margin * resolution), source=source, unknown=unknown
    )


def write_random_map(folder: str | Path, name: str | None = None, **kwargs: float) -> Path:
    """Write :func:`random_obstacle_map` as ``<name>.yaml`` + ``<name>.pgm`` into ``folder``; return the YAML path.

    Parameters
    ----------
    folder
        Output folder, created if missing.
    name
        Base name of the files; default ``random_<W>x<H>_<density %>_s<seed>``.
    **kwargs
        The parameters of :func:`random_obstacle_map`.
    """
    occupancy = random_obstacle_map(**kwargs)  # type: ignore[arg-type]
    if name is None:
        width, height = kwargs.get("width_m", 100.0), kwargs.get("height_m", 100.0)
        percent = round(100 * kwargs.get("density", 0.1))
        name = f"random_{width:g}x{height:g}_{percent}pct_s{int(kwargs.get('seed', 0))}"
    target = Path(folder)
    target.mkdir(parents=True, exist_ok=True)
    return save_map(occupancy, target / f"{name}.yaml")
