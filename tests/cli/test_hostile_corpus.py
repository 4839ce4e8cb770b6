"""Red-team inputs at every stage: each exits 2 with one line naming the problem, leaves no file behind
and changes no input (sha256 of every file before and after)."""

from __future__ import annotations

import errno
import hashlib
import os
import shutil
from collections.abc import Callable
from pathlib import Path

import h5py
import numpy as np
import pytest

EXIT_USER_ERROR = 2
REPO = Path(__file__).resolve().parents[2]
LAB = REPO / "maps" / "lab.yaml"
ARTIFACTS = ("primitives.h5", "policies.h5", "verified.h5", "library.h5", "graph.h5", "tree_corpus.h5")
LEGAL_NAME_CHARS = 250
"""A file name of this many characters is legal on every common file system."""
TOO_LONG_NAME_CHARS = 256
HUGE_IMAGE_SIDE = 9000
"""A 9000 x 9000 map image: 81 M pixels, over the map loader's memory budget."""
NESTING = 20_000
BILLION_LAUGHS = "\n".join(
    [f'l0: &l0 [{", ".join(["lol"] * 9)}]']
    + [f"l{i}: &l{i} [{', '.join([f'*l{i - 1}'] * 9)}]" for i in range(1, 10)]
    + ["model: *l9", ""]
)


@pytest.fixture
def work(small_tree: Path, tmp_path: Path) -> Path:
    """A folder with copies of the small pipeline's artifacts (provenance stays valid: same names)."""
    folder = tmp_path / "work"
    folder.mkdir()
    for name in ARTIFACTS:
        shutil.copy(small_tree.parent / name, folder / name)
    return folder


def snapshot(folder: Path) -> dict[str, str]:
    """sha256 of every file in ``folder`` (hidden ones too; links and devices by their kind)."""
    found = {}
    for entry in sorted(folder.iterdir()):
        if entry.is_symlink():
            found[entry.name] = "link:" + os.readlink(entry)
        elif entry.is_file():
            found[entry.name] = hashlib.sha256(entry.read_bytes()).hexdigest()
        else:
            found[entry.name] = "special"
    return found


def write(folder: Path, name: str, text: str) -> Path:
    path = folder / name
    path.write_text(text)
    return path


def edit(path: Path, dataset: str, change: Callable[[np.ndarray], np.ndarray]) -> None:
    """Rewrite one dataset of an artifact in place (a hand edit or a damaged file)."""
    with h5py.File(path, "r+") as handle:
        values = change(handle[dataset][()])
        del handle[dataset]
        handle.create_dataset(dataset, data=values).attrs["units"] = "1"


def fewer_nodes(path: Path) -> None:
    """Drop the graph's last node (and every edge that touches it)."""
    with h5py.File(path, "r+") as handle:
        indptr, indices = handle["indptr"][()], handle["indices"][()]
        keep = indptr.size - 2
        rows = [indices[indptr[i] : indptr[i + 1]] for i in range(keep)]
        rows = [row[row < keep] for row in rows]
        new = {
            "indptr": np.concatenate([[0], np.cumsum([row.size for row in rows])]).astype(np.int64),
            "indices": np.concatenate(rows).astype(np.int32),
            "node_duration_s": handle["node_duration_s"][:keep],
            "node_length_m": handle["node_length_m"][:keep],
        }
        for name, values in new.items():
            del handle[name]
            handle.create_dataset(name, data=values).attrs["units"] = "1"


def huge_png(folder: Path) -> Path:
    from PIL import Image

    image = folder / "huge.png"
    Image.new("1", (HUGE_IMAGE_SIDE, HUGE_IMAGE_SIDE), 1).save(image)
    return image


def map_yaml(folder: Path, image: str, resolution: str = "0.05", origin: str = "[0.0, 0.0, 0.0]") -> Path:
    return write(
        folder, "map.yaml",
        f"image: {image}\nresolution: {resolution}\norigin: {origin}\nnegate: 0\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.196\n",
    )


def task_yaml(folder: Path, second_goal: str) -> Path:
    return write(
        folder, "task.yaml",
        f"surveillance:\n  loops: 1\n  goals:\n    - {{position: [2.0, 2.0]}}\n    - {{position: {second_goal}}}\n",
    )


Case = Callable[[Path], tuple[list[object], str]]
"""Prepares ``work`` and returns the command line and a fragment the error line must contain."""


def _plan(w: Path, *extra: object) -> list[object]:
    return ["plan", w / "graph.h5", "--goal", "2,2", *extra]


def _simulate(w: Path, *extra: object) -> list[object]:
    return ["simulate", w / "tree_corpus.h5", "--start", "3,2", *extra]


def _instantiate(w: Path, map_path: Path, *extra: object) -> list[object]:
    return ["instantiate", w / "verified.h5", "--map", map_path, *extra, "-o", w / "out.h5"]


def _hard_link(w: Path) -> tuple[list[object], str]:
    os.link(w / "graph.h5", w / "alias.h5")
    return _plan(w, "-o", w / "alias.h5"), "is also an input"


def _symlink(w: Path) -> tuple[list[object], str]:
    (w / "link.h5").symlink_to(w / "graph.h5")
    return _plan(w, "-o", w / "link.h5"), "is also an input"


def _device(w: Path) -> tuple[list[object], str]:
    if os.geteuid() != 0:
        pytest.skip("mknod needs root")
    os.mknod(w / "null", 0o666 | 0o020000, os.makedev(1, 3))
    return _plan(w, "-o", w / "null"), "not a regular file"


def _dev_null(w: Path) -> tuple[list[object], str]:
    if not Path("/dev/null").is_char_device():
        pytest.skip("/dev/null is not a device here")
    return _plan(w, "-o", "/dev/null"), "not a regular file"


def _fifo(w: Path) -> tuple[list[object], str]:
    os.mkfifo(w / "pipe")
    return _plan(w, "-o", w / "pipe"), "not a regular file"


def _export(w: Path, *extra: object) -> list[object]:
    return ["export", w / "tree_corpus.h5", *extra]


def _export_through_link(w: Path) -> tuple[list[object], str]:
    (w / "tree.mcap").symlink_to(w / "tree_corpus.h5")
    return _export(w, "-o", w / "tree.mcap"), "is also an input"


def _export_through_hard_link(w: Path) -> tuple[list[object], str]:
    os.link(w / "tree_corpus.h5", w / "tree.mcap")
    return _export(w, "-o", w / "tree.mcap"), "is also an input"


def _map_copy(w: Path) -> tuple[list[object], str]:
    shutil.copy(LAB, w / "lab.yaml")
    shutil.copy(LAB.with_suffix(".pgm"), w / "lab.pgm")
    return ["instantiate", w / "verified.h5", "--map", w / "lab.yaml", "-o", w / "lab.pgm"], "is also an input"


def _foreign_partial(w: Path) -> tuple[list[object], str]:
    (w / "run.h5.partial").write_bytes(b"the log of another run")
    return _simulate(w, "-o", w / "run.h5"), "exists"


def _graph_damage(dataset: str, value: float) -> Case:
    def case(w: Path) -> tuple[list[object], str]:
        edit(w / "graph.h5", dataset, lambda v: np.where(np.arange(v.size) == 0, value, v))
        return _plan(w, "-o", w / "out.h5"), dataset

    return case


def _flipped_outer_p(w: Path) -> tuple[list[object], str]:
    edit(w / "verified.h5", "policies/outer_P", lambda v: -v)
    return _instantiate(w, LAB), "outer_P"


def _fewer_graph_nodes(w: Path) -> tuple[list[object], str]:
    fewer_nodes(w / "graph.h5")
    return _plan(w, "-o", w / "out.h5"), "instances"


def _nan_cost(w: Path) -> tuple[list[object], str]:
    edit(w / "tree_corpus.h5", "cost_to_go", lambda v: np.where(np.arange(v.size) == 1, np.nan, v))
    return _simulate(w, "-o", w / "run.h5"), "cost_to_go"


def _library_index(w: Path) -> tuple[list[object], str]:
    edit(w / "library.h5", "policy", lambda v: np.where(np.arange(v.size) == 0, 999, v))
    return ["graph", w / "library.h5", "-o", w / "out.h5"], "policy"


def _config_case(text: str, fragment: str) -> Case:
    def case(w: Path) -> tuple[list[object], str]:
        return _plan(w, "-c", write(w, "bad.yaml", text), "-o", w / "out.h5"), fragment

    return case


CASES: dict[str, Case] = {
    # data loss: outputs that are inputs, or not regular files
    "plan onto its input": lambda w: (_plan(w, "-o", w / "graph.h5"), "is also an input"),
    "plan onto the upstream library": lambda w: (_plan(w, "-o", w / "library.h5"), "is also an input"),
    "graph onto its input": lambda w: (["graph", w / "library.h5", "-o", w / "library.h5"], "is also an input"),
    "graphml onto the graph": lambda w: (
        ["graph", w / "library.h5", "-o", w / "g.h5", "--graphml", w / "g.h5"], "is also an input"),
    "synthesize onto its input": lambda w: (
        ["synthesize-policies", w / "primitives.h5", "-o", w / "primitives.h5"], "is also an input"),
    "verify onto its input": lambda w: (["verify", w / "policies.h5", "-o", w / "policies.h5"], "is also an input"),
    "instantiate onto its input": lambda w: (
        ["instantiate", w / "verified.h5", "--map", LAB, "-o", w / "verified.h5"], "is also an input"),
    "instantiate onto the map image": _map_copy,
    "simulate onto its input": lambda w: (_simulate(w, "-o", w / "tree_corpus.h5"), "is also an input"),
    "simulate onto the upstream graph": lambda w: (_simulate(w, "-o", w / "graph.h5"), "is also an input"),
    "simulate onto the verified palette": lambda w: (_simulate(w, "-o", w / "verified.h5"), "is also an input"),
    "verify onto the primitives its input records": lambda w: (
        ["verify", w / "policies.h5", "-o", w / "primitives.h5"], "is also an input"),
    "plan onto the verified palette": lambda w: (_plan(w, "-o", w / "verified.h5"), "is also an input"),
    "plot onto its input": lambda w: (["plot", w / "graph.h5", "-o", w / "graph.h5"], "is also an input"),
    "plan onto its config": lambda w: (
        _plan(w, "-c", write(w, "c.yaml", "plan: {}\n"), "-o", w / "c.yaml"), "is also an input"),
    "export onto its input": lambda w: (_export(w, "-o", w / "tree_corpus.h5"), "is also an input"),
    "export onto its input as csv": lambda w: (_export(w, "--format", "csv", "-o", w / "tree_corpus.h5"),
                                               "is also an input"),
    "export through a link to its input": _export_through_link,
    "export through a hard link to its input": _export_through_hard_link,
    "export onto the upstream graph": lambda w: (_export(w, "-o", w / "graph.h5"), "must end in .mcap"),
    "export to /dev/null": lambda w: (_export(w, "-o", "/dev/null"), "not a regular file"),
    "export of a verified palette": lambda w: (["export", w / "verified.h5", "-o", w / "v.mcap"], "expected"),
    "export of a missing run log": lambda w: (["export", w / "run.h5", "-o", w / "run.mcap"], "no such file"),
    "hard link to the input": _hard_link,
    "symbolic link to the input": _symlink,
    "output /dev/null": _dev_null,
    "output a device node": _device,
    "output a fifo": _fifo,
    "output name too long": lambda w: (_plan(w, "-o", w / ("t" * TOO_LONG_NAME_CHARS)), "file name too long"),
    "another run's partial log": _foreign_partial,
    # runs
    "task goal off the map": lambda w: (
        _simulate(w, "--task", task_yaml(w, "[9.0, 9.0]"), "-o", w / "run.h5"), "surveillance goal 1"),
    "simulate start off the map": lambda w: (
        ["simulate", w / "tree_corpus.h5", "--start", "9,9", "-o", w / "run.h5"], "outside"),
    "simulate start in an obstacle": lambda w: (
        ["simulate", w / "tree_corpus.h5", "--start", "1.25,1.25", "-o", w / "run.h5"], "obstacle"),
    "push at NaN": lambda w: (_simulate(w, "--push", "nan:0,40:0.3", "-o", w / "run.h5"), "finite"),
    "push before the start": lambda w: (_simulate(w, "--push", "-1:0,40:0.3", "-o", w / "run.h5"), ">= 0"),
    "push of no duration": lambda w: (_simulate(w, "--push", "1:0,40:0", "-o", w / "run.h5"), "> 0"),
    "push too strong": lambda w: (_simulate(w, "--push", "1:0,1e9:0.3", "-o", w / "run.h5"), "<= 1000"),
    "drag too long": lambda w: (_simulate(w, "--drag", "1:0,40:1e9", "-o", w / "run.h5"), "<= 3600"),
    # physics-bearing fields
    "negative node duration": _graph_damage("node_duration_s", -1.0),
    "NaN node length": _graph_damage("node_length_m", np.nan),
    "infinite node duration": _graph_damage("node_duration_s", np.inf),
    "sign-flipped outer_P": _flipped_outer_p,
    "graph with fewer nodes than its library": _fewer_graph_nodes,
    "NaN cost-to-go": _nan_cost,
    "library policy index out of range": _library_index,
    # config files
    "YAML constructor error": _config_case("model:\n  ball_radius_m: !!float abc\n", "could not convert"),
    "YAML nested too deeply": _config_case("[" * NESTING + "\n", "nested too deeply"),
    "YAML alias bomb": _config_case(BILLION_LAUGHS, "expands to more than"),
    "a date for a criterion": _config_case("plan:\n  criterion: 2001-02-30\n", "criterion"),
    "astronomical coverage samples": _config_case(
        "instantiate:\n  coverage_samples: 100000000000000\n", "coverage_samples"),
    "coverage samples in float form": _config_case("instantiate:\n  coverage_samples: 1e14\n", "coverage_samples"),
    "too many workers": _config_case("verification:\n  workers: 100000\n", "workers"),
    "config /dev/zero": lambda w: (_plan(w, "-c", "/dev/zero", "-o", w / "out.h5"), "not a regular file"),
    "a grid too fine to allocate": lambda w: (
        _instantiate(w, LAB, "-c", write(w, "fine.yaml", "instantiate:\n  grid_spacing_m: 0.0001\n")),
        "grid_spacing_m"),
    # maps
    "map origin 1e300": lambda w: (_instantiate(w, map_yaml(w, str(LAB.with_suffix(".pgm")), origin="[1e300, 0, 0]")),
                                   "origin"),
    "map image /dev/zero": lambda w: (_instantiate(w, map_yaml(w, "/dev/zero")), "not a regular file"),
    "map resolution 1e-9": lambda w: (_instantiate(w, map_yaml(w, str(LAB.with_suffix(".pgm")), resolution="1e-9")),
                                      "resolution"),
    "map image 9000 x 9000": lambda w: (_instantiate(w, map_yaml(w, str(huge_png(w)))), "pixel limit"),
}


@pytest.mark.parametrize("name", list(CASES))
def test_hostile_input_is_refused_and_nothing_changes(run_cli, work: Path, name: str) -> None:
    args, fragment = CASES[name](work)
    before = snapshot(work)
    result = run_cli(*args)
    assert result.code == EXIT_USER_ERROR, (result.code, result.stdout, result.stderr)
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in result.stderr, result.stderr
    assert fragment in lines[0], lines[0]
    assert snapshot(work) == before  # no new file, no partial, no temporary, every input byte-identical


def test_a_legal_250_character_name_works(run_cli, work: Path) -> None:
    tree = work / ("t" * (LEGAL_NAME_CHARS - len(".h5")) + ".h5")
    run = work / ("r" * (LEGAL_NAME_CHARS - len(".h5")) + ".h5")
    assert run_cli(*_plan(work, "-o", tree)).code == 0
    assert run_cli("simulate", tree, "--start", "3,2", "-o", run).code == 0
    names = set(snapshot(work))
    assert {tree.name, run.name} <= names and not [n for n in names if n.startswith(".") or "partial" in n]
    assert run_cli("check", tree, run).code == 0


@pytest.mark.parametrize(
    ("function", "code", "reason"),
    [("write", errno.ENOSPC, "no space left"), ("write", errno.EIO, "input/output error"),
     ("replace", errno.EROFS, "read-only file system"), ("open", errno.EACCES, "permission denied"),
     ("fsync", errno.EIO, "input/output error")],
)
def test_write_faults_exit_2_and_keep_the_previous_artifact(
    run_cli, work: Path, monkeypatch: pytest.MonkeyPatch, failing_os, function: str, code: int, reason: str  # noqa: ANN001
) -> None:
    from ballbotnav.artifacts import store

    previous = work / "tree_new.h5"
    shutil.copy(work / "tree_corpus.h5", previous)
    before = snapshot(work)
    monkeypatch.setattr(store, "os", failing_os(function, code))
    result = run_cli(*_plan(work, "-o", previous))
    assert result.code == EXIT_USER_ERROR, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and str(previous) in lines[0] and reason in lines[0], lines
    assert snapshot(work) == before


def test_run_log_fault_exits_2_and_leaves_no_partial(run_cli, work: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from ballbotnav.artifacts import run_io

    def full_disk(self: run_io.RunLogWriter) -> None:
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    previous = work / "run.h5"
    previous.write_bytes(b"an earlier run log")
    before = snapshot(work)
    monkeypatch.setattr(run_io.RunLogWriter, "_flush", full_disk)
    result = run_cli(*_simulate(work, "-o", previous))
    assert result.code == EXIT_USER_ERROR, result.stderr
    assert result.stderr.count("\n") == 1 and "no space left" in result.stderr and str(previous) in result.stderr
    assert snapshot(work) == before


def _flip_checksummed_chunk(path: Path, dataset: str) -> None:
    with h5py.File(path, "r") as handle:
        node = handle[dataset]
        assert node.fletcher32, f"{dataset} carries no checksum"
        offset = node.id.get_chunk_info(0).byte_offset
    with open(path, "r+b") as handle:
        handle.seek(offset)
        byte = handle.read(1)[0]
        handle.seek(offset)
        handle.write(bytes([byte ^ 0x10]))


CHECK_CASES: dict[str, tuple[str, Callable[[Path], None], str]] = {
    "negative node duration": ("graph.h5", lambda p: edit(p, "node_duration_s", lambda v: -v), "node_duration_s"),
    "NaN node length": ("graph.h5", lambda p: edit(p, "node_length_m", lambda v: v * np.nan), "node_length_m"),
    "sign-flipped outer_P": (
        "policies.h5", lambda p: edit(p, "policies/outer_P", lambda v: -v), "outer_P"),
    "library index out of range": ("library.h5", lambda p: edit(p, "policy", lambda v: v + 10_000), "policy"),
    "flipped bit in checksummed data": (
        "graph.h5", lambda p: _flip_checksummed_chunk(p, "node_length_m"), "node_length_m"),
    "flipped bit in a tree": ("tree_corpus.h5", lambda p: _flip_checksummed_chunk(p, "cost_to_go"), "cost_to_go"),
}


@pytest.mark.parametrize("name", list(CHECK_CASES))
def test_check_reports_damaged_values(run_cli, work: Path, name: str) -> None:
    file_name, damage, fragment = CHECK_CASES[name]
    damage(work / file_name)
    before = snapshot(work)
    result = run_cli("check", work / file_name)
    assert result.code == 1, (result.code, result.stdout, result.stderr)
    assert any(fragment in line and str(work / file_name) in line for line in result.stdout.splitlines()), result.stdout
    assert "Traceback" not in result.stderr and snapshot(work) == before
