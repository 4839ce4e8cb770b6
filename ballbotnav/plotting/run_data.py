"""What the run plots read from a run, and the derived timelines they share.

Any object with the attributes of :class:`RunLike` can be plotted: the
navigation layer's :class:`~ballbotnav.runtime.execution.RunResult`, a run
read back from a run file, or a synthetic one in a test. Events may be given
as a column table (``time_s``, ``kind``, ``node`` sequences, like
:class:`~ballbotnav.runtime.execution.EventTable`) or as an iterable of
objects with those three attributes (like
:class:`~ballbotnav.runtime.supervisor.Event`).
"""

from __future__ import annotations

import dataclasses
from typing import Any, Protocol

import numpy as np

from ballbotnav.runtime.timeline import ACTIVATION_KINDS, activation_times
from ballbotnav.types import FloatArray


class RunLike(Protocol):
    """The attributes of a run that the plots use.

    Attributes
    ----------
    t : (T,) robot time (s)
    state : (T, 8) ``[x, y, x', y', roll, pitch, roll', pitch']`` (m, m/s, rad, rad/s)
    lean_ref : (T, 2) lean reference ``[roll, pitch]`` (rad)
    policy : (T,) active node, -1 while balancing
    events : event table or iterable of events (see the module docstring)

    Optional: ``outcome`` (str) for titles; ``policy_time`` (T,), the
    active node's timer (s, NaN while balancing) — without it the timer is
    rebuilt from the events (:meth:`RunArrays.timer`); ``goal_nodes`` (R,),
    the goal node of every plan the run made.
    """

    @property
    def t(self) -> Any: ...

    @property
    def state(self) -> Any: ...

    @property
    def lean_ref(self) -> Any: ...

    @property
    def policy(self) -> Any: ...

    @property
    def events(self) -> Any: ...


@dataclasses.dataclass(frozen=True, eq=False)
class EventColumns:
    """Events of a run as three aligned arrays, sorted by time.

    Attributes
    ----------
    time_s : ndarray (E,) ; kind : ndarray (E,) str ; node : ndarray (E,) int
    """

    time_s: FloatArray
    kind: np.ndarray
    node: np.ndarray

    def __len__(self) -> int:
        return int(self.time_s.size)

    def mask(self, *kinds: str) -> np.ndarray:
        """(E,) bool: events of any of these kinds."""
        return np.isin(self.kind, np.asarray(kinds, dtype=str))


def event_columns(events: Any) -> EventColumns:
    """Normalise a run's events (a column table or an iterable of events) into :class:`EventColumns`."""
    if events is None:
        rows: list[tuple[float, str, int]] = []
    elif np.ndim(getattr(events, "time_s", None)) == 1:
        rows = list(zip(np.asarray(events.time_s, dtype=float).tolist(), list(events.kind),
                        np.asarray(events.node, dtype=np.int64).tolist()))
    else:
        rows = [(float(e.time_s), str(e.kind), int(e.node)) for e in events]
    rows.sort(key=lambda row: row[0])
    time_s = np.array([r[0] for r in rows], dtype=float)
    kind = np.array([r[1] for r in rows], dtype=str) if rows else np.zeros(0, dtype=str)
    node = np.array([r[2] for r in rows], dtype=np.int64)
    return EventColumns(time_s, kind, node)


@dataclasses.dataclass(frozen=True, eq=False)
class RunArrays:
    """A run's arrays, checked and as numpy arrays.

    Attributes
    ----------
    t : (T,) ; state : (T, 8) ; lean_ref : (T, 2) ; policy : (T,) int ; events : EventColumns
    outcome : str ("" if the run has none)
    policy_time : (T,) or None, the run's own record of the active node's timer (s)
    goal_nodes : (R,) int, goal node of every plan of the run (empty if not recorded)
    """

    t: FloatArray
    state: FloatArray
    lean_ref: FloatArray
    policy: np.ndarray
    events: EventColumns
    outcome: str
    policy_time: FloatArray | None = None
    goal_nodes: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0, dtype=np.int64))

    @classmethod
    def of(cls, run: RunLike) -> RunArrays:
        """Read and check the arrays of a run-like object.

        Raises
        ------
        ValueError
            If the arrays disagree in length or width, or the run has no tick.
        """
        t = np.asarray(run.t, dtype=float).reshape(-1)
        state = np.asarray(run.state, dtype=float)
        lean = np.asarray(run.lean_ref, dtype=float)
        policy = np.asarray(run.policy, dtype=np.int64).reshape(-1)
        count = t.size
        if count == 0:
            raise ValueError("the run has no ticks to plot")
        if state.shape != (count, 8) or lean.shape != (count, 2) or policy.shape != (count,):
            raise ValueError(
                f"run arrays disagree: t {t.shape}, state {state.shape} (want ({count}, 8)), "
                f"lean_ref {lean.shape} (want ({count}, 2)), policy {policy.shape}"
            )
        timer = getattr(run, "policy_time", None)
        if timer is not None:
            timer = np.asarray(timer, dtype=float).reshape(-1)
            if timer.shape != (count,):
                raise ValueError(f"run arrays disagree: t {t.shape}, policy_time {timer.shape}")
        outcome = str(getattr(run, "outcome", "") or "")
        goals = np.asarray(getattr(run, "goal_nodes", ()), dtype=np.int64).reshape(-1)
        return cls(t, state, lean, policy, event_columns(run.events), outcome, timer, goals[goals >= 0])

    @property
    def duration_s(self) -> float:
        """Time from the first to the last tick (s)."""
        return float(self.t[-1] - self.t[0])

    def tick_at(self, times: np.ndarray) -> np.ndarray:
        """Index of the first tick at or after each time (clamped to the last tick)."""
        return np.minimum(np.searchsorted(self.t, np.asarray(times, dtype=float), side="left"), self.t.size - 1)

    def activation_times(self) -> FloatArray:
        """(T,) time at which the node active at each tick started its timer (nan while balancing).

        A node starts at every tick where the active node changes and at
        every start/handover/switch/resume event (so a node restarted after
        itself, such as a trim repeated at the goal or a switch back to the
        same node after a domain exit, restarts its timer).
        """
        return activation_times(self.t, self.policy, self.events.time_s, self.events.kind, self.events.node)

    def timer(self) -> FloatArray:
        """(T,) the active node's own time τ at each tick (s), NaN while balancing.

        The run's ``policy_time`` if it recorded one, else ``t`` minus
        :meth:`activation_times`.
        """
        if self.policy_time is not None:
            return np.where(self.policy >= 0, self.policy_time, np.nan)
        return self.t - self.activation_times()

    def timer_at_exit(self, tick: int) -> float:
        """τ of the node that was active on the tick before ``tick``, advanced to ``tick``'s time (s; 0 if none).

        At a domain exit the exit tick already runs the next node (or
        balances); the node that was left ran on the tick before.
        """
        before = max(int(tick) - 1, 0)
        tau = self.timer()[before]
        return float(tau + self.t[int(tick)] - self.t[before]) if np.isfinite(tau) else 0.0

    def policy_changes(self) -> FloatArray:
        """Times (s) of the ticks where the active node differs from the tick before."""
        return self.t[1:][self.policy[1:] != self.policy[:-1]]

    def balancing_intervals(self) -> list[tuple[float, float]]:
        """(start, end) times (s) of the stretches with no active node."""
        return mask_intervals(self.t, self.policy < 0)

    def approaching(self) -> np.ndarray:
        """(T,) bool: ticks of an approach move (no policy active, after an ``approach`` event).

        An approach lasts from its event until the next tick with an active
        node, or the next balancing or stop event.
        """
        ends = ACTIVATION_KINDS + ("approach", "balancing", "stopped")
        mask = self.events.mask(*ends)
        times, kinds = self.events.time_s[mask], self.events.kind[mask]
        if times.size == 0:
            return np.zeros(self.t.size, dtype=bool)
        last = np.searchsorted(times, self.t, side="right") - 1
        return (self.policy < 0) & (last >= 0) & (kinds[np.maximum(last, 0)] == "approach")

    def reference_xy(self, library: Any) -> FloatArray:
        """(T, 2) the planned position: the active node's centre ``c(τ)`` at its timer (m; NaN with no node)."""
        out = np.full((self.t.size, 2), np.nan)
        timer = self.timer()
        for node in np.unique(self.policy[self.policy >= 0]).tolist():
            ticks = np.flatnonzero(self.policy == node)
            out[ticks] = library.instance(int(node)).sample(np.nan_to_num(timer[ticks])).center[:, :2]
        return out

    def segments(self) -> list[tuple[int, int, int]]:
        """``(first, last, node)`` tick ranges (inclusive) of constant active node; a restart of a node starts a new one."""
        starts = self.activation_times()
        key_change = (self.policy[1:] != self.policy[:-1]) | ~(
            (starts[1:] == starts[:-1]) | (np.isnan(starts[1:]) & np.isnan(starts[:-1])))
        edges = np.r_[0, np.flatnonzero(key_change) + 1, self.t.size]
        return [(int(a), int(b) - 1, int(self.policy[a])) for a, b in zip(edges[:-1], edges[1:])]


def mask_intervals(t: FloatArray, mask: np.ndarray) -> list[tuple[float, float]]:
    """(start, end) times (s) of the stretches where ``mask`` is True (end: the first tick after, or the last)."""
    padded = np.r_[False, np.asarray(mask, dtype=bool), False]
    edges = np.flatnonzero(np.diff(padded.astype(np.int8)))
    last = t.size - 1
    return [(float(t[s]), float(t[min(e, last)])) for s, e in zip(edges[0::2], edges[1::2])]


class ForceLike(Protocol):
    """An external force on the robot over a time window (like the simulator's ``ScriptedForce``).

    Attributes
    ----------
    kind : str ("push" or "drag") ; start_s : float (s) ; duration_s : float (s) ; force_xy : (2,) (N)
    """

    @property
    def kind(self) -> str: ...

    @property
    def start_s(self) -> float: ...

    @property
    def duration_s(self) -> float: ...

    @property
    def force_xy(self) -> Any: ...
