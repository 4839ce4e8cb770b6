"""n-dimensional ellipsoids and an exact, batched containment test.

An :class:`Ellipsoid` is the set ``{s : (s - c)^T P (s - c) <= 1}`` with centre
``c`` (n,) and symmetric positive-definite shape matrix ``P`` (n, n). The
motion-policy domains of docs/method.md §5.2 are 4D ellipsoids in the position state
``[x, y, x', y']``; their XY footprints are 2D shadows (:meth:`Ellipsoid.project`).

Containment ``E_in ⊂ E_out`` holds iff the largest value of the outer level
``(s - c_o)^T P_o (s - c_o)`` over ``E_in`` is at most 1. Writing
``s = c_i + A u`` with ``A A^T = P_i^{-1}`` and ``|u| <= 1`` turns that maximum
into a trust-region subproblem: maximise ``u^T H u + 2 g^T u + δ`` over the unit
ball, with ``H = A^T P_o A``, ``g = A^T P_o (c_i - c_o)`` and
``δ = (c_i - c_o)^T P_o (c_i - c_o)``. With ``H = Q Λ Q^T`` and ``γ = Q^T g``
its Lagrangian dual (tight by the S-lemma) is the convex 1D problem

    min_{λ >= λ_max}  φ(λ) = λ + δ + Σ_k γ_k² / (λ - λ_k),

whose minimiser is the root of the secular equation ``Σ γ_k² / (λ - λ_k)² = 1``
or, in the hard case (γ vanishes on the top eigenspace), ``λ = λ_max`` itself.
:func:`containment_batch` finds it for many pairs at once by a vectorised
Newton iteration, and returns both the dual value (an upper bound of the maximum: a
certificate when it is <= 1) and a primal maximiser on the inner surface (a
witness: a point of ``E_in`` where the outer level is largest).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike

from ballbotnav.types import FloatArray, frozen_array

CONTAINMENT_TOL = 1e-9
"""Default slack on the outer level for :func:`contains` (dimensionless)."""

SYMMETRY_RTOL = 1e-9
"""Largest asymmetry ``max|P - P^T|`` accepted, relative to ``max|P|``."""

_NEWTON_STEPS = 60
"""Cap on Newton steps for the secular equation (it converges in a handful)."""

_NEWTON_RTOL = 1e-15
"""Relative Newton step below which a secular-equation root counts as converged."""

_PSI_ATOL = 4.0 * np.finfo(float).eps
"""``|1/|u| - 1|`` below which the secular equation counts as solved (rounding level)."""

_CHUNK = 32768
"""Pairs handled per vectorised block in :func:`containment_batch` (bounds memory)."""


def _as_generator(rng: np.random.Generator | int | None) -> np.random.Generator:
    return rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)


def _check_shape_matrix(shape: FloatArray, what: str) -> FloatArray:
    """Return the symmetrised ``shape`` or raise ValueError if it is not SPD."""
    if shape.ndim != 2 or shape.shape[0] != shape.shape[1]:
        raise ValueError(f"{what} must be a square matrix, got shape {shape.shape}")
    if not np.all(np.isfinite(shape)):
        raise ValueError(f"{what} has non-finite entries")
    scale = float(np.max(np.abs(shape), initial=0.0))
    if np.max(np.abs(shape - shape.T), initial=0.0) > SYMMETRY_RTOL * scale:
        raise ValueError(f"{what} is not symmetric")
    shape = 0.5 * (shape + shape.T)
    eigenvalues = np.linalg.eigvalsh(shape) if shape.size else np.ones(1)
    if not eigenvalues[0] > 0.0:
        raise ValueError(
            f"{what} is not positive definite (smallest eigenvalue {eigenvalues[0]:.3g})"
        )
    return shape


@dataclasses.dataclass(frozen=True, eq=False)
class Ellipsoid:
    """The ellipsoid ``{s : (s - c)^T P (s - c) <= 1}``.

    Parameters
    ----------
    center : array_like, shape (n,)
        Centre ``c``.
    shape : array_like, shape (n, n)
        Symmetric positive-definite shape matrix ``P`` (units: 1 / unit(s)²
        per entry pair). Symmetrised on construction.

    Raises
    ------
    ValueError
        If the sizes disagree, an entry is not finite, or ``P`` is not
        symmetric positive definite.

    Notes
    -----
    Instances are immutable (their arrays are read-only) and compare by
    identity; use :func:`numpy.testing.assert_allclose` on the fields to
    compare two ellipsoids.
    """

    center: FloatArray
    shape: FloatArray

    def __post_init__(self) -> None:
        center = np.asarray(self.center, dtype=float)
        shape = np.asarray(self.shape, dtype=float)
        if center.ndim != 1 or center.size == 0:
            raise ValueError(f"ellipsoid centre must be a non-empty vector, got shape {center.shape}")
        if not np.all(np.isfinite(center)):
            raise ValueError("ellipsoid centre has non-finite entries")
        shape = _check_shape_matrix(shape, "ellipsoid shape matrix")
        if shape.shape[0] != center.size:
            raise ValueError(
                f"ellipsoid shape matrix is {shape.shape} but the centre has {center.size} entries"
            )
        object.__setattr__(self, "center", frozen_array(center))
        object.__setattr__(self, "shape", frozen_array(shape))

    # ------------------------------------------------------------------ constructors
    @classmethod
    def ball(cls, center: ArrayLike, radii: ArrayLike) -> Ellipsoid:
        """Axis-aligned ellipsoid with the given semi-axis lengths.

        Parameters
        ----------
        center : array_like, shape (n,)
        radii : float or array_like, shape (n,)
            Semi-axis lengths along the coordinate axes (> 0); a scalar gives a
            round ball.
        """
        center = np.asarray(center, dtype=float)
        radii = np.broadcast_to(np.asarray(radii, dtype=float), center.shape)
        if not np.all(radii > 0.0) or not np.all(np.isfinite(radii)):
            raise ValueError(f"ellipsoid radii must be finite and > 0, got {radii.tolist()}")
        return cls(center, np.diag(1.0 / radii**2))

    @classmethod
    def from_shape(cls, center: ArrayLike, shape: ArrayLike) -> Ellipsoid:
        """Ellipsoid from its centre and shape matrix ``P``."""
        return cls(np.asarray(center, dtype=float), np.asarray(shape, dtype=float))

    @classmethod
    def from_inverse_shape(cls, center: ArrayLike, inverse_shape: ArrayLike) -> Ellipsoid:
        """Ellipsoid from its centre and ``P^{-1}`` (the "covariance" form)."""
        inverse = _check_shape_matrix(np.asarray(inverse_shape, dtype=float), "inverse shape matrix")
        return cls(np.asarray(center, dtype=float), _spd_inverse(inverse))

    # ------------------------------------------------------------------ derived quantities
    @property
    def dim(self) -> int:
        """Dimension n."""
        return int(self.center.size)

    @cached_property
    def _eigen(self) -> tuple[FloatArray, FloatArray]:
        return np.linalg.eigh(self.shape)

    @property
    def radii(self) -> FloatArray:
        """(n,) semi-axis lengths, largest first (matching :attr:`axes`)."""
        return 1.0 / np.sqrt(self._eigen[0])

    @property
    def axes(self) -> FloatArray:
        """(n, n) unit principal directions as columns, in the order of :attr:`radii`."""
        return self._eigen[1]

    @cached_property
    def inverse_shape(self) -> FloatArray:
        """(n, n) ``P^{-1}``; its diagonal holds the squared half-widths of the box."""
        values, vectors = self._eigen
        return frozen_array((vectors / values) @ vectors.T)

    @cached_property
    def sqrt_inverse_shape(self) -> FloatArray:
        """(n, n) symmetric ``A = P^{-1/2}``: the ellipsoid is ``c + A · (unit ball)``."""
        values, vectors = self._eigen
        return frozen_array((vectors / np.sqrt(values)) @ vectors.T)

    @property
    def volume(self) -> float:
        """n-volume ``π^{n/2} / Γ(n/2 + 1) · Π radii``."""
        n = self.dim
        unit_ball = math.pi ** (n / 2) / math.gamma(n / 2 + 1)
        return float(unit_ball * np.prod(self.radii))

    # ------------------------------------------------------------------ point queries
    def level(self, points: ArrayLike) -> FloatArray:
        """Level ``(s - c)^T P (s - c)`` of points ``S`` (..., n); returns (...,).

        Values <= 1 are inside, exactly 1 on the surface.
        """
        diff = np.asarray(points, dtype=float) - self.center
        return np.einsum("...i,ij,...j->...", diff, self.shape, diff)

    def contains_points(self, points: ArrayLike, tol: float = 0.0) -> np.ndarray:
        """Boolean array (...,): whether each point of ``S`` (..., n) has level <= 1 + tol."""
        return self.level(points) <= 1.0 + tol

    def support(self, directions: ArrayLike) -> FloatArray:
        """Support function ``h(v) = c·v + sqrt(v^T P^{-1} v)`` of directions (..., n)."""
        v = np.asarray(directions, dtype=float)
        quad = np.einsum("...i,ij,...j->...", v, self.inverse_shape, v)
        return v @ self.center + np.sqrt(np.maximum(quad, 0.0))

    def bounding_box(self) -> tuple[FloatArray, FloatArray]:
        """Smallest axis-aligned box ``(lower (n,), upper (n,))`` that holds the ellipsoid."""
        half = np.sqrt(np.diag(self.inverse_shape))
        return self.center - half, self.center + half

    # ------------------------------------------------------------------ sampling
    def axis_points(self) -> FloatArray:
        """(2n, n) ends of the principal axes: ``c + r_k a_k`` for all k, then ``c - r_k a_k``."""
        offsets = (self.axes * self.radii).T
        return np.concatenate([self.center + offsets, self.center - offsets])

    def sample_surface(self, count: int, rng: np.random.Generator | int | None = None) -> FloatArray:
        """(count, n) surface points: uniform directions on the unit sphere mapped by ``P^{-1/2}``.

        The points are uniform on the surface of the normalised sphere, not in
        surface area of the ellipsoid: every direction of the funnel's
        normalised coordinates is sampled equally often.
        """
        u = _as_generator(rng).standard_normal((int(count), self.dim))
        u /= np.linalg.norm(u, axis=1, keepdims=True)
        return self.center + u @ self.sqrt_inverse_shape

    def sample_interior(self, count: int, rng: np.random.Generator | int | None = None) -> FloatArray:
        """(count, n) points uniformly distributed (in volume) inside the ellipsoid."""
        gen = _as_generator(rng)
        u = gen.standard_normal((int(count), self.dim))
        u /= np.linalg.norm(u, axis=1, keepdims=True)
        u *= gen.random((int(count), 1)) ** (1.0 / self.dim)
        return self.center + u @ self.sqrt_inverse_shape

    # ------------------------------------------------------------------ new ellipsoids
    def scaled(self, factor: float) -> Ellipsoid:
        """Same centre, every semi-axis multiplied by ``factor`` (> 0)."""
        if not factor > 0.0 or not math.isfinite(factor):
            raise ValueError(f"ellipsoid scale factor must be finite and > 0, got {factor}")
        return Ellipsoid(self.center, self.shape / factor**2)

    def translated(self, offset: ArrayLike) -> Ellipsoid:
        """Same shape, centre moved by ``offset`` (n,)."""
        offset = np.asarray(offset, dtype=float)
        if offset.shape != self.center.shape:
            raise ValueError(f"offset must have shape {self.center.shape}, got {offset.shape}")
        return Ellipsoid(self.center + offset, self.shape)

    def transformed(self, matrix: ArrayLike) -> Ellipsoid:
        """Image ``{R s : s in E}`` under a linear map ``R`` (k, n) of full row rank.

        For square invertible ``R`` the result has centre ``R c`` and shape
        ``R^{-T} P R^{-1}``; in general its inverse shape is ``R P^{-1} R^T``,
        so a selection matrix gives the shadow (see :meth:`project`). A 90°
        turn of the position state ``[x, y, x', y']`` rotates position and
        velocity together: ``R = blockdiag(R90, R90)``
        (:func:`ballbotnav.policies.trim_domain.quarter_turn`).
        """
        matrix = np.asarray(matrix, dtype=float)
        if matrix.ndim != 2 or matrix.shape[1] != self.dim or matrix.shape[0] == 0:
            raise ValueError(f"linear map must have shape (k, {self.dim}), got {matrix.shape}")
        if matrix.shape[0] == self.dim and np.linalg.matrix_rank(matrix) == self.dim:
            # Square and invertible: transform P directly (exact for signed permutations).
            inverse_map = np.linalg.inv(matrix)
            return Ellipsoid(matrix @ self.center, inverse_map.T @ self.shape @ inverse_map)
        inverse = matrix @ self.inverse_shape @ matrix.T
        inverse = 0.5 * (inverse + inverse.T)
        try:
            inverse = _check_shape_matrix(inverse, "image of the inverse shape matrix")
        except ValueError as exc:
            raise ValueError(f"linear map does not have full row rank ({exc})") from None
        return Ellipsoid(matrix @ self.center, _spd_inverse(inverse))

    def project(self, dims: Sequence[int]) -> Ellipsoid:
        """Exact shadow (orthogonal projection) onto the coordinates ``dims``.

        The shadow of ``{(s - c)^T P (s - c) <= 1}`` has centre ``c[dims]`` and
        shape ``inv((P^{-1})[dims, dims])``; e.g. ``project([0, 1])`` of a 4D
        domain is its XY footprint.
        """
        index = [int(d) for d in dims]
        if not index or len(set(index)) != len(index) or min(index) < 0 or max(index) >= self.dim:
            raise ValueError(f"projection dims must be distinct indices in 0..{self.dim - 1}, got {list(dims)}")
        block = self.inverse_shape[np.ix_(index, index)]
        return Ellipsoid(self.center[index], _spd_inverse(block))


def _spd_inverse(matrix: FloatArray) -> FloatArray:
    values, vectors = np.linalg.eigh(matrix)
    inverse = (vectors / values) @ vectors.T
    return 0.5 * (inverse + inverse.T)


# ====================================================================== containment
@dataclasses.dataclass(frozen=True, eq=False)
class Containment:
    """Result of the exact containment test of one pair (see :func:`containment`).

    Attributes
    ----------
    max_level : float
        Largest outer level over the inner ellipsoid (the dual value: an upper
        bound that is exact up to rounding). Containment holds iff <= 1.
    witness : ndarray, shape (n,)
        Point on the inner surface where the outer level is largest.
    witness_level : float
        Outer level at ``witness`` (a lower bound of the maximum).
    """

    max_level: float
    witness: FloatArray
    witness_level: float

    @property
    def margin(self) -> float:
        """``1 - max_level``: > 0 strictly inside, 0 touching, < 0 sticking out."""
        return 1.0 - self.max_level

    def holds(self, tol: float = CONTAINMENT_TOL) -> bool:
        """Whether the inner ellipsoid lies in the outer one up to ``tol`` on the level."""
        return bool(self.max_level <= 1.0 + tol)


@dataclasses.dataclass(frozen=True, eq=False)
class ContainmentBatch:
    """Results of :func:`containment_batch` for a batch of pairs (shape ``batch``).

    Attributes
    ----------
    max_level : ndarray, shape batch
        Largest outer level over each inner ellipsoid (upper bound, exact up to rounding).
    witness : ndarray, shape batch + (n,)
        Maximising point on each inner surface.
    witness_level : ndarray, shape batch
        Outer level at each witness.
    """

    max_level: FloatArray
    witness: FloatArray
    witness_level: FloatArray

    @property
    def margin(self) -> FloatArray:
        """``1 - max_level`` per pair."""
        return 1.0 - self.max_level

    def holds(self, tol: float = CONTAINMENT_TOL) -> np.ndarray:
        """Boolean array: containment per pair up to ``tol`` on the level."""
        return self.max_level <= 1.0 + tol


def containment(outer: Ellipsoid, inner: Ellipsoid) -> Containment:
    """Exact containment analysis of ``inner ⊂ outer``.

    Parameters
    ----------
    outer, inner : Ellipsoid
        Of the same dimension; centres and shapes arbitrary.

    Returns
    -------
    Containment
        The maximum of the outer level over ``inner``, the margin ``1 - max``
        and a maximising witness point on the inner surface.
    """
    if outer.dim != inner.dim:
        raise ValueError(f"cannot compare ellipsoids of dimension {outer.dim} and {inner.dim}")
    batch = containment_batch(outer.shape, outer.center, inner.shape, inner.center)
    return Containment(
        max_level=float(batch.max_level),
        witness=frozen_array(batch.witness),
        witness_level=float(batch.witness_level),
    )


def contains(outer: Ellipsoid, inner: Ellipsoid, tol: float = CONTAINMENT_TOL) -> bool:
    """Whether ``inner ⊂ outer`` exactly (up to ``tol`` on the outer level).

    See :func:`containment` for the margin and a witness point.
    """
    return containment(outer, inner).holds(tol)


def containment_margin(outer: Ellipsoid, inner: Ellipsoid) -> float:
    """``1 - max_{s in inner} level_outer(s)``: >= 0 iff ``inner ⊂ outer``."""
    return containment(outer, inner).margin


def contains_batch(
    outer_shapes: ArrayLike,
    outer_centers: ArrayLike,
    inner_shapes: ArrayLike,
    inner_centers: ArrayLike,
    tol: float = CONTAINMENT_TOL,
) -> np.ndarray:
    """Vectorised :func:`contains` for many pairs: ``(m,)`` booleans.

    Parameters
    ----------
    outer_shapes : array_like, shape (m, n, n)
    outer_centers : array_like, shape (m, n)
    inner_shapes : array_like, shape (m, n, n)
    inner_centers : array_like, shape (m, n)
        Leading dimensions broadcast against each other (e.g. one outer
        ellipsoid against many inner ones).
    tol : float
        Slack on the outer level.
    """
    return containment_batch(outer_shapes, outer_centers, inner_shapes, inner_centers).holds(tol)


def containment_batch(
    outer_shapes: ArrayLike,
    outer_centers: ArrayLike,
    inner_shapes: ArrayLike,
    inner_centers: ArrayLike,
) -> ContainmentBatch:
    """Vectorised :func:`containment`: maxima, margins and witnesses for many pairs.

    Uses batched Cholesky and eigen-decompositions and a Newton iteration on the secular equation
    run on all pairs at once; no Python loop per pair.

    Raises
    ------
    ValueError
        If the shapes disagree, an entry is not finite, or a shape matrix is
        not symmetric positive definite.
    """
    po = np.asarray(outer_shapes, dtype=float)
    co = np.asarray(outer_centers, dtype=float)
    pi = np.asarray(inner_shapes, dtype=float)
    ci = np.asarray(inner_centers, dtype=float)
    if po.ndim < 2 or pi.ndim < 2 or co.ndim < 1 or ci.ndim < 1:
        raise ValueError("shape matrices must be (..., n, n) and centres (..., n)")
    n = co.shape[-1]
    for name, arr, tail in (("outer shapes", po, (n, n)), ("inner shapes", pi, (n, n)), ("inner centres", ci, (n,))):
        if arr.shape[-len(tail):] != tail:
            raise ValueError(f"{name} have trailing shape {arr.shape[-len(tail):]}, expected {tail}")
    try:
        batch = np.broadcast_shapes(po.shape[:-2], co.shape[:-1], pi.shape[:-2], ci.shape[:-1])
    except ValueError:
        raise ValueError(
            f"batch shapes do not broadcast: outer shapes {po.shape}, outer centres {co.shape}, "
            f"inner shapes {pi.shape}, inner centres {ci.shape}"
        ) from None
    m = math.prod(batch)
    po = np.broadcast_to(po, batch + (n, n)).reshape(m, n, n)
    pi = np.broadcast_to(pi, batch + (n, n)).reshape(m, n, n)
    co = np.broadcast_to(co, batch + (n,)).reshape(m, n)
    ci = np.broadcast_to(ci, batch + (n,)).reshape(m, n)
    max_level = np.empty(m)
    witness_level = np.empty(m)
    witness = np.empty((m, n))
    for start in range(0, m, _CHUNK):
        block = slice(start, min(start + _CHUNK, m))
        max_level[block], witness[block], witness_level[block] = _max_level_block(
            po[block], co[block], pi[block], ci[block], offset=start
        )
    return ContainmentBatch(
        max_level=max_level.reshape(batch),
        witness=witness.reshape(batch + (n,)),
        witness_level=witness_level.reshape(batch),
    )


def _check_batch_spd(p: FloatArray, what: str, offset: int) -> FloatArray:
    if not np.all(np.isfinite(p)):
        bad = int(np.argwhere(~np.isfinite(p).all(axis=(1, 2)))[0, 0]) + offset
        raise ValueError(f"{what} #{bad} has non-finite entries")
    scale = np.max(np.abs(p), axis=(1, 2))
    asym = np.max(np.abs(p - np.swapaxes(p, 1, 2)), axis=(1, 2))
    if np.any(asym > SYMMETRY_RTOL * scale):
        bad = int(np.argmax(asym > SYMMETRY_RTOL * scale)) + offset
        raise ValueError(f"{what} #{bad} is not symmetric")
    return 0.5 * (p + np.swapaxes(p, 1, 2))


def _cholesky(p: FloatArray, what: str, offset: int) -> FloatArray:
    """Batched lower Cholesky factors, or ValueError naming the first matrix that is not SPD."""
    try:
        return np.linalg.cholesky(p)
    except np.linalg.LinAlgError:
        smallest = np.linalg.eigvalsh(p)[:, 0]
        bad = int(np.argmax(~(smallest > 0.0))) + offset
        raise ValueError(f"{what} #{bad} is not positive definite") from None


def _max_level_block(
    po: FloatArray, co: FloatArray, pi: FloatArray, ci: FloatArray, *, offset: int
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Maximum of the outer level over each inner ellipsoid, for a block of pairs."""
    po = _check_batch_spd(po, "outer shape matrix", offset)
    pi = _check_batch_spd(pi, "inner shape matrix", offset)
    if not (np.all(np.isfinite(co)) and np.all(np.isfinite(ci))):
        raise ValueError("ellipsoid centres have non-finite entries")
    _cholesky(po, "outer shape matrix", offset)
    # s = c_i + A u, |u| <= 1, with A = L^{-T} for P_i = L L^T, so that A A^T = P_i^{-1}.
    linv = np.linalg.inv(_cholesky(pi, "inner shape matrix", offset))
    a = np.swapaxes(linv, 1, 2)
    h = linv @ po @ a
    h = 0.5 * (h + np.swapaxes(h, 1, 2))
    d = ci - co
    po_d = np.einsum("mij,mj->mi", po, d)
    g = np.einsum("mij,mj->mi", linv, po_d)
    delta = np.einsum("mi,mi->m", d, po_d)
    lam, q = np.linalg.eigh(h)
    gamma = np.einsum("mji,mj->mi", q, g)
    gamma2 = gamma**2
    lam_max = lam[:, -1]
    gaps = np.maximum(lam_max[:, None] - lam, 0.0)
    gaps[:, -1] = 0.0
    t = _secular_root(gamma, gaps)
    denom = t[:, None] + gaps
    dual = lam_max + t + delta + np.sum(_safe_ratio(gamma2, denom), axis=1)

    # Primal maximiser u = (λ I - H)^{-1} g (in the eigenbasis), filled up to the
    # unit sphere along the top eigenvector (the hard case) with the sign of γ_top.
    u = _safe_ratio(gamma, denom)
    deficit = np.maximum(1.0 - np.sum(u**2, axis=1), 0.0)
    sign = np.where(gamma[:, -1] < 0.0, -1.0, 1.0)
    u[:, -1] = sign * np.sqrt(u[:, -1] ** 2 + deficit)
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    witness = ci + np.einsum("mij,mj->mi", a, np.einsum("mij,mj->mi", q, u))
    diff = witness - co
    primal = np.einsum("mi,mij,mj->m", diff, po, diff)
    # The dual value is an upper bound and the primal one a lower bound of the
    # same maximum; report the larger so rounding never hides a violation.
    return np.maximum(dual, primal), witness, primal


def _secular_root(gamma: FloatArray, gaps: FloatArray) -> FloatArray:
    """Root ``t >= 0`` of ``|u(t)| = 1``, ``u_k(t) = γ_k / (t + gap_k)``, for each row.

    ``|u(t)|`` falls monotonically in ``t``. Where ``|u(0)| <= 1`` (the hard
    case, including ``γ = 0``) the answer is 0. Elsewhere Newton's method on
    ``ψ(t) = 1 / |u(t)| - 1``, which is increasing and concave (Moré and
    Sorensen 1983), started left of the root at ``max_k(|γ_k| - gap_k)`` where
    ``|u| >= 1``, climbs monotonically to the root, converging quadratically.
    """
    gamma2 = gamma**2
    flat = np.any((gaps == 0.0) & (gamma != 0.0), axis=1)  # |u(0)| infinite
    hard = ~flat & (np.sum(_safe_ratio(gamma2, gaps**2), axis=1) <= 1.0)
    t = np.where(hard, 0.0, np.maximum(np.max(np.abs(gamma) - gaps, axis=1), 0.0))
    active = ~hard
    for _ in range(_NEWTON_STEPS):
        if not np.any(active):
            break
        ta = t[active]
        den = ta[:, None] + gaps[active]
        norm2 = np.sum(_safe_ratio(gamma2[active], den**2), axis=1)
        slope = np.sum(_safe_ratio(gamma2[active], den**3), axis=1)
        psi = 1.0 / np.sqrt(norm2) - 1.0
        step = np.where(slope > 0.0, psi * norm2**1.5 / np.where(slope > 0.0, slope, 1.0), 0.0)
        t[active] = np.maximum(ta - step, 0.0)
        done = (np.abs(psi) <= _PSI_ATOL) | (np.abs(step) <= _NEWTON_RTOL * ta)
        index = np.flatnonzero(active)
        active[index[done]] = False
    return t


def _safe_ratio(num: FloatArray, den: FloatArray) -> FloatArray:
    """``num / den`` with 0 where ``den == 0`` (then ``num`` is 0 too: the hard case)."""
    out = np.zeros(np.broadcast_shapes(num.shape, den.shape))
    np.divide(num, den, out=out, where=den != 0.0)
    return out
