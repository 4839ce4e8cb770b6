"""A run's ticks and events with what an export derives from them: timer, reference, names, body pose.

:func:`run_series` takes a run (any object with the arrays of a run log:
``t``, ``state``, ``lean_ref``, ``policy``, ``events``) and, when the library
it ran on is at hand, the planned reference ``c(τ)`` of the active node at its
timer ``τ`` and the node's name. Both exports (MCAP and CSV) read the
:class:`RunSeries` it returns, so they agree tick by tick.

The body's orientation is ``R = R_y(pitch) R_x(-roll)`` (docs/method.md §2.3):
positive pitch leans the body towards +x, positive roll towards +y.
:func:`lean_quaternion` gives it as a unit quaternion ``[x, y, z, w]``.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ballbotnav.library.instances import Library
from ballbotnav.maps.obstacles import ObstacleLog
from ballbotnav.runtime.timeline import activation_times
from ballbotnav.types import FloatArray

BALANCING = -1
"""The ``policy`` of a tick with no active node."""


@dataclasses.dataclass(frozen=True, eq=False)
class RunSeries:
    """A run's ticks, events and derived columns (SI units; NaN where a value does not exist).

    Attributes
    ----------
    t : ndarray (T,)
        Tick times (s).
    state : ndarray (T, 8)
        Full state ``[x, y, vx, vy, roll, pitch, roll_rate, pitch_rate]``.
    lean_ref : ndarray (T, 2)
        Lean reference ``[roll, pitch]`` (rad).
    policy : ndarray (T,) int
        Active library node, -1 while balancing.
    timer : ndarray (T,)
        The active node's own time τ (s), NaN while balancing.
    reference : ndarray (T, 4)
        Planned position state ``c(τ)`` of the active node (m, m/s); NaN while
        balancing or without a library.
    node_names : tuple of str
        Name of each tick's node (``NAME@SCALEm`` in a multi-scale library),
        ``""`` while balancing or without a library.
    event_time_s : ndarray (E,)
    event_kind, event_reason : tuple of str
    event_node : ndarray (E,) int
    obstacles : ObstacleLog
        The dynamic obstacles perceived, per tick (empty: none).
    """

    t: FloatArray
    state: FloatArray
    lean_ref: FloatArray
    policy: np.ndarray
    timer: FloatArray
    reference: FloatArray
    node_names: tuple[str, ...]
    event_time_s: FloatArray
    event_kind: tuple[str, ...]
    event_node: np.ndarray
    event_reason: tuple[str, ...]
    library_names: tuple[str, ...] = ()
    obstacles: ObstacleLog = dataclasses.field(default_factory=lambda: ObstacleLog.collect(()))

    def __len__(self) -> int:
        return int(self.t.size)

    @property
    def has_reference(self) -> bool:
        """Whether the planned reference is known (the run's library was found)."""
        return bool(np.any(np.isfinite(self.reference[:, 0])))

    def activations(self) -> list[tuple[int, int]]:
        """``(tick, node)`` of every tick where a node (re)starts its timer or the robot starts balancing."""
        start = activation_times(self.t, self.policy, self.event_time_s, self.event_kind, self.event_node)
        same_node = self.policy[1:] == self.policy[:-1]
        same_start = (start[1:] == start[:-1]) | (np.isnan(start[1:]) & np.isnan(start[:-1]))
        ticks = np.r_[0, np.flatnonzero(~(same_node & same_start)) + 1]
        return [(int(i), int(self.policy[i])) for i in ticks]

    def events_by_tick(self) -> list[list[int]]:
        """For each tick, the indices of the events in ``(t[i-1], t[i]]`` (the first tick takes all earlier ones)."""
        out: list[list[int]] = [[] for _ in range(len(self))]
        if len(self) == 0:
            return out
        ticks = np.minimum(np.searchsorted(self.t, self.event_time_s, side="left"), len(self) - 1)
        for event, tick in enumerate(ticks.tolist()):
            out[tick].append(event)
        return out


def run_series(run: Any, library: Library | None = None) -> RunSeries:
    """The :class:`RunSeries` of a run, with the reference and names when ``library`` is given.

    Parameters
    ----------
    run
        A run log (:class:`~ballbotnav.artifacts.run_io.RunLog`) or any object
        with its attributes; ``events`` has columns ``time_s``, ``kind``,
        ``node`` and optionally ``reason``.
    library
        The library the run executed (None: no reference, no names).

    Raises
    ------
    ValueError
        If the arrays disagree in length or width, a tick or event time is not
        finite, the ticks are out of order, or a node is not one of the library's.
        (A state that stopped being finite, as in a run that fell, is exported as it is.)
    """
    t = np.asarray(run.t, dtype=float).reshape(-1)
    state = np.asarray(run.state, dtype=float)
    lean = np.asarray(run.lean_ref, dtype=float)
    policy = np.asarray(run.policy, dtype=np.int64).reshape(-1)
    count = t.size
    if state.shape != (count, 8) or lean.shape != (count, 2) or policy.shape != (count,):
        raise ValueError(
            f"run arrays disagree: t {t.shape}, state {state.shape} (want ({count}, 8)), "
            f"lean_ref {lean.shape} (want ({count}, 2)), policy {policy.shape}"
        )
    if not np.all(np.isfinite(t)) or np.any(np.diff(t) < 0):
        raise ValueError("tick times 't' are not finite and in order")
    events = run.events
    event_time = np.asarray(events.time_s, dtype=float).reshape(-1)
    if not np.all(np.isfinite(event_time)):
        raise ValueError("an event time is not finite")
    kinds = tuple(str(k) for k in events.kind)
    nodes = np.asarray(events.node, dtype=np.int64).reshape(-1)
    reasons = tuple(str(r) for r in getattr(events, "reason", ("",) * len(kinds)))
    if not (len(kinds) == nodes.size == event_time.size == len(reasons)):
        raise ValueError("run events disagree in length")
    start = activation_times(t, policy, event_time, kinds, nodes)
    timer = np.where(policy >= 0, t - start, np.nan)
    reference = np.full((count, 4), np.nan)
    names = [""] * count
    library_names: tuple[str, ...] = ()
    if library is not None:
        reference, names = _reference(library, policy, timer)
        library_names = library.names
    obstacles = getattr(run, "obstacles", None)
    return RunSeries(t, state, lean, policy, timer, reference, tuple(names), event_time, kinds, nodes, reasons,
                     library_names, ObstacleLog.collect(()) if obstacles is None else obstacles)


def _reference(library: Library, policy: np.ndarray, timer: FloatArray) -> tuple[FloatArray, list[str]]:
    """The active node's centre ``c(τ)`` at every tick, and its name."""
    active = policy[policy >= 0]
    if active.size and int(active.max()) >= len(library):
        raise ValueError(f"node {int(active.max())} is not one of the library's {len(library)} instances")
    reference = np.full((policy.size, 4), np.nan)
    names = [""] * policy.size
    library_names = library.names
    for node in np.unique(active).tolist():
        ticks = np.flatnonzero(policy == node)
        reference[ticks] = library.instance(int(node)).sample(timer[ticks]).center
        for tick in ticks.tolist():
            names[tick] = library_names[int(node)]
    return reference, names


def lean_quaternion(roll: ArrayLike, pitch: ArrayLike) -> FloatArray:
    """(n, 4) unit quaternions ``[x, y, z, w]`` of the body orientation ``R_y(pitch) R_x(-roll)``.

    Parameters
    ----------
    roll, pitch
        (n,) body lean (rad): positive pitch leans towards +x, positive roll towards +y.
    """
    half_roll = -0.5 * np.asarray(roll, dtype=float).reshape(-1)
    half_pitch = 0.5 * np.asarray(pitch, dtype=float).reshape(-1)
    sx, cx = np.sin(half_roll), np.cos(half_roll)
    sy, cy = np.sin(half_pitch), np.cos(half_pitch)
    # q_y(pitch) ⊗ q_x(-roll)
    return np.stack([cy * sx, sy * cx, -sy * sx, cy * cx], axis=1)
