"""Body angles of a run over time (the paper's Figs. 6 and 9)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from matplotlib.axes import Axes
from matplotlib.colors import to_rgb
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from ballbotnav.model.params import BallbotParams
from ballbotnav.plotting.axes import ANGLE_LABEL, TIME_LABEL, figure_and_axes
from ballbotnav.plotting.run_data import ForceLike, RunArrays, RunLike, mask_intervals
from ballbotnav.plotting.style import (
    APPROACH_COLOR,
    FORCE_COLOR,
    OKABE_ITO,
    TIME_FIGSIZE,
    legend_outside,
    set_title,
    styled,
)

ROLL_COLOR = OKABE_ITO["blue"]
PITCH_COLOR = OKABE_ITO["orange"]
LIMIT_COLOR = "0.2"
BALANCING_SHADE = "0.82"

HANDOVER_TICK = (0.0, 0.04)
"""Handovers are short ticks on the lower edge of the plot (axes fraction), not lines across the data."""


@styled
def plot_body_angles(
    run: RunLike,
    *,
    lean_reference: bool = True,
    policy_changes: bool = True,
    balancing: bool = True,
    lean_limits: bool = True,
    forces: Sequence[ForceLike] = (),
    params: BallbotParams | None = None,
    ax: Axes | None = None,
) -> Figure:
    """Roll and pitch (deg) of a run against time, with the lean reference and the lean limits.

    Roll (lean towards +y) is blue, pitch (lean towards +x) orange; the lean
    reference the supervisor sent is dashed in the same colours. Short ticks
    on the lower edge mark the ticks where the active policy changed, grey
    bands the stretches spent balancing with no policy, vermillion hatched
    bands approach moves, and vermillion bands the windows of external forces.
    Horizontal lines mark the planned lean limit of the primitives (dotted)
    and the balancing controller's limit (dash-dotted).

    Parameters
    ----------
    run
        A run-like object (:class:`~ballbotnav.plotting.run_data.RunLike`).
    lean_reference
        Draw the lean reference.
    policy_changes
        Ticks at policy changes (one line collection).
    balancing
        Shade the balancing stretches (and approach moves).
    lean_limits
        Draw ± the primitive and balancing lean limits.
    forces
        External forces whose time windows are shaded.
    params
        Model parameters with the lean limits; None: the defaults.
    ax
        Axes to draw into; None: a new figure.

    Returns
    -------
    Figure
        Lines: roll, pitch, (if ``lean_reference``) their references, then
        (if ``lean_limits``) the limit lines; collections: the policy-change
        ticks; patches: balancing, approach and force bands.
    """
    figure, ax = figure_and_axes(ax, TIME_FIGSIZE)
    data = RunArrays.of(run)
    t = data.t
    roll, pitch = np.degrees(data.state[:, 4]), np.degrees(data.state[:, 5])
    ax.plot(t, roll, color=ROLL_COLOR, linewidth=1.3)
    ax.plot(t, pitch, color=PITCH_COLOR, linewidth=1.3)
    handles: list = [
        Line2D([], [], color=ROLL_COLOR, label="roll (lean toward +y)"),
        Line2D([], [], color=PITCH_COLOR, label="pitch (lean toward +x)"),
    ]
    if lean_reference:
        reference = np.degrees(data.lean_ref)
        ax.plot(t, reference[:, 0], "--", color=ROLL_COLOR, linewidth=1.0, alpha=0.9)
        ax.plot(t, reference[:, 1], "--", color=PITCH_COLOR, linewidth=1.0, alpha=0.9)
        handles.append(Line2D([], [], color="0.3", linestyle="--", label="lean reference (same colours)"))
    if lean_limits:
        model = params or BallbotParams()
        for limit, style, label in ((model.primitive_lean_limit_deg, ":", "primitives' planned lean limit"),
                                    (model.balancing_lean_limit_deg, "-.", "balancing controller's lean limit")):
            for sign in (1.0, -1.0):
                ax.axhline(sign * limit, color=LIMIT_COLOR, linestyle=style, linewidth=1.0, zorder=1)
            handles.append(Line2D([], [], color=LIMIT_COLOR, linestyle=style, label=f"± {limit:g}°: {label}"))
    changes = data.policy_changes()
    if policy_changes and changes.size:
        ax.vlines(changes, *HANDOVER_TICK, transform=ax.get_xaxis_transform(), colors="0.25", linewidth=0.9,
                  zorder=2)
        handles.append(Line2D([], [], color="0.25", marker="|", linestyle="", markersize=8,
                              label=f"policy change ({changes.size}), ticks at the bottom"))
    if balancing:
        approach = data.approaching()
        intervals = mask_intervals(t, (data.policy < 0) & ~approach)
        for start, end in intervals:
            ax.axvspan(start, max(end, start + 1e-9), color=BALANCING_SHADE, alpha=0.7, zorder=0)
        if intervals:
            handles.append(Patch(color=BALANCING_SHADE, alpha=0.7, label="balancing, no policy"))
        moves = mask_intervals(t, approach)
        for start, end in moves:
            ax.axvspan(start, max(end, start + 1e-9), facecolor="none", edgecolor=(*to_rgb(APPROACH_COLOR), 0.45),
                       hatch="//", linewidth=0.0, zorder=0)
        if moves:
            handles.append(Patch(facecolor="none", edgecolor=(*to_rgb(APPROACH_COLOR), 0.45), hatch="//",
                                 label="approach move (no policy)"))
    for force in forces:
        start, end = float(force.start_s), float(force.start_s) + float(force.duration_s)
        ax.axvspan(start, end, color=FORCE_COLOR, alpha=0.18, zorder=0)
        magnitude = float(np.hypot(*np.asarray(force.force_xy, dtype=float)))
        handles.append(Patch(color=FORCE_COLOR, alpha=0.18, label=f"{force.kind}: {magnitude:g} N, "
                                                                    f"{start:g}–{end:g} s"))
    ax.set_xlabel(TIME_LABEL)
    ax.set_ylabel(ANGLE_LABEL)
    ax.set_xlim(t[0], t[-1] if t[-1] > t[0] else t[0] + 1.0)
    ax.grid(True)
    legend_outside(ax, handles)
    peak = float(np.max(np.hypot(roll, pitch)))
    set_title(ax, f"Body angles: peak lean {peak:.2f}° over {data.duration_s:.1f} s")
    return figure

