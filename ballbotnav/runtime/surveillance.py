"""Surveillance: loops through a cycle of moving goal states (docs/method.md §9, the paper's Fig. 8).

A :class:`SurveillanceTask` (the ``surveillance`` config section) lists goal
states ``(x, y, x', y')`` — usually moving, so that the robot passes through
them without stopping — and a loop count. The goal node of a moving goal is
a moving trim (a cruise) whose goal domain contains it.

:class:`SurveillanceMission` feeds :func:`~ballbotnav.runtime.execution.execute`:
it plans the first goal's tree, and each time a goal is reached it replans
the tree of the next goal (one Dijkstra run on the shared
:class:`~ballbotnav.planning.planner.Planner`); the supervisor then hands
over from the goal it just reached along the new tree, as in any handover.
The execution layer times every plan and logs it as a ``replan`` event.
All goals are checked (on the map, in a trim's goal domain) before the run.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ballbotnav.errors import GoalError
from ballbotnav.planning.approach import Approach
from ballbotnav.planning.planner import Planner, PlanTree
from ballbotnav.runtime.driver import Driver
from ballbotnav.runtime.execution import RunResult, TickRecord, execute
from ballbotnav.runtime.obstacle_watch import ObstacleWatch
from ballbotnav.runtime.settings import (
    ExecutionConfig,
    SupervisorConfig,
    SurveillanceTask,
)
from ballbotnav.runtime.supervisor import Supervisor


class SurveillanceMission:
    """The trees of a surveillance task, replanned at every goal change.

    Parameters
    ----------
    planner
        The planner of the library and graph to navigate.
    task
        The goals and the loop count.

    Raises
    ------
    GoalError
        If a goal is off the map, in an obstacle or in no trim's goal domain
        (the message names the goal), or two consecutive goals have the same
        goal node.
    """

    def __init__(self, planner: Planner, task: SurveillanceTask) -> None:
        self.planner = planner
        self.task = task
        nodes, sets = [], []
        for index, goal in enumerate(task.goals):
            try:
                nodes.append(planner.goal_node(goal.state))
                sets.append(planner.goal_set(goal.state))
            except GoalError as exc:
                raise GoalError(f"surveillance goal {index}: {exc}") from exc
        for index, node in enumerate(nodes):
            following = (index + 1) % len(nodes)
            shared = np.intersect1d(sets[index], sets[following])
            if shared.size:
                raise GoalError(
                    f"surveillance goals {index} and {following} share the goal node {int(shared[0])}; "
                    "move them further apart"
                )
        self.goal_nodes = tuple(nodes)
        self.goal_sets = tuple(sets)
        self._visit = 0

    @property
    def visit(self) -> int:
        """Number of the goal being pursued (from 0)."""
        return self._visit

    @property
    def loop(self) -> int:
        """Number of the loop being run (from 0)."""
        return self._visit // len(self.task.goals)

    def _plan(self) -> PlanTree:
        index = self._visit % len(self.task.goals)
        return self.planner.tree_to_nodes(self.goal_nodes[index], self.goal_sets[index], self.task.goal(self._visit))

    def first_tree(self) -> PlanTree:
        """The tree of the first goal (restarts the task)."""
        self._visit = 0
        return self._plan()

    def next_tree(self) -> PlanTree | None:
        """The tree of the next goal, or None once every loop is done."""
        self._visit += 1
        if self._visit >= self.task.visits:
            return None
        return self._plan()


def run_surveillance(
    driver: Driver,
    planner: Planner,
    task: SurveillanceTask,
    supervisor_config: SupervisorConfig | None = None,
    execution_config: ExecutionConfig | None = None,
    *,
    stop: Callable[[], bool] | None = None,
    on_tick: Callable[[TickRecord], None] | None = None,
    fall_lean_rad: float | None = None,
    approach: Approach | None = None,
    obstacles: ObstacleWatch | None = None,
) -> RunResult:
    """Run a surveillance task on a robot (``stop``, ``on_tick``, ``fall_lean_rad``, ``obstacles`` as for
    :func:`execute`; ``approach`` as for :class:`~ballbotnav.runtime.supervisor.Supervisor`).

    Returns
    -------
    RunResult
        ``reached_goal`` when every loop is done; ``goals_reached`` counts the
        goals passed, ``replan_wall_s`` the time of every plan.
    """
    mission = SurveillanceMission(planner, task)
    supervisor = Supervisor(
        planner.library, mission.first_tree(), supervisor_config, lookup=planner.lookup, approach=approach
    )
    return execute(
        driver, supervisor, mission, execution_config, stop=stop, on_tick=on_tick, fall_lean_rad=fall_lean_rad,
        obstacles=obstacles,
    )
