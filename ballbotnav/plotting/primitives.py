"""Motion primitives in position space (the paper's Fig. 3a)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.ticker import MultipleLocator

from ballbotnav.plotting.axes import MANEUVER_COLOR, TRIM_COLOR, figure_and_axes, label_plane
from ballbotnav.policies.policy import turn_states
from ballbotnav.primitives.primitive import PrimitiveSet

_ROTATION_STYLES = ("-", "--", "-.", ":")
"""Line style of each quarter turn when every rotation is drawn."""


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

    Each primitive is one line from its start (circle) to its end (square);
    trims are blue and dashed, maneuvers orange and solid. The rest trim,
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
        One line per (primitive, turn), plus one per desired path.
    """
    figure, ax = figure_and_axes(ax)
    turns = _turns(rotations)
    selected = primitives.primitives if names is None else tuple(primitives[n] for n in names)
    d = float(primitives.distance_parameter_m)
    starts, ends = [], []
    for primitive in selected:
        color = TRIM_COLOR if primitive.is_trim else MANEUVER_COLOR
        base_style = "--" if primitive.is_trim else "-"
        for turn in turns:
            position = turn_states(primitive.position, turn)
            style = base_style if len(turns) == 1 else _ROTATION_STYLES[turn]
            # Trims on top: a moving trim runs along the straight maneuvers.
            ax.plot(position[:, 0], position[:, 1], style, color=color, linewidth=2.0 if primitive.is_trim else 1.4,
                    zorder=2.5 if primitive.is_trim else 2)
            starts.append(position[0, :2])
            ends.append(position[-1, :2])
            if desired:
                planned = turn_states(np.hstack([primitive.desired, np.zeros_like(primitive.desired)]), turn)
                ax.plot(planned[:, 0], planned[:, 1], ":", color="0.35", linewidth=0.9, zorder=1)
    if starts:
        start_xy, end_xy = np.asarray(starts), np.asarray(ends)
        ax.scatter(start_xy[:, 0], start_xy[:, 1], marker="o", s=36, color="k", zorder=3)
        ax.scatter(end_xy[:, 0], end_xy[:, 1], marker="s", s=22, facecolor="white", edgecolor="k", zorder=3)
    label_plane(ax)
    if grid and d > 0.0:
        ax.xaxis.set_major_locator(MultipleLocator(d))
        ax.yaxis.set_major_locator(MultipleLocator(d))
        ax.grid(True, linewidth=0.6, alpha=0.7)
    trims = sum(1 for p in selected if p.is_trim)
    single = len(turns) == 1
    handles = [
        Line2D([], [], color=TRIM_COLOR, linestyle="--" if single else "-", label=f"trim ({trims})"),
        Line2D([], [], color=MANEUVER_COLOR, label=f"maneuver ({len(selected) - trims})"),
        Line2D([], [], color="k", marker="o", linestyle="", label="start"),
        Line2D([], [], color="k", marker="s", markerfacecolor="white", linestyle="", label="end"),
    ]
    if not single:
        handles.extend(Line2D([], [], color="0.3", linestyle=_ROTATION_STYLES[t], label=f"turned {90 * t}°")
                       for t in turns)
    if desired:
        handles.append(Line2D([], [], color="0.35", linestyle=":", label="desired (nonic)"))
    ax.legend(handles=handles, loc="best", fontsize="small")
    orientation = "" if len(turns) == 1 else f", {len(turns)} orientations"
    ax.set_title(f"Motion primitives M(d), d = {d:g} m: {len(selected)} primitives{orientation}")
    return figure


def _turns(rotations: bool | Sequence[int]) -> tuple[int, ...]:
    if rotations is True:
        return (0, 1, 2, 3)
    if rotations is False:
        return (0,)
    turns = tuple(int(t) for t in rotations)  # type: ignore[union-attr]
    if not turns or any(t not in (0, 1, 2, 3) for t in turns):
        raise ValueError(f"rotations must be quarter turns in 0..3, got {list(turns)}")
    return turns
