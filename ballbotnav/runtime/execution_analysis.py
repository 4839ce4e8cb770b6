"""How continuous a run's lean reference is across its policy handovers.

The lean reference of the active policy is ``lean_ref = ff(τ) + K(τ) (c(τ) - s)``:
a planned feed-forward plus a feedback correction. :func:`handover_jumps`
splits the change of the reference between the two ticks around every
handover into those two parts:

* ``feedforward``: the change of the planned feed-forward from the outgoing
  policy's last tick to the incoming policy's first tick. The feed-forward is
  the inverse lean averaged over each outer period (a zero-order-hold
  design), so across a graceful junction it is the sampled feed-forward of the
  concatenated primitives: it changes as much as the plan itself does there
  (a maneuver that starts from rest ramps its lean up steeply in its first
  period).
* ``feedback``: the change of ``K (c - s)``. Graceful composition (equal
  junction states, ``K1(t_f) = K2(0)``) makes it as small as the motion of the
  state over one tick; a junction that only satisfies ``G1 ⊂ S2`` can jump by
  ``K Δc`` or ``ΔK e``.

``raw`` is the whole change ``|lean_ref[i] - lean_ref[i - 1]|``. The figures
are in radians.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ballbotnav.library.instances import Library
from ballbotnav.policies.policy import Policy
from ballbotnav.runtime.execution import RunResult
from ballbotnav.types import FloatArray


@dataclasses.dataclass(frozen=True, eq=False)
class HandoverJumps:
    """Lean-reference changes across the handovers of a run (rad).

    Attributes
    ----------
    time_s : ndarray (H,)
        Tick of each handover (the incoming policy's first tick).
    from_node, to_node : ndarray (H,) int
    raw : ndarray (H,)
        ``|Δ lean_ref|`` between the two ticks.
    feedforward : ndarray (H,)
        ``|Δ ff|``: change of the planned feed-forward.
    feedback : ndarray (H,)
        ``|Δ (lean_ref - ff)|``: change of the feedback correction.
    within_raw_max : float
        Largest ``|Δ lean_ref|`` between two ticks of one policy execution (NaN if none).
    within_feedback_max : float
        Largest change of the feedback correction between two ticks of one execution.
    """

    time_s: FloatArray
    from_node: np.ndarray
    to_node: np.ndarray
    raw: FloatArray
    feedforward: FloatArray
    feedback: FloatArray
    within_raw_max: float
    within_feedback_max: float

    def __len__(self) -> int:
        return int(self.time_s.size)


def handover_jumps(result: RunResult, library: Library) -> HandoverJumps:
    """Split the lean-reference change at every handover of ``result`` (see the module docstring).

    A handover is a tick whose active node differs from the previous tick's,
    both being policies (not balancing), with the incoming timer below one
    tick (a switch after a domain exit restarts the timer at 0 too, so pass a
    run's handover ticks only if it had exits; the events say which).
    """
    policy = result.policy
    tau = result.policy_time
    cache: dict[int, Policy] = {}

    def feedforward(ticks: np.ndarray) -> FloatArray:
        out = np.zeros((ticks.size, 2))
        nodes = policy[ticks]
        for node in np.unique(nodes).tolist():
            placed = cache.get(node)
            if placed is None:
                placed = cache[node] = library.instance(node)
            rows = np.flatnonzero(nodes == node)
            out[rows] = placed.sample(tau[ticks[rows]]).lean
        return out

    handover_times = np.array([e.time_s for e in result.events.of_kind("handover")])
    ticks = np.searchsorted(result.t, handover_times)
    ticks = np.unique(ticks[(ticks > 0) & (ticks < result.ticks)])
    ticks = ticks[(policy[ticks] >= 0) & (policy[ticks - 1] >= 0)]
    before, after = ticks - 1, ticks
    ff_before, ff_after = feedforward(before), feedforward(after)
    lean = result.lean_ref
    raw = np.linalg.norm(lean[after] - lean[before], axis=1)
    ff = np.linalg.norm(ff_after - ff_before, axis=1)
    fb = np.linalg.norm((lean[after] - ff_after) - (lean[before] - ff_before), axis=1)
    same = (policy[1:] == policy[:-1]) & (policy[1:] >= 0) & (tau[1:] > tau[:-1])
    inside = np.flatnonzero(same) + 1
    if inside.size:
        steps = np.linalg.norm(lean[inside] - lean[inside - 1], axis=1)
        fb_steps = np.linalg.norm(
            (lean[inside] - feedforward(inside)) - (lean[inside - 1] - feedforward(inside - 1)), axis=1
        )
        within_raw, within_fb = float(steps.max()), float(fb_steps.max())
    else:
        within_raw = within_fb = float("nan")
    return HandoverJumps(
        time_s=result.t[after], from_node=policy[before].copy(), to_node=policy[after].copy(), raw=raw,
        feedforward=ff, feedback=fb, within_raw_max=within_raw, within_feedback_max=within_fb,
    )
