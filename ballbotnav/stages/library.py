"""Stages ``instantiate`` and ``graph``: the library over a map, and its prepares graph."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ballbotnav.artifacts import Artifact, refuse_output
from ballbotnav.artifacts.library_io import load_library, save_graph, save_library
from ballbotnav.artifacts.policies_io import load_verified
from ballbotnav.errors import MapError
from ballbotnav.graph.build import PolicyGraph, build_graph, write_graphml
from ballbotnav.graph.junction import build_junction_graph
from ballbotnav.graph.policy_graph import JunctionGraph
from ballbotnav.library.instances import Library
from ballbotnav.library.instantiation import instantiate
from ballbotnav.library.scales import ScaledPalette
from ballbotnav.maps.cleaning import SpeckReport, free_unknown_specks
from ballbotnav.maps.occupancy import OccupancyMap
from ballbotnav.maps.ros_map import YAML_SUFFIXES, load_map, read_map_metadata
from ballbotnav.policies.policy import PolicySet
from ballbotnav.stages.pipeline import (
    StageOutcome,
    Summary,
    run_stage,
    upstream,
    with_recorded_model,
)
from ballbotnav.stages.settings import Config
from ballbotnav.tables import table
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
    client: Any = None,
) -> Library:
    """Tile the verified palette over the map: every grid point, four headings, collision-free domains only.

    ``ladder``: the verified rungs (m) recorded by ``verify`` (see :func:`palette_to_tile`);
    ``client``: a ``distributed.Client`` to test the map's tiles on.
    """
    palette = palette_to_tile(config, policies, ladder)
    return instantiate(palette, occupancy, config.instantiate, config.model, progress=progress, client=client)


def run_graph(config: Config, library: Library) -> PolicyGraph | JunctionGraph:
    """The gracefully-prepares (or plain prepares) graph over the library's instances, in ``graph.form``."""
    if config.graph.form == "junction":
        return build_junction_graph(library, config.graph)
    return build_graph(library, config.graph)


def write_library(
    verified: Path,
    map_path: Path,
    config: Config,
    output: Path,
    progress: ProgressCallback | None = None,
    *,
    resolution_m: float | None = None,
    config_path: Path | None = None,
    occupancy: OccupancyMap | None = None,
    client: Any = None,
) -> StageOutcome[Library]:
    """Tile a ``verified`` artifact's palette over a map (:func:`run_instantiate`) and save the library.

    The model (and so the footprint) is the one the policies were verified
    for; a config file (``config_path``) that gives another one is refused.
    ``occupancy``: the map already read from ``map_path`` (else it is read here);
    ``client``: a ``distributed.Client`` to test the map's tiles on.

    Raises
    ------
    ArtifactError
        If the input cannot be read or ``output`` is the input or cannot be written.
    MapError
        If the map cannot be read.
    ConfigError
        If the config file's model differs from the verified one.
    """
    source = upstream(verified, _verified_palette, output=output)
    occupancy = read_map(map_path, resolution_m) if occupancy is None else occupancy
    config = with_recorded_model(config, source, config_path=config_path, made="the policies were verified for")
    occupancy, specks = free_unknown_specks(occupancy, config.instantiate.unknown_specks_max_m2)
    policies, ladder = source.value
    return run_stage(
        config=config,
        sections=INSTANTIATE_SECTIONS,
        output=output,
        inputs=(source,),
        make=lambda: run_instantiate(config, policies, occupancy, progress, ladder=ladder, client=client),
        save=lambda path, library, **provenance: save_library(path, library, occupancy, **provenance),
        describe=lambda library, seconds: summarise_library(library, map_path, seconds, output, specks),
    )


def _verified_palette(path: Path) -> tuple[tuple[PolicySet, tuple[float, ...]], Artifact]:
    policies, ladder, artifact = load_verified(path)
    return (policies, ladder), artifact


def summarise_library(
    library: Library, map_path: Path, seconds: float, output: Path, specks: SpeckReport | None = None
) -> Summary:
    """The stage summary: one row per instantiation grid, then instances per scale and coverage.

    ``specks``: what was done to the map's unknown specks (a line when some were freed or kept).
    """
    history = library.history
    rows = [[h.iteration, h.grid_spacing_m, h.grid_points, h.tested, h.instances, h.coverage, h.seconds] for h in history]
    text = table(["grid", "spacing [m]", "points", "tested", "instances", "coverage", "time [s]"], rows)
    rungs = library.scales.scales_m if library.scales is not None else (library.policies.domain_scale_m,)
    per_rung = [int(np.count_nonzero(np.isclose(library.scale_m, r))) for r in rungs]
    text += (
        f"\n\n{len(library)} instances of {len(library.base_palette)} policies at {len(rungs)} scale(s) on "
        f"{map_path}, coverage {library.coverage:.1%}, {seconds:.2f} s -> {output}"
    )
    if len(rungs) > 1:
        text += "\ninstances per scale: " + ", ".join(f"{r:.3f} m: {n}" for r, n in zip(rungs, per_rung))
    if specks is not None and specks.freed:
        text += (f"\nmap: {specks.freed} unknown speck(s) inside free space ({specks.freed_cells} cells) taken as "
                 "free (instantiate.unknown_specks_max_m2)")
    if specks is not None and specks.kept_enclosed:
        text += (f"\nmap: {specks.kept_enclosed} unknown patch(es) inside free space larger than "
                 f"instantiate.unknown_specks_max_m2 kept as obstacles (largest {specks.largest_kept_m2:.3g} m^2)")
    fields = {
        "output": str(output),
        "map": str(map_path),
        "map_sha256": library.map_sha256,
        "instances": len(library),
        "palette": len(library.base_palette),
        "scales_m": [{"scale_m": r, "instances": n} for r, n in zip(rungs, per_rung)],
        "coverage": library.coverage,
        "iterations": [
            {"spacing_m": h.grid_spacing_m, "instances": h.instances, "coverage": h.coverage, "seconds": h.seconds}
            for h in history
        ],
        "seconds": round(seconds, 4),
    }
    if specks is not None:
        fields["unknown_specks"] = dataclasses.asdict(specks)
    return Summary(fields=fields, text=text, headline=f"{len(library)} instances, coverage {library.coverage:.1%}")


def write_graph(
    library: Path, config: Config, output: Path, *, graphml: Path | None = None
) -> StageOutcome[PolicyGraph | JunctionGraph]:
    """Link a ``library`` artifact's instances (:func:`run_graph`) and save the graph; GraphML too on request.

    Raises
    ------
    ArtifactError
        If the input cannot be read, or ``output`` or ``graphml`` is the input or cannot be written.
    """
    source = upstream(library, _library_alone, output=output)
    if graphml is not None:
        refuse_output(graphml, source.artifact)

    def save(path: Path, graph: PolicyGraph | JunctionGraph, **provenance: object) -> None:
        save_graph(path, graph, **provenance)
        if graphml is not None:
            write_graphml(graph, source.value, graphml)

    return run_stage(
        config=config,
        sections=GRAPH_SECTIONS,
        output=output,
        inputs=(source,),
        make=lambda: run_graph(config, source.value),
        save=save,
        describe=lambda graph, seconds: summarise_graph(graph, seconds, output, graphml),
    )


def _library_alone(path: Path) -> tuple[Library, Artifact]:
    library, _, artifact = load_library(path)
    return library, artifact


def summarise_graph(graph: PolicyGraph | JunctionGraph, seconds: float, output: Path, graphml: Path | None) -> Summary:
    """The stage summary: nodes, edges (of the relation; a junction graph's counted, not expanded) and how
    many nodes have a successor; for a junction graph also its states and the edges it stores."""
    csr = graph.graph if isinstance(graph, JunctionGraph) else graph
    sources = int((csr.indptr[1 : graph.nodes + 1] > csr.indptr[: graph.nodes]).sum())
    junction = isinstance(graph, JunctionGraph)
    edges = graph.explicit_edge_count() if junction else graph.edges
    fields = {
        "output": str(output),
        "relation": graph.relation,
        "form": "junction" if junction else "explicit",
        "nodes": graph.nodes,
        "edges": edges,
        "stored_edges": graph.edges,
        "states": graph.states if junction else 0,
        "nodes_with_successors": sources,
        "graphml": None if graphml is None else str(graphml),
        "seconds": round(seconds, 4),
    }
    stored = f", stored through {graph.states} junction states as {graph.edges}" if junction else ""
    text = (
        f"{graph.relation} graph: {graph.nodes} nodes, {edges} edges{stored} "
        f"({sources} nodes with a successor), built in {seconds:.3f} s -> {output}"
    )
    if graphml is not None:
        text += f" (GraphML: {graphml})"
    return Summary(fields=fields, text=text, headline=f"{graph.nodes} nodes, {edges} edges")
