"""Runs with dynamic obstacles: the supervisor leaves blocked policies, never touches an obstacle, and resumes."""

from __future__ import annotations

import numpy as np
import pytest

from ballbotnav.drivers.sim import SimDriver
from ballbotnav.model.params import BallbotParams
from ballbotnav.planning.approach import Approach
from ballbotnav.runtime.execution import RunResult, execute
from ballbotnav.library.instances import Library
from ballbotnav.maps.obstacles import Obstacle, clearance
from ballbotnav.runtime.obstacle_watch import ObstacleWatch
from ballbotnav.maps.occupancy import OccupancyMap
from ballbotnav.planning.planner import Planner, PlanTree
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
