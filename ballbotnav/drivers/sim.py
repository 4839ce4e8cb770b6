"""The simulated robot and the ``sim`` driver.

:class:`SimulatedRobot` is the physics of the robot side of the driver
interface: the 3D ballbot model under its inner balancing loop (500 Hz,
:class:`~ballbotnav.control.closed_loop.ClosedLoopSimulator`), with the robot's
modes, scripted external forces (pushes and drags) and seeded sensor noise,
advanced in fixed steps. :class:`SimDriver` puts the
:class:`~ballbotnav.runtime.driver.Driver` interface on it, one outer
period per tick; the robot emulator (:mod:`ballbotnav.emulator.firmware`) runs
the same physics one inner step at a time behind the serial protocol.

Modes (docs/method.md §3): NAVIGATE tracks the lean reference with the lean-only
balancing law; BALANCE holds the position where it was entered with a zero
lean reference; STOP balances in place too (a real robot would then disable
its motors). STOP -> NAVIGATE is refused, as on the robot.
"""

from __future__ import annotations

import functools
import math
import time
from collections.abc import Sequence
from typing import Protocol

import numpy as np

from ballbotnav.control.balancing import BalancingController
from ballbotnav.control.closed_loop import ClosedLoopSimulator
from ballbotnav.control.settings import BalancingConfig
from ballbotnav.drivers.settings import PlantConfig, SimDriverConfig
from ballbotnav.errors import DriverError
from ballbotnav.maps.obstacles import Obstacle, perceive
from ballbotnav.model.dynamics3d import Ballbot3D
from ballbotnav.model.params import BallbotParams
from ballbotnav.runtime.driver import Driver, DriverMode, RobotState, as_lean
from ballbotnav.runtime.pacing import Clock, Sleep, TickPacer
from ballbotnav.types import FloatArray, FullState

__all__ = ["ModedRobot", "RobotPlant", "SimDriver", "SimulatedRobot", "closed_loop_simulator"]

FALLEN_LEAN_RAD = math.radians(45.0)
"""Beyond this lean the body would be on the floor: the simulation freezes (the model has no floor)."""
_TIME_TOL = 1e-9


class ModedRobot:
    """The robot side shared by the simulated robots: modes, lean clipping, sensor noise and falls.

    A subclass integrates the physics in :meth:`advance` and calls
    :meth:`_start` once with its first state and :meth:`_settle` after every
    step with the new one. Modes (docs/method.md §3): the robot starts in
    BALANCE holding its initial position; STOP -> NAVIGATE is refused, as is
    NAVIGATE while the body is outside the balancing domain or after a fall;
    beyond :data:`FALLEN_LEAN_RAD` (or a non-finite state) the robot has
    fallen and freezes in STOP.
    """

    params: BallbotParams
    plant: PlantConfig
    step_s: float

    def _start(self, x0: FullState) -> None:
        x0 = np.array(x0, dtype=float)
        if x0.shape != (8,) or not np.all(np.isfinite(x0)):
            raise ValueError(f"initial_state must be a finite (8,) full state, got {x0.tolist()}")
        self._x = x0
        self._steps = 0
        self._mode = DriverMode.BALANCE
        self._hold: FloatArray = x0[:2].copy()
        self._lean = np.zeros(2)
        self._lean_limit = math.radians(self.plant.lean_limit_deg)
        self._tilt_limit = self.params.balancing_lean_limit_rad
        self._rng = np.random.default_rng(self.plant.seed)
        std = self.plant.noise.std
        self._std: FloatArray | None = std if np.any(std > 0) else None
        self._fallen = False

    def _settle(self, x: FullState) -> None:
        """Count the step and take its end state ``x``; if it fell, freeze the last state at rest in STOP."""
        self._steps += 1
        if not np.all(np.isfinite(x)) or np.any(np.abs(x[4:6]) > FALLEN_LEAN_RAD):
            self._fallen = True
            self._x[2:4] = 0.0
            self._x[6:8] = 0.0
            self._hold = self._x[:2].copy()
            self._mode = DriverMode.STOP
            return
        self._x = np.array(x, dtype=float)

    # ---------------------------------------------------------------- state
    @property
    def time_s(self) -> float:
        """Simulated time (s)."""
        return self._steps * self.step_s

    @property
    def true_state(self) -> FullState:
        """(8,) the true full state (a copy)."""
        return self._x.copy()

    @property
    def mode(self) -> DriverMode:
        """The current mode."""
        return self._mode

    @property
    def hold_position(self) -> FloatArray | None:
        """(2,) the position held in BALANCE or STOP, None while navigating."""
        return None if self._mode is DriverMode.NAVIGATE else self._hold.copy()

    @property
    def lean_reference(self) -> FloatArray:
        """(2,) the lean reference in force (zero outside NAVIGATE)."""
        return self._lean.copy() if self._mode is DriverMode.NAVIGATE else np.zeros(2)

    @property
    def tilted(self) -> bool:
        """The body lean is outside the balancing domain."""
        return bool(np.any(np.abs(self._x[4:6]) > self._tilt_limit))

    @property
    def fallen(self) -> bool:
        """The robot fell over; the simulation is frozen in STOP."""
        return self._fallen

    def measure(self) -> FullState:
        """(8,) a measurement of the state: the true state plus fresh sensor noise."""
        if self._std is None:
            return self._x.copy()
        return self._x + self._rng.normal(size=8) * self._std

    # -------------------------------------------------------------- control
    def set_lean_reference(self, lean: FloatArray) -> bool:
        """Set the lean reference ``[roll, pitch]`` (rad), used in NAVIGATE.

        Its magnitude is clipped to ``plant.lean_limit_deg``.

        Returns
        -------
        bool
            Whether the reference was clipped.
        """
        lean = as_lean(lean)
        norm = float(np.hypot(*lean))
        clipped = norm > self._lean_limit
        self._lean = lean * (self._lean_limit / norm) if clipped else lean
        return clipped

    def set_mode(self, mode: DriverMode) -> bool:
        """Switch mode; False (nothing changes) if the transition is refused.

        Refused: STOP -> NAVIGATE, and NAVIGATE while the body is outside the
        balancing domain or the robot has fallen. Asking for the current mode
        is accepted and changes nothing. Entering BALANCE or STOP holds the
        current position; entering NAVIGATE starts with a zero lean reference.
        """
        if mode is self._mode:
            return True
        if mode is DriverMode.NAVIGATE:
            if self._mode is DriverMode.STOP or self.tilted or self._fallen:
                return False
            self._lean = np.zeros(2)
        elif self._fallen:
            return False
        else:
            self._hold = self._x[:2].copy()
        self._mode = mode
        return True

    def _forces(self, dt: float, steps: int) -> FloatArray:
        """(steps, 2) the scripted forces averaged over each inner step of the next :attr:`step_s`."""
        t0 = self.time_s + dt * np.arange(steps)
        force = np.zeros((steps, 2))
        for scripted in self.plant.forces:
            force += scripted.mean_force(t0, dt)
        return force


SIMULATOR_CACHE_SIZE = 8
"""Closed-loop simulators kept by :func:`closed_loop_simulator` (one per model, balancing, period and JIT flag)."""


@functools.lru_cache(maxsize=SIMULATOR_CACHE_SIZE)
def closed_loop_simulator(
    params: BallbotParams, balancing: BalancingConfig, *, friction: bool, step_s: float, jit: bool
) -> ClosedLoopSimulator:
    """The compiled inner loop of a simulated robot, built once and shared by every robot with these settings.

    Building one (the symbolic 3D model, the balancing LQR, the CasADi step
    function of one outer period) takes about 0.2 s, as long as a short run.
    The simulator keeps no run state (each step reads its inputs and copies
    its outputs under a lock), so robots that share it stay independent.

    Parameters
    ----------
    params, balancing
        The physical parameters and the balancing weights (frozen, hashable).
    friction
        Ball-drive friction in the plant (and its compensation in the loop).
    step_s
        Outer period (s): the time one step advances.
    jit
        Compile the step to machine code (:class:`~ballbotnav.control.closed_loop.ClosedLoopSimulator`).

    Returns
    -------
    ClosedLoopSimulator
    """
    model = Ballbot3D(params, friction=friction)
    controller = BalancingController(params, balancing, friction=friction)
    return ClosedLoopSimulator(model, controller, dt=params.inner_period_s, outer_period_s=step_s, jit=jit)


class SimulatedRobot(ModedRobot):
    """The 3D ballbot under its inner balancing loop, with modes, forces and noise.

    Parameters
    ----------
    params
        Physical parameters.
    balancing
        Balancing LQR weights.
    plant
        Initial state, friction, lean limit, noise and scripted forces.
    step_s
        Time advanced by :meth:`advance`, a multiple of the inner period.
    initial_state
        (8,) start state; overrides ``plant.initial_state``.

    Notes
    -----
    The robot starts in BALANCE, holding its initial position (:class:`ModedRobot`).
    """

    def __init__(
        self,
        params: BallbotParams,
        balancing: BalancingConfig,
        plant: PlantConfig,
        *,
        step_s: float,
        initial_state: FullState | None = None,
    ) -> None:
        self.params = params
        self.plant = plant
        self._sim = closed_loop_simulator(params, balancing, friction=plant.friction, step_s=step_s, jit=plant.jit)
        self.step_s = self._sim.outer_period_s
        self._start(np.array(plant.initial_state if initial_state is None else initial_state, dtype=float))

    def advance(self) -> None:
        """Integrate one step of :attr:`step_s` at the inner rate."""
        if self._fallen:
            self._steps += 1
            return
        m, dt = self._sim.inner_steps, self._sim.dt
        force = self._forces(dt, m)
        noise = None if self._std is None else self._rng.normal(size=(1, m, 8)) * self._std
        if self._mode is DriverMode.NAVIGATE:
            states, _ = self._sim.step(self._x[None], self._lean[None], force=force, noise=noise)
        else:
            states, _ = self._sim.step(
                self._x[None], np.zeros((1, 2)), hold=self._hold[None], force=force, noise=noise
            )
        self._settle(states[0, -1])


class RobotPlant(Protocol):
    """What :class:`SimDriver` needs of a simulated robot (:class:`SimulatedRobot`, or the MuJoCo robot).

    The robot side of a simulated driver: modes, lean reference, a fixed
    :attr:`step_s` per :meth:`advance`, and measurements.
    """

    @property
    def step_s(self) -> float:
        """Time advanced by :meth:`advance` (s)."""
        ...

    @property
    def time_s(self) -> float:
        """Simulated time (s)."""
        ...

    @property
    def mode(self) -> DriverMode:
        """The current mode."""
        ...

    @property
    def true_state(self) -> FullState:
        """(8,) the true full state (a copy)."""
        ...

    @property
    def tilted(self) -> bool:
        """The body lean is outside the balancing domain."""
        ...

    @property
    def fallen(self) -> bool:
        """The robot fell over."""
        ...

    def measure(self) -> FullState:
        """(8,) a measurement of the state."""
        ...

    def set_lean_reference(self, lean: FloatArray) -> bool:
        """Set the lean reference; whether it was clipped."""
        ...

    def set_mode(self, mode: DriverMode) -> bool:
        """Switch mode; False if refused."""
        ...

    def advance(self) -> None:
        """Integrate one step of :attr:`step_s`."""
        ...


class SimDriver(Driver):
    """The simulated robot behind the driver interface; one outer period per tick.

    Parameters
    ----------
    params
        Physical parameters (default: the CMU ballbot).
    balancing
        Balancing LQR weights (default: the built-in ones).
    config
        Outer period, pacing, watchdog and plant.
    initial_state
        (8,) start state; overrides ``config.plant.initial_state``.
    obstacles
        Dynamic obstacles (a script the robot does not know): every state
        reports those present and within ``config.detection_range_m`` as
        perceived now (:attr:`RobotState.obstacles`). They do not touch the
        simulated robot; a run's collisions are counted by the execution layer.
    robot
        The simulated robot to drive instead of the Lagrangian-model
        :class:`SimulatedRobot` built from the other arguments (the ``mujoco``
        driver passes its MuJoCo robot); it must step ``config.outer_period_s``.
    clock, sleep
        The wall clock that ``config.real_time`` paces the ticks to, and how a
        tick waits on it (default ``time.monotonic`` and ``time.sleep``; tests
        pass a fake clock).

    Notes
    -----
    The robot starts in BALANCE. The lean reference set during a tick is held
    over the whole next period. With ``config.real_time`` each tick also
    waits for the wall clock (ticks that overrun are counted in
    :attr:`overruns`; time is never caught up in a burst). Like the real
    robot, NAVIGATE falls back to BALANCE (flag ``WATCHDOG``) when no lean
    reference arrives for ``config.watchdog_s`` of simulated time.
    """

    def __init__(
        self,
        params: BallbotParams | None = None,
        balancing: BalancingConfig | None = None,
        config: SimDriverConfig | None = None,
        *,
        initial_state: FullState | None = None,
        obstacles: Sequence[Obstacle] = (),
        robot: RobotPlant | None = None,
        clock: Clock = time.monotonic,
        sleep: Sleep = time.sleep,
    ) -> None:
        self.config = SimDriverConfig() if config is None else config
        self._obstacles = tuple(obstacles)
        self._robot: RobotPlant = robot if robot is not None else SimulatedRobot(
            BallbotParams() if params is None else params,
            BalancingConfig() if balancing is None else balancing,
            self.config.plant,
            step_s=self.config.outer_period_s,
            initial_state=initial_state,
        )
        self._last_lean_s = 0.0
        self._watchdog = False
        self._lean_limited = False
        self._pacer = TickPacer(clock, sleep)
        self._closed = False
        self._state = self._snapshot(self._robot.measure())

    # ------------------------------------------------------------ interface
    @property
    def period_s(self) -> float:
        """Simulated time per tick (s)."""
        return self._robot.step_s

    def read_state(self) -> RobotState:
        """The measured state at the current tick (the same until the next tick)."""
        self._check_open()
        return self._state

    def send_lean_reference(self, lean: FloatArray) -> None:
        """Hold ``lean`` ``[roll, pitch]`` (rad) over the next period; ignored outside NAVIGATE."""
        self._check_open()
        lean = as_lean(lean)
        if self._robot.mode is not DriverMode.NAVIGATE:
            return
        limited = self._robot.set_lean_reference(lean)
        self._last_lean_s = self._robot.time_s
        if limited != self._lean_limited:  # the only part of the state a lean reference changes: its flag
            self._lean_limited = limited
            self._state = self._snapshot()

    def set_mode(self, mode: DriverMode) -> bool:
        """Switch mode at once; False if refused (STOP -> NAVIGATE, tilted or fallen robot)."""
        self._check_open()
        previous = self._robot.mode
        accepted = self._robot.set_mode(mode)
        if accepted and mode is DriverMode.NAVIGATE and previous is not DriverMode.NAVIGATE:
            self._watchdog = False
            self._lean_limited = False
            self._last_lean_s = self._robot.time_s
        self._state = self._snapshot()
        return accepted

    def wait_next_tick(self) -> RobotState:
        """Advance simulated time by one period (pacing to the wall clock if real-time)."""
        self._check_open()
        robot = self._robot
        watchdog = self.config.watchdog_s
        if (
            robot.mode is DriverMode.NAVIGATE
            and watchdog is not None
            and robot.time_s - self._last_lean_s >= watchdog - _TIME_TOL
        ):
            robot.set_mode(DriverMode.BALANCE)
            self._watchdog = True
        robot.advance()
        if self.config.real_time:
            self._pacer.wait(self.period_s)
        self._state = self._snapshot(robot.measure())
        return self._state

    def close(self) -> None:
        """Mark the driver closed; later calls raise DriverError."""
        self._closed = True

    # --------------------------------------------------------------- extras
    @property
    def true_state(self) -> FullState:
        """(8,) the true (noise-free) full state now."""
        return self._robot.true_state

    @property
    def robot(self) -> RobotPlant:
        """The simulated robot (for logging and tests)."""
        return self._robot

    @property
    def obstacles(self) -> tuple[Obstacle, ...]:
        """The obstacle script (for analysis; the supervisor sees only :attr:`RobotState.obstacles`)."""
        return self._obstacles

    def _perceived(self, time_s: float, xy: FloatArray) -> tuple[Obstacle, ...]:
        return tuple(seen for _, seen in perceive(self._obstacles, time_s, xy, self.config.detection_range_m))

    @property
    def overruns(self) -> int:
        """Real-time ticks that started late by more than one period."""
        return self._pacer.overruns

    # ------------------------------------------------------------- internal
    def _check_open(self) -> None:
        if self._closed:
            raise DriverError("sim driver: used after close()")

    def _snapshot(self, measured: FullState | None = None) -> RobotState:
        robot = self._robot
        if measured is None:
            measured = self._state.full_state
        faults = set()
        if self._watchdog:
            faults.add("WATCHDOG")
        if robot.tilted or robot.fallen:
            faults.add("TILT_LIMIT")
        if self._lean_limited and robot.mode is DriverMode.NAVIGATE:
            faults.add("LEAN_LIMITED")
        return RobotState(
            time_s=robot.time_s,
            position=measured[:4],
            shape=measured[4:],
            mode=robot.mode,
            link_ok=True,
            faults=frozenset(faults),
            obstacles=self._perceived(robot.time_s, measured[:2]) if self._obstacles else (),
        )
