"""Coverage of the navigable position-state region by the library's start domains.

docs/method.md §7.3: coverage is the fraction of the bounded position-state region —
the free positions of the inflated map times a velocity box — that lies in at
least one instance's start domain ``S``, estimated by uniform sampling
(:func:`sample_region`, seeded).

Testing each sample against every instance would cost ``samples × K``; instead
the test works per *start kind*: the distinct pairs (start centre relative to
the grid point, start shape) among the templates — for a palette with
rotation-invariant trim domains, one kind per trim velocity and orientation.
For a sample ``s = (p, v)`` and a kind with shape ``[[A, B], [B^T, C]]`` and
centre ``c``, the level splits into a velocity part and a position part:

    level = (e_p - p*)^T A (e_p - p*) + e_v^T (C - B^T A^{-1} B) e_v,
    e = s - c - (o, 0),  p* = -A^{-1} B e_v,

so the kind can contain ``s`` only if the velocity part is at most 1, and then
only for grid points ``o`` in a small box around ``p - c_p - p*``. Those few
points are enumerated and tested exactly with the full 4D level; a sample is
covered if one of them holds an instance of that kind. The work is
``O(samples × kinds)`` plus a handful of exact level evaluations per sample.

**Nested start domains.** A palette at several scales
(:class:`~ballbotnav.library.scales.ScaledPalette`) has, per base start
domain, one kind per rung: one centre, shapes ``P / s²``. The smaller ones lie
inside the larger ones (a level ``e^T P e / s²`` falls as ``s`` grows, by at
least :data:`NESTED_RATIO_MIN` squared between neighbours, far beyond
rounding), so at each grid point only the largest rung of each such *family*
can decide coverage; :meth:`StartIndex.build` indexes only that one.

**Two orders.** When a kind has few instances (few against the samples), it
is cheaper to go the other way round: the samples are bucketed on a square
grid, and each instance lists the samples of the buckets its start domain's
position box ``c_p + o ± sqrt(diag(P^{-1}))`` meets (a necessary condition for
the level to be at most 1); those in the box, and in the velocity box
``c_v ± sqrt(diag(P^{-1}))`` (necessary too), are then tested exactly with the
full 4D level. :meth:`StartIndex.covered` estimates those candidates per kind (the
samples spread evenly) and takes this *instance-major* order for the kinds
where they are few against the box rows the other order would list
(:meth:`StartIndex._instance_major`); the other kinds are tested sample-major
as above, largest scale first, on the samples still uncovered.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from functools import cached_property

import numpy as np
from numpy.typing import NDArray

from ballbotnav.library.templates import IntArray, PaletteTemplates
from ballbotnav.maps.occupancy import OccupancyMap
from ballbotnav.types import FloatArray

LATTICE_EPS = 1e-9
"""Outward slack (in grid steps) when listing the grid points near a sample."""

_PAIR_BLOCK = 1 << 20
"""Most (sample, kind) pairs or (sample, kind, grid point) candidates evaluated at once."""

NESTED_RATIO_MIN = 1.0 + 1e-6
"""Smallest ratio between two scales of one start-domain family for the smaller to count as nested."""

_KIND_GROUP = 16
"""Kinds tested together between two drops of the covered samples (largest first)."""

KEY_MAJOR_WEIGHT = 0.25
"""Instance-major when a kind's estimated candidates per sample are at most this times its box rows per sample."""

SHADOW_RTOL = 1e-9
"""Relative outward slack of the position box around an instance's start domain."""

SHADOW_ATOL_M = 1e-12
"""Absolute outward slack (m) of the position box around an instance's start domain."""


def sample_region(
    occupancy: OccupancyMap,
    velocity_box_m_s: tuple[float, float],
    count: int,
    rng: np.random.Generator | int | None = 0,
) -> FloatArray:
    """Uniform samples of the position-state region (free positions × velocity box).

    Parameters
    ----------
    occupancy
        The map whose free cells are the free positions (pass the inflated map).
    velocity_box_m_s
        Half-widths ``(vx, vy)`` (m/s): velocities are uniform in
        ``[-vx, vx] × [-vy, vy]``.
    count
        Number of samples.
    rng
        Generator or seed.

    Returns
    -------
    ndarray (count, 4)
        ``[x, y, x', y']``; positions uniform over the free area (cells have
        equal area, so a uniform free cell plus a uniform point inside it).

    Raises
    ------
    ValueError
        If the map has no free cell or the velocity box is negative.
    """
    gen = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
    vx, vy = (float(v) for v in velocity_box_m_s)
    if not (vx >= 0.0 and vy >= 0.0):
        raise ValueError(f"velocity box half-widths must be >= 0, got {velocity_box_m_s}")
    free = np.flatnonzero(~occupancy.occupied.ravel())
    if free.size == 0:
        raise ValueError("the map has no free cell to sample")
    cells = free[gen.integers(0, free.size, int(count))]
    rows, cols = np.divmod(cells, occupancy.shape[1])
    corner = np.asarray(occupancy.origin_xy) + np.stack([cols, rows], axis=1) * occupancy.resolution_m
    position = corner + gen.random((int(count), 2)) * occupancy.resolution_m
    velocity = (2.0 * gen.random((int(count), 2)) - 1.0) * np.array([vx, vy])
    return np.concatenate([position, velocity], axis=1)


@dataclasses.dataclass(frozen=True, eq=False)
class StartKinds:
    """The distinct start domains of a palette's templates, up to translation.

    Attributes
    ----------
    kind : ndarray (T,) int
        Kind of each template's start domain.
    center : ndarray (n_kinds, 4)
        Start centre relative to the grid point.
    shape : ndarray (n_kinds, 4, 4)
        Start shape matrix.
    family : ndarray (T,) int
        Family of each template: the templates of one family have start
        domains with one centre and shapes ``P / scale²`` (one ``P`` per
        family), so a larger scale's domain holds a smaller one's. Without
        scales every kind is a family of its own.
    scale : ndarray (T,)
        Scale of each template's start domain within its family.
    """

    kind: IntArray
    center: FloatArray
    shape: FloatArray
    family: IntArray
    scale: FloatArray

    @classmethod
    def from_templates(
        cls, templates: PaletteTemplates, family: IntArray | None = None, scale: FloatArray | None = None
    ) -> StartKinds:
        """Group the templates by identical start centre and shape.

        Parameters
        ----------
        templates
            The templates.
        family, scale
            (T,) start-domain family and scale of each template (see the
            attributes), e.g. from :func:`scaled_families`; None: every kind
            is its own family.

        Raises
        ------
        ValueError
            If two scales of one family are closer than :data:`NESTED_RATIO_MIN`.
        """
        rows = np.concatenate([templates.start_center, templates.start_shape.reshape(-1, 16)], axis=1)
        _, first, kind = np.unique(rows, axis=0, return_index=True, return_inverse=True)
        kind = kind.reshape(-1).astype(np.int64)
        if family is None or scale is None:
            family, scale = kind, np.ones(kind.size)
        family = np.asarray(family, dtype=np.int64)
        scale = np.asarray(scale, dtype=float)
        if family.shape != kind.shape or scale.shape != kind.shape:
            raise ValueError(f"family and scale must be ({kind.size},), got {family.shape} and {scale.shape}")
        _check_nested(family, scale)
        return cls(
            kind=kind,
            center=templates.start_center[first],
            shape=templates.start_shape[first],
            family=family,
            scale=scale,
        )

    def __len__(self) -> int:
        return int(self.center.shape[0])

    @cached_property
    def nested(self) -> bool:
        """Whether some family holds more than one kind (else each kind is a family of its own)."""
        pairs = np.unique(np.stack([self.family, self.kind], axis=1), axis=0)
        return bool(np.unique(pairs[:, 0]).size < pairs.shape[0])

    @cached_property
    def position_reach(self) -> FloatArray:
        """(n_kinds, 2) half-widths ``sqrt(diag(P^{-1}))`` of each start domain's position shadow (m)."""
        inverse = np.linalg.inv(self.shape)
        return np.sqrt(np.stack([inverse[:, 0, 0], inverse[:, 1, 1]], axis=1))

    @cached_property
    def velocity_reach(self) -> FloatArray:
        """(n_kinds, 2) half-widths ``sqrt(diag(P^{-1}))`` of each start domain's velocity shadow (m/s)."""
        inverse = np.linalg.inv(self.shape)
        return np.sqrt(np.stack([inverse[:, 2, 2], inverse[:, 3, 3]], axis=1))

    @cached_property
    def kind_scale(self) -> FloatArray:
        """(n_kinds,) largest scale of the templates of each kind (the order in which kinds are tested)."""
        out = np.zeros(len(self))
        np.maximum.at(out, self.kind, self.scale)
        return out


def _check_nested(family: IntArray, scale: FloatArray) -> None:
    """Raise ValueError if two different scales of one family are closer than :data:`NESTED_RATIO_MIN`."""
    if family.size == 0:
        return
    order = np.lexsort((scale, family))
    f, v = family[order], scale[order]
    same = (f[1:] == f[:-1]) & (v[1:] != v[:-1])
    if not np.all(v > 0.0) or np.any(v[1:][same] < v[:-1][same] * NESTED_RATIO_MIN):
        raise ValueError(f"start-domain scales must be > 0 and differ by a factor >= {NESTED_RATIO_MIN} per family")


def scaled_families(base: PaletteTemplates, factors: FloatArray) -> tuple[IntArray, FloatArray]:
    """(T,) family and scale of the templates :meth:`PaletteTemplates.at_scales` makes of ``base``.

    Template ``r T_b + b`` is base template ``b`` at factor ``factors[r]``:
    its family is the kind of ``b``'s start domain among the base templates.
    """
    factors = np.asarray(factors, dtype=float).reshape(-1)
    base_kind = StartKinds.from_templates(base).kind
    return np.tile(base_kind, factors.size), np.repeat(factors, base_kind.size)


_LATTICE_BITS = 21
"""Bits per grid coordinate in the (kind, grid index) keys: grid indices must lie in ±2^20."""


def lattice_keys(kind: IntArray, lattice: IntArray) -> NDArray[np.int64]:
    """One int64 key per (kind, grid index) (K,), (K, 2): kind in the top bits, iy and ix offset to be >= 0.

    Grid indices must lie in ±2^20 (:meth:`StartIndex.build` checks); the keys
    sort by kind, then iy, then ix.
    """
    bias = np.int64(1 << (_LATTICE_BITS - 1))
    bits = np.int64(_LATTICE_BITS)
    return (kind.astype(np.int64) << (2 * bits)) | ((lattice[:, 1] + bias) << bits) | (lattice[:, 0] + bias)


@dataclasses.dataclass(frozen=True, eq=False)
class _SampleBuckets:
    """Sample positions bucketed on a square grid: samples ``order[i]`` sorted by bucket ``key[i]``.

    Bucket ``(bx, by)`` of side ``side_m`` from ``origin`` has key ``by nx + bx``.
    """

    origin: FloatArray
    side_m: float
    shape: tuple[int, int]
    order: IntArray
    key: IntArray

    @staticmethod
    def side(positions: FloatArray, side_m: float) -> float:
        """The bucket side: ``side_m``, or larger so that no axis has more than :data:`_BUCKETS_PER_AXIS_MAX`."""
        spread = max(float(np.ptp(positions[:, 0])), float(np.ptp(positions[:, 1])))
        return max(float(side_m), spread / _BUCKETS_PER_AXIS_MAX)

    @classmethod
    def build(cls, positions: FloatArray, side_m: float) -> _SampleBuckets:
        """Bucket ``positions`` (n, 2) with buckets of :meth:`side` (``side_m``) from their smallest corner."""
        origin = np.array([positions[:, 0].min(), positions[:, 1].min()])
        side = cls.side(positions, side_m)
        cell = np.floor((positions - origin) / side).astype(np.int64)
        nx, ny = int(cell[:, 0].max()) + 1, int(cell[:, 1].max()) + 1
        key = cell[:, 1] * nx + cell[:, 0]
        order = np.argsort(key, kind="stable")
        return cls(origin=origin, side_m=side, shape=(nx, ny), order=order, key=key[order])

    def rows(self, lo: FloatArray, hi: FloatArray) -> tuple[IntArray, IntArray, IntArray]:
        """Per box ``lo..hi`` (m, 2) and bucket row it meets: (box, first, stop) positions in :attr:`order`."""
        nx, ny = self.shape
        top = np.array([nx - 1, ny - 1])
        first = np.clip(np.floor((lo - self.origin) / self.side_m), 0, top).astype(np.int64)
        last = np.clip(np.floor((hi - self.origin) / self.side_m), -1, top).astype(np.int64)
        meets = np.all(last >= first, axis=1) & np.all(hi >= self.origin, axis=1)
        count = np.where(meets, last[:, 1] - first[:, 1] + 1, 0)
        box = np.repeat(np.arange(lo.shape[0]), count)
        by = first[box, 1] + np.arange(box.size) - np.repeat(np.cumsum(count) - count, count)
        start = np.searchsorted(self.key, by * nx + first[box, 0], side="left")
        stop = np.searchsorted(self.key, by * nx + last[box, 0], side="right")
        return box, start, stop


_BUCKETS_PER_AXIS_MAX = 1 << 12
"""Most sample buckets along one axis (the bucket side grows on very large maps)."""


def _largest_per_family(kinds: StartKinds, template: IntArray, lattice: IntArray) -> IntArray:
    """Indices of the instances (template, grid index) of the largest scale of their family at their grid point."""
    if template.size == 0:
        return np.zeros(0, dtype=np.int64)
    key = lattice_keys(kinds.family[template], lattice)
    order = np.lexsort((-kinds.scale[template], key))
    first = np.ones(order.size, dtype=bool)
    first[1:] = key[order[1:]] != key[order[:-1]]
    return order[first]


def _top_keys(kinds: StartKinds, template: IntArray, lattice: IntArray) -> NDArray[np.int64] | None:
    """The sorted distinct :func:`lattice_keys` of the instances :func:`_largest_per_family` keeps, or None.

    From one sort of packed (family key, scale rank) integers instead of a
    lexsort and a gather of the instances: a family's templates of one scale
    share one start kind, so (family, scale) names the kind kept. None when
    the packed keys would not fit in 63 bits or some (family, scale) has
    several kinds (then :func:`_largest_per_family` decides).
    """
    scales, rank = np.unique(-kinds.scale, return_inverse=True)  # rank 0: the largest scale
    rank = rank.reshape(-1)
    families = int(kinds.family.max(initial=-1)) + 1
    kind_of = np.full((families, scales.size), -1, dtype=np.int64)
    kind_of[kinds.family, rank] = kinds.kind
    if template.size == 0 or np.any(kind_of[kinds.family, rank] != kinds.kind):
        return None
    key = lattice_keys(kinds.family[template], lattice)
    if float(key.max() + 1) * scales.size >= 2.0**63:
        return None
    packed = key * scales.size + rank[template]
    packed.sort()
    family_key, chosen = np.divmod(packed, scales.size)
    first = np.ones(packed.size, dtype=bool)
    first[1:] = family_key[1:] != family_key[:-1]  # the largest scale of each (family, grid point)
    family_key, chosen = family_key[first], chosen[first]
    point_bits = np.int64((1 << (2 * _LATTICE_BITS)) - 1)
    family = family_key >> np.int64(2 * _LATTICE_BITS)
    keys = (kind_of[family, chosen] << np.int64(2 * _LATTICE_BITS)) | (family_key & point_bits)
    keys.sort()  # distinct: the kinds of two families differ
    return keys


@dataclasses.dataclass(frozen=True, eq=False)
class StartIndex:
    """Which start kinds sit at which grid points, for fast coverage queries.

    Build with :meth:`build`; :meth:`covered` answers "is this state in some
    start domain" for many states at once.

    Attributes
    ----------
    kinds : StartKinds
    spacing_m : float
        Grid spacing ``h`` (m); grid index ``(ix, iy)`` is the point ``(ix h, iy h)``.
    keys : ndarray (n,) int64
        Sorted keys of the occupied (kind, grid index) pairs.
    """

    kinds: StartKinds
    spacing_m: float
    keys: NDArray[np.int64]

    @cached_property
    def kind_bounds(self) -> IntArray:
        """(n_kinds + 1,) where each kind's keys start in :attr:`keys` (they are sorted by kind first)."""
        kind_of_key = self.keys >> np.int64(2 * _LATTICE_BITS)
        return np.searchsorted(kind_of_key, np.arange(len(self.kinds) + 1)).astype(np.int64)

    @cached_property
    def lattice(self) -> IntArray:
        """(n, 2) grid index ``(ix, iy)`` of each key."""
        mask = np.int64((1 << _LATTICE_BITS) - 1)
        bias = np.int64(1 << (_LATTICE_BITS - 1))
        return np.stack([(self.keys & mask) - bias, ((self.keys >> np.int64(_LATTICE_BITS)) & mask) - bias], axis=1)

    @classmethod
    def build(
        cls, kinds: StartKinds, template: IntArray, lattice: IntArray, spacing_m: float
    ) -> StartIndex:
        """Index instances given by template id (K,) and grid index (K, 2) at spacing ``spacing_m``."""
        lattice = np.asarray(lattice, dtype=np.int64).reshape(-1, 2)
        limit = 1 << (_LATTICE_BITS - 1)
        if lattice.size and (lattice.min() < -limit or lattice.max() >= limit):
            raise ValueError(f"grid index out of range ±{limit}: the map is too large for spacing {spacing_m:g} m")
        template = np.asarray(template, dtype=np.int64).reshape(-1)
        keys = _top_keys(kinds, template, lattice) if kinds.nested else None
        if keys is None:
            if kinds.nested:
                top = _largest_per_family(kinds, template, lattice)
                template, lattice = template[top], np.take(lattice, top, axis=0)
            keys = np.unique(lattice_keys(kinds.kind[template], lattice))
        return cls(kinds=kinds, spacing_m=float(spacing_m), keys=keys)

    def covered(self, states: FloatArray) -> NDArray[np.bool_]:
        """(n,) whether each position state (n, 4) lies in at least one indexed start domain.

        The kinds with few candidates are tested instance-major (see the
        module docstring), the others sample-major in groups of
        :data:`_KIND_GROUP`, largest scale first, each on the samples no
        earlier test covered.
        """
        states = np.asarray(states, dtype=float).reshape(-1, 4)
        out = np.zeros(states.shape[0], dtype=bool)
        if self.keys.size == 0 or states.shape[0] == 0:
            return out
        present = np.flatnonzero(np.diff(self.kind_bounds) > 0)
        side = _SampleBuckets.side(states[:, :2], float(np.min(self.kinds.position_reach[present])))
        extent = np.maximum(np.array([np.ptp(states[:, 0]), np.ptp(states[:, 1])]), 0.0) + side
        by_key = self._instance_major(side, float(np.prod(extent)), states.shape[0])
        if np.any(by_key):
            buckets = _SampleBuckets.build(states[:, :2], side)
            chosen = np.flatnonzero(by_key)
            first, stop = self.kind_bounds[chosen], self.kind_bounds[chosen + 1]
            keys = np.repeat(first - (np.cumsum(stop - first) - (stop - first)), stop - first) + np.arange(
                int(np.sum(stop - first))
            )
            lo, hi = self._position_boxes(keys)
            box, start, stop = buckets.rows(lo, hi)
            out |= self._covered_by_keys(states, buckets, keys, box, start, stop, lo, hi)
        present = present[~by_key[present]]
        present = present[np.argsort(-self.kinds.kind_scale[present], kind="stable")]
        todo = np.flatnonzero(~out)
        for group in np.array_split(present, max(1, math.ceil(present.size / _KIND_GROUP))):
            if todo.size == 0 or group.size == 0:
                break
            block = max(1, _PAIR_BLOCK // group.size)
            hit = np.zeros(todo.size, dtype=bool)
            for first in range(0, todo.size, block):
                hit[first : first + block] = self._covered_block(states[todo[first : first + block]], group)
            out[todo[hit]] = True
            todo = todo[~hit]
        return out

    def _instance_major(self, side: float, area: float, samples: int) -> NDArray[np.bool_]:
        """(n_kinds,) whether to test each kind instance-major: its estimated candidates are few per sample.

        Instance-major, a kind costs about its instances times the samples
        expected in its position box grown by one bucket (the samples spread
        evenly over their bounding box); sample-major, about one box row per
        grid step of its position shadow per sample. The kind goes
        instance-major when the first is at most :data:`KEY_MAJOR_WEIGHT`
        times the second. ``side`` is the bucket side (m), ``area`` that of
        the samples' bounding box grown by one bucket (m²).
        """
        count = np.diff(self.kind_bounds)
        reach = self.kinds.position_reach
        candidates = count * (samples / area) * np.prod(2.0 * reach + side, axis=1)
        box_rows = samples * (1.0 + 2.0 * reach.max(axis=1) / self.spacing_m)
        return (count > 0) & (candidates <= KEY_MAJOR_WEIGHT * box_rows)

    def _position_boxes(self, keys: IntArray) -> tuple[FloatArray, FloatArray]:
        """(n, 2) corners of the position box of the start domain of each key index, grown by the slack (m)."""
        kind = self.keys[keys] >> np.int64(2 * _LATTICE_BITS)
        center = self.kinds.center[kind, :2] + self.lattice[keys] * self.spacing_m
        reach = self.kinds.position_reach[kind]
        grown = reach + SHADOW_RTOL * (reach + np.abs(center)) + SHADOW_ATOL_M
        return center - grown, center + grown

    def _velocity_boxes(self, keys: IntArray) -> tuple[FloatArray, FloatArray]:
        """(n, 2) corners of the velocity box of the start domain of each key index, grown like the position boxes."""
        kind = self.keys[keys] >> np.int64(2 * _LATTICE_BITS)
        center = self.kinds.center[kind, 2:]
        reach = self.kinds.velocity_reach[kind]
        grown = reach + SHADOW_RTOL * (reach + np.abs(center)) + SHADOW_ATOL_M
        return center - grown, center + grown

    def _covered_by_keys(
        self,
        states: FloatArray,
        buckets: _SampleBuckets,
        keys: IntArray,
        box: IntArray,
        start: IntArray,
        stop: IntArray,
        lo: FloatArray,
        hi: FloatArray,
    ) -> NDArray[np.bool_]:
        """(n,) whether each state lies in the start domain of a key ``keys[box]`` (per bucket row ``start..stop``).

        ``lo``, ``hi`` are the position boxes of ``keys``.
        """
        hit = np.zeros(states.shape[0], dtype=bool)
        count = stop - start
        if box.size == 0 or int(count.sum()) == 0:
            return hit
        chunk = np.cumsum(count) // _PAIR_BLOCK  # consecutive rows with about _PAIR_BLOCK candidates in all
        bounds = np.searchsorted(chunk, np.arange(int(chunk[-1]) + 2))
        # per-axis columns: gathers of 1-D arrays (np.take) are much cheaper than fancy indexing of (n, 2) rows
        x, y = states[:, 0].copy(), states[:, 1].copy()
        x_lo, y_lo, x_hi, y_hi = lo[:, 0].copy(), lo[:, 1].copy(), hi[:, 0].copy(), hi[:, 1].copy()
        # the velocity box is necessary too (and most candidates of a moving trim's kind fail it): tested before
        # the 4D level, on the candidates in the position box
        u, v = states[:, 2].copy(), states[:, 3].copy()
        v_lo, v_hi = self._velocity_boxes(keys)
        u_lo, w_lo, u_hi, w_hi = v_lo[:, 0].copy(), v_lo[:, 1].copy(), v_hi[:, 0].copy(), v_hi[:, 1].copy()
        for first, last in itertools.pairwise(bounds):
            if last == first:
                continue
            part = slice(first, last)
            size = count[part]
            key = np.repeat(box[part], size)
            sample = buckets.order[np.repeat(start[part], size) + np.arange(key.size) - np.repeat(np.cumsum(size) - size, size)]
            px, py = np.take(x, sample), np.take(y, sample)
            inbox = (px >= np.take(x_lo, key)) & (py >= np.take(y_lo, key))
            inbox &= (px <= np.take(x_hi, key)) & (py <= np.take(y_hi, key))
            key, sample = key[inbox], sample[inbox]
            pu, pv = np.take(u, sample), np.take(v, sample)
            in_velocity = (pu >= np.take(u_lo, key)) & (pv >= np.take(w_lo, key))
            in_velocity &= (pu <= np.take(u_hi, key)) & (pv <= np.take(w_hi, key))
            key, sample = key[in_velocity], sample[in_velocity]
            hit[sample[self._inside(np.take(states, sample, axis=0), np.take(keys, key))]] = True
        return hit

    def _inside(self, states: FloatArray, key: IntArray) -> NDArray[np.bool_]:
        """(m,) whether each state lies in the start domain of the instance of key index ``key`` (full 4D level)."""
        kind = np.take(self.keys, key) >> np.int64(2 * _LATTICE_BITS)
        grid = np.take(self.lattice, key, axis=0)
        start = np.take(self.kinds.center, kind, axis=0) + np.concatenate(
            [grid * self.spacing_m, np.zeros(grid.shape)], axis=1
        )
        err = states - start
        return np.einsum("mi,mij,mj->m", err, np.take(self.kinds.shape, kind, axis=0), err) <= 1.0

    def _covered_block(self, states: FloatArray, group: IntArray) -> NDArray[np.bool_]:
        """(n,) whether each state lies in a start domain of one of the kinds ``group`` (indexed ones)."""
        kinds, h = self.kinds, self.spacing_m
        shape = kinds.shape[group]
        center = kinds.center[group]
        a, b, c = shape[:, :2, :2], shape[:, :2, 2:], shape[:, 2:, 2:]
        a_inv = np.linalg.inv(a)
        a_inv_b = a_inv @ b
        schur = c - np.swapaxes(b, 1, 2) @ a_inv_b
        e_v = states[:, None, 2:] - center[None, :, 2:]  # (n, group, 2)
        ex, ey = e_v[..., 0], e_v[..., 1]
        rho = 1.0 - (schur[:, 0, 0] * ex * ex + 2.0 * schur[:, 0, 1] * ex * ey + schur[:, 1, 1] * ey * ey)
        sample, slot = np.nonzero(rho >= 0.0)
        hit = np.zeros(states.shape[0], dtype=bool)
        if sample.size == 0:
            return hit
        kind = group[slot]
        # grid points o with (q - o)^T A (q - o) <= rho, q = p - c_p - p*
        q = states[sample, :2] - center[slot, :2] + np.einsum("mij,mj->mi", a_inv_b[slot], e_v[sample, slot])
        half = np.sqrt(rho[sample, slot, None] * np.stack([a_inv[slot, 0, 0], a_inv[slot, 1, 1]], axis=1))
        lo = np.ceil((q - half) / h - LATTICE_EPS).astype(np.int64)
        hi = np.floor((q + half) / h + LATTICE_EPS).astype(np.int64)
        pair, grid = self._box_candidates(kind, lo, hi)
        of_pair = np.take(kind, pair)
        start = np.take(kinds.center, of_pair, axis=0) + np.concatenate([grid * h, np.zeros(grid.shape)], axis=1)
        err = np.take(states, np.take(sample, pair), axis=0) - start
        inside = np.einsum("mi,mij,mj->m", err, np.take(kinds.shape, of_pair, axis=0), err) <= 1.0
        hit[sample[pair[inside]]] = True
        return hit

    def _box_candidates(self, kind: IntArray, lo: IntArray, hi: IntArray) -> tuple[IntArray, IntArray]:
        """(pair, grid index) of the indexed grid points of each pair's kind in its box ``lo..hi``.

        The keys of a kind sort by row, then column, so the points of one box
        row are one range of :attr:`keys`, found by two binary searches.
        """
        limit = 1 << (_LATTICE_BITS - 1)
        lo, hi = np.clip(lo, -limit, limit - 1), np.clip(hi, -limit, limit - 1)
        rows = np.where(hi[:, 0] >= lo[:, 0], np.maximum(hi[:, 1] - lo[:, 1] + 1, 0), 0)
        pairs, points = [np.zeros(0, dtype=np.int64)], [np.zeros(0, dtype=np.int64)]
        if kind.size:
            chunk = np.cumsum(rows) // _PAIR_BLOCK  # consecutive pairs with about _PAIR_BLOCK box rows in all
            bounds = np.searchsorted(chunk, np.arange(int(chunk[-1]) + 2))
            for first, last in itertools.pairwise(bounds):
                if last > first:
                    pair, point = self._row_ranges(kind, lo, hi, rows, np.arange(first, last))
                    pairs.append(pair)
                    points.append(point)
        point = np.concatenate(points)
        return np.concatenate(pairs), np.take(self.lattice, point, axis=0)

    def _row_ranges(
        self, kind: IntArray, lo: IntArray, hi: IntArray, rows: IntArray, part: IntArray
    ) -> tuple[IntArray, IntArray]:
        """(pair, key index) of the indexed points in the boxes of the pairs ``part``, row by row."""
        row_pair = np.repeat(part, rows[part])
        iy = lo[row_pair, 1] + np.arange(row_pair.size) - np.repeat(np.cumsum(rows[part]) - rows[part], rows[part])
        first = lattice_keys(kind[row_pair], np.stack([lo[row_pair, 0], iy], axis=1))
        last = lattice_keys(kind[row_pair], np.stack([hi[row_pair, 0], iy], axis=1))
        start = np.searchsorted(self.keys, first, side="left")
        count = np.searchsorted(self.keys, last, side="right") - start
        pair = np.repeat(row_pair, count)
        point = np.repeat(start, count) + np.arange(pair.size) - np.repeat(np.cumsum(count) - count, count)
        return pair, point


def coverage_fraction(index: StartIndex, states: FloatArray) -> float:
    """Fraction of ``states`` (n, 4) inside at least one start domain of ``index``."""
    states = np.asarray(states, dtype=float).reshape(-1, 4)
    if states.shape[0] == 0:
        raise ValueError("coverage needs at least one sample")
    return float(np.count_nonzero(index.covered(states)) / states.shape[0])
