"""The mechanism of ``bench --suite arrival``: the room, route lengths, one measured run, the verdicts.

No timing is asserted: the figures themselves are the benchmark's business.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from ballbotnav.bench import arrival
from ballbotnav.bench.library import default_ladder
from ballbotnav.library.instances import Library
from ballbotnav.library.settings import InstantiateConfig
from ballbotnav.maps.occupancy import OccupancyMap
from ballbotnav.model.params import BallbotParams
from ballbotnav.planning.planner import Planner, PlanTree
from ballbotnav.policies.policy import PolicySet
from ballbotnav.primitives.minimum_time import MinimumTimeSolver, bang_bang_time

LENGTH_ATOL_M = 1e-9
"""Tolerance on route lengths that are exact (straight lines)."""

FEW_INTERVALS = 40
"""A coarse minimum-time grid: enough for the mechanism, cheap to build."""

FOOTPRINT_M = 0.25
"""Footprint radius of the route tests (m)."""

ROUTE_SLACK = 1.05
"""A string-pulled grid route round a sharp corner is at most this much longer than the taut path."""


def test_empty_room_is_free_inside_its_wall() -> None:
    room = arrival.empty_room()
    assert room.free_area_m2 == pytest.approx(arrival.ROOM_SIZE_M**2)
    assert bool(room.is_free((0.01, 0.01))) and bool(room.is_free((5.99, 5.99)))
    assert not bool(room.is_free((-0.01, 3.0))) and not bool(room.is_free((3.0, 6.01)))
    with pytest.raises(ValueError, match="whole number of cells"):
        arrival.empty_room(6.01, 0.05)


def test_route_length_is_the_straight_line_in_the_empty_room() -> None:
    room = arrival.empty_room()
    for goal in arrival.ROOM_MOVES.values():
        straight = math.dist(arrival.ROOM_START, goal)
        assert arrival.route_length_m(room, arrival.ROOM_START, goal, FOOTPRINT_M) == pytest.approx(
            straight, abs=LENGTH_ATOL_M
        )


def test_route_length_goes_round_a_wall_and_knows_no_way() -> None:
    resolution = 0.05
    grid = np.zeros((80, 80), dtype=bool)  # 4 m x 4 m
    grid[:60, 39:41] = True  # a wall at x = 2 m from y = 0 to 3 m: the way is above it
    wall = OccupancyMap.from_array(grid, resolution)
    start, goal = (1.0, 1.0), (3.0, 1.0)
    length = arrival.route_length_m(wall, start, goal, FOOTPRINT_M)
    # round the wall's end: the route crosses x = 2 m about a footprint radius above it (the inflation errs
    # short by up to two cell diagonals; the path through cell centres round a thin wall errs long by a few %)
    low, high = (2.0, 3.0 + FOOTPRINT_M - 2 * math.sqrt(2.0) * resolution), (2.0, 3.0 + FOOTPRINT_M + resolution)
    assert 2 * math.dist(start, low) <= length <= ROUTE_SLACK * 2 * math.dist(start, high)
    grid[:, 39:41] = True  # now the wall closes the room
    assert arrival.route_length_m(OccupancyMap.from_array(grid, resolution), start, goal, FOOTPRINT_M) == math.inf
    with pytest.raises(ValueError, match="not free"):
        arrival.route_length_m(wall, (2.0, 1.0), goal, FOOTPRINT_M)


def test_one_lab_run_is_measured_against_the_limit(
    lab_library: Library, lab_planner: Planner, lab_tree: PlanTree, lab_map: OccupancyMap
) -> None:
    params = BallbotParams()
    limits = arrival._Limits(params, MinimumTimeSolver(params, intervals=FEW_INTERVALS))
    row = arrival.measure_run(lab_library, lab_planner, lab_tree, lab_map, (3.0, 3.0), limits, "probe")
    assert row["outcome"] == "reached_goal" and row["goal"] == [2.0, 2.0]
    assert row["route_m"] >= row["straight_m"] - LENGTH_ATOL_M
    assert row["ratio"] == pytest.approx(row["arrival_s"] / row["minimum_s"])
    acceleration = limits.solver.effective_acceleration_bound(
        params.primitive_lean_limit_rad, math.radians(20.0)
    )
    assert row["minimum_s"] > bang_bang_time(row["route_m"], acceleration)
    assert row["arrival_s"] > row["minimum_s"]  # nothing beats the limit
    assert 0.0 < row["peak_lean_deg"] <= arrival.LEAN_LIMIT_DEG
    assert row["max_handover_step_deg"] <= arrival.HANDOVER_STEP_LIMIT_DEG
    assert limits.minimum_s(row["route_m"]) == row["minimum_s"] and len(limits.cache) == 1  # solved once


def test_the_lab_is_tiled_as_the_default_pipeline_tiles_it(lab_policies: PolicySet) -> None:
    library, lab = arrival.lab_library(lab_policies)
    assert lab.shape == (90, 90)
    assert library.scales is not None
    assert library.scales.scales_m == default_ladder(lab_policies).scales_m
    assert len(library.history) == InstantiateConfig().max_iterations + 2  # then the margin grids d/8, d/16
    assert library.scale_m.min() < lab_policies.domain_scale_m < library.scale_m.max()


def test_random_pairs_are_rest_points_that_reach_each_other(lab_library: Library, lab_planner: Planner) -> None:
    pairs = arrival.random_pairs(lab_library, lab_planner, 3, seed=1)
    assert len(pairs) == 3
    for start, goal in pairs:
        assert np.linalg.norm(goal - start) >= arrival.MIN_PAIR_DISTANCE_M
        tree = lab_planner.tree(goal)
        assert tree.best(lab_planner.start_nodes(start)) >= 0
    assert [p[0].tolist() for p in pairs] == [p[0].tolist() for p in arrival.random_pairs(
        lab_library, lab_planner, 3, seed=1)]


def _row(ratio: float, lean: float = 3.0, step: float = 0.01, outcome: str = "reached_goal") -> dict:
    return {"ratio": ratio, "peak_lean_deg": lean, "max_handover_step_deg": step, "outcome": outcome}


def test_summary_verdicts() -> None:
    good = arrival.summarise([_row(1.1), _row(1.2), _row(1.3)], [_row(1.4)])
    assert good["room_median_ratio"] == pytest.approx(1.2) and good["room_worst_ratio"] == pytest.approx(1.3)
    assert (good["room_median"], good["room_worst"], good["lab"], good["all_reached"]) == ("pass",) * 4
    assert (good["peak_lean"], good["handover_step"]) == ("pass", "pass")
    bad = arrival.summarise([_row(1.3), _row(1.5, lean=5.5)], [_row(math.nan, step=0.06, outcome="timeout")])
    assert (bad["room_median"], bad["room_worst"], bad["lab"], bad["all_reached"]) == ("fail",) * 4
    assert (bad["peak_lean"], bad["handover_step"]) == ("fail", "fail")
    assert bad["reached"] == "2 of 3" and math.isnan(bad["lab_worst_ratio"])
