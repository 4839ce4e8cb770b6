"""The driver config sections (``sim``, ``serial``) and scripted forces, apart from the drivers.

Nothing here imports pyserial, CasADi or the simulator, so the whole
configuration loads quickly; :mod:`ballbotnav.drivers.sim` and
:mod:`ballbotnav.drivers.serial.driver` read these classes.
"""

from __future__ import annotations

import dataclasses
from typing import Literal

import numpy as np

from ballbotnav.config import MAX_BAUD_RATE, MAX_DURATION_S, setting
from ballbotnav.control.settings import SensorNoise
from ballbotnav.drivers.serial.protocol import (
    HEARTBEAT_MAX_PERIOD_S,
    LEAN_COMMAND_MAX_PERIOD_S,
    ROBOT_WATCHDOG_TIMEOUT_S,
)
from ballbotnav.types import FloatArray

__all__ = ["PlantConfig", "ScriptedForce", "SerialDriverConfig", "SimDriverConfig"]


MAX_FORCE_N = 1000.0
"""Largest scripted force component (N): ten times what topples the robot, far beyond any test."""


MAX_FORCE_START_S = 86_400.0
"""Latest start of a scripted force (s of robot time): one day."""


MAX_FORCE_DURATION_S = 3_600.0
"""Longest scripted force (s)."""


@dataclasses.dataclass(frozen=True)
class ScriptedForce:
    """A horizontal force on the body centre of mass over an interval: a push or a drag.

    A *push* is short and sharp (a shove); a *drag* is a longer, smooth pull,
    e.g. a hand pulling the robot sideways and letting go. Both are the same
    force profile: a trapezoid rising over ``ramp_s``, flat, and falling over
    ``ramp_s``, lasting ``duration_s`` in all. ``kind`` only labels it.
    """

    kind: Literal["push", "drag"] = setting("push", doc="'push' (short shove) or 'drag' (longer pull); a label")
    start_s: float = setting(0.0, unit="s", ge=0.0, le=MAX_FORCE_START_S, doc="when the force starts (robot clock)")
    duration_s: float = setting(
        0.2, unit="s", gt=0.0, le=MAX_FORCE_DURATION_S, doc="total duration, ramps included"
    )
    force_xy: tuple[float, float] = setting(
        (0.0, 0.0), unit="N", ge=-MAX_FORCE_N, le=MAX_FORCE_N, doc="[F_x, F_y] at full strength"
    )
    ramp_s: float = setting(0.0, unit="s", ge=0.0, le=MAX_FORCE_DURATION_S, doc="rise and fall time (0: a step)")

    def __post_init__(self) -> None:
        if 2.0 * self.ramp_s > self.duration_s:
            raise ValueError(f"ramp_s = {self.ramp_s:g} must be at most half of duration_s = {self.duration_s:g}")

    @property
    def impulse_ns(self) -> FloatArray:
        """(2,) total impulse ``[J_x, J_y]`` (N·s)."""
        return np.asarray(self.force_xy, dtype=float) * (self.duration_s - self.ramp_s)

    def _integral(self, t: FloatArray) -> FloatArray:
        """Integral of the unit profile from -inf to ``t`` (s), vectorised."""
        a, d, r = self.start_s, self.duration_s, self.ramp_s
        s = np.clip(t - a, 0.0, d)  # the profile is zero outside [a, a + d]
        if r == 0.0:
            return s
        rise = np.minimum(s, r)
        fall = np.maximum(s - (d - r), 0.0)
        return 0.5 * rise**2 / r + np.maximum(s - r, 0.0) - 0.5 * fall**2 / r

    def mean_force(self, t0: FloatArray, dt: float) -> FloatArray:
        """The force averaged over each step ``[t0, t0 + dt]``: t0 (K,) -> (K, 2) (N)."""
        t0 = np.asarray(t0, dtype=float)
        fraction = (self._integral(t0 + dt) - self._integral(t0)) / dt
        return fraction[:, None] * np.asarray(self.force_xy, dtype=float)[None, :]


@dataclasses.dataclass(frozen=True)
class PlantConfig:
    """The simulated robot: initial state, friction, lean limit, noise, scripted forces."""

    initial_state: tuple[float, float, float, float, float, float, float, float] = setting(
        (0.0,) * 8, unit="SI", doc="[x, y, x', y', roll, pitch, roll', pitch'] at t = 0"
    )
    friction: bool = setting(True, doc="ball-drive friction in the plant, compensated by the balancing loop")
    lean_limit_deg: float = setting(
        8.0, unit="deg", gt=0.0, lt=90.0, doc="the robot clips the magnitude of a lean reference to this"
    )
    noise: SensorNoise = setting(SensorNoise(), doc="white measurement noise of the robot's sensors")
    seed: int = setting(0, ge=0, doc="seed of the sensor-noise generator")
    forces: tuple[ScriptedForce, ...] = setting((), doc="scripted pushes and drags on the body")
    jit: bool = setting(False, doc="JIT-compile the inner loop with the C compiler (faster, ~1 s to build)")


@dataclasses.dataclass(frozen=True)
class SimDriverConfig:
    """The ``sim`` driver: outer period, pacing, command watchdog and the plant."""

    outer_period_s: float = setting(
        0.01,
        unit="s",
        gt=0.0,
        le=LEAN_COMMAND_MAX_PERIOD_S,
        doc="one tick: simulated time advanced per wait_next_tick (a multiple of the inner period)",
    )
    real_time: bool = setting(False, doc="pace ticks to the wall clock instead of running as fast as possible")
    watchdog_s: float | None = setting(
        ROBOT_WATCHDOG_TIMEOUT_S,
        unit="s",
        gt=0.0,
        doc="fall back to BALANCE after this much simulated time without a lean reference (null: never)",
    )
    plant: PlantConfig = setting(PlantConfig(), doc="the simulated robot")
    detection_range_m: float | None = setting(
        None, unit="m", gt=0.0, doc="dynamic obstacles are perceived within this distance of the robot (null: anywhere)"
    )


@dataclasses.dataclass(frozen=True)
class SerialDriverConfig:
    """The ``serial`` driver (the ``serial`` config section)."""

    port: str = setting("", doc="serial device or pyserial URL, e.g. /dev/ttyUSB0 or the emulator's /dev/pts/N")
    baud_rate: int = setting(
        230400, le=MAX_BAUD_RATE, gt=0, doc="line rate; >= 230400 for report rates above 100 Hz (no effect on a pty)"
    )
    tick_period_s: float = setting(
        0.01, unit="s", gt=0.0, le=LEAN_COMMAND_MAX_PERIOD_S, doc="supervisor tick, one LeanCommand per tick"
    )
    heartbeat_period_s: float = setting(
        0.02, unit="s", gt=0.0, le=HEARTBEAT_MAX_PERIOD_S, doc="send a Heartbeat after this long without any frame"
    )
    connect_timeout_s: float = setting(
        2.0, le=MAX_DURATION_S, unit="s", gt=0.0, doc="how long opening waits for the robot's first StateReport"
    )
    obstacle_timeout_s: float = setting(
        0.5,
        le=MAX_DURATION_S,
        unit="s",
        gt=0.0,
        doc="an obstacle with no ObstacleReport for this long (robot clock) is forgotten",
    )


