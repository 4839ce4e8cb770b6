"""The ``supervisor`` config section and its ``supervisor.approach`` part, apart from the supervisor.

:class:`~ballbotnav.navigation.supervisor.Supervisor` and
:class:`~ballbotnav.navigation.approach.Approach` read these; ``plan`` records
the section in a tree and does not need the supervisor's code for that. Both
classes are re-exported by the modules that use them.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Literal

import numpy as np

from ballbotnav.config import MAX_DURATION_S, setting
from ballbotnav.types import FloatArray, PositionState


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

    def settled(self, state: PositionState, shape: FloatArray | None) -> bool:
        """Whether the robot is at rest enough to start an approach move (speed, and lean when measured)."""
        speed = float(np.hypot(*np.asarray(state, dtype=float)[2:4]))
        if speed > self.max_start_speed_m_s:
            return False
        return shape is None or float(
            np.hypot(*np.asarray(shape, dtype=float)[:2])
        ) <= math.radians(self.max_start_lean_deg)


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
