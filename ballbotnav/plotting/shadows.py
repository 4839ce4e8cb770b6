"""XY shadows of 4D position-state ellipsoids as polygons (vectorised).

The shadow of ``{s : (s - c)^T P (s - c) <= 1}`` on ``(x, y)`` is the ellipse
with centre ``c[:2]`` and inverse shape ``Σ = (P^{-1})[:2, :2]``
(:meth:`~ballbotnav.policies.ellipsoid.Ellipsoid.project`); with the Cholesky
factor ``Σ = L L^T`` its boundary is ``c[:2] + L u`` for unit vectors ``u``.
:func:`xy_shadows` computes those boundaries for a whole stack of domains at
once (:mod:`ballbotnav.policies.outline`), so a plot draws hundreds of domains as one
:class:`~matplotlib.collections.PolyCollection`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from ballbotnav.policies.ellipsoid import Ellipsoid
from ballbotnav.policies.outline import OUTLINE_POINTS, unit_circle, xy_shadows
from ballbotnav.policies.policy import Policy
from ballbotnav.types import FloatArray


def ellipsoid_shadow(ellipsoid: Ellipsoid, points: int = OUTLINE_POINTS) -> FloatArray:
    """(points, 2) boundary of the XY shadow of one ellipsoid."""
    return xy_shadows(ellipsoid.center[None], ellipsoid.shape[None], points)[0]


def policy_shadows(
    policy: Policy, times: ArrayLike, *, outer: bool = False, points: int = OUTLINE_POINTS
) -> FloatArray:
    """(m, points, 2) XY shadows of ``D(t)`` (or ``D'(t)`` with ``outer``) at policy times ``t`` (s).

    Times are clamped to ``[0, t_f]``; the domains are interpolated as the
    policy does (:meth:`~ballbotnav.policies.policy.Policy.sample`).
    """
    sample = policy.sample(np.atleast_1d(np.asarray(times, dtype=float)))
    return xy_shadows(sample.center, sample.outer_P if outer else sample.domain_P, points)


def sample_times(duration_s: float, count: int) -> FloatArray:
    """``count`` times evenly spread over ``[0, duration_s]`` (both ends included when count >= 2)."""
    count = max(int(count), 1)
    if count == 1:
        return np.zeros(1)
    return np.linspace(0.0, float(duration_s), count)


__all__ = ["OUTLINE_POINTS", "ellipsoid_shadow", "policy_shadows", "sample_times", "unit_circle", "xy_shadows"]
