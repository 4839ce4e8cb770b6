"""The minimum-time limit: the fastest rest-to-rest move of the planar ballbot.

Move the ball a distance D along one axis, from rest (zero lean, lean rate and
velocity) to rest at D, as fast as the limits allow: ``|lean| <= L``,
``|lean rate| <= R`` and, optionally, ``|velocity| <= V``. The time T is the
yardstick of ``ballbotnav limit`` (docs/limits.md): a run's *arrival ratio* is
its run time over this minimum time.

Formulation. The lean ``phi`` is the input side of the problem: its
acceleration ``w = phi''`` is the control, piecewise constant on N intervals of
a normalised time grid ``s = t / T`` with T a decision variable (direct
multiple shooting, one RK4 step per interval, IPOPT). The ball then follows
from the *unactuated* row of the planar model's own equations of motion
(:class:`~ballbotnav.model.planar.PlanarBallbot`, ``M q'' + h = [tau; 0]``)::

    theta'' = -(M22 w + h2) / M21,   x'' = r (theta'' + w)

and the joint torque from the actuated row, ``tau = M11 theta'' + M12 w + h1``
(frictionless; joint friction only adds to the motor torque, it does not change
the motion or T). RK4 is exact for the lean (a quadratic per interval) and is
Simpson's rule for the ball, whose acceleration is a function of the lean alone.
The lean rate is linear on each interval, so its bound at the knots holds
everywhere; the lean, a quadratic per interval, lies in the convex hull of its
Bézier control points, and bounding those keeps it within ±L everywhere too.

The bound (docs/limits.md). With ``a, b, c`` the planar constants
(:meth:`BallbotParams.planar_constants`) the unactuated row reads, exactly::

    x'' = k(phi) + h(phi) phi'^2 - d/dt [F(phi) phi']
    k(phi) = b g sin(phi) / (a + b cos phi)
    h(phi) = r b sin(phi) (c + b cos phi) / (a + b cos phi)^2
    F(phi) = r (c + b cos phi) / (a + b cos phi)

The last term is a total derivative of a function of the lean, which is zero at
both ends: it adds nothing to the final velocity nor (integrated by parts) to
the distance. So ``D = int (T - t) e dt`` and ``int e dt = 0`` with the
*effective acceleration* ``e = k(phi) + h(phi) phi'^2``, ``|e| <= k(L) + h(L) R^2``,
and the bang-bang argument gives ``T >= 2 sqrt(D / (k(L) + h(L) R^2))``
(:func:`bang_bang_time`). For small leans ``k(L) ~ b g L / (a + b)`` (8.42 m/s²
per rad, 0.736 m/s² at 5°: less than ``g tan L`` = 0.858 m/s² because the ball's
own inertia and mass must be accelerated too). With the ``"linear"`` dynamics
``e = b g phi / (a + b)`` exactly and the bound is ``2 sqrt(D (a + b) / (b g L))``.

Limits of the problem. No torque bound is imposed, so the lean rate may switch
instantly between 0 and ±R: the torque is impulsive at those switches, and its
peak at the knots grows as the grid is refined (T converges, to first order in
``T / N``: about 0.4 % above the continuous optimum at N = 300). The
centripetal term ``h(L) R^2`` is 1.2 % of ``k(L)`` at the default 20°/s and
changes T by less than that; it grows with R², and from about 100°/s a lean
swinging at full rate just below L ("pumping") accelerates the ball faster than
any steady lean can. IPOPT finds such solutions at large R (1 m at 2000°/s: about
0.4 s instead of 2.35 s, with torques of 10⁵ N·m), which are physics of the
model with unbounded torque, not of the robot: use rates of tens of °/s, or the
``"linear"`` dynamics, where the steady-lean law is the exact limit as R grows.

Isotropy. The planar model is per axis, and the axes differ only by the body
inertia (``I_yy`` for x, ``I_xx`` for y), which enters only ``h`` (not ``k``):
the two axes' minimum times differ by a few parts in a million. A diagonal move of path
length D is taken to be the same problem along the diagonal, with the lean
magnitude bounded by L.
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Literal

import casadi as ca
import numpy as np

from ballbotnav.model.integrate import rk4_step
from ballbotnav.model.params import BallbotParams
from ballbotnav.model.planar import Axis, PlanarBallbot
from ballbotnav.primitives.ipopt import solve_outcome
from ballbotnav.types import FloatArray

DEFAULT_INTERVALS = 300
"""Intervals of the normalised time grid."""

DEFAULT_LEAN_RATE_LIMIT_DEG_S = 20.0
"""Default bound on the lean rate (°/s)."""

SOLVER_TOLERANCE = 1e-9
"""IPOPT's convergence tolerance (the objective T is of order seconds)."""

MAX_ITERATIONS = 500
"""IPOPT iteration limit."""

Dynamics = Literal["nonlinear", "linear"]
DYNAMICS: tuple[Dynamics, ...] = ("nonlinear", "linear")
"""The equations of motion a solver can use."""

_STATE = 4  # x, v, lean, lean rate
# Variable scaling of the NLP: x (m), v (m/s), lean (rad), lean rate (rad/s); control (rad/s^2); T (s).
_SCALE_STATE = np.array([1.0, 1.0, 0.1, 1.0])
_SCALE_CONTROL = 10.0
_SCALE_TIME = 1.0
_GUESS_SLACK = 1.3
"""The initial guess of T: the steady-lean bang-bang time plus the time to lean over and back (2 L / R), times this."""
_GUESS_LEAN_FRACTION = 0.9
"""The initial lean profile reaches this fraction of the lean bound."""
_MIN_TIME_FRACTION = 0.1
"""T is bounded below by this fraction of the bang-bang bound (keeps the mesh positive)."""


@dataclasses.dataclass(frozen=True)
class MinimumTimeProblem:
    """A rest-to-rest move and its limits.

    Attributes
    ----------
    distance_m
        Path length D (m), > 0.
    lean_limit_rad
        Bound L on ``|lean|`` (rad), in (0, π/2).
    lean_rate_limit_rad_s
        Bound R on ``|lean rate|`` (rad/s), > 0.
    speed_limit_m_s
        Bound V on ``|velocity|`` at the knots (m/s), or None for no cap.
    """

    distance_m: float
    lean_limit_rad: float
    lean_rate_limit_rad_s: float = math.radians(DEFAULT_LEAN_RATE_LIMIT_DEG_S)
    speed_limit_m_s: float | None = None


@dataclasses.dataclass(frozen=True, eq=False)
class MinimumTimeSolution:
    """The fastest move found and its profile at the N + 1 knots.

    Attributes
    ----------
    problem
        The move and its limits.
    duration_s
        The minimum time T (s).
    t, position, velocity, lean, lean_rate, torque
        (N + 1,) knot times (s), ball position (m) and velocity (m/s), lean
        (rad), lean rate (rad/s) and joint torque (N·m; at a knot, the torque
        at the start of the interval that follows, the last knot that of the end).
    lean_acceleration
        (N,) the control: lean acceleration on each interval (rad/s²).
    bound_s
        The bang-bang lower bound :func:`bang_bang_time` of this problem (s).
    status, iterations, solve_time_s
        IPOPT's return status, iteration count and wall time.
    """

    problem: MinimumTimeProblem
    duration_s: float
    t: FloatArray
    position: FloatArray
    velocity: FloatArray
    lean: FloatArray
    lean_rate: FloatArray
    torque: FloatArray
    lean_acceleration: FloatArray
    bound_s: float
    status: str
    iterations: int
    solve_time_s: float

    @property
    def peak_speed_m_s(self) -> float:
        """Largest ``|velocity|`` at the knots (m/s)."""
        return float(np.max(np.abs(self.velocity)))

    @property
    def peak_lean_rad(self) -> float:
        """Largest ``|lean|`` at the knots (rad)."""
        return float(np.max(np.abs(self.lean)))

    @property
    def peak_lean_rate_rad_s(self) -> float:
        """Largest ``|lean rate|`` (rad/s; exact, the lean rate is linear between knots)."""
        return float(np.max(np.abs(self.lean_rate)))

    def lean_state(self, t: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Lean, lean rate and lean acceleration at times ``t`` (exact: a quadratic per interval).

        Parameters
        ----------
        t
            Times in ``[0, T]`` (s).

        Returns
        -------
        lean, lean_rate, lean_acceleration : ndarray
            Same shape as ``t``.
        """
        t = np.clip(np.asarray(t, dtype=float), 0.0, self.duration_s)
        n = self.lean_acceleration.size
        k = np.minimum((t / self.duration_s * n).astype(int), n - 1)
        dt = t - self.t[k]
        w = self.lean_acceleration[k]
        return self.lean[k] + self.lean_rate[k] * dt + 0.5 * w * dt**2, self.lean_rate[k] + w * dt, w


class MinimumTimeSolver:
    """Minimum-time rest-to-rest moves on the planar model; one NLP, many solves.

    Parameters
    ----------
    params
        Physical parameters of the robot.
    axis
        The plane of the move (``"x"``: body inertia ``I_yy``; ``"y"``: ``I_xx``).
    intervals
        Intervals N of the normalised time grid.
    dynamics
        ``"nonlinear"`` (the planar model's equations of motion) or ``"linear"``
        (their linearisation upright at rest, :meth:`PlanarBallbot.linearize`,
        where the effective acceleration is exactly ``b g phi / (a + b)``).
    """

    def __init__(
        self,
        params: BallbotParams,
        axis: Axis = "x",
        intervals: int = DEFAULT_INTERVALS,
        dynamics: Dynamics = "nonlinear",
    ) -> None:
        if intervals < 2:
            raise ValueError(f"intervals must be >= 2, got {intervals}")
        if dynamics not in DYNAMICS:
            raise ValueError(f"dynamics must be one of {DYNAMICS}, got {dynamics!r}")
        self.params = params
        self.axis: Axis = axis
        self.intervals = int(intervals)
        self.dynamics: Dynamics = dynamics
        self.model = PlanarBallbot(params, axis)
        self._build()

    def _build(self) -> None:
        n, r = self.intervals, self.params.ball_radius_m
        z = ca.SX.sym("z", _STATE)
        w = ca.SX.sym("w")
        theta_acc, torque = self._inverse_dynamics(z, w)
        rhs = ca.vertcat(z[1], r * (theta_acc + w), z[3], w)
        self._ode = ca.Function("limit_ode", [z, w], [rhs])
        self._torque = ca.Function("limit_torque", [z, w], [torque])

        dt = ca.SX.sym("dt")
        step = ca.Function("limit_step", [z, w, dt], [rk4_step(lambda x: self._ode(x, w), z, dt)]).map(n)

        # The NLP in MX with the SX step mapped over the intervals: builds in ~0.1 s (as the shape planner).
        scaled_states = ca.MX.sym("states", _STATE, n + 1)
        scaled_controls = ca.MX.sym("controls", 1, n)
        scaled_time = ca.MX.sym("T")
        states = ca.diag(ca.DM(_SCALE_STATE)) @ scaled_states
        controls = _SCALE_CONTROL * scaled_controls
        h = _SCALE_TIME * scaled_time / n
        following = step(states[:, :-1], controls, ca.repmat(h, 1, n))
        defects = (following - states[:, 1:]) / ca.DM(_SCALE_STATE)
        # On each interval the lean is a quadratic with Bézier control points lean_k,
        # lean_k + h lean'_k / 2 and lean_k+1; it lies in their convex hull, so bounding the
        # middle one (the knots are bounded as variables) keeps it within ±L everywhere.
        control_points = states[2, :-1] + 0.5 * h * states[3, :-1]
        g = ca.vertcat(ca.vec(defects), ca.vec(control_points) / float(_SCALE_STATE[2]))
        self._defects = defects.numel()
        x = ca.vertcat(scaled_time, ca.vec(scaled_states), ca.vec(scaled_controls))
        nlp = {"x": x, "f": scaled_time, "g": g}
        options = {
            "print_time": False,
            "ipopt.print_level": 0,
            "ipopt.sb": "yes",
            "ipopt.max_iter": MAX_ITERATIONS,
            "ipopt.tol": SOLVER_TOLERANCE,
            "ipopt.acceptable_tol": 1e3 * SOLVER_TOLERANCE,
            "ipopt.constr_viol_tol": SOLVER_TOLERANCE,
            "ipopt.mu_strategy": "adaptive",
            "ipopt.linear_solver": "mumps",
        }
        self._solver = ca.nlpsol(f"minimum_time_{n}", "ipopt", nlp, options)

    def _inverse_dynamics(self, z: ca.SX, w: ca.SX) -> tuple[ca.SX, ca.SX]:
        """Ball-joint acceleration ``theta''`` and joint torque of a state ``[x, v, lean, lean rate]``
        and lean acceleration ``w``, from the planar model's two rows."""
        r = self.params.ball_radius_m
        if self.dynamics == "linear":
            # z' = A z + B tau in [theta, lean, theta', lean']: solve the lean row for tau.
            a_matrix, b_vector = self.model.linearize()
            planar = ca.vertcat(z[0] / r - z[2], z[2], z[1] / r - z[3], z[3])
            torque = (w - ca.dot(ca.DM(a_matrix[3]), planar)) / float(b_vector[3])
            return ca.dot(ca.DM(a_matrix[2]), planar) + float(b_vector[2]) * torque, torque
        q = ca.vertcat(z[0] / r - z[2], z[2])
        qd = ca.vertcat(z[1] / r - z[3], z[3])
        mass = self.model.mass_matrix(q)
        bias = self.model.bias(q, qd)
        theta_acc = -(mass[1, 1] * w + bias[1]) / mass[1, 0]
        return theta_acc, mass[0, 0] * theta_acc + mass[0, 1] * w + bias[0]

    def effective_acceleration_bound(self, lean_limit_rad: float, lean_rate_limit_rad_s: float) -> float:
        """``k(L) + h(L) R²``: the bound on the effective ball acceleration (m/s², module docstring)."""
        a, b, c = self.params.planar_constants(self.axis)
        g, r = self.params.gravity_m_s2, self.params.ball_radius_m
        if self.dynamics == "linear":
            return b * g * lean_limit_rad / (a + b)
        sin, cos = math.sin(lean_limit_rad), math.cos(lean_limit_rad)
        steady = b * g * sin / (a + b * cos)
        centripetal = r * b * sin * (c + b * cos) / (a + b * cos) ** 2
        return steady + centripetal * lean_rate_limit_rad_s**2

    def solve(self, problem: MinimumTimeProblem) -> MinimumTimeSolution:
        """The minimum time of one move and its profile.

        Parameters
        ----------
        problem
            The distance and the limits.

        Returns
        -------
        MinimumTimeSolution

        Raises
        ------
        InfeasibleError
            If IPOPT does not converge; the message names the move and IPOPT's status.
        """
        n = self.intervals
        bound = bang_bang_time(
            problem.distance_m,
            self.effective_acceleration_bound(problem.lean_limit_rad, problem.lean_rate_limit_rad_s),
        )
        lbx, ubx = self._bounds(problem, bound)
        x0 = np.clip(self._guess(problem), lbx, ubx)
        lean_bound = problem.lean_limit_rad / float(_SCALE_STATE[2])
        lbg = np.concatenate([np.zeros(self._defects), np.full(n, -lean_bound)])
        ubg = np.concatenate([np.zeros(self._defects), np.full(n, lean_bound)])
        start = time.perf_counter()
        solution = self._solver(x0=x0, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
        elapsed = time.perf_counter() - start
        status, iterations = solve_outcome(self._solver, f"minimum time of {problem.distance_m:g} m")
        duration, states, controls = self._unpack(np.asarray(solution["x"]).reshape(-1))
        torque = np.asarray(self._torque.map(n + 1)(states, np.append(controls, controls[-1]))).reshape(-1)
        return MinimumTimeSolution(
            problem=problem,
            duration_s=duration,
            t=np.linspace(0.0, duration, n + 1),
            position=states[0].copy(),
            velocity=states[1].copy(),
            lean=states[2].copy(),
            lean_rate=states[3].copy(),
            torque=torque,
            lean_acceleration=controls,
            bound_s=bound,
            status=status,
            iterations=iterations,
            solve_time_s=elapsed,
        )

    @staticmethod
    def _scaled(duration: float, states: FloatArray, controls: FloatArray) -> FloatArray:
        """The scaled decision vector ``[T, states (column-major), controls]``."""
        return np.concatenate(
            [[duration / _SCALE_TIME], (states / _SCALE_STATE[:, None]).reshape(-1, order="F"), controls / _SCALE_CONTROL]
        )

    def torque(self, solution: MinimumTimeSolution, t: FloatArray) -> FloatArray:
        """Joint torque (N·m) of a solution at times ``t`` (s), from its exact lean profile.

        Between the knots the torque follows the lean (a quadratic per interval),
        so this is the input that reproduces the move through the planar model.
        """
        t = np.asarray(t, dtype=float)
        lean, lean_rate, lean_acc = solution.lean_state(t.reshape(-1))
        states = np.vstack(
            [np.interp(t.reshape(-1), solution.t, solution.position), np.interp(t.reshape(-1), solution.t, solution.velocity), lean, lean_rate]
        )
        return np.asarray(self._torque.map(t.size)(states, lean_acc)).reshape(t.shape)

    def _unpack(self, vector: FloatArray) -> tuple[float, FloatArray, FloatArray]:
        n = self.intervals
        duration = float(vector[0]) * _SCALE_TIME
        states = vector[1 : 1 + _STATE * (n + 1)].reshape(_STATE, n + 1, order="F") * _SCALE_STATE[:, None]
        controls = vector[1 + _STATE * (n + 1) :] * _SCALE_CONTROL
        return duration, states, controls

    def _bounds(self, problem: MinimumTimeProblem, bound_s: float) -> tuple[FloatArray, FloatArray]:
        """Variable bounds: rest at both ends, lean, lean rate and speed limits at the knots."""
        n = self.intervals
        speed = math.inf if problem.speed_limit_m_s is None else problem.speed_limit_m_s
        limit = np.array([math.inf, speed, problem.lean_limit_rad, problem.lean_rate_limit_rad_s])
        upper = np.repeat((limit / _SCALE_STATE)[:, None], n + 1, axis=1)
        lower = -upper
        lower[:, 0] = upper[:, 0] = 0.0
        lower[:, -1] = upper[:, -1] = 0.0
        lower[0, -1] = upper[0, -1] = problem.distance_m / _SCALE_STATE[0]
        free_controls = np.full(n, math.inf)
        low = np.concatenate([[_MIN_TIME_FRACTION * bound_s / _SCALE_TIME], lower.reshape(-1, order="F"), -free_controls])
        high = np.concatenate([[math.inf], upper.reshape(-1, order="F"), free_controls])
        return low, high

    def _guess(self, problem: MinimumTimeProblem) -> FloatArray:
        """A plain accelerate-decelerate start: one sine period of lean, the ball on a smooth step."""
        n = self.intervals
        steady = self.effective_acceleration_bound(problem.lean_limit_rad, 0.0)
        duration = _GUESS_SLACK * (
            bang_bang_time(problem.distance_m, steady) + 2.0 * problem.lean_limit_rad / problem.lean_rate_limit_rad_s
        )
        if problem.speed_limit_m_s is not None:
            duration = max(duration, _GUESS_SLACK * 2.0 * problem.distance_m / problem.speed_limit_m_s)
        s = np.linspace(0.0, 1.0, n + 1)
        omega = 2.0 * math.pi / duration
        amplitude = _GUESS_LEAN_FRACTION * min(problem.lean_limit_rad, problem.lean_rate_limit_rad_s / omega)
        smooth = s**3 * (10.0 - 15.0 * s + 6.0 * s**2)
        states = np.vstack(
            [
                problem.distance_m * smooth,
                problem.distance_m / duration * 30.0 * s**2 * (1.0 - s) ** 2,
                amplitude * np.sin(2.0 * math.pi * s),
                amplitude * omega * np.cos(2.0 * math.pi * s),
            ]
        )
        controls = -amplitude * omega**2 * np.sin(2.0 * math.pi * (s[:-1] + 0.5 / n))
        return self._scaled(duration, states, controls)


def bang_bang_time(distance_m: float, acceleration_m_s2: float) -> float:
    """``2 sqrt(D / a)``: the rest-to-rest time with the acceleration switching once between ±a.

    Parameters
    ----------
    distance_m
        Distance D (m).
    acceleration_m_s2
        Bound a on the (effective) acceleration (m/s²).

    Returns
    -------
    float
        The time (s); no move with ``|acceleration| <= a`` is faster.
    """
    return 2.0 * math.sqrt(distance_m / acceleration_m_s2)
