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
import numpy as np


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


def elementary_rotation(axis: str, angle: ca.SX) -> ca.SX:
    """Rotation matrix about the body axis ``axis`` ("x", "y" or "z") by ``angle``."""
    c, s = ca.cos(angle), ca.sin(angle)
    if axis == "x":
        return ca.vertcat(ca.horzcat(1, 0, 0), ca.horzcat(0, c, -s), ca.horzcat(0, s, c))
    if axis == "y":
        return ca.vertcat(ca.horzcat(c, 0, s), ca.horzcat(0, 1, 0), ca.horzcat(-s, 0, c))
    if axis == "z":
        return ca.vertcat(ca.horzcat(c, -s, 0), ca.horzcat(s, c, 0), ca.horzcat(0, 0, 1))
    raise ValueError(f"axis must be 'x', 'y' or 'z', got {axis!r}")


def rotation_chain(
    axes: tuple[str, ...], angles: list[ca.SX], rates: list[ca.SX]
) -> tuple[ca.SX, ca.SX]:
    """Orientation and body-frame angular velocity of a chain of elementary rotations.

    ``R = R_axes[0](angles[0]) R_axes[1](angles[1]) ...``; each rotation turns
    about an axis of the frame produced by the rotations before it, so the
    body angular velocity is the sum of each joint axis times its rate,
    expressed in the body frame through the rotations after it.

    Returns
    -------
    rotation : SX (3, 3)
    omega_body : SX (3, 1)
    """
    unit = {"x": ca.DM([1, 0, 0]), "y": ca.DM([0, 1, 0]), "z": ca.DM([0, 0, 1])}
    mats = [elementary_rotation(a, q) for a, q in zip(axes, angles, strict=True)]
    rotation = ca.DM.eye(3)
    for mat in mats:
        rotation = ca.mtimes(rotation, mat)
    omega = ca.SX.zeros(3)
    for i, (axis, rate) in enumerate(zip(axes, rates, strict=True)):
        contribution = unit[axis] * rate
        for mat in mats[i + 1 :]:
            contribution = ca.mtimes(mat.T, contribution)
        omega = omega + contribution
    return rotation, omega


def block_solve(mass: ca.SX, rhs: ca.SX, k: int) -> ca.SX:
    """Solve ``mass @ acc = rhs`` using a constant leading ``k x k`` block.

    When ``mass[:k, :k]`` does not depend on any symbol (true for the ball
    coordinates of a ballbot) the solve reduces to the ``(n-k) x (n-k)`` Schur
    complement, which keeps the symbolic expression small; otherwise a generic
    symbolic solve is used.
    """
    lead = mass[:k, :k]
    if not lead.is_constant():
        return ca.solve(mass, rhs)
    lead_inv = ca.DM(np.linalg.inv(np.array(ca.DM(lead))))
    upper, lower, corner = mass[:k, k:], mass[k:, :k], mass[k:, k:]
    schur = corner - ca.mtimes([lower, lead_inv, upper])
    rhs_top, rhs_bottom = rhs[:k], rhs[k:]
    acc_bottom = _small_solve(schur, rhs_bottom - ca.mtimes([lower, lead_inv, rhs_top]))
    acc_top = ca.mtimes(lead_inv, rhs_top - ca.mtimes(upper, acc_bottom))
    return ca.vertcat(acc_top, acc_bottom)


def _small_solve(matrix: ca.SX, rhs: ca.SX) -> ca.SX:
    """Explicit solve for a 2x2 system (Cramer's rule), generic solve otherwise."""
    if matrix.shape != (2, 2):
        return ca.solve(matrix, rhs)
    det = matrix[0, 0] * matrix[1, 1] - matrix[0, 1] * matrix[1, 0]
    return ca.vertcat(
        matrix[1, 1] * rhs[0] - matrix[0, 1] * rhs[1],
        matrix[0, 0] * rhs[1] - matrix[1, 0] * rhs[0],
    ) / det
