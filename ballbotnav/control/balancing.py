"""The inner balancing controller: per-axis LQR on the planar linearisation.

Each vertical plane has its own LQR gain ``K = [k_theta, k_phi, k_theta', k_phi']``
on the planar state ``z = [theta, phi, theta', phi']`` (docs/method.md §2.2),
computed from the planar linearisation at rest with the weights of
:class:`BalancingConfig`. The torque of one plane is

``tau = tau_trim(phi_ref) - k_phi (phi - phi_ref) - k_phi' phi'
        - w [k_theta (theta - theta_hold) + k_theta' theta']``

* ``tau_trim(phi_ref) = a (b g / r) sin(phi_ref) / (a + b cos(phi_ref))`` is the
  torque that holds a constant lean ``phi_ref`` (phi' = phi'' = 0) in the
  planar model, so a constant lean reference is tracked without offset.
* **Lean tracking** (``w = 0``, ``hold=None``): only the lean terms act; the
  ball position and speed are left to the outer motion-policy tracking law,
  which steers them through the lean reference.
* **Balancing mode** (``w = 1``, ``hold=[x, y]``): the full LQR about rest at
  the hold position; with a zero lean reference this is exactly
  ``tau = -K (z - [x_hold / r, 0, 0, 0])`` and the robot holds the hold position.
* **Friction compensation** (``BalancingController(..., friction=True)``, for a
  plant with joint friction): the modelled friction
  ``D_c tanh(theta' / eps) + D_v theta'`` at the measured joint speed is added
  to the torque. Without it the viscous friction alone destabilises the LQR
  designed on the frictionless linearisation.

The same law is available as a CasADi expression (:meth:`BalancingController.torque_sx`)
for embedding in compiled closed-loop steps and linearisations.
"""

from __future__ import annotations

import dataclasses
import math

import casadi as ca
import numpy as np

from ballbotnav.control.settings import BalancingConfig
from ballbotnav.model.params import BallbotParams
from ballbotnav.model.planar import PlanarBallbot
from ballbotnav.types import FloatArray

AXES = ("x", "y")


@dataclasses.dataclass(frozen=True)
class AxisGain:
    """The LQR design of one plane.

    Attributes
    ----------
    axis : str
        ``"x"`` or ``"y"``.
    K : ndarray (4,)
        Gain with ``tau = -K z`` on ``[theta, phi, theta', phi']``.
    A, B : ndarray (4, 4), (4,)
        Planar linearisation the gain was designed on.
    riccati : ndarray (4, 4)
        Solution of the continuous algebraic Riccati equation.
    closed_loop_eigenvalues : ndarray (4,) complex
        Eigenvalues of ``A - B K``.
    """

    axis: str
    K: FloatArray
    A: FloatArray
    B: FloatArray
    riccati: FloatArray
    closed_loop_eigenvalues: FloatArray

    @property
    def open_loop_eigenvalues(self) -> FloatArray:
        """Eigenvalues of ``A`` (complex, (4,))."""
        return np.linalg.eigvals(self.A)


def lqr_gain(a: FloatArray, b: FloatArray, q: FloatArray, r: float) -> tuple[FloatArray, FloatArray]:
    """Continuous-time LQR gain ``K`` (``u = -K z``) and Riccati solution for a single input.

    Parameters
    ----------
    a : (n, n)
    b : (n,)
    q : (n, n) state weight
    r : scalar input weight

    Returns
    -------
    K : (n,)
    P : (n, n)
    """
    bcol = np.asarray(b, dtype=float).reshape(-1, 1)
    rmat = np.array([[float(r)]])
    import scipy.linalg  # noqa: PLC0415 - 0.3 s to import; only gain design needs it

    riccati = scipy.linalg.solve_continuous_are(np.asarray(a, dtype=float), bcol, np.asarray(q, dtype=float), rmat)
    gain = np.linalg.solve(rmat, bcol.T @ riccati).reshape(-1)
    return gain, riccati


class BalancingController:
    """Per-axis balancing LQR that tracks a body-lean reference.

    Parameters
    ----------
    params
        Physical parameters (the planar linearisations are taken from them).
    config
        LQR weights and optional torque limit.
    friction
        Feed forward the modelled joint friction (use with a plant built with
        ``friction=True``).

    Attributes
    ----------
    gains : dict[str, AxisGain]
        ``gains["x"]`` (pitch plane, I_yy) and ``gains["y"]`` (roll plane, I_xx).
    """

    def __init__(
        self, params: BallbotParams, config: BalancingConfig | None = None, *, friction: bool = False
    ) -> None:
        self.params = params
        self.config = BalancingConfig() if config is None else config
        self.friction = bool(friction)
        q = np.diag(np.asarray(self.config.q_diag, dtype=float))
        gains = {}
        for axis in AXES:
            a, b = PlanarBallbot(params, axis).linearize()
            k, p = lqr_gain(a, b, q, self.config.r_weight)
            eig = np.linalg.eigvals(a - np.outer(b, k))
            gains[axis] = AxisGain(axis=axis, K=k, A=a, B=b, riccati=p, closed_loop_eigenvalues=eig)
        self.gains: dict[str, AxisGain] = gains
        self._k = np.stack([gains["x"].K, gains["y"].K])  # rows: tau_x, tau_y
        self._trim = {axis: params.planar_constants(axis)[:2] for axis in AXES}
        self._torque_function = self._build_function()

    # --------------------------------------------------------------- pieces
    def trim_torque(self, lean: FloatArray, axis: str) -> FloatArray:
        """Torque that holds a constant lean (rad) in plane ``axis`` (vectorised)."""
        a, b = self._trim[axis]
        p = self.params
        lean = np.asarray(lean, dtype=float)
        return a * (b * p.gravity_m_s2 / p.ball_radius_m) * np.sin(lean) / (a + b * np.cos(lean))

    def trim_torque_slope(self, lean: FloatArray, axis: str) -> FloatArray:
        """Derivative of :meth:`trim_torque` with respect to the lean (N·m/rad, vectorised)."""
        a, b = self._trim[axis]
        p = self.params
        cos = np.cos(np.asarray(lean, dtype=float))
        return a * (b * p.gravity_m_s2 / p.ball_radius_m) * (a * cos + b) / (a + b * cos) ** 2

    def torque_sx(
        self, x: ca.SX, lean_ref: ca.SX, hold: ca.SX | None = None, hold_weight: ca.SX | float = 0.0
    ) -> ca.SX:
        """The control law as a CasADi expression.

        Parameters
        ----------
        x
            (8,) full state (SX or MX).
        lean_ref
            (2,) lean reference ``[roll, pitch]`` (rad).
        hold
            (2,) hold position ``[x, y]`` (m); only used where ``hold_weight`` is 1.
        hold_weight
            0 for lean tracking, 1 for balancing mode (position hold).

        Returns
        -------
        SX (2,)
            ``[tau_x, tau_y]`` (N·m).
        """
        p = self.params
        r, g = p.ball_radius_m, p.gravity_m_s2
        hold = ca.DM.zeros(2) if hold is None else hold
        out = []
        # plane x: position x[0], speed x[2], lean pitch x[5], rate x[7], reference lean_ref[1]
        for row, (axis, pos, vel, lean, rate, ref, hpos) in enumerate(
            (("x", x[0], x[2], x[5], x[7], lean_ref[1], hold[0]), ("y", x[1], x[3], x[4], x[6], lean_ref[0], hold[1]))
        ):
            k = self._k[row]
            a, b = self._trim[axis]
            theta_err = (pos - hpos) / r - lean
            theta_rate = vel / r - rate
            trim = a * (b * g / r) * ca.sin(ref) / (a + b * ca.cos(ref))
            tau = (
                trim
                - k[1] * (lean - ref)
                - k[3] * rate
                - hold_weight * (k[0] * theta_err + k[2] * theta_rate)
            )
            if self.friction:
                tau = tau + p.coulomb_friction_nm * ca.tanh(theta_rate / p.coulomb_smoothing_rad_s)
                tau = tau + p.viscous_friction_nms * theta_rate
            if self.config.torque_limit_nm is not None:
                lim = self.config.torque_limit_nm
                tau = ca.fmin(ca.fmax(tau, -lim), lim)
            out.append(tau)
        return ca.vertcat(*out)

    def _build_function(self) -> ca.Function:
        x = ca.SX.sym("x", 8)
        ref = ca.SX.sym("lean_ref", 2)
        hold = ca.SX.sym("hold", 2)
        w = ca.SX.sym("w")
        return ca.Function(
            "balancing_torque",
            [x, ref, hold, w],
            [self.torque_sx(x, ref, hold, w)],
            ["x", "lean_ref", "hold", "hold_weight"],
            ["u"],
        )

    @property
    def torque_function(self) -> ca.Function:
        """``balancing_torque(x[8], lean_ref[2], hold[2], hold_weight) -> u[2]`` (SX Function)."""
        return self._torque_function

    # --------------------------------------------------------------- numpy
    def torque(
        self, x: FloatArray, lean_ref: FloatArray | None = None, hold: FloatArray | None = None
    ) -> FloatArray:
        """Ball-motor torques, vectorised over leading batch dimensions.

        Parameters
        ----------
        x
            (..., 8) full states.
        lean_ref
            (..., 2) lean references ``[roll, pitch]`` (rad); None means zero.
        hold
            (..., 2) hold positions (m) for balancing mode; None means lean
            tracking without position or speed feedback.

        Returns
        -------
        ndarray (..., 2)
            ``[tau_x, tau_y]`` (N·m).
        """
        x = np.asarray(x, dtype=float)
        ref = np.zeros(2) if lean_ref is None else np.asarray(lean_ref, dtype=float)
        weight = 0.0 if hold is None else 1.0
        hold_arr = np.zeros(2) if hold is None else np.asarray(hold, dtype=float)
        shape = np.broadcast_shapes(x.shape[:-1], ref.shape[:-1], hold_arr.shape[:-1])
        r = self.params.ball_radius_m
        x = np.broadcast_to(x, shape + (8,))
        ref = np.broadcast_to(ref, shape + (2,))
        hold_arr = np.broadcast_to(hold_arr, shape + (2,))
        out = np.empty(shape + (2,))
        planes = (
            (0, "x", x[..., 0], x[..., 2], x[..., 5], x[..., 7], ref[..., 1], hold_arr[..., 0]),
            (1, "y", x[..., 1], x[..., 3], x[..., 4], x[..., 6], ref[..., 0], hold_arr[..., 1]),
        )
        for row, axis, pos, vel, lean, rate, lref, hpos in planes:
            k = self._k[row]
            tau = self.trim_torque(lref, axis) - k[1] * (lean - lref) - k[3] * rate
            theta_rate = vel / r - rate
            if weight:
                tau = tau - (k[0] * ((pos - hpos) / r - lean) + k[2] * theta_rate)
            if self.friction:
                p = self.params
                tau = tau + p.coulomb_friction_nm * np.tanh(theta_rate / p.coulomb_smoothing_rad_s)
                tau = tau + p.viscous_friction_nms * theta_rate
            if self.config.torque_limit_nm is not None:
                tau = np.clip(tau, -self.config.torque_limit_nm, self.config.torque_limit_nm)
            out[..., row] = tau
        return out

    def lean_limit_rad(self) -> float:
        """The balancing-domain lean limit (rad)."""
        return math.radians(self.params.balancing_lean_limit_deg)
