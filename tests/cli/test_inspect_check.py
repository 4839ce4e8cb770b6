"""``inspect`` and ``check`` on good, damaged and foreign artifacts."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

from ballbotnav import __version__
from ballbotnav.artifacts import write_artifact

EXIT_PROBLEMS = 1
EXIT_USER_ERROR = 2


def make_tree(path: Path) -> Path:
    with write_artifact(path, "tree", config_yaml="plan:\n  criterion: time\n") as out:
        out.attrs(goal_node=0, goal_state=[2.0, 2.0, 0.0, 0.0], criterion="time")
        out.dataset("next", np.array([-1, 0, 1]), units="index")
        out.dataset("cost_to_go", np.array([0.0, 1.0, 2.0]), units="s")
    return path


@pytest.fixture
def bad_files(tmp_path: Path) -> dict[str, Path]:
    empty = tmp_path / "empty.h5"
    empty.write_bytes(b"")
    noise = tmp_path / "noise.h5"
    noise.write_bytes(np.random.default_rng(1).bytes(1000))
    foreign = tmp_path / "foreign.h5"
    with h5py.File(foreign, "w") as handle:
        handle.attrs["kind"] = "spreadsheet"
    truncated = tmp_path / "truncated.h5"
    good = make_tree(tmp_path / "good.h5")
    truncated.write_bytes(good.read_bytes()[:700])
    return {"empty": empty, "noise": noise, "foreign": foreign, "truncated": truncated}


def test_version(run_cli) -> None:
    result = run_cli("--version")
    assert result.code == 0 and result.stdout.strip() == f"ballbotnav {__version__}"


def test_inspect_lists_provenance_and_datasets(run_cli, tmp_path: Path) -> None:
    path = make_tree(tmp_path / "tree.h5")
    text = run_cli("inspect", path)
    assert text.code == 0
    assert "tree artifact" in text.stdout and "cost_to_go" in text.stdout and " s" in text.stdout
    result = run_cli("inspect", path, "--json")
    info = json.loads(result.stdout)
    assert info["kind"] == "tree"
    assert info["provenance"]["ballbotnav_version"] == __version__
    assert {d["name"]: (d["shape"], d["units"]) for d in info["datasets"]} == {
        "next": ([3], "index"),
        "cost_to_go": ([3], "s"),
    }


def test_check_passes_a_sound_artifact(run_cli, tmp_path: Path) -> None:
    result = run_cli("check", make_tree(tmp_path / "tree.h5"))
    assert result.code == 0 and result.stdout.strip().endswith(": ok")


@pytest.mark.parametrize("name", ["empty", "noise", "foreign", "truncated"])
@pytest.mark.parametrize("command", ["inspect", "check"])
def test_unreadable_files_exit_2_with_one_line(run_cli, bad_files: dict[str, Path], name: str, command: str) -> None:
    result = run_cli(command, bad_files[name])
    assert result.code == EXIT_USER_ERROR
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and str(bad_files[name]) in lines[0]
    assert "Traceback" not in result.stderr


@pytest.mark.parametrize("command", ["inspect", "check"])
def test_wrong_kind_exits_2(run_cli, tmp_path: Path, command: str) -> None:
    result = run_cli(command, make_tree(tmp_path / "tree.h5"), "--kind", "graph")
    assert result.code == EXIT_USER_ERROR
    assert result.stderr.count("\n") == 1 and "expected 'graph'" in result.stderr


def test_check_reports_each_problem_and_exits_1(run_cli, tmp_path: Path) -> None:
    path = make_tree(tmp_path / "tree.h5")
    with h5py.File(path, "a") as handle:
        del handle["cost_to_go"]
        del handle.attrs["criterion"]
    result = run_cli("check", path)
    assert result.code == EXIT_PROBLEMS
    lines = result.stdout.strip().splitlines()
    assert any("missing dataset 'cost_to_go'" in line for line in lines)
    assert any("missing root attribute 'criterion'" in line for line in lines)


def test_check_follows_the_provenance_chain(run_cli, tmp_path: Path) -> None:
    from ballbotnav.artifacts import input_record, open_artifact

    upstream = make_tree(tmp_path / "up.h5")
    with open_artifact(upstream) as artifact:
        record = input_record(artifact, relative_to=tmp_path)
    down = tmp_path / "down.h5"
    with write_artifact(down, "tree", config_yaml="{}\n", inputs=(record,)) as out:
        out.attrs(goal_node=0, goal_state=[0.0, 0.0, 0.0, 0.0], criterion="time")
        out.dataset("next", np.array([-1]), units="index")
        out.dataset("cost_to_go", np.array([0.0]), units="s")
    assert run_cli("check", down).code == 0
    shutil.copy(make_tree(tmp_path / "other.h5"), upstream)
    with h5py.File(upstream, "a") as handle:
        handle.attrs["note"] = "edited"
    result = run_cli("check", down)
    assert result.code == EXIT_PROBLEMS and "stale" in result.stdout


def test_installed_script_prints_no_traceback(tmp_path: Path) -> None:
    noise = tmp_path / "noise.h5"
    noise.write_bytes(b"\x00garbage" * 10)
    quiet = subprocess.run(
        [sys.executable, "-m", "ballbotnav", "inspect", str(noise)], capture_output=True, text=True, check=False
    )
    assert quiet.returncode == EXIT_USER_ERROR
    assert quiet.stderr.strip().splitlines() == [f"ballbotnav: error: {noise}: not an HDF5 file (no HDF5 signature)"]
    loud = subprocess.run(
        [sys.executable, "-m", "ballbotnav", "--verbose", "inspect", str(noise)], capture_output=True, text=True, check=False
    )
    assert loud.returncode == EXIT_USER_ERROR and "Traceback" in loud.stderr
