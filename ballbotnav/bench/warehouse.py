"""A seeded warehouse map generator, and a benchmark of map loading on it.

``make_warehouse`` draws a rectangular hall with an outer wall, a perimeter
aisle, and rows of double-sided shelf racks separated by aisles; the rows are
broken into segments by cross aisles. Every aisle is at least
``MIN_AISLE_M`` = 1.5 m wide, so after inflation by the ballbot's footprint
radius (0.25 m) a free band of at least 1.0 m — two lines of the d = 0.5 m
instantiation grid — remains, and all free space stays connected. All edges
lie on multiples of 0.5 m in the world frame (origin (0, 0)).

Use it from code::

    from benchmarks.warehouse import make_warehouse, write_warehouse
    pgm, yaml_text = make_warehouse(30, 30, 0.05, seed=0)
    yaml_path = write_warehouse("/tmp/wh", width_m=60, height_m=40)

or run the benchmark (medians of several runs)::

    python -m benchmarks.warehouse [--width 30] [--height 30] [--repeat 5] [--json]
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from ballbotnav.maps.occupancy import OccupancyMap, inflate
from ballbotnav.maps.ros_map import format_map_yaml, load_map, map_to_pgm

WALL_M = 0.5
"""Thickness of the outer wall (m)."""

PERIMETER_AISLE_M = 2.5
"""Free band between the outer wall and the racks (m)."""

RACK_DEPTH_M = 1.0
"""Depth of a double-sided shelf rack (m)."""

AISLE_CHOICES_M = (1.5, 2.0, 2.5)
"""Widths the aisles between rack rows are drawn from (m)."""

MIN_AISLE_M = min(AISLE_CHOICES_M)
"""Narrowest aisle (m)."""

CROSS_AISLE_M = 2.0
"""Width of the aisles that cut the rack rows into segments (m)."""

SEGMENT_CHOICES_M = tuple(np.arange(4.0, 8.5, 0.5).tolist())
"""Lengths a rack segment is drawn from (m)."""

MISSING_SEGMENT_PROBABILITY = 0.1
"""Chance that a rack segment is left out (an open floor area)."""

FOOTPRINT_RADIUS_M = 0.25
"""The ballbot's footprint radius, used by the benchmark's inflation."""

MIN_SIZE_M = 2 * (WALL_M + PERIMETER_AISLE_M) + RACK_DEPTH_M
"""Smallest hall that holds one rack row."""


def rack_rectangles(
    width_m: float, height_m: float, rng: np.random.Generator
) -> list[tuple[float, float, float, float]]:
    """The rack layout of a hall: rectangles (x0, y0, x1, y1) in m, drawn with ``rng``."""
    inner = WALL_M + PERIMETER_AISLE_M
    racks: list[tuple[float, float, float, float]] = []
    y = inner
    while y + RACK_DEPTH_M <= height_m - inner:
        x = inner
        while x < width_m - inner:
            length = float(rng.choice(SEGMENT_CHOICES_M))
            end = min(x + length, width_m - inner)
            if end - x >= 1.0 and rng.uniform() >= MISSING_SEGMENT_PROBABILITY:
                racks.append((x, y, end, y + RACK_DEPTH_M))
            x = end + CROSS_AISLE_M
        y += RACK_DEPTH_M + float(rng.choice(AISLE_CHOICES_M))
    return racks


def warehouse_map(
    width_m: float = 30.0, height_m: float = 30.0, resolution: float = 0.05, seed: int = 0
) -> OccupancyMap:
    """The warehouse as an in-memory occupancy map.

    Parameters
    ----------
    width_m, height_m
        Size of the hall including the outer wall (m), each >= ``MIN_SIZE_M``.
    resolution
        Pixel side (m), > 0.
    seed
        Seed of the rack layout.

    Returns
    -------
    OccupancyMap
        Origin (0, 0); obstacle cells are those whose centre lies in a rack or
        the wall.
    """
    if not (width_m >= MIN_SIZE_M and height_m >= MIN_SIZE_M):
        raise ValueError(f"the warehouse must be at least {MIN_SIZE_M} m on each side, got {width_m} x {height_m}")
    if not resolution > 0:
        raise ValueError(f"resolution must be > 0, got {resolution}")
    cols = int(round(width_m / resolution))
    rows = int(round(height_m / resolution))
    x = (np.arange(cols) + 0.5) * resolution
    y = (np.arange(rows) + 0.5) * resolution
    occupied = np.zeros((rows, cols), dtype=bool)
    occupied[(y < WALL_M) | (y > height_m - WALL_M), :] = True
    occupied[:, (x < WALL_M) | (x > width_m - WALL_M)] = True
    for x0, y0, x1, y1 in rack_rectangles(width_m, height_m, np.random.default_rng(seed)):
        rows_in = (y > y0) & (y < y1)
        cols_in = (x > x0) & (x < x1)
        occupied[np.ix_(rows_in, cols_in)] = True
    return OccupancyMap.from_array(occupied, resolution, (0.0, 0.0), source=f"warehouse(seed={seed})")


def make_warehouse(
    width_m: float = 30.0,
    height_m: float = 30.0,
    resolution: float = 0.05,
    seed: int = 0,
    *,
    image_name: str = "warehouse.pgm",
) -> tuple[bytes, str]:
    """A warehouse map as map_server files.

    Parameters
    ----------
    width_m, height_m, resolution, seed
        See :func:`warehouse_map`.
    image_name
        The image file name the YAML text refers to.

    Returns
    -------
    pgm : bytes
        Binary PGM (free 254, occupied 0).
    yaml_text : str
        The map YAML file naming ``image_name``.
    """
    occupancy = warehouse_map(width_m, height_m, resolution, seed)
    header = f"# ballbotnav warehouse {width_m} m x {height_m} m, seed {seed}\n"
    return map_to_pgm(occupancy), header + format_map_yaml(image_name, resolution, occupancy.origin_xy)


def write_warehouse(folder: str | Path, *, name: str = "warehouse", **kwargs: float) -> Path:
    """Write ``<name>.yaml`` and ``<name>.pgm`` into a folder; return the YAML path.

    Parameters
    ----------
    folder
        Output folder, created if missing.
    name
        Base name of the two files.
    **kwargs
        ``width_m``, ``height_m``, ``resolution``, ``seed`` of :func:`make_warehouse`.
    """
    target = Path(folder)
    target.mkdir(parents=True, exist_ok=True)
    pgm, text = make_warehouse(image_name=f"{name}.pgm", **kwargs)  # type: ignore[arg-type]
    (target / f"{name}.pgm").write_bytes(pgm)
    yaml_path = target / f"{name}.yaml"
    yaml_path.write_text(text, encoding="utf-8")
    return yaml_path


def _median_ms(work: Callable[[], object], repeat: int) -> float:
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        work()
        times.append(time.perf_counter() - start)
    return 1e3 * statistics.median(times)


def main(argv: Sequence[str] | None = None) -> int:
    """Time generation, loading, inflation and point queries on a warehouse map."""
    parser = argparse.ArgumentParser(description="Benchmark map handling on a generated warehouse.")
    parser.add_argument("--width", type=float, default=30.0, help="hall width (m)")
    parser.add_argument("--height", type=float, default=30.0, help="hall height (m)")
    parser.add_argument("--resolution", type=float, default=0.05, help="m per pixel")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--repeat", type=int, default=5, help="runs per measurement (median reported)")
    parser.add_argument("--points", type=int, default=100_000, help="points per is_free query")
    parser.add_argument("--out", type=Path, default=None, help="also keep the map files in this folder")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of text")
    args = parser.parse_args(argv)
    sizes = {"width_m": args.width, "height_m": args.height, "resolution": args.resolution, "seed": args.seed}
    with tempfile.TemporaryDirectory() as scratch:
        yaml_path = write_warehouse(args.out or scratch, **sizes)
        occupancy = load_map(yaml_path)
        inflated = inflate(occupancy, FOOTPRINT_RADIUS_M)
        points = np.random.default_rng(1).uniform((0, 0), (args.width, args.height), (args.points, 2))
        results = {
            "map": {"path": str(yaml_path) if args.out else None, "shape": list(occupancy.shape), **sizes},
            "free_fraction": occupancy.free_fraction,
            "free_fraction_inflated": inflated.free_fraction,
            "make_warehouse_ms": _median_ms(lambda: make_warehouse(**sizes), args.repeat),
            "load_map_ms": _median_ms(lambda: load_map(yaml_path), args.repeat),
            "inflate_ms": _median_ms(lambda: inflate(occupancy, FOOTPRINT_RADIUS_M), args.repeat),
            "is_free_ms": _median_ms(lambda: inflated.is_free(points), args.repeat),
            "points": args.points,
            "repeat": args.repeat,
        }
    if args.json:
        print(json.dumps(results))
    else:
        for key, value in results.items():
            print(f"{key:>24}: {value:.2f}" if isinstance(value, float) else f"{key:>24}: {value}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
