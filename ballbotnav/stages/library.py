"""Stages ``instantiate`` and ``graph``: the library over a map, and its prepares graph."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from pathlib import Path

from ballbotnav.errors import ConfigError, MapError
from ballbotnav.navigation.graph import PolicyGraph, build_graph
from ballbotnav.navigation.instantiation import instantiate
from ballbotnav.navigation.junction_graph import build_junction_graph
from ballbotnav.navigation.library import Library
from ballbotnav.navigation.maps import YAML_SUFFIXES, load_map, read_map_metadata
from ballbotnav.navigation.occupancy import OccupancyMap
from ballbotnav.navigation.policy_graph import JunctionGraph
from ballbotnav.navigation.scales import ScaledPalette
from ballbotnav.policies.policy import PolicySet
from ballbotnav.stages.settings import Config
from ballbotnav.types import ProgressCallback

INSTANTIATE_SECTIONS = ("model", "instantiate")
GRAPH_SECTIONS = ("graph",)


def read_map(path: str | Path, resolution_m: float | None = None) -> OccupancyMap:
    """A ROS map_server YAML map, or a bare image with its resolution (m/pixel).

    Raises
    ------
    MapError
        On a missing, malformed or unusable map (one line naming the file and the problem).
    """
    return load_map(path, resolution_m=resolution_m)


def map_files(path: Path) -> tuple[Path, ...]:
    """The files a map consists of: the YAML file and the image it names, or the bare image.

    A YAML file that cannot be read gives just itself (loading it reports the problem).
    """
    if path.suffix.lower() not in YAML_SUFFIXES:
        return (path,)
    try:
        return (path, read_map_metadata(path).image)
    except MapError:
        return (path,)


def with_design_model(user: Config, design: Config, *, source: Path | None) -> Config:
    """The user's config with the robot the policies were verified for (the footprint comes from it)."""
    if source is not None and user.model != design.model:
        raise ConfigError(
            f"{source}: section 'model' differs from the one the policies were verified for; "
            "re-run the pipeline from design-primitives with this config"
        )
    return dataclasses.replace(user, model=design.model)


def palette_to_tile(config: Config, policies: PolicySet, ladder: Sequence[float] = ()) -> PolicySet | ScaledPalette:
    """The verified palette, at every verified rung of ``ladder`` when ``instantiate.scales`` is ``ladder``.

    The scale the policies were verified at is always one of the rungs.
    """
    if config.instantiate.scales != "ladder" or not ladder:
        return policies
    scales = ScaledPalette.build(policies, (*ladder, policies.domain_scale_m))
    return policies if scales.rungs == 1 else scales


def run_instantiate(
    config: Config,
    policies: PolicySet,
    occupancy: OccupancyMap,
    progress: ProgressCallback | None = None,
    *,
    ladder: Sequence[float] = (),
) -> Library:
    """Tile the verified palette over the map: every grid point, four headings, collision-free domains only.

    ``ladder``: the verified rungs (m) recorded by ``verify`` (see :func:`palette_to_tile`).
    """
    palette = palette_to_tile(config, policies, ladder)
    return instantiate(palette, occupancy, config.instantiate, config.model, progress=progress)


def run_graph(config: Config, library: Library) -> PolicyGraph | JunctionGraph:
    """The gracefully-prepares (or plain prepares) graph over the library's instances, in ``graph.form``."""
    if config.graph.form == "junction":
        return build_junction_graph(library, config.graph)
    return build_graph(library, config.graph)
