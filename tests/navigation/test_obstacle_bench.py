"""The obstacle bench's scenario rules: which scenarios can be solved, and where a person may walk."""

from __future__ import annotations

import math
import types

import numpy as np
import pytest

from ballbotnav.bench.obstacles import PERSON_RADIUS_M, PERSON_WALK_M, _scenario_obstacle, solvable, stopping_distance
from ballbotnav.maps.obstacles import Obstacle
from ballbotnav.maps.occupancy import OccupancyMap

FOOTPRINT_M = 0.25
RESOLUTION_M = 0.05


def _corridor(width_m: float) -> OccupancyMap:
    """A 6 m x 3 m room with a wall across x = 3 m, open in a gap of ``width_m`` at y = 1.5 m."""
    grid = np.zeros((60, 120), dtype=bool)
    grid[[0, -1], :] = True
    grid[:, [0, -1]] = True
    gap = round(width_m / RESOLUTION_M / 2)
    grid[:, 59:61] = True
    grid[30 - gap:30 + gap, 59:61] = False
    return OccupancyMap.from_array(grid, RESOLUTION_M)


def test_a_disc_that_closes_the_only_gap_is_unsolvable() -> None:
    room = _corridor(1.2).inflated(FOOTPRINT_M)
    robot, goal = np.array([1.0, 1.5]), (5.0, 1.5)
    in_gap = Obstacle.disc((3.0, 1.5), 0.2)
    beside = Obstacle.disc((1.5, 0.6), 0.2)
    assert not solvable(room, in_gap, robot, goal, FOOTPRINT_M)
    assert solvable(room, beside, robot, goal, FOOTPRINT_M)
    assert not solvable(room, Obstacle.disc((5.0, 1.6), 0.2), robot, goal, FOOTPRINT_M), "the goal covered"
    passing = Obstacle.disc((3.0, 1.5), 0.2, appear_s=1.0, disappear_s=3.0)
    assert solvable(room, passing, robot, goal, FOOTPRINT_M), "a person walks on"


def test_a_wide_gap_stays_open_past_a_small_disc() -> None:
    room = _corridor(2.4).inflated(FOOTPRINT_M)
    assert solvable(room, Obstacle.disc((3.0, 1.5), 0.15), np.array([1.0, 1.5]), (5.0, 1.5), FOOTPRINT_M)


def test_stopping_distance_grows_with_speed() -> None:
    assert stopping_distance(0.0) == stopping_distance(0.1) > 0.0
    assert stopping_distance(1.0) > stopping_distance(0.5) > stopping_distance(0.2)


def _straight_route(y: float) -> types.SimpleNamespace:
    t = np.arange(0.0, 10.0, 0.01)
    x = 0.5 + 0.5 * t
    state = np.zeros((t.size, 8))
    state[:, 0], state[:, 1], state[:, 2] = x, y, 0.5
    return types.SimpleNamespace(t=t, state=state)


@pytest.mark.parametrize("seed", range(6))
def test_a_crossing_person_walks_square_to_the_route_and_never_through_a_wall(seed: int) -> None:
    open_room = OccupancyMap.from_array(np.zeros((120, 240), dtype=bool), RESOLUTION_M)  # 12 m x 6 m
    rng = np.random.default_rng(seed)
    person = _scenario_obstacle("person", _straight_route(3.0), rng, open_room.inflated(PERSON_RADIUS_M))
    assert person is not None and person.velocity[0] == pytest.approx(0.0, abs=1e-9)
    assert abs(person.velocity[1]) == pytest.approx(1.0)
    assert person.disappear_s - person.appear_s == pytest.approx(PERSON_WALK_M)
    narrow = OccupancyMap.from_array(np.zeros((40, 240), dtype=bool), RESOLUTION_M)  # 2 m high: walls 1 m away
    walkable = narrow.inflated(PERSON_RADIUS_M)
    assert _scenario_obstacle("person", _straight_route(1.0), np.random.default_rng(seed), walkable) is None


def test_a_drop_lands_beyond_the_stopping_distance() -> None:
    route = _straight_route(3.0)
    room = OccupancyMap.from_array(np.zeros((120, 240), dtype=bool), RESOLUTION_M)
    for seed in range(5):
        drop = _scenario_obstacle("drop", route, np.random.default_rng(seed), room)
        assert drop is not None and math.isinf(drop.disappear_s)
        robot_x = float(np.interp(drop.appear_s, route.t, route.state[:, 0]))
        edge_gap = drop.center[0] - drop.half_size[0] - (robot_x + FOOTPRINT_M)
        assert edge_gap >= stopping_distance(0.5) - 0.01
