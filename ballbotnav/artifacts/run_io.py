"""The ``run`` artifact: a supervised run's log, written as it goes.

A run can last minutes on a real robot and may end by the host being killed,
so unlike the stage artifacts its log is streamed: :class:`RunLogWriter`
writes ``NAME.partial`` in HDF5 single-writer/multiple-reader (SWMR) mode,
appending and flushing every few ticks, so the file is readable up to the last
flush whatever happens to the writer. When the run ends the outcome is
recorded and the file is renamed to ``NAME`` (atomically: an earlier ``NAME``
is replaced only by a complete log). A killed run leaves ``NAME.partial``
with outcome ``running``; a new run refuses to start while a ``NAME.partial``
exists (it may be another run's, still writing, or the only record of a
killed one). A file-system fault while logging (disk full, I/O error)
removes ``NAME.partial`` and raises a one-line ArtifactError; an earlier
``NAME`` is never touched. Every dataset carries Fletcher-32 checksums.
"""

from __future__ import annotations

import contextlib
import dataclasses
import datetime as _dt
import hashlib
import json
import os
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from ballbotnav import __version__
from ballbotnav.artifacts import fields
from ballbotnav.artifacts.schema import SCHEMA_VERSION
from ballbotnav.artifacts.store import Artifact, InputRecord, text_sha256
from ballbotnav.errors import ArtifactError
from ballbotnav.maps.obstacles import Obstacle, ObstacleLog
from ballbotnav.paths import check_target, write_failure
from ballbotnav.types import FULL_COLUMNS

PARTIAL_SUFFIX = ".partial"
RUNNING = "running"
EVENT_DTYPE = np.dtype([("time_s", "f8"), ("kind", "S24"), ("node", "i8"), ("reason", "S200")])
OBSTACLE_DTYPE = np.dtype([
    ("time_s", "f8"), ("x", "f8"), ("y", "f8"), ("half_x", "f8"), ("half_y", "f8"), ("box", "i1"),
    ("vx", "f8"), ("vy", "f8"),
])
"""One perceived obstacle at one tick (the ``obstacles`` table)."""
_CHUNK = 256
SWMR_LIBVER = ("v110", "v110")
"""HDF5 format bounds of a streamed run log: SWMR writing needs at least the 1.10 format, and
capping it at 1.10 keeps the log readable by HDF5 1.10 tools."""
NAME_MAX_BYTES = 255
"""Longest file name (bytes) of the common Linux, macOS and Windows file systems."""
_PARTIAL_HASH_CHARS = 12
NO_ARRIVAL = float("nan")
"""``arrival_s`` of a log in which no goal was reached (yet)."""


class RunLogWriter:
    """Stream the ticks and events of a run into ``path`` (see the module docstring).

    Parameters
    ----------
    path
        Final name of the log; ``path + ".partial"`` is written until :meth:`finish`.
    driver
        ``"sim"``, ``"mujoco"`` or ``"serial"``.
    config_yaml, inputs
        Provenance, as for every artifact.
    flush_every
        Ticks between flushes to disk.
    """

    def __init__(
        self,
        path: str | Path,
        *,
        driver: str,
        config_yaml: str,
        inputs: Sequence[InputRecord] = (),
        flush_every: int = 50,
    ) -> None:
        self.path = check_target(path)
        self.partial = partial_path(self.path)
        self._flush_every = max(int(flush_every), 1)
        self._ticks: list[tuple[float, np.ndarray, np.ndarray, int]] = []
        self._events: list[tuple[float, str, int, str]] = []
        self._obstacles: list[tuple[float, Obstacle]] = []
        self._count = 0
        if os.path.lexists(self.partial):
            raise ArtifactError(
                f"{self.partial}: exists — the log of another run (still running, or killed: see it with "
                "'ballbotnav inspect'); move or delete it, or write this run to another file"
            )
        try:
            self._file = h5py.File(self.partial, "w-", libver=SWMR_LIBVER)
        except FileExistsError:
            raise ArtifactError(f"{self.partial}: exists — another run is writing it") from None
        except OSError as exc:
            raise write_failure(self.path, exc) from None
        with self._faults():
            self._start(driver, config_yaml, inputs)

    def _start(self, driver: str, config_yaml: str, inputs: Sequence[InputRecord]) -> None:
        attrs = self._file.attrs
        attrs["kind"] = "run"
        attrs["schema_version"] = SCHEMA_VERSION
        attrs["ballbotnav_version"] = __version__
        attrs["created_utc"] = _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")
        attrs["config_yaml"] = config_yaml
        attrs["config_sha256"] = text_sha256(config_yaml)
        attrs["inputs"] = json.dumps([record.to_json() for record in inputs])
        attrs["outcome"] = RUNNING
        attrs["driver"] = driver
        attrs["message"] = ""
        attrs["arrival_s"] = NO_ARRIVAL
        self._datasets = {
            "t": self._create("t", (), "f8", "s", None),
            "state": self._create("state", (8,), "f8", "SI", FULL_COLUMNS),
            "lean_ref": self._create("lean_ref", (2,), "f8", "rad", ("roll", "pitch")),
            "policy": self._create("policy", (), "i8", "index", None),
        }
        self._event_set = self._file.create_dataset(
            "events", shape=(0,), maxshape=(None,), dtype=EVENT_DTYPE, chunks=(64,), fletcher32=True
        )
        self._event_set.attrs["units"] = "s, 1, index, 1 (fields time_s, kind, node, reason)"
        self._obstacle_set = self._file.create_dataset(
            "obstacles", shape=(0,), maxshape=(None,), dtype=OBSTACLE_DTYPE, chunks=(64,), fletcher32=True
        )
        self._obstacle_set.attrs["units"] = "s, m, m, m, m, 1, m/s, m/s (fields time_s, x, y, half_x, half_y, box, vx, vy)"
        self._file.swmr_mode = True

    @contextlib.contextmanager
    def _faults(self) -> Iterator[None]:
        """On a file-system fault: close the log, remove it and raise a one-line ArtifactError."""
        try:
            yield
        except (OSError, RuntimeError) as exc:
            self._discard()
            raise write_failure(self.path, exc) from None

    def _discard(self) -> None:
        # Emptying the file first frees the space HDF5 needs to close it cleanly on a full disk
        # (closing a file whose flush keeps failing crashes the library at exit).
        with contextlib.suppress(OSError):
            os.truncate(self.partial, 0)
        with contextlib.suppress(Exception):
            self._file.close()
        with contextlib.suppress(OSError):
            self.partial.unlink()

    def _create(self, name: str, tail: tuple[int, ...], dtype: str, units: str, columns: Sequence[str] | None) -> Any:
        dset = self._file.create_dataset(
            name, shape=(0, *tail), maxshape=(None, *tail), dtype=dtype, chunks=(_CHUNK, *tail), fletcher32=True
        )
        dset.attrs["units"] = units
        if columns is not None:
            dset.attrs["columns"] = json.dumps(list(columns))
        return dset

    def tick(
        self, time_s: float, state: np.ndarray, lean_ref: np.ndarray, policy: int, obstacles: Sequence[Obstacle] = ()
    ) -> None:
        """Record one tick (and the dynamic obstacles perceived at it)."""
        self._ticks.append((float(time_s), np.asarray(state, dtype=float), np.asarray(lean_ref, dtype=float), int(policy)))
        self._obstacles.extend((float(time_s), obstacle) for obstacle in obstacles)
        if len(self._ticks) >= self._flush_every:
            self.flush()

    def event(self, time_s: float, kind: str, node: int, reason: str) -> None:
        """Record one supervisor event."""
        self._events.append((float(time_s), kind, int(node), reason))

    def flush(self) -> None:
        """Append what is buffered and flush it to disk.

        Raises
        ------
        ArtifactError
            On a file-system fault (disk full, I/O error, ...); the log is
            removed, the run's previous ``NAME`` is left as it was.
        """
        with self._faults():
            self._flush()

    def _flush(self) -> None:
        if self._ticks:
            n = len(self._ticks)
            start = self._count
            columns = {
                "t": np.array([r[0] for r in self._ticks]),
                "state": np.stack([r[1] for r in self._ticks]),
                "lean_ref": np.stack([r[2] for r in self._ticks]),
                "policy": np.array([r[3] for r in self._ticks], dtype=np.int64),
            }
            for name, values in columns.items():
                dset = self._datasets[name]
                dset.resize(start + n, axis=0)
                dset[start : start + n] = values
            self._count += n
            self._ticks.clear()
        if self._events:
            rows = np.array(
                [(t, k.encode()[:24], n, r.encode("utf-8")[:200]) for t, k, n, r in self._events], dtype=EVENT_DTYPE
            )
            start = self._event_set.shape[0]
            self._event_set.resize(start + rows.size, axis=0)
            self._event_set[start:] = rows
            self._events.clear()
        if self._obstacles:
            rows = np.array(
                [(t, *o.center, *o.half_size, int(o.box), *o.velocity) for t, o in self._obstacles], dtype=OBSTACLE_DTYPE
            )
            start = self._obstacle_set.shape[0]
            self._obstacle_set.resize(start + rows.size, axis=0)
            self._obstacle_set[start:] = rows
            self._obstacles.clear()
        self._file.flush()

    def finish(self, outcome: str, message: str = "", **attrs: Any) -> Path:
        """Record the outcome, close the log and rename it to its final name; returns that name.

        ``attrs`` are further root attributes, e.g. ``arrival_s`` (robot time from the first tick to the
        last goal's arrival; NaN, the default, when no goal was reached) and ``goals_reached``.
        """
        self.flush()
        with self._faults():
            self._file.close()
            self._file = h5py.File(self.partial, "r+", libver=SWMR_LIBVER)
            handle = self._file
            handle.attrs["outcome"] = outcome
            handle.attrs["message"] = message
            for key, value in attrs.items():
                handle.attrs[key] = value
            handle.close()
            with open(self.partial, "rb") as synced:
                os.fsync(synced.fileno())
            os.replace(self.partial, self.path)
        return self.path

    def abort(self) -> None:
        """Flush what there is and close, leaving the ``.partial`` log (outcome ``running``) readable."""
        with contextlib.suppress(Exception):
            self.flush()
        with contextlib.suppress(Exception):
            self._file.close()


def partial_path(path: Path) -> Path:
    """Where the log of ``path`` is streamed: ``NAME.partial``, shortened if that name would be too long.

    A ``NAME`` too long to take the suffix keeps its first characters and a
    hash of the whole name: ``NAM~HASH.partial``.
    """
    name = path.name
    if len((name + PARTIAL_SUFFIX).encode("utf-8", "surrogateescape")) <= NAME_MAX_BYTES:
        return path.with_name(name + PARTIAL_SUFFIX)
    digest = hashlib.sha256(name.encode("utf-8", "surrogateescape")).hexdigest()[:_PARTIAL_HASH_CHARS]
    keep = NAME_MAX_BYTES - len(PARTIAL_SUFFIX) - len(digest) - 1
    head = name.encode("utf-8", "surrogateescape")[:keep].decode("utf-8", "ignore")
    return path.with_name(f"{head}~{digest}{PARTIAL_SUFFIX}")


@fields.reader
def read_events(artifact: Artifact) -> list[tuple[float, str, int, str]]:
    """The events table of an open ``run`` artifact as (time, kind, node, reason) rows."""
    table = artifact.read("events")
    return [
        (float(row["time_s"]), row["kind"].decode(), int(row["node"]), row["reason"].decode("utf-8", "replace"))
        for row in table
    ]


@dataclasses.dataclass(frozen=True, eq=False)
class RunLog:
    """A run read back from a ``run`` artifact (plots accept it like a live run result).

    Attributes
    ----------
    t, state, lean_ref, policy
        As in docs/artifacts.md.
    events : EventRows
        Columns ``time_s``, ``kind``, ``node``, ``reason``.
    outcome, driver, message : str
    arrival_s : float
        Robot time from the first tick to the last goal's arrival (s); NaN if no goal was reached, or
        the log predates the attribute.
    obstacles : ObstacleLog
        The dynamic obstacles the robot perceived, per tick (empty: none, or a log without the table).
    """

    t: np.ndarray
    state: np.ndarray
    lean_ref: np.ndarray
    policy: np.ndarray
    events: EventRows
    outcome: str
    driver: str
    message: str
    arrival_s: float = NO_ARRIVAL
    obstacles: ObstacleLog = dataclasses.field(default_factory=lambda: ObstacleLog.collect(()))


@dataclasses.dataclass(frozen=True, eq=False)
class EventRows:
    """The events table as aligned columns."""

    time_s: np.ndarray
    kind: tuple[str, ...]
    node: np.ndarray
    reason: tuple[str, ...]


@fields.reader
def read_run(artifact: Artifact) -> RunLog:
    """The :class:`RunLog` of an open ``run`` artifact (complete or ``.partial``)."""
    rows = read_events(artifact)
    events = EventRows(
        time_s=np.array([r[0] for r in rows], dtype=float),
        kind=tuple(r[1] for r in rows),
        node=np.array([r[2] for r in rows], dtype=np.int64),
        reason=tuple(r[3] for r in rows),
    )
    attrs = artifact.attrs("/")
    return RunLog(
        t=artifact.read("t"),
        state=artifact.read("state"),
        lean_ref=artifact.read("lean_ref"),
        policy=artifact.read("policy"),
        events=events,
        outcome=str(attrs.get("outcome", RUNNING)),
        driver=str(attrs.get("driver", "")),
        message=str(attrs.get("message", "")),
        arrival_s=_float_attr(attrs.get("arrival_s", NO_ARRIVAL)),
        obstacles=read_obstacles(artifact),
    )


@fields.reader
def read_obstacles(artifact: Artifact) -> ObstacleLog:
    """The perceived obstacles of an open ``run`` artifact (empty for a log without the table)."""
    if not artifact.has("obstacles"):
        return ObstacleLog.collect(())
    table = artifact.read("obstacles")
    names = OBSTACLE_DTYPE.names or ()
    if table.dtype.names is None or any(name not in table.dtype.names for name in names):
        raise ArtifactError(f"{artifact.path}: 'obstacles' must have the fields {', '.join(names)}")
    for name in names:
        fields.finite(artifact.path, f"obstacles/{name}", np.asarray(table[name], dtype=float))
    half = np.stack([table["half_x"], table["half_y"]], axis=-1).astype(float)
    if np.any(half <= 0.0):
        raise ArtifactError(f"{artifact.path}: 'obstacles' holds a size <= 0")
    if np.any(np.diff(np.asarray(table["time_s"], dtype=float)) < 0.0):
        raise ArtifactError(f"{artifact.path}: 'obstacles' rows are not in time order")
    return ObstacleLog(
        time_s=table["time_s"],
        center=np.stack([table["x"], table["y"]], axis=-1),
        half_size=half,
        box=table["box"].astype(bool),
        velocity=np.stack([table["vx"], table["vy"]], axis=-1),
    )


def _float_attr(value: Any) -> float:
    """A scalar float attribute; NaN when it is not one (the audit reports that)."""
    try:
        return float(np.asarray(value, dtype=float).reshape(()))
    except (TypeError, ValueError):
        return NO_ARRIVAL
