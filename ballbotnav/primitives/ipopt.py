"""What an IPOPT solve returned, for every NLP of the primitives layer."""

from __future__ import annotations

import casadi as ca

from ballbotnav.errors import InfeasibleError
from ballbotnav.primitives.primitive import SUCCESS_STATUSES


def solve_outcome(solver: ca.Function, subject: str) -> tuple[str, int]:
    """IPOPT's return status and iteration count of the last call of ``solver``.

    Parameters
    ----------
    solver
        An ``nlpsol`` IPOPT solver that has just been called.
    subject
        What was solved, for the error message (e.g. ``"primitive 'move_x1'"``).

    Returns
    -------
    status : str
        One of :data:`~ballbotnav.primitives.primitive.SUCCESS_STATUSES`.
    iterations : int
        IPOPT iterations (-1 if not reported).

    Raises
    ------
    InfeasibleError
        If IPOPT did not converge; the message names ``subject``, the status and the iterations.
    """
    stats = solver.stats()
    status = str(stats.get("return_status", "unknown"))
    iterations = int(stats.get("iter_count", -1))
    if status not in SUCCESS_STATUSES:
        raise InfeasibleError(f"{subject}: IPOPT returned {status} after {iterations} iterations")
    return status, iterations
