"""``ballbotnav bench``: suites report figures with their targets (no timing asserted)."""

from __future__ import annotations

import json

EXIT_USER_ERROR = 2


def test_unknown_suite_is_a_user_error(run_cli) -> None:
    result = run_cli("bench", "--suite", "warp-drive")
    assert result.code == EXIT_USER_ERROR
    assert "warp-drive" in result.stderr and "model" in result.stderr


def test_model_suite_reports_figures_and_targets(run_cli) -> None:
    result = run_cli("bench", "--suite", "model", "--repeat", "1", "--json")
    assert result.code == 0, result.stderr
    figures = json.loads(result.stdout)["suites"]["model"]
    assert figures["single_target_x_realtime"] == 20.0
    assert figures["single_x_realtime"] > 0 and figures["batch_balancing_robot_s_per_s"] > 0
