"""The motion-policy tracking law: a time-varying LQR on the position state.

The outer loop of docs/method.md §3 maps the error of the 4D position state
``s = [x, y, x', y']`` to a lean correction added to the feed-forward lean,
which the inner balancing loop tracks:

    lean_ref(t) = lean_ff(t) + K(t) (s_ref(t) - s),     lean = [roll, pitch].

Design model
------------
The reduced model has the position state as its state and the lean as its
input. Along a primitive, the unactuated (shape) rows of the 3D dynamics
(:attr:`Ballbot3D.shape_residual`) tie the ball acceleration ``[x'', y'']`` to
the lean: holding the planned lean rates and lean accelerations, the implicit
function theorem gives

    A(t) = [[0, I], [dF/ds]],   B(t) = [[0], [dF/dlean]],

with ``F`` the ball acceleration solved from the shape rows. At a trim (zero
lean, rate and acceleration) ``dF/ds = 0`` and ``dF/dlean = [[0, k], [k, 0]]``
with ``k = b g / (a + b) ≈ 8.42 m/s² per rad`` (docs/method.md §2.2) for every trim
velocity, so every trim has the same LQR gain, and that gain commutes with the
90° turns (:func:`turn_gain`).

Gain schedule
-------------
``-P' = A^T P + P A - P B R^{-1} B^T P + Q`` is integrated backwards from the
end trim's ARE solution, so ``K(t_f)`` is the end trim's gain; over the first
``start_blend_s`` seconds the gain and the cost matrix are blended smoothly
(C², quintic smoothstep) into the start trim's ARE gain and matrix, so
``K(0)`` is the start trim's gain. Consecutive policies therefore join with
equal gains.

Feed-forward
------------
The inner loop tracks a lean reference with a lag (its lean-tracking closed
loop has a pole near -2.9 rad/s), so asking it for the planned lean leaves the
ball far behind the plan (measured on the default palette: the nominal run
leaves D'(t) even from the exact start). :func:`feedforward_lean` instead
inverts the inner law: it returns the lean reference at which the balancing
controller, at the planned state, produces the planned (inverse-dynamics)
torque, so the nominal closed loop reproduces the primitive. The outer loop
holds its reference over a period, so the synthesis averages this inverse over
each period (see :mod:`ballbotnav.policies.synthesis`). At trims it is zero.
"""

from __future__ import annotations

import dataclasses
import math

import casadi as ca
import numpy as np

from ballbotnav.control.balancing import BalancingController
from ballbotnav.control.settings import TrackingConfig
from ballbotnav.control.turns import lean_quarter_turn  # noqa: F401  (re-exported: its home before the split)
from ballbotnav.model.dynamics3d import Ballbot3D
from ballbotnav.types import FloatArray

POSITION_SIZE = 4
LEAN_SIZE = 2

RICCATI_MAX_STEP_S = 2e-3
"""Default largest RK4 step of the backward Riccati integration (s)."""
_INVERSE_STEPS = 30
_INVERSE_TOL = 1e-14


# ---------------------------------------------------------------------- reduced model
def reduced_jacobians_function(model: Ballbot3D) -> ca.Function:
    """``reduced(x[8], xdot[8]) -> (A[4x4], B[4x2])``: the reduced model's linearisation.

    ``F(s, lean)`` is the ball acceleration that satisfies the shape rows of
    the 3D dynamics with the lean rates and accelerations of ``(x, xdot)``;
    ``A = [[0, I], [dF/ds]]``, ``B = [[0], [dF/dlean]]`` at ``(x, xdot)``.
    """
    x = ca.SX.sym("x", 8)
    xdot = ca.SX.sym("xdot", 8)
    residual = model.shape_residual(x, xdot)
    jac_acc = ca.jacobian(residual, xdot[[2, 3]])
    jac_state = ca.jacobian(residual, x[[0, 1, 2, 3]])
    jac_lean = ca.jacobian(residual, x[[4, 5]])
    d_state = -ca.solve(jac_acc, jac_state)
    d_lean = -ca.solve(jac_acc, jac_lean)
    a = ca.vertcat(ca.horzcat(ca.DM.zeros(2, 2), ca.DM.eye(2)), d_state)
    b = ca.vertcat(ca.DM.zeros(2, 2), d_lean)
    return ca.Function("reduced_jacobians", [x, xdot], [a, b], ["x", "xdot"], ["A", "B"])


def linearize_reduced(
    model: Ballbot3D,
    full_state: FloatArray,
    full_state_derivative: FloatArray,
    jacobians: ca.Function | None = None,
) -> tuple[FloatArray, FloatArray]:
    """Reduced-model linearisation along a trajectory.

    Parameters
    ----------
    model
        The 3D model.
    full_state, full_state_derivative
        (N, 8) planned states and their time derivatives.
    jacobians
        :func:`reduced_jacobians_function` of ``model``, if already built.

    Returns
    -------
    A : ndarray (N, 4, 4)
    B : ndarray (N, 4, 2)
    """
    x = np.atleast_2d(np.asarray(full_state, dtype=float))
    xdot = np.atleast_2d(np.asarray(full_state_derivative, dtype=float))
    if x.shape != xdot.shape or x.shape[1] != 8:
        raise ValueError(f"states and derivatives must both be (N, 8), got {x.shape} and {xdot.shape}")
    n = x.shape[0]
    fn = (jacobians if jacobians is not None else reduced_jacobians_function(model)).map(n)
    a, b = fn(x.T, xdot.T)
    # casadi stacks mapped matrix outputs horizontally: (4, 4 N) and (4, 2 N)
    a = np.asarray(a).reshape(POSITION_SIZE, n, POSITION_SIZE).transpose(1, 0, 2) + 0.0
    b = np.asarray(b).reshape(POSITION_SIZE, n, LEAN_SIZE).transpose(1, 0, 2) + 0.0
    return a, b


def trim_jacobians(model: Ballbot3D, velocity: FloatArray = (0.0, 0.0)) -> tuple[FloatArray, FloatArray]:
    """Reduced-model ``(A (4, 4), B (4, 2))`` at the trim moving with ``velocity`` (2,) m/s."""
    v = np.asarray(velocity, dtype=float).reshape(2)
    x = np.zeros(8)
    x[2:4] = v
    xdot = np.zeros(8)
    xdot[0:2] = v
    a, b = linearize_reduced(model, x[None], xdot[None])
    return a[0], b[0]


# ---------------------------------------------------------------------- LQR pieces
def lqr(a: FloatArray, b: FloatArray, q: FloatArray, r: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Infinite-horizon LQR: gain ``K`` (u = -K x) and the ARE solution ``P``.

    Parameters
    ----------
    a, b, q, r
        (n, n), (n, m), (n, n), (m, m).

    Returns
    -------
    K : ndarray (m, n)
    P : ndarray (n, n), symmetric
    """
    import scipy.linalg  # noqa: PLC0415 - 0.3 s to import; only gain design needs it

    p = scipy.linalg.solve_continuous_are(a, b, q, r)
    p = 0.5 * (p + p.T)
    return np.linalg.solve(r, b.T @ p), p


def riccati_backward(
    t: FloatArray,
    a: FloatArray,
    b: FloatArray,
    q: FloatArray,
    r: FloatArray,
    p_final: FloatArray,
    *,
    max_step: float = RICCATI_MAX_STEP_S,
) -> FloatArray:
    """Integrate the Riccati differential equation backwards from ``P(t_f) = p_final``.

    ``-P' = A^T P + P A - P S P + Q``, ``S = B R^{-1} B^T``, with ``A(t)`` and
    ``S(t)`` linear between the samples. Classical RK4, backwards over every sample
    interval in equal sub-steps of at most ``max_step`` seconds, so the
    kinks of the interpolated ``A``, ``B`` fall on step boundaries; the
    global error is O(h^4).

    Parameters
    ----------
    t
        (N,) increasing sample times (s).
    a, b
        (N, n, n) and (N, n, m) linearisation at the samples.
    q, r
        (n, n) and (m, m) weights.
    p_final
        (n, n) terminal cost matrix.
    max_step
        Largest RK4 step (s).

    Returns
    -------
    ndarray (N, n, n)
        ``P`` at the sample times, symmetrised.
    """
    t = np.asarray(t, dtype=float)
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    n = a.shape[-1]
    if t.ndim != 1 or t.size < 2 or np.any(np.diff(t) <= 0):
        raise ValueError("riccati_backward needs at least two strictly increasing sample times")
    if a.shape != (t.size, n, n) or b.shape[:2] != (t.size, n):
        raise ValueError(f"A must be (N, n, n) and B (N, n, m) with N = {t.size}, got {a.shape}, {b.shape}")
    if not max_step > 0.0:
        raise ValueError(f"max_step must be > 0, got {max_step}")
    r_inv = np.linalg.inv(np.asarray(r, dtype=float))
    q = np.asarray(q, dtype=float)
    s_mat = b @ r_inv @ np.swapaxes(b, 1, 2)  # B R^{-1} B^T at the samples, (N, n, n)

    def slope(p: FloatArray, ak: FloatArray, sk: FloatArray) -> FloatArray:
        # dP/dtau in reversed time tau = -t
        return ak.T @ p + p @ ak - p @ sk @ p + q

    out = np.empty((t.size, n, n))
    p = 0.5 * (np.asarray(p_final, dtype=float) + np.asarray(p_final, dtype=float).T)
    out[-1] = p
    for k in range(t.size - 2, -1, -1):
        span = t[k + 1] - t[k]
        steps = max(1, int(math.ceil(span / max_step - 1e-12)))
        h = span / steps
        for j in range(steps):
            # weights of sample k+1 at the step's start, middle and end (moving backwards)
            w0, w1 = 1.0 - j / steps, 1.0 - (j + 0.5) / steps
            w2 = 1.0 - (j + 1) / steps
            a0, a1, a2 = (w * a[k + 1] + (1.0 - w) * a[k] for w in (w0, w1, w2))
            s0, s1, s2 = (w * s_mat[k + 1] + (1.0 - w) * s_mat[k] for w in (w0, w1, w2))
            k1 = slope(p, a0, s0)
            k2 = slope(p + 0.5 * h * k1, a1, s1)
            k3 = slope(p + 0.5 * h * k2, a1, s1)
            k4 = slope(p + h * k3, a2, s2)
            p = p + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
            p = 0.5 * (p + p.T)
        out[k] = p
    return out


def smoothstep_down(t: FloatArray, width: float) -> FloatArray:
    """C² blend weight: 1 at t <= 0, 0 at t >= ``width``, quintic smoothstep between."""
    t = np.asarray(t, dtype=float)
    if width <= 0.0:
        return np.where(t <= 0.0, 1.0, 0.0)
    u = np.clip(t / width, 0.0, 1.0)
    return 1.0 - u**3 * (10.0 - 15.0 * u + 6.0 * u**2)


@dataclasses.dataclass(frozen=True, eq=False)
class TrackingLaw:
    """A designed time-varying tracking law.

    Attributes
    ----------
    t : ndarray (N,)
        Sample times (s).
    gain : ndarray (N, 2, 4)
        ``K(t)``: lean correction ``[roll, pitch]`` (rad) per error of
        ``[x, y, x', y']`` (rad/m, rad s/m).
    cost : ndarray (N, 4, 4)
        The (blended) Riccati solution ``P(t)``: symmetric positive definite;
        ``e^T P e`` is the cost-to-go of the linearised closed loop.
    riccati : ndarray (N, 4, 4)
        The unblended backward Riccati solution.
    """

    t: FloatArray
    gain: FloatArray
    cost: FloatArray
    riccati: FloatArray


def design_tracking_law(
    t: FloatArray,
    a: FloatArray,
    b: FloatArray,
    config: TrackingConfig,
    start_trim: tuple[FloatArray, FloatArray],
    end_trim: tuple[FloatArray, FloatArray],
) -> TrackingLaw:
    """Time-varying LQR along a linearised trajectory, pinned to the trims' gains.

    Parameters
    ----------
    t
        (N,) sample times, from 0 (s).
    a, b
        (N, 4, 4), (N, 4, 2) reduced-model linearisation (:func:`linearize_reduced`).
    config
        Weights and blend time.
    start_trim, end_trim
        ``(K (2, 4), P (4, 4))`` of the start and end trims (:func:`lqr` on
        :func:`trim_jacobians`).

    Returns
    -------
    TrackingLaw
        ``gain[-1]`` equals the end trim's gain and ``gain[0]`` the start
        trim's gain exactly.
    """
    t = np.asarray(t, dtype=float)
    k_start, p_start = (np.asarray(m, dtype=float) for m in start_trim)
    k_end, p_end = (np.asarray(m, dtype=float) for m in end_trim)
    r = config.R
    riccati = riccati_backward(t, a, b, config.Q, r, p_end)
    gain = np.linalg.solve(r, np.swapaxes(b, 1, 2) @ riccati)
    width = min(config.start_blend_s, 0.5 * float(t[-1] - t[0]))
    w = smoothstep_down(t - t[0], width)[:, None, None]
    gain = w * k_start + (1.0 - w) * gain
    cost = w * p_start + (1.0 - w) * riccati
    gain[0] = k_start
    gain[-1] = k_end
    cost[0] = p_start
    cost[-1] = p_end
    return TrackingLaw(t=t, gain=gain, cost=0.5 * (cost + np.swapaxes(cost, 1, 2)), riccati=riccati)


# ---------------------------------------------------------------------- feed-forward
def plan_torque(model: Ballbot3D, full_state: FloatArray, full_state_derivative: FloatArray) -> FloatArray:
    """Ball torques (N, 2) that produce the planned accelerations (frictionless inverse dynamics).

    The state derivative is affine in the torque, ``f(x, u) = f(x, 0) + G(x) u``;
    the torque is the least-squares solution on the four acceleration rows
    (exact for a feasible trajectory).
    """
    x = np.atleast_2d(np.asarray(full_state, dtype=float))
    xdot = np.atleast_2d(np.asarray(full_state_derivative, dtype=float))
    rows = [2, 3, 6, 7]
    zero = np.zeros((x.shape[0], 2))
    f0 = model.f(x, zero)
    g = np.stack([model.f(x, zero + e) - f0 for e in np.eye(2)], axis=-1)[:, rows, :]
    target = (xdot - f0)[:, rows]
    gram = np.swapaxes(g, 1, 2) @ g
    return np.linalg.solve(gram, np.einsum("nki,nk->ni", g, target)[..., None])[..., 0]


def feedforward_lean(controller: BalancingController, full_state: FloatArray, torque: FloatArray) -> FloatArray:
    """Lean references (N, 2) ``[roll, pitch]`` at which the lean-tracking law gives ``torque``.

    Per plane the law is ``tau = tau_trim(ref) - k_phi (phi - ref) - k_phi' phi'``;
    ``tau_trim(ref) + k_phi ref`` is strictly monotone for the balancing
    gains, and Newton's method solves it to rounding. The controller's
    friction feed-forward is not part of the inversion: it cancels the plant's
    friction.
    """
    x = np.atleast_2d(np.asarray(full_state, dtype=float))
    tau = np.atleast_2d(np.asarray(torque, dtype=float))
    out = np.empty((x.shape[0], 2))
    # plane x: torque column 0, lean pitch (x[5], rate x[7]) -> reference column 1; plane y: roll.
    for axis, column, lean, rate, ref_column in (("x", 0, 5, 7, 1), ("y", 1, 4, 6, 0)):
        k = controller.gains[axis].K
        target = tau[:, column] + k[1] * x[:, lean] + k[3] * x[:, rate]
        slope0 = float(controller.trim_torque_slope(0.0, axis)) + k[1]
        ref = target / slope0
        for _ in range(_INVERSE_STEPS):
            value = controller.trim_torque(ref, axis) + k[1] * ref - target
            step = value / (controller.trim_torque_slope(ref, axis) + k[1])
            ref = ref - step
            if np.max(np.abs(step), initial=0.0) <= _INVERSE_TOL:
                break
        out[:, ref_column] = ref
    return out
