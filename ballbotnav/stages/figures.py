"""Stage ``plot``: the figure of an artifact, chosen by its kind (and ``--kind``)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ballbotnav.artifacts import open_artifact
from ballbotnav.artifacts.library_io import read_library, read_library_map, read_planning_graph
from ballbotnav.artifacts.policies_io import read_policy_set
from ballbotnav.artifacts.primitives_io import read_primitives
from ballbotnav.artifacts.run_io import read_run
from ballbotnav.artifacts.tree_io import read_tree, upstream_path
from ballbotnav.errors import ArtifactError, ConfigError, CorruptArtifactError

KINDS: dict[str, tuple[str, ...]] = {
    "primitives": ("primitives", "families"),
    "policies": ("domains",),
    "verified": ("domains",),
    "library": ("library",),
    "graph": ("graph", "library"),
    "tree": ("tree",),
    "run": ("run", "angles", "animation"),
}
"""Figure kinds available for each artifact kind; the first is the default."""

ANIMATION_SUFFIXES = (".gif", ".mp4")


def default_kind(artifact_kind: str, output: Path) -> str:
    """The figure kind drawn when none is asked for (an animation for a .gif/.mp4 run output)."""
    if artifact_kind == "run" and output.suffix.lower() in ANIMATION_SUFFIXES:
        return "animation"
    return KINDS[artifact_kind][0]


def figure_of(path: Path, output: Path, kind: str | None = None, policy: str | None = None) -> Path:
    """Draw the figure of an artifact and save it to ``output`` (format by suffix); returns ``output``.

    Raises
    ------
    ConfigError
        If the figure kind does not fit the artifact, or the policy name is unknown.
    ArtifactError
        If the artifact (or an upstream one it needs) cannot be read.
    """
    from ballbotnav import plotting

    with open_artifact(path) as artifact:
        chosen = kind or default_kind(artifact.kind, output)
        if chosen not in KINDS[artifact.kind]:
            raise ConfigError(
                f"--kind {chosen}: a {artifact.kind} artifact draws {', '.join(KINDS[artifact.kind])}"
            )
        if chosen == "animation":
            run = read_run(artifact)
            library, occupancy = run_context(artifact)
            return plotting.save_animation(plotting.animate_run(run, library, occupancy), output)
        figure = _figure(plotting, artifact, chosen, policy)
    return plotting.save_figure(figure, output)


def _figure(plotting: Any, artifact: Any, kind: str, policy: str | None) -> Any:
    if kind == "primitives":
        return plotting.plot_primitives(read_primitives(artifact))
    if kind == "families":
        return plotting.plot_primitive_families(read_primitives(artifact))
    if kind == "domains":
        policies = read_policy_set(artifact)
        name = policy or next((n for n in ("turn_left_fast", "move_knight_x") if n in policies), policies.names[-1])
        if name not in policies:
            raise ConfigError(f"--policy {name}: no such policy (have: {', '.join(policies.names)})")
        return plotting.plot_policy_domains(policies[name])
    if kind == "library":
        source = artifact if artifact.kind == "library" else open_artifact(upstream_path(artifact, "library"))
        try:
            return plotting.plot_library(read_library(source), read_library_map(source))
        finally:
            if source is not artifact:
                source.close()
    if kind == "graph":
        with open_artifact(upstream_path(artifact, "library"), "library") as library_artifact:
            library, occupancy = read_library(library_artifact), read_library_map(library_artifact)
        return plotting.plot_graph(read_planning_graph(artifact), library, occupancy)
    if kind == "tree":
        tree = read_tree(artifact)
        with open_artifact(upstream_path(artifact, "graph"), "graph") as graph:
            with open_artifact(upstream_path(graph, "library"), "library") as library_artifact:
                library, occupancy = read_library(library_artifact), read_library_map(library_artifact)
        return plotting.plot_tree(tree, library, occupancy)
    run = read_run(artifact)
    if kind == "angles":
        return plotting.plot_body_angles(run)
    library, occupancy = run_context(artifact)
    tree = _run_tree(artifact) if library is not None else None
    return plotting.plot_run(run, library, occupancy, tree=tree)


def _run_tree(artifact: Any) -> Any:
    """The tree a point-point run followed (for the route it planned before an obstacle), None if gone."""
    try:
        with open_artifact(upstream_path(artifact, "tree"), "tree") as tree:
            return read_tree(tree)
    except ArtifactError:
        return None


def run_context(artifact: Any) -> tuple[Any, Any]:
    """The library and map a run was made on, found up its provenance chain (None if gone)."""
    try:
        location = upstream_path(artifact, "tree")
        with open_artifact(location, "tree") as tree:
            location = upstream_path(tree, "graph")
    except CorruptArtifactError:  # a surveillance run records its graph directly
        try:
            location = upstream_path(artifact, "graph")
        except CorruptArtifactError:
            return None, None
    with open_artifact(location, "graph") as graph, open_artifact(upstream_path(graph, "library"), "library") as lib:
        return read_library(lib), read_library_map(lib)
