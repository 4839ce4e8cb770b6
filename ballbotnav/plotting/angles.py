"""Body angles of a run over time (the paper's Figs. 6 and 9)."""

from __future__ import annotations

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from ballbotnav.plotting.axes import ANGLE_LABEL, TIME_LABEL, figure_and_axes
from ballbotnav.plotting.run_data import RunArrays, RunLike

ROLL_COLOR = "tab:blue"
PITCH_COLOR = "tab:green"


def plot_body_angles(
    run: RunLike,
    *,
    lean_reference: bool = True,
    policy_changes: bool = True,
    balancing: bool = True,
    ax: Axes | None = None,
) -> Figure:
    """Roll and pitch (deg) of a run against time, with the lean reference.

    Roll (lean towards +y) is blue, pitch (lean towards +x) green; the lean
    reference the supervisor sent is dashed in the same colours. Vertical
    lines mark the ticks where the active policy changed, and grey bands the
    stretches spent balancing with no policy.

    Parameters
    ----------
    run
        A run-like object (:class:`~ballbotnav.plotting.run_data.RunLike`).
    lean_reference
        Draw the lean reference.
    policy_changes
        Vertical lines at policy changes (one line collection).
    balancing
        Shade the balancing stretches.
    ax
        Axes to draw into; None: a new figure.

    Returns
    -------
    Figure
        Lines: roll, pitch and (if ``lean_reference``) their references;
        collections: the policy-change lines; patches: balancing bands.
    """
    figure, ax = figure_and_axes(ax, (8.0, 3.8))
    data = RunArrays.of(run)
    t = data.t
    roll, pitch = np.degrees(data.state[:, 4]), np.degrees(data.state[:, 5])
    ax.plot(t, roll, color=ROLL_COLOR, linewidth=1.2, label="roll (toward +y)")
    ax.plot(t, pitch, color=PITCH_COLOR, linewidth=1.2, label="pitch (toward +x)")
    handles: list = [
        Line2D([], [], color=ROLL_COLOR, label="roll (toward +y)"),
        Line2D([], [], color=PITCH_COLOR, label="pitch (toward +x)"),
    ]
    if lean_reference:
        reference = np.degrees(data.lean_ref)
        ax.plot(t, reference[:, 0], "--", color=ROLL_COLOR, linewidth=0.9, alpha=0.8)
        ax.plot(t, reference[:, 1], "--", color=PITCH_COLOR, linewidth=0.9, alpha=0.8)
        handles.append(Line2D([], [], color="0.3", linestyle="--", label="lean reference"))
    changes = data.policy_changes()
    if policy_changes and changes.size:
        ax.vlines(changes, 0.0, 1.0, transform=ax.get_xaxis_transform(), colors="0.4", linewidth=0.8,
                  linestyles=":", zorder=0)
        handles.append(Line2D([], [], color="0.4", linestyle=":", label=f"policy change ({changes.size})"))
    intervals = data.balancing_intervals() if balancing else []
    for start, end in intervals:
        ax.axvspan(start, max(end, start + 1e-9), color="0.8", alpha=0.6, zorder=0)
    if intervals:
        handles.append(Patch(color="0.8", alpha=0.6, label="balancing (no policy)"))
    ax.set_xlabel(TIME_LABEL)
    ax.set_ylabel(ANGLE_LABEL)
    ax.set_xlim(t[0], t[-1] if t[-1] > t[0] else t[0] + 1.0)
    ax.grid(True, linewidth=0.4, alpha=0.5)
    ax.legend(handles=handles, loc="best", fontsize="x-small", ncols=2)
    peak = float(np.max(np.hypot(roll, pitch)))
    ax.set_title(f"Body angles: peak lean {peak:.2f}° over {data.duration_s:.1f} s", fontsize="medium")
    return figure
