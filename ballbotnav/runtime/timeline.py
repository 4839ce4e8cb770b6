"""When each node of a run started its timer, from the ticks' active node and the events.

A run log records the active node of every tick and the supervisor's events,
not the node's own time τ. :func:`activation_times` rebuilds it the one way
both the plots and the exports use: a node (re)starts at every tick where the
active node changes and at every start/handover/switch/resume event, so a
node that follows itself (a trim repeated at the goal, a switch back into the
same node after a domain exit) restarts its timer.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from ballbotnav.types import FloatArray

ACTIVATION_KINDS = ("start", "handover", "switch", "resume")
"""Event kinds that (re)start a node's timer."""


def activation_times(
    t: ArrayLike, policy: ArrayLike, event_time_s: ArrayLike, event_kind: ArrayLike, event_node: ArrayLike
) -> FloatArray:
    """(T,) time at which the node active at each tick started its timer (NaN while balancing).

    Parameters
    ----------
    t
        (T,) tick times (s), increasing.
    policy
        (T,) active node of each tick, -1 while balancing.
    event_time_s, event_kind, event_node
        (E,) the run's events: time (s), kind, node.

    Returns
    -------
    ndarray (T,)
        Activation time of each tick's node (s); ``t - activation_times(...)`` is its timer τ.
    """
    t = np.asarray(t, dtype=float).reshape(-1)
    policy = np.asarray(policy, dtype=np.int64).reshape(-1)
    times = np.asarray(event_time_s, dtype=float).reshape(-1)
    kinds = np.asarray(event_kind, dtype=str).reshape(-1)
    nodes = np.asarray(event_node, dtype=np.int64).reshape(-1)
    if t.size == 0:
        return np.zeros(0)
    changed = np.flatnonzero(np.r_[True, policy[1:] != policy[:-1]])
    restarts = times[np.isin(kinds, np.asarray(ACTIVATION_KINDS)) & (nodes >= 0)]
    starts = np.union1d(t[changed], restarts)
    index = np.searchsorted(starts, t, side="right") - 1
    out = starts[np.maximum(index, 0)]
    return np.where(policy >= 0, out, np.nan)
