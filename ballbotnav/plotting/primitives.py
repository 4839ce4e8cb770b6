"""Motion primitives in position space (the paper's Fig. 3a)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.ticker import MultipleLocator

from ballbotnav.plotting.axes import (
    TRIM_COLOR,
    figure_and_axes,
    label_plane,
    new_figure,
)
from ballbotnav.plotting.style import (
    LABEL_SIZE,
    LEGEND_SIZE,
    OKABE_ITO,
    SERIES_COLORS,
    legend_outside,
    set_title,
    styled,
)
from ballbotnav.policies.policy import turn_states
from ballbotnav.primitives.primitive import PrimitiveSet

_ROTATION_STYLES = ("-", "--", "-.", ":")
"""Line style of each quarter turn when every rotation is drawn."""

FAMILIES = (
    ("move", "move (rest to rest)"),
    ("start", "start (rest to cruise)"),
    ("stop", "stop (cruise to rest)"),
    ("speed", "speed up / slow down"),
    ("slow", "speed up / slow down"),
    ("turn", "turn"),
    ("bend", "bend (x/y to diagonal)"),
    ("uturn", "U-turn"),
    ("lane", "lane change"),
    ("bridge", "bridge (rest to rest, d/2 to d/16)"),
)
"""Maneuver family of a primitive by its name's first word, and the family's legend label."""

OTHER_FAMILY = "other maneuver"
"""Legend label of maneuvers whose name starts with no known family word."""

_FAMILY_COLORS = (
    OKABE_ITO["orange"], OKABE_ITO["green"], OKABE_ITO["vermillion"], OKABE_ITO["purple"],
    OKABE_ITO["sky_blue"], OKABE_ITO["yellow"], "0.45", OKABE_ITO["black"], "#8C564B",
)
"""Colours of the maneuver families in order of first appearance (trims are blue)."""

STRAIGHT_TOL_M = 0.01
"""A family of straight one-step primitives (start, stop, speed change) runs under the trims; the legend says so."""

PRIMITIVES_FIGSIZE = (11.5, 5.4)
"""Size (in) of the primitives figure: a wide map and the family legend."""

START_MARKER_SIZE = 9.0
END_MARKER_SIZE = 5.5
"""Marker sizes (pt) of the common start and of the end points."""


def family(name: str) -> str:
    """The legend label of a maneuver's family, from the first word of its name (see :data:`FAMILIES`)."""
    first = name.split("_", 1)[0]
    return next((label for word, label in FAMILIES if word == first), OTHER_FAMILY)


@styled
def plot_primitives(
    primitives: PrimitiveSet,
    *,
    rotations: bool | Sequence[int] = False,
    names: Sequence[str] | None = None,
    desired: bool = False,
    grid: bool = True,
    ax: Axes | None = None,
) -> Figure:
    """Every primitive's XY path, trims and maneuvers distinguished.

    Each primitive is one line from its start (black dot, the origin) to its
    end (white square); trims are blue and dashed, maneuvers solid and
    coloured by family (:func:`family`: move, start, stop, turn, ...). The rest trim,
    which does not move, shows as a start marker at the origin. The grid
    lines are spaced by the distance parameter d, so the ends of every
    primitive fall on grid crossings.

    Parameters
    ----------
    primitives
        The primitive set M(d) (first quadrant).
    rotations
        False: only the designed orientation; True: all four quarter turns
        (the library's orientations); or a sequence of quarter turns (0..3).
        Turned copies share the colour and differ in line style.
    names
        Only these primitives (in this order); None: all.
    desired
        Also draw each desired (nonic) position path, dotted.
    grid
        Grid lines at multiples of d.
    ax
        Axes to draw into; None: a new figure.

    Returns
    -------
    Figure
        One line per (primitive, turn), plus one per desired path, then the
        end markers and the start markers (one line each).
    """
    figure, ax = figure_and_axes(ax, PRIMITIVES_FIGSIZE)
    turns = _turns(rotations)
    selected = primitives.primitives if names is None else tuple(primitives[n] for n in names)
    d = float(primitives.distance_parameter_m)
    families = list(dict.fromkeys(family(p.name) for p in selected if not p.is_trim))
    colors = {label: _FAMILY_COLORS[i % len(_FAMILY_COLORS)] for i, label in enumerate(families)}
    starts, ends, overshoot = [], [], 0.0
    for primitive in selected:
        color = TRIM_COLOR if primitive.is_trim else colors[family(primitive.name)]
        base_style = "--" if primitive.is_trim else "-"
        for turn in turns:
            position = turn_states(primitive.position, turn)
            style = base_style if len(turns) == 1 else _ROTATION_STYLES[turn]
            # Trims on top: a moving trim runs along the straight maneuvers.
            ax.plot(position[:, 0], position[:, 1], style, color=color, linewidth=2.4 if primitive.is_trim else 1.4,
                    zorder=2.5 if primitive.is_trim else 2)
            starts.append(position[0, :2])
            ends.append(position[-1, :2])
            overshoot = max(overshoot, float(np.max(np.linalg.norm(position[:, :2] - position[-1, :2], axis=1)
                                                    - np.linalg.norm(position[0, :2] - position[-1, :2]))))
            if desired:
                planned = turn_states(np.hstack([primitive.desired, np.zeros_like(primitive.desired)]), turn)
                ax.plot(planned[:, 0], planned[:, 1], ":", color="0.35", linewidth=0.9, zorder=1)
    if starts:
        start_xy = np.unique(np.round(np.asarray(starts), 9), axis=0)
        end_xy = np.unique(np.round(np.asarray(ends), 9), axis=0)
        # Ends below, starts on top: every primitive starts at the origin, where rest also ends.
        ax.plot(end_xy[:, 0], end_xy[:, 1], "s", markersize=END_MARKER_SIZE, markerfacecolor="white",
                markeredgecolor="k", linestyle="", zorder=4)
        ax.plot(start_xy[:, 0], start_xy[:, 1], "o", markersize=START_MARKER_SIZE, color="k",
                markeredgecolor="white", linestyle="", zorder=5)
    label_plane(ax)
    if grid and d > 0.0:
        ax.xaxis.set_major_locator(MultipleLocator(d))
        ax.yaxis.set_major_locator(MultipleLocator(d))
        ax.grid(True, linewidth=0.6, alpha=0.7)
    counts = {label: sum(1 for p in selected if not p.is_trim and family(p.name) == label) for label in families}
    trims = sum(1 for p in selected if p.is_trim)
    single = len(turns) == 1
    handles = [Line2D([], [], color=TRIM_COLOR, linewidth=2.4, linestyle="--" if single else "-",
                      label=f"trim: rest, cruise ({trims})")]
    hidden = {label: all(_under_trims(p.position[:, :2], d) for p in selected
                         if not p.is_trim and family(p.name) == label) for label in families}
    handles += [Line2D([], [], color=colors[label], label=f"{label} ({counts[label]})"
                       + (", under the trims" if hidden[label] else "")) for label in families]
    handles += [
        Line2D([], [], color="k", marker="o", markersize=START_MARKER_SIZE, markeredgecolor="white", linestyle="",
               label="start (all at the origin)"),
        Line2D([], [], color="k", marker="s", markersize=END_MARKER_SIZE, markerfacecolor="white", linestyle="",
               label="end" + (f" (paths overshoot ≤ {100 * overshoot:.0f} cm, then settle)" if overshoot > 0.005
                              else "")),
    ]
    if not single:
        handles.extend(Line2D([], [], color="0.3", linestyle=_ROTATION_STYLES[t], label=f"turned {90 * t}°")
                       for t in turns)
    if desired:
        handles.append(Line2D([], [], color="0.35", linestyle=":", label="desired (nonic)"))
    legend_outside(ax, handles, title="ball path of each primitive")
    orientation = "" if len(turns) == 1 else f", {len(turns)} orientations"
    set_title(ax, f"Motion primitives M(d) on the grid of d = {d:g} m: {len(selected) - trims} maneuvers, "
                 f"{trims} trims{orientation}")
    return figure


FAMILY_PANEL_IN = 3.1
"""Width and height (in) of one family's panel in :func:`plot_primitive_families`."""
FAMILY_COLUMNS = 4
"""Panels per row of :func:`plot_primitive_families`."""
FAMILY_LEGEND_IN = 0.7
"""Height (in) below each panel for its legend of names."""
FAMILY_LEGEND_Y = -0.3
"""Top of a panel's legend, in axes coordinates (below the x label)."""


@styled
def plot_primitive_families(primitives: PrimitiveSet, *, columns: int = FAMILY_COLUMNS) -> Figure:
    """One panel per family (trims first, then each maneuver family), every primitive its own colour and name.

    The overview (:func:`plot_primitives`) draws every primitive over the
    others; here straight families (starts, stops, speed changes, bridges)
    no longer hide under the trims and each line is named in its panel's
    legend. The panels share their scale (the d grid) and limits.

    Parameters
    ----------
    primitives
        The primitive set M(d) (first quadrant).
    columns
        Panels per row.

    Returns
    -------
    Figure
        One axes per family, each with its legend below it.
    """
    d = float(primitives.distance_parameter_m)
    groups: dict[str, list] = {"trims (rest, cruise)": [p for p in primitives if p.is_trim]}
    for primitive in primitives:
        if not primitive.is_trim:
            groups.setdefault(family(primitive.name), []).append(primitive)
    groups = {label: members for label, members in groups.items() if members}
    xy = np.concatenate([p.position[:, :2] for p in primitives])
    margin = 0.25 * d
    lower, upper = xy.min(axis=0) - margin, xy.max(axis=0) + margin
    columns = max(1, min(int(columns), len(groups)))
    rows = -(-len(groups) // columns)
    figure = new_figure((FAMILY_PANEL_IN * columns, (FAMILY_PANEL_IN + FAMILY_LEGEND_IN) * rows))
    axes = np.atleast_1d(figure.subplots(rows, columns, squeeze=False)).reshape(-1)
    for ax, (label, members) in zip(axes, groups.items(), strict=False):
        handles = []
        for index, primitive in enumerate(members):
            color = SERIES_COLORS[index % len(SERIES_COLORS)]
            style = "--" if primitive.is_trim else "-"
            path = primitive.position[:, :2]
            ax.plot(path[:, 0], path[:, 1], style, color=color, linewidth=1.8)
            ax.plot(*path[-1], "s", markersize=END_MARKER_SIZE, markerfacecolor="white", markeredgecolor=color)
            handles.append(Line2D([], [], color=color, linestyle=style, label=primitive.name))
        ax.plot(0.0, 0.0, "o", color="k", markersize=START_MARKER_SIZE * 0.7, zorder=5)
        ax.set_xlim(lower[0], upper[0])
        ax.set_ylim(lower[1], upper[1])
        ax.set_aspect("equal")
        if d > 0.0:
            ax.xaxis.set_major_locator(MultipleLocator(d))
            ax.yaxis.set_major_locator(MultipleLocator(d))
            ax.grid(True, linewidth=0.5, alpha=0.6)
        label_plane(ax)
        ax.set_title(f"{label}: {len(members)}", fontsize=LABEL_SIZE)
        ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, FAMILY_LEGEND_Y), ncols=2,
                  borderaxespad=0.0, fontsize=LEGEND_SIZE - 1, handlelength=1.6, columnspacing=0.8)
    for ax in axes[len(groups):]:
        ax.set_visible(False)
    figure.suptitle(f"Motion primitives M(d) by family, d = {d:g} m: start ● at the origin, end □")
    return figure


def _under_trims(xy: np.ndarray, d: float) -> bool:
    """Whether a path is straight (within :data:`STRAIGHT_TOL_M`) and one grid step long: drawn under a trim."""
    chord = xy[-1] - xy[0]
    length = float(np.hypot(*chord))
    if length > np.sqrt(2.0) * d + STRAIGHT_TOL_M:
        return False
    if length == 0.0:
        return True
    offset = np.abs(chord[0] * (xy[:, 1] - xy[0, 1]) - chord[1] * (xy[:, 0] - xy[0, 0])) / length
    return bool(np.max(offset) <= STRAIGHT_TOL_M)


def _turns(rotations: bool | Sequence[int]) -> tuple[int, ...]:
    if rotations is True:
        return (0, 1, 2, 3)
    if rotations is False:
        return (0,)
    turns = tuple(int(t) for t in rotations)  # type: ignore[union-attr]
    if not turns or any(t not in (0, 1, 2, 3) for t in turns):
        raise ValueError(f"rotations must be quarter turns in 0..3, got {list(turns)}")
    return turns
