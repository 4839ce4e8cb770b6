"""A junction-form graph artifact: stored as it is, read back as it is for planning, expanded for other readers."""

from __future__ import annotations

import numpy as np
import pytest

from ballbotnav.artifacts.library_io import read_graph, read_planning_graph, save_graph
from ballbotnav.artifacts.store import open_artifact
from ballbotnav.graph.build import build_graph, write_graphml
from ballbotnav.graph.junction import build_junction_graph
from ballbotnav.graph.policy_graph import JunctionGraph, PolicyGraph
from ballbotnav.graph.settings import GraphConfig
from ballbotnav.library.instantiation import instantiate
from ballbotnav.library.settings import InstantiateConfig
from ballbotnav.maps.occupancy import OccupancyMap


@pytest.fixture(scope="module")
def small_library(default_policies):
    occupied = np.zeros((40, 40), dtype=bool)
    occupied[15:22, 15:22] = True
    room = OccupancyMap.from_array(occupied, 0.05, (-0.5, -0.5), source="room")
    return instantiate(default_policies, room, InstantiateConfig(max_iterations=1, coverage_samples=200))


def test_junction_graph_round_trip(tmp_path, small_library) -> None:
    junction = build_junction_graph(small_library, GraphConfig(form="junction"))
    path = tmp_path / "graph.h5"
    save_graph(path, junction, config_yaml="graph: {form: junction}\n")
    with open_artifact(path, "graph") as artifact:
        stored = read_planning_graph(artifact)
        expanded = read_graph(artifact)
    assert isinstance(stored, JunctionGraph) and isinstance(expanded, PolicyGraph)
    np.testing.assert_array_equal(stored.graph.indptr, junction.graph.indptr)
    np.testing.assert_array_equal(stored.graph.indices, junction.graph.indices)
    np.testing.assert_array_equal(stored.state_member, junction.state_member)
    np.testing.assert_array_equal(stored.successor_offset, junction.successor_offset)
    want = build_graph(small_library)
    np.testing.assert_array_equal(expanded.indptr, want.indptr)
    np.testing.assert_array_equal(expanded.indices, want.indices)
    write_graphml(stored, small_library, tmp_path / "graph.graphml")
    assert (tmp_path / "graph.graphml").stat().st_size > 0


def test_explicit_graph_reads_as_before(tmp_path, small_library) -> None:
    graph = build_graph(small_library)
    path = tmp_path / "graph.h5"
    save_graph(path, graph, config_yaml="")
    with open_artifact(path, "graph") as artifact:
        got = read_planning_graph(artifact)
    assert isinstance(got, PolicyGraph)
    np.testing.assert_array_equal(got.indices, graph.indices)


@pytest.mark.parametrize("damage, fragment", [
    ("state_member", "instances outside"),  # a state's member past the last instance
    ("state_class", "states make"),  # one state more than the search graph holds
])
def test_a_damaged_junction_graph_is_refused_naming_the_file(tmp_path, small_library, damage: str, fragment: str) -> None:
    import h5py

    from ballbotnav.errors import ArtifactError

    path = tmp_path / "graph.h5"
    save_graph(path, build_junction_graph(small_library), config_yaml="graph: {form: junction}\n")
    with h5py.File(path, "r+") as handle:
        values = handle[damage][()]
        del handle[damage]
        changed = np.append(values, values[-1]) if damage == "state_class" else values + len(small_library)
        handle.create_dataset(damage, data=changed).attrs["units"] = "index"
    with open_artifact(path, "graph") as artifact, pytest.raises(ArtifactError, match=fragment) as caught:
        read_planning_graph(artifact)
    assert str(path) in str(caught.value)
