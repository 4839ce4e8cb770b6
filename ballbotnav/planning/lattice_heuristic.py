"""The A* heuristic on a junction graph: its trim-state abstraction, built from templates instead of edges.

:class:`~ballbotnav.planning.astar.TrimStateAbstraction` contracts
every edge of the graph onto its nodes' start states, with a sort of all E
edges: 14 s for a 1 M-instance library. On a
:class:`~ballbotnav.graph.policy_graph.JunctionGraph` the same kind of
abstraction is built from the template-level successors instead. An abstract
state is a (grid point, start-velocity kind) pair; a template ``t`` with a
successor (class ``c``, offset ``n``) gives, at every grid point ``p`` where
``t`` has an instance, the abstract edge ``(p, v(t)) → (p + n, v(c))``, of
weight the least cost of the templates with the same ``(v(t), n, v(c))``.
Every edge of the graph maps onto such an edge of no larger weight (the edge
exists whether or not a successor instance is there, a relaxation), so the
abstract cost-to-go is admissible and consistent; it still knows the
obstacles (no instance, no edge) and the trims' speeds. It is built with one
pass over the templates (a mask of grid points per distinct
``(v(t), n, v(c))``), and one Dijkstra over the P × V abstract states per goal
gives the heuristic, read lazily per node (:class:`LazyHeuristic`) so that a
query never touches all N nodes.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import scipy.sparse
from numpy.typing import ArrayLike
from scipy.sparse.csgraph import dijkstra

from ballbotnav.graph.policy_graph import JunctionGraph
from ballbotnav.library.instances import Library
from ballbotnav.library.templates import IntArray, row_kinds, start_classes
from ballbotnav.types import FloatArray


@dataclasses.dataclass(frozen=True, eq=False)
class LazyHeuristic:
    """A heuristic over the search-graph nodes read through their abstract states: ``h[i] = cost[state[i]]``."""

    cost: FloatArray
    state: IntArray

    def __getitem__(self, index: int | IntArray) -> float | FloatArray:
        return self.cost[self.state[index]]

    def __len__(self) -> int:
        return int(self.state.size)


@dataclasses.dataclass(frozen=True, eq=False)
class TemplateAbstraction:
    """The trim-state abstraction of a junction graph (see the module docstring).

    Attributes
    ----------
    node_state : ndarray (N,) int64
        Abstract state of every search-graph node (instances, then junction states).
    reversed_graph : scipy.sparse.csr_matrix (A, A)
        Abstract edges reversed (row = to-state), least weight per pair.
    """

    node_state: IntArray
    reversed_graph: scipy.sparse.csr_matrix
    kinds: int = 1
    point_xy: FloatArray = dataclasses.field(default_factory=lambda: np.zeros((0, 2)), repr=False)
    speed: float = np.inf
    spacing_m: float = 1.0

    @classmethod
    def build(cls, library: Library, junction: JunctionGraph, node_cost: FloatArray) -> TemplateAbstraction:
        """The abstraction of ``junction`` (a graph of ``library``) with instance costs ``node_cost`` (K,)."""
        templates = library.templates
        velocity = row_kinds(np.round(templates.start_center[:, 2:], 9))[0]
        kinds = int(velocity.max(initial=0)) + 1
        lattice = library.lattice
        k = len(library)
        state_lattice = lattice[junction.state_member]
        reach = int(np.max(np.abs(junction.successor_offset), initial=0))
        low = lattice.min(axis=0) - reach if k else np.zeros(2, dtype=np.int64)
        width = int(lattice[:, 0].max() - low[0] + reach + 1) if k else 1
        height = int(lattice[:, 1].max() - low[1] + reach + 1) if k else 1
        points = width * height
        point = (lattice[:, 1] - low[1]) * width + (lattice[:, 0] - low[0])
        # one class -> its velocity kind (any template of the class)
        klass_of = _class_velocity(junction, library, velocity)
        template_cost = np.full(len(templates), np.inf)
        template = library.template
        np.minimum.at(template_cost, template, node_cost[:k])
        combo_key = np.stack(
            [velocity[junction.successor_template], junction.successor_offset[:, 0], junction.successor_offset[:, 1],
             klass_of[junction.successor_class]],
            axis=1,
        )
        combos, combo_of = np.unique(combo_key, axis=0, return_inverse=True)
        combo_of = combo_of.reshape(-1)
        mask = np.zeros((combos.shape[0], points), dtype=bool)
        weight = np.full(combos.shape[0], np.inf)
        order = np.argsort(template, kind="stable")
        bounds = np.searchsorted(template[order], np.arange(len(templates) + 1))
        np.minimum.at(weight, combo_of, template_cost[junction.successor_template])
        pairs = np.unique(np.stack([junction.successor_template, combo_of], axis=1), axis=0)
        for t, c in pairs.tolist():
            if bounds[t + 1] > bounds[t]:
                mask[c, point[order[bounds[t] : bounds[t + 1]]]] = True
        rows, cols, data = [], [], []
        for c in range(combos.shape[0]):
            at = np.flatnonzero(mask[c])
            if at.size == 0 or not np.isfinite(weight[c]):
                continue
            v_from, dx, dy, v_to = (int(x) for x in combos[c])
            cols.append(at * kinds + v_from)
            rows.append((at + dy * width + dx) * kinds + v_to)
            data.append(np.full(at.size, weight[c]))
        size = points * kinds
        matrix = _least_weights(rows, cols, data, size) if rows else scipy.sparse.csr_matrix((size, size))
        instance_state = point * kinds + velocity[template]
        state_state = ((state_lattice[:, 1] - low[1]) * width + (state_lattice[:, 0] - low[0])) * kinds + klass_of[
            junction.state_class
        ]
        index = np.int32 if size < 2**31 else np.int64
        node_state = np.concatenate([instance_state, state_state]).astype(index)
        node_state.setflags(write=False)
        grid = np.arange(points)
        point_xy = np.stack([grid % width + low[0], grid // width + low[1]], axis=1) * float(library.grid_spacing_m)
        speed = _largest_speed(matrix, point_xy, kinds)
        point_xy.setflags(write=False)
        return cls(
            node_state=node_state, reversed_graph=matrix, kinds=kinds, point_xy=point_xy, speed=speed,
            spacing_m=float(library.grid_spacing_m),
        )

    def heuristic(
        self, goal_node: int | IntArray, start_xy: ArrayLike | None = None, start_nodes: ArrayLike | None = None
    ) -> LazyHeuristic:
        """The abstract cost-to-go towards ``goal_node``'s abstract state (or the nearest of a goal set's), read per
        node.

        With ``start_xy`` (the start position, m) the Dijkstra runs on the
        abstract states inside an ellipse around the start and the goal only
        (:meth:`bounded_cost`), as A* from there needs; without, on all of
        them. ``start_nodes``: the search's start nodes (default: the states
        of the grid point nearest to ``start_xy``), whose cost-to-go sets the
        ellipse.
        """
        goal_state = np.unique(self.node_state[np.atleast_1d(np.asarray(goal_node, dtype=np.int64))])
        if start_xy is None or not np.isfinite(self.speed) or self.point_xy.shape[0] == 0:
            cost = np.asarray(
                dijkstra(self.reversed_graph, directed=True, indices=goal_state, min_only=True), dtype=float
            )
        else:
            states = None if start_nodes is None else np.unique(self.node_state[np.asarray(start_nodes, dtype=np.int64)])
            cost = self.bounded_cost(goal_state, np.asarray(start_xy, dtype=float).reshape(2), states)
        return LazyHeuristic(cost, self.node_state)

    def bounded_cost(
        self, goal_state: int | IntArray, start_xy: FloatArray, start_states: IntArray | None = None
    ) -> FloatArray:
        """(A,) ``h(x) = min(D(x), L - q(x))``, a consistent heuristic that equals ``D`` where A* needs it.

        ``D`` is the abstract cost-to-go, ``q(x) = |x - start| / v`` with
        ``v`` the largest displacement per unit cost of an abstract edge
        (:attr:`speed`), and ``L`` a bound on the cost of the query. A state
        on a path from ``x`` to the goal of cost at most ``L - q(x)`` lies in
        the ellipse ``|y - goal| + |y - start| <= v L`` (``D(y) >= |y -
        goal| / v`` and ``q(y) <= q(x) + cost(x → y)``), so one Dijkstra on
        the states of that ellipse gives ``D`` wherever ``D(x) + q(x) <= L``;
        everywhere else ``D(x) > L - q(x)``. ``min(D, L - q)`` is consistent
        (``D`` is, and ``|q(y) - q(x)| <= w`` on an edge of weight ``w``) and
        admissible. ``L`` starts at :data:`ELLIPSE_START` times the
        straight-line cost at full speed; once the start's states are reached
        it is kept if it exceeds their least ``D + q`` by :data:`ELLIPSE_MARGIN`
        (so ``h = D`` at the start's best state),
        else set to that (grown by :data:`ELLIPSE_GROWTH` while they are not
        reached within ``L``; past the map's extent a plain Dijkstra). The
        Dijkstra stops at cost ``L`` (``limit``): a state beyond it gets
        ``L - q`` either way, so that changes no value of ``h`` and saves the
        states of the ellipse that cost more (p95 of the heuristic's time on
        100 m halls with 20 % obstacles 148 -> 112 ms). A* expands nodes
        with ``f`` up to the optimal cost, within ``L`` unless the
        abstraction is looser than the margin there: a low ``L`` costs
        expansions, never optimality. The Dijkstra runs on the reversed
        graph with the rows outside the ellipse emptied (:meth:`_rows_within`).

        For a goal set ``D`` is the cost to its nearest member and the
        ellipse is taken about the first member's point, grown by the set's
        radius ``r`` about it (``D(y) >= (|y - goal| - r) / v``).
        """
        kinds, xy, v = self.kinds, self.point_xy, self.speed
        goal_state = np.atleast_1d(np.asarray(goal_state, dtype=np.int64))
        goal_xy = xy[goal_state[0] // kinds]
        radius = float(np.max(np.hypot(*(xy[goal_state // kinds] - goal_xy).T)))
        to_start = np.hypot(*(xy - start_xy).T)
        span = np.maximum(np.hypot(*(xy - goal_xy).T) - radius, 0.0) + to_start
        if start_states is None or start_states.size == 0:
            start_states = int(np.argmin(to_start)) * kinds + np.arange(kinds)
        start_q = to_start[start_states // kinds] / v
        bound = ELLIPSE_START * max(float(np.hypot(*(goal_xy - start_xy))) - radius, self.spacing_m) / v
        largest = float(span.max(initial=0.0)) / v
        while bound < largest:
            cost = np.asarray(
                dijkstra(
                    self._rows_within(span <= v * bound), directed=True, indices=goal_state, limit=bound, min_only=True
                ),
                dtype=float,
            )
            reached = float(np.min(cost[start_states] + start_q))
            if ELLIPSE_MARGIN * reached <= bound:
                cap = bound - np.repeat(to_start, kinds) / v
                return np.minimum(cost, cap, out=cost)
            bound = ELLIPSE_MARGIN * reached if np.isfinite(reached) else ELLIPSE_GROWTH * bound
        return np.asarray(dijkstra(self.reversed_graph, directed=True, indices=goal_state, min_only=True), dtype=float)

    def _rows_within(self, points: np.ndarray) -> scipy.sparse.csr_matrix:
        """The reversed graph with the rows (out-edges of the search) of the states outside ``points`` emptied.

        A search on it enters a state outside but never leaves it; the
        states of one point are consecutive and the points inside an ellipse
        form one run per grid row, so the kept edges are a few slices.
        """
        m, kinds = self.reversed_graph, self.kinds
        inside = np.flatnonzero(points)
        if inside.size == 0:
            return scipy.sparse.csr_matrix(m.shape)
        breaks = np.flatnonzero(np.diff(inside) != 1)
        lo = inside[np.r_[0, breaks + 1]] * kinds
        hi = (inside[np.r_[breaks, inside.size - 1]] + 1) * kinds
        indptr = m.indptr
        slices = [slice(int(indptr[a]), int(indptr[b])) for a, b in zip(lo.tolist(), hi.tolist())]
        counts = np.diff(indptr)
        counts[~np.repeat(points, kinds)] = 0
        new_indptr = np.zeros(indptr.size, dtype=indptr.dtype)
        np.cumsum(counts, out=new_indptr[1:])
        data = np.concatenate([m.data[k] for k in slices])
        indices = np.concatenate([m.indices[k] for k in slices])
        return scipy.sparse.csr_matrix((data, indices, new_indptr), shape=m.shape)


ELLIPSE_START = 1.3
"""First bound of :meth:`TemplateAbstraction.bounded_cost`: this many times the straight-line cost at full speed."""
ELLIPSE_MARGIN = 1.1
"""The bound is kept once the start's abstract cost-to-go is at most the bound over this (else it becomes that)."""
ELLIPSE_GROWTH = 1.5
"""Factor of the bound while the start is not reached."""


def _largest_speed(matrix: scipy.sparse.csr_matrix, point_xy: FloatArray, kinds: int) -> float:
    """Largest displacement (m) per unit weight over the abstract edges (inf if some edge moves at weight 0)."""
    if matrix.nnz == 0:
        return np.inf
    to = np.repeat(np.arange(matrix.shape[0]), np.diff(matrix.indptr)) // kinds
    frm = matrix.indices // kinds
    step = np.hypot(*(point_xy[to] - point_xy[frm]).T)
    moving = step > 0.0
    if not np.any(moving):
        return np.inf
    if np.any(matrix.data[moving] <= 0.0):
        return np.inf
    return float(np.max(step[moving] / matrix.data[moving]))


def _class_velocity(junction: JunctionGraph, library: Library, velocity: IntArray) -> IntArray:
    """Velocity kind of every start class (classes are numbered over all templates)."""
    klass = start_classes(library.templates)
    out = np.zeros(int(klass.max(initial=0)) + 1, dtype=np.int64)
    out[klass] = velocity
    return out


def _least_weights(rows: list, cols: list, data: list, size: int) -> scipy.sparse.csr_matrix:  # noqa: ANN001
    """CSR (size, size) of the (row, col, weight) triples, the least weight per (row, col) pair."""
    r, c, w = np.concatenate(rows), np.concatenate(cols), np.concatenate(data)
    order = np.lexsort((w, c, r))
    r, c, w = r[order], c[order], w[order]
    first = np.ones(r.size, dtype=bool)
    first[1:] = (r[1:] != r[:-1]) | (c[1:] != c[:-1])
    r, c, w = r[first], c[first], w[first]
    indptr = np.zeros(size + 1, dtype=np.int64)
    np.cumsum(np.bincount(r, minlength=size), out=indptr[1:])
    return scipy.sparse.csr_matrix((w, c.astype(np.int32), indptr), shape=(size, size))
