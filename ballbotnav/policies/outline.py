"""XY outlines of 4D position-state ellipsoids as polygons (vectorised).

The shadow of ``{s : (s - c)^T P (s - c) <= 1}`` on ``(x, y)`` is the ellipse
with centre ``c[:2]`` and inverse shape ``Σ = (P^{-1})[:2, :2]``
(:meth:`~ballbotnav.policies.ellipsoid.Ellipsoid.project`); with the Cholesky
factor ``Σ = L L^T`` its boundary is ``c[:2] + L u`` for unit vectors ``u``.
:func:`xy_shadows` computes those boundaries for a whole stack of domains at
once; the plots draw them and the exports send them as markers.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from ballbotnav.types import FloatArray

OUTLINE_POINTS = 72
"""Vertices of one shadow polygon."""


def unit_circle(points: int = OUTLINE_POINTS) -> FloatArray:
    """(points, 2) vertices of the unit circle, counter-clockwise, not closed."""
    angle = np.linspace(0.0, 2.0 * np.pi, int(points), endpoint=False)
    return np.stack([np.cos(angle), np.sin(angle)], axis=1)


def xy_shadows(centers: ArrayLike, shapes: ArrayLike, points: int = OUTLINE_POINTS) -> FloatArray:
    """Boundaries of the XY shadows of many 4D (or 2D) ellipsoids.

    Parameters
    ----------
    centers
        (n, d) centres, d >= 2; the first two entries are x, y (m).
    shapes
        (n, d, d) symmetric positive-definite shape matrices ``P``.
    points
        Vertices per polygon.

    Returns
    -------
    ndarray (n, points, 2)
        Polygon vertices (m).
    """
    c = np.asarray(centers, dtype=float)
    p = np.asarray(shapes, dtype=float)
    if c.ndim != 2 or c.shape[1] < 2 or p.shape != c.shape + (c.shape[1],):
        raise ValueError(f"centers must be (n, d) and shapes (n, d, d), got {c.shape} and {p.shape}")
    if c.shape[0] == 0:
        return np.zeros((0, int(points), 2))
    sigma = np.linalg.inv(p)[:, :2, :2]
    sigma = 0.5 * (sigma + np.swapaxes(sigma, 1, 2))
    factor = np.linalg.cholesky(sigma)
    return c[:, None, :2] + np.einsum("nij,mj->nmi", factor, unit_circle(points))
