"""Refusals before any work: an artifact output not named ``*.h5``/``*.hdf5``, a rotated map.

Each refusal is exit 2 with one line on stderr naming the path (and the value),
no traceback, no output file, and the inputs untouched.
"""

from __future__ import annotations

import hashlib
import shutil
from pathlib import Path

import pytest

EXIT_USER_ERROR = 2
LAB = Path(__file__).resolve().parents[2] / "maps" / "lab.yaml"

# command, its input (in the small pipeline's folder; None: none), extra arguments
STAGES = {
    "design-primitives": (None, ()),
    "synthesize-policies": ("primitives.h5", ()),
    "verify": ("policies.h5", ()),
    "instantiate": ("verified.h5", ("--map", str(LAB))),
    "graph": ("library.h5", ()),
    "plan": ("graph.h5", ("--goal", "2,2")),
    "simulate": ("tree_refusals.h5", ("--start", "3,2")),
    "run": ("tree_refusals.h5", ("--driver", "sim", "--start", "3,2")),
}
BAD_NAMES = ("result.yaml", "result", "result.h5.bak", "result.png")


@pytest.fixture(scope="module")
def folder(plan_lab) -> Path:
    return plan_lab("tree_refusals.h5").parent


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _assert_one_line(stderr: str, *fragments: str) -> None:
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in stderr, stderr
    for fragment in fragments:
        assert fragment in lines[0], (fragment, lines[0])


@pytest.mark.parametrize("name", BAD_NAMES)
@pytest.mark.parametrize("stage", STAGES)
def test_output_without_hdf5_suffix_is_refused(run_cli, folder: Path, tmp_path: Path, stage: str, name: str) -> None:
    source, extra = STAGES[stage]
    inputs = [] if source is None else [folder / source]
    before = [_digest(path) for path in inputs]
    output = tmp_path / "out" / name
    output.parent.mkdir()
    result = run_cli(stage, *inputs, *extra, "-o", output)
    assert result.code == EXIT_USER_ERROR, (result.stdout, result.stderr)
    _assert_one_line(result.stderr, str(output), ".h5")
    assert list(output.parent.iterdir()) == []
    assert [_digest(path) for path in inputs] == before


@pytest.mark.parametrize("name", ["tree.hdf5", "TREE.H5"])
def test_hdf5_suffixes_are_accepted(run_cli, folder: Path, tmp_path: Path, name: str) -> None:
    output = tmp_path / name
    result = run_cli("plan", folder / "graph.h5", "--goal", "2,2", "-o", output)
    assert result.code == 0, result.stderr
    assert output.is_file()


@pytest.mark.parametrize("yaw", ["0.3", "-1.5707963", "3.14159"])
def test_map_with_rotated_origin_is_refused(run_cli, folder: Path, tmp_path: Path, yaw: str) -> None:
    shutil.copy(LAB.with_suffix(".pgm"), tmp_path / "lab.pgm")
    rotated = tmp_path / "rotated.yaml"
    text = LAB.read_text(encoding="utf-8")
    assert "origin:" in text
    rotated.write_text(
        "\n".join(_with_yaw(line, yaw) if line.startswith("origin:") else line for line in text.splitlines()) + "\n",
        encoding="utf-8",
    )
    before = _digest(rotated)
    output = tmp_path / "library.h5"
    result = run_cli("instantiate", folder / "verified.h5", "--map", rotated, "-o", output)
    assert result.code == EXIT_USER_ERROR, (result.stdout, result.stderr)
    _assert_one_line(result.stderr, str(rotated), f"yaw {yaw}")
    assert not output.exists() and _digest(rotated) == before


def _with_yaw(line: str, yaw: str) -> str:
    x, y, _ = line.split("[", 1)[1].split("]", 1)[0].split(",")
    return f"origin: [{x.strip()}, {y.strip()}, {yaw}]"
