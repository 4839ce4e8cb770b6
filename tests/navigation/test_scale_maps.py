"""The random benchmark maps, the grid-planner baseline and the pair protocol of ``bench --suite scale``."""

from __future__ import annotations

import numpy as np
import pytest

from ballbotnav.bench.random_map import MARGIN_M, random_obstacle_map, write_random_map
from ballbotnav.bench.scale import draw_pairs
from ballbotnav.maps.grid_reach import GridComponents
from ballbotnav.maps.occupancy import OccupancyMap, inflate
from ballbotnav.maps.ros_map import load_map

DENSITY_ATOL = 0.02
"""Largest excess of the drawn density over the requested one (one obstacle of at most 2 m × 2 m on 10 m × 10 m)."""


@pytest.mark.parametrize("density", [0.0, 0.1, 0.2])
def test_random_map_density_and_frame(density: float) -> None:
    occupancy = random_obstacle_map(10.0, 8.0, 0.05, density, seed=3)
    margin = round(MARGIN_M / 0.05)
    interior = occupancy.occupied[margin:-margin, margin:-margin]
    assert interior.shape == (160, 200)
    assert density <= interior.mean() <= density + DENSITY_ATOL
    assert occupancy.origin_xy == pytest.approx((-MARGIN_M, -MARGIN_M))
    assert occupancy.occupied[:margin].all() and occupancy.unknown[0].all()


def test_random_map_is_seeded_and_loads_back(tmp_path) -> None:
    a = random_obstacle_map(6.0, 6.0, 0.05, 0.15, seed=7)
    b = random_obstacle_map(6.0, 6.0, 0.05, 0.15, seed=7)
    c = random_obstacle_map(6.0, 6.0, 0.05, 0.15, seed=8)
    np.testing.assert_array_equal(a.occupied, b.occupied)
    assert not np.array_equal(a.occupied, c.occupied)
    path = write_random_map(tmp_path, width_m=6.0, height_m=6.0, density=0.15, seed=7)
    loaded = load_map(path)
    np.testing.assert_array_equal(loaded.occupied, a.occupied)
    np.testing.assert_array_equal(loaded.unknown, a.unknown)


def test_random_map_rejects_bad_sizes() -> None:
    with pytest.raises(ValueError, match="density"):
        random_obstacle_map(10.0, 10.0, 0.05, 0.9)
    with pytest.raises(ValueError, match="width"):
        random_obstacle_map(10.01, 10.0, 0.05, 0.1)


def test_grid_components_against_a_wall() -> None:
    grid = np.zeros((20, 30), dtype=bool)
    grid[:, 15] = True  # a wall splits the map in two
    occupancy = OccupancyMap.from_array(grid, 0.1)
    components = GridComponents.of(occupancy)
    assert components.count == 2
    a = np.array([[0.5, 0.5], [0.5, 0.5], [1.55, 0.5], [-1.0, 0.5]])
    b = np.array([[1.2, 1.8], [2.5, 0.5], [0.5, 0.5], [0.5, 0.5]])
    np.testing.assert_array_equal(components.connectable(a, b), [True, False, False, False])
    grid[10, 15] = False  # one free cell joins them
    assert GridComponents.of(OccupancyMap.from_array(grid, 0.1)).connectable(a[1:2], b[1:2]).all()


def test_draw_pairs_protocol() -> None:
    inflated = inflate(random_obstacle_map(12.0, 12.0, 0.05, 0.1, seed=0), 0.25)
    starts, goals = draw_pairs(inflated, 50, 3.0, seed=1)
    again = draw_pairs(inflated, 50, 3.0, seed=1)
    np.testing.assert_array_equal(starts, again[0])
    assert starts.shape == goals.shape == (50, 2)
    assert np.all(np.hypot(*(starts - goals).T) >= 3.0)
    assert inflated.is_free(starts).all() and inflated.is_free(goals).all()
    np.testing.assert_allclose(np.round(starts / 0.5) * 0.5, starts)


def test_measure_case_runs_the_protocol_on_a_small_hall(monkeypatch, lab_policies) -> None:
    from ballbotnav.bench import scale

    monkeypatch.setattr(scale, "_palette", lambda case: (lab_policies, None))
    case = scale.ScaleCase(size_m=6.0, density=0.1, pairs=8, max_iterations=1)
    figures = scale.measure_case(case)
    assert figures["pairs"] == 8 and figures["instances"] > 0 and figures["representation"] == "junction"
    assert figures["found"] + sum(figures["failures"].values()) == 8
    assert figures["found_of_connectable"] <= figures["grid_connectable"] <= 8
    assert figures["grid_connectable_with_domain"] <= figures["grid_connectable"]
    assert figures["build_peak_rss_gb"] > 0
    assert figures["tree_s"] is None or figures["tree_s"] >= 0
