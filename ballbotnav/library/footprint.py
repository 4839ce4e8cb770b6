"""Swept XY footprints of the library templates, rasterised on a map's cell grid.

The footprint of a policy is the XY shadow of the union over time of its
domains (docs/method.md §7.2). The domains are known at the policy's sample times and
interpolated linearly in between (:class:`~ballbotnav.policies.policy.Policy`).
For ``t`` between samples ``k`` and ``k + 1`` the shape
``P(t) = (1 - w) P_k + w P_{k+1}`` gives a level above 1 wherever both ``P_k``
and ``P_{k+1}`` do, so ``D(t)`` lies in the union of the two sample domains
re-centred on ``c(t)``, which is at most ``|c_{k+1} - c_k|`` (in XY) from
either sample centre. Hence the continuous sweep is covered by

    ∪_k  shadow(D(t_k)) ⊕ disc(m_k),   m_k = the larger XY centre step next to sample k,

and that is what is rasterised. Consecutive samples often differ by a
fraction of a cell, so :func:`swept_shadows` keeps every s-th one and grows its
margin to cover those it drops (a support-function bound), with the stride
chosen so that the extra growth stays within :data:`SWEEP_TOLERANCE_M`.
Orientations that repeat a smaller one of the same policy (the rest trim's)
are left out.

**Cell semantics.** A cell is *swept* when its closed square, grown by
``m_k`` on every side (a superset of the square ⊕ disc), meets the closed
shadow of sample ``k`` for some ``k``. For a row strip of the grid the set of
columns met is one interval, found in closed form (the x-extent of an ellipse
over a band of y is attained at the clipped y of its leftmost and rightmost
points), so a footprint is stored as row *runs* ``(row, col, length)``
relative to the *anchor cell* (the cell holding the grid point).

The cells a footprint covers depend on where the grid point sits inside its
cell, its *phase* ``(φx, φy) ∈ [0, 1)²`` in cell units; with grid points on
multiples of ``d / 2^k`` there are only a few phases, each rasterised once and
memoised by :class:`Footprints`.

**Collision test.** With ``F[i, j]`` the number of consecutive free cells from
``(i, j)`` to the right on the (padded) inflated map, a template anchored at
cell ``(I, J)`` is clear iff ``F[I + row, J + col] >= length`` for all its
runs: one gather per run and grid point, for every template at once
(:func:`clear_templates`). Cells outside the map count as obstacles. A
template turned ``k`` times is tested with its policy's unturned runs on the
grid turned ``k`` times (:func:`quarter_turn_anchors`), so instantiation
rasterises unturned templates only (:meth:`Footprints.unturned_runs`).
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import math
from collections.abc import Callable, Mapping, Sequence
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from ballbotnav.library.scales import ScaledPalette
from ballbotnav.library.templates import TURNS, IntArray, PaletteTemplates
from ballbotnav.policies.policy import Policy, PolicySet
from ballbotnav.policies.trim_domain import planar_quarter_turn
from ballbotnav.types import FloatArray

CollisionDomain = Literal["outer", "domain"]
"""Which domain a footprint sweeps: the verified outer bound ``D'(t)`` or ``D(t)``."""

EDGE_EPS_CELLS = 1e-9
"""Outward rounding (cells) of every extent before taking a floor: ties count as touching."""

SWEEP_TOLERANCE_M = 0.005
"""Default extra growth (m) of the swept shadows allowed for dropping near-identical samples."""

PHASE_DECIMALS = 9
"""Phases are rounded to this many decimals (of a cell) before they are compared."""

_MASK_CELLS = 1 << 22
"""Most cells of the rasterisation masks built at once (bounds memory)."""

_GATHER_BLOCK = 1 << 16
"""Most (grid point, run) gathers evaluated at once in :func:`clear_templates` (cache-sized blocks)."""

_STRIP_CHUNK = 1 << 15
"""About the most (ellipse, row strip) entries :func:`_strip_extents` computes at once (cache-sized chunks)."""

_CHUNK_ITEMS = 1 << 17
"""About the most strips turned into runs at once: the chunk's arrays stay in the CPU caches."""


@dataclasses.dataclass(frozen=True, eq=False)
class SweptShadows:
    """XY shadows of the sampled domains of some templates (E ellipses in all).

    Attributes
    ----------
    template_ids : ndarray (T',) int
        The templates included, in order; "slot" ``i`` is template ``template_ids[i]``.
    slot : ndarray (E,) int
        Slot of each ellipse (non-decreasing).
    center : ndarray (E, 2)
        Shadow centre relative to the template's grid point (m).
    inverse : ndarray (E, 2, 2)
        Inverse shape of the shadow, the XY block of ``P^{-1}`` (m²).
    margin : ndarray (E,)
        Growth covering the motion between samples and the dropped samples (m).
    """

    template_ids: IntArray
    slot: IntArray
    center: FloatArray
    inverse: FloatArray
    margin: FloatArray

    @property
    def slots(self) -> int:
        """Number of templates included T'."""
        return int(self.template_ids.size)


def _max_eigenvalue_2x2(m: FloatArray) -> FloatArray:
    a, b, d = m[:, 0, 0], m[:, 0, 1], m[:, 1, 1]
    return 0.5 * (a + d) + np.sqrt(0.25 * (a - d) ** 2 + b * b)


def _decimate(
    center: FloatArray,
    inverse: FloatArray,
    margin: FloatArray,
    sizes: IntArray,
    tolerance_m: float,
    max_stride: IntArray | None = None,
) -> tuple[IntArray, FloatArray, IntArray]:
    """Keep every s-th sample of each policy, growing the kept ones to cover the dropped ones.

    For a kept sample ``r`` and a dropped one ``j`` of its block,
    ``shadow_j ⊂ shadow_r ⊕ disc(|c_j - c_r| + sqrt(λ_max⁺(Σ_j - Σ_r)))``
    (support functions: ``sqrt(a) - sqrt(b) <= sqrt(a - b)``), so the kept
    sample's margin becomes the largest of those plus ``m_j`` over its block.
    A policy's stride is the largest power of two whose extra growth stays
    within ``tolerance_m`` (and, if given, within ``max_stride[p]``, a stride
    known to be the largest that can pass).

    The samples of several policies are decimated at once: ``center`` (N, 2),
    ``inverse`` (N, 2, 2) and ``margin`` (N,) hold them policy after policy,
    ``sizes[p]`` samples each. Returns the kept samples (indices into the N),
    their grown margins and each policy's stride.
    """
    sizes = np.asarray(sizes, dtype=np.int64)
    stride = np.ones(sizes.size, dtype=np.int64)  # each policy's best stride so far
    if tolerance_m <= 0.0 or sizes.sum() == 0:
        return np.arange(int(sizes.sum()), dtype=np.int64), margin, stride
    cap = sizes if max_stride is None else np.minimum(sizes, np.asarray(max_stride, dtype=np.int64))
    start = np.cumsum(sizes) - sizes
    owner = np.repeat(np.arange(sizes.size), sizes)
    local = np.arange(owner.size) - start[owner]
    best_margin = margin.copy()
    active = (sizes > 2) & (cap >= 2)
    # one contiguous column per entry: gathers of 1-D arrays are much cheaper than of (N, 2, 2) rows
    cx, cy = center[:, 0].copy(), center[:, 1].copy()
    sxx, sxy, syy = inverse[:, 0, 0].copy(), inverse[:, 0, 1].copy(), inverse[:, 1, 1].copy()
    step = 2
    # the rows of the active policies, and their owners, positions and margins: narrowed as policies drop out
    rows = np.flatnonzero(active[owner])
    row_owner, row_local, row_margin = owner[rows], local[rows], margin[rows]
    while rows.size:
        is_head = row_local % step == 0
        heads = np.flatnonzero(is_head)  # the kept samples, first of each block
        # a head is its own representative: no gap, no widening (0.0 exactly), so it grows to its own margin
        grown = row_margin.copy()
        other = np.flatnonzero(~is_head)
        at, of = rows[other], start[row_owner[other]] + (row_local[other] // step) * step
        dx, dy = cx[at] - cx[of], cy[at] - cy[of]
        gap = np.sqrt(dx * dx + dy * dy)
        a, b, d = sxx[at] - sxx[of], sxy[at] - sxy[of], syy[at] - syy[of]
        widen = np.sqrt(np.maximum(0.5 * (a + d) + np.sqrt(0.25 * (a - d) ** 2 + b * b), 0.0))
        grown[other] = gap + widen + row_margin[other]
        block_grown = np.maximum.reduceat(grown, heads)
        excess = block_grown - np.maximum.reduceat(row_margin, heads)
        members = row_owner[heads]
        first = np.flatnonzero(np.diff(members, prepend=-1))  # first block of each active policy
        ok = np.maximum.reduceat(excess, first) <= tolerance_m
        policy = members[first]
        passed = policy[ok]
        take = np.repeat(ok, np.diff(np.append(first, members.size)))  # the blocks of the policies that passed
        stride[passed] = step
        best_margin[rows[heads[take]]] = block_grown[take]
        active[policy] = False
        active[passed] = (step * 2 < sizes[passed]) & (step * 2 <= cap[passed])
        keep = active[row_owner]
        rows, row_owner, row_local, row_margin = rows[keep], row_owner[keep], row_local[keep], row_margin[keep]
        step *= 2
    keep = local % stride[owner] == 0
    return np.flatnonzero(keep), best_margin[keep], stride


@dataclasses.dataclass(frozen=True, eq=False)
class PolicyShadows:
    """The decimated XY shadows of one policy's sampled domains, unturned (see :func:`swept_shadows`).

    Attributes
    ----------
    center : ndarray (n, 2)
        Shadow centres relative to the policy's start (m).
    inverse : ndarray (n, 2, 2)
        XY blocks of the inverse shapes (m²).
    margin : ndarray (n,)
        Growth covering the motion between samples and the dropped samples (m).
    """

    center: FloatArray
    inverse: FloatArray
    margin: FloatArray


def xy_inverses(policies: Sequence[Policy], domain: CollisionDomain = "outer") -> list[FloatArray]:
    """(n, 2, 2) XY block of ``P^{-1}`` of every sampled domain of each of ``policies``, symmetrised (one batched inverse)."""
    if not policies:
        return []
    shapes = [p.outer_P if domain == "outer" else p.domain_P for p in policies]
    inverse = np.linalg.inv(np.concatenate(shapes))[:, :2, :2]
    inverse = 0.5 * (inverse + np.swapaxes(inverse, 1, 2))
    return _pieces(inverse, np.cumsum([0] + [s.shape[0] for s in shapes]))


def start_xy_inverses(policies: Sequence[Policy], domain: CollisionDomain = "outer") -> FloatArray:
    """(n, 2, 2) :func:`xy_inverses` of the first sampled domain of each policy only (the same numbers)."""
    if not policies:
        return np.zeros((0, 2, 2))
    first = np.stack([(p.outer_P if domain == "outer" else p.domain_P)[0] for p in policies])
    inverse = np.linalg.inv(first)[:, :2, :2]
    return 0.5 * (inverse + np.swapaxes(inverse, 1, 2))


def policy_shadows(
    policies: Sequence[Policy], domain: CollisionDomain = "outer", tolerance_m: float = SWEEP_TOLERANCE_M
) -> list[PolicyShadows]:
    """:class:`PolicyShadows` of each of ``policies``, all decimated at once (:func:`_decimate`)."""
    if domain not in ("outer", "domain"):
        raise ValueError(f"collision domain must be 'outer' or 'domain', got {domain!r}")
    return _shadows(policies, xy_inverses(policies, domain), tolerance_m)[0]


def _shadows(
    policies: Sequence[Policy],
    inverses: Sequence[FloatArray],
    tolerance_m: float,
    max_stride: IntArray | None = None,
) -> tuple[list[PolicyShadows], FloatArray, IntArray]:
    """:func:`policy_shadows` from the policies' :func:`xy_inverses`; also each one's :func:`_reach_m` and stride."""
    if not policies:
        return [], np.zeros(0), np.zeros(0, dtype=np.int64)
    inverse = np.concatenate(inverses)
    sizes = np.array([p.center.shape[0] for p in policies], dtype=np.int64)
    center = np.concatenate([p.center[:, :2] for p in policies])
    margin = _step_margins(center, sizes)
    kept, grown, stride = _decimate(center, inverse, margin, sizes, tolerance_m, max_stride)
    center, inverse = center[kept], inverse[kept]
    count = np.bincount(np.repeat(np.arange(sizes.size), sizes)[kept], minlength=sizes.size)
    first = np.cumsum(count) - count
    reach = np.maximum.reduceat(_sample_reach(center, inverse, grown), first)  # _reach_m per policy
    bounds = np.append(first, center.shape[0])
    made = [
        PolicyShadows(center=c, inverse=i, margin=m)
        for c, i, m in zip(_pieces(center, bounds), _pieces(inverse, bounds), _pieces(grown, bounds))
    ]
    return made, reach, stride


def _step_margins(center: FloatArray, sizes: IntArray) -> FloatArray:
    """(n,) the larger XY centre step next to each sample, within its policy (``sizes`` samples each, concatenated)."""
    step = np.linalg.norm(np.diff(center, axis=0), axis=1)
    last = np.cumsum(sizes) - 1
    step[last[:-1]] = 0.0  # no step from one policy's last sample to the next one's first
    margin = np.zeros(center.shape[0])
    margin[:-1] = step
    margin[1:] = np.maximum(margin[1:], step)
    return margin


def _sample_reach(center: FloatArray, inverse: FloatArray, margin: FloatArray) -> FloatArray:
    """(n,) how far from the origin each sample's shadow reaches along x or y (m): :func:`_reach_m` is their maximum."""
    half = np.sqrt(np.maximum(inverse[:, 0, 0], inverse[:, 1, 1]))
    far = np.maximum(np.abs(center[:, 0]), np.abs(center[:, 1]))
    return far + half + margin


def _pieces(values: np.ndarray, bounds: IntArray) -> list[np.ndarray]:
    """``values[bounds[i]:bounds[i + 1]]`` for every i (views; cheaper than :func:`numpy.split` for many pieces)."""
    return [values[a:b] for a, b in itertools.pairwise(np.asarray(bounds).tolist())]


def _check_template_ids(template_ids: IntArray | None, count: int) -> IntArray:
    ids = np.arange(count, dtype=np.int64) if template_ids is None else np.asarray(template_ids, dtype=np.int64)
    if ids.size == 0 or np.any(np.diff(ids) <= 0) or ids[0] < 0 or ids[-1] >= count:
        raise ValueError(f"template ids must be increasing and lie in 0..{count - 1}")
    return ids


def _turned(center: FloatArray, inverse: FloatArray, turns: int) -> tuple[FloatArray, FloatArray]:
    """``R c`` and ``R Σ R^T`` for the quarter turn ``R`` (one ±1 per row): a signed permutation of the entries."""
    rotation = planar_quarter_turn(turns)
    axis = np.argmax(np.abs(rotation), axis=1)  # (R v)_i = sign_i v_{axis_i}
    sign = rotation[np.arange(2), axis]
    return center[:, axis] * sign, inverse[:, axis][:, :, axis] * (sign[:, None] * sign[None, :])


def assemble_shadows(template_ids: IntArray, shadows: Mapping[int, PolicyShadows]) -> SweptShadows:
    """The :class:`SweptShadows` of increasing ``template_ids`` from the per-policy ``shadows`` (by policy index).

    The quarter turns have exact 0/±1 entries, so turning permutes and
    negates entries exactly; all ellipses of one turn are turned at once.
    """
    ids = np.asarray(template_ids, dtype=np.int64)
    used = np.unique(ids // TURNS)
    parts = [shadows[int(p)] for p in used]
    size = np.array([part.center.shape[0] for part in parts], dtype=np.int64)
    start = np.concatenate([[0], np.cumsum(size)[:-1]])
    which = np.searchsorted(used, ids // TURNS)
    count = size[which]
    ellipse = np.repeat(start[which], count) + np.arange(int(count.sum())) - np.repeat(np.cumsum(count) - count, count)
    center = np.concatenate([part.center for part in parts])[ellipse]
    inverse = np.concatenate([part.inverse for part in parts])[ellipse]
    turn = np.repeat(ids % TURNS, count)
    for k in range(1, TURNS):
        members = np.flatnonzero(turn == k)
        if members.size:
            center[members], inverse[members] = _turned(center[members], inverse[members], k)
    return SweptShadows(
        template_ids=ids,
        slot=np.repeat(np.arange(ids.size, dtype=np.int64), count),
        center=center,
        inverse=inverse,
        margin=np.concatenate([part.margin for part in parts])[ellipse],
    )


def swept_shadows(
    policies: PolicySet,
    domain: CollisionDomain = "outer",
    template_ids: IntArray | None = None,
    tolerance_m: float = SWEEP_TOLERANCE_M,
) -> SweptShadows:
    """The sampled XY shadows of ``D(t)`` (or ``D'(t)``) of templates of a palette.

    Parameters
    ----------
    policies
        The palette; template ``t`` is policy ``t // 4`` turned by ``t % 4``.
    domain
        ``"outer"`` sweeps ``D'(t)``, ``"domain"`` sweeps ``D(t)``.
    template_ids
        Increasing template ids to include (all if None).
    tolerance_m
        Extra growth (m) allowed for dropping samples (:func:`_decimate`); 0 keeps all.
    """
    if domain not in ("outer", "domain"):
        raise ValueError(f"collision domain must be 'outer' or 'domain', got {domain!r}")
    ids = _check_template_ids(template_ids, len(policies) * TURNS)
    used = np.unique(ids // TURNS).tolist()
    made = policy_shadows([policies.policies[i] for i in used], domain, tolerance_m)
    return assemble_shadows(ids, dict(zip(used, made)))


StripExtents = tuple[IntArray, IntArray, FloatArray, FloatArray]
"""Output of :func:`_strip_extents`: (slot, row, x_left, x_right) per (ellipse, row strip)."""


def _select_segments(ids: IntArray, offsets: IntArray, wanted: IntArray) -> tuple[IntArray, IntArray]:
    """Items of the segments of ``wanted`` (increasing, each in ``ids``) of a ragged array, and their offsets.

    Segment ``i`` (of template ``ids[i]``) is items ``offsets[i]:offsets[i + 1]``.
    """
    slot = np.searchsorted(ids, wanted)
    if np.any(slot >= ids.size) or np.any(ids[np.minimum(slot, ids.size - 1)] != wanted):
        raise ValueError("a template was not rasterised")
    first, count = offsets[slot], offsets[slot + 1] - offsets[slot]
    item = np.repeat(first - (np.cumsum(count) - count), count) + np.arange(int(count.sum()))
    return item, np.concatenate([[0], np.cumsum(count)]).astype(np.int64)


def _merge_segments(
    ids_a: IntArray, offsets_a: IntArray, ids_b: IntArray, offsets_b: IntArray
) -> tuple[IntArray, IntArray, IntArray]:
    """Two ragged arrays of disjoint templates as one: template ids, order of the concatenated items, offsets."""
    ids = np.concatenate([ids_a, ids_b])
    order = np.argsort(ids, kind="stable")
    if np.any(np.diff(ids[order]) <= 0):
        raise ValueError("the two sets share a template")
    per_item = np.concatenate([np.repeat(ids_a, np.diff(offsets_a)), np.repeat(ids_b, np.diff(offsets_b))])
    item = np.argsort(per_item, kind="stable")
    offsets = np.concatenate([np.searchsorted(per_item[item], ids[order]), [per_item.size]]).astype(np.int64)
    return ids[order], item, offsets


@dataclasses.dataclass(frozen=True, eq=False)
class _TemplateStrips:
    """Strip extents (:func:`_strip_extents`) of some templates at one resolution and y-phase, by template.

    Items ``offsets[i]:offsets[i + 1]`` are the (ellipse, row strip) entries of
    template ``template_ids[i]``, in the order :func:`_strip_extents` makes them.
    """

    template_ids: IntArray
    offsets: IntArray
    row: IntArray
    x_left: FloatArray
    x_right: FloatArray

    @classmethod
    def of(cls, shadows: SweptShadows, extents: StripExtents) -> _TemplateStrips:
        slot, row, x_left, x_right = extents
        offsets = np.searchsorted(slot, np.arange(shadows.slots + 1)).astype(np.int64)
        return cls(shadows.template_ids, offsets, row, x_left, x_right)

    def extents(self, template_ids: IntArray) -> StripExtents:
        """The extents of the increasing ``template_ids`` (all held here), slots numbered as in that list."""
        item, offsets = _select_segments(self.template_ids, self.offsets, template_ids)
        slot = np.repeat(np.arange(template_ids.size, dtype=np.int64), np.diff(offsets))
        return slot, self.row[item], self.x_left[item], self.x_right[item]

    def merged(self, other: _TemplateStrips) -> _TemplateStrips:
        ids, item, offsets = _merge_segments(self.template_ids, self.offsets, other.template_ids, other.offsets)
        return _TemplateStrips(
            ids,
            offsets,
            np.concatenate([self.row, other.row])[item],
            np.concatenate([self.x_left, other.x_left])[item],
            np.concatenate([self.x_right, other.x_right])[item],
        )


@dataclasses.dataclass(frozen=True, eq=False)
class FootprintRuns:
    """Rasterised footprints of the templates of a :class:`SweptShadows` at one resolution and phase.

    Runs of slot ``i`` (template ``template_ids[i]``) are ``offsets[i]:offsets[i + 1]``;
    each is the cells ``(row, col) ... (row, col + length - 1)`` relative to
    the anchor cell.

    Attributes
    ----------
    template_ids : ndarray (T',) int
    row, col, length : ndarray (R,) int
    offsets : ndarray (T' + 1,) int
    resolution_m : float
    phase : tuple[float, float]
        Position of the grid point in its anchor cell, in cells.
    """

    template_ids: IntArray
    row: IntArray
    col: IntArray
    length: IntArray
    offsets: IntArray
    resolution_m: float
    phase: tuple[float, float]

    @property
    def slots(self) -> int:
        """Number of templates included T'."""
        return int(self.offsets.size - 1)

    @property
    def reach(self) -> int:
        """Largest distance (cells) of a swept cell from the anchor cell, in rows or columns."""
        return int(max(np.max(np.abs(self.row)), np.max(np.abs(self.col)), np.max(np.abs(self.col + self.length - 1))))

    def select(self, template_ids: IntArray) -> FootprintRuns:
        """The runs of the increasing ``template_ids`` only (each must be one of :attr:`template_ids`)."""
        template_ids = np.asarray(template_ids, dtype=np.int64)
        if np.array_equal(template_ids, self.template_ids):
            return self
        run, offsets = _select_segments(self.template_ids, self.offsets, template_ids)
        return dataclasses.replace(
            self, template_ids=template_ids, row=self.row[run], col=self.col[run], length=self.length[run],
            offsets=offsets,
        )

    def merged(self, other: FootprintRuns) -> FootprintRuns:
        """These runs and ``other``'s (other templates, same resolution and phase), by template id."""
        ids, run, offsets = _merge_segments(self.template_ids, self.offsets, other.template_ids, other.offsets)
        return dataclasses.replace(
            self,
            template_ids=ids,
            row=np.concatenate([self.row, other.row])[run],
            col=np.concatenate([self.col, other.col])[run],
            length=np.concatenate([self.length, other.length])[run],
            offsets=offsets,
        )

    @functools.cached_property
    def _gather_memo(self) -> dict[object, np.ndarray]:
        """What :func:`clear_templates` derives from these runs, per table width or dtype (the runs are frozen)."""
        return {}

    def flat_cells(self, width: int) -> IntArray:
        """(R,) offset of each run's first cell in a raveled table of ``width`` columns (memoised)."""
        memo = self._gather_memo
        if width not in memo:
            memo[width] = self.row * width + self.col
        return memo[width]

    def lengths_as(self, dtype: np.dtype) -> np.ndarray:
        """(R,) :attr:`length` in ``dtype`` when it holds every length exactly, else as it is (memoised)."""
        memo = self._gather_memo
        key = np.dtype(dtype)
        if key not in memo:
            fits = self.length.size == 0 or int(self.length.max()) <= int(np.iinfo(key).max)
            memo[key] = self.length.astype(key) if fits else self.length
        return memo[key]

    def cells(self, slot: int) -> IntArray:
        """(n, 2) ``[row, col]`` offsets of every swept cell of the template in ``slot``."""
        lo, hi = int(self.offsets[slot]), int(self.offsets[slot + 1])
        length = self.length[lo:hi]
        run = np.repeat(np.arange(hi - lo), length)
        within = np.arange(run.size) - np.repeat(np.cumsum(length) - length, length)
        return np.stack([self.row[lo:hi][run], self.col[lo:hi][run] + within], axis=1)


def _strip_extents(
    shadows: SweptShadows, resolution_m: float, phase_y: float, select: np.ndarray
) -> tuple[IntArray, IntArray, FloatArray, FloatArray]:
    """Per (ellipse, row strip): slot, row, and the grown x-extent (cells, x-phase 0) met in the strip.

    The per-ellipse values are computed for every selected ellipse at once,
    the per-strip ones in chunks of about :data:`_STRIP_CHUNK` strips (whole
    ellipses) written into the outputs: each chunk's temporaries stay in the
    CPU caches, and every strip's arithmetic is the same as in one pass.
    """
    res = resolution_m
    # per-ellipse values gathered from 1-D columns, per-strip ones repeated (both much cheaper than fancy indexing)
    cx = np.take(shadows.center[:, 0], select) / res
    cy = np.take(shadows.center[:, 1], select) / res + phase_y
    sxx = np.take(shadows.inverse[:, 0, 0], select) / res**2
    sxy = np.take(shadows.inverse[:, 0, 1], select) / res**2
    syy = np.take(shadows.inverse[:, 1, 1], select) / res**2
    m = np.take(shadows.margin, select) / res
    hy = np.sqrt(syy)
    row_lo = np.floor(cy - hy - m - EDGE_EPS_CELLS).astype(np.int64)
    row_hi = np.floor(cy + hy + m + EDGE_EPS_CELLS).astype(np.int64)
    rows = row_hi - row_lo + 1
    # per ellipse: the band [a - m, a + 1 + m] of row a, in dv = v - cy, is [a + lo_c, a + hi_c]
    # clipped to [-hy, hy]; the rightmost point of the ellipse sits at dv = peak, the leftmost at -peak
    lo_c, hi_c = -m - cy, 1.0 + m - cy
    peak = sxy / np.sqrt(sxx)
    slope = sxy / syy
    half = np.sqrt(np.maximum(sxx - sxy * slope, 0.0))
    inv_syy = 1.0 / syy
    shift = cx - m
    grown = shift + 2.0 * m  # the right extent's shift: (cx - m) + 2 m, as the strips once added it
    ends = np.cumsum(rows)
    total = int(ends[-1]) if ends.size else 0
    slot = np.empty(total, dtype=shadows.slot.dtype)
    a = np.empty(total, dtype=np.int64)
    x_left = np.empty(total)
    x_right = np.empty(total)
    starts = ends - rows
    # chunk boundaries: whole ellipses, about _STRIP_CHUNK strips each
    cut = np.concatenate([[0], np.flatnonzero(np.diff(ends // _STRIP_CHUNK)) + 1, [rows.size]]) if total else [0]
    for first, last in itertools.pairwise(np.asarray(cut).tolist()):
        if last == first:
            continue
        lo_item, hi_item = int(starts[first]), int(ends[last - 1])
        part = slice(first, last)
        count = rows[part]
        out = slice(lo_item, hi_item)
        chunk_a = a[out]
        np.add(np.repeat(row_lo[part] - (starts[part] - lo_item), count), np.arange(hi_item - lo_item), out=chunk_a)
        hy_e = np.repeat(hy[part], count)
        af = chunk_a.astype(float)
        lo = np.maximum(af + np.repeat(lo_c[part], count), np.negative(hy_e))
        hi = np.maximum(np.minimum(af + np.repeat(hi_c[part], count), hy_e, out=af), lo, out=af)
        peak_e, slope_e, half_e, inv_e = (np.repeat(v[part], count) for v in (peak, slope, half, inv_syy))
        right = _extent(np.minimum(np.maximum(peak_e, lo), hi), slope_e, half_e, inv_e, 1.0)
        np.add(right, np.repeat(grown[part], count), out=x_right[out])
        left = _extent(np.minimum(np.maximum(np.negative(peak_e, out=peak_e), lo), hi), slope_e, half_e, inv_e, -1.0)
        np.add(left, np.repeat(shift[part], count), out=x_left[out])
        slot[out] = np.repeat(np.take(shadows.slot, select[part]), count)
    return slot, a, x_left, x_right


def _extent(dv: FloatArray, slope: FloatArray, half: FloatArray, inv_syy: FloatArray, side: float) -> FloatArray:
    """``slope dv ± half sqrt(max(1 - dv² / syy, 0))``: the ellipse's x at height ``dv`` on one side (in place on ``dv``)."""
    root = dv * dv
    root *= inv_syy
    np.subtract(1.0, root, out=root)
    np.maximum(root, 0.0, out=root)
    np.sqrt(root, out=root)
    root *= half
    dv *= slope
    return np.add(dv, root, out=dv) if side > 0.0 else np.subtract(dv, root, out=dv)


def _runs_of(
    local: IntArray, row: IntArray, x_left: FloatArray, x_right: FloatArray, count: int, phases_x: list[float]
) -> list[tuple[IntArray, IntArray, IntArray, IntArray]]:
    """Union the column intervals per (local slot, row) into runs, at each x-phase: (local slot, row, col, length).

    The strips' columns at x-phase ``φx`` are ``floor(x_left + φx - ε)``
    to ``floor(x_right + φx + ε)``. The union is a difference array over
    the group's bounding box (one box for every x-phase, wide enough for
    all), summed along the rows of cells; runs come out sorted by slot, row
    and column.
    """
    a0 = int(row.min())
    b0 = int(np.floor(x_left.min() - EDGE_EPS_CELLS))  # no column of any x-phase in [0, 1) lies left of it
    height = int(row.max()) - a0 + 1
    width = int(np.floor(x_right.max() + 1.0 + EDGE_EPS_CELLS)) - b0 + 2  # and a free column right of every row
    size = count * height * width
    # flat cell index of the first column of each strip's row, less b0
    base = local * height
    base += row
    base -= a0
    base *= width
    base -= b0
    out = []
    for phase_x in phases_x:
        start = np.floor(x_left + (phase_x - EDGE_EPS_CELLS)).astype(np.int64)
        start += base
        stop = np.floor(x_right + (phase_x + EDGE_EPS_CELLS)).astype(np.int64)
        stop += base
        stop += 1
        diff = np.bincount(start, minlength=size)
        diff -= np.bincount(stop, minlength=size)
        # every row of the difference array sums to 0, so one running sum over all of them is each row's
        mask = np.cumsum(diff, dtype=np.int32) > 0
        edges = np.diff(mask.view(np.int8), prepend=np.int8(0))
        on = np.flatnonzero(edges == 1)
        off = np.flatnonzero(edges == -1)
        t_on, rest = np.divmod(on, height * width)
        r_on, c_on = np.divmod(rest, width)
        out.append((t_on, r_on + a0, c_on + b0, off - on))
    return out


def _reach_m(shadows: SweptShadows | PolicyShadows) -> float:
    """Largest |x| or |y| (m) of any point of the grown shadows, relative to the grid point."""
    return float(np.max(_sample_reach(shadows.center, shadows.inverse, shadows.margin)))


def _check_phase(phase: tuple[float, float]) -> tuple[float, float]:
    if len(phase) != 2 or not all(0.0 <= float(p) < 1.0 for p in phase):
        raise ValueError(f"phase must lie in [0, 1)², got {phase}")
    return float(phase[0]), float(phase[1])


def rasterise_phases(
    shadows: SweptShadows,
    resolution_m: float,
    phases: list[tuple[float, float]],
    strips: dict[float, StripExtents] | None = None,
) -> list[FootprintRuns]:
    """Rasterise the swept footprints at several phases (see the module docstring).

    The strip extents depend only on the y-phase, so they are computed once
    per distinct ``φy`` and shifted for every ``φx``. The masks are built per
    orientation (templates of one turn share a bounding box) in chunks of
    bounded size.

    Parameters
    ----------
    shadows
        From :func:`swept_shadows`.
    resolution_m
        Cell side of the map (m).
    phases
        Positions ``(φx, φy)`` of the grid point inside its anchor cell, in cells, each in [0, 1).
    strips
        Strip extents already computed at this resolution, by ``φy``; the
        ones computed here are added to it.

    Returns
    -------
    list[FootprintRuns]
        One per phase, in the order given.
    """
    if not resolution_m > 0.0:
        raise ValueError(f"resolution_m must be > 0, got {resolution_m}")
    wanted = [_check_phase(p) for p in phases]
    strips = {} if strips is None else strips
    span = int(2 * math.ceil(_reach_m(shadows) / resolution_m) + 4)
    per_chunk = max(1, _MASK_CELLS // (span * (span + 1)))
    # chunks of slots with the same turn, as a chunk id per slot
    turns = shadows.template_ids % TURNS
    chunk_of_slot = np.empty(shadows.slots, dtype=np.int64)
    local_of_slot = np.empty(shadows.slots, dtype=np.int64)
    chunk_slots: list[IntArray] = []
    for k in range(TURNS):
        members = np.flatnonzero(turns == k)
        for first in range(0, members.size, per_chunk):
            part = members[first : first + per_chunk]
            chunk_of_slot[part] = len(chunk_slots)
            local_of_slot[part] = np.arange(part.size)
            chunk_slots.append(part)
    select = np.arange(shadows.slot.size)
    runs: dict[tuple[float, float], list[tuple[IntArray, ...]]] = {p: [] for p in wanted}
    for phase_y in sorted({p[1] for p in wanted}):
        if phase_y not in strips:
            strips[phase_y] = _strip_extents(shadows, resolution_m, phase_y, select)
        slot, row, x_left, x_right = strips[phase_y]
        phases_x = [p[0] for p in runs if p[1] == phase_y]
        # the strips come slot by slot: a chunk's items are its slots' ranges
        first_item = np.searchsorted(slot, np.arange(shadows.slots + 1))
        for members in _item_chunks(chunk_slots, first_item):
            if members[-1] - members[0] + 1 == members.size:  # consecutive slots: one range of items
                items = slice(first_item[members[0]], first_item[members[-1] + 1])
                local = slot[items] - members[0]
            else:
                count = first_item[members + 1] - first_item[members]
                items = np.repeat(first_item[members] - (np.cumsum(count) - count), count) + np.arange(int(count.sum()))
                local = np.repeat(np.arange(members.size), count)
            made = _runs_of(local, row[items], x_left[items], x_right[items], members.size, phases_x)
            for phase_x, (t, r, col, length) in zip(phases_x, made):
                runs[(phase_x, phase_y)].append((members[t], r, col, length))
    out = []
    for phase in wanted:
        slot, row, col, length = (np.concatenate(parts) for parts in zip(*runs[phase]))
        if np.any(np.diff(slot) < 0):
            order = np.argsort(slot, kind="stable")
            slot, row, col, length = slot[order], row[order], col[order], length[order]
        out.append(
            FootprintRuns(
                template_ids=shadows.template_ids,
                row=row,
                col=col,
                length=length,
                offsets=np.searchsorted(slot, np.arange(shadows.slots + 1)).astype(np.int64),
                resolution_m=float(resolution_m),
                phase=phase,
            )
        )
    return out


def _item_chunks(chunk_slots: list[IntArray], first_item: IntArray) -> list[IntArray]:
    """``chunk_slots`` split further so that no chunk has more than about :data:`_CHUNK_ITEMS` strips."""
    out = []
    for members in chunk_slots:
        count = first_item[members + 1] - first_item[members]
        cut = np.concatenate([[0], np.flatnonzero(np.diff(np.cumsum(count) // _CHUNK_ITEMS)) + 1, [members.size]])
        out.extend(part for part in _pieces(members, cut) if part.size)
    return out


def rasterise(
    shadows: SweptShadows, resolution_m: float, phase: tuple[float, float] = (0.0, 0.0)
) -> FootprintRuns:
    """Rasterise the swept footprints of all templates at one phase (see :func:`rasterise_phases`)."""
    return rasterise_phases(shadows, resolution_m, [phase])[0]


class Footprints:
    """The swept shadows of a palette's distinct templates and their rasterisations, memoised.

    Rasterising is the costly part of instantiation and depends only on the
    palette, the collision domain, the map resolution and the grid phase, so
    one :class:`Footprints` can serve many maps and grid refinements. Pass it
    to :func:`~ballbotnav.library.instances.instantiate` to reuse it.

    Shadows are computed per policy when first needed, and runs per template
    and phase when first asked for (:meth:`runs_many` may ask for a subset of
    the templates): a template's runs do not depend on the other templates
    rasterised with it, so the memo grows template by template.

    Parameters
    ----------
    policies
        The palette.
    domain
        ``"outer"`` (``D'(t)``) or ``"domain"`` (``D(t)``).
    tolerance_m
        See :func:`swept_shadows`.
    templates
        The palette's templates, if already computed.
    include
        Template ids to rasterise (None: all); only the ``distinct`` ones among them are.
    shadows
        Where the :class:`PolicyShadows` of policies of ``policies`` come
        from (a :data:`ShadowSource`, made with ``domain`` and
        ``tolerance_m``); None: :func:`policy_shadows` of them.

    Attributes
    ----------
    templates : PaletteTemplates
        The palette's templates; only the ``distinct`` ones are rasterised.
    template_ids : ndarray (T',) int
        The templates this object rasterises: the distinct ones, within ``include``.
    """

    def __init__(
        self,
        policies: PolicySet,
        domain: CollisionDomain = "outer",
        tolerance_m: float = SWEEP_TOLERANCE_M,
        *,
        templates: PaletteTemplates | None = None,
        include: IntArray | None = None,
        shadows: ShadowSource | None = None,
    ) -> None:
        if domain not in ("outer", "domain"):
            raise ValueError(f"collision domain must be 'outer' or 'domain', got {domain!r}")
        self.policies = policies
        self._source = shadows
        self.domain: CollisionDomain = domain
        self.tolerance_m = float(tolerance_m)
        self.templates = PaletteTemplates.from_policies(policies) if templates is None else templates
        ids = np.flatnonzero(self.templates.distinct)
        if include is not None:
            ids = np.intersect1d(ids, np.asarray(include, dtype=np.int64))
        self.template_ids = _check_template_ids(ids, len(policies) * TURNS)
        self._policy_shadows: dict[int, PolicyShadows] = {}
        self._policy_reach = np.full(len(policies), np.nan)  # _reach_m of each policy's shadows, once computed
        self._runs: dict[tuple[float, float, float], FootprintRuns] = {}
        self._strips: dict[tuple[float, float], _TemplateStrips] = {}
        # unturned_runs: (row, col, length) and strip extents per phase key and policy
        self._unturned: dict[tuple[float, float, float], dict[int, tuple[IntArray, IntArray, IntArray]]] = {}
        self._unturned_strip: dict[tuple[float, float], dict[int, tuple[IntArray, FloatArray, FloatArray]]] = {}
        # unturned_runs: the runs it returned, per phase key and tuple of policies (instantiation asks again and again)
        self._unturned_sets: dict[tuple[tuple[float, float, float], tuple[int, ...]], FootprintRuns] = {}

    @property
    def shadows(self) -> SweptShadows:
        """The :class:`SweptShadows` of every template of :attr:`template_ids`."""
        return self.shadows_of(self.template_ids)

    def shadows_of(self, template_ids: IntArray) -> SweptShadows:
        """The :class:`SweptShadows` of the increasing ``template_ids`` (computed per policy once)."""
        ids = _check_template_ids(template_ids, len(self.policies) * TURNS)
        self._compute_policies(ids)
        return assemble_shadows(ids, self._policy_shadows)

    def _compute_policies(self, template_ids: IntArray) -> None:
        """Compute the :class:`PolicyShadows` of the policies of ``template_ids`` not computed yet."""
        missing = [int(i) for i in np.unique(template_ids // TURNS) if int(i) not in self._policy_shadows]
        if not missing:
            return
        if self._source is None:
            chosen = [self.policies.policies[i] for i in missing]
            made, reach, _ = _shadows(chosen, xy_inverses(chosen, self.domain), self.tolerance_m)
        else:
            made, reach = self._source(missing)
        self._policy_shadows.update(zip(missing, made))
        self._policy_reach[missing] = reach

    def subset(self, template_ids: IntArray | None) -> IntArray:
        """:attr:`template_ids` within ``template_ids`` (all of them if None)."""
        if template_ids is None:
            return self.template_ids
        return np.intersect1d(self.template_ids, np.asarray(template_ids, dtype=np.int64))

    def reach_cells(self, resolution_m: float, template_ids: IntArray | None = None) -> int:
        """Bound on the row and column offsets (cells) of any swept cell, at any phase (of ``template_ids``)."""
        ids = self.subset(template_ids)
        if ids.size == 0:
            return 2
        self._compute_policies(ids)
        # a quarter turn swaps and negates x and y exactly, so a policy's reach is that of every turn
        reach = float(np.max(self._policy_reach[np.unique(ids // TURNS)]))
        return int(math.ceil(reach / resolution_m)) + 2

    def runs(self, resolution_m: float, phase: tuple[float, float] = (0.0, 0.0)) -> FootprintRuns:
        """The rasterised footprints at a resolution and phase (computed once, then reused)."""
        return self.runs_many(resolution_m, [phase])[0]

    def runs_many(
        self, resolution_m: float, phases: list[tuple[float, float]], template_ids: IntArray | None = None
    ) -> list[FootprintRuns]:
        """:meth:`runs` for several phases, of the templates ``template_ids`` (None: all); missing ones rasterised together.

        The returned runs hold :meth:`subset` of ``template_ids``, in order.
        """
        return self._runs_of_ids(self.subset(template_ids), resolution_m, phases)

    def unturned_runs(
        self, resolution_m: float, phases: list[tuple[float, float]], policies: IntArray
    ) -> list[FootprintRuns]:
        """The runs of the unturned templates ``4 p`` of the increasing palette indices ``policies``, per phase.

        Every policy's turn 0 is rasterised, whether :attr:`template_ids`
        (``include``) holds it or not: instantiation tests every turn of a
        policy with it (:func:`quarter_turn_anchors`). Memoised per policy and
        phase (a memo of its own, beside :meth:`runs_many`'s), and the runs
        returned per phase and tuple of ``policies`` (the same object for the
        same question); they equal those :meth:`runs_many` gives for the same
        templates.
        """
        chosen = np.asarray(policies, dtype=np.int64).reshape(-1).tolist()
        ids = _check_template_ids(np.asarray(chosen, dtype=np.int64) * TURNS, len(self.policies) * TURNS)
        res = round(float(resolution_m), 12)
        keys = [(res, round(float(p[0]), PHASE_DECIMALS), round(float(p[1]), PHASE_DECIMALS)) for p in phases]
        which = tuple(chosen)
        made = self._unturned_sets
        # the phases missing the same policies are rasterised in one call
        pending: dict[tuple[int, ...], list[tuple[float, float, float]]] = {}
        for key in sorted({k for k in keys if (k, which) not in made}):
            have = self._unturned.setdefault(key, {})
            missing = tuple(p for p in chosen if p not in have)
            if missing:
                pending.setdefault(missing, []).append(key)
        for missing, group in pending.items():
            shadows = self._unturned_shadows(missing)
            strips = {y: self._unturned_strips(shadows, missing, res, y) for y in sorted({k[2] for k in group})}
            for key, runs in zip(group, rasterise_phases(shadows, res, [(k[1], k[2]) for k in group], strips)):
                cut = runs.offsets
                parts = zip(_pieces(runs.row, cut), _pieces(runs.col, cut), _pieces(runs.length, cut))
                self._unturned[key].update(zip(missing, parts))
                if missing == which:  # rasterised just as asked for: these are the runs to return
                    made[(key, which)] = runs
        out = []
        for key in keys:
            runs = made.get((key, which))
            if runs is None:
                parts = [self._unturned[key][p] for p in chosen]
                offsets = np.zeros(len(parts) + 1, dtype=np.int64)
                np.cumsum([part[0].size for part in parts], out=offsets[1:])
                row, col, length = (np.concatenate(column) for column in zip(*parts))
                runs = made[(key, which)] = FootprintRuns(ids, row, col, length, offsets, key[0], (key[1], key[2]))
            out.append(runs)
        return out

    def _unturned_shadows(self, policies: tuple[int, ...]) -> SweptShadows:
        """The :class:`SweptShadows` of the unturned templates of ``policies`` (what :meth:`shadows_of` gives)."""
        ids = np.asarray(policies, dtype=np.int64) * TURNS
        self._compute_policies(ids)
        parts = [self._policy_shadows[p] for p in policies]
        count = [part.center.shape[0] for part in parts]
        return SweptShadows(
            template_ids=ids,
            slot=np.repeat(np.arange(len(parts), dtype=np.int64), count),
            center=np.concatenate([part.center for part in parts]),
            inverse=np.concatenate([part.inverse for part in parts]),
            margin=np.concatenate([part.margin for part in parts]),
        )

    def _unturned_strips(
        self, shadows: SweptShadows, policies: tuple[int, ...], resolution_m: float, phase_y: float
    ) -> StripExtents:
        """:func:`_strip_extents` of :meth:`_unturned_shadows` of ``policies``, memoised per policy."""
        have = self._unturned_strip.setdefault((resolution_m, phase_y), {})
        new = [slot for slot, p in enumerate(policies) if p not in have]
        if new:
            every = len(new) == len(policies)
            select = np.arange(shadows.slot.size) if every else np.flatnonzero(np.isin(shadows.slot, new))
            slot, row, x_left, x_right = _strip_extents(shadows, resolution_m, phase_y, select)
            cut = np.append(np.searchsorted(slot, new), slot.size)  # the items come slot by slot
            parts = zip(_pieces(row, cut), _pieces(x_left, cut), _pieces(x_right, cut))
            have.update(zip((policies[i] for i in new), parts))
            if every:  # every slot computed here, in order: already what the pieces would concatenate to
                return slot, row, x_left, x_right
        parts = [have[p] for p in policies]
        slot = np.repeat(np.arange(len(parts), dtype=np.int64), [part[0].size for part in parts])
        row, x_left, x_right = (np.concatenate(column) for column in zip(*parts))
        return slot, row, x_left, x_right

    def _runs_of_ids(
        self, ids: IntArray, resolution_m: float, phases: list[tuple[float, float]]
    ) -> list[FootprintRuns]:
        """The runs of the increasing template ids ``ids`` at each phase (memoised, missing ones rasterised)."""
        res = round(float(resolution_m), 12)
        keys = [(res, round(float(p[0]), PHASE_DECIMALS), round(float(p[1]), PHASE_DECIMALS)) for p in phases]
        if ids.size == 0:
            return [self._empty_runs(k) for k in keys]
        # the phases missing the same templates are rasterised in one call
        pending: dict[bytes, tuple[IntArray, list[tuple[float, float, float]]]] = {}
        for key in sorted(set(keys)):
            have = self._runs.get(key)
            missing = ids if have is None else np.setdiff1d(ids, have.template_ids, assume_unique=True)
            if missing.size:
                pending.setdefault(missing.tobytes(), (missing, []))[1].append(key)
        for missing, group in pending.values():
            shadows = self.shadows_of(missing)
            strips = {y: self._strip_extents_of(shadows, res, y) for y in sorted({k[2] for k in group})}
            made = rasterise_phases(shadows, res, [(k[1], k[2]) for k in group], strips)
            for key, runs in zip(group, made):
                have = self._runs.get(key)
                self._runs[key] = runs if have is None else have.merged(runs)
        return [self._runs[k].select(ids) for k in keys]

    def _strip_extents_of(self, shadows: SweptShadows, resolution_m: float, phase_y: float) -> StripExtents:
        """:func:`_strip_extents` of ``shadows`` (templates of this palette), memoised per template."""
        have = self._strips.get((resolution_m, phase_y))
        ids = shadows.template_ids
        known = np.zeros(ids.size, dtype=bool) if have is None else np.isin(ids, have.template_ids)
        if not np.all(known):
            new = np.flatnonzero(~known)
            select = np.flatnonzero(np.isin(shadows.slot, new))
            slot, row, x_left, x_right = _strip_extents(shadows, resolution_m, phase_y, select)
            part = _TemplateStrips.of(
                dataclasses.replace(shadows, template_ids=ids[new]),
                (np.searchsorted(new, slot), row, x_left, x_right),
            )
            have = part if have is None else have.merged(part)
            self._strips[(resolution_m, phase_y)] = have
        assert have is not None
        return have.extents(ids)

    def _empty_runs(self, key: tuple[float, float, float]) -> FootprintRuns:
        empty = np.zeros(0, dtype=np.int64)
        return FootprintRuns(empty, empty, empty, empty, np.zeros(1, np.int64), key[0], (key[1], key[2]))

    def matches(self, policies: PolicySet, domain: CollisionDomain) -> bool:
        """Whether these footprints were made from ``policies`` with ``domain``."""
        return policies is self.policies and domain == self.domain


ShadowSource = Callable[[list[int]], tuple[list[PolicyShadows], FloatArray]]
"""``source(indices)``: the :class:`PolicyShadows` of policies ``indices`` of a palette and their reach (m)."""


class _RungShadows:
    """The :class:`PolicyShadows` of a palette's policies at any rung, from the base palette's (shared by the rungs).

    A rung's policy has the shapes ``P / f²`` of its base policy
    (:meth:`~ballbotnav.policies.policy.Policy.scaled`) and the same centres,
    so its inverses are ``f² P^{-1}``: one batched inverse per base policy
    serves every rung. And the extra growth that decides the decimation
    stride (:func:`_decimate`) grows with ``f`` (the widening is ``f`` times
    the base policy's, the centre gaps and steps do not change), so no rung
    keeps a larger stride than a smaller rung did: a rung's search stops at
    the stride of the largest smaller rung done so far. A policy that keeps
    every sample at a smaller rung (none of the default palette's does at
    0.15 m: 41 keep every second sample, 8 every fourth, one every 256th)
    is not searched again: its shadows at a rung are its samples with the
    rung's inverses, as :func:`_shadows` makes them when it keeps every
    sample.
    """

    def __init__(self, base: PolicySet, domain: CollisionDomain, tolerance_m: float) -> None:
        self.base = base
        self.domain: CollisionDomain = domain
        self.tolerance_m = float(tolerance_m)
        self._inverse: dict[int, FloatArray] = {}
        self._strides: dict[int, list[tuple[float, int]]] = {}  # per base policy: (factor, stride) done
        self._samples: dict[int, tuple[FloatArray, FloatArray]] = {}  # per base policy: centre, margin

    def _kept_samples(self, index: int) -> tuple[FloatArray, FloatArray]:
        """A base policy's XY centres and their :func:`_shadows` margins (m), all samples kept."""
        if index not in self._samples:
            center = np.ascontiguousarray(self.base.policies[index].center[:, :2])
            margin = _step_margins(center, np.array([center.shape[0]]))
            for values in (center, margin):
                values.setflags(write=False)  # shared by the rungs' shadows
            self._samples[index] = (center, margin)
        return self._samples[index]

    def source(self, factor: float) -> ShadowSource:
        """The :data:`ShadowSource` of the rung at scale factor ``factor``."""
        return functools.partial(self.at, float(factor))

    def at(self, factor: float, indices: list[int]) -> tuple[list[PolicyShadows], FloatArray]:
        """The shadows and reach (m) of base policies ``indices`` at scale factor ``factor``."""
        missing = [i for i in dict.fromkeys(indices) if i not in self._inverse]
        self._inverse.update(zip(missing, xy_inverses([self.base.policies[i] for i in missing], self.domain)))
        square = factor**2
        cap = [min((s for f, s in self._strides.get(i, ()) if f <= factor), default=np.iinfo(np.int64).max)
               for i in indices]
        # _decimate searches a policy only with a stride cap of 2 or more, more than 2 samples and a tolerance
        search = [
            k for k, i in enumerate(indices)
            if cap[k] >= 2 and self.base.policies[i].center.shape[0] > 2 and self.tolerance_m > 0.0
        ]
        made: list[PolicyShadows | None] = [None] * len(indices)
        reach = np.empty(len(indices))
        stride = np.ones(len(indices), dtype=np.int64)
        if search:
            found, found_reach, found_stride = _shadows(
                [self.base.policies[indices[k]] for k in search],
                [self._inverse[indices[k]] * square for k in search],
                self.tolerance_m,
                np.asarray([cap[k] for k in search], dtype=np.int64),
            )
            for k, shadow in zip(search, found):
                made[k] = shadow
            reach[search] = found_reach
            stride[search] = found_stride
        searched = set(search)
        for k, i in enumerate(indices):
            if k in searched:
                continue
            center, margin = self._kept_samples(i)
            inverse = self._inverse[i] * square
            made[k] = PolicyShadows(center=center, inverse=inverse, margin=margin)
            reach[k] = np.max(_sample_reach(center, inverse, margin))
        for i, s in zip(indices, stride.tolist()):
            self._strides.setdefault(i, []).append((factor, s))
        return [shadow for shadow in made if shadow is not None], reach


class ScaledFootprints:
    """The :class:`Footprints` of a palette at several scales, one per rung, memoised like :class:`Footprints`.

    Pass it to :func:`~ballbotnav.library.instantiation.instantiate` with
    the :class:`~ballbotnav.library.scales.ScaledPalette` it was made from
    to reuse the rasterisations between calls.

    Parameters
    ----------
    scales
        The palette at its rungs.
    domain, tolerance_m
        As for :class:`Footprints`.

    Attributes
    ----------
    base_templates : PaletteTemplates
        The templates of ``scales.base``.
    factors : tuple[float, ...]
        Rung ``r``'s scale over the base palette's domain scale.
    templates : PaletteTemplates
        The templates of ``scales.policies`` (:meth:`PaletteTemplates.at_scales`).
    rungs : list[Footprints]
        Footprints of rung ``r`` (``scales.scales_m[r]``, largest first), with
        that rung's templates numbered from 0.
    """

    def __init__(
        self, scales: ScaledPalette, domain: CollisionDomain = "outer", tolerance_m: float = SWEEP_TOLERANCE_M
    ) -> None:
        block = len(scales.base)
        names = scales.policies.names
        self.scales = scales
        self.domain: CollisionDomain = domain
        self.base_templates = PaletteTemplates.from_policies(scales.base)
        self.factors = tuple(rung / scales.base.domain_scale_m for rung in scales.scales_m)
        self.templates = self.base_templates.at_scales(self.factors, names)
        shared = _RungShadows(scales.base, domain, tolerance_m)
        self.rungs = [
            Footprints(
                dataclasses.replace(scales.policies, policies=scales.policies.policies[r * block : (r + 1) * block]),
                domain,
                tolerance_m,
                templates=self.templates.block(r * block, block),
                shadows=shared.source(factor),
            )
            for r, factor in enumerate(self.factors)
        ]

    def matches(self, scales: ScaledPalette, domain: CollisionDomain) -> bool:
        """Whether these footprints were made from ``scales`` with ``domain``."""
        return scales is self.scales and domain == self.domain


def free_run_lengths(blocked: NDArray[np.bool_]) -> NDArray[np.int32]:
    """``F[i, j]``: consecutive free cells from ``(i, j)`` rightwards (0 on an obstacle).

    The row's end counts as an obstacle.
    """
    rows, cols = blocked.shape
    column = np.arange(cols, dtype=np.int32)
    next_blocked = np.where(blocked, column, np.int32(cols))
    next_blocked = np.minimum.accumulate(next_blocked[:, ::-1], axis=1)[:, ::-1]
    return (next_blocked - column).astype(np.int32)


def clear_templates(free_run: NDArray[np.int32], anchors: IntArray, runs: FootprintRuns) -> NDArray[np.bool_]:
    """(G, T') whether the template of slot ``i`` anchored at cell ``anchors[g]`` sweeps only free cells.

    Parameters
    ----------
    free_run
        :func:`free_run_lengths` of the padded inflated map; every anchor
        plus :attr:`FootprintRuns.reach` must stay inside it.
    anchors
        (G, 2) ``[row, col]`` of the anchor cells in the padded grid.
    runs
        The footprints at the anchors' phase.
    """
    anchors = np.asarray(anchors, dtype=np.int64).reshape(-1, 2)
    out = np.empty((anchors.shape[0], runs.slots), dtype=bool)
    runs_total = max(int(runs.row.size), 1)
    block = max(1, _GATHER_BLOCK // runs_total)
    starts = runs.offsets[:-1]
    # flat cell indices: one gather from the raveled table (much cheaper than indexing it with two arrays)
    width = free_run.shape[1]
    flat = np.ascontiguousarray(free_run).reshape(-1)
    anchor = anchors[:, 0] * width + anchors[:, 1]
    cell = runs.flat_cells(width)
    # the lengths in the table's integer type (when they fit): a comparison without a cast of every gathered entry
    length = runs.lengths_as(flat.dtype) if np.issubdtype(flat.dtype, np.integer) else runs.length
    for first in range(0, anchors.shape[0], block):
        ok = np.take(flat, anchor[first : first + block, None] + cell[None, :]) >= length
        out[first : first + block] = np.logical_and.reduceat(ok, starts, axis=1)
    return out


def quarter_turn_anchors(
    anchors: IntArray, phase: FloatArray, shape: tuple[int, int]
) -> tuple[IntArray, FloatArray, tuple[int, int]]:
    """The collision test of a template turned once more, as a test of the template on the turned grid.

    A quarter turn ``(x, y) -> (-y, x)`` about the grid point maps the cell
    ``(i, j)`` (row, column) of a footprint at phase ``ψ`` onto the cell
    ``(j, s - 1 - i)`` of the turned footprint at phase ``φ`` with
    ``ψ = (φy, (1 - φx) mod 1)`` and ``s = 1`` if ``φx > 0`` else 0: cell
    squares go to cell squares and the grown shadows to the turned ones, so
    the turned footprint is exactly the turned cell set (the quarter turns
    of :func:`assemble_shadows` permute and negate entries exactly). Hence a
    template turned ``k + 1`` times, anchored at cell ``(I, J)`` of a grid of
    shape ``(H, W)`` at phase ``φ``, sweeps only free cells iff the template
    turned ``k`` times, anchored at ``(W - J - s, I)`` at phase ``ψ``, does
    on ``numpy.rot90(grid)`` (shape ``(W, H)``).

    Parameters
    ----------
    anchors
        (G, 2) ``[row, col]`` anchor cells in a grid of shape ``shape``.
    phase
        (G, 2) ``[φx, φy]`` of the grid points in their anchor cells, in
        cells, rounded to :data:`PHASE_DECIMALS`.
    shape
        ``(H, W)`` of the grid.

    Returns
    -------
    anchors : ndarray (G, 2) int
        The anchor cells in ``numpy.rot90`` of the grid.
    phase : ndarray (G, 2)
        ``ψ``, rounded to :data:`PHASE_DECIMALS`.
    shape : tuple[int, int]
        ``(W, H)``.
    """
    anchors = np.asarray(anchors, dtype=np.int64).reshape(-1, 2)
    phase = np.asarray(phase, dtype=float).reshape(-1, 2)
    wraps = phase[:, 0] > 0.0
    turned_phase = np.stack([phase[:, 1], np.where(wraps, np.round(1.0 - phase[:, 0], PHASE_DECIMALS), 0.0)], axis=1)
    turned = np.stack([shape[1] - anchors[:, 1] - wraps, anchors[:, 0]], axis=1)
    return turned, turned_phase, (int(shape[1]), int(shape[0]))
