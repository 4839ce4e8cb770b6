"""Closed-loop simulation of the 3D ballbot under the inner balancing loop.

The inner loop runs at a fixed rate (500 Hz by default): every inner step the
controller measures the (optionally noisy) state, computes the ball-motor
torques, and the 3D model is integrated over the step with one RK4 step and
the torques held. The lean reference comes from an outer loop sampled every
``outer_period_s`` and held in between, as on the robot. One outer period of
inner steps is a single compiled CasADi function, mapped over a batch of
robots, so Python only runs once per outer period.

External pushes are horizontal forces on the body centre of mass; each inner
step applies the push force averaged over that step, so pushes need not start
on the step grid.
"""

from __future__ import annotations

import dataclasses
import math
import threading
from collections.abc import Callable, Sequence

import casadi as ca
import numpy as np

from ballbotnav.control.balancing import BalancingController
from ballbotnav.control.native import NativeCompileError, compile_native
from ballbotnav.control.settings import SensorNoise
from ballbotnav.model.dynamics3d import Ballbot3D
from ballbotnav.model.integrate import rk4_step
from ballbotnav.types import FloatArray

LeanReference = Callable[[float, FloatArray], FloatArray]
"""``lean_reference(t, x) -> lean_ref``: time (s) and measured states (n, 8) to leans (n, 2)."""

_GRID_TOL = 1e-9


@dataclasses.dataclass(frozen=True)
class Push:
    """A horizontal force on the body centre of mass over a time interval.

    Attributes
    ----------
    start_s : float
        When the force starts (s).
    duration_s : float
        How long it lasts (s).
    force_xy : tuple[float, float]
        ``[F_x, F_y]`` (N).
    """

    start_s: float
    duration_s: float
    force_xy: tuple[float, float]

    def __post_init__(self) -> None:
        if not (math.isfinite(self.start_s) and math.isfinite(self.duration_s)) or self.duration_s < 0:
            raise ValueError(f"push needs a finite start and a duration >= 0, got {self}")
        force = tuple(float(f) for f in np.asarray(self.force_xy, dtype=float).reshape(2))
        object.__setattr__(self, "force_xy", force)

    def mean_force(self, t0: FloatArray, dt: float) -> FloatArray:
        """Force averaged over each step ``[t0, t0 + dt]``: t0 (K,) -> (K, 2) (N)."""
        t0 = np.asarray(t0, dtype=float)
        overlap = np.clip(
            np.minimum(t0 + dt, self.start_s + self.duration_s) - np.maximum(t0, self.start_s), 0.0, dt
        )
        return (overlap / dt)[:, None] * np.asarray(self.force_xy)[None, :]


@dataclasses.dataclass(frozen=True)
class SimulationResult:
    """What :func:`simulate` returns.

    Attributes
    ----------
    t : ndarray (T,)
        Sample times (s), starting at 0.
    state : ndarray (T, 8) or (n, T, 8)
        True states ``[x, y, x', y', roll, pitch, roll', pitch']`` at ``t``;
        the leading robot axis is present when ``x0`` was a batch.
    torque : ndarray (T, 2) or (n, T, 2)
        Torques ``[tau_x, tau_y]`` (N·m) applied from each sample time on.
    lean_ref : ndarray (T, 2) or (n, T, 2)
        Lean references ``[roll, pitch]`` (rad) in force at each sample time.
    balanced : ndarray (n,) bool
        Per robot: the state stayed finite and the lean inside the balancing
        domain (``params.balancing_lean_limit_deg``) at every sample.
    success : bool
        Every robot is ``balanced``.
    message : str
        One line: what went wrong first, or a summary.
    """

    t: FloatArray
    state: FloatArray
    torque: FloatArray
    lean_ref: FloatArray
    balanced: np.ndarray
    success: bool
    message: str

    @property
    def final_state(self) -> FloatArray:
        """The last state, (8,) or (n, 8)."""
        return self.state[..., -1, :]


_MAX_BATCH_SIZES = 8
"""Batch sizes whose evaluation buffers one simulator keeps (oldest dropped first)."""


class _BatchEvaluator:
    """The mapped outer-period step of ``n`` robots, evaluated in place on numpy buffers.

    CasADi's :meth:`casadi.Function.buffer` reads the inputs from and writes
    the outputs to these arrays directly, which skips the conversion to and
    from ``DM`` that otherwise costs about as much as the simulation itself.
    The mapped function's matrices are stored column-major and its columns are
    robot-major (robot ``i``'s inner step ``k`` is column ``i m + k``), so a
    C-ordered ``(n, m, rows)`` array holds exactly those nonzeros: the inputs
    and outputs below are in the caller's layout and need no transposing.
    Every input is stored at its full mapped size (nothing is broadcast by
    CasADi). ``lock`` serialises use of the buffers.
    """

    def __init__(self, function: ca.Function, n: int, inner_steps: int) -> None:
        m = inner_steps
        self.x = np.zeros((n, 8))
        self.ref = np.zeros((n, 2))
        self.hold = np.zeros((n, 2))
        self.weight = np.zeros((n, 1))
        self.force = np.zeros((n, m, 2))
        self.noise = np.zeros((n, m, 8))
        self.states = np.zeros((n, m, 8))
        self.torques = np.zeros((n, m, 2))
        self.lock = threading.Lock()
        self._buffer, self._evaluate = function.buffer()
        inputs = (self.x, self.ref, self.hold, self.weight, self.force, self.noise)
        for i, array in enumerate(inputs):
            if function.nnz_in(i) != array.size:
                raise ValueError(f"step input {function.name_in(i)} has {function.nnz_in(i)} values, not {array.size}")
            self._buffer.set_arg(i, memoryview(array.reshape(-1)))
        for i, array in enumerate((self.states, self.torques)):
            if function.nnz_out(i) != array.size:
                raise ValueError(f"step output {function.name_out(i)} has {function.nnz_out(i)} values, not {array.size}")
            self._buffer.set_res(i, memoryview(array.reshape(-1)))

    def evaluate(self) -> None:
        """One evaluation from the input buffers into the output buffers."""
        self._evaluate()
        code = self._buffer.ret()
        if code != 0:
            raise RuntimeError(f"closed-loop step evaluation failed (return code {code})")


class ClosedLoopSimulator:
    """Compiled closed-loop stepping of the 3D model under the balancing controller.

    Holding one simulator reuses its compiled functions across runs (the
    verification loop should do this); :func:`simulate` builds one per call.

    Parameters
    ----------
    model
        The 3D model (with or without friction).
    controller
        The inner balancing controller.
    dt
        Inner step (s); default the controller parameters' inner period.
    outer_period_s
        Period at which the lean reference is sampled; an integer multiple of ``dt``.
    jit
        Compile the outer-period step to machine code with the system C
        compiler (:mod:`ballbotnav.control.native`: about 0.5 s once per
        machine, cached, then roughly 4x faster). If compilation fails the
        interpreted function is used and :attr:`jit_error` says why.

    Attributes
    ----------
    step_function : casadi.Function
        ``(x[8], lean_ref[2], hold[2], hold_weight, force[2 x m], noise[8 x m])
        -> (states[8 x m], torques[2 x m])`` for ``m = inner_steps``.
    jit_compiled : bool
        Whether :attr:`step_function` is JIT-compiled.
    jit_error : str | None
        Why JIT compilation failed, if it was requested and failed.
    """

    def __init__(
        self,
        model: Ballbot3D,
        controller: BalancingController,
        *,
        dt: float | None = None,
        outer_period_s: float = 0.01,
        jit: bool = False,
    ) -> None:
        self.model = model
        self.controller = controller
        self.dt = float(model.params.inner_period_s if dt is None else dt)
        if not (self.dt > 0 and math.isfinite(self.dt)):
            raise ValueError(f"dt must be positive, got {dt}")
        ratio = outer_period_s / self.dt
        self.inner_steps = int(round(ratio))
        if self.inner_steps < 1 or abs(self.inner_steps * self.dt - outer_period_s) > _GRID_TOL:
            raise ValueError(
                f"outer_period_s = {outer_period_s:g} must be a positive integer multiple of dt = {self.dt:g}"
            )
        self.outer_period_s = self.inner_steps * self.dt
        self.step_function = self._build()
        self.jit_compiled = False
        self.jit_error: str | None = None
        if jit:
            self._compile()
        self._batches: dict[int, _BatchEvaluator] = {}

    def _compile(self) -> None:
        try:
            self.step_function = compile_native(self.step_function)
        except NativeCompileError as exc:
            self.jit_error = str(exc)
            return
        self.jit_compiled = True

    def _build(self) -> ca.Function:
        n = self.inner_steps
        x0 = ca.SX.sym("x", 8)
        ref = ca.SX.sym("lean_ref", 2)
        hold = ca.SX.sym("hold", 2)
        weight = ca.SX.sym("hold_weight")
        force = ca.SX.sym("force", 2, n)
        noise = ca.SX.sym("noise", 8, n)
        ode = self.model.ode_forced
        states, torques = [], []
        x = x0
        for k in range(n):
            u = self.controller.torque_sx(x + noise[:, k], ref, hold, weight)
            fk = force[:, k]
            x = rk4_step(lambda s, u=u, fk=fk: ode(s, u, fk), x, self.dt)
            states.append(x)
            torques.append(u)
        return ca.Function(
            "closed_loop_outer_step",
            [x0, ref, hold, weight, force, noise],
            [ca.horzcat(*states), ca.horzcat(*torques)],
            ["x", "lean_ref", "hold", "hold_weight", "force", "noise"],
            ["states", "torques"],
        )

    def _batch(self, n: int) -> _BatchEvaluator:
        if n not in self._batches:
            if len(self._batches) >= _MAX_BATCH_SIZES:
                self._batches.pop(next(iter(self._batches)))
            mapped = self.step_function if n == 1 else self.step_function.map(n)
            self._batches[n] = _BatchEvaluator(mapped, n, self.inner_steps)
        return self._batches[n]

    def step(
        self,
        x: FloatArray,
        lean_ref: FloatArray,
        *,
        hold: FloatArray | None = None,
        force: FloatArray | None = None,
        noise: FloatArray | None = None,
    ) -> tuple[FloatArray, FloatArray]:
        """Advance a batch by one outer period.

        Parameters
        ----------
        x
            (n, 8) states.
        lean_ref
            (n, 2) lean references held over the period (rad).
        hold
            (n, 2) hold positions for balancing mode, or None for lean tracking.
        force
            (inner_steps, 2) push force per inner step (N), same for every robot.
        noise
            (n, inner_steps, 8) measurement noise per inner step.

        Returns
        -------
        states : ndarray (n, inner_steps, 8)
            State after each inner step.
        torques : ndarray (n, inner_steps, 2)
            Torque applied during each inner step.
        """
        x = np.atleast_2d(np.asarray(x, dtype=float))
        n = x.shape[0]
        m = self.inner_steps
        batch = self._batch(n)
        with batch.lock:
            batch.x[:] = x
            batch.ref[:] = np.broadcast_to(np.asarray(lean_ref, dtype=float), (n, 2))
            if hold is None:
                batch.hold[:], batch.weight[:] = 0.0, 0.0
            else:
                batch.hold[:], batch.weight[:] = np.broadcast_to(np.asarray(hold, dtype=float), (n, 2)), 1.0
            # one push for the whole batch, per inner step
            batch.force[:] = 0.0 if force is None else np.asarray(force, dtype=float).reshape(m, 2)
            batch.noise[:] = 0.0 if noise is None else np.asarray(noise, dtype=float).reshape(n, m, 8)
            batch.evaluate()
            states, torques = batch.states.copy(), batch.torques.copy()
        return states, torques

    def run(
        self,
        x0: FloatArray,
        t_final: float,
        *,
        lean_reference: LeanReference | None = None,
        pushes: Sequence[Push] = (),
        noise: SensorNoise | None = None,
        seed: int | None = None,
        hold: FloatArray | None = None,
        record_stride: int = 1,
    ) -> SimulationResult:
        """Simulate from ``x0`` for ``t_final`` seconds; see :func:`simulate`."""
        x0 = np.asarray(x0, dtype=float)
        single = x0.ndim == 1
        x = _checked_start(x0, t_final, record_stride)
        n, m, dt = x.shape[0], self.inner_steps, self.dt
        n_outer = int(math.ceil(t_final / self.outer_period_s - _GRID_TOL))
        n_steps = n_outer * m
        hold_xy = _hold_positions(x, lean_reference, hold)
        forces = _push_forces(pushes, n_steps, dt)
        rng = np.random.default_rng(seed)
        std = None if noise is None else noise.std
        if std is not None and not np.any(std > 0):
            std = None

        record = _Recording(x, n_steps, record_stride, dt)
        ref = np.zeros((n, 2))
        for j in range(n_outer):
            noise_block = None if std is None else rng.normal(size=(n, m, 8)) * std
            if lean_reference is not None:
                measured = x if noise_block is None else x + noise_block[:, 0]
                ref = _check_reference(lean_reference(j * self.outer_period_s, measured), n)
            states, torques = self.step(
                x, ref, hold=hold_xy, force=forces[j * m : (j + 1) * m], noise=noise_block
            )
            record.outer_step(j * m, states, torques, ref)
            x = states[:, -1]
        if n_steps % record_stride == 0:  # the last sample is the final state: what would act next
            if lean_reference is not None and n_outer > 0:
                measured = x if std is None else x + rng.normal(size=(n, 8)) * std
                ref = _check_reference(lean_reference(n_outer * self.outer_period_s, measured), n)
            record.ref[:, -1] = ref
            record.torque[:, -1] = self.controller.torque(x, ref, hold_xy)
        return record.result(single, self.controller.lean_limit_rad())


def _checked_start(x0: FloatArray, t_final: float, record_stride: int) -> FloatArray:
    """The (n, 8) start states (a copy) once the arguments of :meth:`ClosedLoopSimulator.run` are checked."""
    x = np.atleast_2d(x0).copy()
    if x.ndim != 2 or x.shape[1] != 8:
        raise ValueError(f"x0 must have shape (8,) or (n, 8), got {x0.shape}")
    if not np.all(np.isfinite(x)):
        raise ValueError("x0 must be finite")
    if not (t_final >= 0 and math.isfinite(t_final)):
        raise ValueError(f"t_final must be finite and >= 0, got {t_final}")
    if record_stride < 1:
        raise ValueError(f"record_stride must be >= 1, got {record_stride}")
    return x


def _hold_positions(
    x: FloatArray, lean_reference: LeanReference | None, hold: FloatArray | None
) -> FloatArray | None:
    """(n, 2) positions to hold: ``hold``, or in balancing mode by default the start positions."""
    n = x.shape[0]
    if lean_reference is None:
        return x[:, :2].copy() if hold is None else np.broadcast_to(np.asarray(hold, float), (n, 2))
    return None if hold is None else np.broadcast_to(np.asarray(hold, float), (n, 2))


def _push_forces(pushes: Sequence[Push], n_steps: int, dt: float) -> FloatArray:
    """(n_steps, 2) mean push force over each inner step (N)."""
    step_t = dt * np.arange(n_steps)
    forces = np.zeros((n_steps, 2))
    for push in pushes:
        forces += push.mean_force(step_t, dt)
    return forces


class _Recording:
    """The samples of a :meth:`ClosedLoopSimulator.run`, one every ``stride`` inner steps."""

    def __init__(self, x: FloatArray, n_steps: int, stride: int, dt: float) -> None:
        n = x.shape[0]
        n_rec = n_steps // stride + 1
        self.stride = stride
        self.t = dt * stride * np.arange(n_rec)
        self.state = np.empty((n, n_rec, 8))
        self.torque = np.empty((n, n_rec, 2))
        self.ref = np.empty((n, n_rec, 2))
        self.state[:, 0] = x

    def outer_step(self, first: int, states: FloatArray, torques: FloatArray, ref: FloatArray) -> None:
        """Record one outer period: inner steps ``first ..`` with their states, torques and reference."""
        stride = self.stride
        k = np.arange(first, first + states.shape[1])  # global index of the step start
        start = k % stride == 0
        self.torque[:, k[start] // stride] = torques[:, start]
        self.ref[:, k[start] // stride] = ref[:, None, :]
        end = (k + 1) % stride == 0
        self.state[:, (k[end] + 1) // stride] = states[:, end]

    def result(self, single: bool, lean_limit_rad: float) -> SimulationResult:
        """The :class:`SimulationResult` (one robot's arrays if ``single``)."""
        state_rec, torque_rec, ref_rec = self.state, self.torque, self.ref
        balanced, message = _assess(state_rec, self.t, lean_limit_rad)
        if single:
            state_rec, torque_rec, ref_rec = state_rec[0], torque_rec[0], ref_rec[0]
        return SimulationResult(
            t=self.t,
            state=state_rec,
            torque=torque_rec,
            lean_ref=ref_rec,
            balanced=balanced,
            success=bool(np.all(balanced)),
            message=message,
        )


def inner_loop_ode(model: Ballbot3D, controller: BalancingController) -> ca.Function:
    """The 3D model closed by the balancing controller in lean-tracking mode.

    Returns
    -------
    casadi.Function
        ``inner_loop_ode(x[8], lean_ref[2]) -> xdot[8]`` (continuous time, no
        sampling, no noise): the plant the motion-policy tracking law steers
        through the lean reference. Differentiate it with CasADi to linearise
        along a primitive.
    """
    x = ca.SX.sym("x", 8)
    ref = ca.SX.sym("lean_ref", 2)
    xdot = model.ode(x, controller.torque_sx(x, ref))
    return ca.Function("inner_loop_ode", [x, ref], [xdot], ["x", "lean_ref"], ["xdot"])


def _check_reference(value: FloatArray, n: int) -> FloatArray:
    ref = np.asarray(value, dtype=float)
    try:
        ref = np.broadcast_to(ref, (n, 2))
    except ValueError:
        raise ValueError(f"lean_reference must return shape ({n}, 2), got {ref.shape}") from None
    if not np.all(np.isfinite(ref)):
        raise ValueError("lean_reference returned a non-finite lean")
    return ref


def _assess(state: FloatArray, t: FloatArray, limit: float) -> tuple[np.ndarray, str]:
    lean = np.hypot(state[..., 4], state[..., 5])
    bad = ~np.isfinite(state).all(axis=-1) | ~(np.abs(state[..., 4:6]) <= limit).all(axis=-1)
    balanced = ~bad.any(axis=1)
    n = state.shape[0]
    if balanced.all():
        peak = float(np.degrees(np.nanmax(lean))) if lean.size else 0.0
        return balanced, f"{n} robot(s) stayed inside the balancing domain (peak lean {peak:.2f} deg)"
    first = np.where(bad.any(axis=0))[0][0]
    robot = int(np.where(bad[:, first])[0][0])
    return balanced, (
        f"{int((~balanced).sum())} of {n} robot(s) left the balancing domain "
        f"(|lean| > {math.degrees(limit):g} deg); first: robot {robot} at t = {t[first]:.3f} s"
    )


def simulate(
    model: Ballbot3D,
    controller: BalancingController,
    x0: FloatArray,
    t_final: float,
    *,
    lean_reference: LeanReference | None = None,
    outer_period_s: float = 0.01,
    pushes: Sequence[Push] = (),
    noise: SensorNoise | None = None,
    seed: int | None = None,
    dt: float = 1.0 / 500.0,
    hold: FloatArray | None = None,
    record_stride: int = 1,
    jit: bool = False,
) -> SimulationResult:
    """Simulate the 3D ballbot under the inner balancing loop.

    Parameters
    ----------
    model
        The 3D model.
    controller
        The balancing controller.
    x0
        (8,) or (n, 8) initial states.
    t_final
        Duration (s), rounded up to a whole number of outer periods.
    lean_reference
        None: balancing mode, holding each robot at its initial position (or
        ``hold``) with a zero lean reference. Otherwise a callable
        ``(t, x (n, 8)) -> (n, 2)`` sampled every ``outer_period_s`` with the
        measured states, held in between; the controller then tracks it
        without position feedback (unless ``hold`` is given).
    outer_period_s
        Outer-loop period (s); an integer multiple of ``dt``.
    pushes
        External horizontal forces on the body centre of mass.
    noise
        Measurement noise; None for perfect sensing.
    seed
        Seed of the noise generator.
    dt
        Inner-loop step (s).
    hold
        (2,) or (n, 2) hold positions for balancing mode.
    record_stride
        Record every this many inner steps (1: every step). The final state
        is the last sample only when the stride divides the number of steps.
    jit
        JIT-compile the step (see :class:`ClosedLoopSimulator`); pays off for
        long or batched runs.

    Returns
    -------
    SimulationResult
    """
    simulator = ClosedLoopSimulator(model, controller, dt=dt, outer_period_s=outer_period_s, jit=jit)
    return simulator.run(
        x0,
        t_final,
        lean_reference=lean_reference,
        pushes=pushes,
        noise=noise,
        seed=seed,
        hold=hold,
        record_stride=record_stride,
    )
