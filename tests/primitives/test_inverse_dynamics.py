"""Feed-forward torques: inverse dynamics inverts the model's ODE."""

from __future__ import annotations

import numpy as np
import pytest

from ballbotnav.model.dynamics3d import Ballbot3D
from ballbotnav.model.params import BallbotParams
from ballbotnav.primitives.inverse_dynamics import InverseDynamics

TORQUE_TOL = 1e-8
"""N·m; the solve is exact on feasible accelerations."""


@pytest.mark.parametrize("friction", [False, True])
def test_torque_reproduces_the_input(friction: bool) -> None:
    model = Ballbot3D(BallbotParams(), friction=friction)
    inverse = InverseDynamics(model)
    rng = np.random.default_rng(1)
    x = rng.normal(scale=[0.5, 0.5, 0.4, 0.4, 0.05, 0.05, 0.2, 0.2], size=(50, 8))
    u = rng.normal(scale=5.0, size=(50, 2))
    xdot = model.f(x, u)
    np.testing.assert_allclose(inverse.torque(x, xdot), u, atol=TORQUE_TOL)
    # a feasible derivative satisfies the shape rows
    assert np.abs(inverse.residual_ratio(x, xdot)).max() < 1e-10


def test_trim_needs_no_torque_without_friction() -> None:
    inverse = InverseDynamics(Ballbot3D(BallbotParams()))
    x = np.array([[1.0, 2.0, 0.5, -0.25, 0, 0, 0, 0]])
    xdot = np.array([[0.5, -0.25, 0, 0, 0, 0, 0, 0]])
    np.testing.assert_allclose(inverse.torque(x, xdot), 0.0, atol=TORQUE_TOL)
