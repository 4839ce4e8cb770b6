"""Generate the bundled maps (ROS map_server YAML + binary PGM), with numpy only.

Run from anywhere::

    python maps/make_maps.py            # (re)write the maps beside this script
    python maps/make_maps.py --out DIR  # write them somewhere else
    python maps/make_maps.py --check    # exit 1 if the committed files differ

The output is byte-for-byte reproducible. Every map has the same frame: a free
interior ``[0, W] x [0, H]`` m, a 0.10 m wall around it and a 0.40 m band of
unknown space (grey 205) outside the wall, so the map origin is
``(-0.5, -0.5)`` and the instantiation grid (multiples of d = 0.5 m) lines up
with the map whether it is anchored at the world origin or at the map origin.
Cells are coloured as the ROS map_saver writes them: free 254, occupied 0,
unknown 205, with thresholds 0.65 / 0.196. Obstacles are given in world
metres and rasterised by cell centre.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

RESOLUTION = 0.05
"""Pixel side (m)."""

MARGIN = 0.5
"""Distance from the free interior to the image border (m): wall + unknown band."""

WALL = 0.10
"""Thickness of the walls around the interior (m)."""

FREE, OCCUPIED, UNKNOWN = 254, 0, 205
OCCUPIED_THRESH, FREE_THRESH = 0.65, 0.196

Rect = tuple[float, float, float, float]
"""(x_min, y_min, x_max, y_max) in m."""

Disc = tuple[float, float, float]
"""(x, y, radius) in m."""


@dataclass(frozen=True)
class MapSpec:
    """One bundled map: its interior size and obstacles."""

    name: str
    width_m: float
    height_m: float
    boxes: tuple[Rect, ...] = ()
    discs: tuple[Disc, ...] = ()
    comment: str = ""
    extra_walls: tuple[Rect, ...] = field(default=())


def rasterise(spec: MapSpec) -> np.ndarray:
    """Grey image (row 0 = top) of a map spec."""
    cols = int(round((spec.width_m + 2 * MARGIN) / RESOLUTION))
    rows = int(round((spec.height_m + 2 * MARGIN) / RESOLUTION))
    x = -MARGIN + (np.arange(cols) + 0.5) * RESOLUTION
    y = -MARGIN + (np.arange(rows) + 0.5) * RESOLUTION
    xx, yy = np.meshgrid(x, y)  # row 0 = lowest y here; flipped at the end

    def inside(rect: Rect) -> np.ndarray:
        x0, y0, x1, y1 = rect
        return (xx > x0) & (xx < x1) & (yy > y0) & (yy < y1)

    grey = np.full((rows, cols), UNKNOWN, dtype=np.uint8)
    outer = (-WALL, -WALL, spec.width_m + WALL, spec.height_m + WALL)
    grey[inside(outer)] = OCCUPIED
    grey[inside((0.0, 0.0, spec.width_m, spec.height_m))] = FREE
    for rect in spec.boxes + spec.extra_walls:
        grey[inside(rect)] = OCCUPIED
    for cx, cy, radius in spec.discs:
        grey[np.hypot(xx - cx, yy - cy) < radius] = OCCUPIED
    return grey[::-1].copy()


def encode_pgm(grey: np.ndarray, comment: str) -> bytes:
    """Binary PGM (P5, maxval 255) of a uint8 image."""
    notes = "".join(f"# {line}\n" for line in comment.splitlines())
    header = f"P5\n{notes}{grey.shape[1]} {grey.shape[0]}\n255\n".encode("ascii")
    return header + np.ascontiguousarray(grey, dtype=np.uint8).tobytes()


def yaml_text(spec: MapSpec) -> str:
    """The map_server YAML file of a spec."""
    lines = [f"# {line}" for line in spec.comment.splitlines()]
    lines += [
        f"image: {spec.name}.pgm",
        "mode: trinary",
        f"resolution: {RESOLUTION}",
        f"origin: [{-MARGIN}, {-MARGIN}, 0.0]",
        "negate: 0",
        f"occupied_thresh: {OCCUPIED_THRESH}",
        f"free_thresh: {FREE_THRESH}",
    ]
    return "\n".join(lines) + "\n"


def lab() -> MapSpec:
    """The paper's lab: 3.5 m x 3.5 m free area with three boxes (its Fig. 4)."""
    return MapSpec(
        name="lab",
        width_m=3.5,
        height_m=3.5,
        boxes=(
            (1.05, 1.05, 1.45, 1.45),  # between start (0.5, 0.5) and the goal (2, 2)
            (2.45, 1.15, 3.05, 1.35),  # between start (3.0, 0.5) and the goal
            (1.00, 2.35, 1.50, 2.65),  # between start (0.5, 3.0) and the goal
        ),
        comment=(
            "ballbotnav lab map: 3.5 m x 3.5 m free area, x, y in [0, 3.5] m, three boxes.\n"
            "Point-point goal (2, 2) m; starts (0.5, 0.5), (3.0, 0.5), (0.5, 3.0), (3.0, 3.0) m."
        ),
    )


def lab_loop() -> MapSpec:
    """The lab with one central box, for the surveillance loop (the paper's Fig. 8)."""
    return MapSpec(
        name="lab_loop",
        width_m=3.5,
        height_m=3.5,
        boxes=((1.45, 1.45, 2.05, 2.05),),
        comment=(
            "ballbotnav lab map for surveillance: 3.5 m x 3.5 m free area, one 0.6 m box at (1.75, 1.75).\n"
            "Loop goals e.g. at (1.0, 1.0), (2.5, 1.0), (2.5, 2.5), (1.0, 2.5) m."
        ),
    )


def office() -> MapSpec:
    """Two rooms joined by a 1.2 m doorway, with furniture."""
    return MapSpec(
        name="office",
        width_m=6.5,
        height_m=4.0,
        extra_walls=(
            (3.20, 0.00, 3.30, 1.40),  # dividing wall, below the doorway
            (3.20, 2.60, 3.30, 4.00),  # dividing wall, above the doorway
        ),
        boxes=(
            (0.50, 3.30, 2.00, 4.00),  # desk against the top wall of the left room
            (0.00, 0.00, 0.60, 0.60),  # cabinet in the lower-left corner
            (6.00, 0.50, 6.50, 2.50),  # shelves against the right wall
            (4.40, 2.80, 5.20, 3.40),  # table in the right room
        ),
        comment=(
            "ballbotnav office map: two rooms (x in [0, 3.2] and [3.3, 6.5] m, y in [0, 4] m)\n"
            "joined by a doorway at x = 3.2..3.3 m, y = 1.4..2.6 m (1.2 m wide)."
        ),
    )


def _rounded_rect_gap(a: tuple[Rect, float], b: tuple[Rect, float]) -> float:
    """Distance between two rectangles grown by radii (a disc is a point rectangle)."""
    (ax0, ay0, ax1, ay1), ra = a
    (bx0, by0, bx1, by1), rb = b
    dx = max(bx0 - ax1, ax0 - bx1, 0.0)
    dy = max(by0 - ay1, ay0 - by1, 0.0)
    return float(np.hypot(dx, dy)) - ra - rb


def cluttered(seed: int = 6, count: int = 24) -> MapSpec:
    """A 6 m x 6 m room with seeded random boxes and round obstacles."""
    rng = np.random.default_rng(seed)
    size, gap, wall_gap = 6.0, 0.9, 0.5
    keep_clear = [((x, y, x, y), 0.0) for x, y in ((0.5, 0.5), (5.5, 5.5), (3.0, 3.0))]
    boxes: list[Rect] = []
    discs: list[Disc] = []
    placed: list[tuple[Rect, float]] = []
    for _ in range(20_000):
        if len(placed) == count:
            break
        cx, cy = (np.round(rng.uniform(0.0, size, 2) / RESOLUTION) * RESOLUTION).tolist()
        if rng.uniform() < 0.35:
            radius = float(np.round(rng.uniform(0.1, 0.25) / RESOLUTION) * RESOLUTION)
            shape: tuple[Rect, float] = ((cx, cy, cx, cy), radius)
        else:
            hx, hy = (np.round(rng.uniform(0.1, 0.4, 2) / RESOLUTION) * RESOLUTION).tolist()
            shape = ((cx - hx, cy - hy, cx + hx, cy + hy), 0.0)
        (x0, y0, x1, y1), grow = shape
        if min(x0, y0, size - x1, size - y1) - grow < wall_gap:
            continue
        if any(_rounded_rect_gap(shape, point) < 0.8 for point in keep_clear):
            continue
        if any(_rounded_rect_gap(shape, other) < gap for other in placed):
            continue
        placed.append(shape)
        if grow > 0.0:
            discs.append((round(cx, 2), round(cy, 2), round(grow, 2)))
        else:
            boxes.append((round(x0, 2), round(y0, 2), round(x1, 2), round(y1, 2)))
    return MapSpec(
        name="cluttered",
        width_m=size,
        height_m=size,
        boxes=tuple(boxes),
        discs=tuple(discs),
        comment=(
            f"ballbotnav cluttered room: 6 m x 6 m, {len(boxes)} boxes and {len(discs)} round obstacles\n"
            f"(seed {seed}), at least {gap} m apart and {wall_gap} m from the walls;\n"
            "(0.5, 0.5), (3, 3) and (5.5, 5.5) m kept clear by 0.8 m."
        ),
    )


SPECS: tuple[Callable[[], MapSpec], ...] = (lab, lab_loop, office, cluttered)


def render_all() -> dict[str, bytes]:
    """File name -> contents of every bundled map file."""
    files: dict[str, bytes] = {}
    for make in SPECS:
        spec = make()
        creator = f"CREATOR: maps/make_maps.py ({spec.name}), {RESOLUTION} m/pixel"
        files[f"{spec.name}.pgm"] = encode_pgm(rasterise(spec), creator)
        files[f"{spec.name}.yaml"] = yaml_text(spec).encode("utf-8")
    return files


def main(argv: Sequence[str] | None = None) -> int:
    """Write (or check) the bundled maps; return the exit code."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path(__file__).resolve().parent, help="output folder")
    parser.add_argument("--check", action="store_true", help="compare with the files in --out instead of writing")
    args = parser.parse_args(argv)
    stale = []
    for name, content in render_all().items():
        target = args.out / name
        if args.check:
            if not target.is_file() or target.read_bytes() != content:
                stale.append(name)
        else:
            args.out.mkdir(parents=True, exist_ok=True)
            target.write_bytes(content)
            print(f"wrote {target}")
    if stale:
        print(f"out of date: {', '.join(stale)}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
