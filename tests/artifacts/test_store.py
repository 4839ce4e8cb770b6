"""Atomic writes, provenance, and typed errors for unusable artifacts."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import h5py
import numpy as np
import pytest
from subprocess_io import read_line

from ballbotnav.artifacts import (
    InputRecord,
    file_sha256,
    input_record,
    open_artifact,
    provenance_problems,
    require_fresh_inputs,
    structure_problems,
    write_artifact,
)
from ballbotnav.artifacts.schema import SCHEMA_VERSION
from ballbotnav.artifacts.store import CHUNK_BYTES
from ballbotnav.errors import (
    CorruptArtifactError,
    MissingDataError,
    SchemaVersionError,
    StaleInputError,
    WrongKindError,
)

WRITER_START_TIMEOUT_S = 60.0


def write_tree(path: Path, n: int = 5, inputs: tuple[InputRecord, ...] = ()) -> Path:
    """A small but schema-complete ``tree`` artifact."""
    with write_artifact(path, "tree", config_yaml="plan:\n  criterion: time\n", inputs=inputs) as out:
        out.attrs(goal_node=1, goal_state=[2.0, 2.0, 0.0, 0.0], criterion="time")
        out.dataset("next", np.arange(n) - 1, units="index")
        out.dataset("cost_to_go", np.linspace(0.0, 4.0, n), units="s")
    return path


def test_round_trip_with_provenance(tmp_path: Path) -> None:
    path = write_tree(tmp_path / "tree.h5")
    with open_artifact(path, "tree") as artifact:
        assert artifact.kind == "tree"
        prov = artifact.provenance
        assert prov.schema_version == SCHEMA_VERSION
        assert prov.config_yaml.startswith("plan:")
        assert prov.inputs == ()
        np.testing.assert_array_equal(artifact.read("next"), np.arange(5) - 1)
        np.testing.assert_array_equal(artifact.attr("/", "goal_state"), [2.0, 2.0, 0.0, 0.0])
        assert {d.name: d.units for d in artifact.datasets()} == {"next": "index", "cost_to_go": "s"}
        assert structure_problems(artifact) == []
        assert provenance_problems(artifact) == []


def test_columns_and_strings(tmp_path: Path) -> None:
    path = tmp_path / "run.h5"
    with write_artifact(path, "run", config_yaml="{}\n") as out:
        out.attrs(outcome="reached_goal", driver="sim")
        out.dataset("t", np.zeros(3), units="s")
        out.dataset("state", np.zeros((3, 8)), units="SI", columns=list("abcdefgh"))
        out.dataset("lean_ref", np.zeros((3, 2)), units="rad", columns=["roll", "pitch"])
        out.dataset("policy", np.zeros(3, dtype=int), units="index")
        out.dataset("events", np.array(["start", "switch"]), units="1")
        with pytest.raises(ValueError, match="columns"):
            out.dataset("bad", np.zeros((3, 2)), units="m", columns=["a"])
    with open_artifact(path) as artifact:
        assert list(artifact.read("events")) == ["start", "switch"]
        info = {d.name: d for d in artifact.datasets()}
        assert info["lean_ref"].columns == ("roll", "pitch")


@pytest.mark.parametrize(
    ("shape", "dtype"), [((24_690, 4, 4), np.float64), ((722_684,), np.int32), ((301, 7000), np.uint8), ((3, 2), float)]
)
def test_datasets_are_chunked_in_even_runs_of_whole_rows(tmp_path: Path, shape: tuple[int, ...], dtype: type) -> None:
    data = np.arange(int(np.prod(shape))).reshape(shape).astype(dtype)
    path = tmp_path / "run.h5"
    with write_artifact(path, "run", config_yaml="{}\n") as out:
        out.dataset("stack", data, units="1")
        out.dataset("packed", data, units="1", compress=True)
    with h5py.File(path, "r") as handle:
        for name in ("stack", "packed"):
            chunks = handle[name].chunks
            count = -(-shape[0] // chunks[0])
            assert chunks[1:] == shape[1:]  # whole rows: one contiguous copy per chunk on reading
            assert count * chunks[0] - shape[0] < count  # spread evenly: the last chunk is not mostly padding
            assert chunks[0] * data[0].nbytes <= 2 * CHUNK_BYTES or chunks[0] == 1
            assert handle[name].fletcher32
    with open_artifact(path, "run") as artifact:
        np.testing.assert_array_equal(artifact.read("stack"), data)
        np.testing.assert_array_equal(artifact.read("packed"), data)


def test_failed_write_leaves_previous_file_untouched(tmp_path: Path) -> None:
    path = write_tree(tmp_path / "tree.h5")
    before = file_sha256(path)
    with pytest.raises(RuntimeError, match="boom"):
        with write_artifact(path, "tree", config_yaml="{}\n") as out:
            out.dataset("next", np.arange(3), units="index")
            raise RuntimeError("boom")
    assert file_sha256(path) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["tree.h5"]


_SLOW_WRITER = textwrap.dedent(
    """
    import sys, time
    import numpy as np
    from ballbotnav.artifacts import write_artifact
    with write_artifact(sys.argv[1], "tree", config_yaml="{}\\n") as out:
        out.attrs(goal_node=0, goal_state=[0.0, 0.0, 0.0, 0.0], criterion="time")
        out.dataset("next", np.arange(10), units="index")
        print("writing", flush=True)
        for i in range(10_000):
            out.dataset(f"filler/{i}", np.random.rand(1000), units="1")
            time.sleep(0.01)
    """
)


@pytest.mark.parametrize("signum", [signal.SIGKILL, signal.SIGINT])
def test_killed_writer_never_damages_the_previous_file(tmp_path: Path, signum: int) -> None:
    path = write_tree(tmp_path / "tree.h5")
    before = file_sha256(path)
    writer = subprocess.Popen(
        [sys.executable, "-c", _SLOW_WRITER, str(path)], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True
    )
    try:
        assert writer.stdout is not None
        line = read_line(writer.stdout, WRITER_START_TIMEOUT_S, "the writer")
        assert line.strip() == "writing"
        time.sleep(0.2)
        writer.send_signal(signum)
        writer.wait(timeout=WRITER_START_TIMEOUT_S)
    finally:
        if writer.poll() is None:
            writer.kill()
    assert writer.returncode != 0
    assert file_sha256(path) == before
    with open_artifact(path, "tree") as artifact:
        assert structure_problems(artifact) == []
    leftovers = [p.name for p in tmp_path.iterdir() if p.name != "tree.h5"]
    if signum == signal.SIGINT:
        assert leftovers == []  # the writer cleaned up after itself
    else:
        assert all(name.startswith(".tmp-") for name in leftovers)
        write_tree(path)  # the next write removes the dead writer's temporary
        assert [p.name for p in tmp_path.iterdir()] == ["tree.h5"]


def test_unusable_files_raise_typed_one_line_errors(tmp_path: Path) -> None:
    empty = tmp_path / "empty.h5"
    empty.write_bytes(b"")
    noise = tmp_path / "noise.h5"
    noise.write_bytes(np.random.default_rng(0).bytes(4096))
    good = write_tree(tmp_path / "tree.h5")
    truncated = tmp_path / "truncated.h5"
    truncated.write_bytes(good.read_bytes()[: good.stat().st_size // 3])
    cases = {
        tmp_path / "absent.h5": "no such file",
        empty: "empty file",
        noise: "not an HDF5 file",
        truncated: "truncated or corrupt",
    }
    for path, fragment in cases.items():
        with pytest.raises(CorruptArtifactError) as info:
            open_artifact(path)
        assert fragment in str(info.value) and str(path) in str(info.value)
        assert "\n" not in str(info.value)
    with pytest.raises(WrongKindError, match="is a 'tree' artifact, expected 'graph'"):
        open_artifact(good, "graph")


def test_foreign_and_newer_files_are_refused(tmp_path: Path) -> None:
    import h5py  # the test may use h5py directly to forge files

    foreign = tmp_path / "foreign.h5"
    with h5py.File(foreign, "w") as handle:
        handle["x"] = 1
    with pytest.raises(CorruptArtifactError, match="not a ballbotnav artifact"):
        open_artifact(foreign)
    newer = write_tree(tmp_path / "newer.h5")
    with h5py.File(newer, "a") as handle:
        handle.attrs["schema_version"] = SCHEMA_VERSION + 1
    with pytest.raises(SchemaVersionError, match="newer"):
        open_artifact(newer)
    alien = write_tree(tmp_path / "alien.h5")
    with h5py.File(alien, "a") as handle:
        handle.attrs["kind"] = "banana"
    with pytest.raises(CorruptArtifactError, match="unknown artifact kind 'banana'"):
        open_artifact(alien)


def test_missing_data_and_units_are_reported(tmp_path: Path) -> None:
    import h5py

    path = write_tree(tmp_path / "tree.h5")
    with h5py.File(path, "a") as handle:
        del handle["cost_to_go"]
        handle["unitless"] = np.zeros(2)
    with open_artifact(path) as artifact:
        problems = structure_problems(artifact)
        with pytest.raises(MissingDataError, match="missing 'cost_to_go'"):
            artifact.read("cost_to_go")
    assert any("missing dataset 'cost_to_go'" in p for p in problems)
    assert any("'unitless' has no 'units'" in p for p in problems)


def test_stale_inputs_are_detected_up_the_chain(tmp_path: Path) -> None:
    upstream = write_tree(tmp_path / "up.h5")
    with open_artifact(upstream) as artifact:
        record = input_record(artifact, relative_to=tmp_path)
    assert record.path == "up.h5"
    downstream = write_tree(tmp_path / "down.h5", inputs=(record,))
    with open_artifact(downstream) as artifact:
        require_fresh_inputs(artifact)
        assert provenance_problems(artifact) == []
    write_tree(upstream, n=7)  # the upstream changes after the downstream was made
    with open_artifact(downstream) as artifact:
        with pytest.raises(StaleInputError, match="up.h5"):
            require_fresh_inputs(artifact)
        assert any("stale" in p for p in provenance_problems(artifact))
    upstream.unlink()
    with open_artifact(downstream) as artifact:
        require_fresh_inputs(artifact)  # a missing input is tolerated by stages ...
        assert any("missing" in p for p in provenance_problems(artifact))  # ... but reported by check


def test_tampered_config_is_reported(tmp_path: Path) -> None:
    import h5py

    path = write_tree(tmp_path / "tree.h5")
    with h5py.File(path, "a") as handle:
        handle.attrs["config_yaml"] = "plan:\n  criterion: distance\n"
    with open_artifact(path) as artifact:
        assert any("config_sha256" in p for p in provenance_problems(artifact))


def test_inputs_attribute_is_json(tmp_path: Path) -> None:
    import h5py

    record = InputRecord(path="x.h5", kind="graph", sha256="0" * 64)
    path = write_tree(tmp_path / "tree.h5", inputs=(record,))
    with h5py.File(path, "r") as handle:
        assert json.loads(handle.attrs["inputs"]) == [record.to_json()]
    assert os.path.exists(path)


def test_a_packed_policy_set_with_ragged_rows_that_disagree_is_refused(tmp_path: Path) -> None:
    """A packed policy set whose tables and sample datasets disagree is a one-line ArtifactError, not a crash."""
    import h5py

    from ballbotnav.artifacts.policy_set_io import read_policy_set, write_policy_set
    from ballbotnav.artifacts.store import write_artifact
    from ballbotnav.errors import ArtifactError
    from ballbotnav.policies.policy import Policy, PolicySet

    n = 5
    shape = np.eye(4)
    policy = Policy(name="rest", primitive="rest", role="trim", duration_s=1.0, t=np.linspace(0.0, 1.0, n),
                    center=np.zeros((n, 4)), gain=np.zeros((n, 2, 4)), lean=np.zeros((n, 2)),
                    domain_P=np.tile(shape, (n, 1, 1)), outer_P=np.tile(0.5 * shape, (n, 1, 1)),
                    shape=np.zeros((n, 4)), acceleration=np.zeros((n, 2)))
    policies = PolicySet(policies=(policy,), domain_scale_m=0.15, trim_shape=shape, goal_ratio=0.5, outer_ratio=1.5,
                         outer_period_s=0.01)
    path = tmp_path / "policies.h5"
    with write_artifact(path, "policies", config_yaml="{}\n") as out:
        write_policy_set(out, policies)
    with open_artifact(path, "policies") as artifact:
        assert read_policy_set(artifact).names == ("rest",)
    for name, value in (("sample_start", np.array([0, n + 1])), ("lean", np.zeros((n - 1, 2))),
                        ("t", np.float64(0.0)), ("role", np.array([b"trim", b"trim"]))):
        broken = tmp_path / f"broken_{name}.h5"
        broken.write_bytes(path.read_bytes())
        with h5py.File(broken, "a") as handle:
            attrs = dict(handle[f"policies/{name}"].attrs)
            del handle[f"policies/{name}"]
            handle[f"policies/{name}"] = value
            handle[f"policies/{name}"].attrs.update(attrs)
        with open_artifact(broken, "policies") as artifact, pytest.raises(ArtifactError, match=name):
            read_policy_set(artifact)
