"""The ``inspect`` and ``check`` stages: describe and audit artifacts.

Both open the artifact through the artifact layer, so an unreadable file (empty,
random bytes, truncated, not a ballbotnav artifact, of a newer schema) raises an
:class:`~ballbotnav.errors.ArtifactError` — a user error. A readable artifact
with problems yields one line per problem from :func:`check_artifact`.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import scipy.sparse

from ballbotnav.artifacts import (
    Artifact,
    open_artifact,
    provenance_problems,
    structure_problems,
)
from ballbotnav.artifacts.library_io import read_library, read_library_map, read_planning_graph
from ballbotnav.artifacts.policies_io import read_policy_set, read_verification
from ballbotnav.artifacts.primitives_io import read_primitives
from ballbotnav.artifacts.run_io import read_run
from ballbotnav.artifacts.tree_io import read_tree, upstream_path
from ballbotnav.errors import ArtifactError
from ballbotnav.graph.policy_graph import JunctionGraph
from ballbotnav.stages import design_primitives, run_audit, verify
from ballbotnav.stages.settings import Config, sections_from_yaml

DeepCheck = Callable[[Artifact], list[str]]


def _deep_checks() -> dict[str, DeepCheck]:
    """Kind-specific physics and consistency checks, beyond the schema."""
    return {
        "primitives": _check_primitives,
        "policies": _check_policies,
        "verified": _check_verified,
        "library": _check_library,
        "run": _check_run,
        "graph": _check_graph,
        "tree": _check_tree,
    }


def _check_policies(artifact: Artifact) -> list[str]:
    """Every policy's arrays are finite and its shape matrices positive definite (the reader checks)."""
    read_policy_set(artifact)
    return []


def _check_library(artifact: Artifact) -> list[str]:
    """Instances, palette and stored map are usable (the readers check index ranges and values)."""
    read_library(artifact)
    read_library_map(artifact)
    return []


def _check_run(artifact: Artifact) -> list[str]:
    """A readable log with a finite, non-decreasing clock; then finite states, a known outcome, the lean
    within the tilt limit unless it fell, ordered events and valid indices."""
    run = read_run(artifact)
    if run.t.size and (not np.all(np.isfinite(run.t)) or np.any(np.diff(run.t) < 0.0)):
        return [f"{artifact.path}: 't' is not a finite, non-decreasing clock"]
    return run_audit.run_problems(artifact, _recorded_config(artifact))


def _check_graph(artifact: Artifact) -> list[str]:
    """The graph has one node per instance of the library it was built from."""
    graph = read_planning_graph(artifact)  # a junction graph as it is: a building's would not expand
    try:
        library_path = upstream_path(artifact, "library")
    except ArtifactError as exc:
        return [str(exc)]
    with open_artifact(library_path, "library") as library:
        instances = library.read("policy").size
    if graph.nodes != instances:
        return [f"{artifact.path}: {graph.nodes} nodes but its library {library_path} has {instances} instances"]
    return []


def _check_tree(artifact: Artifact) -> list[str]:
    """Every reachable node's next node is strictly closer to the goal (and, given the graph, one of its edges)."""
    tree = read_tree(artifact)
    nodes = np.flatnonzero((tree.next >= 0) & tree.reachable)
    successors = tree.next[nodes]
    closer = tree.cost_to_go[successors] < tree.cost_to_go[nodes]
    problems = [
        f"{artifact.path}: node {int(n)} points to {int(m)}, which is not closer to the goal"
        for n, m in zip(nodes[~closer][:5], successors[~closer][:5], strict=True)
    ]
    if not any(record.kind == "graph" for record in artifact.provenance.inputs):
        return problems
    try:
        graph_path = upstream_path(artifact, "graph")
    except ArtifactError:
        return problems  # a missing input is reported by the provenance check
    with open_artifact(graph_path, "graph") as source:
        graph = read_planning_graph(source)
    if graph.nodes != tree.nodes:
        return problems + [f"{artifact.path}: {tree.nodes} nodes but its graph {graph_path} has {graph.nodes}"]
    if isinstance(graph, JunctionGraph):  # edge by edge through its states, without expanding it
        on_graph = graph.has_edges(nodes, successors)
    else:
        pattern = scipy.sparse.csr_matrix(
            (np.ones(graph.indices.size, dtype=np.int8), graph.indices, graph.indptr), shape=(graph.nodes, graph.nodes)
        )
        on_graph = np.asarray(pattern[nodes, successors]).ravel() > 0 if nodes.size else np.ones(0, dtype=bool)
    return problems + [
        f"{artifact.path}: node {int(n)} points to {int(m)}, which is not one of its graph successors"
        for n, m in zip(nodes[~on_graph][:5], successors[~on_graph][:5], strict=True)
    ]


def _check_verified(artifact: Artifact) -> list[str]:
    """Re-simulate a random subset of the stored verification samples and compare outcomes."""
    config = _recorded_config(artifact)
    result = read_verification(artifact, config.verification)
    problems = [f"{artifact.path}: {line}" for line in verify.recheck(result, config)]
    failed = [r.name for r in result.reports if not r.passed]
    if failed and artifact.attr("/", "verified"):
        problems.append(f"{artifact.path}: marked verified but policies failed: {', '.join(failed)}")
    return problems


def _recorded_config(artifact: Artifact) -> Config:
    return sections_from_yaml(artifact.provenance.config_yaml, source=f"{artifact.path} (recorded config)")


def _check_primitives(artifact: Artifact) -> list[str]:
    """Re-check the palette's invariants and the unactuated rows of the 3D dynamics."""
    primitives = read_primitives(artifact)
    return [f"{artifact.path}: {line}" for line in design_primitives.audit(primitives, _recorded_config(artifact))]


def describe_artifact(path: str | Path, kind: str | None = None) -> dict[str, Any]:
    """Kind, provenance, inputs and every dataset of an artifact, as plain data.

    Parameters
    ----------
    path
        The artifact.
    kind
        Refuse other kinds (``WrongKindError``) if given.
    """
    with open_artifact(path, kind) as artifact:
        provenance = artifact.provenance
        root_attrs = {
            key: value
            for key, value in artifact.attrs("/").items()
            if key not in ("kind", "schema_version", "ballbotnav_version", "created_utc", "config_yaml", "config_sha256", "inputs")
        }
        return {
            "path": str(artifact.path),
            "kind": provenance.kind,
            "sha256": artifact.sha256,
            "provenance": {
                "schema_version": provenance.schema_version,
                "ballbotnav_version": provenance.ballbotnav_version,
                "created_utc": provenance.created_utc,
                "config_sha256": provenance.config_sha256,
                "config_yaml": provenance.config_yaml,
            },
            "inputs": [record.to_json() for record in provenance.inputs],
            "attributes": {key: _plain(value) for key, value in root_attrs.items()},
            "datasets": [
                {
                    "name": info.name,
                    "shape": list(info.shape),
                    "dtype": info.dtype,
                    "units": info.units,
                    "columns": None if info.columns is None else list(info.columns),
                }
                for info in artifact.datasets()
            ],
        }


def _plain(value: Any) -> Any:
    if hasattr(value, "tolist"):
        return value.tolist()
    return value


def check_artifact(path: str | Path, kind: str | None = None) -> list[str]:
    """Audit one artifact: schema, checksums and readability of every dataset, provenance chain, physics.

    Physics covers what the readers refuse (non-finite or negative weights
    and durations, out-of-range indices, shape matrices that are not
    positive definite) and node counts against the upstream artifacts.

    Returns
    -------
    list of str
        One line per problem; empty if the artifact is sound.
    """
    with open_artifact(path, kind) as artifact:
        problems = structure_problems(artifact)
        problems += provenance_problems(artifact)
        deep = _deep_checks().get(artifact.kind)
        if deep is not None and not problems:
            try:
                problems += deep(artifact)
            except ArtifactError as exc:  # a damaged value the reader refuses is a finding, not a failure
                problems.append(str(exc))
        return problems
