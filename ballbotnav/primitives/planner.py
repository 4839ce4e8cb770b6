"""The optimal shape trajectory planner: direct collocation on the 3D model.

Given a desired (nonic) position trajectory, find the feasible trajectory of
the 3D ballbot that tracks it best (docs/method.md §4.2). The transcription:

* Each configuration variable ``q = [x, y, roll, pitch]`` is a C² piecewise
  quintic (:mod:`ballbotnav.primitives.hermite`) on a uniform mesh of N
  intervals; the decision variables are q, q' and q'' at the N + 1 knots.
* The dynamic constraint of the ballbot — the two unactuated (shape) rows of
  the 3D equations of motion, :attr:`Ballbot3D.shape_residual` — holds at the
  3 Radau IIA points of every interval (two inside, one at its right end,
  so every knot is collocated; the first knot is a trim and satisfies the
  rows by itself). A C² quintic has 3 free parameters per interval, so the
  two shape variables are fixed by the constraint and the two position
  variables carry the optimisation freedom.
* The ends are hard trim conditions, imposed as fixed variables: position on
  the grid, the trims' velocities, zero acceleration, zero lean, lean rate and
  lean acceleration. By default (``end_conditions: smooth``) linear
  constraints also make the ball trajectory C³ — its jerk is continuous at
  the knots and zero at both ends, as the desired nonic's is — and the cost
  has a ball-snap term, so the jerk builds up over a time set by the weights,
  not by the mesh. The inverse feed-forward lean, which follows the torque and
  hence the jerk, then starts and ends flat: at a junction the lean reference
  changes by ~0.01° in an outer period instead of ~0.4°. Those solves start
  from the optimum with plain trim ends (IPOPT converges far more reliably
  from there). ``free`` ends fix only positions and velocities (both end knots
  are then collocated), which breaks graceful junctions on purpose (the
  plain-prepares comparison).
* The lean magnitude ``hypot(roll, pitch)`` stays within the bound (less a
  small margin) at 6 evenly spaced points of every interval, knots included.
* The cost (:class:`PlannerSettings`: position, velocity and acceleration
  tracking plus lean, lean rate, lean acceleration and lean jerk penalties)
  is integrated by the same Radau rule (exactly for the lean terms).
  Exact tracking is impossible (the zero dynamics are unstable: the ball must
  move back before the body can lean forward), so the optimum trades position
  error in the middle for exact trim states at the ends.

The torques follow from the actuated rows afterwards (inverse dynamics), so
the NLP has no input variables. One NLP is built per mesh size (in MX, with
the SX shape rows mapped over the nodes, which builds in ~0.1 s where a fully
expanded SX NLP takes ~2 s) with the duration and the desired trajectory as
parameters, and reused for every primitive with that mesh. The initial guess
is the linearised inverse (:meth:`ShapePlanner.linear_guess`), from which
IPOPT typically converges in 4-5 iterations.
"""

from __future__ import annotations

import dataclasses
import time

import casadi as ca
import numpy as np

from ballbotnav.model.dynamics3d import Ballbot3D
from ballbotnav.primitives import hermite
from ballbotnav.primitives.ipopt import solve_outcome
from ballbotnav.primitives.nonic import NonicTrajectory
from ballbotnav.primitives.palette import PlannerSettings
from ballbotnav.primitives.primitive import SUCCESS_STATUSES
from ballbotnav.types import FloatArray

COLLOCATION_POINTS = 3
"""Radau IIA points per mesh interval (= free parameters of a C² quintic)."""

LEAN_CHECKS = 6
"""Points per mesh interval (evenly spaced, the last at the knot) where the lean bound is imposed."""

LEAN_MARGIN = 0.005
"""The NLP keeps the lean this fraction inside the bound at the check points, so
the quintic between them stays within the bound itself."""

_VARIABLES = 4  # x, y, roll, pitch
_TRIM_ROWS = np.arange(3 * _VARIABLES)
"""Decision rows fixed at a trim end: every value, rate and acceleration."""
_POSITION_STATE_ROWS = np.array([0, 1, 4, 5])
"""Decision rows fixed at a free end: the position and the velocity."""
_POS = slice(0, 2)
_SHAPE = slice(2, 4)
# Variable scaling of the NLP (value, rate, acceleration) per configuration variable.
_SCALE_VALUE = np.array([1.0, 1.0, 0.05, 0.05])
_SCALE_RATE = np.array([0.5, 0.5, 0.1, 0.1])
_SCALE_ACC = np.array([0.5, 0.5, 0.5, 0.5])
_GUESS_QUADRATURE = 801  # samples of the desired acceleration in the initial-guess convolution


@dataclasses.dataclass(frozen=True, eq=False)
class KnotTrajectory:
    """A planned trajectory at the mesh knots: q, q', q'' of [x, y, roll, pitch].

    Attributes
    ----------
    t
        (N + 1,) knot times (s).
    value, rate, acceleration
        (N + 1, 4) configuration, its first and second time derivative.
    """

    t: FloatArray
    value: FloatArray
    rate: FloatArray
    acceleration: FloatArray

    def sample(self, t: FloatArray, derivative: int = 0) -> FloatArray:
        """(M, 4) the C² quintic (or a derivative) at times ``t``."""
        return hermite.interpolate(self.t, self.value, self.rate, self.acceleration, t, derivative)


@dataclasses.dataclass(frozen=True, eq=False)
class PlanResult:
    """Outcome of one planner solve.

    Attributes
    ----------
    knots
        The optimal trajectory at the mesh knots.
    guess
        The initial guess built for this maneuver (before any warm start).
    status, iterations, cost, solve_time_s
        IPOPT's return status, iteration count, objective and wall time.
    """

    knots: KnotTrajectory
    guess: KnotTrajectory
    status: str
    iterations: int
    cost: float
    solve_time_s: float

    @property
    def success(self) -> bool:
        """True if IPOPT converged."""
        return self.status in SUCCESS_STATUSES


@dataclasses.dataclass(frozen=True, eq=False)
class Boundary:
    """Trim conditions at both ends of a maneuver (the start is at the origin)."""

    displacement: FloatArray
    start_velocity: FloatArray
    end_velocity: FloatArray
    duration_s: float

    def nonic(self) -> NonicTrajectory:
        """The desired position trajectory joining the two trims."""
        return NonicTrajectory.between(
            np.zeros(2), self.start_velocity, self.displacement, self.end_velocity, self.duration_s
        )


def _ipopt_options(settings: PlannerSettings) -> dict[str, object]:
    """CasADi and IPOPT options of the shape planner's NLP: quiet, MUMPS, adaptive barrier, the set tolerances."""
    return {
        "expand": settings.expand,
        "print_time": False,
        "ipopt.print_level": 0,
        "ipopt.sb": "yes",
        "ipopt.max_iter": settings.max_iterations,
        "ipopt.tol": settings.tolerance,
        "ipopt.acceptable_tol": 1e3 * settings.tolerance,
        "ipopt.constr_viol_tol": 1e-2 * settings.tolerance,
        "ipopt.mu_strategy": "adaptive",
        "ipopt.linear_solver": "mumps",
    }


class _Transcription:
    """The collocation NLP for one mesh size, built once and solved many times."""

    def __init__(self, model: Ballbot3D, settings: PlannerSettings, lean_bound_rad: float, intervals: int):
        n = intervals
        self.intervals = n
        nodes, weights = hermite.radau_iia()
        self.nodes = nodes
        basis = tuple(hermite.basis(nodes, k) for k in range(5))

        z = ca.MX.sym("z", 3 * _VARIABLES, n + 1)  # scaled [value; rate; acceleration]
        duration = ca.MX.sym("T")
        desired = ca.MX.sym("desired", 6, COLLOCATION_POINTS * n)  # [x, y, x', y', x'', y''] at the nodes
        spline = _Spline(z, duration / n, basis)
        residual = _shape_rows(model, spline, n)
        lean = _lean_ratio(spline, settings, lean_bound_rad)
        cost = _tracking_cost(spline, desired, settings, weights, n)

        inequalities = [ca.vec(lean)]
        equalities = [ca.vec(residual), *_end_equalities(model, spline, settings, n)]
        equality, inequality = ca.vertcat(*equalities), ca.vertcat(*inequalities)
        g = ca.vertcat(equality, inequality)
        self.lbg = np.concatenate([np.zeros(equality.numel()), np.full(inequality.numel(), -np.inf)])
        self.ubg = np.concatenate([np.zeros(equality.numel()), np.ones(inequality.numel())])
        nlp = {"x": ca.vec(z), "p": ca.vertcat(duration, ca.vec(desired)), "f": cost, "g": g}
        self.solver = ca.nlpsol(f"shape_planner_{n}", "ipopt", nlp, _ipopt_options(settings))
        self.end_conditions = settings.end_conditions
        self.scale = np.concatenate([_SCALE_VALUE, _SCALE_RATE, _SCALE_ACC])
        self.collocation_times = (np.arange(n)[None, :] + nodes[:, None]).reshape(-1)  # in units of h

    def pack(self, knots: KnotTrajectory) -> FloatArray:
        """Scaled decision vector of a knot trajectory (column-major)."""
        z = np.vstack([knots.value.T, knots.rate.T, knots.acceleration.T]) / self.scale[:, None]
        return z.reshape(-1, order="F")

    def unpack(self, vector: FloatArray, t: FloatArray) -> KnotTrajectory:
        """Knot trajectory of a scaled decision vector."""
        z = np.asarray(vector, dtype=float).reshape(3 * _VARIABLES, self.intervals + 1, order="F")
        z = z * self.scale[:, None]
        return KnotTrajectory(t=t, value=z[0:4].T.copy(), rate=z[4:8].T.copy(), acceleration=z[8:12].T.copy())

    def bounds(self, boundary: Boundary) -> tuple[FloatArray, FloatArray]:
        """Bounds of the decision vector: free inside, fixed trim states at the ends."""
        n = self.intervals
        lower = np.full((3 * _VARIABLES, n + 1), -np.inf)
        upper = np.full((3 * _VARIABLES, n + 1), np.inf)
        for column, position, velocity in (
            (0, np.zeros(2), boundary.start_velocity),
            (n, boundary.displacement, boundary.end_velocity),
        ):
            fixed = np.zeros(3 * _VARIABLES)
            fixed[0:2] = position
            fixed[4:6] = velocity
            pinned = _TRIM_ROWS if self.end_conditions != "free" else _POSITION_STATE_ROWS
            lower[pinned, column] = upper[pinned, column] = fixed[pinned] / self.scale[pinned]
        return lower.reshape(-1, order="F"), upper.reshape(-1, order="F")


class _Spline:
    """The C² piecewise quintic of the scaled knot variables ``z`` (mesh step ``h``), as CasADi expressions.

    ``q``, ``qd``, ``qdd`` and ``qddd`` are the configuration and its first
    three time derivatives at the Radau nodes (``basis`` holds the Hermite
    basis at the nodes for derivatives 0 to 4), columns ordered all intervals
    at node 0, then node 1, then node 2.
    """

    def __init__(self, z: ca.MX, h: ca.MX, basis: tuple[FloatArray, ...]) -> None:
        self.h = h
        self.basis = basis
        self.value = ca.diag(ca.DM(_SCALE_VALUE)) @ z[0:4, :]
        self.rate = ca.diag(ca.DM(_SCALE_RATE)) @ z[4:8, :]
        self.acc = ca.diag(ca.DM(_SCALE_ACC)) @ z[8:12, :]
        value, rate, acc = self.value, self.rate, self.acc
        self.ends = (
            value[:, :-1], h * rate[:, :-1], h**2 * acc[:, :-1],
            value[:, 1:], h * rate[:, 1:], h**2 * acc[:, 1:],
        )
        b0, b1, b2, b3, _ = basis
        self.q = ca.horzcat(*[self.at(b0[i]) for i in range(COLLOCATION_POINTS)])
        self.qd = ca.horzcat(*[self.at(b1[i]) for i in range(COLLOCATION_POINTS)]) / h
        self.qdd = ca.horzcat(*[self.at(b2[i]) for i in range(COLLOCATION_POINTS)]) / h**2
        self.qddd = ca.horzcat(*[self.at(b3[i]) for i in range(COLLOCATION_POINTS)]) / h**3
        # column order: all intervals at node 0, then node 1, then node 2
        q, qd, qdd = self.q, self.qd, self.qdd
        self.x_full = ca.vertcat(q[_POS, :], qd[_POS, :], q[_SHAPE, :], qd[_SHAPE, :])
        self.xdot_full = ca.vertcat(qd[_POS, :], qdd[_POS, :], qd[_SHAPE, :], qdd[_SHAPE, :])

    def at(self, weights_row: FloatArray) -> ca.MX:
        """(4, N) the quintic of every interval at one point, given the six Hermite weights there."""
        return sum(float(weights_row[m]) * self.ends[m] for m in range(6))


def _shape_rows(model: Ballbot3D, spline: _Spline, n: int) -> ca.MX:
    """The shape rows of the equations of motion at the collocation nodes (scaled by the gravity torque)."""
    # The last node of the last interval is the final knot, a fixed trim state that
    # satisfies the shape rows by itself; leave it out (its constraint has no gradient).
    keep = np.arange(COLLOCATION_POINTS * n) != COLLOCATION_POINTS * n - 1
    columns = [int(i) for i in np.flatnonzero(keep)]
    residual = model.shape_residual.map(COLLOCATION_POINTS * n)(spline.x_full, spline.xdot_full)
    return residual[:, columns] / model.gravity_torque_scale


def _lean_ratio(spline: _Spline, settings: PlannerSettings, lean_bound_rad: float) -> ca.MX:
    """Squared lean over the squared bound (less the margin) at the check points; the NLP keeps it <= 1."""
    # Lean bound on a uniform grid of LEAN_CHECKS points per interval (the last is the knot).
    checks = hermite.basis(np.arange(1, LEAN_CHECKS + 1) / LEAN_CHECKS, 0)
    value = spline.value
    knot_shape = value[_SHAPE, :] if settings.end_conditions == "free" else value[_SHAPE, 1:-1]
    shape = ca.horzcat(*[spline.at(checks[i])[_SHAPE, :] for i in range(LEAN_CHECKS - 1)], knot_shape)
    bound2 = (lean_bound_rad * (1.0 - LEAN_MARGIN)) ** 2
    return (shape[0, :] ** 2 + shape[1, :] ** 2) / bound2


def _tracking_cost(
    spline: _Spline, desired: ca.MX, settings: PlannerSettings, weights: FloatArray, n: int
) -> ca.MX:
    """The cost: the tracking and lean penalties (and the ball snap), integrated by the Radau rule."""
    q, qd, qdd, qddd, h = spline.q, spline.qd, spline.qdd, spline.qddd, spline.h
    w = np.repeat(weights, n)  # matches the column order of q
    error = q[_POS, :] - desired[0:2, :]
    velocity_error = qd[_POS, :] - desired[2:4, :]
    integrand = (
        settings.tracking_weight * ca.sum1(error**2)
        + settings.velocity_tracking_weight * ca.sum1(velocity_error**2)
        + settings.acceleration_tracking_weight * ca.sum1((qdd[_POS, :] - desired[4:6, :]) ** 2)
        + settings.lean_weight * ca.sum1(q[_SHAPE, :] ** 2)
        + settings.lean_rate_weight * ca.sum1(qd[_SHAPE, :] ** 2)
        + settings.lean_acceleration_weight * ca.sum1(qdd[_SHAPE, :] ** 2)
        + settings.lean_jerk_weight * ca.sum1(qddd[_SHAPE, :] ** 2)
    )
    if settings.snap_weight > 0.0:
        b4 = spline.basis[4]
        snap = ca.horzcat(*[spline.at(b4[i])[_POS, :] for i in range(COLLOCATION_POINTS)]) / h**4
        integrand = integrand + settings.snap_weight * ca.sum1(snap**2)
    return ca.dot(ca.DM(w), integrand.T) / n


def _end_equalities(model: Ballbot3D, spline: _Spline, settings: PlannerSettings, n: int) -> list[ca.MX]:
    """The equality constraints of the end conditions: a C³ ball (``smooth``), collocated ends (``free``)."""
    equalities = []
    if settings.end_conditions == "smooth":
        # C³ ball trajectory: its jerk is continuous at the interior knots and zero at both ends.
        jerk_left = spline.at(hermite.basis(np.zeros(1), 3)[0])  # (4, n) h³ × jerk at each interval's start
        jerk_right = spline.at(hermite.basis(np.ones(1), 3)[0])  # (4, n) h³ × jerk at each interval's end
        equalities.append(ca.vec(jerk_right[_POS, :-1] - jerk_left[_POS, 1:]))
        equalities.append(jerk_left[_POS, 0])
        equalities.append(jerk_right[_POS, n - 1])
    elif settings.end_conditions == "free":
        # The end knots are not trims: collocate the first one too (the last is a Radau point).
        value, rate, acc = spline.value, spline.rate, spline.acc
        first = ca.vertcat(value[_POS, 0], rate[_POS, 0], value[_SHAPE, 0], rate[_SHAPE, 0])
        first_dot = ca.vertcat(rate[_POS, 0], acc[_POS, 0], rate[_SHAPE, 0], acc[_SHAPE, 0])
        last = COLLOCATION_POINTS * n - 1
        x_full, xdot_full = spline.x_full, spline.xdot_full
        equalities.append(model.shape_residual(first, first_dot) / model.gravity_torque_scale)
        equalities.append(model.shape_residual(x_full[:, last], xdot_full[:, last]) / model.gravity_torque_scale)
    return equalities


class ShapePlanner:
    """Plans maneuvers on the 3D model; caches one compiled NLP per mesh size.

    Parameters
    ----------
    model
        The 3D ballbot model whose shape rows are the dynamic constraint.
    settings
        Mesh, weights and solver settings.
    lean_bound_rad
        Largest allowed lean magnitude ``hypot(roll, pitch)`` (rad).
    """

    def __init__(self, model: Ballbot3D, settings: PlannerSettings, lean_bound_rad: float) -> None:
        self.model = model
        self.settings = settings
        self.lean_bound_rad = float(lean_bound_rad)
        self._trim_planner: ShapePlanner | None = None
        self._transcriptions: dict[int, _Transcription] = {}
        p = model.params
        constants = [p.planar_constants(axis) for axis in ("y", "x")]  # roll <- y, pitch <- x
        g, r = p.gravity_m_s2, p.ball_radius_m
        # Steady acceleration per lean k = b g / (a + b), zero-dynamics rate w (docs/method.md §2.2).
        self._lean_gain = np.array([b * g / (a + b) for a, b, _ in constants])
        self._omega = np.sqrt([b * g / (r * (c + b)) for _, b, c in constants])

    def transcription(self, intervals: int) -> _Transcription:
        """The NLP for ``intervals`` mesh intervals (built on first use)."""
        if intervals not in self._transcriptions:
            self._transcriptions[intervals] = _Transcription(
                self.model, self.settings, self.lean_bound_rad, intervals
            )
        return self._transcriptions[intervals]

    def _trim_solution(self, intervals: int, x0: FloatArray, parameters: FloatArray, boundary: Boundary) -> FloatArray:
        """The optimum with plain trim ends from ``x0``: the start point of a ``smooth`` solve."""
        if self._trim_planner is None:
            settings = dataclasses.replace(self.settings, end_conditions="trim", snap_weight=0.0)
            self._trim_planner = ShapePlanner(self.model, settings, self.lean_bound_rad)
        nlp = self._trim_planner.transcription(intervals)
        lbx, ubx = nlp.bounds(boundary)
        solution = nlp.solver(x0=x0, p=parameters, lbx=lbx, ubx=ubx, lbg=nlp.lbg, ubg=nlp.ubg)
        return np.asarray(solution["x"]).reshape(-1)

    def linear_guess(self, boundary: Boundary, intervals: int) -> KnotTrajectory:
        """Initial guess: the desired nonic and the lean of the linearised inverse.

        Linearised, the shape row of each axis reads
        ``lean'' - w² lean = -(w² / k) p''`` with ``k = b g / (a + b)`` the
        steady acceleration per lean and ``w² = b g / (r (c + b))``. Its bounded,
        non-causal solution ``lean = (w / 2k) ∫ exp(-w |t - s|) p''(s) ds`` leans
        before the motion starts; the end conditions clip it at the ends.
        """
        t = np.linspace(0.0, boundary.duration_s, intervals + 1)
        nonic = boundary.nonic()
        tau = np.linspace(0.0, boundary.duration_s, _GUESS_QUADRATURE)
        weights = np.full(tau.size, tau[1] - tau[0])
        weights[[0, -1]] *= 0.5
        acc_fine = nonic.evaluate(tau, 2)[:, [1, 0]]  # roll follows y, pitch follows x
        lag = t[:, None] - tau[None, :]
        kernel = np.exp(-self._omega[:, None, None] * np.abs(lag)) * weights  # (2, N+1, M)
        half = self._omega / (2.0 * self._lean_gain)
        lean = half[:, None] * np.einsum("anm,ma->an", kernel, acc_fine)
        lean_rate = -(half * self._omega)[:, None] * np.einsum("anm,ma->an", kernel * np.sign(lag), acc_fine)
        acc = nonic.evaluate(t, 2)
        lean_acc = self._omega[:, None] ** 2 * (lean - acc[:, [1, 0]].T / self._lean_gain[:, None])
        value = np.hstack([nonic.evaluate(t, 0), lean.T])
        rate = np.hstack([nonic.evaluate(t, 1), lean_rate.T])
        return KnotTrajectory(t=t, value=value, rate=rate, acceleration=np.hstack([acc, lean_acc.T]))

    def solve(
        self,
        name: str,
        boundary: Boundary,
        warm_start: PlanResult | None = None,
    ) -> PlanResult:
        """Plan one maneuver.

        Parameters
        ----------
        name
            The primitive's name, for error messages.
        boundary
            Its trim conditions and duration.
        warm_start
            A solved, similar maneuver. If it has the same mesh size, its
            correction of its own initial guess is added to this maneuver's guess.

        Returns
        -------
        PlanResult

        Raises
        ------
        InfeasibleError
            If IPOPT does not converge; the message names the primitive and
            IPOPT's return status.
        """
        intervals = self.settings.mesh_intervals(boundary.duration_s)
        nlp = self.transcription(intervals)
        guess = self.linear_guess(boundary, intervals)
        x0 = nlp.pack(guess)
        if warm_start is not None and warm_start.knots.t.size == intervals + 1:
            x0 = x0 + (nlp.pack(warm_start.knots) - nlp.pack(warm_start.guess))
        lbx, ubx = nlp.bounds(boundary)
        x0 = np.clip(x0, lbx, ubx)
        nodes_t = nlp.collocation_times * (boundary.duration_s / intervals)
        nonic = boundary.nonic()
        desired = np.hstack([nonic.evaluate(nodes_t, k) for k in range(3)])  # (3N, 6), NLP column order
        parameters = np.concatenate([[boundary.duration_s], desired.reshape(-1)])
        start = time.perf_counter()
        if self.settings.end_conditions == "smooth":
            x0 = self._trim_solution(intervals, x0, parameters, boundary)
        solution = nlp.solver(x0=x0, p=parameters, lbx=lbx, ubx=ubx, lbg=nlp.lbg, ubg=nlp.ubg)
        elapsed = time.perf_counter() - start
        status, iterations = solve_outcome(nlp.solver, f"primitive '{name}'")
        knots = nlp.unpack(np.asarray(solution["x"]).reshape(-1), guess.t)
        return PlanResult(
            knots=_exact_ends(knots, boundary, trim=self.settings.end_conditions != "free"),
            guess=guess,
            status=status,
            iterations=iterations,
            cost=float(solution["f"]),
            solve_time_s=elapsed,
        )


def _exact_ends(knots: KnotTrajectory, boundary: Boundary, *, trim: bool) -> KnotTrajectory:
    """The end knots' fixed variables restated exactly (unscaled): the trim states, or only
    the positions and velocities for free ends."""
    value, rate, acceleration = knots.value.copy(), knots.rate.copy(), knots.acceleration.copy()
    if trim:
        value[[0, -1]] = 0.0
        rate[[0, -1]] = 0.0
        acceleration[[0, -1]] = 0.0
    value[0, :2] = 0.0
    value[-1, :2] = boundary.displacement
    rate[0, :2] = boundary.start_velocity
    rate[-1, :2] = boundary.end_velocity
    return KnotTrajectory(t=knots.t, value=value, rate=rate, acceleration=acceleration)
