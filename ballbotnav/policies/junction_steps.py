"""How far the lean reference steps at the junctions of a policy palette.

At a handover the supervisor's last tick of Φ1 sends the feed-forward
averaged over ``[t_f - Δ, t_f]`` and its first tick of Φ2 the feed-forward
averaged over ``[0, Δ]`` (Δ the outer period), each plus the feedback
``K (c - s)``. Across a graceful junction the feedback does not jump (equal
junction states and gains, so it changes only by the motion of the state over
one tick), and the step of the lean reference is the step of the planned
feed-forward,

    |ff2(0) - ff1(t_f - Δ)|,

with Φ2 turned to Φ1's heading. :func:`junction_lean_steps` evaluates it for
every *trim junction* of a palette — every ordered pair (Φ1, Φ2 turned by
k × 90°) where Φ1 ends with the velocity Φ2 starts with, which is where both
the gracefully-prepares and the prepares relation of the trim-aligned domains
put their edges — so the palette-level bound holds for any plan, whichever
junctions it happens to use. The figures assume the handover tick falls on
``t_f`` (durations that are multiples of Δ); otherwise the outgoing average
covers a little of the end trim.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ballbotnav.policies.policy import PolicySet, turn_leans, turn_states
from ballbotnav.types import FloatArray

VELOCITY_MATCH_M_S = 1e-6
"""Two junction velocities closer than this (m/s) are the same trim."""

_TURNS = 4


@dataclasses.dataclass(frozen=True, eq=False)
class JunctionSteps:
    """The feed-forward step at every trim junction of a palette.

    Attributes
    ----------
    names : tuple[str, ...]
        Policy names, indexed by ``first`` and ``second``.
    first, second : ndarray (J,) int
        Outgoing and incoming policy of each junction.
    turns : ndarray (J,) int
        Quarter turns of the incoming policy relative to the outgoing one.
    step_rad : ndarray (J,)
        ``|ff2(0) - ff1(t_f - Δ)|`` (rad).
    """

    names: tuple[str, ...]
    first: np.ndarray
    second: np.ndarray
    turns: np.ndarray
    step_rad: FloatArray

    def __len__(self) -> int:
        return int(self.step_rad.size)

    @property
    def worst(self) -> tuple[float, str, str, int]:
        """``(step_rad, first name, second name, turns)`` of the largest step (0 and '' if none)."""
        if not len(self):
            return 0.0, "", "", 0
        k = int(np.argmax(self.step_rad))
        return float(self.step_rad[k]), self.names[self.first[k]], self.names[self.second[k]], int(self.turns[k])


def junction_lean_steps(policies: PolicySet, period_s: float) -> JunctionSteps:
    """Feed-forward steps at every trim junction of ``policies`` (see the module docstring).

    Parameters
    ----------
    policies
        The palette's policies (synthesised or verified).
    period_s
        The outer period Δ of the tracking law (``policies.tracking.outer_period_s``).

    Returns
    -------
    JunctionSteps
    """
    members = tuple(policies)
    names = tuple(p.name for p in members)
    end_velocity = np.array([p.end_state[2:] for p in members])  # (P, 2)
    start_state = np.array([p.start_state for p in members])  # (P, 4), turned below
    last = np.array([p.sample(max(p.duration_s - period_s, 0.0)).lean[0] for p in members])  # (P, 2)
    first = np.array([p.lean[0] for p in members])  # averaged over [0, Δ] by synthesis
    turned_velocity = np.stack([turn_states(start_state, k)[:, 2:] for k in range(_TURNS)])  # (4, P, 2)
    turned_first = np.stack([turn_leans(first, k) for k in range(_TURNS)])  # (4, P, 2)
    # match[k, i, j]: policy i ends with the velocity policy j starts with when turned by k
    gap = np.abs(end_velocity[None, :, None, :] - turned_velocity[:, None, :, :]).max(axis=-1)
    turns, i, j = np.nonzero(gap <= VELOCITY_MATCH_M_S)
    step = np.linalg.norm(turned_first[turns, j] - last[i], axis=1)
    return JunctionSteps(names=names, first=i, second=j, turns=turns, step_rad=step)
