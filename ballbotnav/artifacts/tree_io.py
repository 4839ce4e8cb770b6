"""Reading and writing ``tree`` artifacts: the single-goal optimal tree (docs/artifacts.md)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from ballbotnav.artifacts import fields
from ballbotnav.artifacts.library_io import PlanningInputs, load_graph_and_library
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
from ballbotnav.planning.planner import PlanTree
from ballbotnav.types import POSITION_COLUMNS


def save_tree(
    path: str | Path,
    tree: PlanTree,
    *,
    config_yaml: str,
    inputs: Sequence[InputRecord] = (),
    path_nodes: Sequence[int] | None = None,
    seconds: float | None = None,
    reach: Mapping[str, float | int] | None = None,
) -> None:
    """Write a :class:`PlanTree` (and, for ``--start``, the A* path) as a ``tree`` artifact.

    ``reach`` (the fields of a :class:`~ballbotnav.planning.reach.ReachReport`) becomes ``reach_*`` attributes.
    """
    with write_artifact(path, "tree", config_yaml=config_yaml, inputs=inputs) as out:
        out.attrs(
            goal_node=tree.goal_node,
            goal_state=tree.goal_state.tolist(),
            criterion=tree.criterion,
            relation=tree.relation,
            reachable=int(tree.reachable.sum()),
        )
        if seconds is not None:
            out.attrs(planning_seconds=seconds)
        if reach is not None:
            out.attrs(**{f"reach_{key}": value for key, value in reach.items()})
        out.dataset("next", tree.next, units="index", compress=True)
        out.dataset("cost_to_go", tree.cost_to_go, units="s" if tree.criterion == "time" else "m", compress=True)
        out.dataset("goal", tree.goal_state, units="m, m, m/s, m/s", columns=POSITION_COLUMNS)
        out.dataset("goal_nodes", tree.goal_nodes, units="index")
        if path_nodes is not None:
            out.dataset("path", np.asarray(path_nodes, dtype=np.int64), units="index")


@fields.reader
def read_tree(artifact: Artifact) -> PlanTree:
    """The :class:`PlanTree` stored in an open ``tree`` artifact."""
    path = artifact.path
    try:
        goal_state = fields.finite(path, "goal_state", np.asarray(artifact.attr("/", "goal_state"), dtype=float))
        return PlanTree(
            goal_node=int(artifact.attr("/", "goal_node")),
            goal_state=goal_state,
            criterion=str(artifact.attr("/", "criterion")),  # type: ignore[arg-type]
            next=fields.indices(path, "next", artifact.read("next"), -1, np.iinfo(np.int64).max),
            cost_to_go=fields.not_nan(path, "cost_to_go", artifact.read("cost_to_go"), minimum=0.0),
            relation=str(artifact.attrs("/").get("relation", "gracefully_prepares")),
            goal_nodes=_goal_nodes(artifact),
        )
    except ArtifactError:
        raise
    except (TypeError, ValueError) as exc:
        raise ArtifactError(f"{artifact.path}: {exc}") from None


def _goal_nodes(artifact: Artifact) -> np.ndarray | None:
    """The stored goal set (None in trees written before goal sets: the goal node alone)."""
    if "goal_nodes" not in artifact.members("/"):
        return None
    return fields.indices(artifact.path, "goal_nodes", artifact.read("goal_nodes"), 0, np.iinfo(np.int64).max)


def check_tree_fits(tree: PlanTree, tree_path: Path, graph: PolicyGraph | JunctionGraph, graph_path: Path) -> None:
    """Refuse a tree whose node count is not its graph's (ArtifactError)."""
    fields.same_count(tree_path, "nodes", tree.nodes, graph_path, "nodes", graph.nodes)


def load_tree(path: str | Path) -> tuple[PlanTree, Artifact]:
    """Open, validate (kind, freshness) and read a ``tree`` artifact."""
    with open_artifact(path, "tree") as artifact:
        require_fresh_inputs(artifact)
        return read_tree(artifact), artifact


def load_tree_with_graph(tree_path: str | Path, *, output: Path | None = None) -> tuple[PlanTree, Artifact, PlanningInputs]:
    """Open, validate and read a tree, its graph and their library; node counts must agree.

    Parameters
    ----------
    tree_path
        The ``tree`` artifact.
    output
        A file the caller is about to write: refused (ArtifactError) if it is
        any of these artifacts or an input they record.
    """
    tree, artifact = load_tree(tree_path)
    refuse_output(output, artifact)
    # a junction graph stays one: the planner, the repair and the supervisor run on it as it is (expanding a
    # large one would refuse it, see read_graph)
    inputs = load_graph_and_library(upstream_path(artifact, "graph"), output=output, junction=True)
    check_tree_fits(tree, artifact.path, inputs.graph, inputs.graph_artifact.path)
    return tree, artifact, inputs


__all__ = ["check_tree_fits", "load_tree", "load_tree_with_graph", "read_tree", "save_tree", "upstream_path"]
