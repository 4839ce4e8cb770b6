"""Which trim instances' goal domains contain a goal state, without scanning every trim.

:meth:`~ballbotnav.planning.planner.Planner.goal_set` tests the goal state
against the goal domain of every trim instance: ``O(K)`` per goal, 1–2 s on a
building-sized library. :class:`GoalLookup` sorts the trims once by the grid
cell of their goal-domain centre; a goal domain reaches at most
:attr:`GoalLookup.reach_m` from its centre in x and y (the largest position
half-width of any trim's goal ellipsoid), so only the trims in the cells within
that distance of the goal can hold it. Those few are then tested with the
same arithmetic as the full scan, so the result is the same set (tested).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ballbotnav.library.instances import Library
from ballbotnav.library.templates import IntArray
from ballbotnav.types import FloatArray, PositionState

_REACH_SLACK = 1e-9
"""Added to the goal domains' reach (m), for rounding in their centres."""


@dataclasses.dataclass(frozen=True, eq=False)
class GoalLookup:
    """The trim instances bucketed by the cell (of side ``cell_m``) of their goal-domain centre.

    Attributes
    ----------
    trims : ndarray (n,) int64
        Trim instance ids, sorted by cell key (and by id within a cell).
    keys : ndarray (n,) int64
        Cell key of each, increasing.
    cell_m : float
        Cell side (m): the library's grid spacing.
    reach_m : float
        Largest x or y distance of a goal-domain point from its centre (m).
    low : tuple[int, int]
        Smallest cell index; ``width`` cells per key row.
    width : int
    """

    trims: IntArray
    keys: IntArray
    cell_m: float
    reach_m: float
    low: tuple[int, int]
    width: int

    @classmethod
    def build(cls, library: Library, trims: IntArray) -> GoalLookup:
        """The index of the trim instances ``trims`` (increasing ids) of ``library``."""
        h = library.grid_spacing_m
        centers = goal_centers(library, trims)[:, :2]
        cell = np.floor(centers / h).astype(np.int64)
        low = cell.min(axis=0) if trims.size else np.zeros(2, dtype=np.int64)
        width = int(cell[:, 0].max() - low[0] + 1) if trims.size else 1
        keys = (cell[:, 1] - low[1]) * width + (cell[:, 0] - low[0])
        order = np.argsort(keys, kind="stable")
        template = np.unique(library.template[trims])
        inverse = np.linalg.inv(library.templates.goal_shape[template])
        half = np.sqrt(np.maximum(inverse[:, 0, 0], inverse[:, 1, 1]))
        reach = float(half.max(initial=0.0)) + _REACH_SLACK
        return cls(
            trims=np.asarray(trims, dtype=np.int64)[order], keys=keys[order], cell_m=h, reach_m=reach,
            low=(int(low[0]), int(low[1])), width=width,
        )

    def candidates(self, state: PositionState, reach_m: float | None = None) -> IntArray:
        """Trim ids (increasing) whose goal-domain centre lies within ``reach_m`` (default :attr:`reach_m`) of
        ``state``'s position, in x and y (and a few beyond: those in the same cells)."""
        x, y = float(state[0]), float(state[1])
        reach = self.reach_m if reach_m is None else float(reach_m) + _REACH_SLACK
        first = math.floor((x - reach) / self.cell_m) - self.low[0]
        last = math.floor((x + reach) / self.cell_m) - self.low[0]
        rows = range(
            math.floor((y - reach) / self.cell_m) - self.low[1],
            math.floor((y + reach) / self.cell_m) - self.low[1] + 1,
        )
        first, last = max(first, 0), min(last, self.width - 1)
        if first > last:
            return np.zeros(0, dtype=np.int64)
        lo = np.array([r * self.width + first for r in rows if r >= 0], dtype=np.int64)
        if lo.size == 0:
            return np.zeros(0, dtype=np.int64)
        start = np.searchsorted(self.keys, lo, side="left")
        stop = np.searchsorted(self.keys, lo + (last - first), side="right")
        parts = [self.trims[a:b] for a, b in zip(start.tolist(), stop.tolist()) if b > a]
        return np.sort(np.concatenate(parts)) if parts else np.zeros(0, dtype=np.int64)

    def containing(self, library: Library, state: PositionState) -> tuple[IntArray, FloatArray]:
        """Trim ids (increasing) whose goal domain holds ``state``, and the state's 4D distance from each centre."""
        near = self.candidates(state)
        error = state - goal_centers(library, near)
        levels = np.einsum("ni,nij,nj->n", error, library.goal_shapes(near), error)
        inside = levels <= 1.0
        return near[inside], np.linalg.norm(error[inside], axis=1)


def goal_centers(library: Library, nodes: IntArray) -> FloatArray:
    """(n, 4) goal-domain centres of ``nodes``, as :attr:`Library.goal_center` has them, without all K of them."""
    offset = np.zeros((nodes.size, 4))
    offset[:, :2] = library.origin[nodes]
    return library.templates.goal_center[library.template[nodes]] + offset
