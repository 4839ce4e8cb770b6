"""OccupancyMap geometry (orientation, cell centres, point queries) and inflation.

Inflation and clearance are checked against brute-force square-to-square
distances and against sampled points inside free cells.
"""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from ballbotnav.maps.occupancy import OccupancyMap, inflate

COORD_TOL = 1e-9
"""Absolute tolerance (m) on cell-centre coordinates."""

DIST_TOL = 1e-9
"""Absolute tolerance (m) on brute-force distances."""

SAMPLES_PER_CELL = 16
"""Random points tried inside every free cell of an inflated map."""

grids = hnp.arrays(
    dtype=bool,
    shape=st.tuples(st.integers(1, 9), st.integers(1, 9)),
    elements=st.booleans(),
)
resolutions = st.sampled_from([0.05, 0.1, 0.25, 1.0])
origins = st.tuples(st.floats(-50, 50), st.floats(-50, 50))


def brute_square_distance(occupied: np.ndarray, resolution: float) -> np.ndarray:
    """Least distance (m) from each cell's square to an obstacle square or the outside."""
    rows, cols = occupied.shape
    out = np.empty(occupied.shape)
    obstacles = np.argwhere(occupied)
    for i, j in itertools.product(range(rows), range(cols)):
        best = min(i, j, rows - 1 - i, cols - 1 - j)  # gap in cells to the outside band
        for oi, oj in obstacles:
            gap = np.hypot(max(abs(oi - i) - 1, 0), max(abs(oj - j) - 1, 0))
            best = min(best, gap)
        if occupied[i, j]:
            best = 0.0
        out[i, j] = best * resolution
    return out


def point_to_squares(points: np.ndarray, occupancy: OccupancyMap, raw: np.ndarray) -> np.ndarray:
    """Least distance (m) from points to the raw obstacle squares and the map's outside."""
    x0, x1, y0, y1 = occupancy.extent
    res = occupancy.resolution_m
    best = np.minimum.reduce([points[:, 0] - x0, x1 - points[:, 0], points[:, 1] - y0, y1 - points[:, 1]])
    for i, j in np.argwhere(raw):
        lo = np.asarray(occupancy.origin_xy) + np.array([j, i]) * res
        gap = np.maximum(np.maximum(lo - points, points - (lo + res)), 0.0)
        best = np.minimum(best, np.hypot(gap[:, 0], gap[:, 1]))
    return best


# ---------------------------------------------------------------------------- geometry
@given(grid=grids, resolution=resolutions, origin=origins)
def test_cell_centre_formula(grid: np.ndarray, resolution: float, origin: tuple[float, float]) -> None:
    occupancy = OccupancyMap.from_array(grid, resolution, origin)
    centres = occupancy.cell_centres()
    rows, cols = grid.shape
    assert centres.shape == (rows, cols, 2)
    for i, j in itertools.product(range(rows), range(cols)):
        expected = np.array(origin) + (np.array([j, i]) + 0.5) * resolution
        np.testing.assert_allclose(centres[i, j], expected, atol=COORD_TOL)
    np.testing.assert_array_equal(occupancy.world_to_cell(centres)[..., 0], np.arange(rows)[:, None].repeat(cols, 1))
    np.testing.assert_array_equal(occupancy.world_to_cell(centres)[..., 1], np.arange(cols)[None, :].repeat(rows, 0))
    np.testing.assert_array_equal(occupancy.is_free(centres), ~grid)


def test_row_zero_is_lowest_y_and_top_row_first_flips() -> None:
    image = np.zeros((3, 4), dtype=bool)
    image[0, 0] = True  # top-left pixel of an image
    occupancy = OccupancyMap.from_array(image, 0.5, (1.0, -2.0), top_row_first=True)
    assert occupancy.occupied[2, 0] and occupancy.occupied.sum() == 1
    top_left_centre = (1.0 + 0.25, -2.0 + 1.5 - 0.25)
    assert not occupancy.is_free(top_left_centre)
    assert occupancy.is_free((1.0 + 0.25, -2.0 + 0.25))
    assert occupancy.extent == (1.0, 3.0, -2.0, -0.5)
    assert occupancy.shape == (3, 4)
    assert occupancy.width_m == 2.0 and occupancy.height_m == 1.5


def test_points_outside_or_not_finite_are_not_free() -> None:
    occupancy = OccupancyMap.from_array(np.zeros((4, 4), dtype=bool), 1.0, (0.0, 0.0))
    points = np.array([[-0.01, 1.0], [4.0, 1.0], [1.0, 4.0], [1.0, -1e-12], [np.nan, 1.0], [np.inf, 1.0], [0.0, 0.0]])
    np.testing.assert_array_equal(occupancy.is_free(points), [False] * 6 + [True])
    np.testing.assert_array_equal(occupancy.contains(points), [False] * 6 + [True])


def test_boundary_points_belong_to_the_upper_right_cell() -> None:
    occupancy = OccupancyMap.from_array(np.zeros((3, 3), dtype=bool), 0.5, (0.0, 0.0))
    np.testing.assert_array_equal(occupancy.world_to_cell([[0.5, 1.0], [0.0, 0.0]]), [[2, 1], [0, 0]])


@given(grid=grids, resolution=resolutions, origin=origins, data=st.data())
def test_is_free_matches_cell_lookup(
    grid: np.ndarray, resolution: float, origin: tuple[float, float], data: st.DataObject
) -> None:
    occupancy = OccupancyMap.from_array(grid, resolution, origin)
    fractions = data.draw(hnp.arrays(float, (20, 2), elements=st.floats(0.0, 0.999)))
    points = np.array(origin) + fractions * np.array([occupancy.width_m, occupancy.height_m])
    ij = occupancy.world_to_cell(points)
    np.testing.assert_array_equal(occupancy.is_free(points), ~grid[ij[:, 0], ij[:, 1]])
    back = occupancy.cell_to_world(ij)
    assert np.all(np.abs(back - points) <= resolution / 2 + COORD_TOL)


def test_value_type_is_frozen_and_read_only() -> None:
    occupancy = OccupancyMap.from_array([[0, 1]], 1.0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        occupancy.resolution_m = 2.0  # type: ignore[misc]
    with pytest.raises(ValueError):
        occupancy.occupied[0, 0] = True
    assert occupancy.free_fraction == 0.5
    assert occupancy.free_area_m2 == 1.0


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"occupied": np.zeros(3, bool)}, "2D"),
        ({"occupied": np.zeros((0, 3), bool)}, "at least one cell"),
        ({"resolution_m": 0.0}, "resolution_m"),
        ({"resolution_m": float("nan")}, "resolution_m"),
        ({"origin_xy": (0.0, float("inf"))}, "origin_xy"),
        ({"unknown": np.ones((2, 2), bool)}, "unknown"),
        ({"unknown": np.ones((1, 1), bool)}, "shape"),
        ({"inflation_radius_m": -1.0}, "inflation_radius_m"),
    ],
)
def test_invalid_fields_are_rejected(kwargs: dict, match: str) -> None:
    fields = {"occupied": np.zeros((2, 2), bool), "resolution_m": 1.0, "origin_xy": (0.0, 0.0), "sha256": ""}
    with pytest.raises(ValueError, match=match):
        OccupancyMap(**{**fields, **kwargs})


def test_from_array_adds_unknown_cells_to_obstacles() -> None:
    occupancy = OccupancyMap.from_array([[0, 0], [1, 0]], 1.0, unknown=[[0, 1], [0, 0]])
    np.testing.assert_array_equal(occupancy.occupied, [[0, 1], [1, 0]])
    np.testing.assert_array_equal(occupancy.unknown, [[0, 1], [0, 0]])
    other = OccupancyMap.from_array([[0, 0], [1, 0]], 2.0)
    assert occupancy.sha256 != other.sha256


# ---------------------------------------------------------------------------- inflation
@given(grid=grids, resolution=resolutions, radius_cells=st.floats(0.0, 4.0))
def test_inflation_matches_brute_force(grid: np.ndarray, resolution: float, radius_cells: float) -> None:
    occupancy = OccupancyMap.from_array(grid, resolution, (0.3, -0.7))
    radius = radius_cells * resolution
    distance = brute_square_distance(grid, resolution)
    inflated = inflate(occupancy, radius)
    clear = distance >= radius - DIST_TOL
    near_tie = np.abs(distance - radius) <= DIST_TOL
    expected = grid | ~clear
    np.testing.assert_array_equal(inflated.occupied[~near_tie], expected[~near_tie])
    np.testing.assert_allclose(occupancy.clearance_m(), distance, atol=DIST_TOL)


@given(grid=grids, radius_cells=st.floats(0.0, 3.0), seed=st.integers(0, 2**32 - 1))
def test_points_in_free_inflated_cells_are_a_radius_from_obstacles(
    grid: np.ndarray, radius_cells: float, seed: int
) -> None:
    resolution = 0.1
    occupancy = OccupancyMap.from_array(grid, resolution, (-0.2, 0.4))
    radius = radius_cells * resolution
    inflated = occupancy.inflated(radius)
    free = np.argwhere(~inflated.occupied)
    if free.size == 0:
        return
    rng = np.random.default_rng(seed)
    offsets = rng.uniform(0.0, 1.0, (free.shape[0], SAMPLES_PER_CELL, 2))
    corners = np.asarray(occupancy.origin_xy) + free[:, None, ::-1] * resolution
    points = (corners + offsets * resolution).reshape(-1, 2)
    assert np.all(point_to_squares(points, occupancy, grid) >= radius - DIST_TOL)


def test_inflation_tie_counts_as_clear() -> None:
    grid = np.zeros((31, 31), dtype=bool)
    grid[15, 15] = True
    occupancy = OccupancyMap.from_array(grid, 0.05)
    inflated = inflate(occupancy, 0.25)  # 0.25 m = exactly 5 cells of 0.05 m
    row = inflated.occupied[15]
    # cell 21 is 5 cells (0.25 m) away square-to-square: a tie, so clear; cell 20 is 4 cells away
    assert row[20] and not row[21]
    assert row[10] and not row[9]
    assert occupancy.clearance_m()[15, 21] == pytest.approx(0.25)
    # away from the blocked border band, exactly the cells less than 5 cells from the obstacle's square
    gaps = np.hypot(*np.maximum(np.abs(np.indices((31, 31)) - 15) - 1, 0))
    np.testing.assert_array_equal(inflated.occupied[5:26, 5:26], (gaps < 5)[5:26, 5:26])


def test_inflation_keeps_identity_and_accumulates_radius() -> None:
    grid = np.zeros((30, 30), dtype=bool)
    grid[10:12, 14:20] = True
    occupancy = OccupancyMap.from_array(grid, 0.05, unknown=np.eye(30, dtype=bool), source="x")
    same = inflate(occupancy, 0.0)
    np.testing.assert_array_equal(same.occupied, occupancy.occupied)
    twice = inflate(inflate(occupancy, 0.1), 0.15)
    assert twice.inflation_radius_m == pytest.approx(0.25)
    assert twice.sha256 == occupancy.sha256 and twice.source == "x"
    np.testing.assert_array_equal(twice.unknown, occupancy.unknown)
    assert np.all(twice.occupied >= inflate(occupancy, 0.2).occupied)
    with pytest.raises(ValueError, match="radius_m"):
        inflate(occupancy, -0.1)
    with pytest.raises(ValueError, match="radius_m"):
        inflate(occupancy, float("nan"))


def test_outside_of_the_map_counts_as_obstacle_when_inflating() -> None:
    occupancy = OccupancyMap.from_array(np.zeros((20, 20), dtype=bool), 0.1)
    inflated = inflate(occupancy, 0.25)  # 2.5 cells: the border band of 3 cells is blocked
    free_rows = np.flatnonzero(~inflated.occupied.all(axis=1))
    assert free_rows.min() == 3 and free_rows.max() == 16
