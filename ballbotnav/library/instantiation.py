"""The ``instantiate`` algorithm: which (grid point, template) pairs of a palette are clear on a map.

:func:`instantiate` builds a :class:`~ballbotnav.library.instances.Library`;
the module docstring of :mod:`~ballbotnav.library.instances` describes the
collision domain, the vectorised template test and the coverage refinement,
and :class:`_Rungs` how a palette at several scales is tested.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import time
import weakref
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from ballbotnav.errors import ConfigError, MapError
from ballbotnav.library.coverage import (
    StartIndex,
    StartKinds,
    sample_region,
    scaled_families,
)
from ballbotnav.library.instances import MAX_GRID_POINTS, TASK, IterationReport, Library
from ballbotnav.library.scales import ScaledPalette
from ballbotnav.library.settings import InstantiateConfig
from ballbotnav.library.templates import (
    GRID_MULTIPLE_ATOL,
    TURNS,
    IntArray,
    PaletteTemplates,
    palette_grid_spacing,
)
from ballbotnav.library.tiling import RungJob, TileRunner, tile_runner
from ballbotnav.maps.occupancy import OccupancyMap
from ballbotnav.model.params import BallbotParams
from ballbotnav.policies.policy import PolicySet
from ballbotnav.types import FloatArray, ProgressCallback, no_progress

if TYPE_CHECKING:
    from ballbotnav.library.footprint import (
        CollisionDomain,
        Footprints,
        ScaledFootprints,
    )

_SNAP_CELLS = 1e-9
"""Grid points this close (in cells) to a cell corner are taken to sit on it."""

_SCALE_RTOL = 1e-9
"""A rung this close (relative) to a refinement grid's spacing counts as no larger than it."""

MARGIN_AFTER_DIVISOR = 4
"""Margin grids follow the regular grids only once these reach d / this (the default three grids)."""


@dataclasses.dataclass(frozen=True, eq=False)
class _Grid:
    """The inflated map prepared for template tests: padded free-run tables (per quarter turn) and anchors."""

    occupancy: OccupancyMap
    blocked: np.ndarray
    free_run: np.ndarray
    pad: int
    offset: tuple[int, int] = (0, 0)
    """``[row, col]`` of this grid's cell (0, 0) in the padded map grid: non-zero for a :meth:`window`."""
    _turned: dict[int, np.ndarray] = dataclasses.field(default_factory=dict)

    @classmethod
    def build(cls, occupancy: OccupancyMap, pad: int) -> _Grid:
        from ballbotnav.library.footprint import free_run_lengths

        blocked = np.pad(occupancy.occupied, pad, mode="constant", constant_values=True)
        return cls(occupancy=occupancy, blocked=blocked, free_run=free_run_lengths(blocked), pad=pad)

    def window(self, bounds: tuple[int, int, int, int]) -> _Grid:
        """The part ``[row0:row1, col0:col1]`` (``bounds``) of the padded grid, testing as the whole grid does there.

        A free run is measured rightwards up to an obstacle or the window's
        edge, and every run a test reads lies inside the window (the tiles
        keep the padding around their anchors), so a run that ends at the
        edge is long enough exactly when the whole grid's run is.
        """
        from ballbotnav.library.footprint import free_run_lengths

        row0, row1, col0, col1 = bounds
        blocked = np.ascontiguousarray(self.blocked[row0:row1, col0:col1])
        return _Grid(
            occupancy=self.occupancy, blocked=blocked, free_run=free_run_lengths(blocked), pad=self.pad,
            offset=(self.offset[0] + row0, self.offset[1] + col0),
        )

    def turned_free_run(self, turns: int) -> np.ndarray:
        """The free-run table of ``numpy.rot90`` of the padded grid, ``turns`` times (made once per turn)."""
        from ballbotnav.library.footprint import free_run_lengths

        if turns % TURNS == 0:
            return self.free_run
        if turns not in self._turned:
            self._turned[turns] = free_run_lengths(np.ascontiguousarray(np.rot90(self.blocked, turns)))
        return self._turned[turns]

    @functools.cached_property
    def _distance_cells(self) -> np.ndarray:
        from scipy import ndimage  # noqa: PLC0415 - 0.3 s to import; only refine_within_m needs it

        return ndimage.distance_transform_edt(~self.occupancy.occupied).astype(np.float32)

    def obstacle_distance_m(self, xy: FloatArray) -> FloatArray:
        """(n,) distance (m) from the centre of each point's cell to the nearest obstacle cell centre of the map."""
        occupancy = self.occupancy
        rows, cols = occupancy.shape
        cell = np.floor((xy - np.asarray(occupancy.origin_xy)) / occupancy.resolution_m + _SNAP_CELLS).astype(np.int64)
        col = np.clip(cell[:, 0], 0, cols - 1)
        row = np.clip(cell[:, 1], 0, rows - 1)
        return self._distance_cells[row, col] * occupancy.resolution_m

    def points(self, spacing: float, level: int) -> IntArray:
        """(G, 2) grid indices of this spacing whose point lies in a free map cell.

        ``level`` > 0 keeps only the points that are not on the grid of
        spacing ``2 h`` (the new points of a refinement).
        """
        x0, x1, y0, y1 = self.occupancy.extent
        first_x, last_x = math.ceil(x0 / spacing - 1e-9), math.floor(x1 / spacing + 1e-9)
        first_y, last_y = math.ceil(y0 / spacing - 1e-9), math.floor(y1 / spacing + 1e-9)
        count = max(last_x - first_x + 1, 0) * max(last_y - first_y + 1, 0)
        if count > MAX_GRID_POINTS:
            raise ConfigError(
                f"instantiate: a grid of spacing {spacing:g} m over the map has {count} points, more than "
                f"{MAX_GRID_POINTS}; use a coarser instantiate.grid_spacing_m or fewer max_iterations"
            )
        ix = np.arange(first_x, last_x + 1, dtype=np.int64)
        iy = np.arange(first_y, last_y + 1, dtype=np.int64)
        gx, gy = np.meshgrid(ix, iy, indexing="xy")
        index = np.stack([gx.ravel(), gy.ravel()], axis=1)
        if level > 0:
            index = index[(index[:, 0] % 2 == 1) | (index[:, 1] % 2 == 1)]
        free = self.occupancy.is_free(index * spacing)
        return index[free]

    def anchors(self, index: IntArray, spacing: float) -> tuple[IntArray, FloatArray]:
        """Anchor cells (G, 2) ``[row, col]`` in the padded grid and phases (G, 2) ``[φx, φy]``."""
        from ballbotnav.library.footprint import PHASE_DECIMALS

        res = self.occupancy.resolution_m
        u = (index * spacing - np.asarray(self.occupancy.origin_xy)) / res
        snapped = np.round(u)
        u = np.where(np.abs(u - snapped) <= _SNAP_CELLS, snapped, u)
        cell = np.floor(u)
        phase = np.round(u - cell, PHASE_DECIMALS)
        wrap = phase >= 1.0
        cell[wrap] += 1.0
        phase[wrap] = 0.0
        anchors = cell[:, ::-1].astype(np.int64) + self.pad - np.asarray(self.offset, dtype=np.int64)
        return anchors, phase


@dataclasses.dataclass(frozen=True)
class _PointBox:
    """The bounding box of a set of grid indices, for linear-time unique and membership tests.

    Flat keys order the points as :func:`numpy.unique` with ``axis=0`` does
    (by ``ix``, then ``iy``), so :meth:`unique` returns what it would.
    """

    low: tuple[int, int]
    span: tuple[int, int]

    @classmethod
    def around(cls, points: IntArray) -> _PointBox:
        if points.shape[0] == 0:
            return cls((0, 0), (1, 1))
        low = np.array([points[:, 0].min(), points[:, 1].min()])
        span = np.array([points[:, 0].max(), points[:, 1].max()]) - low + 1
        return cls((int(low[0]), int(low[1])), (int(span[0]), int(span[1])))

    @property
    def size(self) -> int:
        return self.span[0] * self.span[1]

    def keys(self, points: IntArray) -> IntArray:
        return (points[:, 0] - self.low[0]) * self.span[1] + (points[:, 1] - self.low[1])

    def unique(self, points: IntArray) -> IntArray:
        """The distinct rows of ``points`` (n, 2) inside the box, sorted by ``ix`` then ``iy``."""
        mask = np.zeros(self.size, dtype=bool)
        mask[self.keys(points)] = True
        flat = np.flatnonzero(mask)
        ix, iy = np.divmod(flat, self.span[1])
        return np.stack([ix + self.low[0], iy + self.low[1]], axis=1).astype(np.int64)

    def member(self, kind: IntArray, points: IntArray, of_kind: IntArray, of_points: IntArray) -> np.ndarray:
        """(n,) whether each (kind, point) pair is one of the (of_kind, of_points) pairs (``np.isin`` of the pairs)."""
        kinds = int(max(kind.max(initial=-1), of_kind.max(initial=-1))) + 1
        table = np.zeros(kinds * self.size, dtype=bool)
        table[of_kind * self.size + self.keys(of_points)] = True
        return table[kind * self.size + self.keys(points)]


def _test_points(
    grid: _Grid, footprints: Footprints, index: IntArray, spacing: float, template_ids: IntArray | None = None
) -> tuple[IntArray, IntArray]:
    """All (grid index, template) pairs that are clear, for the given grid points (and templates; None: all).

    Only unturned templates are rasterised: a template turned ``k`` times is
    tested as its policy's unturned one on the grid turned ``k`` times
    (:func:`~ballbotnav.library.footprint.quarter_turn_anchors`), which
    is the same cell set, so the same decision, at a quarter of the
    rasterisation.
    """
    from ballbotnav.library.footprint import (
        PHASE_DECIMALS,
        clear_templates,
        quarter_turn_anchors,
    )

    scale = 10**PHASE_DECIMALS  # phases are rounded to PHASE_DECIMALS: times this, they are integers
    ids = footprints.subset(template_ids)
    anchors, phase = grid.anchors(index, spacing)
    shape = grid.blocked.shape
    found_points, found_templates = [], []
    for turns in range(TURNS):
        turned = ids[ids % TURNS == turns]
        if turns:
            anchors, phase, shape = quarter_turn_anchors(anchors, phase, shape)
        if turned.size == 0:
            continue
        # the distinct phases (rounded to PHASE_DECIMALS, so one integer key each), in the order of np.unique(axis=0)
        code = np.round(phase * scale).astype(np.int64)
        code = code[:, 0] * (scale + 1) + code[:, 1]
        # the points of each distinct phase, increasing within it: one stable sort instead of a scan per phase
        by_code = np.argsort(code, kind="stable")
        ordered = code[by_code]
        first = np.flatnonzero(np.diff(ordered, prepend=ordered[:1] - 1))  # np.unique(code, return_index=True)
        bounds = np.append(first, code.size).tolist()
        phases = [(float(x), float(y)) for x, y in phase[by_code[first]].tolist()]
        free_run = grid.turned_free_run(turns)
        for g, runs in enumerate(footprints.unturned_runs(grid.occupancy.resolution_m, phases, turned // TURNS)):
            members = by_code[bounds[g] : bounds[g + 1]]
            clear = clear_templates(free_run, anchors[members], runs)
            point, slot = np.nonzero(clear)
            found_points.append(np.take(index, members[point], axis=0))
            found_templates.append(turned[slot])
    if not found_points:
        return np.zeros((0, 2), dtype=np.int64), np.zeros(0, dtype=np.int64)
    return np.concatenate(found_points), np.concatenate(found_templates)


class RungPart(NamedTuple):
    """The clear pairs of one rung at a set of points (:meth:`_Rungs.rung_parts`)."""

    lattice: IntArray
    """(n, 2) grid indices."""
    template: IntArray
    """(n,) template ids within the rung's block."""
    candidates: int
    """Distinct points tested at this rung."""

    def compact(self) -> RungPart:
        """The same pairs in int32 when they fit it (grid indices of a map far from its origin may not), to send."""
        limit = np.iinfo(np.int32).max
        if self.lattice.size and int(np.abs(self.lattice).max()) > limit:
            return self
        return self._replace(lattice=self.lattice.astype(np.int32), template=self.template.astype(np.int32))

    @staticmethod
    def joined(parts: list[list[RungPart]], rung: int) -> RungPart:
        """The parts of ``rung`` of disjoint sets of points, as one in int64 (a set that stopped earlier adds none)."""
        pieces = [p[rung] for p in parts if rung < len(p)]
        if len(pieces) == 1:
            (piece,) = pieces
            return piece._replace(
                lattice=piece.lattice.astype(np.int64, copy=False), template=piece.template.astype(np.int64, copy=False)
            )
        if not pieces:
            return RungPart(np.zeros((0, 2), dtype=np.int64), np.zeros(0, dtype=np.int64), 0)
        return RungPart(
            np.concatenate([q.lattice for q in pieces], dtype=np.int64).reshape(-1, 2),
            np.concatenate([q.template for q in pieces], dtype=np.int64),
            sum(q.candidates for q in pieces),
        )


@dataclasses.dataclass(eq=False)
class _Rungs:
    """The template tests of a palette at one or several scales, smallest scale first.

    At several scales (a :class:`~ballbotnav.library.scales.ScaledPalette`)
    every trim domain has the same shape up to its scale, so a policy's swept
    ``D'(t)`` at one rung lies inside its sweep at the next larger rung: an
    instance can only be clear where the same template one rung smaller is.
    The rungs are therefore tested from the smallest up, each only at the
    (grid point, template) pairs that were clear one rung below, and each
    larger rung rasterises only those templates. A pair is kept at a rung only
    if it is clear there *and* at every smaller rung (which the nesting makes
    the same set; the intersection keeps it so if rasterising rounds
    differently at two scales).

    Rungs *below* the verified scale (a ladder that descends: domains that
    fit nearer to obstacles) are tiled only at the (grid point, template)
    pairs where the verified scale itself is not: elsewhere the verified
    domain holds every state the smaller ones would (they nest), and a chain
    arriving with a small goal domain is taken over by the larger start
    domain there. That keeps them to the margins of the free space (lab:
    1.5 k of 21 k instances for one rung below), where they raise reach.

    On a refinement grid (spacing ``h`` below the first grid's) the rungs no
    larger than ``h`` (and always the smallest) are tiled; the larger ones,
    smallest first, only while the library stays within
    ``instantiate.refined_instance_budget`` instances. Refinement is there to
    place small domains where the first grid's do not fit, but large domains
    on the refined sub-lattices raise reach a lot on small maps (lab 28 % ->
    36 % of free rest states, office 54 % -> 73 %); on a 30 m × 30 m
    warehouse every rung on every grid made 23.6 M instances (8.9 GB) against
    3.8 M at one scale, and the budget keeps it at 6.3 M (2.6 GB).
    """

    templates: PaletteTemplates
    smallest: Footprints
    larger: list[Footprints]
    template_offset: list[int]
    largest_factor: float
    domain: CollisionDomain
    larger_scales_m: tuple[float, ...] = ()
    start_family: IntArray | None = None
    start_scale: FloatArray | None = None
    verified_rung: int = 0
    """Position (smallest first) of the verified scale among the rungs; the ones before it are below it."""

    @classmethod
    def single(cls, footprints: Footprints) -> _Rungs:
        return cls(footprints.templates, footprints, [], [0], 1.0, footprints.domain)

    @classmethod
    def of(cls, footprints: ScaledFootprints) -> _Rungs:
        """The rungs of ``footprints.scales``, reusing (and filling) the memoised rasterisations of ``footprints``."""
        scales = footprints.scales
        block = len(scales.base)
        order = list(reversed(range(scales.rungs)))  # smallest rung first; rung r is policies r P .. (r + 1) P - 1
        family, scale = scaled_families(footprints.base_templates, np.asarray(footprints.factors))
        verified = scales.base.domain_scale_m
        below = sum(1 for r in order if scales.scales_m[r] < verified * (1.0 - _SCALE_RTOL))
        return cls(
            templates=footprints.templates,
            smallest=footprints.rungs[order[0]],
            larger=[footprints.rungs[r] for r in order[1:]],
            template_offset=[r * block * TURNS for r in order],
            largest_factor=scales.scales_m[0] / scales.scales_m[-1],
            domain=footprints.domain,
            larger_scales_m=tuple(scales.scales_m[r] for r in order[1:]),
            start_family=family,
            start_scale=scale,
            verified_rung=below,
        )

    def start_kinds(self) -> StartKinds:
        """The start kinds of :attr:`templates`, with the rungs of one base start domain as one family."""
        return StartKinds.from_templates(self.templates, self.start_family, self.start_scale)

    def reach_cells(self, resolution_m: float) -> int:
        """Bound (cells) on the offsets of any swept cell of any rung (the smallest's, scaled up, plus slack)."""
        return int(math.ceil(self.largest_factor * self.smallest.reach_cells(resolution_m))) + 2

    def test(
        self,
        grid: _Grid,
        points: IntArray,
        spacing: float,
        free_scale_m: float = math.inf,
        budget: float = math.inf,
        template_ids: IntArray | None = None,
        tiles: TileRunner | None = None,
    ) -> tuple[IntArray, IntArray, int]:
        """Clear (grid index, template id) pairs at ``points``, and the pairs tested.

        Every rung up to ``free_scale_m`` (the smallest always) is tiled; a
        larger rung only if the pairs found so far plus its own stay within
        ``budget`` (and then the next larger one is tried). ``template_ids``
        (ids within one rung's block; None: all) limits the templates tested.
        ``tiles`` tests the points in map tiles, each on a worker
        (:meth:`rung_parts` of each tile, assembled here as if tested at once).
        """
        job = RungJob(spacing=spacing, free_scale_m=free_scale_m, budget=budget, template_ids=template_ids)
        if tiles is None:
            parts = [self.rung_parts(grid, points, job)]
        else:
            parts = tiles.rung_parts(grid, points, job)
        return self._assemble(parts, points, job)

    def rung_parts(self, grid: _Grid, points: IntArray, job: RungJob) -> list[RungPart]:
        """The clear pairs of each rung (smallest first) at ``points``, as far as :meth:`test` may need them.

        Rung ``r + 1`` is tested only at the pairs clear at rung ``r``, so the
        pairs of a rung depend on the points alone: the parts of disjoint sets
        of points concatenate to the parts of their union. Testing stops after
        the first optional rung that takes the pairs found here beyond the
        budget: the union's pairs can only be more, so :meth:`test` stops
        there or earlier.
        """
        found, found_template = _test_points(grid, self.smallest, points, job.spacing, job.template_ids)
        parts = [RungPart(found, found_template, int(points.shape[0]))]
        kept = found_template.size
        box = _PointBox.around(points)
        for rung, footprints in enumerate(self.larger, start=1):
            if found_template.size == 0:
                break
            include = footprints.subset(np.flatnonzero(np.bincount(found_template)))
            if footprints.reach_cells(grid.occupancy.resolution_m, include) + 2 > grid.pad:
                raise RuntimeError("instantiate: a larger rung sweeps beyond the padding of the map grid")
            candidates = box.unique(found)
            clear, clear_template = _test_points(grid, footprints, candidates, job.spacing, include)
            keep = box.member(clear_template, clear, found_template, found)
            found, found_template = clear[keep].reshape(-1, 2), clear_template[keep]
            parts.append(RungPart(found, found_template, int(candidates.shape[0])))
            if self._optional(rung, job) and kept + found_template.size > job.budget:
                break
            kept += found_template.size
        return parts

    def _optional(self, rung: int, job: RungJob) -> bool:
        """Whether rung ``rung`` (> 0, smallest first) is tiled only within the budget."""
        return self.larger_scales_m[rung - 1] > job.free_scale_m * (1.0 + _SCALE_RTOL)

    def _assemble(
        self, parts: list[list[RungPart]], points: IntArray, job: RungJob
    ) -> tuple[IntArray, IntArray, int]:
        """The pairs :meth:`test` keeps from the :meth:`rung_parts` of disjoint sets of ``points``, and the pairs tested.

        A rung's candidate points are the distinct points clear one rung
        below; the sets of disjoint tiles are disjoint, so their counts add up.
        """
        found, found_template, _ = RungPart.joined(parts, 0)
        tested = int(points.shape[0]) * self.smallest.subset(job.template_ids).size
        lattice_parts, template_parts = [found], [found_template + self.template_offset[0]]
        box = _PointBox.around(points)
        for rung, footprints in enumerate(self.larger, start=1):
            if found_template.size == 0:
                break
            include = footprints.subset(np.flatnonzero(np.bincount(found_template)))
            found, found_template, candidates = RungPart.joined(parts, rung)
            tested += candidates * include.size
            if self._optional(rung, job) and sum(p.size for p in template_parts) + found_template.size > job.budget:
                break
            lattice_parts.append(found)
            template_parts.append(found_template + self.template_offset[rung])
        self._drop_below_verified(box, lattice_parts, template_parts)
        return np.concatenate(lattice_parts), np.concatenate(template_parts), tested

    def _drop_below_verified(self, box: _PointBox, lattice_parts: list[IntArray], template_parts: list[IntArray]) -> None:
        """Remove, in place, the pairs of the rungs below the verified scale where the verified rung is tiled."""
        v = self.verified_rung
        if v == 0 or len(template_parts) <= v:  # no rung below, or the verified rung was not tiled here
            return
        verified_template = template_parts[v] - self.template_offset[v]
        for rung in range(v):
            template = template_parts[rung] - self.template_offset[rung]
            keep = ~box.member(template, lattice_parts[rung], verified_template, lattice_parts[v])
            lattice_parts[rung] = lattice_parts[rung][keep]
            template_parts[rung] = template_parts[rung][keep]


def _ends_on_grid(policies: PolicySet, spacing: float) -> np.ndarray:
    """(P,) whether each policy's displacement is a multiple of ``spacing``.

    A bridging move of d/4 ends on a grid point only once the refinement has
    reached spacing d/4; on a coarser library it would end between grid
    points, where no instance can follow it, so it is not tiled.
    """
    displacement = np.array([p.end_state[:2] - p.start_state[:2] for p in policies])
    steps = displacement / spacing
    return np.all(np.abs(steps - np.round(steps)) * spacing <= GRID_MULTIPLE_ATOL, axis=1)


def _sorted_instances(template: IntArray, lattice: IntArray, tiled: np.ndarray) -> tuple[IntArray, IntArray]:
    """The instances of the tiled policies (``tiled`` (P,) bool), sorted by template, then grid row and column.

    The order of ``numpy.lexsort((ix, iy, template))``, from one sort of
    packed integer keys (decoded again, so no gather of the (K, 2) grid
    indices), which is several times faster on millions of instances.
    """
    keep = tiled[template // TURNS]
    template, lattice = template[keep], lattice[keep]
    if template.size == 0:
        return template, lattice.reshape(0, 2)
    x, y = lattice[:, 0], lattice[:, 1]
    x0, y0 = int(x.min()), int(y.min())
    width, height = int(x.max()) - x0 + 1, int(y.max()) - y0 + 1
    if float(template.max() + 1) * width * height >= 2.0**62:
        order = np.lexsort((x, y, template))
        return template[order], np.take(lattice, order, axis=0)
    key = template * (width * height)
    key += (y - y0) * width
    key += x - x0
    key.sort()
    template, cell = np.divmod(key, width * height)
    row, col = np.divmod(cell, width)
    return template, np.stack([col + x0, row + y0], axis=1)


def instantiate(
    policies: PolicySet | ScaledPalette,
    occupancy: OccupancyMap,
    config: InstantiateConfig | None = None,
    params: BallbotParams | None = None,
    *,
    footprints: Footprints | ScaledFootprints | None = None,
    progress: ProgressCallback | None = None,
    client: Any = None,
) -> Library:
    """Stage function of ``instantiate``: the library of a palette on a map.

    Parameters
    ----------
    policies
        The (verified) palette, or the palette at several scales
        (:class:`~ballbotnav.library.scales.ScaledPalette`: every policy at
        every rung is tiled like a policy of its own).
    occupancy
        The map. It is inflated here by the footprint radius, less whatever
        inflation it already carries (``occupancy.inflation_radius_m``).
    config
        Grid, coverage and collision settings (defaults if None).
    params
        Model parameters, for the default footprint radius.
    footprints
        Rasterised footprints to reuse and extend (a
        :class:`~ballbotnav.library.footprint.Footprints` of a single-scale
        palette, a :class:`~ballbotnav.library.footprint.ScaledFootprints`
        of a :class:`~ballbotnav.library.scales.ScaledPalette`); ignored
        unless made from ``policies`` with ``config.collision_domain``.
    progress
        Called as ``progress("instantiate", iteration, max_iterations)``.
    client
        A ``distributed.Client``: test each grid's points in map tiles
        (``config.tile_m``) on its cluster. Without one, ``config.workers``
        > 1 tests them in tiles on that many local processes. Either way the
        library is the one a single process makes (:mod:`~ballbotnav.library.tiling`).

    Returns
    -------
    Library
        Instances sorted by template (policy, turns), then by grid row and
        column; ``coverage``, ``iterations`` and ``history`` filled in.

    Raises
    ------
    MapError
        If the inflated map has no free cell.
    ValueError
        If the grid spacing cannot be inferred from the palette.
    """
    cfg = config or InstantiateConfig()
    scales = policies if isinstance(policies, ScaledPalette) else None
    if scales is not None:
        policies = scales.policies
    inflated = _inflated_map(occupancy, cfg, params)
    spacing = float(cfg.grid_spacing_m) if cfg.grid_spacing_m is not None else palette_grid_spacing(policies)
    rungs = _footprint_rungs(policies, scales, footprints, cfg.collision_domain)
    base = scales.base if scales is not None else policies
    template, lattice, h, history = _tile_and_refine(
        inflated, rungs, cfg, spacing, base, progress or no_progress, client=client
    )
    template, lattice = _sorted_instances(template, lattice, _ends_on_grid(policies, h))
    return Library(
        policies=policies,
        policy=template // TURNS,
        turns=template % TURNS,
        origin=lattice * h,
        grid_spacing_m=h,
        map_sha256=occupancy.sha256,
        coverage=history[-1].coverage,
        iterations=len(history),
        history=tuple(history),
        templates=rungs.templates,
        scales=scales,
        inflated_map=inflated,
    )


def _inflated_map(occupancy: OccupancyMap, cfg: InstantiateConfig, params: BallbotParams | None) -> OccupancyMap:
    """The map inflated by the footprint radius, less the inflation it already carries.

    Raises
    ------
    MapError
        If the inflated map has no free cell.
    """
    radius = cfg.footprint_radius_m
    if radius is None:
        radius = (params or BallbotParams()).footprint_radius_m
    inflated = occupancy.inflated_to(radius)
    if not np.any(~inflated.occupied):
        where = occupancy.source or "the map"
        raise MapError(f"{where}: no free cell is left after inflating the obstacles by {radius:g} m")
    return inflated


def _footprint_rungs(
    policies: PolicySet,
    scales: ScaledPalette | None,
    footprints: Footprints | ScaledFootprints | None,
    domain: CollisionDomain,
) -> _Rungs:
    """The template tests of the palette, reusing ``footprints`` if they were made from it for ``domain``."""
    # The rasterised footprints: only instantiating needs them, not loading or planning on a library.
    from ballbotnav.library.footprint import Footprints, ScaledFootprints

    if scales is None:
        if not isinstance(footprints, Footprints) or not footprints.matches(policies, domain):
            footprints = Footprints(policies, domain)
        return _Rungs.single(footprints)
    if not isinstance(footprints, ScaledFootprints) or not footprints.matches(scales, domain):
        footprints = ScaledFootprints(scales, domain)
    return _Rungs.of(footprints)


def _tile_and_refine(
    inflated: OccupancyMap,
    rungs: _Rungs,
    cfg: InstantiateConfig,
    spacing: float,
    base: PolicySet,
    report: ProgressCallback,
    *,
    client: Any = None,
) -> tuple[IntArray, IntArray, float, list[IterationReport]]:
    """Tile the templates on ever finer grids until the coverage target or the last iteration, then the margin grids.

    ``base`` is the palette at one scale (its policies' order is every rung's).
    Returns the instances' templates and lattice points (unsorted, in units of
    the last grid's spacing), that spacing and one report per iteration.
    ``client`` (or ``cfg.workers`` > 1): see :func:`instantiate`.
    """
    grid = _Grid.build(inflated, rungs.reach_cells(inflated.resolution_m) + 2)
    tile_cells = max(1, round(cfg.tile_m / inflated.resolution_m))
    with tile_runner(rungs, grid, tile_cells, workers=cfg.workers, client=client) as tiles:
        return _tiled_levels(grid, rungs, cfg, spacing, base, report, tiles)


def _tiled_levels(
    grid: _Grid,
    rungs: _Rungs,
    cfg: InstantiateConfig,
    spacing: float,
    base: PolicySet,
    report: ProgressCallback,
    tiles: TileRunner | None,
) -> tuple[IntArray, IntArray, float, list[IterationReport]]:
    """:func:`_tile_and_refine` on a prepared grid, the point tests in ``tiles`` (None: here)."""
    inflated = grid.occupancy
    finest = spacing / 2.0 ** (cfg.max_iterations - 1)
    margins = _margin_levels(base, finest) if cfg.margin_within_m is not None else []
    regular = _templates_of(_ends_on_grid(base, finest)) if margins else None
    samples = sample_region(inflated, cfg.velocity_box_m_s, cfg.coverage_samples, cfg.seed)
    kinds = rungs.start_kinds()
    covered = np.zeros(samples.shape[0], dtype=bool)
    lattice = np.zeros((0, 2), dtype=np.int64)
    template = np.zeros(0, dtype=np.int64)
    history: list[IterationReport] = []
    h = spacing
    levels = cfg.max_iterations + len(margins)
    for level in range(levels):
        start = time.perf_counter()
        h = spacing / 2.0**level
        lattice = lattice * 2
        if level < cfg.max_iterations:
            found, found_template, tested, points = _level_instances(
                grid, rungs, cfg, level, h, template.size, regular, tiles
            )
        else:
            found, found_template, tested, points = _margin_instances(
                grid, rungs, cfg, level, h, margins[level - cfg.max_iterations], tiles
            )
        lattice = np.concatenate([lattice, found])
        template = np.concatenate([template, found_template])
        todo = np.flatnonzero(~covered)
        if todo.size and found_template.size:
            index = StartIndex.build(kinds, found_template, found, h)
            covered[todo[index.covered(samples[todo])]] = True
        fraction = float(np.count_nonzero(covered) / covered.size)
        history.append(
            IterationReport(
                iteration=level + 1,
                grid_spacing_m=h,
                grid_points=points,
                tested=tested,
                instances=int(template.size),
                coverage=fraction,
                seconds=time.perf_counter() - start,
            )
        )
        report(TASK, level + 1, levels)
        if fraction >= cfg.coverage_target:
            break
    return template, lattice, h, history


def _level_instances(
    grid: _Grid,
    rungs: _Rungs,
    cfg: InstantiateConfig,
    level: int,
    h: float,
    instances: int,
    template_ids: IntArray | None = None,
    tiles: TileRunner | None = None,
) -> tuple[IntArray, IntArray, int, int]:
    """The clear (grid index, template id) pairs new at iteration ``level`` (grid spacing ``h``).

    Also returns the pairs tested and the grid's free points. Past the first
    grid only the new points near obstacles (``refine_within_m``) are tested,
    within the budget left by the ``instances`` found so far. ``template_ids``
    limits the templates (None: all); ``tiles`` runs the tests (None: here).
    """
    new = grid.points(h, level)
    points = int(new.shape[0]) if level == 0 else int(grid.points(h, 0).shape[0])
    if level > 0 and cfg.refine_within_m is not None:
        new = new[grid.obstacle_distance_m(new * h) <= cfg.refine_within_m]
    if level == 0:
        found, found_template, tested = rungs.test(grid, new, h, template_ids=template_ids, tiles=tiles)
    else:
        budget = cfg.refined_instance_budget - instances
        found, found_template, tested = rungs.test(
            grid, new, h, free_scale_m=h, budget=budget, template_ids=template_ids, tiles=tiles
        )
    return found, found_template, tested, points


def _margin_instances(
    grid: _Grid,
    rungs: _Rungs,
    cfg: InstantiateConfig,
    level: int,
    h: float,
    template_ids: IntArray,
    tiles: TileRunner | None = None,
) -> tuple[IntArray, IntArray, int, int]:
    """The margin grid's clear pairs: its new points near obstacles, the margin templates only, every rung.

    Points nearer to an obstacle than any margin template's start domain
    reaches (at the smallest rung) cannot hold one and are not tested; the
    report counts the points tested.
    """
    new = grid.points(h, level)
    within = cfg.margin_within_m if cfg.margin_within_m is not None else math.inf
    distance = grid.obstacle_distance_m(new * h)
    # the point is at most half a cell diagonal from its cell's centre, where the distance is measured
    reach = distance + 0.5 * math.sqrt(2.0) * grid.occupancy.resolution_m
    new = new[(distance <= within) & (reach >= _smallest_start_radius(rungs.smallest, template_ids))]
    found, found_template, tested = rungs.test(grid, new, h, template_ids=template_ids, tiles=tiles)
    return found, found_template, tested, int(new.shape[0])


def _smallest_start_radius(footprints: Footprints, template_ids: IntArray) -> float:
    """The least XY semi-axis (m) of the swept start domains of these templates: no obstacle may be nearer."""
    from ballbotnav.library.footprint import start_xy_inverses

    policies = [footprints.policies.policies[int(p)] for p in np.unique(template_ids // TURNS)]
    starts = start_xy_inverses(policies, footprints.domain)
    return float(np.sqrt(np.min(np.linalg.eigvalsh(starts)))) if starts.size else 0.0


def _templates_of(policies: np.ndarray) -> IntArray:
    """The template ids (policy ``p`` turned ``k`` times: ``TURNS p + k``) of the policies ``policies`` (P,) bool."""
    return np.flatnonzero(np.repeat(np.asarray(policies, dtype=bool), TURNS)).astype(np.int64)


_MARGIN_LEVELS: weakref.WeakKeyDictionary[PolicySet, dict[float, tuple[IntArray, ...]]] = weakref.WeakKeyDictionary()
""":func:`_margin_levels` by palette object (palettes hash by identity, and are frozen), then by ``finest``."""


def _margin_levels(policies: PolicySet, finest: float) -> list[IntArray]:
    """The templates of each margin grid after a last regular grid of spacing ``finest`` (none: ``[]``).

    Margin grids come only once the regular grids reach d/4 (d the
    palette's grid step): then one of half the spacing of the one before for
    as long as the palette has a bridge of one step of it (the default
    palette: d/8 and d/16), each tiling the rest trims and those bridges
    (:func:`_margin_templates`), and only if every policy ends on the last of
    them. A library of one or two grids has none. Memoised per palette
    object and ``finest`` (read-only arrays).
    """
    known = _MARGIN_LEVELS.setdefault(policies, {})
    key = float(finest)
    if key not in known:
        levels = _margin_levels_of(policies, key)
        for level in levels:
            level.setflags(write=False)
        known[key] = tuple(levels)
    return list(known[key])


def _margin_levels_of(policies: PolicySet, finest: float) -> list[IntArray]:
    """:func:`_margin_levels`, computed."""
    try:
        step_m = palette_grid_spacing(policies)
    except ValueError:  # no moving policy: no bridges either
        return []
    if finest > step_m / MARGIN_AFTER_DIVISOR * (1.0 + _SCALE_RTOL):
        return []
    levels: list[IntArray] = []
    spacing = finest / 2.0
    while (templates := _margin_templates(policies, spacing)) is not None:
        levels.append(templates)
        spacing /= 2.0
    if levels and not np.all(_ends_on_grid(policies, 2.0 * spacing)):
        return []
    return levels


def _margin_templates(policies: PolicySet, spacing: float) -> IntArray | None:
    """The templates tiled on the margin grid of ``spacing``, or None when the palette has no bridge for it.

    Those are the rest trims (they hold the robot where larger domains do not
    fit) and the rest-to-rest moves of one step of that grid along an axis or
    the diagonal (bridges that take it onto the grid above, so that those
    rest instances are joined to the rest of the library). Without such a
    bridge the rest instances there could reach nothing.
    """
    at_rest = np.array(
        [np.allclose(p.start_state[2:], 0.0) and np.allclose(p.end_state[2:], 0.0) for p in policies], dtype=bool
    )
    steps = np.array([p.end_state[:2] - p.start_state[:2] for p in policies]) / spacing
    rounded = np.round(steps)
    whole = np.all(np.abs(steps - rounded) * spacing <= GRID_MULTIPLE_ATOL, axis=1)
    size = np.abs(rounded)
    still = whole & np.all(size == 0, axis=1)
    one_step = whole & np.all(size <= 1, axis=1) & np.any(size == 1, axis=1)
    is_trim = np.array([p.is_trim for p in policies], dtype=bool)
    bridges = at_rest & one_step & ~is_trim
    if not np.any(bridges):
        return None
    return _templates_of((at_rest & still & is_trim) | bridges)
