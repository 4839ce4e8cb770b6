"""A run as CSV: one row per tick, one column per quantity (PlotJuggler, spreadsheets, pandas).

The columns (:data:`COLUMNS`, documented in docs/export.md) are the run log's
arrays with their units in the names, then what the export derives: the
active node's name, its timer τ and the planned reference ``c(τ)``, and the
supervisor events that fell on the tick. A cell with no value (the reference
while balancing) is empty. Numbers are written in Python's shortest
round-trip form, so :func:`read_csv` gives back exactly what was written.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from ballbotnav.export.series import RunSeries

COLUMNS: tuple[str, ...] = (
    "t_s",
    "x_m", "y_m", "vx_m_s", "vy_m_s",
    "roll_rad", "pitch_rad", "roll_rate_rad_s", "pitch_rate_rad_s",
    "lean_ref_roll_rad", "lean_ref_pitch_rad",
    "node", "node_name", "node_time_s",
    "ref_x_m", "ref_y_m", "ref_vx_m_s", "ref_vy_m_s",
    "events",
)
"""The header row, in order."""

TEXT_COLUMNS = ("node_name", "events")
"""Columns that hold text; every other holds a number (``node``: an integer index, -1 while balancing)."""

EVENT_SEPARATOR = ";"
"""Between the kinds of several events on one tick."""


def _number(value: float) -> str:
    return "" if not math.isfinite(value) else repr(float(value))


def rows(series: RunSeries) -> list[list[str]]:
    """The data rows of ``series`` as text cells, in :data:`COLUMNS` order."""
    events = series.events_by_tick()
    out = []
    for i in range(len(series)):
        kinds = EVENT_SEPARATOR.join(series.event_kind[e] for e in events[i])
        numbers = [series.t[i], *series.state[i], *series.lean_ref[i]]
        out.append([
            *(_number(v) for v in numbers),
            str(int(series.policy[i])),
            series.node_names[i],
            _number(series.timer[i]),
            *(_number(v) for v in series.reference[i]),
            kinds,
        ])
    return out


def write_csv(target: Path, series: RunSeries) -> int:
    """Write ``series`` to ``target`` (header row, then one row per tick); returns the number of data rows."""
    data = rows(series)
    with open(target, "w", newline="", encoding="utf-8") as stream:
        writer = csv.writer(stream, lineterminator="\n")
        writer.writerow(COLUMNS)
        writer.writerows(data)
    return len(data)


def read_csv(path: Path) -> dict[str, np.ndarray]:
    """Read an exported CSV back: numeric columns as float arrays (NaN for empty cells), text as str arrays.

    Raises
    ------
    ValueError
        If the header is not :data:`COLUMNS`.
    """
    with open(path, newline="", encoding="utf-8") as stream:
        table = list(csv.reader(stream))
    if not table or tuple(table[0]) != COLUMNS:
        raise ValueError(f"{path}: the header is not that of a ballbotnav run export")
    body = table[1:]
    out: dict[str, np.ndarray] = {}
    for index, name in enumerate(COLUMNS):
        cells = [row[index] for row in body]
        if name in TEXT_COLUMNS:
            out[name] = np.array(cells, dtype=str)
        else:
            out[name] = np.array([float(c) if c else math.nan for c in cells], dtype=float)
    return out
