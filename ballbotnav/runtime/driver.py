"""The robot driver interface: everything the supervisor knows about a robot.

The hybrid supervisor (docs/method.md §10) talks to a robot only through a
:class:`Driver`: it reads the state, sends a body-lean reference and switches
the mode. The concrete drivers live in :mod:`ballbotnav.drivers` (the
simulator and the serial link to a real robot or its emulator); this module
is in the navigation layer so that the supervisor can depend on the interface
without importing any of them.

The supervisor loop
-------------------
One *tick* is one outer-loop period (:attr:`Driver.period_s`, at most 10 ms).
The lean reference sent during a tick acts on the robot until the next one is
sent (zero-order hold); :meth:`Driver.wait_next_tick` returns the state at the
start of the next tick::

    with driver:
        state = driver.read_state()
        driver.set_mode(DriverMode.NAVIGATE)
        while task_running:
            lean = tracking_law(state)            # within one period
            driver.send_lean_reference(lean)
            state = driver.wait_next_tick()
            if not state.navigating:              # link lost, or the robot fell back
                ...                               # stop the task: the robot balances

What a tick means depends on the driver: the simulator advances simulated
time by exactly one period per tick (as fast as it can, or paced to the wall
clock), the serial driver sleeps until the next period boundary of the host's
clock while the robot keeps moving. Use :attr:`RobotState.time_s` (the
robot's clock) for policy timers, never the wall clock: a robot emulated in
slow motion or a simulator running faster than real time keep it consistent
with the physics.

Safety contract
---------------
A driver never re-sends an old lean reference on its own: if the supervisor
stops calling :meth:`Driver.send_lean_reference` while navigating, the robot's
watchdog makes it balance in place. When a driver loses its robot (no valid
state for 100 ms) it commands balancing itself and reports
``link_ok=False``; the supervisor must then stop the task.
"""

from __future__ import annotations

import dataclasses
import enum
from types import TracebackType
from typing import Protocol, runtime_checkable

import numpy as np

from ballbotnav.maps.obstacles import Obstacle
from ballbotnav.types import (
    FloatArray,
    FullState,
    PositionState,
    ShapeState,
    frozen_array,
)

__all__ = ["Driver", "DriverMode", "RobotState", "as_lean"]


class DriverMode(enum.Enum):
    """Operating mode of the robot, as the supervisor sees it."""

    NAVIGATE = "navigate"
    """The inner balancing loop tracks the lean reference from the supervisor."""
    BALANCE = "balance"
    """Zero lean reference, holding the position where the mode was entered."""
    STOP = "stop"
    """End of session: come to rest upright at the current position.

    A real robot then disables its ball motors; the simulator keeps balancing
    in place. Only BALANCE may follow STOP.
    """


@dataclasses.dataclass(frozen=True, eq=False)
class RobotState:
    """One measured state of the robot, with its mode and the health of the link.

    Parameters
    ----------
    time_s : float
        The robot's clock (s) when the state was measured: simulated time for
        the simulator, the robot's own clock for the serial driver. Drive
        policy timers with it.
    position : (4,) array-like
        Position state ``[x, y, x', y']`` (m, m/s); stored as a read-only copy.
    shape : (4,) array-like
        Shape state ``[roll, pitch, roll', pitch']`` (rad, rad/s); read-only copy.
    mode : DriverMode
        The mode the robot reports being in (not merely the one requested).
    link_ok : bool
        False when the driver has lost the robot (no valid state for 100 ms):
        the state is the last one received, and the driver has already
        commanded balancing.
    faults : frozenset of str
        Names of the robot's active status and fault flags (e.g.
        ``"WATCHDOG"``, ``"TILT_LIMIT"``, ``"LEAN_LIMITED"``); informational.
    obstacles : tuple of Obstacle
        The dynamic obstacles the robot perceives at ``time_s``, each as seen
        now: centre now, estimated velocity, ``appear_s = time_s`` and no
        known end (``disappear_s`` inf). Empty for a driver that perceives
        none. The supervisor never reads an obstacle script, only this.
    """

    time_s: float
    position: PositionState
    shape: ShapeState
    mode: DriverMode
    link_ok: bool = True
    faults: frozenset[str] = frozenset()
    obstacles: tuple[Obstacle, ...] = ()

    def __post_init__(self) -> None:
        time_s = float(self.time_s)
        if not np.isfinite(time_s):
            raise ValueError(f"time_s must be finite, got {self.time_s!r}")
        if not isinstance(self.mode, DriverMode):
            raise ValueError(f"mode must be a DriverMode, got {self.mode!r}")
        object.__setattr__(self, "time_s", time_s)
        object.__setattr__(self, "position", frozen_array(self.position, shape=(4,), name="position", finite=True))
        object.__setattr__(self, "shape", frozen_array(self.shape, shape=(4,), name="shape", finite=True))
        if isinstance(self.faults, str):
            raise ValueError(f"faults must be a set of flag names, got the string {self.faults!r}")
        object.__setattr__(self, "link_ok", bool(self.link_ok))
        object.__setattr__(self, "faults", frozenset(str(f) for f in self.faults))
        obstacles = tuple(self.obstacles)
        if not all(isinstance(o, Obstacle) for o in obstacles):
            raise ValueError("obstacles must be Obstacle values")
        object.__setattr__(self, "obstacles", obstacles)

    @property
    def full_state(self) -> FullState:
        """(8,) ``[x, y, x', y', roll, pitch, roll', pitch']`` as a new array."""
        return np.concatenate([self.position, self.shape])

    @property
    def lean(self) -> FloatArray:
        """(2,) body lean ``[roll, pitch]`` (rad) as a new array."""
        return self.shape[:2].copy()

    @property
    def navigating(self) -> bool:
        """The link is up and the robot is tracking the supervisor's lean references."""
        return self.link_ok and self.mode is DriverMode.NAVIGATE


def as_lean(lean: object) -> FloatArray:
    """Check a lean reference: a finite (2,) ``[roll, pitch]`` (rad), returned as a new array.

    Raises
    ------
    ValueError
        If ``lean`` has another shape or a non-finite entry.
    """
    array = np.array(lean, dtype=np.float64)
    if array.shape != (2,):
        raise ValueError(f"lean reference must have shape (2,) [roll, pitch], got {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"lean reference must be finite, got {array.tolist()}")
    return array


@runtime_checkable
class Driver(Protocol):
    """A robot as the supervisor sees it.

    Implementations: :class:`ballbotnav.drivers.sim.SimDriver` and
    :class:`ballbotnav.drivers.serial.driver.SerialDriver`. A driver is a
    context manager (``__exit__`` calls :meth:`close`); classes that inherit
    from this protocol get that behaviour. Methods raise
    :class:`ballbotnav.errors.DriverError` when the robot cannot be reached at
    all (port missing or vanished); a temporary loss of the link is reported
    in :attr:`RobotState.link_ok` instead.
    """

    @property
    def period_s(self) -> float:
        """Length of one tick of the outer loop (s), at most 0.01."""
        ...

    def read_state(self) -> RobotState:
        """The newest state, without waiting or advancing time."""
        ...

    def send_lean_reference(self, lean: FloatArray) -> None:
        """Set the lean reference ``[roll, pitch]`` (rad) for the inner balancing loop.

        It acts from now until the next call (the robot may clip it to its
        limit, reporting ``LEAN_LIMITED``). Outside NAVIGATE mode it is
        ignored. Send one every tick while navigating.

        Raises
        ------
        ValueError
            If ``lean`` is not a finite (2,) array.
        """
        ...

    def set_mode(self, mode: DriverMode) -> bool:
        """Switch the robot's mode; blocks until the robot has answered.

        Returns
        -------
        bool
            True if the robot is now in ``mode`` (asking for the current mode
            is accepted), False if it refused (STOP -> NAVIGATE, or a
            blocking fault such as TILT_LIMIT) or did not answer (the link is
            then reported lost).
        """
        ...

    def wait_next_tick(self) -> RobotState:
        """Let one period pass and return the state at the start of the next tick."""
        ...

    def close(self) -> None:
        """Release the robot (leaving it balancing) and free resources; idempotent."""
        ...

    def __enter__(self) -> Driver:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        self.close()
