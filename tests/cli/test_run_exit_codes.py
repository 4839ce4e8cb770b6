"""Exit codes of ``simulate`` and ``run``: 0 when every goal is reached, 3 for any other outcome.

A run that ends without reaching its goal is not a crash: its log is written
(with the outcome) and ``check`` accepts it; only the exit code tells a script.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pytest

from ballbotnav.artifacts import open_artifact
from ballbotnav.runtime.execution import OUTCOMES
from ballbotnav.stages import execute as execute_stage

EXIT_GOAL_NOT_REACHED = 3
REACHED = "reached_goal"
UNREACHABLE_START = "3,2,0.4,-0.4"
"""At (3, 2) m but moving diagonally at 0.57 m/s: no start domain of the small palette holds it."""


@pytest.fixture(scope="module")
def tree(plan_lab) -> Path:
    return plan_lab("tree_exit_codes.h5")


def _config(folder: Path, **execution: float) -> Path:
    path = folder / "execution.yaml"
    path.write_text("execution:\n" + "".join(f"  {key}: {value}\n" for key, value in execution.items()))
    return path


def _outcome(path: Path) -> str:
    with open_artifact(path, "run") as artifact:
        return str(artifact.attr("/", "outcome"))


@pytest.mark.parametrize("command", [("simulate",), ("run", "--driver", "sim")])
def test_start_no_domain_holds_exits_3_and_logs_balancing(run_cli, tree: Path, tmp_path: Path, command) -> None:
    output = tmp_path / "run.h5"
    config = _config(tmp_path, balancing_timeout_s=0.5)
    with config.open("a") as text:  # without approach moves the robot only balances there
        text.write("supervisor:\n  approach:\n    enabled: false\n")
    result = run_cli(*command, tree, "--start", UNREACHABLE_START, "-c", config, "-o", output, "--json")
    assert result.code == EXIT_GOAL_NOT_REACHED, (result.stdout, result.stderr)
    assert result.stderr == "" and json.loads(result.stdout)["outcome"] == "balancing"
    assert _outcome(output) == "balancing"
    assert not output.with_name(output.name + ".partial").exists()
    assert run_cli("check", output).code == 0


def test_timeout_exits_3_and_logs_timeout(run_cli, tree: Path, tmp_path: Path) -> None:
    output = tmp_path / "run.h5"
    result = run_cli("simulate", tree, "--start", "3,2", "-c", _config(tmp_path, timeout_s=0.5), "-o", output)
    assert result.code == EXIT_GOAL_NOT_REACHED, (result.stdout, result.stderr)
    assert result.stdout.startswith("timeout:") and result.stderr == ""
    assert _outcome(output) == "timeout"


@pytest.mark.parametrize("outcome", [o for o in OUTCOMES if o != REACHED])
def test_every_outcome_but_reaching_exits_3(
    run_cli, tree: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, outcome: str
) -> None:
    real_supervise = execute_stage.supervise

    def ends_otherwise(*args, **kwargs):  # type: ignore[no-untyped-def]
        return dataclasses.replace(real_supervise(*args, **kwargs), outcome=outcome, message=f"forced {outcome}")

    monkeypatch.setattr(execute_stage, "supervise", ends_otherwise)
    output = tmp_path / "run.h5"
    result = run_cli("simulate", tree, "--start", "3,2", "-o", output)
    assert result.code == EXIT_GOAL_NOT_REACHED and result.stdout.startswith(f"{outcome}:"), result.stdout
    assert _outcome(output) == outcome


def test_reaching_the_goal_exits_0(run_cli, tree: Path, tmp_path: Path) -> None:
    output = tmp_path / "run.h5"
    result = run_cli("simulate", tree, "--start", "3,2", "-o", output)
    assert result.code == 0 and result.stdout.startswith(f"{REACHED}:"), (result.stdout, result.stderr)
