"""``simulate`` and ``run --driver sim`` on the small lab library: the run log and its outcome."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from ballbotnav.artifacts import open_artifact
from ballbotnav.artifacts.run_io import read_events

EXIT_USER_ERROR = 2
GOAL_TOL_M = 0.1
LEAN_LIMIT_DEG = 5.0


@pytest.fixture(scope="module")
def tree(small_library) -> Path:
    from ballbotnav.cli.app import main

    _, graph = small_library
    output = graph.parent / "tree_execute.h5"
    with pytest.raises(SystemExit) as exit_info:
        main(["plan", str(graph), "--goal", "2,2", "-o", str(output)])
    assert exit_info.value.code in (0, None)
    return output


def test_simulate_reaches_the_goal_and_logs_it(run_cli, tree: Path, tmp_path: Path) -> None:
    output = tmp_path / "run.h5"
    result = run_cli("simulate", tree, "--start", "3,2", "-o", output, "--json")
    assert result.code == 0, result.stderr
    summary = json.loads(result.stdout)
    assert summary["outcome"] == "reached_goal"
    assert summary["peak_lean_deg"] <= LEAN_LIMIT_DEG
    with open_artifact(output, "run") as artifact:
        state = artifact.read("state")
        assert artifact.attr("/", "outcome") == "reached_goal" and artifact.attr("/", "driver") == "sim"
        kinds = [kind for _, kind, _, _ in read_events(artifact)]
    assert np.hypot(*(state[-1, :2] - [2.0, 2.0])) < GOAL_TOL_M
    assert "goal_reached" in kinds
    assert run_cli("check", output).code == 0


def test_bad_start_and_force_exit_2(run_cli, tree: Path, tmp_path: Path) -> None:
    for args, fragment in (
        (("--start", "1,b"), "not a number"),
        (("--start", "1,2", "--push", "1:0:0"), "T:FX,FY:DURATION"),
        ((), "--start"),
    ):
        output = tmp_path / "run.h5"
        result = run_cli("simulate", tree, *args, "-o", output)
        assert result.code == EXIT_USER_ERROR and fragment in result.stderr, result.stderr
        assert not output.exists()


def test_surveillance_task_replans_at_every_goal(run_cli, tree: Path, tmp_path: Path) -> None:
    task = tmp_path / "task.yaml"
    task.write_text(
        "surveillance:\n  loops: 2\n  goals:\n"
        "    - {position: [2.0, 2.0], velocity: [0.0, 0.0]}\n"
        "    - {position: [3.0, 2.0], velocity: [0.0, 0.0]}\n"
    )
    output = tmp_path / "patrol.h5"
    result = run_cli("simulate", tree, "--start", "3,2", "--task", task, "-o", output, "--json")
    assert result.code == 0, result.stderr
    summary = json.loads(result.stdout)
    assert summary["outcome"] == "reached_goal" and summary["goals_reached"] == 4
    assert len(summary["replanning_ms"]) == 4 and summary["events"]["replan"] == 4
    with open_artifact(output, "run") as artifact:
        assert len(artifact.attr("/", "replanning_ms")) == 4


def test_bad_task_file_exits_2(run_cli, tree: Path, tmp_path: Path) -> None:
    task = tmp_path / "task.yaml"
    task.write_text("surveillance:\n  loops: 0\n  goals: []\n")
    result = run_cli("simulate", tree, "--start", "3,2", "--task", task, "-o", tmp_path / "r.h5")
    assert result.code == EXIT_USER_ERROR and "task.yaml" in result.stderr


def test_a_shove_beyond_the_limit_is_logged_as_a_fall(run_cli, tree: Path, tmp_path: Path) -> None:
    output = tmp_path / "run.h5"
    result = run_cli("simulate", tree, "--start", "3,2", "--push", "1:0,400:0.3", "-o", output, "--json")
    assert result.code in (0, 3), result.stderr  # exit 3 once every outcome but reached_goal maps to it
    summary = json.loads(result.stdout)
    assert summary["outcome"] == "fell" and "fell" in summary["message"]
    with open_artifact(output, "run") as artifact:
        assert artifact.attr("/", "outcome") == "fell" and "beyond the plant's limit" in artifact.attr("/", "message")
        assert "fell" in [kind for _, kind, _, _ in read_events(artifact)]


def test_task_file_obstacles_join_the_command_line_ones(run_cli, tree: Path, tmp_path: Path) -> None:
    task = tmp_path / "task.yaml"
    task.write_text(
        "obstacles:\n"
        "  - '0.5:2.45,2.0:0.1::4.0'\n"  # not the --obstacle form: refused below
    )
    result = run_cli("simulate", tree, "--start", "3,2", "--task", task, "-o", tmp_path / "bad.h5")
    assert result.code == EXIT_USER_ERROR and "obstacles[0]" in result.stderr, result.stderr
    task.write_text(
        "obstacles:\n"
        "  - {appear_s: 0.5, center: [2.3, 2.6], radius: 0.05, disappear_s: 4.0}\n"
        "  - '0.2:5.0,5.0:0.4x0.2'\n"
    )
    output = tmp_path / "run.h5"
    result = run_cli("simulate", tree, "--start", "3,2", "--task", task, "--obstacle", "0:4.5,4.5:0.1", "-o", output,
                     "--json")
    assert result.code == 0, result.stderr
    summary = json.loads(result.stdout)
    assert summary["outcome"] == "reached_goal" and summary["min_obstacle_clearance_m"] > 0.0
    with open_artifact(output, "run") as artifact:
        reasons = [reason for _, kind, _, reason in read_events(artifact) if kind == "obstacle"]
    assert any(reason.startswith("3 obstacle(s)") for reason in reasons), reasons  # the file's two and the option's


@pytest.mark.parametrize(
    ("text", "fragment"),
    [
        ("obstacles: {a: 1}\n", "obstacles: expected a list"),
        ("obstacles:\n  - {center: [1, 1]}\n", "obstacles[0]: give either 'radius'"),
        ("obstacles:\n  - {center: [1, 1], radius: 0.1, size: [1, 1]}\n", "obstacles[0]: give either"),
        ("obstacles:\n  - {center: [1, 1], radius: -0.1}\n", "obstacles[0]: obstacle size must be finite and > 0"),
        ("obstacles:\n  - {center: [1, 1], radius: 0.1, colour: red}\n", "obstacles[0]: unknown key 'colour'"),
        ("obstacles:\n  - {center: [1], radius: 0.1}\n", "obstacles[0]:"),
        ("obstacles:\n  - 42\n", "obstacles[0]: expected the --obstacle text or a mapping"),
        ("patrol: {}\n", "a task file has the sections 'surveillance' and/or 'obstacles'"),
    ],
)
def test_bad_task_obstacles_exit_2(run_cli, tree: Path, tmp_path: Path, text: str, fragment: str) -> None:
    task = tmp_path / "task.yaml"
    task.write_text(text)
    output = tmp_path / "run.h5"
    result = run_cli("simulate", tree, "--start", "3,2", "--task", task, "-o", output)
    assert result.code == EXIT_USER_ERROR and fragment in result.stderr, result.stderr
    assert result.stderr.count("\n") == 1 and not output.exists()
