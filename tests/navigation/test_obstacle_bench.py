"""The obstacle bench's scenario rules: which scenarios can be solved, and where a person may walk."""

from __future__ import annotations

import math
import types

import numpy as np
import pytest

from ballbotnav.bench.obstacles import (
    FAIR_MARGIN_M,
    PATH_STEP_M,
    PERSON_RADIUS_M,
    PERSON_SPEED_M_S,
    PERSON_WALK_M,
    REACTION_S,
    _scenario_obstacle,
    braking_distance,
    goal_nodes_free,
    solvable,
    stopping_distance,
)
from ballbotnav.maps.obstacles import Obstacle, clearance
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


def _walk(person: Obstacle) -> np.ndarray:
    """Points of a person's walk, every PATH_STEP_M."""
    length = (person.disappear_s - person.appear_s) * PERSON_SPEED_M_S
    steps = np.arange(round(length / PATH_STEP_M) + 1)[:, None] * PATH_STEP_M
    return np.asarray(person.center) + steps * np.asarray(person.velocity) / PERSON_SPEED_M_S


def _gap_to_route(person: Obstacle, route: types.SimpleNamespace) -> float:
    """Least distance between the person and the robot driving on along ``route``, less both sizes."""
    return float(np.min(clearance([person], route.t, route.state[:, :2]))) - FOOTPRINT_M


@pytest.mark.parametrize("seed", range(6))
def test_a_crossing_person_walks_square_to_the_route_and_never_through_a_wall(seed: int) -> None:
    open_room = OccupancyMap.from_array(np.zeros((120, 240), dtype=bool), RESOLUTION_M)  # 12 m x 6 m
    rng = np.random.default_rng(seed)
    walkable = open_room.inflated(PERSON_RADIUS_M)
    person = _scenario_obstacle("person", _straight_route(3.0), rng, walkable)
    assert person is not None and person.velocity[0] == pytest.approx(0.0, abs=1e-9)
    assert abs(person.velocity[1]) == pytest.approx(PERSON_SPEED_M_S)
    assert person.disappear_s - person.appear_s == pytest.approx(PERSON_WALK_M), "2 m to each side in the open"
    narrow = OccupancyMap.from_array(np.zeros((80, 240), dtype=bool), RESOLUTION_M)  # 4 m high: walls 2 m away
    walkable = narrow.inflated(PERSON_RADIUS_M)
    person = _scenario_obstacle("person", _straight_route(2.0), np.random.default_rng(seed), walkable)
    assert person is not None, "a corridor narrower than the walk still has crossings"
    assert np.all(walkable.is_free(_walk(person))), "they step out from the wall, not through it"
    assert person.disappear_s - person.appear_s < PERSON_WALK_M


def test_people_cross_rooms_smaller_than_their_walk() -> None:
    """A 3.5 m room (the lab's size) is narrower than a 4 m walk: crossings start and end at its walls.

    The robot starts from rest, as the bench's routes do (at a steady 0.5 m/s a person stepping out 1.5 m to
    the side comes too late for it to brake clear, and there is no fair crossing).
    """
    room = OccupancyMap.from_array(np.zeros((70, 70), dtype=bool), RESOLUTION_M)
    t = np.arange(0.0, 5.0, 0.01)
    state = np.zeros((t.size, 8))
    speed = np.minimum(0.5, 0.5 * t)  # from rest to 0.5 m/s in 1 s
    state[:, 0] = 0.5 + np.concatenate([[0.0], np.cumsum(speed[:-1]) * 0.01])
    state[:, 1], state[:, 2] = 1.75, speed
    found = [_scenario_obstacle("person", types.SimpleNamespace(t=t, state=state), np.random.default_rng(seed),
                                room.inflated(PERSON_RADIUS_M)) for seed in range(4)]
    assert all(person is not None for person in found)


@pytest.mark.parametrize("seed", range(4))
def test_a_crossing_person_is_a_threat_that_braking_avoids(seed: int) -> None:
    """Driving on would touch them; going on for the reaction time, then braking, would not."""
    route = _straight_route(3.0)
    room = OccupancyMap.from_array(np.zeros((120, 240), dtype=bool), RESOLUTION_M)
    person = _scenario_obstacle("person", route, np.random.default_rng(seed), room.inflated(PERSON_RADIUS_M))
    assert person is not None
    assert _gap_to_route(person, route) < 0.0, "driving on, the robot would touch them"
    react = int(np.searchsorted(route.t, person.appear_s + REACTION_S))
    braked = route.state.copy()
    braked[react:, 0] = route.state[react, 0] + braking_distance(0.5, route.t[react:] - route.t[react])
    assert _gap_to_route(person, types.SimpleNamespace(t=route.t, state=braked)) >= FAIR_MARGIN_M, "braking: not"


def test_braking_covers_the_stopping_distance_and_no_more() -> None:
    times = np.linspace(0.0, 10.0, 101)
    covered = braking_distance(0.6, times)
    assert covered[0] == 0.0 and np.all(np.diff(covered) >= 0.0)
    assert covered[-1] == pytest.approx(stopping_distance(0.6))


def test_a_drop_lands_beyond_the_stopping_distance() -> None:
    route = _straight_route(3.0)
    room = OccupancyMap.from_array(np.zeros((120, 240), dtype=bool), RESOLUTION_M)
    for seed in range(5):
        drop = _scenario_obstacle("drop", route, np.random.default_rng(seed), room)
        assert drop is not None and math.isinf(drop.disappear_s)
        robot_x = float(np.interp(drop.appear_s, route.t, route.state[:, 0]))
        edge_gap = drop.center[0] - drop.half_size[0] - (robot_x + FOOTPRINT_M)
        assert edge_gap >= stopping_distance(0.5) - 0.01


def test_a_drop_just_beyond_the_goal_footprint_blocks_every_goal_node(lab_library, lab_tree) -> None:
    """The lab_loop drop of the bench (row 4): room for the footprint at the goal, none for its rest funnels."""
    from ballbotnav.planning.blocking import BlockingIndex

    index = BlockingIndex.build(lab_library, FOOTPRINT_M)
    goal = np.asarray(lab_tree.goal_state[:2])
    near = Obstacle.disc((float(goal[0]), float(goal[1]) + FOOTPRINT_M + 0.04 + 0.2), 0.2)
    assert np.hypot(*(np.asarray(near.center) - goal)) - 0.2 > FOOTPRINT_M, "the footprint fits at the goal"
    assert not goal_nodes_free(index, lab_tree, near)
    assert goal_nodes_free(index, lab_tree, Obstacle.disc((float(goal[0]), float(goal[1]) + 1.5), 0.2))
    assert goal_nodes_free(index, lab_tree, Obstacle.disc(near.center, 0.2, disappear_s=3.0)), "a person goes"


def test_a_drop_that_closes_the_map_is_drawn_again(lab_planner, lab_tree, lab_map, monkeypatch) -> None:
    """A drop that cuts the goal off on the map is no scenario: counted in ``drawn`` and replaced by the next draw."""
    from ballbotnav.bench import obstacles as bench
    from ballbotnav.model.params import BallbotParams

    goal = (2.0, 2.0)
    covering = Obstacle.disc(goal, 0.3, appear_s=0.5)
    elsewhere = Obstacle.disc((0.4, 3.4), 0.15, appear_s=1e3)  # appears after the run: the map stays open
    draws = iter([covering, elsewhere])
    monkeypatch.setattr(bench, "_scenario_obstacle", lambda *args: next(draws))
    params = BallbotParams()
    inflated = lab_map.inflated(params.footprint_radius_m)
    assert not solvable(inflated, covering, np.array([0.5, 0.5]), goal, params.footprint_radius_m)
    part = bench._scenarios(lab_planner, lab_tree, lab_map, inflated, params, 1, np.random.default_rng(0), goal)
    assert part["drawn"]["map_closed"] == 1
    assert [row["obstacle"]["center"] for row in part["rows"]] == [list(elsewhere.center)]
    assert part["rows"][0]["outcome"] == "reached_goal"
