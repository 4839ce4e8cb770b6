"""Fixed-step integrators built as CasADi expressions.

Used by the closed-loop simulator (compiled steps mapped over batches of
robots) and available to multiple-shooting optimisers.
"""

from __future__ import annotations

from collections.abc import Callable

import casadi as ca


def rk4_step(rhs: Callable[[ca.SX], ca.SX], x: ca.SX, dt: float) -> ca.SX:
    """One classical fourth-order Runge-Kutta step of ``x' = rhs(x)``.

    Parameters
    ----------
    rhs
        Maps a state expression to its derivative (inputs held constant).
    x
        Current state expression.
    dt
        Step length (s).

    Returns
    -------
    SX
        The state after ``dt``.
    """
    k1 = rhs(x)
    k2 = rhs(x + 0.5 * dt * k1)
    k3 = rhs(x + 0.5 * dt * k2)
    k4 = rhs(x + dt * k3)
    return x + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def rk4_function(ode: ca.Function, dt: float, n_steps: int = 1, name: str = "rk4") -> ca.Function:
    """A Function ``(x, *inputs) -> x_next`` integrating ``ode(x, *inputs)`` over ``n_steps * dt``.

    The inputs are held constant over the interval. One step is an SX
    function (fast, mappable over batches); several steps repeat it with
    ``mapaccum``.
    """
    if n_steps < 1:
        raise ValueError(f"n_steps must be >= 1, got {n_steps}")
    x = ca.SX.sym("x", ode.size1_in(0))
    names = [ode.name_in(i) for i in range(1, ode.n_in())]
    args = [ca.SX.sym(nm, ode.sparsity_in(i)) for i, nm in enumerate(names, start=1)]
    state = rk4_step(lambda s: ode(s, *args), x, dt)
    one = ca.Function(name, [x, *args], [state], ["x", *names], ["x_next"])
    if n_steps == 1:
        return one
    xm = ca.MX.sym("x", ode.size1_in(0))
    argm = [ca.MX.sym(nm, ode.sparsity_in(i)) for i, nm in enumerate(names, start=1)]
    trajectory = one.mapaccum(n_steps)(xm, *[ca.repmat(a, 1, n_steps) for a in argm])
    return ca.Function(name, [xm, *argm], [trajectory[:, -1]], ["x", *names], ["x_next"])
