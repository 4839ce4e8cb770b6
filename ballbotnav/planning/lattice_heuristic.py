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
        node_state = np.concatenate([instance_state, state_state]).astype(np.int64)
        node_state.setflags(write=False)
        return cls(node_state=node_state, reversed_graph=matrix)

    def heuristic(self, goal_node: int) -> LazyHeuristic:
        """The abstract cost-to-go towards ``goal_node``'s abstract state, read per node."""
        cost = dijkstra(self.reversed_graph, directed=True, indices=int(self.node_state[int(goal_node)]))
        return LazyHeuristic(np.asarray(cost, dtype=float), self.node_state)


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
