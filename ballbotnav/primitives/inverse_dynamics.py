"""Feed-forward torques and shape residuals of stored trajectories.

The planner only constrains the unactuated rows of the dynamics; the ball
torques follow from the actuated rows. The model's ODE is affine in the torque,
``xdot = F(x) + G(x) u``, so along a feasible trajectory the torque is the
exact (least-squares) solution of ``G_a(x) u = a - F_a(x)`` on the four
acceleration rows ``a``.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ballbotnav.model.dynamics3d import Ballbot3D
from ballbotnav.types import FloatArray

_ACCELERATION_ROWS = [2, 3, 6, 7]


class InverseDynamics:
    """Torque and shape-residual evaluation for batches of (state, state derivative).

    Parameters
    ----------
    model
        The 3D model (with or without friction) whose actuated rows give the torque.
    """

    def __init__(self, model: Ballbot3D) -> None:
        self.model = model
        x = ca.SX.sym("x", 8)
        xdot = ca.SX.sym("xdot", 8)
        u = ca.SX.sym("u", 2)
        f = model.ode(x, u)
        drift = ca.substitute(f, u, ca.DM.zeros(2))[_ACCELERATION_ROWS]
        gain = ca.jacobian(f, u)[_ACCELERATION_ROWS, :]
        rhs = xdot[_ACCELERATION_ROWS] - drift
        torque = ca.solve(gain.T @ gain, gain.T @ rhs)
        self._torque = ca.Function("inverse_dynamics", [x, xdot], [ca.cse(torque)], ["x", "xdot"], ["u"])

    def torque(self, state: FloatArray, state_derivative: FloatArray) -> FloatArray:
        """Ball torques (M, 2) in N·m that produce ``state_derivative`` at ``state``, both (M, 8)."""
        state = np.atleast_2d(np.asarray(state, dtype=float))
        state_derivative = np.atleast_2d(np.asarray(state_derivative, dtype=float))
        return np.asarray(self._torque(state.T, state_derivative.T)).T.reshape(-1, 2)

    def residual_ratio(self, state: FloatArray, state_derivative: FloatArray) -> FloatArray:
        """Shape residual (M, 2) divided by the gravity torque scale ``m_b g l``."""
        return self.model.residual(state, state_derivative) / self.model.gravity_torque_scale
