"""Stage ``instantiate``: tile the verified policy palette over a map (DESIGN.md §6).

Every palette policy is placed at every grid point of spacing ``h`` and in
each of the four orientations (a *template* turned by ``turns`` × 90°,
:mod:`~ballbotnav.navigation.templates`). Grid points sit at integer multiples
of ``h`` in **world** coordinates, so with ``h = d = 0.5`` m the point
(2, 2) m is a grid point whatever the map origin. An instance is kept when its
whole swept footprint is obstacle-free on the map inflated by the footprint
radius; cells outside the map are obstacles.

**Collision domain.** By default the footprint sweeps the outer bound
``D'(t)`` (``collision_domain = "outer"``), not ``D(t)``: verification only
guarantees that trajectories starting in ``S`` stay in ``D'(t)``, and the
supervisor keeps running a policy as long as the state is in ``D'(t)``, so
``D'`` is the set the robot may really occupy. ``"domain"`` (the DESIGN.md §6
wording, ``D(t)``) gives more instances and less safety margin.

**Vectorised test.** Each template's footprint is rasterised once on the map's
cell grid (union of the sampled XY shadows, grown to cover the motion between
samples; :mod:`~ballbotnav.navigation.footprint`), as row runs. The test of
all templates at all grid points is then one gather per run in a table of
free-run lengths of the inflated map — a correlation of the obstacle grid with
each template's mask, evaluated only at the grid points. The rasterisations
are memoised per resolution and grid phase in a
:class:`~ballbotnav.navigation.footprint.Footprints`, which callers may keep
and pass again.

**Coverage refinement.** Coverage (:mod:`~ballbotnav.navigation.coverage`) is
estimated on one seeded sample set. While it is below the target, the grid
spacing is halved (policies still move by multiples of ``d``; the new grid
points are the offsets ``h / 2``) and only the new points are tested, up to
``max_iterations`` grids. Instances of a coarser grid stay in the finer one,
so coverage never decreases.
"""

from __future__ import annotations

import dataclasses
import math
import time
from functools import cached_property
from typing import TYPE_CHECKING, Literal

import numpy as np

from ballbotnav.config import MAX_COVERAGE_SAMPLES, setting
from ballbotnav.errors import ConfigError, MapError
from ballbotnav.model.params import BallbotParams
from ballbotnav.navigation.coverage import StartIndex, StartKinds, lattice_keys, sample_region
from ballbotnav.navigation.occupancy import OccupancyMap
from ballbotnav.navigation.scales import ScaledPalette
from ballbotnav.navigation.templates import TURNS, IntArray, PaletteTemplates, palette_grid_spacing
from ballbotnav.policies.ellipsoid import Ellipsoid
from ballbotnav.policies.policy import Policy, PolicySet
from ballbotnav.types import FloatArray, ProgressCallback, no_progress

if TYPE_CHECKING:
    from ballbotnav.navigation.footprint import CollisionDomain, Footprints

TASK = "instantiate"
"""Progress task name."""

MAX_GRID_POINTS = 4_000_000
"""Most points of one instantiation grid (each is tested for every policy and heading)."""

LATTICE_RTOL = 1e-6
"""Largest distance of a library origin from its grid point, in grid steps."""

HEADING_ATOL = 1e-9
"""Largest distance (rad) of a heading from a multiple of 90°."""

_SNAP_CELLS = 1e-9
"""Grid points this close (in cells) to a cell corner are taken to sit on it."""


@dataclasses.dataclass(frozen=True)
class InstantiateConfig:
    """Configuration of the ``instantiate`` stage (the ``instantiate`` config section)."""

    grid_spacing_m: float | None = setting(
        None, unit="m", gt=0.0,
        doc="spacing of the first instantiation grid; absent: the palette's distance parameter d",
    )
    coverage_target: float = setting(
        1.0, gt=0.0, le=1.0, doc="stop halving the grid spacing once this fraction of the region is covered"
    )
    max_iterations: int = setting(
        3, ge=1, le=8, doc="most instantiation grids, each with half the spacing of the one before"
    )
    coverage_samples: int = setting(
        20000, le=MAX_COVERAGE_SAMPLES, ge=1, doc="uniform samples of the region for the coverage estimate"
    )
    seed: int = setting(0, ge=0, doc="seed of the coverage samples")
    velocity_box_m_s: tuple[float, float] = setting(
        (0.1, 0.1), unit="m/s", ge=0.0, doc="half-widths |x'|, |y'| of the velocity box of the covered region"
    )
    collision_domain: Literal["outer", "domain"] = setting(
        "outer", doc="swept domain that must be obstacle-free: outer = D'(t) (verified bound), domain = D(t)"
    )
    footprint_radius_m: float | None = setting(
        None, unit="m", gt=0.0, doc="obstacle inflation radius; absent: the model's footprint_radius_m"
    )
    scales: Literal["ladder", "verified"] = setting(
        "ladder",
        doc="trim-domain scales tiled: ladder = every rung of the verified scale ladder (when verify recorded one), "
        "verified = only the scale the policies were verified at",
    )


@dataclasses.dataclass(frozen=True)
class IterationReport:
    """What one instantiation grid gave.

    Attributes
    ----------
    iteration : int
        1 for the first grid.
    grid_spacing_m : float
        Spacing ``h`` of this grid (m).
    grid_points : int
        Grid points of this grid inside the free space (old and new).
    tested : int
        (grid point, template) pairs tested in this iteration (new points only).
    instances : int
        Library size after this iteration.
    coverage : float
        Covered fraction of the samples after this iteration.
    seconds : float
        Wall time of the iteration (s).
    """

    iteration: int
    grid_spacing_m: float
    grid_points: int
    tested: int
    instances: int
    coverage: float
    seconds: float


def _frozen(array: np.ndarray, dtype: type, shape: tuple[int | None, ...], name: str) -> np.ndarray:
    out = np.array(array, dtype=dtype)
    if out.ndim != len(shape) or any(s is not None and s != g for s, g in zip(shape, out.shape)):
        raise ValueError(f"library {name} must have shape {shape}, got {out.shape}")
    out.setflags(write=False)
    return out


def heading_to_turns(heading: np.ndarray) -> IntArray:
    """Quarter turns (K,) in 0..3 of headings (K,) rad that are multiples of 90°.

    Raises
    ------
    ValueError
        If a heading is not a multiple of 90° (to within :data:`HEADING_ATOL`).
    """
    heading = np.asarray(heading, dtype=float)
    quarters = heading / (math.pi / 2.0)
    turns = np.round(quarters)
    if np.any(np.abs(quarters - turns) * (math.pi / 2.0) > HEADING_ATOL):
        raise ValueError("library headings must be multiples of 90 degrees")
    return np.mod(turns, TURNS).astype(np.int64)


@dataclasses.dataclass(frozen=True, eq=False)
class Library:
    """A motion-policy library: palette policies placed on a map (K instances).

    Instance ``k`` is palette policy ``policy[k]`` turned by ``turns[k]`` × 90°
    about its start and moved to ``origin[k]``; :meth:`instance` builds that
    :class:`~ballbotnav.policies.policy.Policy` on demand.

    Attributes
    ----------
    policies : PolicySet
        The palette the indices refer to.
    policy : ndarray (K,) int
        Palette index of each instance.
    turns : ndarray (K,) int
        Quarter turns 0..3 (heading ``turns · 90°``).
    origin : ndarray (K, 2)
        Grid point (m) where the instance starts; a multiple of ``grid_spacing_m``.
    grid_spacing_m : float
        Spacing ``h`` of the finest grid used (m).
    map_sha256 : str
        Hash of the map it was instantiated on.
    coverage : float
        Fraction of the sampled region covered by the start domains.
    iterations : int
        Number of grids used.
    history : tuple[IterationReport, ...]
        One report per grid.
    templates : PaletteTemplates
        The palette's turned templates; computed from ``policies`` when not given.
    scales : ScaledPalette or None
        When the palette is a verified palette at several scales (its
        ``policies`` is ``scales.policies``); None for a single-scale palette.
    """

    policies: PolicySet
    policy: IntArray
    turns: IntArray
    origin: FloatArray
    grid_spacing_m: float
    map_sha256: str
    coverage: float
    iterations: int
    history: tuple[IterationReport, ...] = ()
    templates: PaletteTemplates | None = dataclasses.field(default=None, repr=False)
    scales: ScaledPalette | None = dataclasses.field(default=None, repr=False)

    def __post_init__(self) -> None:
        if self.scales is not None and self.scales.policies is not self.policies:
            raise ValueError("library scales were made for another palette")
        templates = self.templates if self.templates is not None else PaletteTemplates.from_policies(self.policies)
        if templates.names != self.policies.names:
            raise ValueError("library templates were made from another palette")
        object.__setattr__(self, "templates", templates)
        policy = _frozen(self.policy, np.int64, (None,), "policy")
        count = policy.size
        turns = _frozen(self.turns, np.int64, (count,), "turns")
        origin = _frozen(self.origin, float, (count, 2), "origin")
        if count and (policy.min() < 0 or policy.max() >= len(self.policies)):
            raise ValueError(f"library policy indices must lie in 0..{len(self.policies) - 1}")
        if count and (turns.min() < 0 or turns.max() >= TURNS):
            raise ValueError("library turns must lie in 0..3")
        spacing = float(self.grid_spacing_m)
        if not (math.isfinite(spacing) and spacing > 0.0):
            raise ValueError(f"grid_spacing_m must be finite and > 0, got {self.grid_spacing_m}")
        steps = origin / spacing
        if count and not np.all(np.isfinite(steps)):
            raise ValueError("library origins must be finite")
        if count and np.max(np.abs(steps - np.round(steps))) > LATTICE_RTOL:
            raise ValueError(f"library origins must be multiples of grid_spacing_m = {spacing:g} m")
        if not 0.0 <= float(self.coverage) <= 1.0:
            raise ValueError(f"library coverage must lie in [0, 1], got {self.coverage}")
        if int(self.iterations) < 0:
            raise ValueError(f"library iterations must be >= 0, got {self.iterations}")
        object.__setattr__(self, "policy", policy)
        object.__setattr__(self, "turns", turns)
        object.__setattr__(self, "origin", origin)
        object.__setattr__(self, "grid_spacing_m", spacing)
        object.__setattr__(self, "coverage", float(self.coverage))
        object.__setattr__(self, "iterations", int(self.iterations))
        object.__setattr__(self, "history", tuple(self.history))

    # ------------------------------------------------------------------ sizes and names
    def __len__(self) -> int:
        return int(self.policy.size)

    @property
    def palette(self) -> tuple[str, ...]:
        """(P,) palette policy names; ``policy`` indexes these."""
        return self.policies.names

    @property
    def names(self) -> tuple[str, ...]:
        """(K,) palette name of each instance."""
        palette = self.palette
        return tuple(palette[int(p)] for p in self.policy)

    @cached_property
    def scale_m(self) -> FloatArray:
        """(K,) trim-domain scale of each instance (m): its start domain's position radius."""
        if self.scales is None:
            out = np.full(len(self), self.policies.domain_scale_m)
        else:
            out = self.scales.scale_of(self.policy)
        out.setflags(write=False)
        return out

    @property
    def base_palette(self) -> PolicySet:
        """The palette as verified (the policies before they were put at several scales)."""
        return self.policies if self.scales is None else self.scales.base

    @cached_property
    def base_policy(self) -> IntArray:
        """(K,) index of each instance's policy in :attr:`base_palette`."""
        out = self.policy if self.scales is None else self.scales.base_index(self.policy)
        out.setflags(write=False)
        return out

    @property
    def heading(self) -> FloatArray:
        """(K,) heading ``turns · π/2`` (rad)."""
        return self.turns * (math.pi / 2.0)

    # ------------------------------------------------------------------ per-template data
    @cached_property
    def template(self) -> IntArray:
        """(K,) template id ``4 policy + turns``."""
        out = self.policy * TURNS + self.turns
        out.setflags(write=False)
        return out

    @cached_property
    def lattice(self) -> IntArray:
        """(K, 2) integer grid index ``origin / grid_spacing_m``."""
        out = np.round(self.origin / self.grid_spacing_m).astype(np.int64)
        out.setflags(write=False)
        return out

    def _offset(self, index: IntArray | slice) -> FloatArray:
        origin = self.origin[index]
        return np.concatenate([origin, np.zeros_like(origin)], axis=-1)

    @cached_property
    def duration_s(self) -> FloatArray:
        """(K,) policy durations (s)."""
        return self.templates.duration_s[self.template]

    @cached_property
    def length_m(self) -> FloatArray:
        """(K,) XY path lengths of the primitives (m)."""
        return self.templates.length_m[self.template]

    @cached_property
    def start_center(self) -> FloatArray:
        """(K, 4) centres of the start domains, ``R c(0) + [o, 0]``."""
        out = self.templates.start_center[self.template] + self._offset(slice(None))
        out.setflags(write=False)
        return out

    @cached_property
    def goal_center(self) -> FloatArray:
        """(K, 4) centres of the goal domains, ``R c(t_f) + [o, 0]``."""
        out = self.templates.goal_center[self.template] + self._offset(slice(None))
        out.setflags(write=False)
        return out

    def start_shapes(self, index: IntArray | slice = slice(None)) -> FloatArray:
        """(n, 4, 4) start-domain shapes ``R P(0) R^T`` of the instances ``index``."""
        return self.templates.start_shape[self.template[index]]

    def goal_shapes(self, index: IntArray | slice = slice(None)) -> FloatArray:
        """(n, 4, 4) goal-domain shapes ``R P(t_f) R^T`` of the instances ``index``."""
        return self.templates.goal_shape[self.template[index]]

    def start_domain(self, k: int) -> Ellipsoid:
        """Start domain ``S`` of instance ``k``."""
        return Ellipsoid(self.start_center[k], self.templates.start_shape[self.template[k]])

    def goal_domain(self, k: int) -> Ellipsoid:
        """Goal domain ``G`` of instance ``k``."""
        return Ellipsoid(self.goal_center[k], self.templates.goal_shape[self.template[k]])

    def instance(self, k: int) -> Policy:
        """The placed policy of instance ``k`` (built on demand)."""
        k = int(k)
        if not 0 <= k < len(self):
            raise IndexError(f"library instance {k} out of range 0..{len(self) - 1}")
        return self.policies.policies[int(self.policy[k])].placed(int(self.turns[k]), self.origin[k])

    def start_index(self) -> StartIndex:
        """A :class:`~ballbotnav.navigation.coverage.StartIndex` of all instances."""
        return StartIndex.build(
            StartKinds.from_templates(self.templates), self.template, self.lattice, self.grid_spacing_m
        )


# ====================================================================== instantiation
@dataclasses.dataclass(frozen=True, eq=False)
class _Grid:
    """The inflated map prepared for template tests: padded free-run table and anchors."""

    occupancy: OccupancyMap
    free_run: np.ndarray
    pad: int

    @classmethod
    def build(cls, occupancy: OccupancyMap, pad: int) -> _Grid:
        from ballbotnav.navigation.footprint import free_run_lengths

        blocked = np.pad(occupancy.occupied, pad, mode="constant", constant_values=True)
        return cls(occupancy=occupancy, free_run=free_run_lengths(blocked), pad=pad)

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
        from ballbotnav.navigation.footprint import PHASE_DECIMALS

        res = self.occupancy.resolution_m
        u = (index * spacing - np.asarray(self.occupancy.origin_xy)) / res
        snapped = np.round(u)
        u = np.where(np.abs(u - snapped) <= _SNAP_CELLS, snapped, u)
        cell = np.floor(u)
        phase = np.round(u - cell, PHASE_DECIMALS)
        wrap = phase >= 1.0
        cell[wrap] += 1.0
        phase[wrap] = 0.0
        anchors = cell[:, ::-1].astype(np.int64) + self.pad
        return anchors, phase


def _test_points(grid: _Grid, footprints: Footprints, index: IntArray, spacing: float) -> tuple[IntArray, IntArray]:
    """All (grid index, template) pairs that are clear, for the given grid points."""
    from ballbotnav.navigation.footprint import clear_templates

    anchors, phase = grid.anchors(index, spacing)
    keys, group = np.unique(phase, axis=0, return_inverse=True)
    group = group.reshape(-1)
    all_runs = footprints.runs_many(grid.occupancy.resolution_m, [(float(x), float(y)) for x, y in keys])
    found_points, found_templates = [], []
    for g, runs in enumerate(all_runs):
        members = np.flatnonzero(group == g)
        clear = clear_templates(grid.free_run, anchors[members], runs)
        point, slot = np.nonzero(clear)
        found_points.append(index[members[point]])
        found_templates.append(runs.template_ids[slot])
    if not found_points:
        return np.zeros((0, 2), dtype=np.int64), np.zeros(0, dtype=np.int64)
    return np.concatenate(found_points), np.concatenate(found_templates)


@dataclasses.dataclass(eq=False)
class _Rungs:
    """The template tests of a palette at one or several scales, smallest scale first.

    At several scales (a :class:`~ballbotnav.navigation.scales.ScaledPalette`)
    every trim domain has the same shape up to its scale, so a policy's swept
    ``D'(t)`` at one rung lies inside its sweep at the next larger rung: an
    instance can only be clear where the same template one rung smaller is.
    The rungs are therefore tested from the smallest up, each only at the
    (grid point, template) pairs that were clear one rung below, and each
    larger rung rasterises only those templates. A pair is kept at a rung only
    if it is clear there *and* at every smaller rung (which the nesting makes
    the same set; the intersection keeps it so if rasterising rounds
    differently at two scales).
    """

    templates: PaletteTemplates
    smallest: Footprints
    larger: list[PolicySet]
    larger_templates: list[PaletteTemplates]
    template_offset: list[int]
    largest_factor: float
    domain: CollisionDomain

    @classmethod
    def single(cls, footprints: Footprints) -> _Rungs:
        return cls(footprints.templates, footprints, [], [], [0], 1.0, footprints.domain)

    @classmethod
    def of(cls, scales: ScaledPalette, domain: CollisionDomain) -> _Rungs:
        from ballbotnav.navigation.footprint import Footprints

        block = len(scales.base)
        order = list(reversed(range(scales.rungs)))  # smallest rung first; rung r is policies r P .. (r + 1) P - 1
        sets = [scales.policies.subset(scales.policies.names[r * block : (r + 1) * block]) for r in order]
        factors = [rung / scales.base.domain_scale_m for rung in scales.scales_m]
        everything = PaletteTemplates.from_policies(scales.base).at_scales(factors, scales.policies.names)
        templates = [everything.block(r * block, block) for r in order]
        return cls(
            templates=everything,
            smallest=Footprints(sets[0], domain, templates=templates[0]),
            larger=sets[1:],
            larger_templates=templates[1:],
            template_offset=[r * block * TURNS for r in order],
            largest_factor=scales.scales_m[0] / scales.scales_m[-1],
            domain=domain,
        )

    def reach_cells(self, resolution_m: float) -> int:
        """Bound (cells) on the offsets of any swept cell of any rung (the smallest's, scaled up, plus slack)."""
        return int(math.ceil(self.largest_factor * self.smallest.reach_cells(resolution_m))) + 2

    def test(self, grid: _Grid, points: IntArray, spacing: float) -> tuple[IntArray, IntArray, int]:
        """Clear (grid index, template id) pairs at ``points`` over every rung, and the pairs tested."""
        from ballbotnav.navigation.footprint import Footprints

        found, found_template = _test_points(grid, self.smallest, points, spacing)
        tested = int(points.shape[0]) * self.smallest.shadows.slots
        lattice_parts, template_parts = [found], [found_template + self.template_offset[0]]
        for rung, (policies, templates) in enumerate(zip(self.larger, self.larger_templates), start=1):
            if found_template.size == 0:
                break
            footprints = Footprints(policies, self.domain, templates=templates, include=np.unique(found_template))
            candidates = np.unique(found, axis=0)
            clear, clear_template = _test_points(grid, footprints, candidates, spacing)
            tested += int(candidates.shape[0]) * footprints.shadows.slots
            if footprints.reach_cells(grid.occupancy.resolution_m) + 2 > grid.pad:
                raise RuntimeError("instantiate: a larger rung sweeps beyond the padding of the map grid")
            keep = np.isin(lattice_keys(clear_template, clear), lattice_keys(found_template, found))
            found, found_template = clear[keep].reshape(-1, 2), clear_template[keep]
            lattice_parts.append(found)
            template_parts.append(found_template + self.template_offset[rung])
        return np.concatenate(lattice_parts), np.concatenate(template_parts), tested


def instantiate(
    policies: PolicySet | ScaledPalette,
    occupancy: OccupancyMap,
    config: InstantiateConfig | None = None,
    params: BallbotParams | None = None,
    *,
    footprints: Footprints | None = None,
    progress: ProgressCallback | None = None,
) -> Library:
    """Stage function of ``instantiate``: the library of a palette on a map.

    Parameters
    ----------
    policies
        The (verified) palette, or the palette at several scales
        (:class:`~ballbotnav.navigation.scales.ScaledPalette`: every policy at
        every rung is tiled like a policy of its own).
    occupancy
        The map. It is inflated here by the footprint radius, less whatever
        inflation it already carries (``occupancy.inflation_radius_m``).
    config
        Grid, coverage and collision settings (defaults if None).
    params
        Model parameters, for the default footprint radius.
    footprints
        Rasterised footprints to reuse (see :class:`~ballbotnav.navigation.footprint.Footprints`);
        ignored unless made from ``policies`` with ``config.collision_domain``.
    progress
        Called as ``progress("instantiate", iteration, max_iterations)``.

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
    # The rasterised footprints: only instantiating needs them, not loading or planning on a library.
    from ballbotnav.navigation.footprint import Footprints

    cfg = config or InstantiateConfig()
    report = progress or no_progress
    scales = policies if isinstance(policies, ScaledPalette) else None
    if scales is not None:
        policies = scales.policies
    radius = cfg.footprint_radius_m
    if radius is None:
        radius = (params or BallbotParams()).footprint_radius_m
    extra = max(radius - occupancy.inflation_radius_m, 0.0)
    inflated = occupancy.inflated(extra) if extra > 0.0 else occupancy
    if not np.any(~inflated.occupied):
        where = occupancy.source or "the map"
        raise MapError(f"{where}: no free cell is left after inflating the obstacles by {radius:g} m")
    domain: CollisionDomain = cfg.collision_domain
    spacing = float(cfg.grid_spacing_m) if cfg.grid_spacing_m is not None else palette_grid_spacing(policies)
    if scales is None:
        if footprints is None or not footprints.matches(policies, domain):
            footprints = Footprints(policies, domain)
        rungs = _Rungs.single(footprints)
    else:
        rungs = _Rungs.of(scales, domain)
    templates = rungs.templates
    grid = _Grid.build(inflated, rungs.reach_cells(inflated.resolution_m) + 2)
    samples = sample_region(inflated, cfg.velocity_box_m_s, cfg.coverage_samples, cfg.seed)
    kinds = StartKinds.from_templates(templates)
    covered = np.zeros(samples.shape[0], dtype=bool)
    lattice = np.zeros((0, 2), dtype=np.int64)
    template = np.zeros(0, dtype=np.int64)
    history: list[IterationReport] = []
    h = spacing
    for level in range(cfg.max_iterations):
        start = time.perf_counter()
        h = spacing / 2.0**level
        lattice = lattice * 2
        new = grid.points(h, level)
        points = int(new.shape[0]) if level == 0 else int(grid.points(h, 0).shape[0])
        found, found_template, tested = rungs.test(grid, new, h)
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
        report(TASK, level + 1, cfg.max_iterations)
        if fraction >= cfg.coverage_target:
            break
    order = np.lexsort((lattice[:, 0], lattice[:, 1], template))
    template, lattice = template[order], lattice[order]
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
        templates=templates,
        scales=scales,
    )
