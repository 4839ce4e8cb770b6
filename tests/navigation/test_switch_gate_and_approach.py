"""Discrete switches only from the verified switch region; approach moves from everywhere else.

The supervisor is checked against its promise on scripted states and on real
runs of the simulated robot: every discrete entry into a policy (start,
resume, switch) happened with the measured state in that policy's switch
region, and every graceful handover with the lean inside the handover family's
box around the tracking law's lean — the states verification samples.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from ballbotnav.drivers.settings import PlantConfig, ScriptedForce, SimDriverConfig
from ballbotnav.drivers.sim import SimDriver
from ballbotnav.library.instances import Library
from ballbotnav.maps.occupancy import OccupancyMap
from ballbotnav.maps.segments import segment_samples
from ballbotnav.model.params import BallbotParams
from ballbotnav.planning.approach import Approach, ApproachConfig, ApproachMove
from ballbotnav.planning.planner import Planner, PlanTree
from ballbotnav.policies.settings import VerificationConfig
from ballbotnav.runtime.driver import DriverMode
from ballbotnav.runtime.execution import RunResult, execute
from ballbotnav.runtime.supervisor import Status, Supervisor

VERIFIED = VerificationConfig()
"""The default verification: the switch region and the handover box the runs are held to."""

REGION = VERIFIED.switch_region
assert REGION is not None

HANDOVER_BOX = np.array([
    math.radians(VERIFIED.lean_offset_deg), math.radians(VERIFIED.lean_offset_deg),
    math.radians(VERIFIED.lean_rate_offset_deg_s), math.radians(VERIFIED.lean_rate_offset_deg_s),
])
LEAN_LIMIT_RAD = math.radians(BallbotParams().primitive_lean_limit_deg)
LEVEL_TOL = 1e-9
NOWHERE = (1.75, 0.5)
"""A free rest position between grid points: in no start domain of the lab library."""
OFF_LATTICE = ((1.75, 0.5), (0.8, 2.9), (1.37, 0.61), (0.3, 1.8))
DRAG = ScriptedForce(kind="drag", start_s=3.0, duration_s=1.5, force_xy=(0.0, 40.0), ramp_s=0.2)


@pytest.fixture(scope="module")
def gated(lab_library: Library) -> Library:
    """The lab library with the default verified switch region."""
    return dataclasses.replace(lab_library, policies=dataclasses.replace(lab_library.policies, switch_region=REGION))


@pytest.fixture(scope="module")
def approach(gated: Library, lab_map: OccupancyMap) -> Approach:
    return Approach(gated, lab_map.inflated(BallbotParams().footprint_radius_m))


def _sim(start: tuple[float, float], forces: tuple[ScriptedForce, ...] = ()) -> SimDriver:
    config = SimDriverConfig(plant=PlantConfig(forces=forces))
    return SimDriver(config=config, initial_state=np.array([*start, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]))


def _run(library: Library, tree: PlanTree, planner: Planner, approach: Approach | None, start, forces=()) -> RunResult:  # noqa: ANN001
    supervisor = Supervisor(library, tree, lookup=planner.lookup, approach=approach)
    with _sim(start, forces) as driver:
        return execute(driver, supervisor)


def _tick(result: RunResult, time_s: float) -> int:
    return int(np.searchsorted(result.t, time_s - LEVEL_TOL))


def _assert_entries_were_verified(result: RunResult, library: Library) -> dict[str, float]:
    """Every discrete entry in the switch region, every handover in the handover box; the worst of each."""
    worst = {"switch_level": 0.0, "switch_shape": 0.0, "handover_shape": 0.0}
    for event in result.events.rows():
        if event.node < 0:
            continue
        tick = _tick(result, event.time_s)
        state = result.state[tick]
        policy = library.instance(event.node)
        if event.kind in ("start", "resume", "switch"):
            level = float(policy.levels(0.0, state[:4])[0])
            deviation = np.abs(state[4:] - policy.shape[0]) / REGION.box
            assert level <= REGION.ratio**2 + LEVEL_TOL, (event, level)
            assert np.all(deviation <= 1.0), (event, deviation)
            worst["switch_level"] = max(worst["switch_level"], math.sqrt(level) / REGION.ratio)
            worst["switch_shape"] = max(worst["switch_shape"], float(deviation.max()))
        elif event.kind == "handover":
            tracking = np.concatenate([policy.lean_reference(0.0, state[:4]), policy.shape[0, 2:]])
            deviation = np.abs(state[4:] - tracking) / HANDOVER_BOX
            assert np.all(deviation <= 1.0), (event, np.degrees(state[4:] - tracking))
            worst["handover_shape"] = max(worst["handover_shape"], float(deviation.max()))
    return worst


def test_no_discrete_switch_outside_the_region(gated: Library, lab_tree: PlanTree, lab_planner: Planner) -> None:
    sup = Supervisor(gated, lab_tree, lookup=lab_planner.lookup)
    node = lab_tree.goal_node
    centre = gated.instance(node).center[0]
    edge = centre + np.array([0.6 * gated.policies.domain_scale_m, 0.0, 0.0, 0.0])
    assert gated.start_domain(node).level(edge) <= 1.0  # in the start domain ...
    out = sup.step(0.0, np.concatenate([edge, np.zeros(4)]))  # ... but not in its switch region
    assert out.status is Status.BALANCING and "switch region" in out.events[0].reason
    leaning = np.concatenate([centre, [math.radians(1.0), 0.0, 0.0, 0.0]])
    assert sup.step(0.01, leaning).status is Status.BALANCING  # the centre, but leaning 1°
    out = sup.step(0.02, np.concatenate([centre, np.zeros(4)]))
    assert out.events[0].kind == "resume" and out.node == node and out.mode is DriverMode.NAVIGATE
    assert out.status is Status.AT_GOAL  # the goal node, entered at rest in its goal domain: arrived at once


def test_without_a_region_the_start_domain_is_enough(lab_library: Library, lab_tree: PlanTree,
                                                    lab_planner: Planner) -> None:
    assert lab_library.policies.switch_region is None
    sup = Supervisor(lab_library, lab_tree, lookup=lab_planner.lookup)
    centre = lab_library.instance(lab_tree.goal_node).center[0]
    edge = centre + np.array([0.6 * lab_library.policies.domain_scale_m, 0.0, 0.0, 0.0])
    out = sup.step(0.0, np.concatenate([edge, np.zeros(4)]))
    assert out.events[0].kind == "start" and out.node == lab_tree.goal_node and out.mode is DriverMode.NAVIGATE


def test_approach_target_is_the_nearest_free_reachable_rest_node(approach: Approach, lab_tree: PlanTree,
                                                                 lab_map: OccupancyMap) -> None:
    """Against brute force: every reaching rest node by distance, the first with a free segment."""
    rng = np.random.default_rng(5)
    inflated = approach.occupancy
    library = approach.library
    rest = [k for k in range(len(library)) if library.policies.policies[int(library.policy[k])].name == "rest"]
    reaching = np.array([k for k in rest if np.isfinite(lab_tree.cost_to_go[k])])
    checked = 0
    while checked < 40:
        point = rng.uniform([0.0, 0.0], [lab_map.width_m, lab_map.height_m]) + np.asarray(lab_map.origin_xy)
        if not inflated.is_free(point):
            continue
        checked += 1
        move = approach.move(lab_tree, 0.0, np.array([*point, 0.0, 0.0]))
        centres = np.asarray(library.origin)[reaching]
        order = np.argsort(np.hypot(*(centres - point).T), kind="stable")
        expected = next(
            (int(reaching[i]) for i in order[: approach.config.candidates]
             if np.hypot(*(centres[i] - point)) <= approach.config.max_distance_m
             and approach.segment_free(point, centres[i])),
            None,
        )
        assert move is not None  # the lab's free space is connected: a straight move or a route
        if expected is not None:
            assert move.node == expected and len(move.waypoints) == 2
        else:  # no straight line: a route whose every leg is free, ending at a reaching rest node
            assert move.node in set(reaching.tolist()) and len(move.waypoints) > 2
            np.testing.assert_allclose(move.target, np.asarray(library.origin)[move.node], atol=1e-12)
        for a, b in zip(move.waypoints[:-1], move.waypoints[1:]):
            assert approach.segment_free(a, b)
        times = move.start_s + np.linspace(0.0, move.duration_s, 400)
        path = np.array([move.reference(t)[:2] for t in times])
        assert np.all(inflated.is_free(path))
        np.testing.assert_allclose(move.reference(move.start_s + move.duration_s), [*move.target, 0, 0], atol=1e-12)


def test_batched_segment_checks_sample_exactly_where_single_ones_do(approach: Approach) -> None:
    rng = np.random.default_rng(11)
    occupancy = approach.occupancy
    for _ in range(20):
        start = np.round(rng.uniform(0.0, 3.5, 2), int(rng.integers(1, 4)))
        ends = np.round(rng.uniform(0.0, 3.5, (12, 2)), 2)
        ends[0, 0], ends[1, 1], ends[2] = start[0], start[1], start  # along an axis, and no length at all
        points, first = segment_samples(start, ends, 0.5 * occupancy.resolution_m)
        bounds = np.append(first, len(points))
        for k, end in enumerate(ends):
            steps = max(2, math.ceil(float(np.hypot(*(end - start))) / (0.5 * occupancy.resolution_m)) + 1)
            np.testing.assert_array_equal(points[bounds[k]:bounds[k + 1]], np.linspace(start, end, steps))
        assert approach.segments_free(start, ends).tolist() == [approach.segment_free(start, end) for end in ends]


def test_approach_positions_are_the_references_of_many_times() -> None:
    move = ApproachMove(node=0, waypoints=np.array([[0.0, 0.0], [1.0, 0.5], [1.2, 2.0]]), start_s=2.0,
                        leg_s=np.array([1.3, 2.1]), gain=np.zeros((2, 4)))
    times = np.linspace(0.0, 7.0, 141)
    np.testing.assert_array_equal(move.positions(times), [move.reference(t)[:2] for t in times])


def test_approach_speed_is_bounded() -> None:
    config = ApproachConfig(speed_m_s=0.1)
    assert config.speed_m_s <= 0.5
    from ballbotnav.planning.approach import MIN_JERK_PEAK_SPEED, ApproachMove

    move = ApproachMove(node=0, waypoints=np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 0.5]]), start_s=0.0,
                        leg_s=np.array([10.0, 5.0]), gain=np.zeros((2, 4)))
    speeds = np.array([np.hypot(*move.reference(t)[2:]) for t in np.linspace(0, 15, 3001)])
    assert max(speeds) == pytest.approx(MIN_JERK_PEAK_SPEED * 0.1, rel=1e-3)
    np.testing.assert_allclose(move.reference(10.0), [1.0, 0.0, 0.0, 0.0], atol=1e-12)  # at rest at the corner


@pytest.mark.slow
@pytest.mark.parametrize("start", OFF_LATTICE)
def test_off_lattice_starts_approach_and_reach_the_goal(
    gated: Library, lab_tree: PlanTree, lab_planner: Planner, approach: Approach, start: tuple[float, float]
) -> None:
    assert lab_planner.start_nodes(start).size == 0 or not Supervisor(
        gated, lab_tree, lookup=lab_planner.lookup
    ).step(0.0, np.array([*start, 0, 0, 0, 0, 0, 0])).status is Status.RUNNING
    without = _run(gated, lab_tree, lab_planner, None, start)
    assert without.outcome == "balancing"  # what the robot did before approach moves
    result = _run(gated, lab_tree, lab_planner, approach, start)
    assert result.outcome == "reached_goal", result.message
    assert result.events.count("approach") >= 1
    assert np.max(np.hypot(result.state[:, 4], result.state[:, 5])) <= LEAN_LIMIT_RAD
    _assert_entries_were_verified(result, gated)


@pytest.mark.slow
def test_drag_recovers_through_verified_entries(gated: Library, lab_tree: PlanTree, lab_planner: Planner,
                                                approach: Approach) -> None:
    result = _run(gated, lab_tree, lab_planner, approach, (0.5, 0.5), forces=(DRAG,))
    assert result.outcome == "reached_goal", result.message
    assert result.events.count("domain_exit") >= 1
    worst = _assert_entries_were_verified(result, gated)
    assert worst["switch_level"] <= 1.0 and worst["handover_shape"] <= 1.0


def test_approach_moves_go_around_standing_obstacles_and_back_to_the_map_alone(
    approach: Approach, lab_tree: PlanTree
) -> None:
    from ballbotnav.maps.obstacles import Obstacle, clearance

    here = np.array([2.75, 2.25, 0.0, 0.0])  # between four rest nodes
    plain = approach.move(lab_tree, 0.0, here)
    assert plain is not None and len(plain.waypoints) == 2
    middle = 0.5 * (plain.start + plain.target)
    standing = Obstacle.disc((float(middle[0]), float(middle[1])), 0.05)
    margin = 0.1
    times = plain.start_s + np.linspace(0.0, plain.duration_s, 400)
    assert np.min(clearance([standing], times, plain.positions(times))) < margin, "the plain move runs through it"
    try:
        approach.avoid([standing], margin)
        around = approach.move(lab_tree, 0.0, here)
        assert around is not None
        times = around.start_s + np.linspace(0.0, around.duration_s, 400)
        gap = clearance([standing], times, around.positions(times))
        assert np.min(gap) >= margin - approach.occupancy.resolution_m, "the move keeps its distance"
        walker = Obstacle.disc((float(middle[0]), float(middle[1])), 0.05, velocity=(1.0, 0.0))
        approach.avoid([walker], margin)  # a moving obstacle stands nowhere: the map alone
        np.testing.assert_array_equal(approach.move(lab_tree, 0.0, here).waypoints, plain.waypoints)
    finally:
        approach.avoid([], margin)
    np.testing.assert_array_equal(approach.move(lab_tree, 0.0, here).waypoints, plain.waypoints)


def test_a_new_supervisor_plans_approach_moves_on_the_map_alone(
    approach: Approach, gated: Library, lab_tree: PlanTree, lab_planner: Planner
) -> None:
    """A shared Approach left avoiding the last run's obstacles does not leak them into the next run."""
    from ballbotnav.maps.obstacles import Obstacle

    plain = approach.occupancy
    approach.avoid([Obstacle.disc((2.5, 2.0), 0.1)], 0.1)
    assert approach.occupancy is not plain
    Supervisor(gated, lab_tree, lookup=lab_planner.lookup, approach=approach)
    assert approach.occupancy is plain
