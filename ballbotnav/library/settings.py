"""The ``instantiate`` config section, apart from the instantiation.

This module imports nothing heavier than numpy, so the whole configuration
(:mod:`ballbotnav.stages.settings`) loads quickly; the modules that do the
work read these classes from here.
"""

from __future__ import annotations

import dataclasses
from typing import Literal

from ballbotnav.config import MAX_COVERAGE_SAMPLES, MAX_WORKERS, setting

MAX_INSTANCE_BUDGET = 1_000_000_000
"""Largest ``refined_instance_budget`` accepted."""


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
    unknown_specks_max_m2: float = setting(
        0.01, unit="m^2", ge=0.0,
        doc="unknown patches of at most this area that touch no occupied cell and not the map's edge (specks "
        "inside observed free space, common in SLAM maps) are free; larger ones, and unknown cells next to walls "
        "or at the edge, stay obstacles; 0: every unknown cell is an obstacle",
    )
    scales: Literal["ladder", "verified"] = setting(
        "ladder",
        doc="trim-domain scales tiled: ladder = every rung of the verified scale ladder (when verify recorded one), "
        "verified = only the scale the policies were verified at",
    )
    refine_within_m: float | None = setting(
        None, unit="m", ge=0.0,
        doc="on a refinement grid, test only the new points this close to an obstacle of the inflated map (large "
        "maps: open space keeps the first grid's large domains); absent: every new point",
    )
    margin_within_m: float | None = setting(
        0.2, unit="m", ge=0.0,
        doc="after the last grid (once the grids reach d/4), margin grids of half the spacing of the one before, "
        "at the points this close to an obstacle of the inflated map, for the rest trims and the rest-to-rest moves "
        "of one step of each (bridges onto the grid above) only, for as long as the palette has such bridges "
        "(default palette: d/8 and d/16); absent: no margin grids",
    )
    refined_instance_budget: int = setting(
        2_000_000, ge=0, le=MAX_INSTANCE_BUDGET,
        doc="on a refinement grid, rungs larger than its spacing are tiled, smallest first, only while the library "
        "stays within this many instances (rungs up to the spacing always are)",
    )
    workers: int = setting(
        1, ge=1, le=MAX_WORKERS,
        doc="local worker processes testing each grid's points in map tiles (1: untiled, in this process); the "
        "library is the same either way",
    )
    tile_m: float = setting(
        20.0, unit="m", gt=0.0,
        doc="side of a map tile when the points are tested on workers (--workers, --scheduler)",
    )
