"""Start-up stays cheap: building the command line imports no numerical library (no timing asserted).

Each check runs a fresh interpreter, so that modules imported by other tests
in this process do not count. Speed itself is measured by
``ballbotnav bench --suite startup``.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

HEAVY = ("casadi", "matplotlib", "scipy", "numpy", "h5py", "networkx", "rich", "yaml", "PIL")
"""Modules that cost tens to hundreds of milliseconds to import."""

SOURCE_ROOT = Path(__file__).resolve().parents[2]

PROBE = """
import json, sys
{statement}
print(json.dumps(sorted(name for name in {heavy!r} if name in sys.modules)))
"""


def _heavy_modules_after(statement: str) -> list[str]:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(SOURCE_ROOT), os.environ.get("PYTHONPATH", "")])}
    code = PROBE.format(statement=statement, heavy=HEAVY)
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize(
    "statement",
    [
        "import ballbotnav.cli.app",
        "import ballbotnav.cli.app as a; from ballbotnav.cli import commands; commands.register(a.app)",
        "import ballbotnav; ballbotnav.__version__",
    ],
)
def test_building_the_command_line_imports_nothing_heavy(statement: str) -> None:
    assert _heavy_modules_after(statement) == []


def test_the_probe_sees_heavy_imports() -> None:
    assert _heavy_modules_after("import ballbotnav.stages.plan") != []


def test_version_and_help_run_without_heavy_imports() -> None:
    statement = (
        "import contextlib, io\n"
        "from ballbotnav.cli.app import main\n"
        "for args in (['--version'], ['--help'], ['plan', '--help']):\n"
        "    with contextlib.redirect_stdout(io.StringIO()), contextlib.suppress(SystemExit):\n"
        "        main(args)"
    )
    assert _heavy_modules_after(statement) == []


@pytest.mark.parametrize("args", [("--version",), ("-v", "--version"), ("--version", "plan")])
def test_version_is_answered_before_any_command(run_cli, args: tuple[str, ...]) -> None:
    import ballbotnav

    result = run_cli(*args)
    assert result.code == 0 and result.stdout == f"ballbotnav {ballbotnav.__version__}\n" and result.stderr == ""


def test_version_after_a_command_is_that_command_s_usage_error(run_cli) -> None:
    result = run_cli("plan", "--version")
    assert result.code == 2 and "--version" in result.stderr and result.stderr.count("\n") == 1
