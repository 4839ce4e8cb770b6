"""Runs with dynamic obstacles: the supervisor leaves blocked policies, never touches an obstacle, and resumes."""

from __future__ import annotations

import numpy as np
import pytest

from ballbotnav.drivers.sim import SimDriver
from ballbotnav.library.instances import Library
from ballbotnav.maps.obstacles import Obstacle, clearance
from ballbotnav.maps.occupancy import OccupancyMap
from ballbotnav.model.params import BallbotParams
from ballbotnav.planning.approach import Approach
from ballbotnav.planning.planner import Planner, PlanTree
from ballbotnav.runtime.execution import RunResult, execute
from ballbotnav.runtime.obstacle_watch import ObstacleWatch
from ballbotnav.runtime.supervisor import Status, Supervisor

START = (0.5, 0.5)
FOOTPRINT_M = BallbotParams().footprint_radius_m


def _run(library: Library, planner: Planner, tree: PlanTree, lab_map: OccupancyMap,
         obstacles: list[Obstacle]) -> tuple[RunResult, ObstacleWatch]:
    approach = Approach(library, lab_map.inflated(FOOTPRINT_M))
    supervisor = Supervisor(library, tree, lookup=planner.lookup, approach=approach)
    watch = ObstacleWatch(planner, FOOTPRINT_M)
    state = np.array([*START, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    with SimDriver(initial_state=state, obstacles=obstacles) as driver:
        return execute(driver, supervisor, obstacles=watch), watch


def _kinds(result: RunResult) -> list[str]:
    return [str(k) for k in result.events.kind]


@pytest.fixture(scope="module")
def undisturbed(lab_library, lab_planner, lab_tree, lab_map) -> RunResult:
    result, watch = _run(lab_library, lab_planner, lab_tree, lab_map, [])
    assert result.outcome == "reached_goal" and not watch.repair_ms
    return result


def test_an_obstacle_dropped_on_the_route_is_never_touched(
    lab_library, lab_planner, lab_tree, lab_map, undisturbed: RunResult
) -> None:
    """Dropped in front of the robot mid-route: the active policy is left, the route repaired, no contact."""
    ahead = undisturbed.state[np.searchsorted(undisturbed.t, undisturbed.t[-1] / 2), :2]
    obstacle = Obstacle.disc((float(ahead[0]), float(ahead[1])), 0.15, appear_s=1.0)
    result, watch = _run(lab_library, lab_planner, lab_tree, lab_map, [obstacle])
    kinds = _kinds(result)
    assert "obstacle" in kinds and "repair" in kinds and "blocked" in kinds
    assert watch.repair_ms
    assert np.min(clearance([obstacle], result.t, result.state[:, :2])) >= FOOTPRINT_M
    assert result.outcome in ("reached_goal", "balancing")
    if result.outcome == "reached_goal":  # by another route: the final position is the goal
        np.testing.assert_allclose(result.state[-1, :2], (2.0, 2.0), atol=0.15)


def test_a_junction_graph_is_repaired_around_a_dropped_obstacle(
    lab_library, lab_map, undisturbed: RunResult
) -> None:
    """The same drop on the lab library's junction-form graph: repaired through its states, never touched."""
    from ballbotnav.graph.junction import build_junction_graph

    planner = Planner(lab_library, build_junction_graph(lab_library), occupancy=lab_map)
    ahead = undisturbed.state[np.searchsorted(undisturbed.t, undisturbed.t[-1] / 2), :2]
    obstacle = Obstacle.disc((float(ahead[0]), float(ahead[1])), 0.15, appear_s=1.0)
    result, watch = _run(lab_library, planner, planner.tree((2.0, 2.0)), lab_map, [obstacle])
    assert "repair" in _kinds(result) and watch.repair_ms
    assert np.min(clearance([obstacle], result.t, result.state[:, :2])) >= FOOTPRINT_M
    assert result.outcome in ("reached_goal", "balancing")


def test_a_passing_obstacle_frees_the_tree_again(lab_library, lab_planner, lab_tree, lab_map) -> None:
    """An obstacle that is gone before the robot gets there: blocked, then the planned tree again."""
    obstacle = Obstacle.disc((1.0, 1.5), 0.2, appear_s=0.0, disappear_s=0.5)
    result, _ = _run(lab_library, lab_planner, lab_tree, lab_map, [obstacle])
    reasons = [str(r) for k, r in zip(result.events.kind, result.events.reason) if k == "repair"]
    assert reasons and reasons[-1] == "no node blocked: the planned tree again"
    assert result.outcome == "reached_goal"


def test_follow_repaired_leaves_a_blocked_policy_at_once(lab_library, lab_planner, lab_tree) -> None:
    from ballbotnav.planning.repair import TreeRepairer

    supervisor = Supervisor(lab_library, lab_tree, lookup=lab_planner.lookup)
    start = np.array([*START, 0.0, 0.0])
    out = supervisor.step(0.0, start)
    assert out.status is Status.RUNNING
    node = out.node
    blocked = np.zeros(lab_tree.nodes, dtype=bool)
    blocked[node] = True
    repaired = TreeRepairer.build(lab_planner, lab_tree).repair(blocked).tree
    out = supervisor.follow_repaired(repaired, 0.01, start, "test obstacle")
    kinds = [e.kind for e in out.events]
    assert kinds[0] == "blocked" and out.node != node
    assert out.node == -1 or np.isfinite(repaired.cost_to_go[out.node])
    # every goal blocked: nothing may start, and nothing does
    none = supervisor.follow_repaired(None, 0.02, start, "everything blocked")
    assert none.node == -1 and none.status is Status.BALANCING
    back = supervisor.follow_repaired(lab_tree, 0.03, start, "obstacle gone")
    assert back.status is Status.RUNNING


def test_a_person_walking_at_the_balancing_robot_is_stepped_around(lab_library, lab_planner, lab_tree, lab_map) -> None:
    """A disc heading straight for the robot at 1 m/s: the robot steps aside instead of waiting to be hit."""
    person = Obstacle.disc((3.0, 0.5), 0.25, appear_s=0.5, velocity=(-1.0, 0.0), disappear_s=5.0)
    result, _ = _run(lab_library, lab_planner, lab_tree, lab_map, [person])
    reasons = [str(r) for k, r in zip(result.events.kind, result.events.reason) if k == "approach"]
    assert any(r.startswith("getting out of the way") for r in reasons), reasons
    assert np.min(clearance([person], result.t, result.state[:, :2])) >= FOOTPRINT_M


def test_a_long_approach_move_is_refused_if_a_walker_crosses_it_between_coarse_samples(lab_planner) -> None:
    """A 40 s move sampled 25 times is checked 1.7 s apart; a walker at 1 m/s crosses its path in 0.5 s."""
    from ballbotnav.planning.approach import ApproachMove
    from ballbotnav.runtime.obstacle_watch import MOVE_SAMPLES, check_samples

    move = ApproachMove(node=0, waypoints=np.array([[0.5, 0.5], [0.5, 2.5]]), start_s=0.0,
                        leg_s=np.array([40.0]), gain=np.zeros((2, 4)))
    coarse = np.linspace(0.0, 40.0, MOVE_SAMPLES)
    crossing_s = 0.5 * (coarse[12] + coarse[13])  # between two coarse samples
    at = move.positions(np.array([crossing_s]))[0]
    walker = Obstacle.disc((float(at[0]) - crossing_s, float(at[1])), 0.25, velocity=(1.0, 0.0))
    gaps = np.hypot(*(move.positions(coarse) - walker.center_at(coarse)).T) - 0.25
    assert np.min(gaps) > FOOTPRINT_M + 0.1, "the coarse samples never see the walker near the path"
    assert check_samples(move.duration_s) > MOVE_SAMPLES
    watch = ObstacleWatch(lab_planner, FOOTPRINT_M)
    watch._obstacles = (walker,)  # as perceived at t = 0
    assert not watch.clear_of_obstacles(move, 0.0)


def test_an_approach_move_under_way_is_given_up_for_an_obstacle_that_blocks_no_instance(
    lab_library, lab_planner, lab_tree, lab_map
) -> None:
    """No repair concerns an approach move: the watch checks it against every newly perceived obstacle."""
    from ballbotnav.runtime.driver import DriverMode, RobotState

    approach = Approach(lab_library, lab_map.inflated(FOOTPRINT_M))
    supervisor = Supervisor(lab_library, lab_tree, lookup=lab_planner.lookup, approach=approach)
    here = np.array([1.75, 0.5, 0.0, 0.0])  # between grid points: in no start domain
    first = supervisor.step(0.0, np.concatenate([here, np.zeros(4)]))
    assert first.status is Status.APPROACHING
    move = supervisor._move
    target = move.target
    on_target = Obstacle.disc((float(target[0]), float(target[1])), 0.1, appear_s=0.1)
    watch = ObstacleWatch(lab_planner, FOOTPRINT_M)
    watch._index = type("NothingBlocked", (), {"blocked": staticmethod(lambda *_: np.zeros(len(lab_library), bool))})()
    state = RobotState(time_s=0.1, position=here, shape=np.zeros(4), mode=DriverMode.NAVIGATE, link_ok=True,
                       faults=frozenset(), obstacles=(on_target,))
    events, out = watch.update(0.1, state, supervisor)
    assert [e.kind for e in events] == ["obstacle"]
    assert out is not None and supervisor._move is not move, "the move into the obstacle is given up"
    assert supervisor.status is Status.BALANCING or supervisor._move.node != move.node


def test_an_approach_route_passes_a_standing_obstacle_with_the_clearance_its_guard_asks(
    lab_library, lab_planner
) -> None:
    """A disc in a doorway leaves a gap the robot passes with the guard's 0.1 m, and the approach finds it.

    The bench's office drop (row 12): a disc before the only doorway to the
    goal, passable with 0.11 m to spare. Stamped into the approach map a map
    cell wider than that clearance, it closed the doorway, no route was found
    and the robot balanced for good. Now a route keeps exactly the clearance
    the guard checks (the segments against the disc itself), and the guard
    accepts the move.
    """
    from ballbotnav.maps.occupancy import OccupancyMap
    from ballbotnav.planning.approach import STAMP_SLACK_M
    from ballbotnav.runtime.obstacle_watch import EVADE_MARGIN_M

    cells = np.zeros((80, 80), dtype=bool)  # a 4 m room, a wall at x = 2.2-2.3 m, a doorway at y = 1.5-2.5 m
    cells[[0, -1], :] = cells[:, [0, -1]] = True
    cells[:, 44:46] = True
    cells[30:50, 44:46] = False
    room = OccupancyMap.from_array(cells, 0.05).inflated(FOOTPRINT_M)
    disc = Obstacle.disc((2.25, 1.7), 0.15)  # in the doorway: the centre's window there is y = 2.2-2.25 m
    margin = FOOTPRINT_M + EVADE_MARGIN_M
    rest = Approach(lab_library, room).rest_nodes
    beyond = rest[lab_library.origin[rest, 0] >= 2.9]  # the goal side of the wall
    cost = np.full(len(lab_library), np.inf)
    cost[beyond] = 0.0
    tree = PlanTree(goal_node=int(beyond[0]), goal_state=np.zeros(4), criterion="time",
                    next=np.full(len(lab_library), -1), cost_to_go=cost, goal_nodes=beyond)
    here = np.array([1.0, 1.0, 0.0, 0.0])

    closed = Approach(lab_library, room)  # the old stamp: a cell beyond the clearance
    closed.avoid((disc,), margin + 0.05 - STAMP_SLACK_M)
    assert closed.move(tree, 0.0, here) is None, "a doorway the old margin closed"

    approach = Approach(lab_library, room)
    approach.avoid((disc,), margin)
    move = approach.move(tree, 0.0, here)
    assert move is not None and move.target[0] >= 2.9
    legs = np.asarray(move.waypoints)
    assert approach.clear_of_standing(legs[:-1], legs[1:]).all()
    watch = ObstacleWatch(lab_planner, FOOTPRINT_M)
    watch._obstacles = (disc,)  # as perceived
    assert watch.clear_of_obstacles(move, 0.0), "the guard accepts the route"
    along = move.positions(np.linspace(move.start_s, move.start_s + move.duration_s, 2000))
    assert np.min(np.hypot(*(along - disc.center).T)) - 0.15 >= margin - 1e-9


NEARER_SLACK_M = 2e-3
"""How much nearer than its start a leaving move may sample (the tolerance plus the sampling of the check)."""


@pytest.mark.parametrize("walled", [False, True], ids=["line of sight", "round a wall"])
def test_a_robot_stopped_inside_the_clearance_leaves_without_coming_nearer(
    lab_library, lab_planner, walled: bool
) -> None:
    """A robot that stopped 0.05 m inside a standing disc's clearance still gets an approach move.

    Its cell lies in the disc's stamp and every segment from it starts nearer
    than the margin, so before, no straight move and no route was found and it
    balanced for good. Now it may leave as long as it comes no nearer (what the
    guard allows too): straight to a target, or, behind a wall, first to the
    nearest cell outside the stamp and then along the route.
    """
    from ballbotnav.runtime.obstacle_watch import EVADE_MARGIN_M

    cells = np.zeros((80, 80), dtype=bool)  # a 4 m room
    cells[[0, -1], :] = cells[:, [0, -1]] = True
    if walled:
        cells[:60, 44:46] = True  # a wall at x = 2.2-2.3 m up to y = 3 m
    room = OccupancyMap.from_array(cells, 0.05).inflated(FOOTPRINT_M)
    disc = Obstacle.disc((1.0, 2.0), 0.15)
    margin = FOOTPRINT_M + EVADE_MARGIN_M
    here = np.array([1.0 + 0.15 + margin - 0.05, 2.0, 0.0, 0.0])  # 0.05 m inside the clearance
    rest = Approach(lab_library, room).rest_nodes
    origin = lab_library.origin[rest]
    beyond = rest[(origin[:, 0] >= 2.9) & (origin[:, 1] <= 2.5) & room.is_free(origin)]
    cost = np.full(len(lab_library), np.inf)
    cost[beyond] = 0.0
    tree = PlanTree(goal_node=int(beyond[0]), goal_state=np.zeros(4), criterion="time",
                    next=np.full(len(lab_library), -1), cost_to_go=cost, goal_nodes=beyond)

    approach = Approach(lab_library, room)
    approach.avoid((disc,), margin)
    assert not approach.occupancy.is_free(here[None, :2])[0], "the robot stands in the disc's stamp"
    move = approach.move(tree, 0.0, here)
    assert move is not None and int(move.node) in set(beyond.tolist())
    legs = np.asarray(move.waypoints)
    assert len(legs) > (2 if walled else 1)
    along = move.positions(np.linspace(move.start_s, move.start_s + move.duration_s, 4000))
    gap = np.hypot(*(along - disc.center).T) - 0.15
    assert np.min(gap) >= gap[0] - NEARER_SLACK_M, "it never comes nearer than where it stopped"
    assert np.all(room.is_free(along)), "nor into a wall"
    watch = ObstacleWatch(lab_planner, FOOTPRINT_M)
    watch._obstacles = (disc,)
    assert watch.clear_of_obstacles(move, 0.0), "the guard accepts the move"
