"""XY projection of one motion policy's domains (the paper's Fig. 3b)."""

from __future__ import annotations

import numpy as np
from matplotlib.axes import Axes
from matplotlib.collections import PolyCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch, Polygon

from ballbotnav.plotting.axes import (
    GOAL_COLOR,
    START_COLOR,
    figure_and_axes,
    label_plane,
)
from ballbotnav.plotting.shadows import policy_shadows, sample_times
from ballbotnav.plotting.style import (
    MAP_FIGSIZE,
    OKABE_ITO,
    legend_outside,
    set_title,
    styled,
)
from ballbotnav.policies.policy import Policy

SWEEP_SHADOWS = 60
"""Shadows of D(t) drawn (faintly) to show the overall domain D = ∪ D(t)."""


DOMAIN_COLOR = OKABE_ITO["blue"]
"""Shadows of D(t) and of the overall domain."""


def format_times(times: np.ndarray) -> str:
    """``t = 0, 0.9, 1.8 s``: sample times for a legend, at most two decimals."""
    return "t = " + ", ".join(f"{value:.2f}".rstrip("0").rstrip(".") for value in np.asarray(times, dtype=float)) + " s"


@styled
def plot_policy_domains(
    policy: Policy,
    *,
    times: int | np.ndarray = 5,
    outer: bool = True,
    swept: bool = True,
    ax: Axes | None = None,
) -> Figure:
    """XY shadows of ``D(t)`` and ``D'(t)`` of one policy, with its centre path.

    Draws, from back to front: the overall domain ``D = ∪ D(t)`` as a faint
    fill (many shadows); the shadows of ``D'(t)`` (dashed, grey) and of
    ``D(t)`` (solid, blue) at the chosen times; the start domain ``S = D(0)``
    (green) and the goal domain ``G = D(t_f)`` (red) filled; and the centre
    path ``c(t)`` with its start and end.

    Parameters
    ----------
    policy
        A palette policy or a placed library instance.
    times
        Number of times spread evenly over ``[0, t_f]`` (ends included), or
        the times themselves (s).
    outer
        Draw ``D'(t)`` at the same times.
    swept
        Draw the overall domain D as a faint fill.
    ax
        Axes to draw into; None: a new figure.

    Returns
    -------
    Figure
        Collections: the sweep (if ``swept``), ``D(t)`` and ``D'(t)`` (if
        ``outer``); patches: S and G; lines: the centre path.
    """
    figure, ax = figure_and_axes(ax, MAP_FIGSIZE)
    at = sample_times(policy.duration_s, times) if np.ndim(times) == 0 else np.asarray(times, dtype=float)
    if swept:
        sweep = policy_shadows(policy, sample_times(policy.duration_s, SWEEP_SHADOWS))
        ax.add_collection(
            PolyCollection(sweep, facecolor=DOMAIN_COLOR, edgecolor="none", alpha=0.06, zorder=1), autolim=True
        )
    if outer:
        ax.add_collection(
            PolyCollection(
                policy_shadows(policy, at, outer=True), facecolor="none", edgecolor="0.45",
                linestyle="--", linewidth=0.9, zorder=2,
            ),
            autolim=True,
        )
    ax.add_collection(
        PolyCollection(policy_shadows(policy, at), facecolor="none", edgecolor=DOMAIN_COLOR, linewidth=1.1, zorder=3),
        autolim=True,
    )
    start, goal = policy_shadows(policy, [0.0, policy.duration_s])
    ax.add_patch(Polygon(start, closed=True, facecolor=START_COLOR, edgecolor=START_COLOR, alpha=0.3, zorder=4))
    ax.add_patch(Polygon(goal, closed=True, facecolor=GOAL_COLOR, edgecolor=GOAL_COLOR, alpha=0.3, zorder=4))
    center = policy.center
    ax.plot(center[:, 0], center[:, 1], "-", color="k", linewidth=1.2, zorder=5)
    ax.plot(center[[0], 0], center[[0], 1], "o", color="k", markersize=4, zorder=6)
    ax.plot(center[[-1], 0], center[[-1], 1], "s", color="k", markersize=4, markerfacecolor="white", zorder=6)
    ax.autoscale_view()
    label_plane(ax)
    handles = [
        Line2D([], [], color=DOMAIN_COLOR, label=f"D(t) at {format_times(at)}"),
        Patch(facecolor=START_COLOR, alpha=0.3, label="start domain S = D(0)"),
        Patch(facecolor=GOAL_COLOR, alpha=0.3, label="goal domain G = D(t_f)"),
        Line2D([], [], color="k", label="centre c(t)"),
    ]
    if outer:
        handles.insert(1, Line2D([], [], color="0.45", linestyle="--", label="outer bound D'(t), same times"))
    if swept:
        handles.append(Patch(facecolor=DOMAIN_COLOR, alpha=0.15, label="overall domain D = ∪ D(t)"))
    handles.append(Line2D([], [], color="k", marker="o", markersize=4, linestyle="", label="c(0)"))
    handles.append(Line2D([], [], color="k", marker="s", markersize=4, markerfacecolor="white", linestyle="",
                          label=f"c(t_f), t_f = {policy.duration_s:g} s"))
    legend_outside(ax, handles, title="XY projections (position part)")
    set_title(ax, f"Domains of the policy '{policy.name}' ({policy.role}) over its {policy.duration_s:g} s")
    return figure
