"""The library: the verified policy palette tiled over a map (docs/method.md §7); built by :mod:`~ballbotnav.library.instantiation`.

Every palette policy is placed at every grid point of spacing ``h`` and in
each of the four orientations (a *template* turned by ``turns`` × 90°,
:mod:`~ballbotnav.library.templates`). Grid points sit at integer multiples
of ``h`` in **world** coordinates, so with ``h = d = 0.5`` m the point
(2, 2) m is a grid point whatever the map origin. An instance is kept when its
whole swept footprint is obstacle-free on the map inflated by the footprint
radius; cells outside the map are obstacles.

**Collision domain.** By default the footprint sweeps the outer bound
``D'(t)`` (``collision_domain = "outer"``), not ``D(t)``: verification only
guarantees that trajectories starting in ``S`` stay in ``D'(t)``, and the
supervisor keeps running a policy as long as the state is in ``D'(t)``, so
``D'`` is the set the robot may really occupy. ``"domain"`` (the paper's
wording, ``D(t)``) gives more instances and less safety margin.

**Vectorised test.** Each template's footprint is rasterised once on the map's
cell grid (union of the sampled XY shadows, grown to cover the motion between
samples; :mod:`~ballbotnav.library.footprint`), as row runs. The test of
all templates at all grid points is then one gather per run in a table of
free-run lengths of the inflated map — a correlation of the obstacle grid with
each template's mask, evaluated only at the grid points. Only unturned
templates are rasterised: a turned one is tested as its policy's unturned one
on the map turned by the same quarter turns (the same cell set,
:func:`~ballbotnav.library.footprint.quarter_turn_anchors`). The rasterisations
are memoised per resolution, grid phase and template in a
:class:`~ballbotnav.library.footprint.Footprints` (one per rung in a
:class:`~ballbotnav.library.footprint.ScaledFootprints` for a palette at
several scales), which callers may keep and pass again.

**Coverage refinement.** Coverage (:mod:`~ballbotnav.library.coverage`) is
estimated on one seeded sample set. While it is below the target, the grid
spacing is halved (policies still move by multiples of ``d``; the new grid
points are the offsets ``h / 2``) and only the new points are tested, up to
``max_iterations`` grids. Instances of a coarser grid stay in the finer one,
so coverage never decreases.
"""

from __future__ import annotations

import dataclasses
import math
from functools import cached_property

import numpy as np

from ballbotnav.library.coverage import StartIndex, StartKinds
from ballbotnav.library.scales import ScaledPalette
from ballbotnav.library.templates import TURNS, IntArray, PaletteTemplates
from ballbotnav.maps.occupancy import OccupancyMap
from ballbotnav.policies.ellipsoid import Ellipsoid
from ballbotnav.policies.policy import Policy, PolicySet
from ballbotnav.types import FloatArray, frozen_array

TASK = "instantiate"
"""Progress task name."""


MAX_GRID_POINTS = 4_000_000
"""Most points of one instantiation grid (each is tested for every policy and heading)."""

LATTICE_RTOL = 1e-6
"""Largest distance of a library origin from its grid point, in grid steps."""

HEADING_ATOL = 1e-9
"""Largest distance (rad) of a heading from a multiple of 90°."""

INFLATED_RADIUS_ATOL_M = 1e-9
"""A library's stored inflated map serves a footprint radius this close to its own (m)."""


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
    inflated_map : OccupancyMap or None
        The map inflated by the footprint that the instances were tested on
        (its ``inflation_radius_m`` is the footprint radius), so that planning
        and runs on this library need not inflate the map again; None when
        not known (a library built by hand or read from an older artifact).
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
    inflated_map: OccupancyMap | None = dataclasses.field(default=None, repr=False)

    def __post_init__(self) -> None:
        if self.scales is not None and self.scales.policies is not self.policies:
            raise ValueError("library scales were made for another palette")
        templates = self.templates
        if templates is None:
            templates = self.scales.templates() if self.scales is not None else PaletteTemplates.from_policies(self.policies)
        if templates.names != self.policies.names:
            raise ValueError("library templates were made from another palette")
        object.__setattr__(self, "templates", templates)
        policy = frozen_array(self.policy, np.int64, shape=(None,), name="library policy")
        count = policy.size
        turns = frozen_array(self.turns, np.int64, shape=(count,), name="library turns")
        origin = frozen_array(self.origin, shape=(count, 2), name="library origin")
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

    def footprint_map(self, occupancy: OccupancyMap, radius_m: float) -> OccupancyMap:
        """``occupancy`` inflated by a footprint radius: :attr:`inflated_map` when it is that map at that radius
        (within :data:`INFLATED_RADIUS_ATOL_M`), else inflated now (a map that already carries some inflation is
        grown by the rest only)."""
        stored = self.inflated_map
        if (
            stored is not None
            and stored.occupied.shape == occupancy.occupied.shape
            and stored.sha256 == occupancy.sha256
            and abs(stored.inflation_radius_m - float(radius_m)) <= INFLATED_RADIUS_ATOL_M
        ):
            return stored
        return occupancy.inflated_to(float(radius_m))

    @property
    def smallest_outer_reach_m(self) -> float:
        """Position radius (m) of the smallest instance's outer trim domain: its scale times the outer ratio (0 if empty).

        An instance is placed only where its swept outer domain keeps the
        footprint clear, so none is centred nearer than this to the
        footprint-inflated obstacles.
        """
        if len(self) == 0:
            return 0.0
        return float(np.min(self.scale_m)) * float(self.policies.outer_ratio)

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
        """A :class:`~ballbotnav.library.coverage.StartIndex` of all instances."""
        return StartIndex.build(
            StartKinds.from_templates(self.templates), self.template, self.lattice, self.grid_spacing_m
        )
