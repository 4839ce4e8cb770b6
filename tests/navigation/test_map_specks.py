"""Unknown specks inside observed free space: freed when small and enclosed, kept next to walls and at the edge."""

from __future__ import annotations

from collections import deque

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ballbotnav.maps.cleaning import free_unknown_specks
from ballbotnav.maps.occupancy import OccupancyMap

RESOLUTION_M = 0.05
CELL_M2 = RESOLUTION_M**2


def _map(grid: np.ndarray) -> OccupancyMap:
    """0 free, 1 occupied, 2 unknown (row 0 = lowest y)."""
    return OccupancyMap.from_array(grid > 0, RESOLUTION_M, unknown=grid == 2, source="specks")


def _room() -> np.ndarray:
    grid = np.zeros((20, 30), dtype=np.int8)
    grid[[0, -1], :] = 1
    grid[:, [0, -1]] = 1
    return grid


def test_a_speck_in_free_space_is_freed_and_one_at_a_wall_is_kept() -> None:
    grid = _room()
    grid[10, 10] = 2  # enclosed by free cells
    grid[5:7, 20] = 2  # two cells, enclosed
    grid[1, 15] = 2  # next to the wall
    cleaned, report = free_unknown_specks(_map(grid), 4 * CELL_M2)
    assert (report.freed, report.freed_cells, report.kept_enclosed) == (2, 3, 0)
    assert not cleaned.occupied[10, 10] and not cleaned.occupied[5, 20] and not cleaned.unknown[6, 20]
    assert cleaned.occupied[1, 15] and cleaned.unknown[1, 15]
    assert cleaned.sha256 == _map(grid).sha256, "the map still names its file"


def test_a_patch_larger_than_the_limit_stays_and_is_reported() -> None:
    grid = _room()
    grid[8:11, 8:11] = 2  # nine cells
    cleaned, report = free_unknown_specks(_map(grid), 8 * CELL_M2)
    assert (report.freed, report.kept_enclosed) == (0, 1)
    assert report.largest_kept_m2 == pytest.approx(9 * CELL_M2)
    assert cleaned.occupied[8:11, 8:11].all()
    _, report = free_unknown_specks(_map(grid), 9 * CELL_M2)  # exactly the limit: freed
    assert report.freed == 1


def test_unknown_at_the_edge_of_the_map_and_diagonal_contact_with_a_wall_are_kept() -> None:
    grid = np.zeros((10, 10), dtype=np.int8)
    grid[0, 5] = 2  # on the map's edge: the unmapped world beyond
    grid[5, 5] = 1
    grid[6, 6] = 2  # touches the obstacle corner to corner
    _, report = free_unknown_specks(_map(grid), 1.0)
    assert report.freed == 0


def test_zero_frees_nothing_and_an_inflated_map_is_refused() -> None:
    grid = _room()
    grid[10, 10] = 2
    occupancy = _map(grid)
    same, report = free_unknown_specks(occupancy, 0.0)
    assert same is occupancy and report.freed == 0
    with pytest.raises(ValueError, match="raw map"):
        free_unknown_specks(occupancy.inflated(0.1), 1.0)
    with pytest.raises(ValueError, match=">= 0"):
        free_unknown_specks(occupancy, -1.0)


def _reference(grid: np.ndarray, max_cells: int) -> np.ndarray:
    """Brute force: a breadth-first search per unknown patch; True where a cell is freed."""
    rows, cols = grid.shape
    seen = np.zeros(grid.shape, dtype=bool)
    freed = np.zeros(grid.shape, dtype=bool)
    for start in zip(*np.nonzero(grid == 2)):
        if seen[start]:
            continue
        patch, queue, enclosed = [], deque([start]), True
        seen[start] = True
        while queue:
            r, c = queue.popleft()
            patch.append((r, c))
            if r in (0, rows - 1) or c in (0, cols - 1):
                enclosed = False
            for dr in (-1, 0, 1):
                for dc in (-1, 0, 1):
                    rr, cc = r + dr, c + dc
                    if 0 <= rr < rows and 0 <= cc < cols:
                        if grid[rr, cc] == 1:
                            enclosed = False
                        elif grid[rr, cc] == 2 and not seen[rr, cc]:
                            seen[rr, cc] = True
                            queue.append((rr, cc))
        if enclosed and len(patch) <= max_cells:
            for cell in patch:
                freed[cell] = True
    return freed


@settings(max_examples=60, deadline=None)
@given(
    grid=st.integers(0, 2**32 - 1).map(
        lambda seed: np.random.default_rng(seed).choice(3, size=(12, 15), p=[0.8, 0.08, 0.12]).astype(np.int8)
    ),
    max_cells=st.integers(0, 6),
)
def test_the_freed_cells_are_those_a_breadth_first_search_finds(grid: np.ndarray, max_cells: int) -> None:
    occupancy = _map(grid)
    cleaned, report = free_unknown_specks(occupancy, max_cells * CELL_M2)
    freed = occupancy.occupied & ~cleaned.occupied
    np.testing.assert_array_equal(freed, _reference(grid, max_cells))
    assert report.freed_cells == int(freed.sum())
    np.testing.assert_array_equal(cleaned.unknown, occupancy.unknown & ~freed)
