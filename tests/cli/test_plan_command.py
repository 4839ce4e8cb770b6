"""``ballbotnav plan`` on the small lab library: the tree, A* paths and bad goals."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from ballbotnav.artifacts import open_artifact
from ballbotnav.artifacts.library_io import read_library
from ballbotnav.artifacts.tree_io import read_tree

EXIT_USER_ERROR = 2
COST_TOL = 1e-9
FINAL_TOL_M = 0.03
"""A run's last state after a final approach move: it arrives within 2 cm at rest and then balances."""


@pytest.fixture(scope="module")
def tree_path(small_library, tmp_path_factory: pytest.TempPathFactory) -> Path:
    from ballbotnav.cli.app import main

    _, graph = small_library
    output = graph.parent / "tree.h5"
    with pytest.raises(SystemExit) as exit_info:
        main(["plan", str(graph), "--goal", "2,2", "-o", str(output)])
    assert exit_info.value.code in (0, None)
    return output


def test_tree_is_consistent(tree_path: Path, run_cli) -> None:
    with open_artifact(tree_path, "tree") as artifact:
        tree = read_tree(artifact)
    np.testing.assert_allclose(tree.goal_state, [2.0, 2.0, 0.0, 0.0])
    reachable = np.flatnonzero(tree.reachable)
    assert reachable.size > 1
    for node in reachable[:50]:
        path = tree.path_from(int(node))
        assert path[-1] == tree.goal_node
        assert np.all(np.diff(tree.cost_to_go[path]) < 0)
    assert run_cli("check", tree_path).code == 0


def test_astar_cost_equals_the_tree(run_cli, small_library, tree_path: Path, tmp_path: Path) -> None:
    library_path, graph = small_library
    with open_artifact(tree_path, "tree") as artifact:
        tree = read_tree(artifact)
    with open_artifact(library_path, "library") as artifact:
        library = read_library(artifact)
    rest = library.palette.index("rest")
    candidates = [k for k in np.flatnonzero(tree.reachable) if library.policy[k] == rest and k != tree.goal_node]
    far = max(candidates, key=lambda k: tree.cost_to_go[k])
    start = ",".join(f"{v:.6f}" for v in library.start_center[far][:2])
    output = tmp_path / "path.h5"
    result = run_cli("plan", graph, "--goal", "2,2", "--start", start, "-o", output, "--json")
    assert result.code == 0, result.stderr
    nodes = json.loads(result.stdout)["path"]
    with open_artifact(output, "tree") as artifact:
        path_tree = read_tree(artifact)
        np.testing.assert_array_equal(artifact.read("path"), nodes)
    assert nodes[-1] == tree.goal_node
    assert abs(path_tree.cost_to_go[nodes[0]] - tree.cost_to_go[nodes[0]]) < COST_TOL


@pytest.mark.parametrize(
    ("goal", "fragment"),
    [("9,2", "outside"), ("1.25,1.25", "inside an obstacle"), ("2,x", "not a number"), ("2", "expected X,Y")],
)
def test_bad_goals_exit_2(run_cli, small_library, tmp_path: Path, goal: str, fragment: str) -> None:
    _, graph = small_library
    output = tmp_path / "tree.h5"
    result = run_cli("plan", graph, "--goal", goal, "-o", output)
    assert result.code == EXIT_USER_ERROR and fragment in result.stderr
    assert result.stderr.count("\n") == 1 and not output.exists()


def test_check_finds_a_broken_tree(run_cli, tree_path: Path, tmp_path: Path) -> None:
    import shutil

    import h5py

    broken = tmp_path / "tree.h5"
    shutil.copy(tree_path, broken)
    for name in ("graph.h5", "library.h5", "verified.h5", "policies.h5", "primitives.h5"):
        shutil.copy(tree_path.parent / name, tmp_path / name)
    with h5py.File(broken, "a") as handle:
        nxt = handle["next"][()]
        cost = handle["cost_to_go"][()]
        node = int(np.flatnonzero((nxt >= 0) & np.isfinite(cost))[0])
        nxt[node] = int(np.argmax(np.where(np.isfinite(cost), cost, -1.0)))  # jump to the farthest node
        handle["next"][...] = nxt
    result = run_cli("check", broken)
    assert result.code == 1 and f"node {node} points to" in result.stdout


def test_a_start_and_a_goal_by_the_walls_get_legs(run_cli, small_library, tmp_path: Path) -> None:
    """(0.3, 0.5) and (0.3, 2) lie 0.05 m from the inflated wall, where no verified domain fits: the path begins
    with an approach move and ends with a final one; both are printed."""
    _, graph = small_library
    output = tmp_path / "path.h5"
    result = run_cli("plan", graph, "--goal", "0.3,2", "--start", "0.3,0.5", "-o", output, "--json")
    assert result.code == 0, result.stderr
    figures = json.loads(result.stdout)
    assert 0.0 < figures["approach_m"] <= 0.75
    assert figures["goal_in_domain"] is False and 0.0 < figures["final_approach_m"] <= 0.75
    assert figures["final_approach_m"] == figures["goal_offset_m"]
    text = run_cli("plan", graph, "--goal", "0.3,2", "--start", "0.3,0.5", "-o", tmp_path / "again.h5")
    assert text.code == 0, text.stderr
    assert "approach move of" in text.stdout and "final approach move of" in text.stdout
    tree = run_cli("plan", graph, "--goal", "2,2", "-o", tmp_path / "tree.h5", "--json")
    figures = json.loads(tree.stdout)
    assert figures["goal_in_domain"] is True and figures["final_approach_m"] == 0.0 and figures["approach_m"] is None


def test_simulate_from_and_to_the_walls(run_cli, small_library, tmp_path: Path) -> None:
    """The whole chain by the command line: plan to a goal next to a wall, simulate from a start next to another;
    the run approaches, follows the tree, ends with the final approach at the goal, and checks."""
    from ballbotnav.artifacts.run_io import read_events

    _, graph = small_library
    tree = tmp_path / "tree.h5"
    assert run_cli("plan", graph, "--goal", "0.3,2", "-o", tree).code == 0
    output = tmp_path / "run.h5"
    result = run_cli("simulate", tree, "--start", "0.3,0.5", "-o", output, "--json")
    assert result.code == 0, result.stderr
    assert json.loads(result.stdout)["outcome"] == "reached_goal"
    with open_artifact(output, "run") as artifact:
        state = artifact.read("state")
        reasons = [reason for _, kind, _, reason in read_events(artifact) if kind == "approach"]
    assert reasons[0].startswith("initial state is in no reaching node's")
    assert reasons[-1].startswith("final approach")
    assert np.hypot(*(state[-1, :2] - [0.3, 2.0])) < FINAL_TOL_M
    assert run_cli("check", output).code == 0
