"""Figures, axes and labels shared by every plot of the package.

Library code never touches pyplot's global state: figures are made as
:class:`matplotlib.figure.Figure` objects with an Agg canvas attached, so they
render and save headless, and they are garbage-collected like any object.
A plot function given an existing ``ax`` draws into it and returns its figure.
"""

from __future__ import annotations

import math

from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ballbotnav.plotting.style import OKABE_ITO, SERIES_COLORS

X_LABEL = "x [m]"
Y_LABEL = "y [m]"
TIME_LABEL = "t [s]"
ANGLE_LABEL = "angle [deg]"

COST_UNITS = {"time": "s", "distance": "m"}
"""Unit of a plan tree's cost-to-go per criterion."""

TRIM_COLOR = OKABE_ITO["blue"]
MANEUVER_COLOR = OKABE_ITO["orange"]
START_COLOR = OKABE_ITO["green"]
GOAL_COLOR = OKABE_ITO["vermillion"]
PATH_COLORS = SERIES_COLORS
"""Colours cycled over the paths and runs of one figure (Okabe–Ito)."""

ORIENTATION_MARKERS = (">", "^", "<", "v")
"""Scatter marker of each heading 0°, 90°, 180°, 270° (quarter turns 0..3)."""


def new_figure(
    figsize: tuple[float, float] = (6.4, 5.6), *, dpi: float = 100.0, layout: str | None = "constrained"
) -> Figure:
    """A detached figure with an Agg canvas (no pyplot, no global state).

    Parameters
    ----------
    figsize
        Width and height (in).
    dpi
        Resolution used on screen and as the default when saving.
    layout
        Layout engine ("constrained", "tight" or None).
    """
    figure = Figure(figsize=figsize, dpi=dpi, layout=layout)
    FigureCanvasAgg(figure)
    return figure


def figure_and_axes(ax: Axes | None, figsize: tuple[float, float] = (6.4, 5.6)) -> tuple[Figure, Axes]:
    """The figure of ``ax``, or a new figure with one axes if ``ax`` is None."""
    if ax is not None:
        return root_figure(ax), ax
    figure = new_figure(figsize)
    return figure, figure.add_subplot()


def root_figure(ax: Axes) -> Figure:
    """The top-level figure of ``ax`` (through any subfigures)."""
    figure = ax.figure
    for _ in range(64):
        if isinstance(figure, Figure):
            return figure
        figure = getattr(figure, "figure", None)
    raise ValueError("ax does not belong to a matplotlib Figure")


def label_plane(ax: Axes) -> None:
    """x [m], y [m] labels, equal aspect and a light grid: the look of every map plot."""
    ax.set_xlabel(X_LABEL)
    ax.set_ylabel(Y_LABEL)
    ax.set_aspect("equal", adjustable="box")
    ax.grid(True, linewidth=0.4, alpha=0.5)


def path_color(index: int) -> str:
    """The ``index``-th colour of :data:`PATH_COLORS` (cycled)."""
    return PATH_COLORS[index % len(PATH_COLORS)]


def format_xy(x: float, y: float) -> str:
    """``(x, y)`` with at most three decimals, for titles and legends."""
    return f"({_short(x)}, {_short(y)})"


def _short(value: float) -> str:
    if not math.isfinite(value):
        return str(value)
    text = f"{value:.3f}".rstrip("0").rstrip(".")
    return "0" if text in ("-0", "") else text
