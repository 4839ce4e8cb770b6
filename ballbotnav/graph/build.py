"""Stage ``graph``: the gracefully-prepares graph of a library (docs/method.md §8).

Node ``k`` is library instance ``k``; an edge ``i → j`` means ``Φi ≽g Φj``
(:func:`~ballbotnav.policies.composition.gracefully_prepares`): (i)
``G_i ⊂ S_j``, (ii) the primitives join gracefully (position, velocity,
acceleration and shape state continuous), (iii) ``K_i(t_f) = K_j(0)``. The
``"prepares"`` relation keeps condition (i) only.

**A join, not a double loop.** Everything at a junction except the position
is a property of the two *templates* (policy and orientation,
:mod:`~ballbotnav.library.templates`), and instance positions differ from
template positions by a grid translation. So the graph is built in two
steps:

1. *Template level* (``T × T`` pairs, vectorised): the non-position junction
   components and the gains are compared with the tolerances of
   :class:`~ballbotnav.policies.settings.JunctionTolerance`; the grid
   offset ``n`` that carries the end position of ``ti`` onto the start
   position of ``tj`` is ``round((e_ti - s_tj) / h)``; and ``G ⊂ S`` is
   decided exactly (:func:`~ballbotnav.policies.ellipsoid.containment_batch`,
   on the distinct shape/offset combinations only). For ``prepares``, every
   grid offset whose point lies in the bounding box of ``S_tj`` around the
   end of ``ti`` is a candidate.
2. *Instance level* (a hash join on the junction's grid cell): every instance
   ``i`` of template ``ti`` looks up, for each compatible ``(tj, n)``, the
   instance of ``tj`` at grid index ``lattice_i + n`` in a table keyed by
   (template, grid index) — one gather per candidate, no test per pair.

The junction position and the containment level depend on the instances only
through rounding in their centres (~1e-15 m), so both are decided once per
template triple; triples within :data:`POSITION_SLACK_M` of the position
tolerance or within :data:`CONTAINMENT_BAND` of the containment threshold are
re-tested pair by pair on the instances' own centres, with the same
arithmetic as the pairwise predicates. The result equals the predicates of
:mod:`~ballbotnav.policies.composition` applied to all ``K²`` pairs (the
tests check it).

Edges are stored in CSR form (row = from-node, columns sorted); the weight of
an edge is the cost of executing its *from*-node: its duration (time
criterion) or its XY path length (distance criterion). Self-loops (a trim
followed by itself) are kept.
"""

from __future__ import annotations

import dataclasses
import itertools
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import scipy.sparse

from ballbotnav.graph.policy_graph import JunctionGraph, PolicyGraph
from ballbotnav.graph.settings import GraphConfig, Relation
from ballbotnav.library.instances import Library
from ballbotnav.library.templates import IntArray, PaletteTemplates
from ballbotnav.library.templates import row_kinds as _row_kinds
from ballbotnav.paths import atomic_file
from ballbotnav.policies.ellipsoid import containment_batch
from ballbotnav.policies.settings import JunctionTolerance
from ballbotnav.types import FloatArray

if TYPE_CHECKING:
    import networkx as nx

CONTAINMENT_BAND = 1e-7
"""Template-level containment levels this close to ``1 + tol`` are re-tested per pair."""

POSITION_SLACK_M = 1e-9
"""Slack (m) on the template-level position test; the exact test runs per pair."""

_PAIR_BLOCK = 1 << 17
"""Most instance look-ups expanded at once: bounds memory, and keeps the block's arrays in the CPU caches
(on a 2-core test machine a lab graph took 38 ms in blocks of 2^16-2^18 look-ups, 61 ms in blocks of 2^22)."""

_DENSE_JOIN_INSTANCES = 256
"""Templates with at least this many instances are joined as a dense (instances, triples) block of look-ups."""

_DENSE_TABLE_LIMIT = 1 << 27
"""Largest (template, grid) lookup table held as a dense array (int32: at most 512 MB); beyond it a bitmap with
ranks is used (1/32 of the memory, about three times slower per look-up: a nine-rung 30 m warehouse's 1.6 G
look-ups took 31 s through the bitmap and 12 s through a 400 MB dense table)."""

_WORD_BITS = 64
"""Keys per word of the bitmap lookup table."""

_DENSE_GROUP_FACTOR = 4
"""The (goal domain, start domain) table of :func:`_junction_groups` is used up to this many entries per triple..."""

_DENSE_GROUP_MIN = 1 << 20
"""...or up to this many entries in all (a few MB), whichever is more."""


# ====================================================================== template level
@dataclasses.dataclass(frozen=True, eq=False)
class _Triples:
    """Compatible (from-template, to-template, grid offset) triples, sorted by from-template.

    ``certain`` is False where the template-level decision (position match or
    containment) is too close to its threshold for rounding in the instance
    centres to be ruled out; those pairs are re-tested one by one.
    """

    first: IntArray
    second: IntArray
    offset: IntArray  # (M, 2) grid steps [nx, ny]
    certain: np.ndarray


def _combined_keys(columns: list[IntArray]) -> IntArray:
    """(n,) one int64 per row of the non-negative integer ``columns``, equal iff the rows are equal.

    The columns are packed as mixed-radix digits when that fits in 63 bits,
    else the rows are numbered by :func:`numpy.unique` over the integer matrix.
    """
    sizes = [int(c.max(initial=0)) + 1 for c in columns]
    if float(np.prod(np.asarray(sizes, dtype=float))) < 2.0**62:
        key = np.zeros(columns[0].size, dtype=np.int64)
        for column, size in zip(columns, sizes):
            key = key * np.int64(size) + column
        return key
    return np.unique(np.stack(columns, axis=1), axis=0, return_inverse=True)[1].reshape(-1).astype(np.int64)


def _groups(key: IntArray) -> tuple[IntArray, IntArray]:
    """One member of each distinct value of ``key`` (n,) and the group of every entry (an unstable sort)."""
    order = np.argsort(key)
    ordered = key[order]
    new = np.ones(key.size, dtype=bool)
    new[1:] = ordered[1:] != ordered[:-1]
    group = np.empty(key.size, dtype=np.int64)
    group[order] = np.cumsum(new) - 1
    return order[new], group


def _containment_levels(
    templates: PaletteTemplates, first: IntArray, second: IntArray, offset: IntArray, spacing: float
) -> FloatArray:
    """Max level of ``S_second`` (moved by ``offset · h``) over ``G_first``, per triple, deduplicated.

    The level is a function of the two shapes and the centre difference. The
    triples are grouped first by an integer key (goal shape, start shape, goal
    centre and start centre of the templates, and the grid offset) — a library
    at several scales repeats the same few combinations many times — and the
    groups' float rows are then deduplicated exactly, so
    :func:`~ballbotnav.policies.ellipsoid.containment_batch` sees each distinct
    (shapes, centre difference) once.
    """
    if first.size == 0:
        return np.zeros(0)
    grouped = _junction_groups(templates, first, second, offset)
    if grouped is None:
        bias = (int(offset[:, 0].min()), int(offset[:, 1].min()))
        key = _combined_keys(
            [
                _row_kinds(templates.goal_shape)[0][first],
                _row_kinds(templates.start_shape)[0][second],
                _row_kinds(templates.goal_center)[0][first],
                _row_kinds(templates.start_center)[0][second],
                offset[:, 0] - bias[0],
                offset[:, 1] - bias[1],
            ]
        )
        grouped = _groups(key)
    group_first, group = grouped
    first, second, offset = first[group_first], second[group_first], offset[group_first]
    shift = np.zeros((first.size, 4))
    shift[:, :2] = offset * spacing
    goal_c = templates.goal_center[first]
    start_c = templates.start_center[second] + shift
    rows = np.concatenate(
        [goal_c - start_c, templates.goal_shape[first].reshape(-1, 16), templates.start_shape[second].reshape(-1, 16)],
        axis=1,
    )
    # distinct rows by their bits (+ 0.0 turns -0.0 into 0.0, so equal values have equal bits)
    inverse, unique_first = _row_kinds(rows + 0.0)
    unique = rows[unique_first]
    delta = unique[:, :4]
    levels = containment_batch(
        unique[:, 20:].reshape(-1, 4, 4), np.zeros_like(delta), unique[:, 4:20].reshape(-1, 4, 4), delta
    ).max_level
    return levels[inverse][group]


def _junction_groups(
    templates: PaletteTemplates, first: IntArray, second: IntArray, offset: IntArray
) -> tuple[IntArray, IntArray] | None:
    """The groups of :func:`_containment_levels` from a dense table of (goal domain, start domain) pairs, or None.

    A goal domain is a distinct (goal shape, goal centre) of a template, a
    start domain a distinct (start shape, start centre), bit for bit. When
    every pair of them comes with one grid offset only (always for the
    graceful relation, whose offset is rounded from the two centres), the
    pairs are the groups of (shapes, centres, offset) that
    :func:`_containment_levels` keys on, numbered through a table of
    (goal domains x start domains) entries instead of a sort of the triples.
    Returns one member of each group and each triple's group (as
    :func:`_groups`; any member serves: they have the same rows bit for
    bit); None when the table would be large or a pair has several offsets.
    """
    count = len(templates)
    goal = _row_kinds(np.concatenate([templates.goal_shape.reshape(count, -1), templates.goal_center], axis=1))[0]
    start = _row_kinds(np.concatenate([templates.start_shape.reshape(count, -1), templates.start_center], axis=1))[0]
    starts = int(start.max()) + 1
    size = (int(goal.max()) + 1) * starts
    if size > max(_DENSE_GROUP_FACTOR * first.size, _DENSE_GROUP_MIN):
        return None
    pair = goal[first] * starts + start[second]
    seen = np.zeros(size, dtype=bool)
    seen[pair] = True
    group = (np.cumsum(seen) - 1)[pair]
    member = np.empty(int(np.count_nonzero(seen)), dtype=np.int64)
    member[group] = np.arange(first.size)
    if not np.array_equal(np.take(offset, member[group], axis=0), offset):
        return None
    return member, group


def _compatible_pairs(
    templates: PaletteTemplates, present: IntArray, tol: JunctionTolerance
) -> tuple[IntArray, IntArray]:
    """The (first, second) pairs of ``present`` templates whose non-position junction components and gains agree.

    Decided once per pair of distinct (end, start) junctions — the templates
    of a palette at several scales share a few — and expanded only for the
    compatible ones, into the templates of each end and start junction.
    """
    end = np.concatenate(
        [templates.end_vector[present, 2:], templates.end_gain[present].reshape(present.size, -1)], axis=1
    )
    start = np.concatenate(
        [templates.start_vector[present, 2:], templates.start_gain[present].reshape(present.size, -1)], axis=1
    )
    end_kind, end_first = _row_kinds(end)
    start_kind, start_first = _row_kinds(start)
    end_values, start_values = end[end_first], start[start_first]
    limit = np.concatenate([tol.vector()[2:], np.full(templates.end_gain[0].size, tol.gain)])
    table = np.ones((end_values.shape[0], start_values.shape[0]), dtype=bool)
    for column, bound in enumerate(limit):  # one column at a time: the table stays (ends, starts)
        table &= np.abs(end_values[:, None, column] - start_values[None, :, column]) <= bound
    # the present templates grouped by start junction
    by_start = np.argsort(start_kind, kind="stable")
    size = np.bincount(start_kind, minlength=start_values.shape[0])
    begin = np.cumsum(size) - size
    # every (first template, compatible start junction), then every template of that junction
    first, junction = np.nonzero(table[end_kind])
    count = size[junction]
    member = np.repeat(begin[junction] - (np.cumsum(count) - count), count) + np.arange(int(count.sum()))
    return present[np.repeat(first, count)], present[by_start[member]]


def _graceful_triples(
    templates: PaletteTemplates, present: IntArray, spacing: float, tol: JunctionTolerance
) -> tuple[IntArray, IntArray, IntArray, np.ndarray]:
    first, second = _compatible_pairs(templates, present, tol)
    gap = np.take(templates.goal_center[:, :2], first, axis=0) - np.take(templates.start_center[:, :2], second, axis=0)
    offset = np.round(gap / spacing).astype(np.int64)
    error = np.abs(gap - offset * spacing)
    residual = np.maximum(error[:, 0], error[:, 1])
    near = residual <= tol.position + POSITION_SLACK_M
    certain = residual[near] <= tol.position - POSITION_SLACK_M
    return first[near], second[near], offset[near], certain


def _prepares_triples(
    templates: PaletteTemplates, present: IntArray, spacing: float, tol: JunctionTolerance
) -> tuple[IntArray, IntArray, IntArray, np.ndarray]:
    first, second = (a.ravel() for a in np.meshgrid(present, present, indexing="ij"))
    start_inverse = np.linalg.inv(templates.start_shape[second])
    half = np.sqrt(np.stack([start_inverse[:, 0, 0], start_inverse[:, 1, 1]], axis=1))
    gap = templates.goal_center[first, :2] - templates.start_center[second, :2]
    lo = np.ceil((gap - half) / spacing - 1e-9).astype(np.int64)
    hi = np.floor((gap + half) / spacing + 1e-9).astype(np.int64)
    span = np.maximum(hi - lo + 1, 0)
    count = span[:, 0] * span[:, 1]
    pair = np.repeat(np.arange(first.size), count)
    local = np.arange(pair.size) - np.repeat(np.cumsum(count) - count, count)
    width = np.maximum(span[pair, 0], 1)
    offset = lo[pair] + np.stack([local % width, local // width], axis=1)
    first, second = first[pair], second[pair]
    # necessary for G ⊂ S: the centre of G lies in S (with a margin for rounding)
    shift = np.zeros((first.size, 4))
    shift[:, :2] = offset * spacing
    err = templates.goal_center[first] - templates.start_center[second] - shift
    level = np.einsum("ni,nij,nj->n", err, templates.start_shape[second], err)
    keep = level <= 1.0 + tol.containment + CONTAINMENT_BAND
    return first[keep], second[keep], offset[keep], np.ones(int(np.count_nonzero(keep)), dtype=bool)


def _template_triples(
    templates: PaletteTemplates, present: IntArray, spacing: float, relation: Relation, tol: JunctionTolerance
) -> _Triples:
    build = _graceful_triples if relation == "gracefully_prepares" else _prepares_triples
    first, second, offset, certain = build(templates, present, spacing, tol)
    level = _containment_levels(templates, first, second, offset, spacing)
    threshold = 1.0 + tol.containment
    keep = level <= threshold + CONTAINMENT_BAND
    certain = certain[keep] & (level[keep] <= threshold - CONTAINMENT_BAND)
    first, second, offset = first[keep], second[keep], offset[keep]
    low = (int(offset[:, 0].min(initial=0)), int(offset[:, 1].min(initial=0)))
    # by first, second, then offset y and x: one argsort of packed keys (unique per triple) instead of a lexsort;
    # of distinct keys any sort gives the stable order, so the faster unstable one, checked
    key = _combined_keys([first, second, offset[:, 1] - low[1], offset[:, 0] - low[0]])
    order = np.argsort(key)
    if np.any(np.diff(key[order]) <= 0):  # a repeated key: the stable order decides
        order = np.argsort(key, kind="stable")
    return _Triples(first=first[order], second=second[order], offset=offset[order], certain=certain[order])


# ====================================================================== instance level
class _InstanceTable:
    """Instance id by flat key (padded grid row, padded grid column, template slot).

    The grid box of the instances is padded by ``pad`` steps on every side so
    that ``key(i) + key(offset)`` never leaves the box. Point-major keys put
    the templates of one grid point side by side, so the look-ups of one
    instance (its successors a few grid steps away) touch a few cache lines
    rather than one per successor template. The table
    is a dense array when small enough; else a bitmap of the occupied keys
    with a running count per 64-bit word, so that the id of a key is its rank
    among the sorted keys (one bit per key instead of an id: 1/32 of the dense
    table, and two gathers per look-up instead of a binary search).
    """

    def __init__(self, library: Library, pad: int, present: IntArray | None = None) -> None:
        lattice = library.lattice
        self.low = np.array([lattice[:, 0].min(), lattice[:, 1].min()]) - pad
        self.width = int(lattice[:, 0].max() - self.low[0] + pad + 1)
        self.height = int(lattice[:, 1].max() - self.low[1] + pad + 1)
        self.block = self.width * self.height
        self.templates = len(library.templates)
        # keys hold a slot per template of the library (``present``, increasing; None: every template), not per
        # template of the palette: a smaller table, and an instance's look-ups closer together
        slots = np.arange(self.templates, dtype=np.int64) if present is None else np.asarray(present, np.int64)
        self.slots = int(slots.size)
        self.slot_of = np.full(self.templates, -1, dtype=np.int64)
        self.slot_of[slots] = np.arange(self.slots)
        cells = self.slots * self.block
        self.cell = (lattice[:, 1] - self.low[1]) * self.width + (lattice[:, 0] - self.low[0])
        self.base = self.cell * self.slots  # key of each instance's grid point, slot 0
        keys = self.base + self.slot_of[library.template]
        self.dense = cells <= _DENSE_TABLE_LIMIT
        if self.dense:
            # id + 1, 0 where there is none: zeros come from the kernel's zero pages on demand, where
            # filling with -1 would write every page of a table that is mostly empty (67 MB for the lab's
            # eleven rungs on the d/16 grid, 0.2 % of it used)
            self.table = np.zeros(cells, dtype=np.int64 if len(library) >= 2**31 - 1 else np.int32)
            self.table[keys] = np.arange(1, len(library) + 1)
            return
        order = np.argsort(keys, kind="stable")
        sorted_keys = keys[order]
        if np.any(np.diff(sorted_keys) <= 0):
            raise ValueError("the library holds an instance twice (same template and grid point)")
        self.sorted_ids = order.astype(np.int64 if len(library) >= 2**31 else np.int32)  # the edges' dtype
        self.bits = np.zeros(cells // _WORD_BITS + 1, dtype=np.uint64)
        word = sorted_keys // _WORD_BITS
        first = np.flatnonzero(np.diff(word, prepend=-1))
        bit = np.left_shift(np.uint64(1), (sorted_keys % _WORD_BITS).astype(np.uint64))
        self.bits[word[first]] = np.bitwise_or.reduceat(bit, first)
        self.rank = np.zeros(self.bits.size + 1, dtype=np.int64)
        np.cumsum(np.bitwise_count(self.bits), out=self.rank[1:])

    def offset_keys(self, template: IntArray, offset: IntArray) -> IntArray:
        """Key increments of (to-template, grid offset) pairs (every to-template one of the table's)."""
        return (offset[:, 1] * self.width + offset[:, 0]) * self.slots + self.slot_of[template]

    def find(self, keys: IntArray) -> IntArray:
        """Instance ids at the given keys (any shape); -1 where there is none."""
        if self.dense:
            return self.table[keys] - 1
        word = keys // _WORD_BITS
        bit = (keys % _WORD_BITS).astype(np.uint64)
        bits = self.bits[word]
        present = ((bits >> bit) & np.uint64(1)).astype(bool)
        below = np.bitwise_count(bits & ((np.uint64(1) << bit) - np.uint64(1)))
        rank = np.minimum(self.rank[word] + below, self.sorted_ids.size - 1)
        return np.where(present, self.sorted_ids[rank], self.sorted_ids.dtype.type(-1))


def _exact_pairs(
    library: Library, i: IntArray, j: IntArray, relation: Relation, tol: JunctionTolerance
) -> np.ndarray:
    """Position match (graceful relation) and ``G_i ⊂ S_j`` on the instances' own centres."""
    ok = np.ones(i.size, dtype=bool)
    if relation == "gracefully_prepares":
        ok = np.all(np.abs(library.goal_center[i, :2] - library.start_center[j, :2]) <= tol.position, axis=1)
    if np.any(ok):
        k = np.flatnonzero(ok)
        levels = containment_batch(
            library.start_shapes(j[k]), library.start_center[j[k]], library.goal_shapes(i[k]), library.goal_center[i[k]]
        ).max_level
        ok[k] = levels <= 1.0 + tol.containment
    return ok


def _join(
    table: _InstanceTable, offset_keys: IntArray, triples: _Triples, template: IntArray, order: IntArray
) -> tuple[IntArray, np.ndarray, list[IntArray]]:
    """Every instance (in ``order``) looks up its template's triples: degrees, edge targets and unsure edges.

    The edges come out instance by instance in ``order``, each instance's in
    triple order. A template with many instances is joined as a dense
    (instances, triples) block of look-ups (one add per look-up); the others
    together, one look-up per (instance, triple) pair listed. Both in blocks of
    about :data:`_PAIR_BLOCK` look-ups. Returns each instance's degree, the
    targets (int32) and the positions among them of the edges of uncertain
    triples.
    """
    join = _Join(table, offset_keys, triples, template, order)
    pending = 0  # first position of order not joined yet
    for t in np.flatnonzero(join.dense).tolist():
        join.listed(pending, int(join.members[t]))
        join.block(t)
        pending = int(join.members[t + 1])
    join.listed(pending, template.size)
    join.indices.resize(join.emitted, refcheck=False)  # no view of it exists: realloc shrinks it in place
    return join.degree, join.indices, join.unsure_out


class _Join:
    """One :func:`_join` under way: the look-up groups, the degrees so far and the growing edge buffer."""

    def __init__(
        self, table: _InstanceTable, offset_keys: IntArray, triples: _Triples, template: IntArray, order: IntArray
    ) -> None:
        self.table = table
        self.offset_keys = offset_keys
        self.triples = triples
        self.template = template
        self.order = order
        templates = int(table.templates)
        self.groups = np.searchsorted(triples.first, np.arange(templates + 1))
        self.members = np.searchsorted(template[order], np.arange(templates + 1))
        self.width = np.diff(self.groups)
        self.dense = (np.diff(self.members) >= _DENSE_JOIN_INSTANCES) & (self.width > 0)
        self.all_certain = bool(np.all(triples.certain))
        self.degree = np.zeros(template.size, dtype=np.int64)
        # edge targets written in place into a buffer grown by realloc (no pieces to concatenate: one copy of the
        # edges in memory, not two), starting from a quarter of the look-ups
        lookups = int(self.width[template].sum())
        self.indices = np.empty(max(lookups // 4, 1), dtype=np.int32)
        self.unsure_out: list[np.ndarray] = []
        self.emitted = 0

    def emit(self, found: np.ndarray, hit: np.ndarray, certain: np.ndarray | None) -> None:
        """Append the targets ``found[hit]`` to the buffer (and the positions of those not ``certain``)."""
        cols = found[hit]
        hits = cols.size
        if self.emitted + hits > self.indices.size:
            self.indices.resize(max(self.emitted + hits, self.indices.size + self.indices.size // 2), refcheck=False)
        self.indices[self.emitted : self.emitted + hits] = cols
        if certain is not None:
            self.unsure_out.append(self.emitted + np.flatnonzero(~certain[hit]))
        self.emitted += hits

    def listed(self, first: int, last: int) -> None:
        """The instances at positions first..last - 1 of ``order``, one look-up per (instance, triple)."""
        template, order, groups = self.template, self.order, self.groups
        per_instance = self.width[template[order[first:last]]]
        block_of = np.cumsum(per_instance) // _PAIR_BLOCK
        bounds = np.searchsorted(block_of, np.arange(int(block_of[-1]) + 2)) if per_instance.size else [0]
        for a, b in itertools.pairwise(np.asarray(bounds).tolist()):
            size = per_instance[a:b]
            if b == a or not size.any():
                continue
            part = order[first + a : first + b]
            end = np.cumsum(size)
            z = np.repeat(groups[template[part]] - (end - size), size)
            z += np.arange(int(end[-1]))
            keys = np.take(self.offset_keys, z)
            keys += np.repeat(np.take(self.table.base, part), size)
            found = self.table.find(keys)
            hit = found >= 0
            hits = np.concatenate([[0], np.cumsum(hit)])
            self.degree[part] = hits[end] - hits[end - size]
            self.emit(found, hit, None if self.all_certain else self.triples.certain[z])

    def block(self, t: int) -> None:
        """The instances of the dense template ``t``: (instances, triples) blocks of look-ups."""
        z = np.arange(self.groups[t], self.groups[t + 1])
        certain = None if self.all_certain else np.broadcast_to(self.triples.certain[z], (1, z.size))
        rows = max(1, _PAIR_BLOCK // z.size)
        for first in range(int(self.members[t]), int(self.members[t + 1]), rows):
            part = self.order[first : min(first + rows, int(self.members[t + 1]))]
            found = self.table.find(np.take(self.table.base, part)[:, None] + self.offset_keys[None, z])
            hit = found >= 0
            self.degree[part] = np.count_nonzero(hit, axis=1)
            self.emit(found, hit, None if certain is None else np.broadcast_to(certain, hit.shape))


def build_graph(library: Library, config: GraphConfig | None = None) -> PolicyGraph:
    """Stage function of ``graph``: the (gracefully) prepares graph of a library.

    Parameters
    ----------
    library
        The instantiated library.
    config
        Relation and junction tolerances (defaults if None).

    Returns
    -------
    PolicyGraph
        CSR adjacency, row = from-node, with per-node durations and path lengths.

    Raises
    ------
    ValueError
        If the position tolerance is not small against the grid spacing.
    """
    cfg = config or GraphConfig()
    tol = cfg.tolerance
    count = len(library)
    if count == 0:
        return PolicyGraph(np.zeros(1, np.int64), np.zeros(0, np.int64), cfg.relation, np.zeros(0), np.zeros(0))
    if 2.0 * (tol.position + POSITION_SLACK_M) >= library.grid_spacing_m:
        raise ValueError(
            f"junction position tolerance {tol.position:g} m is too coarse "
            f"for grid spacing {library.grid_spacing_m:g} m"
        )
    template = library.template
    present = np.flatnonzero(np.bincount(template, minlength=len(library.templates)))  # np.unique(template)
    triples = _template_triples(library.templates, present, library.grid_spacing_m, cfg.relation, tol)
    pad = int(np.max(np.abs(triples.offset), initial=0))
    table = _InstanceTable(library, pad, present)
    offset_keys = table.offset_keys(triples.second, triples.offset)
    instance_keys = template * table.block + table.cell
    # canonical order (by template, then grid row and column, as instantiate makes it): edges come
    # out row by row with sorted columns, so the CSR arrays are the join's output as it is
    canonical = bool(np.all(np.diff(instance_keys) > 0))
    order = np.arange(count) if canonical else np.argsort(template, kind="stable")
    degree, indices, unsure_out = _join(table, offset_keys, triples, template, order)
    indptr = np.zeros(count + 1, dtype=np.int64)
    np.cumsum(degree, out=indptr[1:])
    if not canonical:
        indices, unsure_out = _to_row_places(indices, unsure_out, degree, indptr, order)
    if unsure_out:
        indices = _drop_inexact(library, cfg, indices, unsure_out, degree, indptr)
    if not canonical:
        indices = _sorted_columns(indices, indptr, count)
    return PolicyGraph(
        indptr=indptr,
        indices=indices,
        relation=cfg.relation,
        node_duration_s=library.duration_s,
        node_length_m=library.length_m,
    )


def _to_row_places(
    indices: np.ndarray, unsure_out: list[IntArray], degree: IntArray, indptr: IntArray, order: IntArray
) -> tuple[np.ndarray, list[IntArray]]:
    """Move each row block, emitted in ``order``, to its row's place (and the unsure edges' positions with it)."""
    emitted_degree = degree[order]
    owner = np.repeat(order, emitted_degree)
    local = np.arange(indices.size) - np.repeat(np.cumsum(emitted_degree) - emitted_degree, emitted_degree)
    position = indptr[owner] + local
    placed = np.empty_like(indices)
    placed[position] = indices
    return placed, [position[u] for u in unsure_out]


def _drop_inexact(
    library: Library,
    cfg: GraphConfig,
    indices: np.ndarray,
    unsure_out: list[IntArray],
    degree: IntArray,
    indptr: IntArray,
) -> np.ndarray:
    """The edges without those of uncertain triples that fail the pairwise test.

    ``degree`` and ``indptr`` are updated in place.
    """
    unsure = np.sort(np.concatenate(unsure_out))
    rows = np.searchsorted(indptr, unsure, side="right") - 1
    bad = unsure[~_exact_pairs(library, rows, indices[unsure].astype(np.int64), cfg.relation, cfg.tolerance)]
    if bad.size:
        keep = np.ones(indices.size, dtype=bool)
        keep[bad] = False
        degree -= np.bincount(np.searchsorted(indptr, bad, side="right") - 1, minlength=degree.size)
        indices = indices[keep]
        np.cumsum(degree, out=indptr[1:])
    return indices


def _sorted_columns(indices: np.ndarray, indptr: IntArray, count: int) -> np.ndarray:
    """The CSR column indices with every row's columns sorted (int32)."""
    matrix = scipy.sparse.csr_matrix((np.ones(indices.size, dtype=np.int8), indices, indptr), shape=(count, count))
    matrix.sort_indices()
    return matrix.indices.astype(np.int32, copy=False)


# ====================================================================== export
def to_networkx(graph: PolicyGraph, library: Library) -> nx.DiGraph:
    """The graph as a ``networkx.DiGraph`` with node and edge attributes.

    Node ``k`` carries ``policy`` (palette name), ``origin_x``, ``origin_y``
    (m), ``heading`` (rad), ``duration_s`` and ``length_m``; every edge carries
    ``weight`` (the from-node's duration, s) and ``length_m`` (its path length, m).
    """
    import networkx as nx  # noqa: PLC0415 - 0.25 s to import; only the GraphML export needs it

    if graph.nodes != len(library):
        raise ValueError(f"graph has {graph.nodes} nodes but the library has {len(library)} instances")
    out = nx.DiGraph(relation=graph.relation)
    names = library.names
    heading = library.heading
    out.add_nodes_from(
        (
            k,
            {
                "policy": names[k],
                "origin_x": float(library.origin[k, 0]),
                "origin_y": float(library.origin[k, 1]),
                "heading": float(heading[k]),
                "duration_s": float(library.duration_s[k]),
                "length_m": float(library.length_m[k]),
            },
        )
        for k in range(graph.nodes)
    )
    sources = graph.sources().tolist()
    targets = graph.indices.tolist()
    durations = graph.edge_weights("duration").tolist()
    lengths = graph.edge_weights("distance").tolist()
    out.add_edges_from(
        (a, b, {"weight": w, "length_m": d}) for a, b, w, d in zip(sources, targets, durations, lengths)
    )
    return out


MAX_GRAPHML_EDGES = 5_000_000
"""Most edges written as GraphML (about 1 KB each, built as networkx objects first)."""


def write_graphml(graph: PolicyGraph | JunctionGraph, library: Library, path: str | Path) -> Path:
    """Write :func:`to_networkx` of the (explicit) graph as GraphML to ``path``, atomically; return the path.

    A junction graph is expanded to its explicit edges first.

    Raises
    ------
    ValueError
        If the graph has more than :data:`MAX_GRAPHML_EDGES` explicit edges.
    """
    import networkx as nx  # noqa: PLC0415 - see to_networkx

    edges = graph.explicit_edge_count() if isinstance(graph, JunctionGraph) else graph.edges
    if edges > MAX_GRAPHML_EDGES:
        raise ValueError(
            f"GraphML export: the graph has {edges} edges, more than {MAX_GRAPHML_EDGES}; "
            "export the graph of a smaller map or library"
        )
    if isinstance(graph, JunctionGraph):
        graph = graph.explicit()
    target = Path(path)
    with atomic_file(target) as temporary:
        nx.write_graphml(to_networkx(graph, library), temporary)
    return target
