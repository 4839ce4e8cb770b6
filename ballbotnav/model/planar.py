"""The planar ballbot: a ball and a body leaning in one vertical plane.

Coordinates ``[theta, phi]``: ``theta`` is the ball angle relative to the body
(the actuated motor angle), ``phi`` the absolute body lean; the ball centre is
at ``r (theta + phi)`` along the axis of the plane. The equations of motion
``M q'' + C q' + G = [tau; 0]`` (docs/method.md §2.2) are derived from the kinetic
and potential energies by CasADi automatic differentiation.

Plane ``"x"`` is the motion along x, with the body tilting about y (pitch,
``I_yy``); plane ``"y"`` the motion along y, tilting about x (roll, ``I_xx``).
"""

from __future__ import annotations

from typing import Literal

import casadi as ca
import numpy as np

from ballbotnav.model.lagrangian import euler_lagrange
from ballbotnav.model.params import BallbotParams
from ballbotnav.types import FloatArray

PLANAR_STATE_SIZE = 4

Axis = Literal["x", "y"]


class PlanarBallbot:
    """Nonlinear planar ballbot in the state ``[theta, phi, theta', phi']``.

    Parameters
    ----------
    params
        Physical parameters.
    axis
        ``"x"`` (body inertia ``I_yy``) or ``"y"`` (``I_xx``).
    friction
        Add the joint friction ``D_c sgn(theta') + D_v theta'`` (sgn smoothed
        by tanh) to the actuated row.

    Attributes
    ----------
    ode : casadi.Function
        ``ode(z[4], u) -> zdot[4]``.
    mass_matrix : casadi.Function
        ``mass_matrix(q[2]) -> M[2x2]``.
    bias : casadi.Function
        ``bias(q[2], qd[2]) -> C q' + G``.
    energy_function : casadi.Function
        ``energy(z[4]) -> E`` (J).
    """

    def __init__(self, params: BallbotParams, axis: Axis, friction: bool = False) -> None:
        if axis not in ("x", "y"):
            raise ValueError(f"axis must be 'x' or 'y', got {axis!r}")
        self.params = params
        self.axis: Axis = axis
        self.friction = bool(friction)
        self.body_inertia = params.body_inertia(axis)
        self._build()

    def _build(self) -> None:
        p = self.params
        r, l, g = p.ball_radius_m, p.com_height_m, p.gravity_m_s2
        q = ca.SX.sym("q", 2)
        qd = ca.SX.sym("qd", 2)
        theta, phi = q[0], q[1]
        ball = r * (theta + phi)
        com = ca.vertcat(ball + l * ca.sin(phi), l * ca.cos(phi))
        ball_rate = ca.jtimes(ball, q, qd)
        com_velocity = ca.jtimes(com, q, qd)
        ball_spin = qd[0] + qd[1]
        kinetic = (
            0.5 * p.ball_mass_kg * ball_rate**2
            + 0.5 * p.ball_inertia_kgm2 * ball_spin**2
            + 0.5 * p.body_mass_kg * ca.dot(com_velocity, com_velocity)
            + 0.5 * self.body_inertia * qd[1] ** 2
        )
        potential = p.body_mass_kg * g * com[1]
        terms = euler_lagrange(q, qd, kinetic, potential)

        z = ca.SX.sym("z", PLANAR_STATE_SIZE)
        u = ca.SX.sym("u")
        qz, qdz = z[0:2], z[2:4]
        mass = ca.substitute(terms.mass, q, qz)
        bias = ca.substitute(ca.substitute(terms.bias, q, qz), qd, qdz)
        torque = u
        if self.friction:
            torque = u - (
                p.coulomb_friction_nm * ca.tanh(qdz[0] / p.coulomb_smoothing_rad_s)
                + p.viscous_friction_nms * qdz[0]
            )
        acc = ca.solve(mass, ca.vertcat(torque, 0) - bias)
        zdot = ca.vertcat(qdz, acc)
        self.ode = ca.Function("planar_ode", [z, u], [zdot], ["z", "u"], ["zdot"])
        self.mass_matrix = ca.Function("planar_mass", [q], [terms.mass], ["q"], ["M"])
        self.bias = ca.Function("planar_bias", [q, qd], [terms.bias], ["q", "qd"], ["h"])
        energy = ca.substitute(ca.substitute(kinetic + potential, q, qz), qd, qdz)
        self.energy_function = ca.Function("planar_energy", [z], [energy], ["z"], ["E"])
        self._jacobians = ca.Function(
            "planar_jacobians", [z, u], [ca.jacobian(zdot, z), ca.jacobian(zdot, u)]
        )

    def f(self, z: FloatArray, u: FloatArray | float) -> FloatArray:
        """State derivative, vectorised: z (..., 4), u (...) -> (..., 4)."""
        z = np.asarray(z, dtype=float)
        u = np.asarray(u, dtype=float)
        shape = np.broadcast_shapes(z.shape[:-1], u.shape)
        zs = np.broadcast_to(z, shape + (PLANAR_STATE_SIZE,)).reshape(-1, PLANAR_STATE_SIZE).T
        us = np.broadcast_to(u, shape).reshape(1, -1)
        return np.asarray(self.ode(zs, us)).T.reshape(shape + (PLANAR_STATE_SIZE,))

    def linearize(
        self, z0: FloatArray | None = None, u0: float = 0.0
    ) -> tuple[FloatArray, FloatArray]:
        """Linearisation ``z' = A z + B u`` at ``(z0, u0)`` (default: upright at rest).

        Returns
        -------
        A : ndarray (4, 4)
        B : ndarray (4,)
        """
        z0 = np.zeros(PLANAR_STATE_SIZE) if z0 is None else np.asarray(z0, dtype=float).reshape(4)
        a, b = self._jacobians(z0, float(u0))
        return np.asarray(a) + 0.0, np.asarray(b).reshape(PLANAR_STATE_SIZE) + 0.0  # + 0.0 clears -0.0

    def energy(self, z: FloatArray) -> FloatArray:
        """Total mechanical energy (J) of planar states (..., 4) -> (...)."""
        z = np.asarray(z, dtype=float)
        batch = z.shape[:-1]
        return np.asarray(self.energy_function(z.reshape(-1, PLANAR_STATE_SIZE).T)).reshape(batch)


def planar_from_full(x: FloatArray, r: float, axis: Axis) -> FloatArray:
    """Map full states (..., 8) to the planar states (..., 4) of one axis.

    Plane x: ``theta = x / r - pitch``, ``phi = pitch``; plane y:
    ``theta = y / r - roll``, ``phi = roll``.
    """
    x = np.asarray(x, dtype=float)
    if axis == "x":
        pos, vel, lean, lean_rate = x[..., 0], x[..., 2], x[..., 5], x[..., 7]
    elif axis == "y":
        pos, vel, lean, lean_rate = x[..., 1], x[..., 3], x[..., 4], x[..., 6]
    else:
        raise ValueError(f"axis must be 'x' or 'y', got {axis!r}")
    return np.stack([pos / r - lean, lean, vel / r - lean_rate, lean_rate], axis=-1)


def full_from_planar(z: FloatArray, r: float, axis: Axis) -> FloatArray:
    """Embed planar states (..., 4) of one axis into full states (..., 8), other axis at rest."""
    z = np.asarray(z, dtype=float)
    out = np.zeros(z.shape[:-1] + (8,))
    theta, phi, theta_rate, phi_rate = (z[..., i] for i in range(4))
    pos, vel = r * (theta + phi), r * (theta_rate + phi_rate)
    if axis == "x":
        out[..., 0], out[..., 2], out[..., 5], out[..., 7] = pos, vel, phi, phi_rate
    elif axis == "y":
        out[..., 1], out[..., 3], out[..., 4], out[..., 6] = pos, vel, phi, phi_rate
    else:
        raise ValueError(f"axis must be 'x' or 'y', got {axis!r}")
    return out
