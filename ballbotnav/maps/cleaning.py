"""Unknown specks: small never-observed patches inside observed free space, which a SLAM map is full of.

A map made by SLAM marks a cell unknown when no range reading ended in it or
passed through it. Inside a room that has been driven through, such cells
come as specks of one to a few cells: a ray pattern's gaps, a person who
stood in the way, sensor noise. Every unknown cell is an obstacle to
``ballbotnav`` (a conservative reading, and the right one at the map's
edges and behind walls), and a speck inflated by the footprint is a disc of
half a metre: a few dozen of them cut a room into pockets that no policy
can cross. On a SLAM-like test map (8.5 m × 6.5 m, 32 unknown cells among
its free ones) the share of free space that reaches a goal fell from 88 %
to 0.5 % because of them.

:func:`free_unknown_specks` makes such specks free: the 8-connected patches
of unknown cells with at most a given area that touch neither an occupied
(observed) cell nor the map's edge, i.e. that observed free space surrounds
on every side. An unknown patch next to a wall may be the unseen side of
that wall, and one at the edge is the unmapped world beyond: both stay
obstacles, as do specks larger than the limit.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy import ndimage

from ballbotnav.maps.occupancy import OccupancyMap

EIGHT_CONNECTED = np.ones((3, 3), dtype=bool)
"""Neighbourhood of a cell: its eight neighbours (specks and their contact with occupied cells)."""


@dataclasses.dataclass(frozen=True)
class SpeckReport:
    """What :func:`free_unknown_specks` did.

    Attributes
    ----------
    freed : int
        Specks made free.
    freed_cells : int
        Cells in them.
    kept_enclosed : int
        Specks enclosed by free space but larger than the limit (still obstacles).
    largest_kept_m2 : float
        Area of the largest of those (m²), 0 if none.
    """

    freed: int
    freed_cells: int
    kept_enclosed: int
    largest_kept_m2: float


def free_unknown_specks(occupancy: OccupancyMap, max_area_m2: float) -> tuple[OccupancyMap, SpeckReport]:
    """The map with its small unknown patches enclosed by free space made free.

    Parameters
    ----------
    occupancy
        A raw (not inflated) map that records its unknown cells.
    max_area_m2
        Largest patch made free (m²); 0 frees none.

    Returns
    -------
    OccupancyMap
        The map with those cells free (neither occupied nor unknown); the
        same object when none is freed. Its ``sha256`` and ``source`` still
        name the file it was read from.
    SpeckReport
        The counts.

    Raises
    ------
    ValueError
        If ``max_area_m2`` is negative or the map is inflated.
    """
    if not max_area_m2 >= 0.0:
        raise ValueError(f"max_area_m2 must be >= 0, got {max_area_m2!r}")
    if occupancy.inflation_radius_m > 0.0:
        raise ValueError("unknown specks are freed on the raw map, before it is inflated")
    unknown = np.asarray(occupancy.unknown, dtype=bool)
    if not unknown.any():
        return occupancy, SpeckReport(0, 0, 0, 0.0)
    labels, count = ndimage.label(unknown, structure=EIGHT_CONNECTED)
    cells = np.bincount(labels.ravel(), minlength=count + 1)
    # a patch touching an observed obstacle (or the edge of the map) is not enclosed by free space
    observed_obstacle = np.asarray(occupancy.occupied, dtype=bool) & ~unknown
    near_obstacle = ndimage.binary_dilation(observed_obstacle, structure=EIGHT_CONNECTED)
    open_patch = np.zeros(count + 1, dtype=bool)
    open_patch[np.unique(labels[near_obstacle & unknown])] = True
    edge = np.concatenate([labels[0], labels[-1], labels[:, 0], labels[:, -1]])
    open_patch[np.unique(edge)] = True
    open_patch[0] = True  # label 0: the known cells
    cell_area = occupancy.resolution_m**2
    small = cells * cell_area <= max_area_m2 * (1.0 + 1e-9)
    enclosed = ~open_patch
    freed = enclosed & small
    kept = enclosed & ~small
    report = SpeckReport(
        freed=int(np.count_nonzero(freed)),
        freed_cells=int(cells[freed].sum()),
        kept_enclosed=int(np.count_nonzero(kept)),
        largest_kept_m2=float(cells[kept].max() * cell_area) if kept.any() else 0.0,
    )
    if report.freed == 0:
        return occupancy, report
    become_free = freed[labels]
    cleaned = dataclasses.replace(
        occupancy, occupied=occupancy.occupied & ~become_free, unknown=unknown & ~become_free
    )
    return cleaned, report
