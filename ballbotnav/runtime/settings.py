"""The ``supervisor`` config section, apart from the supervisor.

:class:`~ballbotnav.runtime.supervisor.Supervisor` reads it; ``plan`` records
the section in a tree and does not need the supervisor's code for that. Its
``approach`` part is :class:`~ballbotnav.planning.settings.ApproachConfig`.
"""

from __future__ import annotations

import dataclasses
from typing import Literal

import numpy as np

from ballbotnav.config import MAX_DURATION_S, MAX_LIST_ITEMS, MAX_LOOPS, setting
from ballbotnav.planning.settings import ApproachConfig
from ballbotnav.types import FloatArray, PositionState

__all__ = ["ApproachConfig", "SupervisorConfig"]


@dataclasses.dataclass(frozen=True)
class SupervisorConfig:
    """Configuration of the hybrid supervisor (the ``supervisor`` config section)."""

    resume_from_balancing: bool = setting(
        True,
        doc="keep looking for a start domain while balancing and resume the task (false: balancing ends it)",
    )
    goal_wait_s: float = setting(
        2.0,
        le=MAX_DURATION_S,
        unit="s",
        gt=0.0,
        doc="after the timer ran out, wait this long for the goal domain before switching as on a domain exit",
    )
    schedule_window_s: float = setting(
        0.05,
        unit="s",
        ge=0.0,
        doc="a handover this soon after the timer ran out starts the next timer at the nominal end time",
    )
    switch_gate: Literal["region", "start_domain"] = setting(
        "region",
        doc="discrete switches only from states in the verified switch region (position and shape), or "
        "from anywhere in the start domain ('start_domain': the position alone, unverified for the shape)",
    )
    approach: ApproachConfig = setting(
        ApproachConfig(), doc="approach moves when no switch region holds the state"
    )


@dataclasses.dataclass(frozen=True)
class ExecutionConfig:
    """Configuration of a supervised run (the ``execution`` config section)."""

    timeout_s: float = setting(
        120.0, le=MAX_DURATION_S, unit="s", gt=0.0, doc="end the run with outcome 'timeout' after this robot time"
    )
    balancing_timeout_s: float | None = setting(
        10.0, le=MAX_DURATION_S, unit="s", ge=0.0,
        doc="end the run with outcome 'balancing' after this long without a policy (null: wait until the timeout)",
    )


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


