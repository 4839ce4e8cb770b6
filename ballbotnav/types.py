"""Array aliases that say their shape, and the state orderings used everywhere.

All quantities are SI: metres, seconds, radians, kilograms, newtons.

State orderings
---------------
position state ``s`` (4,)
    ``[x, y, x', y']`` — ball centre position (m) and velocity (m/s).
shape state (4,)
    ``[roll, pitch, roll', pitch']`` — body lean angles (rad) and rates (rad/s).
    Positive pitch leans the body towards +x, positive roll towards +y, so a
    steady positive pitch accelerates the ball towards +x.
full state (8,)
    position state followed by shape state.
planar state (4,)
    ``[theta, phi, theta', phi']`` — ball angle relative to the body and the
    absolute body lean in one vertical plane (DESIGN.md §2).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TypeAlias

import numpy as np
from numpy.typing import NDArray

FloatArray: TypeAlias = NDArray[np.float64]

PositionState: TypeAlias = FloatArray
"""(4,) ``[x, y, x', y']`` in m and m/s (or (..., 4) for batches)."""

ShapeState: TypeAlias = FloatArray
"""(4,) ``[roll, pitch, roll', pitch']`` in rad and rad/s."""

FullState: TypeAlias = FloatArray
"""(8,) position state followed by shape state."""

PlanarState: TypeAlias = FloatArray
"""(4,) ``[theta, phi, theta', phi']`` in rad and rad/s."""

Gain: TypeAlias = FloatArray
"""(2, 4) lean correction (rad) per position-state error."""

Ellipsoid4: TypeAlias = FloatArray
"""(4, 4) symmetric positive-definite shape matrix of a 4D ellipsoid."""

POSITION_COLUMNS = ("x", "y", "vx", "vy")
SHAPE_COLUMNS = ("roll", "pitch", "roll_rate", "pitch_rate")
FULL_COLUMNS = POSITION_COLUMNS + SHAPE_COLUMNS
PLANAR_COLUMNS = ("theta", "phi", "theta_rate", "phi_rate")

ProgressCallback: TypeAlias = Callable[[str, int, int], None]
"""``progress(task, done, total)``: a stage reports its progress through this.

Stages are pure functions and never print; the command-line layer passes a
callback that drives a progress bar. ``done == total`` marks the end of a task.
"""


def no_progress(task: str, done: int, total: int) -> None:
    """A :data:`ProgressCallback` that ignores every report."""
