"""Reading and writing ``library`` and ``graph`` artifacts (docs/artifacts.md).

A ``library`` artifact is self-contained: besides the instances it holds the
palette's policy set (same layout as ``verified.h5``), so the graph, the
planner and the supervisor need nothing else to rebuild every placed policy.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ballbotnav.artifacts import fields
from ballbotnav.artifacts.policy_set_io import read_policy_set, write_policy_set
from ballbotnav.artifacts.store import (
    Artifact,
    InputRecord,
    open_artifact,
    write_artifact,
)
from ballbotnav.artifacts.validate import (
    refuse_output,
    require_fresh_inputs,
    upstream_path,
)
from ballbotnav.errors import ArtifactError
from ballbotnav.graph.policy_graph import JunctionGraph, PolicyGraph
from ballbotnav.library.instances import IterationReport, Library
from ballbotnav.library.scales import SCALE_RTOL, ScaledPalette
from ballbotnav.maps.occupancy import OccupancyMap
from ballbotnav.types import POSITION_COLUMNS

_GRAPH_WEIGHTS = ("node_duration_s", "node_length_m")
"""The per-node edge weights of a graph (finite, >= 0: Dijkstra's precondition)."""
_HISTORY_COLUMNS = ("iteration", "grid_spacing_m", "grid_points", "tested", "instances", "coverage", "seconds")


def save_library(
    path: str | Path,
    library: Library,
    occupancy: OccupancyMap,
    *,
    config_yaml: str,
    inputs: Sequence[InputRecord] = (),
) -> None:
    """Write a :class:`Library` (with its palette and its map) as a ``library`` artifact, atomically."""
    with write_artifact(path, "library", config_yaml=config_yaml, inputs=inputs) as out:
        write_policy_set(out, library.base_palette)
        if library.scales is not None:
            out.dataset("palette_scale_m", np.asarray(library.scales.scales_m), units="m")
        out.attrs("map", resolution_m=occupancy.resolution_m, origin_xy=list(occupancy.origin_xy), source=occupancy.source, sha256=occupancy.sha256)
        out.dataset("map/occupied", occupancy.occupied.astype(np.uint8), units="1 (row 0 = lowest y)", compress=True)
        inflated = library.inflated_map
        if inflated is not None and inflated.occupied.shape == occupancy.occupied.shape:
            out.attrs("map", inflation_radius_m=inflated.inflation_radius_m)
            out.dataset("map/inflated", inflated.occupied.astype(np.uint8), units="1 (row 0 = lowest y)", compress=True)
        out.attrs(
            map_sha256=library.map_sha256,
            grid_spacing_m=library.grid_spacing_m,
            coverage=library.coverage,
            iterations=library.iterations,
        )
        out.dataset("palette", np.array(library.base_palette.names, dtype=object), units="1")
        out.dataset("policy", library.base_policy, units="index")
        out.dataset("scale_m", library.scale_m, units="m")
        out.dataset("turns", library.turns, units="quarter turns")
        out.dataset("origin", library.origin, units="m", columns=("x", "y"))
        out.dataset("heading", library.heading, units="rad")
        out.dataset("duration_s", library.duration_s, units="s")
        out.dataset("start_center", library.start_center, units="m, m, m/s, m/s", columns=POSITION_COLUMNS)
        out.dataset("goal_center", library.goal_center, units="m, m, m/s, m/s", columns=POSITION_COLUMNS)
        history = np.array([[getattr(h, c) for c in _HISTORY_COLUMNS] for h in library.history], dtype=float)
        out.dataset(
            "history",
            history.reshape(-1, len(_HISTORY_COLUMNS)),
            units="1, m, 1, 1, 1, 1, s",
            columns=_HISTORY_COLUMNS,
        )


@fields.reader
def read_library(artifact: Artifact) -> Library:
    """The :class:`Library` stored in an open ``library`` artifact."""
    policies = read_policy_set(artifact)
    palette = tuple(str(name) for name in artifact.read("palette"))
    if palette != policies.names:
        raise ArtifactError(f"{artifact.path}: 'palette' does not list the stored policies in order")
    policy = artifact.read("policy")
    scales = None
    try:
        if "palette_scale_m" in artifact.members("/"):
            rungs = fields.finite(artifact.path, "palette_scale_m", artifact.read("palette_scale_m"))
            scales = ScaledPalette.build(policies, rungs)
            if len(scales.scales_m) != rungs.size:
                raise ValueError("'palette_scale_m' lists a rung twice")
            policy = scales.index(policy, artifact.read("scale_m"))
            policies = scales.policies
        elif "scale_m" in artifact.members("/"):
            scale = artifact.read("scale_m")
            if not np.allclose(scale, policies.domain_scale_m, rtol=SCALE_RTOL, atol=0.0):
                raise ValueError(f"'scale_m' differs from the palette's domain_scale_m = {policies.domain_scale_m:g} m")
    except ArtifactError:
        raise
    except ValueError as exc:
        raise ArtifactError(f"{artifact.path}: {exc}") from None
    history = tuple(
        IterationReport(
            iteration=int(row[0]),
            grid_spacing_m=float(row[1]),
            grid_points=int(row[2]),
            tested=int(row[3]),
            instances=int(row[4]),
            coverage=float(row[5]),
            seconds=float(row[6]),
        )
        for row in artifact.read("history")
    )
    try:
        return Library(
            policies=policies,
            policy=policy,
            turns=artifact.read("turns"),
            origin=artifact.read("origin"),
            grid_spacing_m=float(artifact.attr("/", "grid_spacing_m")),
            map_sha256=str(artifact.attr("/", "map_sha256")),
            coverage=float(artifact.attr("/", "coverage")),
            iterations=int(artifact.attr("/", "iterations")),
            history=history,
            scales=scales,
            inflated_map=read_inflated_map(artifact),
        )
    except ArtifactError:
        raise
    except ValueError as exc:
        raise ArtifactError(f"{artifact.path}: {exc}") from None


@fields.reader
def read_library_map(artifact: Artifact) -> OccupancyMap:
    """The (uninflated) map a library was instantiated on, as stored in it."""
    attrs = artifact.attrs("map")
    try:
        occupancy = OccupancyMap.from_array(
            artifact.read("map/occupied").astype(bool),
            float(attrs["resolution_m"]),
            tuple(float(v) for v in attrs["origin_xy"]),  # type: ignore[arg-type]
            source=str(attrs.get("source", "")),
        )
    except ArtifactError:
        raise
    except (KeyError, ValueError) as exc:
        raise ArtifactError(f"{artifact.path}: stored map is unusable: {exc}") from None
    return dataclasses.replace(occupancy, sha256=str(attrs.get("sha256", occupancy.sha256)))


@fields.reader
def read_inflated_map(artifact: Artifact) -> OccupancyMap | None:
    """The map inflated by the footprint that the library's instances were tested on; None if not stored.

    It must have the stored map's grid and contain every obstacle of it
    (inflating never frees a cell), else the artifact is refused.
    """
    if "inflated" not in artifact.members("map"):
        return None
    occupied = artifact.read("map/occupied").astype(bool)
    inflated = artifact.read("map/inflated").astype(bool)
    attrs = artifact.attrs("map")
    radius = float(artifact.attr("map", "inflation_radius_m"))
    if inflated.shape != occupied.shape:
        raise ArtifactError(
            f"{artifact.path}: map/inflated is {inflated.shape[0]}×{inflated.shape[1]} cells but map/occupied is "
            f"{occupied.shape[0]}×{occupied.shape[1]}"
        )
    if np.any(occupied & ~inflated):
        raise ArtifactError(f"{artifact.path}: map/inflated frees cells that map/occupied blocks")
    if not (np.isfinite(radius) and radius >= 0.0):
        raise ArtifactError(f"{artifact.path}: map attribute inflation_radius_m must be finite and >= 0, got {radius}")
    # the stored map's identity, as read_library_map gives it (no second hash of the grid when it is recorded)
    sha256 = str(attrs["sha256"]) if "sha256" in attrs else read_library_map(artifact).sha256
    return OccupancyMap(
        occupied=inflated,
        resolution_m=float(attrs["resolution_m"]),
        origin_xy=tuple(float(v) for v in attrs["origin_xy"]),  # type: ignore[arg-type]
        sha256=sha256,
        source=str(attrs.get("source", "")),
        inflation_radius_m=radius,
    )


def save_graph(
    path: str | Path, graph: PolicyGraph | JunctionGraph, *, config_yaml: str, inputs: Sequence[InputRecord] = ()
) -> None:
    """Write a :class:`PolicyGraph` or a :class:`JunctionGraph` as a ``graph`` artifact, atomically.

    A junction graph is stored with ``form = "junction"``: its CSR over the
    instances and the junction states, and the states' and template
    successors' arrays (docs/artifacts.md).
    """
    junction = graph if isinstance(graph, JunctionGraph) else None
    if junction is not None:
        graph = junction.graph
    with write_artifact(path, "graph", config_yaml=config_yaml, inputs=inputs) as out:
        if junction is None:
            out.attrs(relation=graph.relation, nodes=graph.nodes, edges=graph.edges, form="explicit")
        else:
            out.attrs(
                relation=graph.relation, nodes=junction.instances, edges=graph.edges, form="junction",
                states=junction.states, member_states=junction.member_states,
            )
            out.dataset("state_class", junction.state_class, units="index", compress=True)
            out.dataset("state_member", junction.state_member, units="index", compress=True)
            out.dataset("successor_template", junction.successor_template, units="index")
            out.dataset("successor_class", junction.successor_class, units="index")
            out.dataset("successor_offset", junction.successor_offset, units="grid steps")
        out.dataset("indptr", graph.indptr, units="index", compress=True)
        out.dataset("indices", graph.indices, units="index", compress=True)
        out.dataset("node_duration_s", graph.node_duration_s, units="s")
        out.dataset("node_length_m", graph.node_length_m, units="m")


MAX_EXPANDED_EDGES = 50_000_000
"""Most explicit edges a junction-form graph is expanded to for readers that need every edge."""


@fields.reader
def read_graph(artifact: Artifact) -> PolicyGraph:
    """The explicit :class:`PolicyGraph` stored in an open ``graph`` artifact.

    A junction-form graph is expanded (:meth:`JunctionGraph.explicit`) when
    it has at most :data:`MAX_EXPANDED_EDGES` explicit edges, refused
    (ArtifactError) beyond.
    """
    graph = read_planning_graph(artifact)
    if isinstance(graph, PolicyGraph):
        return graph
    edges = graph.explicit_edge_count()
    if edges > MAX_EXPANDED_EDGES:
        raise ArtifactError(
            f"{artifact.path}: the junction graph expands to {edges} edges, more than {MAX_EXPANDED_EDGES}; "
            "plan on it directly (ballbotnav plan), or export a smaller library"
        )
    return graph.explicit()


@fields.reader
def read_planning_graph(artifact: Artifact) -> PolicyGraph | JunctionGraph:
    """The graph of an open ``graph`` artifact in its stored form (a junction graph stays one)."""
    path = artifact.path
    if str(artifact.attrs("/").get("form", "explicit")) == "junction":
        try:
            return JunctionGraph(
                graph=_read_csr(artifact),
                instances=int(artifact.attr("/", "nodes")),
                state_class=artifact.read("state_class").astype(np.int64),
                state_member=artifact.read("state_member").astype(np.int64),
                successor_template=artifact.read("successor_template").astype(np.int64),
                successor_class=artifact.read("successor_class").astype(np.int64),
                successor_offset=artifact.read("successor_offset").astype(np.int64).reshape(-1, 2),
                member_states=int(artifact.attr("/", "member_states")),
            )
        except (KeyError, ValueError) as exc:
            raise ArtifactError(f"{path}: {exc}") from None
    return _read_csr(artifact)


def _read_csr(artifact: Artifact) -> PolicyGraph:
    path = artifact.path
    weights = {name: fields.finite(path, name, artifact.read(name), minimum=0.0) for name in _GRAPH_WEIGHTS}
    try:
        return PolicyGraph(
            indptr=artifact.read("indptr"),
            indices=artifact.read("indices"),
            relation=str(artifact.attr("/", "relation")),  # type: ignore[arg-type]
            **weights,
        )
    except ArtifactError:
        raise
    except ValueError as exc:
        raise ArtifactError(f"{artifact.path}: {exc}") from None


def check_graph_fits(graph: PolicyGraph | JunctionGraph, graph_path: Path, library: Library, library_path: Path) -> None:
    """Refuse a graph whose node count is not its library's instance count (ArtifactError)."""
    fields.same_count(graph_path, "nodes", graph.nodes, library_path, "instances", len(library))


def load_library(path: str | Path, *, sha256: str | None = None) -> tuple[Library, OccupancyMap, Artifact]:
    """Open, validate (kind, freshness) and read a ``library`` artifact and its map.

    ``sha256``: the file's hash if the caller has just computed it (see :func:`open_artifact`).
    """
    with open_artifact(path, "library", sha256=sha256) as artifact:
        require_fresh_inputs(artifact)
        return read_library(artifact), read_library_map(artifact), artifact


def load_graph(path: str | Path, *, junction: bool = False) -> tuple[PolicyGraph | JunctionGraph, Artifact]:
    """Open, validate (kind, freshness) and read a ``graph`` artifact (``junction``: keep a junction form as is)."""
    graph, artifact, _ = _load_graph(path, junction)
    return graph, artifact


def _load_graph(path: str | Path, junction: bool) -> tuple[PolicyGraph | JunctionGraph, Artifact, dict[Path, str]]:
    with open_artifact(path, "graph") as artifact:
        hashes = require_fresh_inputs(artifact)
        return (read_planning_graph(artifact) if junction else read_graph(artifact)), artifact, hashes


@dataclasses.dataclass(frozen=True, eq=False)
class PlanningInputs:
    """A graph and the library it was built from (with its map), checked against each other."""

    graph: PolicyGraph | JunctionGraph
    graph_artifact: Artifact
    library: Library
    occupancy: OccupancyMap
    library_artifact: Artifact


def load_graph_and_library(
    graph_path: str | Path, *, output: Path | None = None, junction: bool = False
) -> PlanningInputs:
    """Open, validate and read a graph and its library; their node counts must agree.

    Parameters
    ----------
    graph_path
        The ``graph`` artifact; its library is found through its provenance.
    output
        A file the caller is about to write: refused (ArtifactError) if it is
        either artifact or an input they record.
    junction
        Keep a junction-form graph as it is (the planner runs on it); else it
        is expanded to its explicit edges (see :func:`read_graph`).
    """
    graph, graph_artifact, hashes = _load_graph(graph_path, junction)
    refuse_output(output, graph_artifact)
    library_path = upstream_path(graph_artifact, "library")
    library, occupancy, library_artifact = load_library(library_path, sha256=hashes.get(library_path))
    refuse_output(output, library_artifact)
    check_graph_fits(graph, graph_artifact.path, library, library_artifact.path)
    return PlanningInputs(graph, graph_artifact, library, occupancy, library_artifact)

