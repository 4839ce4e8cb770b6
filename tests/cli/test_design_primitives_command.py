"""``ballbotnav design-primitives`` end to end on a small palette, and ``check`` of its physics."""

from __future__ import annotations

import json
from pathlib import Path

import h5py
import numpy as np
import pytest

from ballbotnav.artifacts import file_sha256, open_artifact
from ballbotnav.artifacts.primitives_io import read_primitives

EXIT_PROBLEMS = 1
EXIT_USER_ERROR = 2
GRID_TOL_M = 1e-9
INFEASIBLE_MAX_ITERATIONS = 40
"""IPOPT iterations for the dash that cannot be designed: it fails at the limit, whatever the limit."""

SMALL_PALETTE = """\
primitives:
  primitives:
    - {name: rest, role: trim, steps: [0, 0]}
    - {name: cruise_x, role: trim, steps: [1, 0], start_velocity: [0.5, 0.0], end_velocity: [0.5, 0.0]}
    - {name: move_x1, role: maneuver, steps: [1, 0], duration_s: 2.5}
    - {name: start_x, role: maneuver, steps: [2, 0], end_velocity: [0.5, 0.0], duration_s: 4.0}
"""


@pytest.fixture(scope="module")
def small_palette(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    folder = tmp_path_factory.mktemp("design")
    config = folder / "small.yaml"
    config.write_text(SMALL_PALETTE)
    return config, folder / "primitives.h5"


@pytest.fixture(scope="module")
def designed(small_palette: tuple[Path, Path]) -> Path:
    from ballbotnav.cli.app import main

    config, output = small_palette
    with pytest.raises(SystemExit) as exit_info:
        main(["design-primitives", "--config", str(config), "-o", str(output), "--workers", "1", "--no-progress"])
    assert exit_info.value.code in (0, None)
    return output


def test_artifact_holds_the_palette_in_order(designed: Path) -> None:
    with open_artifact(designed, "primitives") as artifact:
        primitives = read_primitives(artifact)
        assert "model:" in artifact.provenance.config_yaml and "primitives:" in artifact.provenance.config_yaml
    assert primitives.names == ("rest", "cruise_x", "move_x1", "start_x")
    start = primitives["start_x"]
    np.testing.assert_allclose(start.position[-1], [1.0, 0.0, 0.5, 0.0], atol=GRID_TOL_M)
    np.testing.assert_allclose(start.position[0], [0.0, 0.0, 0.0, 0.0], atol=GRID_TOL_M)


def test_check_passes_and_json_summary(run_cli, designed: Path, small_palette: tuple[Path, Path]) -> None:
    assert run_cli("check", designed).code == 0
    info = json.loads(run_cli("inspect", designed, "--json").stdout)
    assert info["attributes"]["distance_parameter_m"] == 0.5


def test_check_finds_tampered_physics(run_cli, designed: Path, tmp_path: Path) -> None:
    tampered = tmp_path / "tampered.h5"
    tampered.write_bytes(designed.read_bytes())
    with h5py.File(tampered, "a") as handle:
        shape = handle["primitives/move_x1/shape"]
        values = shape[()]
        values[:, 1] *= 1.5  # the pitch no longer matches the acceleration
        shape[...] = values
    result = run_cli("check", tampered)
    assert result.code == EXIT_PROBLEMS
    assert "move_x1" in result.stdout and "residual" in result.stdout


def test_infeasible_design_exits_2_and_writes_nothing(run_cli, tmp_path: Path, designed: Path) -> None:
    config = tmp_path / "too_fast.yaml"
    config.write_text(
        "primitives:\n  primitives:\n    - {name: rest, role: trim}\n"
        "    - {name: dash_x3, role: maneuver, steps: [3, 0], duration_s: 0.6}\n"
        # the solve fails at the iteration limit however high it is (300 by default): a low one fails sooner
        f"  planner:\n    max_iterations: {INFEASIBLE_MAX_ITERATIONS}\n"
    )
    output = tmp_path / "out.h5"
    output.write_bytes(designed.read_bytes())
    before = file_sha256(output)
    result = run_cli("design-primitives", "--config", config, "-o", output, "--workers", "1", "--no-progress")
    assert result.code == EXIT_USER_ERROR
    assert result.stderr.count("\n") == 1 and "dash_x3" in result.stderr
    assert file_sha256(output) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.h5", "too_fast.yaml"]


def test_bad_palette_config_exits_2(run_cli, tmp_path: Path) -> None:
    config = tmp_path / "bad.yaml"
    config.write_text("primitives:\n  primitives:\n    - {name: rest, role: trim, steps: [0, 0], colour: red}\n")
    result = run_cli("design-primitives", "--config", config, "-o", tmp_path / "p.h5")
    assert result.code == EXIT_USER_ERROR and "colour" in result.stderr
    assert not (tmp_path / "p.h5").exists()


FREE_ENDS = "\n  planner:\n    end_conditions: free\n"
"""Appended to the small palette's ``primitives`` section: the comparison mode's free ends."""

FREE_START_LEAN_RAD = 1e-3
"""A free-end maneuver already leans by more than this when it starts."""


def test_free_end_palette_checks_clean_and_reports_its_junction_steps(
    run_cli, small_palette: tuple[Path, Path], tmp_path: Path
) -> None:
    config = tmp_path / "free.yaml"
    config.write_text(SMALL_PALETTE + FREE_ENDS)
    primitives, policies = tmp_path / "primitives.h5", tmp_path / "policies.h5"
    assert run_cli("design-primitives", "-c", config, "-o", primitives, "-j", "1", "--no-progress").code == 0
    with open_artifact(primitives, "primitives") as artifact:
        move = read_primitives(artifact)["move_x1"]
    assert np.hypot(*move.shape[0, :2]) > FREE_START_LEAN_RAD  # not a trim state
    # the recorded config says the ends are free, so check does not demand trim ends
    result = run_cli("check", primitives)
    assert result.code == 0, result.stdout + result.stderr
    result = run_cli("synthesize-policies", primitives, "-c", config, "-o", policies, "--json", "--no-progress")
    assert result.code == 0, result.stderr
    summary = json.loads(result.stdout)
    assert summary["max_junction_step_deg"] > 0.1
    assert summary["max_junction_step_at"][0] in ("move_x1", "start_x")
