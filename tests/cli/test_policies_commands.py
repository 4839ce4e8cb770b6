"""``synthesize-policies`` and ``verify`` end to end, and ``check`` re-simulating verification samples."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import h5py
import numpy as np

from ballbotnav.artifacts import file_sha256, open_artifact
from ballbotnav.artifacts.policies_io import read_policy_set, read_verification
from ballbotnav.policies.settings import VerificationConfig

EXIT_PROBLEMS = 1
EXIT_USER_ERROR = 2
GAIN_JUNCTION_TOL = 1e-9


def test_policies_artifact_round_trips_and_pins_gains(small_pipeline) -> None:
    with open_artifact(small_pipeline.policies, "policies") as artifact:
        policies = read_policy_set(artifact)
        assert artifact.provenance.inputs[0].kind == "primitives"
    assert policies.names == ("rest", "cruise_x", "move_x1", "start_x", "stop_x")
    rest_gain = policies["rest"].gain[0]
    np.testing.assert_allclose(policies["move_x1"].gain[-1], rest_gain, atol=GAIN_JUNCTION_TOL)
    np.testing.assert_allclose(policies["start_x"].gain[-1], policies["cruise_x"].gain[0], atol=GAIN_JUNCTION_TOL)


def test_verified_artifact_holds_reports(small_pipeline) -> None:
    with open_artifact(small_pipeline.verified, "verified") as artifact:
        result = read_verification(artifact, VerificationConfig())
        attrs = artifact.attrs("verification/move_x1")
        assert artifact.attr("/", "verified") is True or artifact.attr("/", "verified") == 1
    assert result.verified and result.scale_m > 0
    assert attrs["samples"] == result.report("move_x1").sample_count and attrs["failures"] == 0


def test_check_resimulates_and_catches_a_forged_outcome(run_cli, small_pipeline, tmp_path: Path) -> None:
    assert run_cli("check", small_pipeline.verified).code == 0
    forged = tmp_path / "verified.h5"
    shutil.copy(small_pipeline.verified, forged)
    shutil.copy(small_pipeline.policies, tmp_path / "policies.h5")
    shutil.copy(small_pipeline.primitives, tmp_path / "primitives.h5")
    with h5py.File(forged, "a") as handle:
        for name in handle["verification"]:
            radius = handle[f"verification/{name}/samples/outer_radius"]
            radius[...] = radius[()] * 0.5  # claims every funnel was twice as tight as it was
    result = run_cli("check", forged)
    assert result.code == EXIT_PROBLEMS and "disagrees with the stored outcome" in result.stdout


def test_verify_refuses_wrong_kind_and_stale_inputs(run_cli, small_pipeline, tmp_path: Path) -> None:
    result = run_cli("verify", small_pipeline.primitives, "-o", tmp_path / "v.h5")
    assert result.code == EXIT_USER_ERROR and "expected 'policies'" in result.stderr
    for name in ("primitives.h5", "policies.h5"):
        shutil.copy(small_pipeline.folder / name, tmp_path / name)
    with h5py.File(tmp_path / "primitives.h5", "a") as handle:
        handle.attrs["note"] = "edited after the policies were made"
    result = run_cli("verify", tmp_path / "policies.h5", "-o", tmp_path / "v.h5")
    assert result.code == EXIT_USER_ERROR and "stale" in result.stderr
    assert not (tmp_path / "v.h5").exists()


def test_synthesize_refuses_a_different_model(run_cli, small_pipeline, tmp_path: Path) -> None:
    config = tmp_path / "other.yaml"
    config.write_text("model:\n  body_mass_kg: 60.0\n")
    output = tmp_path / "p.h5"
    result = run_cli("synthesize-policies", small_pipeline.primitives, "-c", config, "-o", output)
    assert result.code == EXIT_USER_ERROR and "model" in result.stderr
    assert not output.exists()


def test_inspect_verified_json(run_cli, small_pipeline) -> None:
    info = json.loads(run_cli("inspect", small_pipeline.verified, "--json").stdout)
    assert info["kind"] == "verified" and info["inputs"][0]["kind"] == "policies"
    assert file_sha256(small_pipeline.policies) == info["inputs"][0]["sha256"]
