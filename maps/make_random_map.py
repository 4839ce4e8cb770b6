"""Write a seeded random-obstacle benchmark map (ROS map_server YAML + PGM), like Nav2's planner benchmark.

Run from the repository::

    python maps/make_random_map.py --size 100 --density 0.1 --seed 0 --out /tmp/maps
    python maps/make_random_map.py --width 60 --height 40 --density 0.2 --resolution 0.05 --out /tmp/maps

The map is :func:`ballbotnav.bench.random_map.random_obstacle_map`: the free
interior ``[0, W] x [0, H]`` m, the bundled maps' wall and unknown band, and
square obstacles of random sides (``--min-side``/``--max-side``) at random
cells until ``--density`` of the interior is occupied. The same arguments give
the same bytes. Maps this large are generated, not bundled.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from ballbotnav.bench.random_map import DEFAULT_MAX_SIDE_M, DEFAULT_MIN_SIDE_M, write_random_map


def main(argv: Sequence[str] | None = None) -> int:
    """Parse the arguments, write the map, print the YAML path."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", type=float, default=None, help="width and height of the interior (m)")
    parser.add_argument("--width", type=float, default=100.0, help="interior width (m)")
    parser.add_argument("--height", type=float, default=100.0, help="interior height (m)")
    parser.add_argument("--resolution", type=float, default=0.05, help="cell side (m)")
    parser.add_argument("--density", type=float, default=0.1, help="fraction of the interior occupied")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--min-side", type=float, default=DEFAULT_MIN_SIDE_M, help="smallest obstacle side (m)")
    parser.add_argument("--max-side", type=float, default=DEFAULT_MAX_SIDE_M, help="largest obstacle side (m)")
    parser.add_argument("--name", default=None, help="base name of the files")
    parser.add_argument("--out", default=".", help="output folder")
    args = parser.parse_args(argv)
    width = args.size if args.size is not None else args.width
    height = args.size if args.size is not None else args.height
    path = write_random_map(
        args.out, args.name, width_m=width, height_m=height, resolution=args.resolution, density=args.density,
        seed=args.seed, min_side_m=args.min_side, max_side_m=args.max_side,
    )
    print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
