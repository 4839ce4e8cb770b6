"""Without the ``mujoco`` package, ``--driver mujoco`` is one line naming the extra (exit 2)."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

EXIT_USER_ERROR = 2


def test_driver_mujoco_without_the_package_exits_2_naming_the_extra(
    run_cli, plan_lab, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    tree = plan_lab("tree_mujoco_missing.h5")
    monkeypatch.setitem(sys.modules, "mujoco", None)  # import mujoco now raises ImportError
    output = tmp_path / "run.h5"
    result = run_cli("simulate", tree, "--driver", "mujoco", "--start", "3,2", "-o", output)
    assert result.code == EXIT_USER_ERROR
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "pip install -e '.[mujoco]'" in lines[0], result.stderr
    assert not output.exists()
