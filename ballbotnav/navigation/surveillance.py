"""Surveillance: loops through a cycle of moving goal states (docs/method.md §9, the paper's Fig. 8).

A :class:`SurveillanceTask` (the ``surveillance`` config section) lists goal
states ``(x, y, x', y')`` — usually moving, so that the robot passes through
them without stopping — and a loop count. The goal node of a moving goal is
a moving trim (a cruise) whose goal domain contains it.

:class:`SurveillanceMission` feeds :func:`~ballbotnav.navigation.execution.execute`:
it plans the first goal's tree, and each time a goal is reached it replans
the tree of the next goal (one Dijkstra run on the shared
:class:`~ballbotnav.navigation.planning.Planner`); the supervisor then hands
over from the goal it just reached along the new tree, as in any handover.
The execution layer times every plan and logs it as a ``replan`` event.
All goals are checked (on the map, in a trim's goal domain) before the run.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np

from ballbotnav.config import MAX_LIST_ITEMS, MAX_LOOPS, setting
from ballbotnav.errors import GoalError
from ballbotnav.navigation.driver import Driver
from ballbotnav.navigation.execution import ExecutionConfig, RunResult, TickRecord, execute
from ballbotnav.navigation.obstacle_watch import ObstacleWatch
from ballbotnav.navigation.planning import PlanTree, Planner
from ballbotnav.navigation.approach import Approach
from ballbotnav.navigation.supervisor import Supervisor, SupervisorConfig
from ballbotnav.types import FloatArray, PositionState

GOAL_SEPARATION_M = 1e-6
"""Two consecutive goals closer than this (in the 4D state, m and m/s) are the same goal."""


@dataclasses.dataclass(frozen=True)
class SurveillanceGoal:
    """One goal state of a surveillance loop."""

    position: tuple[float, float] = setting((0.0, 0.0), unit="m", doc="[x, y] of the goal")
    velocity: tuple[float, float] = setting((0.0, 0.0), unit="m/s", doc="[x', y'] the robot passes the goal with")

    @property
    def state(self) -> PositionState:
        """(4,) ``[x, y, x', y']``."""
        return np.array([*self.position, *self.velocity], dtype=float)


@dataclasses.dataclass(frozen=True)
class SurveillanceTask:
    """A surveillance task (the ``surveillance`` config section).

    Example YAML::

        surveillance:
          loops: 5
          goals:
            - {position: [2.0, 0.5], velocity: [0.5, 0.0]}
            - {position: [3.0, 2.0], velocity: [0.0, 0.5]}
            - {position: [1.5, 3.0], velocity: [-0.5, 0.0]}
            - {position: [0.5, 1.5], velocity: [0.0, -0.5]}
    """

    goals: tuple[SurveillanceGoal, ...] = setting(
        (), max_items=MAX_LIST_ITEMS, min_items=2, doc="goal states visited in order, then again from the first"
    )
    loops: int = setting(1, le=MAX_LOOPS, ge=1, doc="how many times the cycle of goals is run")

    def __post_init__(self) -> None:
        if len(self.goals) < 2:
            raise ValueError(f"a surveillance task needs at least 2 goals, got {len(self.goals)}")
        states = self.goal_states
        gaps = np.linalg.norm(states - np.roll(states, -1, axis=0), axis=1)
        for index in np.flatnonzero(gaps < GOAL_SEPARATION_M).tolist():
            following = (index + 1) % len(self.goals)
            raise ValueError(
                f"surveillance goals {index} and {following} are the same state; consecutive goals must differ"
            )

    @classmethod
    def from_states(cls, states: FloatArray, loops: int = 1) -> SurveillanceTask:
        """A task from goal states (n, 4) ``[x, y, x', y']``."""
        rows = np.asarray(states, dtype=float).reshape(-1, 4)
        goals = tuple(SurveillanceGoal(position=(float(r[0]), float(r[1])), velocity=(float(r[2]), float(r[3])))
                      for r in rows)
        return cls(goals=goals, loops=int(loops))

    @property
    def goal_states(self) -> FloatArray:
        """(n, 4) the goal states of one cycle."""
        return np.array([g.state for g in self.goals]).reshape(-1, 4)

    @property
    def visits(self) -> int:
        """Goals reached by a complete task: ``loops × n``."""
        return self.loops * len(self.goals)

    def goal(self, visit: int) -> PositionState:
        """(4,) the goal of visit number ``visit`` (from 0)."""
        return self.goals[visit % len(self.goals)].state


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
    :func:`execute`; ``approach`` as for :class:`~ballbotnav.navigation.supervisor.Supervisor`).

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
