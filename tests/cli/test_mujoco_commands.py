"""``--driver mujoco`` in ``simulate``, ``run`` and ``campaign``, and ``sim2sim``, on the small lab library."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from ballbotnav.artifacts import open_artifact

pytest.importorskip("mujoco")

EXIT_USER_ERROR = 2
EXIT_GOAL_NOT_REACHED = 3
GOAL_TOL_M = 0.1
LEAN_LIMIT_DEG = 5.0
SIM_TO_SIM_DEVIATION_TOL_M = 0.01
"""On the default floor the two robots stay within 1 cm of each other (measured about 1 mm)."""
ROLLING_SLIP_TOL_M_S = 0.02
"""... and MuJoCo's ball rolls: its contact slides at most 2 cm/s."""


@pytest.fixture(scope="module")
def tree(plan_lab) -> Path:
    return plan_lab("tree_mujoco.h5")


def test_simulate_on_mujoco_reaches_the_goal_and_logs_the_driver(run_cli, tree: Path, tmp_path: Path) -> None:
    output = tmp_path / "run.h5"
    result = run_cli("simulate", tree, "--driver", "mujoco", "--start", "3,2", "-o", output, "--json")
    assert result.code == 0, result.stderr
    summary = json.loads(result.stdout)
    assert summary["outcome"] == "reached_goal" and summary["peak_lean_deg"] <= LEAN_LIMIT_DEG
    with open_artifact(output, "run") as artifact:
        assert artifact.attr("/", "driver") == "mujoco"
        assert "mujoco:" in str(artifact.attr("/", "config_yaml"))
        state = artifact.read("state")
    assert np.hypot(*(state[-1, :2] - [2.0, 2.0])) < GOAL_TOL_M
    assert run_cli("check", output).code == 0


@pytest.mark.parametrize("command", [("simulate", "-o"), ("run", "-o"), ("campaign", "--start")])
def test_an_unknown_driver_exits_2_naming_it(run_cli, tree: Path, tmp_path: Path, command: tuple[str, str]) -> None:
    name, option = command
    value = str(tmp_path / "run.h5") if option == "-o" else "3,2"
    result = run_cli(name, tree, "--driver", "bullet", option, value)
    assert result.code == EXIT_USER_ERROR
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "'bullet'" in lines[0] and "mujoco" in lines[0], result.stderr


def test_a_bad_mujoco_setting_exits_2_naming_the_key(run_cli, tree: Path, tmp_path: Path) -> None:
    config = tmp_path / "bad.yaml"
    config.write_text("mujoco:\n  condim: 5\n")
    result = run_cli("simulate", tree, "--driver", "mujoco", "--start", "3,2", "-c", config, "-o", tmp_path / "r.h5")
    assert result.code == EXIT_USER_ERROR and "mujoco.condim" in result.stderr, result.stderr


@pytest.mark.slow
def test_campaign_on_mujoco_names_its_driver(run_cli, tree: Path) -> None:
    result = run_cli("campaign", tree, "--driver", "mujoco", "-n", "1", "--start", "3,2", "--no-progress", "--json")
    assert result.code == 0, result.stderr
    summary = json.loads(result.stdout)
    assert summary["driver"] == "mujoco" and summary["overall"]["runs"] == 1


@pytest.mark.slow
def test_sim2sim_compares_both_drivers(run_cli, tree: Path, tmp_path: Path) -> None:
    config = tmp_path / "one_start.yaml"
    config.write_text(
        "demo:\n  starts:\n    - {x: 3.0, y: 2.0}\n  drag_start: {x: 3.0, y: 2.0}\n"
        "  drag: {kind: drag, start_s: 0.5, duration_s: 0.6, force_xy: [0.0, 20.0], ramp_s: 0.1}\n"
    )
    result = run_cli("sim2sim", tree, "-c", config, "--no-progress", "--json")
    assert result.code == 0, result.stdout + result.stderr
    summary = json.loads(result.stdout)
    assert summary["success"] and [e["experiment"] for e in summary["experiments"]] == ["point_point_1", "drag"]
    for experiment in summary["experiments"]:
        assert experiment["max_deviation_m"] < SIM_TO_SIM_DEVIATION_TOL_M
        assert experiment["sim"]["max_slip_m_s"] is None  # the Lagrangian model cannot slip
        assert 0.0 <= experiment["mujoco"]["max_slip_m_s"] < ROLLING_SLIP_TOL_M_S
        assert experiment["mujoco"]["travel_m"] > 0.5
        assert experiment["mujoco"]["outcome"] == "reached_goal"


def test_on_ice_simulate_on_mujoco_reports_a_fall_and_exits_3(run_cli, tree: Path, tmp_path: Path) -> None:
    """mu = 0.02 is far below the ~0.05 a run needs: the ball spins through, the robot falls, and says so."""
    config = tmp_path / "ice.yaml"
    config.write_text("mujoco:\n  friction: 0.02\n")
    output = tmp_path / "run.h5"
    result = run_cli("simulate", tree, "--driver", "mujoco", "--start", "3,2", "-c", config, "-o", output, "--json")
    assert result.code == EXIT_GOAL_NOT_REACHED, result.stderr
    summary = json.loads(result.stdout)
    assert summary["outcome"] == "fell" and "fell" in summary["message"]
    with open_artifact(output, "run") as artifact:
        assert artifact.attr("/", "outcome") == "fell"
