"""``ballbotnav limit`` through the real command line."""

from __future__ import annotations

import json
import math

import pytest

EXIT_USER_ERROR = 2
ISSUE_17_TIME_S = 2.61
"""Issue #17's minimum time of 1 m (|lean| <= 5°, |lean rate| <= 20°/s, no cap)."""
ISSUE_REL_TOL = 0.01
"""Our figure (finer grid, nonlinear model) agrees with the issue's to this."""
PEAK_ABS_TOL = 1e-6


def test_limit_json_has_the_time_the_peaks_and_the_profile(run_cli) -> None:
    result = run_cli("limit", "--distance", "1", "--json")
    assert result.code == 0, result.stderr
    report = json.loads(result.stdout)
    assert report["minimum_time_s"] == pytest.approx(ISSUE_17_TIME_S, rel=ISSUE_REL_TOL)
    assert report["bound_s"] < report["minimum_time_s"]
    assert report["lean_limit_deg"] == 5.0 and report["lean_rate_limit_deg_s"] == 20.0
    assert report["peak_lean_deg"] == pytest.approx(5.0, abs=PEAK_ABS_TOL)
    assert report["peak_lean_rate_deg_s"] == pytest.approx(20.0, abs=PEAK_ABS_TOL)
    profile = report["profile"]
    assert profile["columns"] == ["t", "position", "velocity", "lean", "lean_rate", "torque"]
    rows = profile["rows"]
    assert rows[0][:5] == [0.0, 0.0, 0.0, 0.0, 0.0]
    assert rows[-1][0] == pytest.approx(report["minimum_time_s"]) and rows[-1][1] == pytest.approx(1.0)
    assert max(abs(row[2]) for row in rows) <= report["peak_speed_m_s"] + PEAK_ABS_TOL


def test_limit_text_names_the_time_and_the_peaks(run_cli, tmp_path) -> None:
    config = tmp_path / "lean.yaml"
    config.write_text("model:\n  primitive_lean_limit_deg: 4.0\n")
    result = run_cli("limit", "-d", "2", "--speed", "1.0", "-c", config)
    assert result.code == 0, result.stderr
    first, bound, peaks = result.stdout.strip().splitlines()
    assert "|lean| <= 4°" in first and "|speed| <= 1 m/s" in first and first.endswith(" s")
    assert "bang-bang bound" in bound and "peak speed" in peaks and "peak lean 4.00°" in peaks
    assert float(peaks.split("peak speed ")[1].split(" ")[0]) <= 1.0


@pytest.mark.parametrize(
    ("args", "names"),
    [
        (("-d", "-1"), "--distance -1"),
        (("-d", "0"), "--distance 0"),
        (("-d", "nan"), "--distance nan"),
        (("-d", "inf"), "--distance inf"),
        (("-d", "1", "--lean-deg", "90"), "--lean-deg 90"),
        (("-d", "1", "--lean-deg", "-5"), "--lean-deg -5"),
        (("-d", "1", "--lean-rate-deg-s", "0"), "--lean-rate-deg-s 0"),
        (("-d", "1", "--speed", "-0.5"), "--speed -0.5"),
        (("-d", "one"), "--distance"),
        ((), "--distance"),
    ],
)
def test_bad_limits_exit_2_with_one_line(run_cli, args: tuple[str, ...], names: str) -> None:
    result = run_cli("limit", *args)
    assert result.code == EXIT_USER_ERROR, (result.stdout, result.stderr)
    assert result.stderr.count("\n") == 1 and names in result.stderr and "Traceback" not in result.stderr


def test_the_command_default_lean_rate_is_the_solver_s() -> None:
    from ballbotnav.cli.limit import DEFAULT_LEAN_RATE_DEG_S
    from ballbotnav.primitives.minimum_time import (
        DEFAULT_LEAN_RATE_LIMIT_DEG_S,
        MinimumTimeProblem,
    )

    assert DEFAULT_LEAN_RATE_DEG_S == DEFAULT_LEAN_RATE_LIMIT_DEG_S
    assert MinimumTimeProblem(1.0, 0.1).lean_rate_limit_rad_s == math.radians(DEFAULT_LEAN_RATE_DEG_S)
