"""The deep check of a ``run`` artifact: is the logged run physically and logically sound?

:func:`run_problems` audits a run log as ``ballbotnav check`` reads it — every
tick's state finite, the outcome in the documented vocabulary, the lean within
the plant's tilt limit unless the log records a fall, the events in time order,
every policy index a node of the tree the run followed, and the arrival time
(``arrival_s``) within the logged ticks, given whenever the goal was reached.
"""

from __future__ import annotations

import math

import numpy as np

from ballbotnav.artifacts import Artifact, open_artifact
from ballbotnav.artifacts.run_io import RUNNING, read_run
from ballbotnav.artifacts.tree_io import upstream_path
from ballbotnav.errors import ArtifactError
from ballbotnav.runtime.execution import OUTCOMES
from ballbotnav.runtime.supervisor import NO_NODE
from ballbotnav.stages.settings import Config

FELL = "fell"
"""The outcome (or event kind) of a run in which the robot fell; it lifts the lean check."""

ROLL, PITCH = 4, 5
"""Columns of roll and pitch in the full state."""

MAX_LISTED = 3
"""Ticks or events named in one problem line, at most."""

REACHED = "reached_goal"
"""The outcome of a run whose last goal was reached: it must record its arrival."""

ARRIVAL_TOL_S = 1e-9
"""An arrival this far (s) outside the logged ticks is still within them (rounding)."""


def run_outcomes() -> tuple[str, ...]:
    """Every outcome a run log may record: the supervisor's, and ``running`` for a log whose writer died."""
    return (*OUTCOMES, RUNNING)


def run_problems(artifact: Artifact, config: Config) -> list[str]:
    """One line per problem of an open ``run`` artifact.

    Parameters
    ----------
    artifact
        The run log (complete or ``.partial``).
    config
        The configuration recorded in the log (other sections default): its
        model gives the tilt limit beyond which the robot has fallen.

    Returns
    -------
    list of str
        Each line starts with the artifact's path; empty if the log is sound.
    """
    log = read_run(artifact)
    path = artifact.path
    problems = [f"{path}: {line}" for line in _finite(log.t, log.state, log.lean_ref)]
    if log.outcome not in run_outcomes():
        problems.append(f"{path}: outcome '{log.outcome}' is not one of {', '.join(run_outcomes())}")
    fell = log.outcome == FELL or FELL in log.events.kind
    if not fell:
        problems += [f"{path}: {line}" for line in _lean(log.t, log.state, config.model.balancing_lean_limit_rad)]
    problems += [f"{path}: {line}" for line in _ordered(log.t, "tick")]
    problems += [f"{path}: {line}" for line in _ordered(log.events.time_s, "event")]
    problems += _indices(artifact, log.policy, log.events.node)
    if "arrival_s" in artifact.attrs("/"):  # a missing one is a schema problem, reported as such
        problems += [f"{path}: {line}" for line in _arrival(log.t, log.arrival_s, log.outcome)]
    return problems


def _arrival(t: np.ndarray, arrival_s: float, outcome: str) -> list[str]:
    """``arrival_s`` is NaN (no goal reached) or within the logged ticks; a reached goal has one."""
    if math.isnan(arrival_s):
        return ["outcome 'reached_goal' but no arrival time ('arrival_s' is NaN)"] if outcome == REACHED else []
    span = float(t[-1] - t[0]) if np.size(t) else 0.0
    if not (math.isfinite(arrival_s) and -ARRIVAL_TOL_S <= arrival_s <= span + ARRIVAL_TOL_S):
        return [f"arrival_s {arrival_s:g} s lies outside the logged ticks (0 to {span:.3f} s after the first)"]
    return []


def _finite(t: np.ndarray, state: np.ndarray, lean_ref: np.ndarray) -> list[str]:
    problems = []
    for name, values in (("t", t), ("state", state), ("lean_ref", lean_ref)):
        rows = np.asarray(values, dtype=float).reshape(len(values), -1)
        bad = np.flatnonzero(~np.all(np.isfinite(rows), axis=1))
        if bad.size:
            problems.append(f"'{name}' is not finite at {bad.size} tick(s), first {_listed(bad)}")
    return problems


def _lean(t: np.ndarray, state: np.ndarray, limit_rad: float) -> list[str]:
    lean = np.abs(np.nan_to_num(np.asarray(state, dtype=float)[:, (ROLL, PITCH)]))
    bad = np.flatnonzero(np.any(lean > limit_rad, axis=1))
    if not bad.size:
        return []
    worst = int(bad[np.argmax(lean[bad].max(axis=1))])
    return [
        f"lean beyond the tilt limit ({math.degrees(limit_rad):g}°) at {bad.size} tick(s) without a recorded fall; "
        f"worst roll {lean[worst, 0]:.3g} rad, pitch {lean[worst, 1]:.3g} rad at tick {worst} (t = {t[worst]:.3f} s)"
    ]


def _ordered(times: np.ndarray, what: str) -> list[str]:
    times = np.asarray(times, dtype=float)
    back = np.flatnonzero(np.diff(times) < 0) + 1
    if not back.size:
        return []
    first = int(back[0])
    return [
        f"{back.size} {what}(s) out of time order, first {what} {first} at t = {times[first]:.3f} s "
        f"after t = {times[first - 1]:.3f} s"
    ]


def _indices(artifact: Artifact, policy: np.ndarray, event_nodes: np.ndarray) -> list[str]:
    try:
        tree_path = upstream_path(artifact, "tree")
        with open_artifact(tree_path, "tree") as tree:
            nodes = tree.read("next").size
    except ArtifactError:
        return []  # no (readable) tree: the provenance check reports a missing input
    problems = []
    for name, values in (("policy", policy), ("events node", event_nodes)):
        values = np.asarray(values, dtype=np.int64)
        bad = np.flatnonzero((values < NO_NODE) | (values >= nodes))
        if bad.size:
            problems.append(
                f"{artifact.path}: '{name}' holds {bad.size} index(es) outside -1..{nodes - 1} of the tree "
                f"{tree_path}, first {int(values[bad[0]])} at row {int(bad[0])}"
            )
    return problems


def _listed(indices: np.ndarray) -> str:
    return ", ".join(str(int(i)) for i in indices[:MAX_LISTED]) + (", ..." if indices.size > MAX_LISTED else "")
