"""verify on a robot that is not the design: plant files, sweeps, refusals, and the failure bound it states."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import h5py
import pytest

from ballbotnav.artifacts import open_artifact
from ballbotnav.artifacts.policies_io import read_verification
from ballbotnav.model.params import BallbotParams
from ballbotnav.policies.settings import VerificationConfig
from ballbotnav.policies.tasks import failure_bound

EXIT_USER_ERROR = 2
HEAVY_FACTOR = 1.4
SLIGHTLY_HEAVY_FACTOR = 1.05


def _copy_inputs(small_pipeline, folder: Path) -> Path:
    for name in ("primitives.h5", "policies.h5"):
        shutil.copy(small_pipeline.folder / name, folder / name)
    return folder / "policies.h5"


def _fast(folder: Path) -> Path:
    config = folder / "fast.yaml"
    config.write_text(
        "verification:\n  surface_samples: 12\n  interior_samples: 4\n  screening_samples: 8\n"
        "  quarter_turn: false\n  bisection_steps: 1\n  size_domains: false\n  workers: 1\n  switch_samples: 0\n"
    )
    return config


def test_a_config_that_changes_the_model_is_refused(run_cli, small_pipeline, tmp_path: Path) -> None:
    policies = _copy_inputs(small_pipeline, tmp_path)
    heavy = tmp_path / "heavy.yaml"
    heavy.write_text(f"model:\n  body_mass_kg: {HEAVY_FACTOR * BallbotParams().body_mass_kg:.3f}\n")
    result = run_cli("verify", policies, "-c", heavy, "-o", tmp_path / "v.h5")
    assert result.code == EXIT_USER_ERROR and result.stderr.count("\n") == 1
    assert "model.body_mass_kg" in result.stderr and "policies.h5" in result.stderr and "--plant" in result.stderr
    assert not (tmp_path / "v.h5").exists()


def test_a_config_that_changes_the_balancing_controller_is_refused(run_cli, small_pipeline, tmp_path: Path) -> None:
    """``balancing`` is part of the design as much as ``model``: the policies were synthesised for it."""
    policies = _copy_inputs(small_pipeline, tmp_path)
    stiffer = tmp_path / "stiffer.yaml"
    stiffer.write_text("balancing:\n  r_weight: 0.5\n")
    result = run_cli("verify", policies, "-c", stiffer, "-o", tmp_path / "v.h5")
    assert result.code == EXIT_USER_ERROR and result.stderr.count("\n") == 1
    assert "balancing.r_weight" in result.stderr and "policies.h5" in result.stderr
    assert not (tmp_path / "v.h5").exists()


def test_a_heavy_plant_fails_and_names_the_policies(run_cli, small_pipeline, tmp_path: Path) -> None:
    policies = _copy_inputs(small_pipeline, tmp_path)
    plant = tmp_path / "plant.yaml"
    plant.write_text(f"model:\n  body_mass_kg: {HEAVY_FACTOR * BallbotParams().body_mass_kg:.3f}\n")
    result = run_cli("verify", policies, "-c", _fast(tmp_path), "--plant", plant, "-o", tmp_path / "v.h5")
    assert result.code == EXIT_USER_ERROR and result.stderr.count("\n") == 1, result.stderr
    assert "move_x1" in result.stderr and not (tmp_path / "v.h5").exists()


@pytest.mark.slow
def test_a_plant_is_recorded_and_check_resimulates_on_it(run_cli, small_pipeline, tmp_path: Path) -> None:
    policies = _copy_inputs(small_pipeline, tmp_path)
    plant = tmp_path / "plant.yaml"
    mass = SLIGHTLY_HEAVY_FACTOR * BallbotParams().body_mass_kg
    plant.write_text(f"model:\n  body_mass_kg: {mass:.4f}\n")
    output = tmp_path / "verified.h5"
    result = run_cli("verify", policies, "-c", _fast(tmp_path), "--plant", plant, "-o", output, "--json")
    assert result.code == 0, result.stderr
    summary = json.loads(result.stdout)
    assert summary["plant"]["body_mass_kg"] == pytest.approx(mass, rel=1e-4)
    with open_artifact(output, "verified") as artifact:
        stored = read_verification(artifact, VerificationConfig())
    assert stored.plant is not None and stored.plant.body_mass_kg == pytest.approx(mass, rel=1e-4)
    assert run_cli("check", output).code == 0
    with h5py.File(output, "a") as handle:  # forget the plant: the re-simulation no longer matches
        handle.attrs["plant"] = "design"
    assert run_cli("check", output).code == 1


@pytest.mark.slow
def test_sweep_reports_every_plant_and_the_failure_bound(run_cli, small_pipeline, tmp_path: Path) -> None:
    policies = _copy_inputs(small_pipeline, tmp_path)
    output = tmp_path / "verified.h5"
    result = run_cli(
        "verify", policies, "-c", _fast(tmp_path), "-o", output, "--json",
        "--plant-sweep", "body_mass_kg=+40%", "--plant-sweep", "com_height_m=-5%",
    )
    assert result.code == 0, result.stderr
    summary = json.loads(result.stdout)
    plants = {row["plant"]: row for row in summary["robustness"]}
    assert set(plants) == {"body_mass_kg+40%", "com_height_m-5%"}
    assert "move_x1" in plants["body_mass_kg+40%"]["failing"]
    for row in summary["policies"]:
        assert row["failure_bound"] == pytest.approx(failure_bound(row["failures"], row["samples"]))
    with h5py.File(output, "r") as handle:
        assert handle.attrs["failure_bound"] == pytest.approx(summary["failure_bound"])
        labels = sorted(handle["robustness"][g].attrs["label"] for g in handle["robustness"])
        assert labels == sorted(plants)


@pytest.mark.slow
def test_samples_option_sets_the_samples_per_policy(run_cli, small_pipeline, tmp_path: Path) -> None:
    policies = _copy_inputs(small_pipeline, tmp_path)
    result = run_cli("verify", policies, "-c", _fast(tmp_path), "-n", "40", "-o", tmp_path / "v.h5", "--json")
    assert result.code == 0, result.stderr
    assert {row["samples"] for row in json.loads(result.stdout)["policies"]} == {40}
    assert run_cli("verify", policies, "-c", _fast(tmp_path), "-n", "5", "-o", tmp_path / "w.h5").code == 2


def test_check_resimulates_switch_samples(run_cli, small_pipeline, tmp_path: Path) -> None:
    """Forge only the switch family's stored outcomes: check must notice (it re-simulates switch samples too)."""
    from ballbotnav.policies.funnel import SWITCH

    for name in ("primitives.h5", "policies.h5", "verified.h5"):
        shutil.copy(small_pipeline.folder / name, tmp_path / name)
    forged = tmp_path / "verified.h5"
    assert run_cli("check", forged).code == 0
    with h5py.File(forged, "a") as handle:
        for name in handle["verification"]:
            group = handle["verification"][name]["samples"]
            switch = group["kind"][()] == SWITCH
            assert switch.any()
            radius = group["outer_radius"][()]
            radius[switch] *= 0.5
            group["outer_radius"][...] = radius
    result = run_cli("check", forged)
    assert result.code == 1 and "re-simulating" in result.stdout + result.stderr


GOAL_RATIO = 0.8
"""The default policies' goal-domain ratio: neighbouring rungs are at most 1 / GOAL_RATIO apart."""


@pytest.mark.slow
def test_ladder_records_verified_rungs_around_the_chosen_scale(run_cli, small_pipeline, tmp_path: Path) -> None:
    """Rungs above the chosen 0.15 m up to the largest passing scale, and below it down to the smallest."""
    policies = _copy_inputs(small_pipeline, tmp_path)
    config = _fast(tmp_path)
    config.write_text(config.read_text() + "  ladder_max_scale_m: 0.3\n  ladder_min_scale_m: 0.08\n")
    output = tmp_path / "verified.h5"
    result = run_cli("verify", policies, "-c", config, "--ladder", "-o", output, "--json")
    assert result.code == 0, result.stderr
    summary = json.loads(result.stdout)
    rungs = [row["scale_m"] for row in summary["ladder"]]
    assert rungs[0] > 0.15 and rungs == sorted(rungs, reverse=True)
    assert any(r == pytest.approx(0.15) for r in rungs) and 0.08 - 1e-9 <= rungs[-1] < 0.15
    assert all(b / a >= GOAL_RATIO - 1e-9 for a, b in zip(rungs, rungs[1:]))  # a goal domain fits the next rung
    assert all(row["passed"] for row in summary["ladder"])
    with h5py.File(output, "r") as handle:
        stored = handle["ladder"][()]
        assert stored[:, 0] == pytest.approx(rungs)
        for name in handle["verification"]:
            assert handle["verification"][name].attrs["largest_scale_m"] >= rungs[0] - 1e-9
    assert run_cli("check", output).code == 0
