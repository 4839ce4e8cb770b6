"""The occupancy grid value type: cells, world coordinates and inflation.

An :class:`OccupancyMap` is a boolean grid of obstacle cells on a square
lattice of side ``resolution_m``. Rows count **upwards**: row 0 holds the
lowest y (the image is flipped on loading, as the ROS map_server does), so
cell ``(i, j)`` — row ``i``, column ``j`` — covers

``[ox + j·res, ox + (j+1)·res) × [oy + i·res, oy + (i+1)·res)``

and has its centre at ``origin + (j + 0.5, i + 0.5)·res``, where ``origin``
is the world position of the lower-left corner of the lower-left cell.
Unknown cells are obstacles, and so is everything outside the grid.

Inflation by a footprint radius ``r`` (:func:`inflate`) marks every cell
whose square comes closer than ``r`` to the square of an obstacle cell (or to
the outside of the map). After inflation, a robot of radius ``r`` whose centre
lies anywhere in a free cell overlaps no obstacle, so point queries on the
inflated map (:meth:`OccupancyMap.is_free`) are a sound collision test.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ballbotnav.types import FloatArray, frozen_array

BoolGrid = NDArray[np.bool_]
"""(rows, cols) boolean grid, row 0 = lowest y."""

_CELL_LIMIT = float(np.iinfo(np.int64).max // 2)
"""Cell indices are clipped to this magnitude before the cast to int64 (far points stay far, without overflow)."""

_TIE_TOLERANCE = 1e-9
"""Tolerance (in cells, relative above one cell) under which a distance equal to the radius is a tie (clear)."""


def _frozen_bool_grid(values: ArrayLike, name: str) -> BoolGrid:
    grid = frozen_array(values, bool, name=name)
    if grid.ndim != 2:
        raise ValueError(f"{name} must be a 2D grid, got shape {grid.shape}")
    if grid.size == 0:
        raise ValueError(f"{name} must have at least one cell, got shape {grid.shape}")
    return grid


def content_sha256(occupied: BoolGrid, resolution_m: float, origin_xy: tuple[float, float]) -> str:
    """Hash of a grid and its placement, for maps made in memory.

    Parameters
    ----------
    occupied
        (rows, cols) obstacle grid, row 0 = lowest y.
    resolution_m
        Cell side (m).
    origin_xy
        Lower-left corner of the grid (m).

    Returns
    -------
    str
        Hex SHA-256 of the shape, resolution, origin and packed cells.
    """
    digest = hashlib.sha256()
    header = f"occupancy {occupied.shape[0]} {occupied.shape[1]} {resolution_m!r} {origin_xy[0]!r} {origin_xy[1]!r}\n"
    digest.update(header.encode("ascii"))
    digest.update(np.packbits(np.ascontiguousarray(occupied, dtype=bool)).tobytes())
    return digest.hexdigest()


@dataclasses.dataclass(frozen=True, eq=False)
class OccupancyMap:
    """A 2D obstacle grid placed in the world frame.

    Parameters
    ----------
    occupied
        (rows, cols) bool, True where the robot may not be: occupied, partly
        occupied and unknown cells (and inflated cells after :func:`inflate`).
        Row 0 is the lowest y. Stored as a read-only copy.
    resolution_m
        Side of a square cell (m), > 0.
    origin_xy
        World position (m) of the lower-left corner of cell (0, 0).
    sha256
        Hex SHA-256 identifying the source: of the YAML file followed by the
        image file for a map loaded from YAML, see :func:`~ballbotnav.maps.ros_map.load_map`.
    source
        Path of the file the map was loaded from ("" if made in memory).
    unknown
        (rows, cols) bool, True where the source marked the cell unknown
        (a subset of ``occupied``); all False if not given.
    inflation_radius_m
        Footprint radius (m) the obstacles have been inflated by (0: raw map).
    """

    occupied: BoolGrid
    resolution_m: float
    origin_xy: tuple[float, float]
    sha256: str
    source: str = ""
    unknown: BoolGrid | None = None
    inflation_radius_m: float = 0.0

    def __post_init__(self) -> None:
        occupied = _frozen_bool_grid(self.occupied, "occupied")
        if self.unknown is None:
            unknown = np.zeros_like(occupied)
            unknown.setflags(write=False)
        else:
            unknown = _frozen_bool_grid(self.unknown, "unknown")
            if unknown.shape != occupied.shape:
                raise ValueError(f"unknown has shape {unknown.shape}, occupied has {occupied.shape}")
            if np.any(unknown & ~occupied):
                raise ValueError("every unknown cell must also be occupied")
        resolution = float(self.resolution_m)
        if not (math.isfinite(resolution) and resolution > 0.0):
            raise ValueError(f"resolution_m must be finite and > 0, got {self.resolution_m!r}")
        origin = tuple(float(v) for v in self.origin_xy)
        if len(origin) != 2 or not all(math.isfinite(v) for v in origin):
            raise ValueError(f"origin_xy must be two finite numbers, got {self.origin_xy!r}")
        radius = float(self.inflation_radius_m)
        if not (math.isfinite(radius) and radius >= 0.0):
            raise ValueError(f"inflation_radius_m must be finite and >= 0, got {self.inflation_radius_m!r}")
        object.__setattr__(self, "occupied", occupied)
        object.__setattr__(self, "unknown", unknown)
        object.__setattr__(self, "resolution_m", resolution)
        object.__setattr__(self, "origin_xy", origin)
        object.__setattr__(self, "inflation_radius_m", radius)

    # ------------------------------------------------------------------ constructors
    @classmethod
    def from_array(
        cls,
        occupied: ArrayLike,
        resolution_m: float,
        origin_xy: tuple[float, float] = (0.0, 0.0),
        *,
        top_row_first: bool = False,
        unknown: ArrayLike | None = None,
        source: str = "",
    ) -> OccupancyMap:
        """Make a map from an in-memory grid.

        Parameters
        ----------
        occupied
            (rows, cols) truthy where there is an obstacle.
        resolution_m
            Cell side (m).
        origin_xy
            Lower-left corner of the grid (m).
        top_row_first
            True if row 0 of ``occupied`` (and ``unknown``) is the *top* of
            the map, as in an image; they are then flipped.
        unknown
            Optional (rows, cols) grid of unknown cells; they are added to the
            obstacles.
        source
            Optional description of where the grid came from.

        Returns
        -------
        OccupancyMap
            With ``sha256`` computed from the content (:func:`content_sha256`).
        """
        grid = _frozen_bool_grid(occupied, "occupied")
        unknown_grid = None if unknown is None else _frozen_bool_grid(unknown, "unknown")
        if top_row_first:
            grid = grid[::-1]
            unknown_grid = None if unknown_grid is None else unknown_grid[::-1]
        if unknown_grid is not None:
            if unknown_grid.shape != grid.shape:
                raise ValueError(f"unknown has shape {unknown_grid.shape}, occupied has {grid.shape}")
            grid = grid | unknown_grid
        origin = (float(origin_xy[0]), float(origin_xy[1]))
        return cls(
            occupied=grid,
            resolution_m=resolution_m,
            origin_xy=origin,
            sha256=content_sha256(grid, float(resolution_m), origin),
            source=source,
            unknown=unknown_grid,
        )

    # ------------------------------------------------------------------ geometry
    @property
    def shape(self) -> tuple[int, int]:
        """(rows, cols) of the grid."""
        return (int(self.occupied.shape[0]), int(self.occupied.shape[1]))

    @property
    def width_m(self) -> float:
        """Extent along x (m)."""
        return self.shape[1] * self.resolution_m

    @property
    def height_m(self) -> float:
        """Extent along y (m)."""
        return self.shape[0] * self.resolution_m

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """(x_min, x_max, y_min, y_max) of the grid (m); matplotlib's ``imshow`` order."""
        x0, y0 = self.origin_xy
        return (x0, x0 + self.width_m, y0, y0 + self.height_m)

    @property
    def free_fraction(self) -> float:
        """Fraction of cells that are free."""
        return float(1.0 - np.count_nonzero(self.occupied) / self.occupied.size)

    @property
    def free_area_m2(self) -> float:
        """Total area of the free cells (m²)."""
        return float(np.count_nonzero(~self.occupied)) * self.resolution_m**2

    def world_to_cell(self, xy: ArrayLike) -> NDArray[np.int64]:
        """Cell indices of world points, without bounds checks.

        Parameters
        ----------
        xy
            (..., 2) points ``[x, y]`` (m).

        Returns
        -------
        numpy.ndarray
            (..., 2) int64 ``[i, j]`` = (row from the bottom, column); points
            on a cell boundary belong to the cell above / to the right. Use
            :meth:`contains` to know which indices are inside the grid.
        """
        points = np.asarray(xy, dtype=float)
        if points.shape[-1:] != (2,):
            raise ValueError(f"xy must have shape (..., 2), got {points.shape}")
        origin = np.asarray(self.origin_xy)
        with np.errstate(invalid="ignore", over="ignore"):
            scaled = np.floor((points - origin) / self.resolution_m)
        scaled = np.nan_to_num(scaled, nan=-1.0, posinf=-1.0, neginf=-1.0)
        col_row = np.clip(scaled, -_CELL_LIMIT, _CELL_LIMIT).astype(np.int64)
        return col_row[..., ::-1].copy()

    def cell_to_world(self, ij: ArrayLike) -> FloatArray:
        """World centres of cells.

        Parameters
        ----------
        ij
            (..., 2) integer ``[i, j]`` (row from the bottom, column).

        Returns
        -------
        numpy.ndarray
            (..., 2) ``origin + (j + 0.5, i + 0.5) * resolution`` (m).
        """
        cells = np.asarray(ij)
        if cells.shape[-1:] != (2,):
            raise ValueError(f"ij must have shape (..., 2), got {cells.shape}")
        return np.asarray(self.origin_xy) + (cells[..., ::-1].astype(float) + 0.5) * self.resolution_m

    def cell_centres(self) -> FloatArray:
        """World centres of every cell.

        Returns
        -------
        numpy.ndarray
            (rows, cols, 2): ``[..., 0]`` is x, ``[..., 1]`` is y (m).
        """
        rows, cols = self.shape
        i, j = np.meshgrid(np.arange(rows), np.arange(cols), indexing="ij")
        return self.cell_to_world(np.stack([i, j], axis=-1))

    def contains(self, xy: ArrayLike) -> NDArray[np.bool_]:
        """True for points inside the grid's extent.

        Parameters
        ----------
        xy
            (..., 2) points (m).

        Returns
        -------
        numpy.ndarray
            (...,) bool.
        """
        ij = self.world_to_cell(xy)
        rows, cols = self.shape
        finite = np.all(np.isfinite(np.asarray(xy, dtype=float)), axis=-1)
        return finite & (ij[..., 0] >= 0) & (ij[..., 0] < rows) & (ij[..., 1] >= 0) & (ij[..., 1] < cols)

    def is_free(self, xy: ArrayLike) -> NDArray[np.bool_]:
        """True for points inside the grid whose cell is free.

        Parameters
        ----------
        xy
            (..., 2) points (m).

        Returns
        -------
        numpy.ndarray
            (...,) bool; False outside the map and for non-finite points.
        """
        points = np.asarray(xy, dtype=float)
        ij = self.world_to_cell(points)
        rows, cols = self.shape
        inside = (  # contains(), without finding the cells twice
            np.all(np.isfinite(points), axis=-1)
            & (ij[..., 0] >= 0) & (ij[..., 0] < rows) & (ij[..., 1] >= 0) & (ij[..., 1] < cols)
        )
        i = np.where(inside, ij[..., 0], 0)
        j = np.where(inside, ij[..., 1], 0)
        return inside & ~self.occupied[np.clip(i, 0, rows - 1), np.clip(j, 0, cols - 1)]

    # ------------------------------------------------------------------ obstacles
    def clearance_m(self) -> FloatArray:
        """Distance from each cell to the nearest obstacle or the map's outside.

        Returns
        -------
        numpy.ndarray
            (rows, cols) float (m): the least distance between the cell's
            square and an obstacle cell's square, so every point of a cell is
            at least this far from every obstacle; 0 for obstacle cells and
            their neighbours.
        """
        return np.sqrt(_square_distance_cells2(self.occupied)) * self.resolution_m

    def inflated(self, radius_m: float) -> OccupancyMap:
        """This map with obstacles grown by a footprint radius; see :func:`inflate`."""
        return inflate(self, radius_m)

    def inflated_to(self, radius_m: float) -> OccupancyMap:
        """This map inflated so that its total inflation is ``radius_m``: grown by the rest only (or unchanged).

        A map that already carries some inflation (``inflation_radius_m``) is
        grown by ``radius_m - inflation_radius_m``; one that carries as much or
        more is returned as it is.
        """
        extra = max(float(radius_m) - self.inflation_radius_m, 0.0)
        return inflate(self, extra) if extra > 0.0 else self


def _square_distance_cells2(occupied: BoolGrid) -> FloatArray:
    """Squared square-to-square distance (in cells²) to the nearest obstacle.

    The outside of the grid counts as obstacle. The distance between the
    squares of two cells whose indices differ by (di, dj) is
    ``hypot(max(|di|-1, 0), max(|dj|-1, 0))``, which is the centre-to-centre
    distance to the obstacle set grown by one cell in all eight directions —
    so one 3×3 dilation and one Euclidean distance transform give it exactly.
    """
    from scipy import ndimage  # noqa: PLC0415 - 0.3 s to import; only obstacle distances need it

    padded = np.pad(occupied, 1, mode="constant", constant_values=True)
    grown = ndimage.binary_dilation(padded, structure=np.ones((3, 3), dtype=bool))
    distance = ndimage.distance_transform_edt(~grown)
    return np.rint(np.square(distance[1:-1, 1:-1]))


def inflate(occupancy: OccupancyMap, radius_m: float) -> OccupancyMap:
    """Grow the obstacles of a map by a footprint radius.

    A cell becomes an obstacle when the distance between its square and the
    square of an obstacle cell, or the outside of the grid, is less than
    ``radius_m`` (a distance equal to the radius, to within 1e-9 cells, counts
    as clear). A disc of radius ``radius_m`` centred anywhere in a cell that
    stays free therefore overlaps no obstacle cell. Inflating an already
    inflated map grows it further, from the inflated obstacles.

    Parameters
    ----------
    occupancy
        The map to inflate.
    radius_m
        Footprint radius (m), >= 0; 0 returns an equal map.

    Returns
    -------
    OccupancyMap
        Same placement, ``sha256``, ``source`` and ``unknown``;
        ``inflation_radius_m`` increased by ``radius_m``.

    Raises
    ------
    ValueError
        If ``radius_m`` is negative or not finite.
    """
    radius = float(radius_m)
    if not (math.isfinite(radius) and radius >= 0.0):
        raise ValueError(f"radius_m must be finite and >= 0, got {radius_m!r}")
    radius_cells = radius / occupancy.resolution_m
    distance_cells = np.sqrt(_square_distance_cells2(occupancy.occupied))
    blocked = occupancy.occupied | (distance_cells < radius_cells - _TIE_TOLERANCE * max(1.0, radius_cells))
    return dataclasses.replace(
        occupancy, occupied=blocked, inflation_radius_m=occupancy.inflation_radius_m + radius
    )
