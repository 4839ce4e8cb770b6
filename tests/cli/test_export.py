"""``ballbotnav export``: MCAP read back with the MCAP library and every message decoded with its ROS 2 schema; CSV."""

from __future__ import annotations

import builtins
import errno
import hashlib
import json
import os
import shutil
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from ballbotnav.artifacts import open_artifact
from ballbotnav.artifacts.library_io import read_library, read_library_map
from ballbotnav.artifacts.run_io import read_run
from ballbotnav.artifacts.tree_io import read_tree
from ballbotnav.export.csv_file import COLUMNS, EVENT_SEPARATOR, read_csv
from ballbotnav.export.ros2_msgs import definition, schema_name
from ballbotnav.export.topics import LIBRARY_OUTLINE_POINTS, TYPES
from ballbotnav.model.params import BallbotParams
from ballbotnav.runtime.timeline import ACTIVATION_KINDS

mcap_reader = pytest.importorskip("mcap.reader")
mcap_decoder = pytest.importorskip("mcap_ros2.decoder")

EXIT_USER_ERROR = 2
NS_PER_S = 1_000_000_000
LENGTH_TOL_M = 1e-9
LEVEL_TOL = 1e-6
"""Tolerance on ``(p - c)ᵀ Σ⁻¹ (p - c) = 1`` for outline vertices (positions are float64 throughout)."""
ANGLE_TOL = 1e-12
TICK_TOPICS = ("/tf", "/ballbot/pose", "/ballbot/twist", "/ballbot/body_angles", "/ballbot/lean_reference",
               "/supervisor/active_node")
RUN_TOPICS = set(TICK_TOPICS) | {"/ballbot/path", "/plan/reference", "/plan/path", "/supervisor/events",
                                 "/supervisor/domains", "/map"}


@pytest.fixture(scope="module")
def run_log(plan_lab, cli_ok) -> Path:
    tree = plan_lab("tree_export.h5")
    run = tree.with_name("run_export.h5")
    cli_ok("simulate", tree, "--start", "3,2", "--push", "1:0,40:0.3", "-o", run)
    return run


def _context(run_log: Path) -> tuple[Any, Any, Any]:
    with open_artifact(run_log, "run") as artifact:
        run = read_run(artifact)
    with open_artifact(run_log.with_name("library.h5"), "library") as artifact:
        return run, read_library(artifact), read_library_map(artifact)


def read_back(path: Path) -> tuple[Any, dict[str, list[tuple[Any, Any, Any, Any]]]]:
    """The MCAP file's summary and, per topic, every (schema, channel, message, decoded) in log-time order."""
    by_topic: dict[str, list[tuple[Any, Any, Any, Any]]] = defaultdict(list)
    with open(path, "rb") as stream:
        reader = mcap_reader.make_reader(stream, decoder_factories=[mcap_decoder.DecoderFactory()])
        header = reader.get_header()
        summary = reader.get_summary()
        for schema, channel, message, decoded in reader.iter_decoded_messages(log_time_order=True):
            by_topic[channel.topic].append((schema, channel, message, decoded))
    assert header.profile == "ros2"
    return summary, dict(by_topic)


def _stamp_ns(decoded: Any) -> int:
    return decoded.header.stamp.sec * NS_PER_S + decoded.header.stamp.nanosec


def _level(points: np.ndarray, ellipsoid: Any) -> np.ndarray:
    """``(p - c)ᵀ Σ⁻¹ (p - c)`` of XY points against an ellipsoid's XY shadow (1 on its outline)."""
    sigma = np.linalg.inv(ellipsoid.shape)[:2, :2]
    offset = points - ellipsoid.center[:2]
    return np.einsum("ni,ij,nj->n", offset, np.linalg.inv(sigma), offset)


def _xy(points: Any) -> np.ndarray:
    return np.array([[p.x, p.y] for p in points])


def test_run_mcap_decodes_with_its_ros2_schemas(run_cli, run_log: Path, tmp_path: Path) -> None:
    output = tmp_path / "run.mcap"
    result = run_cli("export", run_log, "-o", output)
    assert result.code == 0, result.stderr
    summary, topics = read_back(output)
    run, library, occupancy = _context(run_log)

    assert set(topics) == RUN_TOPICS
    for channel in summary.channels.values():
        schema = summary.schemas[channel.schema_id]
        assert channel.message_encoding == "cdr" and schema.encoding == "ros2msg"
        assert schema.name == schema_name(TYPES[channel.topic])
        assert schema.data.decode() == definition(TYPES[channel.topic])
    assert summary.statistics.message_count == sum(len(v) for v in topics.values())
    for name, entries in topics.items():  # every header stamp is the log time
        for _, _, message, decoded in entries:
            if hasattr(decoded, "header"):
                assert _stamp_ns(decoded) == message.log_time
            assert message.publish_time == message.log_time

    tick_ns = np.round(run.t * NS_PER_S).astype(np.int64)
    for name in TICK_TOPICS:
        assert [m.log_time for _, _, m, _ in topics[name]] == tick_ns.tolist(), name

    tf = [d.transforms[0] for *_, d in topics["/tf"]]
    assert {(t.header.frame_id, t.child_frame_id) for t in tf} == {("map", "base_link")}
    translation = np.array([[t.transform.translation.x, t.transform.translation.y, t.transform.translation.z]
                            for t in tf])
    np.testing.assert_array_equal(translation[:, :2], run.state[:, :2])
    np.testing.assert_allclose(translation[:, 2], BallbotParams().ball_radius_m, atol=LENGTH_TOL_M)
    _check_body_axis(tf, run.state)
    pose = np.array([[d.pose.position.x, d.pose.position.y] for *_, d in topics["/ballbot/pose"]])
    np.testing.assert_array_equal(pose, run.state[:, :2])
    angles = [d for *_, d in topics["/ballbot/body_angles"]]
    assert {tuple(d.name) for d in angles} == {("roll", "pitch")}
    np.testing.assert_array_equal([list(d.position) for d in angles], run.state[:, 4:6])
    np.testing.assert_array_equal([list(d.velocity) for d in angles], run.state[:, 6:8])
    np.testing.assert_array_equal([list(d.position) for *_, d in topics["/ballbot/lean_reference"]], run.lean_ref)
    np.testing.assert_array_equal([d.data for *_, d in topics["/supervisor/active_node"]], run.policy)
    np.testing.assert_array_equal(_xy([p.pose.position for p in topics["/ballbot/path"][0][3].poses]),
                                  run.state[:, :2])

    active = np.flatnonzero(run.policy >= 0)
    reference = topics["/plan/reference"]
    assert [m.log_time for _, _, m, _ in reference] == tick_ns[active].tolist()
    assert len(topics["/plan/path"][0][3].poses) == active.size

    events = topics["/supervisor/events"]
    assert len(events) == run.events.time_s.size > 0
    assert [m.log_time for _, _, m, _ in events] == np.round(run.events.time_s * NS_PER_S).astype(np.int64).tolist()
    assert [d.data.split(" ")[0] for *_, d in events] == list(run.events.kind)

    _check_domains(topics["/supervisor/domains"], run, library, reference, tick_ns)
    grid = topics["/map"][0][3]
    assert (grid.info.height, grid.info.width) == occupancy.occupied.shape
    assert grid.info.resolution == pytest.approx(occupancy.resolution_m)
    np.testing.assert_array_equal(np.array(grid.data).reshape(occupancy.occupied.shape) == 100, occupancy.occupied)
    assert (grid.info.origin.position.x, grid.info.origin.position.y) == tuple(occupancy.origin_xy)


def _check_body_axis(transforms: list[Any], state: np.ndarray) -> None:
    """The body axis R e_z of every transform is (cos roll sin pitch, sin roll, cos roll cos pitch)."""
    q = np.array([[t.transform.rotation.x, t.transform.rotation.y, t.transform.rotation.z, t.transform.rotation.w]
                  for t in transforms])
    x, y, z, w = q.T
    axis = np.column_stack([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)])
    roll, pitch = state[:, 4], state[:, 5]
    expected = np.column_stack([np.cos(roll) * np.sin(pitch), np.sin(roll), np.cos(roll) * np.cos(pitch)])
    np.testing.assert_allclose(axis, expected, atol=ANGLE_TOL)


def _check_domains(entries: list[Any], run: Any, library: Any, reference: list[Any], tick_ns: np.ndarray) -> None:
    """One marker array per activation; its outlines lie on the active node's start and goal domains."""
    changes = np.flatnonzero(np.r_[True, run.policy[1:] != run.policy[:-1]])
    restarts = run.events.time_s[np.isin(run.events.kind, ACTIVATION_KINDS) & (run.events.node >= 0)]
    expected = sorted(set(changes.tolist()) | set(np.searchsorted(run.t, restarts).tolist()))
    assert [m.log_time for _, _, m, _ in entries] == tick_ns[expected].tolist()
    assert sum(int(run.policy[tick]) >= 0 for tick in expected) >= 2  # else the outline checks below check little
    reference_at = {m.log_time: d.pose.position for _, _, m, d in reference}
    for (*_, message, decoded), tick in zip(entries, expected, strict=True):
        node = int(run.policy[tick])
        assert decoded.markers[0].action == 3  # DELETEALL: the previous node's outlines go
        if node < 0:
            assert len(decoded.markers) == 1
            continue
        start, goal = decoded.markers[1:]
        assert (start.ns, goal.ns) == ("start_domain", "goal_domain") and start.text == library.names[node]
        np.testing.assert_allclose(_level(_xy(start.points), library.start_domain(node)), 1.0, atol=LEVEL_TOL)
        np.testing.assert_allclose(_level(_xy(goal.points), library.goal_domain(node)), 1.0, atol=LEVEL_TOL)
        planned = reference_at[message.log_time]  # τ = 0 at an activation: the reference is the start centre
        np.testing.assert_allclose([planned.x, planned.y], library.start_center[node, :2], atol=LENGTH_TOL_M)


def test_run_csv_has_one_row_per_tick(run_cli, run_log: Path, tmp_path: Path) -> None:
    output = tmp_path / "run.csv"
    result = run_cli("export", run_log, "-o", output)
    assert result.code == 0, result.stderr
    run, library, _ = _context(run_log)
    table = read_csv(output)
    assert tuple(table) == COLUMNS and table["t_s"].size == run.t.size
    np.testing.assert_array_equal(table["t_s"], run.t)
    np.testing.assert_array_equal(np.column_stack([table[c] for c in COLUMNS[1:9]]), run.state)
    np.testing.assert_array_equal(table["node"], run.policy)
    active = run.policy >= 0
    assert np.isfinite(table["ref_x_m"][active]).all() and np.isnan(table["ref_x_m"][~active]).all()
    assert [table["node_name"][i] for i in np.flatnonzero(active)] == [library.names[k] for k in run.policy[active]]
    kinds = [k for cell in table["events"] for k in cell.split(EVENT_SEPARATOR) if k]
    assert sorted(kinds) == sorted(run.events.kind)


def test_tree_mcap_has_the_map_domains_and_routes(run_cli, small_tree: Path, tmp_path: Path) -> None:
    output = tmp_path / "tree.mcap"
    result = run_cli("export", small_tree, "--format", "mcap", "-o", output)
    assert result.code == 0, result.stderr
    _, topics = read_back(output)
    assert set(topics) == {"/map", "/library/start_domains", "/tree/routes"}
    again = tmp_path / "again.mcap"
    assert run_cli("export", small_tree, "-o", again).code == 0
    assert again.read_bytes() == output.read_bytes()  # reproducible, byte for byte
    assert all(len(v) == 1 and v[0][2].log_time == 0 for v in topics.values())
    with open_artifact(small_tree, "tree") as artifact:
        tree = read_tree(artifact)
    with open_artifact(small_tree.with_name("library.h5"), "library") as artifact:
        library = read_library(artifact)
    routes = {m.ns: m for m in topics["/tree/routes"][0][3].markers}
    steps = _xy(routes["routes"].points).reshape(-1, 2, 2)
    linked = np.flatnonzero(tree.next >= 0)
    np.testing.assert_array_equal(steps[:, 0], library.start_center[linked, :2])
    np.testing.assert_array_equal(steps[:, 1], library.start_center[tree.next[linked], :2])
    assert routes["goal"].pose.position.x == tree.goal_state[0]
    domains = topics["/library/start_domains"][0][3].markers
    outlines = [m for m in domains if m.ns.startswith("start_domains@")]
    assert sum(len(m.points) for m in outlines) == 2 * LIBRARY_OUTLINE_POINTS * len(library)


def test_library_mcap(run_cli, small_library: tuple[Path, Path], tmp_path: Path) -> None:
    output = tmp_path / "library.mcap"
    result = run_cli("export", small_library[0], "-o", output, "--json")
    assert result.code == 0, result.stderr
    summary = json.loads(result.stdout)
    assert summary["kind"] == "library" and summary["messages"] == {"/map": 1, "/library/start_domains": 1}
    _, topics = read_back(output)
    assert set(topics) == {"/map", "/library/start_domains"}


def test_default_output_is_beside_the_input(run_cli, small_library: tuple[Path, Path], tmp_path: Path) -> None:
    source = tmp_path / "library_copy.h5"
    shutil.copy(small_library[0], source)  # a library stands alone: its recorded input may be elsewhere
    assert run_cli("export", source).code == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["library_copy.h5", "library_copy.mcap"]


def _snapshot(folder: Path) -> dict[str, str]:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.iterdir()) if p.is_file()}


def test_missing_mcap_libraries_exit_2_with_the_install_hint(
    run_cli, small_tree: Path, run_log: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    real_import = builtins.__import__

    def without_mcap(name: str, *args: Any, **kwargs: Any) -> Any:
        if name.split(".")[0] in ("mcap", "mcap_ros2"):
            raise ImportError(f"No module named {name!r}")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", without_mcap)
    result = run_cli("export", small_tree, "-o", tmp_path / "tree.mcap")
    assert result.code == EXIT_USER_ERROR
    assert result.stderr.count("\n") == 1 and "pip install 'ballbotnav[mcap]'" in result.stderr
    assert list(tmp_path.iterdir()) == []
    csv = tmp_path / "run.csv"  # CSV needs no extra
    assert run_cli("export", run_log, "-o", csv).code == 0 and csv.is_file()


def test_a_write_fault_exits_2_and_keeps_the_previous_export(
    run_cli, small_tree: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, failing_os
) -> None:
    from ballbotnav import paths

    previous = tmp_path / "tree.mcap"
    previous.write_bytes(b"an earlier export")
    before = _snapshot(tmp_path)
    monkeypatch.setattr(paths, "os", failing_os("replace", errno.EROFS))
    result = run_cli("export", small_tree, "-o", previous)
    assert result.code == EXIT_USER_ERROR
    assert result.stderr.count("\n") == 1 and "read-only file system" in result.stderr and str(previous) in result.stderr
    assert _snapshot(tmp_path) == before  # no temporary left, the earlier file unchanged


def test_an_unwritable_folder_exits_2(run_cli, small_tree: Path, tmp_path: Path) -> None:
    if os.geteuid() == 0:
        pytest.skip("root writes into read-only folders")
    folder = tmp_path / "locked"
    folder.mkdir()
    folder.chmod(0o555)
    try:
        result = run_cli("export", small_tree, "-o", folder / "tree.mcap")
    finally:
        folder.chmod(0o755)
    assert result.code == EXIT_USER_ERROR and "permission denied" in result.stderr
    assert result.stderr.count("\n") == 1 and list(folder.iterdir()) == []


@pytest.mark.parametrize("distro", ["ROS2_HUMBLE", "ROS2_JAZZY"])
def test_every_message_is_what_ros2_itself_decodes(run_cli, run_log: Path, small_tree: Path, tmp_path: Path,
                                                   distro: str) -> None:
    """An independent ROS 2 type store (the distro's own definitions) decodes every message and re-encodes it
    to the same bytes: the definitions here match the distro's on the wire, as ``ros2 bag play`` needs."""
    typesys = pytest.importorskip("rosbags.typesys")
    store = typesys.get_typestore(getattr(typesys.Stores, distro))
    seen: set[str] = set()
    for source in (run_log, small_tree):
        output = tmp_path / f"{source.stem}.mcap"
        assert run_cli("export", source, "-o", output).code == 0
        with open(output, "rb") as stream:
            for schema, _, message in mcap_reader.make_reader(stream).iter_messages():
                decoded = store.deserialize_cdr(message.data, schema.name)
                assert bytes(store.serialize_cdr(decoded, schema.name)) == message.data, schema.name
                seen.add(schema.name)
    assert seen == {schema_name(t) for t in TYPES.values()}


def test_a_run_log_with_a_nan_tick_time_exits_2(run_cli, run_log: Path, tmp_path: Path) -> None:
    import h5py

    tampered = run_log.with_name("run_export_nan_t.h5")  # beside the original: its provenance chain holds
    shutil.copy(run_log, tampered)
    try:
        with h5py.File(tampered, "r+") as handle:
            handle["t"][3] = np.nan
        output = tmp_path / "run.mcap"
        result = run_cli("export", tampered, "-o", output)
    finally:
        tampered.unlink()
    assert result.code == EXIT_USER_ERROR and str(tampered) in result.stderr and "finite" in result.stderr
    assert result.stderr.count("\n") == 1 and list(tmp_path.iterdir()) == []


def test_a_run_without_its_library_exports_what_it_holds(run_cli, run_log: Path, tmp_path: Path) -> None:
    alone = tmp_path / "run_alone.h5"
    shutil.copy(run_log, alone)  # its tree, graph and library stay behind
    output = tmp_path / "run_alone.mcap"
    result = run_cli("export", alone, "-o", output)
    assert result.code == 0 and "library was not found" in result.stdout, (result.stdout, result.stderr)
    _, topics = read_back(output)
    assert set(topics) == RUN_TOPICS - {"/plan/reference", "/plan/path", "/supervisor/domains", "/map"}
    table_output = tmp_path / "run_alone.csv"
    assert run_cli("export", alone, "-o", table_output).code == 0
    table = read_csv(table_output)
    assert np.isnan(table["ref_x_m"]).all() and set(table["node_name"]) == {""}


def test_perceived_obstacles_become_outline_markers(plan_lab, cli_ok, run_cli, tmp_path: Path) -> None:
    tree = plan_lab("tree_export_obstacles.h5")
    run_path = tmp_path / "run_obstacles.h5"
    cli_ok("simulate", tree, "--start", "3,2", "--obstacle", "0.5:2.3,2.7:0.1:0,-0.2:2.0", "--obstacle",
           "0:1.0,3.0:0.4x0.2", "-o", run_path)
    with open_artifact(run_path, "run") as artifact:
        run = read_run(artifact)
    log = run.obstacles
    output = tmp_path / "obstacles.mcap"
    assert run_cli("export", run_path, "-o", output).code == 0
    _, topics = read_back(output)
    messages = topics["/perception/obstacles"]
    times = log.times()
    assert [m.log_time for _, _, m, _ in messages[: times.size]] == [round(t * NS_PER_S) for t in times]
    assert len(messages) == times.size  # the box stands to the end: no closing DELETEALL
    assert {len(log.at(float(t))) for t in times} == {1, 2}  # the disc came and went
    for (*_, decoded), time_s in zip(messages, times, strict=False):
        seen = log.at(float(time_s))
        assert len(decoded.markers) == 1 + len(seen)  # a DELETEALL first
        for marker, obstacle in zip(decoded.markers[1:], seen, strict=True):
            points = _xy(marker.points)
            offset = np.abs(points - np.asarray(obstacle.center))
            if obstacle.box:
                np.testing.assert_allclose(offset, np.broadcast_to(obstacle.half_size, offset.shape), atol=LENGTH_TOL_M)
            else:
                np.testing.assert_allclose(np.hypot(*offset.T), obstacle.half_size[0], atol=LENGTH_TOL_M)
