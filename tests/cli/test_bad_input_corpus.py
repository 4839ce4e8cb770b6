"""Bad inputs at every stage: exit 2, one line naming the problem, no traceback, no output file."""

from __future__ import annotations

import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest

from ballbotnav.artifacts.schema import SCHEMA_VERSION

EXIT_USER_ERROR = 2
LAB = Path(__file__).resolve().parents[2] / "maps" / "lab.yaml"

# stage command, its input artifact (in the small pipeline's folder), the upstream that input records,
# a wrong-kind input, and the extra arguments the command needs
STAGES = {
    "synthesize-policies": ("primitives.h5", None, "graph.h5", ()),
    "verify": ("policies.h5", "primitives.h5", "primitives.h5", ()),
    "instantiate": ("verified.h5", "policies.h5", "policies.h5", ("--map", str(LAB))),
    "graph": ("library.h5", "verified.h5", "verified.h5", ()),
    "plan": ("graph.h5", "library.h5", "library.h5", ("--goal", "2,2")),
    "simulate": ("tree_corpus.h5", "graph.h5", "graph.h5", ("--start", "3,2")),
}
DAMAGES = ("empty", "random", "truncated", "wrong_kind", "newer_schema", "stale")


@pytest.fixture(scope="module")
def pipeline_folder(small_tree: Path) -> Path:
    return small_tree.parent


def damaged_input(folder: Path, work: Path, stage: str, damage: str) -> Path:
    name, upstream, wrong, _ = STAGES[stage]
    return damaged_copy(folder, work, name, upstream, wrong, damage)


def damaged_copy(folder: Path, work: Path, name: str, upstream: str | None, wrong: str, damage: str) -> Path:
    """A copy of ``folder / name`` in ``work`` with ``damage`` (``wrong``: a file of another kind)."""
    target = work / name
    if damage == "empty":
        target.write_bytes(b"")
    elif damage == "random":
        target.write_bytes(np.random.default_rng(7).bytes(2048))
    elif damage == "truncated":
        data = (folder / name).read_bytes()
        target.write_bytes(data[: len(data) // 3])
    elif damage == "wrong_kind":
        shutil.copy(folder / wrong, target)
    elif damage == "newer_schema":
        shutil.copy(folder / name, target)
        with h5py.File(target, "a") as handle:
            handle.attrs["schema_version"] = SCHEMA_VERSION + 1
    elif damage == "stale":
        shutil.copy(folder / name, target)
        assert upstream is not None
        shutil.copy(folder / upstream, work / upstream)
        with h5py.File(work / upstream, "a") as handle:
            handle.attrs["edited"] = "after the downstream artifact was made"
    return target


CASES = [(stage, damage) for stage in STAGES for damage in DAMAGES if not (damage == "stale" and STAGES[stage][1] is None)]
"""Every stage with every damage (the first stage's input has no upstream that could go stale)."""


@pytest.mark.parametrize(("stage", "damage"), CASES)
def test_damaged_input_is_refused(run_cli, pipeline_folder: Path, tmp_path: Path, stage: str, damage: str) -> None:
    source = damaged_input(pipeline_folder, tmp_path, stage, damage)
    output = tmp_path / "out" / "result.h5"
    output.parent.mkdir()
    result = run_cli(stage, source, *STAGES[stage][3], "-o", output)
    assert result.code == EXIT_USER_ERROR, (result.stdout, result.stderr)
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and str(source) in lines[0] and "Traceback" not in result.stderr
    assert list(output.parent.iterdir()) == []


@pytest.mark.parametrize(
    "text",
    ["model: [1, 2\n", "model:\n  ball_radius_m: big\n", "model:\n  ball_radius_m: -1\n", "colour: red\n",
     "primitives:\n  distance_parameter_m: 0\n", "verification:\n  workers: 1.5\n"],
)
def test_bad_config_is_refused_before_any_work(run_cli, pipeline_folder: Path, tmp_path: Path, text: str) -> None:
    config = tmp_path / "bad.yaml"
    config.write_text(text)
    output = tmp_path / "out.h5"
    result = run_cli("verify", pipeline_folder / "policies.h5", "--config", config, "-o", output)
    assert result.code == EXIT_USER_ERROR and "bad.yaml" in result.stderr
    assert result.stderr.count("\n") == 1 and not output.exists()


@pytest.mark.parametrize(
    ("args", "fragment"),
    [(("--goal", "9,9"), "outside"), (("--goal", "1.25,1.25"), "obstacle"), (("--goal", "two,2"), "not a number"),
     (("--goal", "2,2", "--start", "1.25,1.25"), "start")],
)
def test_bad_goals_and_starts(run_cli, pipeline_folder: Path, tmp_path: Path, args: tuple[str, ...], fragment: str) -> None:
    output = tmp_path / "tree.h5"
    result = run_cli("plan", pipeline_folder / "graph.h5", *args, "-o", output)
    assert result.code == EXIT_USER_ERROR and fragment in result.stderr, result.stderr
    assert result.stderr.count("\n") == 1 and not output.exists()


EXPORT_INPUTS = {"tree": ("tree_corpus.h5", "graph.h5", "verified.h5"), "library": ("library.h5", "verified.h5",
                                                                                      "graph.h5")}
"""What ``export`` reads: the input, the upstream it records, a kind it does not export."""


@pytest.mark.parametrize(("kind", "damage"), [(k, d) for k in EXPORT_INPUTS for d in DAMAGES])
def test_export_refuses_a_damaged_input(run_cli, pipeline_folder: Path, tmp_path: Path, kind: str, damage: str) -> None:
    source = damaged_copy(pipeline_folder, tmp_path, *EXPORT_INPUTS[kind], damage)
    output = tmp_path / "out" / "export.mcap"
    output.parent.mkdir()
    result = run_cli("export", source, "-o", output)
    assert result.code == EXIT_USER_ERROR, (result.stdout, result.stderr)
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and str(source) in lines[0] and "Traceback" not in result.stderr, lines
    assert list(output.parent.iterdir()) == []


@pytest.mark.parametrize(
    ("args", "fragment"),
    [(("--format", "pdf"), "--format pdf"),
     (("--format", "csv", "-o", "{out}/tree.csv"), "CSV holds a run's ticks"),
     (("--format", "mcap", "-o", "{out}/tree.csv"), "must end in .mcap"),
     (("-o", "{out}/tree.txt", "--format", "csv"), "must end in .csv"),
     (("-o", "{out}/missing/tree.mcap"), "does not exist"),
     (("-o", "{out}"), "is a folder")],
)
def test_export_refuses_bad_options(run_cli, pipeline_folder: Path, tmp_path: Path, args: tuple[str, ...],
                                    fragment: str) -> None:
    result = run_cli("export", pipeline_folder / "tree_corpus.h5", *(a.format(out=tmp_path) for a in args))
    assert result.code == EXIT_USER_ERROR and fragment in result.stderr, result.stderr
    assert result.stderr.count("\n") == 1 and "Traceback" not in result.stderr
    assert list(tmp_path.iterdir()) == []


def test_export_of_a_missing_file(run_cli, tmp_path: Path) -> None:
    missing = tmp_path / "nowhere.h5"
    result = run_cli("export", missing, "-o", tmp_path / "out.mcap")
    assert result.code == EXIT_USER_ERROR and f"{missing}: no such file" in result.stderr
    assert result.stderr.count("\n") == 1 and list(tmp_path.iterdir()) == []
