"""The control config sections (``balancing``, sensor noise), apart from the controllers.

These imports stay light (numpy only) so that the whole configuration loads
without CasADi; :mod:`ballbotnav.control.balancing` and
:mod:`ballbotnav.control.closed_loop` read them.
"""

from __future__ import annotations

import dataclasses
from typing import Literal

import numpy as np

from ballbotnav.config import setting
from ballbotnav.types import FloatArray


@dataclasses.dataclass(frozen=True)
class BalancingConfig:
    """Weights of the per-axis balancing LQR (the ``balancing`` config section)."""

    q_diag: tuple[float, float, float, float] = setting(
        (1.0, 1.0, 1.0, 1.0),
        unit="1/rad^2, 1/(rad/s)^2",
        ge=0.0,
        doc="diagonal state weights on [theta, phi, theta', phi']",
    )
    r_weight: float = setting(1.0, unit="1/(N m)^2", gt=0.0, doc="torque weight R")
    torque_limit_nm: float | None = setting(
        None, unit="N m", gt=0.0, doc="saturate each motor torque at this magnitude (null: none)"
    )

    def __post_init__(self) -> None:
        if not any(q > 0 for q in self.q_diag):
            raise ValueError("q_diag must have at least one positive weight")


@dataclasses.dataclass(frozen=True)
class SensorNoise:
    """Standard deviations of white Gaussian measurement noise (a config section).

    The controller sees ``x + noise``, drawn independently every inner step;
    the lean reference callable sees the measurement of the first inner step
    of each outer period.
    """

    position_std: tuple[float, float, float, float] = setting(
        (0.0, 0.0, 0.0, 0.0), unit="m, m/s", ge=0.0, doc="std of [x, y, x', y'] measurements"
    )
    shape_std: tuple[float, float, float, float] = setting(
        (0.0, 0.0, 0.0, 0.0), unit="rad, rad/s", ge=0.0, doc="std of [roll, pitch, roll', pitch'] measurements"
    )

    @property
    def std(self) -> FloatArray:
        """(8,) std devs in full-state order."""
        return np.concatenate([np.asarray(self.position_std, float), np.asarray(self.shape_std, float)])


@dataclasses.dataclass(frozen=True)
class TrackingConfig:
    """Weights and schedule of the time-varying LQR tracking law (the ``tracking`` config section).

    The weights are the same for x and y, which keeps the law invariant under
    the 90° turns of the library.
    """

    position_weight: float = setting(10.0, unit="1/m^2", gt=0.0, doc="Q weight on the x and y errors")
    velocity_weight: float = setting(5.0, unit="s^2/m^2", ge=0.0, doc="Q weight on the x' and y' errors")
    lean_weight: float = setting(400.0, unit="1/rad^2", gt=0.0, doc="R weight on the roll and pitch corrections")
    start_blend_s: float = setting(
        0.3, unit="s", ge=0.0, doc="time over which the gain blends into the start trim's gain (at most T/2)"
    )
    feedforward: Literal["inverse", "plan"] = setting(
        "inverse",
        doc="feed-forward lean: 'inverse' inverts the inner loop to reproduce the plan, 'plan' is the planned lean",
    )
    outer_period_s: float = setting(
        0.01, unit="s", gt=0.0, le=0.01,
        doc="period of the tracking law (>= 100 Hz); the inverse feed-forward is averaged over it",
    )

    @property
    def Q(self) -> FloatArray:
        """(4, 4) state weight on ``[x, y, x', y']``."""
        return np.diag([self.position_weight] * 2 + [self.velocity_weight] * 2)

    @property
    def R(self) -> FloatArray:
        """(2, 2) input weight on ``[roll, pitch]``."""
        return self.lean_weight * np.eye(2)


