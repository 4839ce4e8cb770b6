"""The look shared by every figure of the package: palette, fonts, legends.

Colours are the Okabe–Ito palette, which stays distinguishable under the
common colour-vision deficiencies. Every public ``plot_*`` function draws
inside :func:`styled` (a :func:`matplotlib.rc_context` with
:data:`RC_STYLE`), so fonts and line widths are the same in every figure
without touching the global rcParams. Legends go outside the data area
(:func:`legend_outside`), never over the map.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence
from typing import Any, TypeVar

import matplotlib
from matplotlib.axes import Axes
from matplotlib.legend import Legend
from matplotlib.lines import Line2D

OKABE_ITO = {
    "black": "#000000",
    "orange": "#E69F00",
    "sky_blue": "#56B4E9",
    "green": "#009E73",
    "yellow": "#F0E442",
    "blue": "#0072B2",
    "vermillion": "#D55E00",
    "purple": "#CC79A7",
}
"""The eight colours of the Okabe–Ito colour-blind-safe palette."""

SERIES_COLORS = (
    OKABE_ITO["blue"], OKABE_ITO["orange"], OKABE_ITO["green"], OKABE_ITO["purple"],
    OKABE_ITO["sky_blue"], OKABE_ITO["vermillion"], OKABE_ITO["yellow"], OKABE_ITO["black"],
)
"""Colours cycled over the series (paths, runs, families) of one figure."""

OBSTACLE_COLOR = OKABE_ITO["purple"]
OBSTACLE_EDGE = "#6B2F57"
"""Dynamic obstacles: reddish purple with a darker edge (the map's static obstacles are black)."""

REFERENCE_COLOR = "0.35"
"""Planned (reference) trajectories: dark grey, dashed."""

APPROACH_COLOR = OKABE_ITO["vermillion"]
"""Approach moves (slow unverified moves toward a node)."""

FORCE_COLOR = OKABE_ITO["vermillion"]
"""External force (push, drag) arrows and time windows."""

TITLE_SIZE = 12.0
LABEL_SIZE = 10.5
TICK_SIZE = 9.0
LEGEND_SIZE = 8.5
"""Font sizes (pt) of titles, axis labels, tick labels and legends."""

RC_STYLE: dict[str, Any] = {
    "font.size": LABEL_SIZE,
    "axes.titlesize": TITLE_SIZE,
    "axes.labelsize": LABEL_SIZE,
    "xtick.labelsize": TICK_SIZE,
    "ytick.labelsize": TICK_SIZE,
    "legend.fontsize": LEGEND_SIZE,
    "legend.framealpha": 0.95,
    "axes.prop_cycle": matplotlib.cycler(color=SERIES_COLORS),
    "grid.linewidth": 0.4,
    "hatch.linewidth": 0.6,
    "grid.alpha": 0.5,
    "lines.linewidth": 1.5,
    "figure.facecolor": "white",
}
"""matplotlib settings in force while a figure of the package is drawn."""

MAP_FIGSIZE = (10.4, 6.4)
"""Size (in) of a map figure with its legend beside the map."""

TIME_FIGSIZE = (9.6, 4.2)
"""Size (in) of a time-series figure with its legend beside the plot."""

LEGEND_GAP = 0.02
"""Gap between the axes and a legend beside it (fraction of the axes width)."""

F = TypeVar("F", bound=Callable[..., Any])


def styled(function: F) -> F:
    """Decorator: run a plot function inside ``rc_context(RC_STYLE)``."""

    @functools.wraps(function)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        with matplotlib.rc_context(RC_STYLE):
            return function(*args, **kwargs)

    return wrapper  # type: ignore[return-value]


SECTION_GID = "legend-section"
"""Marks a legend entry that titles a section (:func:`sectioned`)."""


def sectioned(handles: Sequence[Any], starts: Sequence[tuple[int, str]]) -> list[Any]:
    """``handles`` in titled sections: ``starts`` gives (first index, title) of each, in order; empty ones are left out.

    The titles are entries without a symbol; :func:`legend_outside` sets them in bold.
    """
    bounds = [index for index, _ in starts] + [len(handles)]
    out: list[Any] = []
    for (first, title), end in zip(starts, bounds[1:], strict=True):
        if end > first:
            heading = Line2D([], [], linestyle="", marker="", label=title)
            heading.set_gid(SECTION_GID)
            out.append(heading)
            out.extend(handles[first:end])
    return out


def legend_outside(ax: Axes, handles: Sequence[Any], *, where: str = "right", title: str | None = None,
                   ncols: int = 1) -> Legend | None:
    """A legend beside the axes (``where`` = "right") or below it ("below"), outside the data area.

    Parameters
    ----------
    ax
        The axes whose artists the handles stand for.
    handles
        Legend handles (proxy artists with labels).
    where
        "right": upper left corner just right of the axes; "below": centred under the x label.
    title
        Legend title.
    ncols
        Columns of entries.

    Returns
    -------
    Legend or None
        None if there are no handles.
    """
    if not handles:
        return None
    # A map (equal aspect) shrinks inside its slot: keep it at the slot's left, so the legend beside it fits.
    ax.set_anchor("W" if where == "right" else "N")
    if where == "below":
        legend = ax.legend(handles=list(handles), loc="upper center", bbox_to_anchor=(0.5, -0.16),
                           ncols=ncols, title=title, borderaxespad=0.0)
    else:
        legend = ax.legend(handles=list(handles), loc="upper left", bbox_to_anchor=(1.0 + LEGEND_GAP, 1.0),
                           ncols=ncols, title=title, borderaxespad=0.0)
    for handle, text in zip(handles, legend.get_texts(), strict=True):
        if isinstance(handle, Line2D) and handle.get_gid() == SECTION_GID:
            text.set_fontweight("bold")
    return legend



def set_title(ax: Axes, text: str) -> None:
    """The axes' (centre) title, aligned with the axes' left edge so a long title runs over the legend, not off the page."""
    ax.set_title(text, fontsize=TITLE_SIZE)
    ax.title.set_horizontalalignment("left")
    ax.title.set_x(0.0)
