"""The gracefully-prepares graph factored through junction states: the same paths with a fraction of the edges.

Whether ``i → j`` is an edge of the (gracefully) prepares graph
(:mod:`~ballbotnav.graph.build`) depends on ``j`` only through its
*start class* — its start domain (centre relative to its grid point and shape),
its junction vector and its initial gains — and its grid point: two
templates with the same start class have the same predecessors. On a palette
at several scales a policy's successors are the many policies that start at
its end trim state, at every rung large enough for its goal domain, so the
explicit graph has ~90 edges per node on a nine-rung ladder (170 M edges for
2 M instances on a 10 m × 10 m hall), while a template has only ~5 distinct
(start class, grid offset) successors.

So this graph has, besides the K library instances, one **junction state**
per (start class, grid point) that holds an instance, and

* instance ``i`` → state ``(c, lattice_i + n)`` for every (class ``c``,
  offset ``n``) of its template's successors, weight ``w_i`` (its cost);
* state ``(c, p)`` → every instance of class ``c`` at ``p``, weight 0.

A path ``i → (c, p) → j`` here is the edge ``i → j`` there with the same
weight, and every edge there is such a path, so costs-to-go, optimal paths
and the reachable sets agree exactly (tested against
:func:`~ballbotnav.graph.build.build_graph`). The states come after the
instances: node ``K + s`` is state ``s``. Template triples too close to a
threshold for the template-level decision (``certain`` False in
:func:`~ballbotnav.graph.build.build_graph`) are kept as direct
instance → instance edges, tested pair by pair as there.

With ``E`` edges of the explicit graph this one has about ``K (a + 1)``,
``a`` the mean number of (class, offset) successors of a template (4.9 on
the default nine-rung ladder): 14 times fewer edges, which is what lets
``graph`` and the single-goal tree scale to buildings.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ballbotnav.graph.build import (
    POSITION_SLACK_M,
    _exact_pairs,
    _template_triples,
    _Triples,
)
from ballbotnav.graph.policy_graph import JunctionGraph, PolicyGraph
from ballbotnav.graph.settings import GraphConfig
from ballbotnav.library.instances import Library
from ballbotnav.library.templates import (
    IntArray,
    PaletteTemplates,
    row_kinds,
    start_classes,
)

_LOOKUP_BLOCK = 1 << 17
"""Most (instance, successor) look-ups expanded at once (bounds memory; cache-sized blocks are the fastest)."""

_DENSE_KEYS = 1 << 25
"""Largest key range (classes or groups times grid cells) looked up in a dense id table instead of by binary search."""


class _KeyIds:
    """Position of each of some sorted distinct non-negative keys, by key: a dense table or a binary search."""

    def __init__(self, keys: IntArray, size: int) -> None:
        self.keys = keys
        self.table: np.ndarray | None = None
        if size <= _DENSE_KEYS and keys.size < 2**31:
            self.table = np.full(size, -1, dtype=np.int32)
            self.table[keys] = np.arange(keys.size, dtype=np.int32)

    def find(self, wanted: IntArray) -> IntArray:
        """Position of each ``wanted`` key among the keys (any shape, keys in range); -1 where absent."""
        if self.table is not None:
            return np.take(self.table, wanted)
        if self.keys.size == 0:
            return np.full(wanted.shape, -1, dtype=np.int64)
        where = np.minimum(np.searchsorted(self.keys, wanted), self.keys.size - 1)
        return np.where(self.keys[where] == wanted, where, -1)


def _unique_rows(rows: IntArray) -> IntArray:
    """``numpy.unique(rows, axis=0)`` of an integer matrix, from one 1-D unique of packed keys when they fit."""
    if rows.shape[0] == 0:
        return rows
    low = rows.min(axis=0)
    size = rows.max(axis=0) - low + 1
    if float(np.prod(size.astype(float))) >= 2.0**62:
        return np.unique(rows, axis=0)
    key = np.zeros(rows.shape[0], dtype=np.int64)
    for column in range(rows.shape[1]):  # mixed radix: the keys sort as the rows do
        key = key * size[column] + (rows[:, column] - low[column])
    _, first = np.unique(key, return_index=True)
    return rows[first]


def _member_states(keys: IntArray, size: int) -> tuple[IntArray, IntArray]:
    """``numpy.unique(keys, return_inverse=True)`` of non-negative keys below ``size`` (a dense mask when small)."""
    if size > _DENSE_KEYS or keys.size >= 2**31:
        unique, inverse = np.unique(keys, return_inverse=True)
        return unique, inverse.reshape(-1)
    mask = np.zeros(size, dtype=bool)
    mask[keys] = True
    unique = np.flatnonzero(mask)
    rank = np.cumsum(mask, dtype=np.int64)
    return unique, np.take(rank, keys) - 1


def build_junction_graph(library: Library, config: GraphConfig | None = None) -> JunctionGraph:
    """The junction-state form of :func:`~ballbotnav.graph.build.build_graph` (same paths and costs).

    Parameters
    ----------
    library
        The instantiated library.
    config
        Relation and junction tolerances (defaults if None).

    Returns
    -------
    JunctionGraph

    Raises
    ------
    ValueError
        If the position tolerance is not small against the grid spacing.
    """
    cfg = config or GraphConfig()
    tol = cfg.tolerance
    count = len(library)
    if 2.0 * (tol.position + POSITION_SLACK_M) >= library.grid_spacing_m:
        raise ValueError(
            f"junction position tolerance {tol.position:g} m is too coarse for grid spacing {library.grid_spacing_m:g} m"
        )
    template = library.template
    klass = start_classes(library.templates)
    if count == 0:
        graph = PolicyGraph(np.zeros(1, np.int64), np.zeros(0, np.int32), cfg.relation, np.zeros(0), np.zeros(0))
        return JunctionGraph(graph, 0, np.zeros(0, np.int64), np.zeros(0, np.int64))
    present = np.flatnonzero(np.bincount(template, minlength=len(library.templates)))  # np.unique(template)
    triples = _template_triples(library.templates, present, library.grid_spacing_m, cfg.relation, tol)
    block, width, base = _padded_grid(library.lattice, triples)
    # member states V: distinct (start class, grid point) of the instances, numbered in key order
    classes = int(klass.max()) + 1
    state_keys, member_state = _member_states(klass[template] * block + base, classes * block)
    layout = _Layout(block, width, base, count, int(state_keys.size))
    v_ids = _KeyIds(state_keys, classes * block)
    chains = _Chains.build(library.templates, klass, np.unique(klass[present]), state_keys, block)
    states = layout.v_states + chains.states
    if count + states >= 2**31:
        raise ValueError(f"the junction graph would have {count + states} nodes; at most 2^31 - 1 are supported")
    cols, degree = _instance_rows(library, layout, triples, klass, chains, v_ids)
    indptr_inst = np.zeros(count + 1, dtype=np.int64)
    np.cumsum(degree, out=indptr_inst[1:])
    # direct edges of the uncertain triples, tested pair by pair
    direct = _direct_edges(library, triples, block, width, base, cfg)
    if direct is not None:
        cols, indptr_inst = _merge_direct(cols, indptr_inst, *direct)
    indptr, indices = _with_state_rows(layout, cols, indptr_inst, member_state, chains.rows(state_keys, count))
    zeros = np.zeros(states)
    graph = PolicyGraph(
        indptr=indptr,
        indices=indices,
        relation=cfg.relation,
        node_duration_s=np.concatenate([library.duration_s, zeros]),
        node_length_m=np.concatenate([library.length_m, zeros]),
    )
    return _junction_graph(graph, layout, state_keys, member_state, chains, triples, klass)


@dataclasses.dataclass(frozen=True, eq=False)
class _Layout:
    """The node numbering of a junction graph over the library's padded grid.

    Nodes ``0 .. count - 1`` are the instances, ``count .. count + v_states - 1``
    the member states, then the chain states. A grid point's key is
    ``row * width + column`` on the grid padded by the largest successor
    offset; ``block`` is the number of its points.
    """

    block: int
    width: int
    base: IntArray  # (K,) grid key of each instance's lattice point
    count: int  # instances
    v_states: int  # member states


def _padded_grid(lattice: IntArray, triples: _Triples) -> tuple[int, int, IntArray]:
    """(points, width, key of each instance) of the library's grid padded by the largest successor offset."""
    pad = int(np.max(np.abs(triples.offset), initial=0))
    low = np.array([lattice[:, 0].min(), lattice[:, 1].min()]) - pad
    width = int(lattice[:, 0].max() - low[0] + pad + 1)
    height = int(lattice[:, 1].max() - low[1] + pad + 1)
    block = width * height
    base = (lattice[:, 1] - low[1]) * width + (lattice[:, 0] - low[0])
    return block, width, base


def _instance_rows(
    library: Library,
    layout: _Layout,
    triples: _Triples,
    klass: IntArray,
    chains: _Chains,
    v_ids: _KeyIds,
) -> tuple[np.ndarray, IntArray]:
    """The junction-state successors of every instance (in row order) and each instance's degree."""
    template, count = library.template, layout.count
    v_first, v_key, u_first, u_key, u_rank = chains.successors(triples, klass, layout.block, layout.width)
    v_groups = np.searchsorted(v_first, np.arange(len(library.templates) + 1))
    u_groups = np.searchsorted(u_first, np.arange(len(library.templates) + 1))
    canonical = bool(np.all(np.diff(template * layout.block + layout.base) > 0))
    order = np.arange(count) if canonical else np.argsort(template, kind="stable")
    members = np.searchsorted(template[order], np.arange(len(library.templates) + 1))
    degree = np.zeros(count, dtype=np.int64)
    cols_out: list[np.ndarray] = []
    has_successors = (np.diff(v_groups) > 0) | (np.diff(u_groups) > 0)
    for t in np.flatnonzero((np.diff(members) > 0) & has_successors):
        inst = order[members[t] : members[t + 1]]
        zv = v_key[v_groups[t] : v_groups[t + 1]]
        zu = u_key[u_groups[t] : u_groups[t + 1]]
        ru = u_rank[u_groups[t] : u_groups[t + 1]]
        _look_up_successors(layout, inst, zv, zu, ru, chains, v_ids, degree, cols_out)
    cols = np.concatenate(cols_out) if cols_out else np.zeros(0, np.int32)
    if not canonical:
        cols = _to_row_order(cols, degree, order)
    return cols, degree


def _look_up_successors(
    layout: _Layout,
    inst: IntArray,
    zv: IntArray,
    zu: IntArray,
    ru: IntArray,
    chains: _Chains,
    v_ids: _KeyIds,
    degree: IntArray,
    cols_out: list[np.ndarray],
) -> None:
    """Find the successor states of the instances ``inst`` of one template, in blocks of bounded size.

    ``zv`` are the template's member-state key offsets, ``zu`` and ``ru`` its
    chain-state key offsets and ranks. Fills ``degree[inst]`` and appends each
    block's node ids to ``cols_out``.
    """
    count = layout.count
    per_block = max(1, _LOOKUP_BLOCK // (zv.size + zu.size))
    for first in range(0, inst.size, per_block):
        part = inst[first : first + per_block]
        at = np.take(layout.base, part)[:, None]
        member = v_ids.find(at + zv[None, :])
        found = np.concatenate(
            [np.where(member >= 0, member + count, -1), chains.find(at + zu[None, :], ru, count + layout.v_states)],
            axis=1,
        )
        hit = found >= 0
        degree[part] = np.count_nonzero(hit, axis=1)
        cols_out.append(found[hit].astype(np.int32))


def _with_state_rows(
    layout: _Layout,
    cols: np.ndarray,
    indptr_inst: IntArray,
    member_state: IntArray,
    chain_rows: tuple[IntArray, IntArray],
) -> tuple[IntArray, np.ndarray]:
    """(indptr, indices) of the whole graph: the instance rows, the member-state rows, the chain-state rows.

    A member state's row holds its members, increasing.
    """
    count, v_states = layout.count, layout.v_states
    member_order = np.argsort(member_state, kind="stable").astype(np.int32)
    chain_indptr, chain_cols = chain_rows
    indptr = np.empty(count + v_states + (chain_indptr.size - 1) + 1, dtype=np.int64)
    indptr[: count + 1] = indptr_inst
    np.cumsum(np.bincount(member_state, minlength=v_states), out=indptr[count + 1 : count + v_states + 1])
    indptr[count + 1 : count + v_states + 1] += indptr_inst[-1]
    indptr[count + v_states + 1 :] = chain_indptr[1:] + indptr[count + v_states]
    return indptr, np.concatenate([cols, member_order, chain_cols])


def _junction_graph(
    graph: PolicyGraph,
    layout: _Layout,
    state_keys: IntArray,
    member_state: IntArray,
    chains: _Chains,
    triples: _Triples,
    klass: IntArray,
) -> JunctionGraph:
    """The :class:`JunctionGraph` of ``graph``: each state's class and first member, the successor table."""
    count, block = layout.count, layout.block
    first_member = np.zeros(layout.v_states, dtype=np.int64)
    first_member[member_state[::-1]] = np.arange(count)[::-1]
    top = chains.top_member_state(state_keys)  # (S_U,) the member state of each chain's largest rung
    every = _unique_rows(np.stack([triples.first, klass[triples.second], triples.offset[:, 0], triples.offset[:, 1]], 1))
    return JunctionGraph(
        graph=graph, instances=count,
        state_class=np.concatenate([state_keys // block, state_keys[top] // block]),
        state_member=np.concatenate([first_member, first_member[top]]),
        successor_template=every[:, 0], successor_class=every[:, 1], successor_offset=every[:, 2:],
        member_states=layout.v_states,
    )


def _find(keys: IntArray, wanted: IntArray, first_id: int) -> IntArray:
    """Node id ``first_id + position`` of each ``wanted`` key in the sorted ``keys``; -1 where absent."""
    if keys.size == 0:
        return np.full(wanted.shape, -1, dtype=np.int64)
    where = np.minimum(np.searchsorted(keys, wanted), keys.size - 1)
    return np.where(keys[where] == wanted, where + first_id, -1)


@dataclasses.dataclass(frozen=True, eq=False)
class _Chains:
    """The chain states ``U(g, r, p)``: every member state of group ``g`` at ``p`` with rank ``>= r``.

    A *group* is a set of start classes that differ only in their start-domain
    shape (the rungs of one start trim); its present classes are ranked from
    the smallest domain up. When the classes a template prepares in a group
    at some offset are exactly those of rank ``>= r`` (a goal domain fits
    every larger start domain: the ladder's rule), one edge to ``U(g, r, ·)``
    replaces one edge per class; else the template keeps an edge per class.
    ``U(g, r, p)`` leads to the member state ``V(class(g, r), p)`` (if any)
    and to ``U(g, r + 1, p)``, both at cost 0; a point has the chain states
    ``r = 0 .. rmax(g, p)``.
    """

    group: IntArray  # (C,) group of every class (-1: not present)
    rank: IntArray  # (C,) rank of every present class in its group
    class_at: IntArray  # (G, R) class of each (group, rank), -1 beyond the group's size
    group_size: IntArray  # (G,)
    keys: IntArray  # (n,) sorted (group, point) keys that have a member state
    top_rank: IntArray  # (n,) highest rank of a member state at each
    start: IntArray  # (n + 1,) first chain state (local) of each
    block: int  # keys are group * block + point
    ids: _KeyIds  # position of a (group, point) key among keys

    @classmethod
    def build(
        cls, templates: PaletteTemplates, klass: IntArray, present: IntArray, state_keys: IntArray, block: int
    ) -> _Chains:
        classes = int(klass.max(initial=-1)) + 1
        first = np.zeros(classes, dtype=np.int64)
        first[klass[::-1]] = np.arange(klass.size)[::-1]
        rows = np.concatenate([templates.start_vector, templates.start_gain.reshape(len(templates), -1)], axis=1)
        group_of = row_kinds(rows[first])[0]
        size = templates.start_shape[first, 0, 0]  # larger entry = smaller domain
        group = np.full(classes, -1, dtype=np.int64)
        group[present] = group_of[present]
        groups = int(group.max(initial=-1)) + 1
        order = present[np.lexsort((present, -size[present], group[present]))]
        group_size = np.bincount(group[order], minlength=groups)
        rank = np.full(classes, -1, dtype=np.int64)
        rank[order] = np.arange(order.size) - np.repeat(np.cumsum(group_size) - group_size, group_size)
        width = int(group_size.max(initial=0))
        class_at = np.full((groups, max(width, 1)), -1, dtype=np.int64)
        class_at[group[order], rank[order]] = order
        v_class, v_point = np.divmod(state_keys, block)
        gp = group[v_class] * block + v_point
        keys, inverse = _member_states(gp, max(groups, 1) * block)
        top_rank = np.full(keys.size, -1, dtype=np.int64)
        np.maximum.at(top_rank, inverse, rank[v_class])
        start = np.zeros(keys.size + 1, dtype=np.int64)
        np.cumsum(top_rank + 1, out=start[1:])
        return cls(group, rank, class_at, group_size, keys, top_rank, start, block, _KeyIds(keys, max(groups, 1) * block))

    @property
    def states(self) -> int:
        return int(self.start[-1])

    def successors(
        self, triples, klass: IntArray, block: int, width: int  # noqa: ANN001
    ) -> tuple[IntArray, IntArray, IntArray, IntArray, IntArray]:
        """Per from-template: member-state keys and chain (key, rank) targets, each sorted by template then key."""
        certain = triples.certain
        first = triples.first[certain]
        to_class = klass[triples.second[certain]]
        offset_key = triples.offset[certain, 1] * width + triples.offset[certain, 0]
        pairs = _unique_rows(np.stack([first, to_class, offset_key], axis=1))
        first, to_class, offset_key = pairs[:, 0], pairs[:, 1], pairs[:, 2]
        group, rank = self.group[to_class], self.rank[to_class]
        # one (template, group, offset) run: its lowest rank and its size
        run_key = np.stack([first, group, offset_key], axis=1)
        runs, run_of = np.unique(run_key, axis=0, return_inverse=True)
        run_of = run_of.reshape(-1)
        lowest = np.full(runs.shape[0], np.iinfo(np.int64).max, dtype=np.int64)
        np.minimum.at(lowest, run_of, rank)
        sizes = np.bincount(run_of, minlength=runs.shape[0])
        suffix = sizes == self.group_size[runs[:, 1]] - lowest
        via_chain = suffix[run_of]
        v_first = first[~via_chain]
        v_key = to_class[~via_chain] * block + offset_key[~via_chain]
        order = np.lexsort((v_key, v_first))
        u_first = runs[suffix, 0]
        u_key = runs[suffix, 1] * block + runs[suffix, 2]
        u_rank = lowest[suffix]
        u_order = np.lexsort((u_key, u_first))
        return v_first[order], v_key[order], u_first[u_order], u_key[u_order], u_rank[u_order]

    def find(self, wanted: IntArray, rank: IntArray, first_id: int) -> IntArray:
        """Node id of the chain state ``U(g, rank, p)`` for each wanted (group, point) key; -1 where none."""
        if self.keys.size == 0 or wanted.size == 0:
            return np.full(wanted.shape, -1, dtype=np.int64)
        found = self.ids.find(wanted)
        where = np.maximum(found, 0)
        ok = (found >= 0) & (rank[None, :] <= np.take(self.top_rank, where))
        return np.where(ok, np.take(self.start, where) + rank[None, :] + first_id, -1)

    def _layout(self) -> tuple[IntArray, IntArray, IntArray]:
        """(S_U,) (group, point) index, rank, and point of every chain state."""
        n = self.keys.size
        owner = np.repeat(np.arange(n), self.top_rank + 1)
        rank = np.arange(self.states) - self.start[owner]
        return owner, rank, self.keys[owner]

    def rows(self, state_keys: IntArray, count: int) -> tuple[IntArray, np.ndarray]:
        """CSR rows of the chain states: ``V(class(g, r), p)`` if present, then ``U(g, r + 1, p)`` if any."""
        owner, rank, key = self._layout()
        group, point = np.divmod(key, self.block)
        member_key = self.class_at[group, rank] * self.block + point
        v_id = _find(state_keys, member_key, count)
        up = np.where(rank < self.top_rank[owner], np.arange(self.states) + count + state_keys.size + 1, -1)
        found = np.stack([v_id, up], axis=1)
        hit = found >= 0
        indptr = np.zeros(self.states + 1, dtype=np.int64)
        np.cumsum(np.count_nonzero(hit, axis=1), out=indptr[1:])
        return indptr, found[hit].astype(np.int32)

    def top_member_state(self, state_keys: IntArray) -> IntArray:
        """(S_U,) the member state (0..S_V-1) at the top rank of each chain state's (group, point)."""
        owner, _, key = self._layout()
        group, point = np.divmod(key, self.block)
        top_class = self.class_at[group, self.top_rank[owner]]
        return np.searchsorted(state_keys, top_class * self.block + point)

def _to_row_order(cols: np.ndarray, degree: IntArray, order: IntArray) -> np.ndarray:
    """Move the per-row blocks, emitted in ``order``, to row order."""
    emitted_degree = degree[order]
    indptr = np.zeros(degree.size + 1, dtype=np.int64)
    np.cumsum(degree, out=indptr[1:])
    owner = np.repeat(order, emitted_degree)
    local = np.arange(cols.size) - np.repeat(np.cumsum(emitted_degree) - emitted_degree, emitted_degree)
    placed = np.empty_like(cols)
    placed[indptr[owner] + local] = cols
    return placed


def _direct_edges(
    library: Library, triples, block: int, width: int, base: IntArray, cfg: GraphConfig  # noqa: ANN001
) -> tuple[IntArray, IntArray] | None:
    """(rows, cols) of the instance pairs of uncertain triples that pass the pairwise test; None if there are none."""
    unsure = np.flatnonzero(~triples.certain)
    if unsure.size == 0:
        return None
    template = library.template
    key = template * block + base
    sorter = np.argsort(key, kind="stable")
    sorted_key = key[sorter]
    rows_out, cols_out = [], []
    for z in unsure.tolist():
        source = np.flatnonzero(template == triples.first[z])
        wanted = triples.second[z] * block + base[source] + triples.offset[z, 1] * width + triples.offset[z, 0]
        where = np.minimum(np.searchsorted(sorted_key, wanted), sorted_key.size - 1)
        hit = sorted_key[where] == wanted
        i, j = source[hit], sorter[where[hit]]
        ok = _exact_pairs(library, i, j, cfg.relation, cfg.tolerance)
        rows_out.append(i[ok])
        cols_out.append(j[ok])
    return np.concatenate(rows_out), np.concatenate(cols_out)


def _merge_direct(
    cols: np.ndarray, indptr: IntArray, rows: IntArray, direct: IntArray
) -> tuple[np.ndarray, IntArray]:
    """Insert direct instance edges (row, col) into the instance rows; each row stays sorted."""
    count = indptr.size - 1
    row_of = np.repeat(np.arange(count), np.diff(indptr))
    all_rows = np.concatenate([row_of, rows])
    all_cols = np.concatenate([cols.astype(np.int64), direct])
    order = np.lexsort((all_cols, all_rows))
    out_indptr = np.zeros(count + 1, dtype=np.int64)
    np.cumsum(np.bincount(all_rows, minlength=count), out=out_indptr[1:])
    return all_cols[order].astype(np.int32), out_indptr
