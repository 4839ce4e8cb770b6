"""XY shadow polygons against the exact projection, and the map image against the grid."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from ballbotnav.maps.occupancy import OccupancyMap
from ballbotnav.plotting.axes import new_figure
from ballbotnav.plotting.mapview import (
    MARGIN_RGBA,
    OBSTACLE_RGBA,
    UNKNOWN_RGBA,
    draw_map,
    map_rgba,
)
from ballbotnav.plotting.shadows import (
    OUTLINE_POINTS,
    ellipsoid_shadow,
    policy_shadows,
    xy_shadows,
)
from ballbotnav.policies.ellipsoid import Ellipsoid

LEVEL_TOL = 1e-9
"""Shadow vertices must lie on the projected ellipse to this level."""

BOX_RTOL = 2e-3
"""A 72-gon reaches the shadow's bounding box to within 1 - cos(5°) of the half-width."""


def _random_ellipsoid(seed: int) -> Ellipsoid:
    rng = np.random.default_rng(seed)
    a = rng.standard_normal((4, 4))
    shape = a @ a.T + 0.2 * np.eye(4)
    return Ellipsoid(rng.standard_normal(4), shape)


@given(st.integers(0, 10_000))
def test_shadow_vertices_lie_on_the_exact_projection(seed: int) -> None:
    ellipsoid = _random_ellipsoid(seed)
    exact = ellipsoid.project([0, 1])
    outline = ellipsoid_shadow(ellipsoid)
    assert outline.shape == (OUTLINE_POINTS, 2)
    np.testing.assert_allclose(exact.level(outline), 1.0, atol=LEVEL_TOL)
    lower, upper = ellipsoid.bounding_box()
    half = (upper - lower)[:2] / 2.0
    assert np.all(outline.min(axis=0) >= lower[:2] - LEVEL_TOL)
    assert np.all(outline.max(axis=0) <= upper[:2] + LEVEL_TOL)
    np.testing.assert_allclose(outline.max(axis=0), upper[:2], atol=BOX_RTOL * half.max())


def test_batched_shadows_equal_one_by_one() -> None:
    ellipsoids = [_random_ellipsoid(seed) for seed in range(7)]
    batch = xy_shadows(np.stack([e.center for e in ellipsoids]), np.stack([e.shape for e in ellipsoids]))
    for outline, ellipsoid in zip(batch, ellipsoids):
        np.testing.assert_allclose(outline, ellipsoid_shadow(ellipsoid))
    assert xy_shadows(np.zeros((0, 4)), np.zeros((0, 4, 4))).shape == (0, OUTLINE_POINTS, 2)
    with pytest.raises(ValueError, match="shapes"):
        xy_shadows(np.zeros((2, 4)), np.zeros((2, 3, 3)))


def test_policy_shadows_follow_the_domain(policies) -> None:
    policy = policies["turn_left_slow"]
    start, goal = policy_shadows(policy, [0.0, policy.duration_s])
    np.testing.assert_allclose(policy.start_domain.project([0, 1]).level(start), 1.0, atol=LEVEL_TOL)
    np.testing.assert_allclose(policy.goal_domain.project([0, 1]).level(goal), 1.0, atol=LEVEL_TOL)
    outer = policy_shadows(policy, [0.0], outer=True)[0]
    assert policy.start_domain.project([0, 1]).level(outer).min() > 1.0, "D'(0) must enclose D(0)"


def _toy_map() -> OccupancyMap:
    grid = np.zeros((40, 60), dtype=bool)
    grid[10:20, 25:35] = True
    unknown = np.zeros_like(grid)
    unknown[:, :3] = True
    return OccupancyMap.from_array(grid, 0.05, (-1.0, 0.5), unknown=unknown)


def test_map_image_colours_obstacles_unknown_and_margin() -> None:
    occupancy = _toy_map()
    image = map_rgba(occupancy, footprint_radius_m=0.2)
    assert image.shape == occupancy.shape + (4,)
    inflated = occupancy.inflated(0.2).occupied
    known_obstacle = occupancy.occupied & ~occupancy.unknown
    np.testing.assert_array_equal(image[known_obstacle], np.tile(OBSTACLE_RGBA, (known_obstacle.sum(), 1)))
    np.testing.assert_array_equal(image[occupancy.unknown], np.tile(UNKNOWN_RGBA, (occupancy.unknown.sum(), 1)))
    margin = inflated & ~occupancy.occupied
    assert margin.sum() > 0
    np.testing.assert_array_equal(image[margin], np.tile(MARGIN_RGBA, (margin.sum(), 1)))
    assert np.all(image[~inflated, 3] == 0.0), "free cells are transparent"
    assert not np.any(map_rgba(occupancy, footprint_radius_m=0.0)[:, :, :3] == MARGIN_RGBA[:3])


def test_map_margin_counts_inflation_already_applied() -> None:
    occupancy = _toy_map()
    once = map_rgba(occupancy.inflated(0.1), footprint_radius_m=0.25)
    np.testing.assert_array_equal(once[:, :, 3] > 0.0, occupancy.inflated(0.1).inflated(0.15).occupied)
    bigger = map_rgba(occupancy.inflated(0.3), footprint_radius_m=0.25)
    np.testing.assert_array_equal(bigger[:, :, 3] > 0.0, occupancy.inflated(0.3).occupied)


def test_draw_map_places_the_image_at_the_world_extent() -> None:
    occupancy = _toy_map()
    figure = new_figure()
    ax = figure.add_subplot()
    handles: list = []
    image = draw_map(ax, occupancy, 0.2, legend_handles=handles)
    assert list(ax.images) == [image]
    assert image.origin == "lower"
    np.testing.assert_allclose(image.get_extent(), occupancy.extent)
    assert ax.get_xlim() == pytest.approx(occupancy.extent[:2])
    assert ax.get_ylim() == pytest.approx(occupancy.extent[2:])
    assert [h.get_label() for h in handles] == ["obstacle", "unknown (not mapped)", "margin: robot radius 0.2 m"]
