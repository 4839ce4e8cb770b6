"""``ballbotnav bench``: suites report figures with their targets (no timing asserted)."""

from __future__ import annotations

import json

import pytest

EXIT_USER_ERROR = 2


def test_unknown_suite_is_a_user_error(run_cli) -> None:
    result = run_cli("bench", "--suite", "warp-drive")
    assert result.code == EXIT_USER_ERROR
    assert "warp-drive" in result.stderr and "model" in result.stderr


@pytest.mark.slow
def test_model_suite_reports_figures_and_targets(run_cli) -> None:
    result = run_cli("bench", "--suite", "model", "--repeat", "1", "--json")
    assert result.code == 0, result.stderr
    figures = json.loads(result.stdout)["suites"]["model"]
    assert figures["single_target_x_realtime"] == 20.0
    assert figures["single_x_realtime"] > 0 and figures["batch_balancing_robot_s_per_s"] > 0


@pytest.mark.slow
def test_startup_suite_reports_whole_process_figures(small_library) -> None:
    from ballbotnav.bench import startup

    _, graph = small_library
    figures = startup.run(repeat=1, graph=graph, multiscale_graph=graph)
    assert figures["runs"] == startup.STARTUP_RUNS
    assert (figures["version_target_s"], figures["help_target_s"], figures["plan_lab_target_s"]) == (0.3, 0.3, 0.8)
    assert figures["plan_lab_multiscale_target_s"] == 0.8
    assert all(figures[key] > 0 for key in ("version_s", "help_s", "plan_lab_s", "plan_lab_multiscale_s"))


def test_startup_suite_is_listed(run_cli) -> None:
    result = run_cli("bench", "--suite", "no-such-suite")
    assert result.code == EXIT_USER_ERROR and "startup" in result.stderr


def test_limit_suite_reports_the_minimum_times_beside_the_issue_s(run_cli) -> None:
    from ballbotnav.bench.limit import DISTANCES_M, ISSUE_REFERENCE_S

    result = run_cli("bench", "--suite", "limit", "--repeat", "1", "--json")
    assert result.code == 0, result.stderr
    figures = json.loads(result.stdout)["suites"]["limit"]
    for distance in DISTANCES_M:
        key = f"{distance:g}m"
        assert figures[f"{key}_bound_s"] < figures[f"{key}_minimum_time_s"]
        assert figures[f"{key}_issue_reference_s"] == ISSUE_REFERENCE_S[distance]
        assert figures[f"{key}_solve_wall_s"] > 0
    times = [figures[f"{d:g}m_minimum_time_s"] for d in DISTANCES_M]
    assert times == sorted(times)


def test_library_suite_multi_scale_case_reports_cold_and_warm(default_policies) -> None:
    import numpy as np

    from ballbotnav.bench.library import (
        DEFAULT_LADDER_BOTTOM_M,
        DEFAULT_LADDER_TOP_M,
        LAB_MULTI_SCALE_TARGET_S,
        _lab_multi_scale,
        default_ladder,
    )
    from ballbotnav.library.settings import InstantiateConfig
    from ballbotnav.maps.occupancy import OccupancyMap

    policies = default_policies.rescaled(0.15).subset(["rest", "cruise_x_slow", "start_x_slow", "stop_x_slow"])
    scales = default_ladder(policies)
    assert scales.scales_m[0] == pytest.approx(DEFAULT_LADDER_TOP_M)
    assert scales.scales_m[-1] == pytest.approx(DEFAULT_LADDER_BOTTOM_M) and 0.15 in scales.scales_m
    occupied = np.zeros((40, 50), dtype=bool)
    occupied[15:25, 20:26] = True
    room = OccupancyMap.from_array(occupied, 0.05, (-0.5, -0.5), source="bench room")
    figures = _lab_multi_scale(scales, room, InstantiateConfig(max_iterations=2, coverage_samples=500), 1)
    assert figures["target_s"] == LAB_MULTI_SCALE_TARGET_S
    assert figures["instances"] > 0 and figures["edges"] > 0 and len(figures["rungs_m"]) == scales.rungs
    for key in ("cold_s", "warm_s", "cold_cpu_s", "warm_cpu_s", "instantiate_warm_s", "graph_s"):
        assert figures[key] >= 0.0


def test_library_suite_warehouse_case_reports_its_graph_form(default_policies) -> None:
    import numpy as np

    from ballbotnav.bench.library import _warehouse, default_ladder
    from ballbotnav.library.settings import InstantiateConfig
    from ballbotnav.maps.occupancy import OccupancyMap

    policies = default_policies.rescaled(0.15).subset(["rest", "cruise_x_slow", "start_x_slow", "stop_x_slow"])
    occupied = np.zeros((40, 50), dtype=bool)
    occupied[15:25, 20:26] = True
    room = OccupancyMap.from_array(occupied, 0.05, (-0.5, -0.5), source="bench room")
    config = InstantiateConfig(max_iterations=1, coverage_samples=500)
    explicit = _warehouse(default_ladder(policies), room, config, 1)
    junction = _warehouse(default_ladder(policies), room, config, 1, "junction")
    assert (explicit["graph_form"], junction["graph_form"]) == ("explicit", "junction")
    assert junction["instances"] == explicit["instances"] > 0
    assert 0 < junction["edges"] < explicit["edges"]
    assert junction["traced_peak_gb"] > 0.0


def test_bench_palettes_resolve_by_name_or_file(tmp_path) -> None:
    from ballbotnav.bench.palettes import palette_config
    from ballbotnav.errors import ConfigError
    from ballbotnav.stages.settings import Config, fast_config

    assert palette_config("default") == Config()
    assert palette_config("fast") == fast_config()
    own = tmp_path / "own.yaml"
    own.write_text("model:\n  trim_speed_limit_m_s: 0.75\n")
    assert palette_config(str(own)).model.trim_speed_limit_m_s == 0.75
    with pytest.raises(ConfigError):
        palette_config(str(tmp_path / "missing.yaml"))


def test_palette_option_runs_a_palette_suite_once_per_palette(run_cli, monkeypatch) -> None:
    import ballbotnav.bench as bench_package

    calls: list[str] = []

    def with_palette(repeat: int = 1, palette: str = "default") -> dict[str, object]:
        calls.append(palette)
        return {"palette": palette}

    def without_palette(repeat: int = 1) -> dict[str, object]:
        calls.append("-")
        return {"ran": True}

    monkeypatch.setattr(bench_package, "suites", lambda: {"arrival": with_palette, "model": without_palette})
    result = run_cli("bench", "--suite", "arrival", "--suite", "model", "--palette", "default", "--palette", "fast",
                     "--json")
    assert result.code == 0, result.stderr
    suites = json.loads(result.stdout)["suites"]
    assert suites == {"arrival[default]": {"palette": "default"}, "arrival[fast]": {"palette": "fast"},
                      "model": {"ran": True}}
    assert calls == ["default", "fast", "-"]
    single = run_cli("bench", "--suite", "arrival", "--palette", "fast", "--json")
    assert json.loads(single.stdout)["suites"] == {"arrival": {"palette": "fast"}}
