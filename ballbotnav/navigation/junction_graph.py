"""The gracefully-prepares graph factored through junction states: the same paths with a fraction of the edges.

Whether ``i → j`` is an edge of the (gracefully) prepares graph
(:mod:`~ballbotnav.navigation.graph`) depends on ``j`` only through its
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
:func:`~ballbotnav.navigation.graph.build_graph`). The states come after the
instances: node ``K + s`` is state ``s``. Template triples too close to a
threshold for the template-level decision (``certain`` False in
:func:`~ballbotnav.navigation.graph.build_graph`) are kept as direct
instance → instance edges, tested pair by pair as there.

With ``E`` edges of the explicit graph this one has about ``K (a + 1)``,
``a`` the mean number of (class, offset) successors of a template (4.9 on
the default nine-rung ladder): 14 times fewer edges, which is what lets
``graph`` and the single-goal tree scale to buildings.
"""

from __future__ import annotations

import numpy as np

from ballbotnav.navigation.graph import (
    GraphConfig,
    POSITION_SLACK_M,
    _exact_pairs,
    _row_kinds,
    _template_triples,
)
from ballbotnav.navigation.library import Library
from ballbotnav.navigation.policy_graph import JunctionGraph, PolicyGraph
from ballbotnav.navigation.templates import IntArray, PaletteTemplates

_LOOKUP_BLOCK = 1 << 22
"""Most (instance, successor) look-ups expanded at once (bounds memory)."""


def start_classes(templates: PaletteTemplates) -> IntArray:
    """(T,) start class of each template: equal start vector, gains and start-domain shape (bit for bit)."""
    rows = np.concatenate(
        [templates.start_vector, templates.start_gain.reshape(len(templates), -1),
         templates.start_shape.reshape(len(templates), -1)],
        axis=1,
    )
    return _row_kinds(rows)[0]


def build_junction_graph(library: Library, config: GraphConfig | None = None) -> JunctionGraph:
    """The junction-state form of :func:`~ballbotnav.navigation.graph.build_graph` (same paths and costs).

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
    lattice = library.lattice
    klass = start_classes(library.templates)
    if count == 0:
        graph = PolicyGraph(np.zeros(1, np.int64), np.zeros(0, np.int32), cfg.relation, np.zeros(0), np.zeros(0))
        return JunctionGraph(graph, 0, np.zeros(0, np.int64), np.zeros(0, np.int64))
    triples = _template_triples(library.templates, np.unique(template), library.grid_spacing_m, cfg.relation, tol)
    pad = int(np.max(np.abs(triples.offset), initial=0))
    low = lattice.min(axis=0) - pad
    width = int(lattice[:, 0].max() - low[0] + pad + 1)
    height = int(lattice[:, 1].max() - low[1] + pad + 1)
    block = width * height
    base = (lattice[:, 1] - low[1]) * width + (lattice[:, 0] - low[0])
    # junction states: distinct (start class, grid point) of the instances, numbered in key order
    state_key_of = klass[template] * block + base
    state_keys, member_state = np.unique(state_key_of, return_inverse=True)
    member_state = member_state.reshape(-1)
    states = int(state_keys.size)
    if count + states >= 2**31:
        raise ValueError(f"the junction graph would have {count + states} nodes; at most 2^31 - 1 are supported")
    # per from-template successors: distinct (class, offset) of its certain triples, in increasing key order
    certain = triples.certain
    succ_first = triples.first[certain]
    succ_key = klass[triples.second[certain]] * block + triples.offset[certain, 1] * width + triples.offset[certain, 0]
    pairs = np.unique(np.stack([succ_first, succ_key], axis=1), axis=0)
    succ_first, succ_key = pairs[:, 0], pairs[:, 1]
    groups = np.searchsorted(succ_first, np.arange(len(library.templates) + 1))
    canonical = bool(np.all(np.diff(template * block + base) > 0))
    order = np.arange(count) if canonical else np.argsort(template, kind="stable")
    members = np.searchsorted(template[order], np.arange(len(library.templates) + 1))
    degree = np.zeros(count, dtype=np.int64)
    cols_out: list[np.ndarray] = []
    for t in np.flatnonzero((np.diff(members) > 0) & (np.diff(groups) > 0)):
        inst = order[members[t] : members[t + 1]]
        z = succ_key[groups[t] : groups[t + 1]]
        per_block = max(1, _LOOKUP_BLOCK // z.size)
        for first in range(0, inst.size, per_block):
            part = inst[first : first + per_block]
            wanted = base[part, None] + z[None, :]
            where = np.minimum(np.searchsorted(state_keys, wanted), states - 1)
            hit = state_keys[where] == wanted
            degree[part] = np.count_nonzero(hit, axis=1)
            cols_out.append((where[hit] + count).astype(np.int32))
    cols = np.concatenate(cols_out) if cols_out else np.zeros(0, np.int32)
    if not canonical:
        cols = _to_row_order(cols, degree, order)
    indptr_inst = np.zeros(count + 1, dtype=np.int64)
    np.cumsum(degree, out=indptr_inst[1:])
    # direct edges of the uncertain triples, tested pair by pair
    direct = _direct_edges(library, triples, block, width, base, cfg)
    if direct is not None:
        cols, indptr_inst = _merge_direct(cols, indptr_inst, *direct)
    # state rows: the members of each state, increasing
    member_order = np.argsort(member_state, kind="stable").astype(np.int32)
    state_sizes = np.bincount(member_state, minlength=states)
    indptr = np.empty(count + states + 1, dtype=np.int64)
    indptr[: count + 1] = indptr_inst
    np.cumsum(state_sizes, out=indptr[count + 1 :])
    indptr[count + 1 :] += indptr_inst[-1]
    indices = np.concatenate([cols, member_order])
    zeros = np.zeros(states)
    graph = PolicyGraph(
        indptr=indptr,
        indices=indices,
        relation=cfg.relation,
        node_duration_s=np.concatenate([library.duration_s, zeros]),
        node_length_m=np.concatenate([library.length_m, zeros]),
    )
    first_member = np.zeros(states, dtype=np.int64)
    first_member[member_state[::-1]] = np.arange(count)[::-1]
    every = np.unique(np.stack([triples.first, klass[triples.second], triples.offset[:, 0], triples.offset[:, 1]], 1), axis=0)
    return JunctionGraph(
        graph=graph, instances=count, state_class=state_keys // block, state_member=first_member,
        successor_template=every[:, 0], successor_class=every[:, 1], successor_offset=every[:, 2:],
    )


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
