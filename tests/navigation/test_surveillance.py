"""Surveillance: the task section, the mission's replanning, and five loops on the simulated robot."""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml

from ballbotnav.config import parse_section
from ballbotnav.drivers.sim import SimDriver
from ballbotnav.errors import ConfigError, GoalError
from ballbotnav.planning.planner import Planner
from ballbotnav.runtime.execution import RunResult
from ballbotnav.runtime.execution_analysis import handover_jumps
from ballbotnav.runtime.settings import ExecutionConfig, SurveillanceTask
from ballbotnav.runtime.surveillance import SurveillanceMission, run_surveillance

LEAN_LIMIT_RAD = math.radians(5.0)
"""Largest body lean allowed in a run."""

FEEDBACK_JUMP_RAD = math.radians(0.005)
"""Largest change of the feedback part of the lean reference across a handover."""

HANDOVER_STEP_LIMIT_RAD = math.radians(0.05)
"""Issue #7: across every handover of an undisturbed run the lean reference changes by at most 0.05°."""

CENTER_ATOL = 1e-9
"""Tolerance (m, m/s) between a goal node's goal-domain centre and the goal state on the grid."""

PASSING_SPEED_M_S = 0.4
"""The robot passes every intermediate goal at least this fast (the goals move at 0.5 m/s)."""

TASK_YAML = """
surveillance:
  loops: 5
  goals:
    - {position: [2.0, 0.5], velocity: [0.5, 0.0]}
    - {position: [3.0, 2.0], velocity: [0.0, 0.5]}
    - {position: [1.5, 3.0], velocity: [-0.5, 0.0]}
    - {position: [0.5, 1.5], velocity: [0.0, -0.5]}
"""
"""Four moving goal states on a loop around the central box of lab_loop.yaml, counter-clockwise."""


@pytest.fixture(scope="module")
def task() -> SurveillanceTask:
    return parse_section(SurveillanceTask, yaml.safe_load(TASK_YAML)["surveillance"], source="task.yaml",
                         path="surveillance")


@pytest.fixture(scope="module")
def loop_run(loop_planner: Planner, task: SurveillanceTask) -> RunResult:
    start = np.array([1.0, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    with SimDriver(initial_state=start) as driver:
        return run_surveillance(driver, loop_planner, task, execution_config=ExecutionConfig(timeout_s=300.0))


def test_task_section(task: SurveillanceTask) -> None:
    assert task.loops == 5 and len(task.goals) == 4 and task.visits == 20
    np.testing.assert_array_equal(task.goal(5), [3.0, 2.0, 0.0, 0.5])
    again = SurveillanceTask.from_states(task.goal_states, loops=5)
    assert again == task
    with pytest.raises(ConfigError, match="surveillance.goals = .*at least 2 items"):
        parse_section(SurveillanceTask, {"goals": [{"position": [1.0, 1.0]}]}, source="t.yaml", path="surveillance")
    with pytest.raises(ConfigError, match="surveillance goals 0 and 1 are the same state"):
        parse_section(SurveillanceTask, {"goals": [{"position": [1.0, 1.0]}, {"position": [1.0, 1.0]}]},
                      source="t.yaml", path="surveillance")
    with pytest.raises(ConfigError, match=r"surveillance.loops"):
        parse_section(SurveillanceTask, {"goals": [{"position": [1, 1]}, {"position": [2, 1]}], "loops": 0},
                      source="t.yaml", path="surveillance")


def test_mission_selects_moving_goal_nodes_and_replans(loop_planner: Planner, task: SurveillanceTask) -> None:
    mission = SurveillanceMission(loop_planner, task)
    library = loop_planner.library
    for node, goal in zip(mission.goal_nodes, task.goal_states):
        assert library.names[node].startswith("cruise_x_fast")
        np.testing.assert_allclose(library.goal_center[node], goal, atol=CENTER_ATOL)
    trees = [mission.first_tree()]
    while (tree := mission.next_tree()) is not None:
        trees.append(tree)
    assert len(trees) == task.visits
    assert [t.goal_node for t in trees] == list(mission.goal_nodes) * task.loops
    # every goal node reaches the next goal
    for tree, previous in zip(trees[1:], trees[:-1]):
        assert np.isfinite(tree.cost_to_go[previous.goal_node])


def test_mission_rejects_bad_goals(loop_planner: Planner) -> None:
    off_lattice = SurveillanceTask.from_states(np.array([[2.0, 0.5, 0.5, 0.0], [1.75, 0.5, 0.5, 0.0]]))
    with pytest.raises(GoalError, match=r"surveillance goal 1: goal \(1\.75, 0\.5, 0\.5, 0\)"):
        SurveillanceMission(loop_planner, off_lattice)
    in_box = SurveillanceTask.from_states(np.array([[2.0, 0.5, 0.5, 0.0], [1.75, 1.75, 0.0, 0.0]]))
    with pytest.raises(GoalError, match="surveillance goal 1: .*inside an obstacle"):
        SurveillanceMission(loop_planner, in_box)


def test_five_loops_through_four_moving_goals(loop_run: RunResult, loop_planner: Planner,
                                              task: SurveillanceTask) -> None:
    result = loop_run
    library = loop_planner.library
    assert result.outcome == "reached_goal", result.message
    assert result.goals_reached == task.visits
    reached = result.events.of_kind("goal_reached")
    assert len(reached) == task.visits
    for event, goal in zip(reached, [task.goal(i) for i in range(task.visits)]):
        tick = int(np.searchsorted(result.t, event.time_s))
        assert library.goal_domain(event.node).level(result.state[tick, :4]) <= 1.0
        assert library.goal_domain(event.node).level(goal) <= 1.0
    # one plan before the start, one replan per goal change, each logged with its wall time
    assert result.replan_wall_s.size == task.visits == result.events.count("replan")
    assert np.all(result.replan_wall_s > 0.0) and np.all(np.isfinite(result.replan_wall_s))
    np.testing.assert_array_equal(result.replan_time_s[1:], [e.time_s for e in reached[:-1]])
    assert result.events.count("domain_exit") == 0 and result.events.count("balancing") == 0
    assert np.max(np.hypot(result.state[:, 4], result.state[:, 5])) <= LEAN_LIMIT_RAD
    # the robot keeps moving through the goals: handovers at goal changes are graceful too
    jumps = handover_jumps(result, library)
    assert np.all(jumps.feedback <= FEEDBACK_JUMP_RAD)
    assert np.all(jumps.raw <= HANDOVER_STEP_LIMIT_RAD)
    at_goal = np.searchsorted(result.t, [e.time_s for e in reached[:-1]])
    assert np.all(np.hypot(result.state[at_goal, 2], result.state[at_goal, 3]) > PASSING_SPEED_M_S)
    # moving goals are reached as their goal trims end (not on arrival at rest), each arrival recorded,
    # and the last one ends the run without a balancing hold
    assert all("ended in its goal domain" in e.reason for e in reached)
    np.testing.assert_allclose(result.arrival_time_s, [e.time_s for e in reached])
    assert result.arrival_s == pytest.approx(result.duration_s)
