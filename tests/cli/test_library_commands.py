"""``instantiate`` and ``graph`` end to end on the lab map, and their bad inputs."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import networkx as nx
import numpy as np
import pytest

from ballbotnav.artifacts import open_artifact
from ballbotnav.artifacts.library_io import read_graph, read_library, read_planning_graph

EXIT_USER_ERROR = 2
GRID_TOL_M = 1e-9
LAB = Path(__file__).resolve().parents[2] / "maps" / "lab.yaml"


def test_library_round_trips_with_its_palette(small_pipeline, small_library) -> None:
    library_path, _ = small_library
    with open_artifact(library_path, "library") as artifact:
        library = read_library(artifact)
        assert artifact.provenance.inputs[0].kind == "verified"
    assert len(library) > 0 and library.palette == ("rest", "cruise_x", "move_x1", "start_x", "stop_x")
    rest = library.policy == library.palette.index("rest")
    assert np.any(np.all(np.abs(library.origin[rest] - [2.0, 2.0]) < GRID_TOL_M, axis=1))
    np.testing.assert_allclose(library.instance(0).start_state, library.start_center[0], atol=GRID_TOL_M)


def test_graph_and_graphml_agree(run_cli, small_library, tmp_path: Path) -> None:
    library_path, graph_path = small_library
    graphml = tmp_path / "graph.graphml"
    result = run_cli("graph", library_path, "-o", tmp_path / "graph.h5", "--graphml", graphml, "--json")
    assert result.code == 0, result.stderr
    summary = json.loads(result.stdout)
    with open_artifact(graph_path, "graph") as artifact:
        graph = read_graph(artifact)
    assert summary["edges"] == graph.edges > 0
    exported = nx.read_graphml(graphml)
    assert exported.number_of_edges() == graph.edges and exported.number_of_nodes() == graph.nodes
    assert run_cli("check", graph_path, library_path).code == 0


def test_bad_maps_exit_2_and_write_nothing(run_cli, small_pipeline, tmp_path: Path) -> None:
    output = tmp_path / "library.h5"
    missing = run_cli("instantiate", small_pipeline.verified, "--map", tmp_path / "nowhere.yaml", "-o", output)
    assert missing.code == EXIT_USER_ERROR and "nowhere.yaml" in missing.stderr
    bad = tmp_path / "bad.yaml"
    bad.write_text("image: bad.pgm\nresolution: -0.05\norigin: [0, 0, 0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.2\n")
    result = run_cli("instantiate", small_pipeline.verified, "--map", bad, "-o", output)
    assert result.code == EXIT_USER_ERROR and "resolution" in result.stderr
    assert result.stderr.count("\n") == 1 and "Traceback" not in result.stderr
    assert not output.exists()


def test_instantiate_needs_verified_policies(run_cli, small_pipeline, tmp_path: Path) -> None:
    lab = Path(__file__).resolve().parents[2] / "maps" / "lab.yaml"
    result = run_cli("instantiate", small_pipeline.policies, "--map", lab, "-o", tmp_path / "l.h5")
    assert result.code == EXIT_USER_ERROR and "expected 'verified'" in result.stderr


def test_instantiate_on_workers_writes_the_same_library(run_cli, small_pipeline, small_library, tmp_path: Path) -> None:
    library_path, _ = small_library
    output = tmp_path / "tiled.h5"
    result = run_cli("instantiate", small_pipeline.verified, "--map", LAB, "-o", output, "-j", "2", "--no-progress")
    assert result.code == 0, result.stderr
    with open_artifact(library_path, "library") as whole, open_artifact(output, "library") as tiled:
        a, b = read_library(whole), read_library(tiled)
        assert "workers: 2" in tiled.provenance.config_yaml
    for field in ("policy", "turns", "origin"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field))


def test_an_unreachable_scheduler_is_one_line(run_cli, small_pipeline, tmp_path: Path, monkeypatch) -> None:  # noqa: ANN001
    pytest.importorskip("distributed")
    from ballbotnav.policies import tasks

    monkeypatch.setattr(tasks, "SCHEDULER_TIMEOUT_S", 1.0)
    output = tmp_path / "library.h5"
    result = run_cli(
        "instantiate", small_pipeline.verified, "--map", LAB, "-o", output, "--scheduler", "tcp://127.0.0.1:9",
        "--no-progress",
    )
    assert result.code == EXIT_USER_ERROR and "cannot reach the Dask scheduler at tcp://127.0.0.1:9" in result.stderr
    assert result.stderr.count("\n") == 1 and not output.exists()


@pytest.mark.parametrize("address", ["", "notaurl", "tcp://"])
@pytest.mark.parametrize("command", ["instantiate", "verify"])
def test_a_malformed_scheduler_address_is_one_line(run_cli, small_pipeline, tmp_path: Path, command: str,
                                                   address: str) -> None:
    pytest.importorskip("distributed")
    output = tmp_path / "out.h5"
    args = (
        ("instantiate", small_pipeline.verified, "--map", LAB) if command == "instantiate"
        else ("verify", small_pipeline.policies)
    )
    result = run_cli(*args, "-o", output, "--scheduler", address, "--no-progress")
    assert result.code == EXIT_USER_ERROR, result.stderr
    assert result.stderr.count("\n") == 1 and "Traceback" not in result.stderr
    assert f"--scheduler {address!r} is not a Dask scheduler address" in result.stderr
    assert not output.exists()


def test_unknown_specks_inside_free_space_are_free_in_the_library(run_cli, small_pipeline, tmp_path: Path) -> None:
    """A SLAM-like lab: one unknown cell in the open and one at a wall; only the first is freed, and only by default."""
    from ballbotnav.artifacts.library_io import read_library_map
    from ballbotnav.maps.ros_map import load_map, save_map

    lab = load_map(LAB)
    unknown = np.zeros(lab.shape, dtype=bool)
    speck = tuple(lab.world_to_cell(np.array([[2.0, 1.2]]))[0])  # free space, far from the boxes
    from scipy import ndimage

    at_walls = np.argwhere(ndimage.binary_dilation(lab.occupied) & ~lab.occupied)  # free cells touching an obstacle
    beside = tuple(at_walls[len(at_walls) // 2])
    for cell in (speck, beside):
        assert not lab.occupied[cell]
        unknown[cell] = True
    specked = dataclasses.replace(lab, occupied=lab.occupied | unknown, unknown=unknown)
    map_yaml = save_map(specked, tmp_path / "specked.yaml")
    outputs = {}
    for name, config in (("default", None), ("kept", "instantiate:\n  unknown_specks_max_m2: 0\n")):
        args = ["instantiate", small_pipeline.verified, "--map", map_yaml, "-o", tmp_path / f"{name}.h5", "--json"]
        if config is not None:
            (tmp_path / "keep.yaml").write_text(config)
            args += ["-c", tmp_path / "keep.yaml"]
        result = run_cli(*args)
        assert result.code == 0, result.stderr
        outputs[name] = json.loads(result.stdout)
        with open_artifact(tmp_path / f"{name}.h5", "library") as artifact:
            stored = read_library_map(artifact)
        assert stored.occupied[beside], "a speck touching a wall stays an obstacle"
        assert stored.occupied[speck] == (name == "kept")
    assert outputs["default"]["unknown_specks"]["freed"] == 1
    assert outputs["kept"]["unknown_specks"]["freed"] == 0


def test_check_walks_a_junction_graph_tree_without_expanding_it(run_cli, small_library, tmp_path: Path) -> None:
    """`check tree.h5` on a junction-form graph: sound as planned; a next pointer off the graph is reported."""
    import h5py

    library_path, _ = small_library
    config = tmp_path / "junction.yaml"
    config.write_text("graph:\n  form: junction\n")
    graph, tree = tmp_path / "graph.h5", tmp_path / "tree.h5"
    assert run_cli("graph", library_path, "-c", config, "-o", graph).code == 0
    assert run_cli("plan", graph, "--goal", "2,2", "-o", tree).code == 0
    result = run_cli("check", tree)
    assert result.code == 0, result.stdout + result.stderr
    with h5py.File(tree, "r+") as out:
        nxt, cost = out["next"][...], out["cost_to_go"][...]
        with open_artifact(graph, "graph") as artifact:
            junction = read_planning_graph(artifact)
        steps = np.flatnonzero(nxt >= 0)
        # a node pointed at a goal node that it does not prepare: closer to the goal, but no edge
        goal = int(np.flatnonzero(cost == 0.0)[0])
        wrong = steps[~junction.has_edges(steps, np.full(steps.size, goal))][0]
        nxt[wrong] = goal
        out["next"][...] = nxt
    result = run_cli("check", tree)
    assert result.code == 1 and "not one of its graph successors" in result.stdout + result.stderr
