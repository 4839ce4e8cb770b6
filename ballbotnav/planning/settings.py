"""The ``supervisor.approach`` config section, apart from the approach planner.

:class:`~ballbotnav.planning.approach.Approach` reads it; the supervisor's own
section (:mod:`ballbotnav.runtime.settings`) nests it. It imports
nothing heavier than numpy, so the whole configuration loads quickly.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Literal

import numpy as np

from ballbotnav.config import setting
from ballbotnav.types import FloatArray, PositionState

MIN_LEG_S = 1.0
"""Shortest leg of an approach move (s), however short the leg."""

MIN_JERK_PEAK_ACCELERATION = 10.0 / math.sqrt(3.0)
"""Peak acceleration of a minimum-jerk move of distance d in time T, in units of d / T² (10/√3 ≈ 5.77)."""


@dataclasses.dataclass(frozen=True)
class ApproachConfig:
    """Approach moves of the supervisor (the ``supervisor.approach`` config section)."""

    enabled: bool = setting(
        True,
        doc="move slowly to the nearest reaching rest node when no switch region holds the state",
    )
    speed_m_s: float = setting(
        0.1, unit="m/s", gt=0.0, le=0.5, doc="mean speed of an approach move"
    )
    max_distance_m: float = setting(
        6.0, unit="m", gt=0.0, doc="farthest target an approach move goes to"
    )
    settle_s: float = setting(
        3.0,
        unit="s",
        ge=0.0,
        doc="time after the move's end to reach the switch region",
    )
    final_acceleration_m_s2: float = setting(
        0.01, unit="m/s^2", gt=0.0, le=1.0,
        doc="peak acceleration of a final approach move, to a goal no verified domain holds (next to an obstacle): "
        "the move is not verified and its lag makes it overshoot, by about 0.6 s^2 times this (6 mm)",
    )
    candidates: int = setting(
        64, ge=1, le=1024, doc="nearest targets whose straight segments are checked"
    )
    max_start_speed_m_s: float = setting(
        0.05,
        unit="m/s",
        gt=0.0,
        doc="start a move only when the robot is this slow (else balance until it is)",
    )
    max_start_lean_deg: float = setting(
        1.0,
        unit="deg",
        gt=0.0,
        doc="start a move only when the body leans less than this (else balance until it does)",
    )

    def leg_s(self, length_m: FloatArray | float) -> FloatArray:
        """Duration (s) of approach legs of these lengths (m): at ``speed_m_s`` on average, at least :data:`MIN_LEG_S`."""
        return np.maximum(np.asarray(length_m, dtype=float) / self.speed_m_s, MIN_LEG_S)

    def final_leg_s(self, length_m: FloatArray | float) -> FloatArray:
        """Duration (s) of final approach moves of these lengths (m): :meth:`leg_s`, and no faster than
        ``final_acceleration_m_s2`` allows a minimum-jerk move."""
        length = np.asarray(length_m, dtype=float)
        return np.maximum(self.leg_s(length), np.sqrt(MIN_JERK_PEAK_ACCELERATION * length / self.final_acceleration_m_s2))

    def settled(self, state: PositionState, shape: FloatArray | None) -> bool:
        """Whether the robot is at rest enough to start an approach move (speed, and lean when measured)."""
        speed = float(np.hypot(*np.asarray(state, dtype=float)[2:4]))
        if speed > self.max_start_speed_m_s:
            return False
        return shape is None or float(
            np.hypot(*np.asarray(shape, dtype=float)[:2])
        ) <= math.radians(self.max_start_lean_deg)


Criterion = Literal["time", "distance"]


@dataclasses.dataclass(frozen=True)
class ReachConfig:
    """How reach is estimated (the ``plan.reach`` config section)."""

    samples: int = setting(3000, ge=0, le=10_000_000, doc="uniform free rest states sampled (0: no estimate)")
    seed: int = setting(0, ge=0, doc="seed of the samples")
    moving_speed_m_s: float = setting(0.1, unit="m/s", ge=0.0, doc="speed bound of the moving samples")


@dataclasses.dataclass(frozen=True)
class PlanConfig:
    """Configuration of the ``plan`` stage (the ``plan`` config section)."""

    criterion: Criterion = setting(
        "time", doc="cost to minimise: time (sum of policy durations) or distance (sum of XY path lengths)"
    )
    goal: tuple[float, ...] | None = setting(
        None, unit="m, m/s", min_items=2, max_items=4,
        doc="goal state [x, y] (at rest) or [x, y, x', y']; absent: given on the command line",
    )
    footprint_radius_m: float | None = setting(
        None, unit="m", gt=0.0, doc="a goal must be this far from obstacles; absent: the model's footprint_radius_m"
    )
    goal_tolerance_m: float = setting(
        0.25, unit="m", ge=0.0,
        doc="a goal is reached by the rest (or same-velocity) trims whose goal domain holds it and whose goal-domain "
        "centre, where the robot comes to rest, lies within this distance of it (large rungs' domains reach farther)",
    )
    approach_leg_m: float = setting(
        0.75, unit="m", ge=0.0,
        doc="longest approach move a plan may begin or end with, between a rest node and a start (or a goal at rest) "
        "that no verified domain holds (next to an obstacle, or off the lattice): straight, footprint-clear, as a "
        "run's supervisor makes it; the default reaches a diagonal neighbour on the 0.5 m lattice (0: such starts "
        "and goals are refused)",
    )
    reach: ReachConfig = setting(ReachConfig(), doc="the reach estimate plan stores in the tree")

    def __post_init__(self) -> None:
        if self.goal is not None and len(self.goal) not in (2, 4):
            raise ValueError(f"goal must have 2 items [x, y] or 4 items [x, y, x', y'], got {len(self.goal)}")


