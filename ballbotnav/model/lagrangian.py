"""Equations of motion from a Lagrangian by CasADi automatic differentiation.

Given symbolic generalised coordinates ``q``, velocities ``qd``, the kinetic
energy ``T(q, qd)`` and the potential energy ``V(q)``, the Euler-Lagrange
equations read ``M(q) qdd + h(q, qd) = Q`` with

* ``M = d^2 T / d qd^2`` (the mass matrix),
* ``h = (d/dq (dT/dqd)) qd - dT/dq + dV/dq`` (Coriolis, centrifugal and gravity
  terms, ``C(q, qd) qd + G(q)``).

Nothing here knows about the ballbot; :mod:`ballbotnav.model.dynamics3d` and
:mod:`ballbotnav.model.planar` write the energies from their kinematics and
let this module differentiate them.
"""

from __future__ import annotations

import dataclasses

import casadi as ca


@dataclasses.dataclass(frozen=True)
class LagrangianTerms:
    """Symbolic pieces of ``M(q) qdd + h(q, qd) = Q``.

    Attributes
    ----------
    mass
        ``M(q)`` (n, n) SX.
    bias
        ``h(q, qd) = C(q, qd) qd + G(q)`` (n, 1) SX.
    gravity
        ``G(q) = dV/dq`` (n, 1) SX.
    """

    mass: ca.SX
    bias: ca.SX
    gravity: ca.SX


def euler_lagrange(q: ca.SX, qd: ca.SX, kinetic: ca.SX, potential: ca.SX) -> LagrangianTerms:
    """Differentiate the energies into mass matrix and bias terms.

    Parameters
    ----------
    q, qd
        Column SX symbols of the coordinates and velocities, same length n.
    kinetic
        Scalar SX kinetic energy ``T(q, qd)``, quadratic in ``qd``.
    potential
        Scalar SX potential energy ``V(q)``.

    Returns
    -------
    LagrangianTerms
    """
    momentum = ca.gradient(kinetic, qd)
    mass = ca.simplify(ca.jacobian(momentum, qd))
    gravity = ca.gradient(potential, q)
    bias = ca.mtimes(ca.jacobian(momentum, q), qd) - ca.gradient(kinetic, q) + gravity
    return LagrangianTerms(mass=mass, bias=bias, gravity=gravity)


def angular_velocity_body(rotation: ca.SX, q: ca.SX, qd: ca.SX) -> ca.SX:
    """Body-frame angular velocity of the rotation matrix ``R(q)``.

    Uses ``skew(omega_body) = R^T dR/dt`` with ``dR/dt`` from the Jacobian of
    ``R`` along ``qd``.
    """
    rdot = ca.reshape(ca.jtimes(ca.vec(rotation), q, qd), 3, 3)
    skew = ca.mtimes(rotation.T, rdot)
    return ca.vertcat(skew[2, 1], skew[0, 2], skew[1, 0])


def rot_x(angle: ca.SX) -> ca.SX:
    """Rotation matrix about the x axis by ``angle`` (right hand)."""
    c, s = ca.cos(angle), ca.sin(angle)
    return ca.vertcat(ca.horzcat(1, 0, 0), ca.horzcat(0, c, -s), ca.horzcat(0, s, c))


def rot_y(angle: ca.SX) -> ca.SX:
    """Rotation matrix about the y axis by ``angle`` (right hand)."""
    c, s = ca.cos(angle), ca.sin(angle)
    return ca.vertcat(ca.horzcat(c, 0, s), ca.horzcat(0, 1, 0), ca.horzcat(-s, 0, c))
