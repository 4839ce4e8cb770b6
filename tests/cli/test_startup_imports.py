"""Start-up stays cheap: building the command line imports no numerical library (no timing asserted).

Each check runs a fresh interpreter, so that modules imported by other tests
in this process do not count. Speed itself is measured by
``ballbotnav bench --suite startup``. ``plan`` (the tree alone) imports what
it reads and plans with, and none of CasADi, plotting, the other stages or
the configuration of every stage.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

HEAVY = (
    "casadi", "matplotlib", "scipy", "numpy", "h5py", "networkx", "rich", "yaml", "PIL", "mcap", "mcap_ros2",
)
"""Modules that cost tens to hundreds of milliseconds to import."""

NOT_FOR_PLAN = (
    "casadi",
    "matplotlib",
    "networkx",
    "rich",
    "PIL",
    "ballbotnav.primitives",
    "ballbotnav.policies.composition",
    "ballbotnav.policies.synthesis",
    "ballbotnav.policies.verification",
    "ballbotnav.control.tracking",
    "ballbotnav.artifacts.policies_io",
    "ballbotnav.library.footprint",
    "ballbotnav.graph.build",
    "ballbotnav.runtime.supervisor",
    "ballbotnav.drivers",
    "ballbotnav.stages.execute",
    "ballbotnav.stages.settings",
    "ballbotnav.cli.execute",
)
"""Modules ``plan`` without the reach estimate has no use for: the design, verification, instantiation,
graph and run stages, the configuration of every stage (:mod:`ballbotnav.stages.settings`) and the
other commands."""

SOURCE_ROOT = Path(__file__).resolve().parents[2]

PROBE = """
import json, sys
{statement}
print(json.dumps(sorted(name for name in {heavy!r} if name in sys.modules)))
"""


def _heavy_modules_after(statement: str, heavy: tuple[str, ...] = HEAVY) -> list[str]:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(SOURCE_ROOT), os.environ.get("PYTHONPATH", "")])}
    code = PROBE.format(statement=statement, heavy=heavy)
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


@pytest.mark.parametrize(
    "statement",
    [
        (
            "import ballbotnav.cli.plan, ballbotnav.stages.plan, ballbotnav.stages.sections\n"
            "import ballbotnav.artifacts.library_io, ballbotnav.artifacts.tree_io, ballbotnav.planning.planner"
        ),
        "import ballbotnav.stages.plan as p, ballbotnav.stages.sections as s; s.load_sections(p.PlanSettings, None)",
    ],
)
def test_the_modules_plan_uses_import_none_of_the_other_stages(statement: str) -> None:
    assert _heavy_modules_after(statement, NOT_FOR_PLAN) == []


def test_the_probe_sees_the_other_stages() -> None:
    assert _heavy_modules_after("import ballbotnav.stages.settings", NOT_FOR_PLAN) != []


def test_plan_runs_without_the_other_stages(small_library: tuple[Path, Path], tmp_path: Path) -> None:
    _, graph = small_library
    output = tmp_path / "tree.h5"
    args = ["plan", str(graph), "--goal", "2,2", "--no-reach", "-o", str(output)]
    statement = (
        "import contextlib, io\n"
        "from ballbotnav.cli.app import main\n"
        "with contextlib.redirect_stdout(io.StringIO()):\n"
        "    try:\n"
        f"        main({args!r})\n"
        "    except SystemExit as exc:\n"
        "        assert exc.code in (0, None), exc.code"
    )
    assert _heavy_modules_after(statement, NOT_FOR_PLAN) == []
    assert output.is_file()


NOT_FOR_PLAN_WITH_REACH = (*NOT_FOR_PLAN, "scipy.ndimage")
"""``plan`` with the reach estimate also inflates no map: the library stores the one it was tested on."""


def test_plan_with_reach_takes_the_footprint_map_from_the_library(small_library: tuple[Path, Path], tmp_path: Path) -> None:
    _, graph = small_library
    output = tmp_path / "tree.h5"
    args = ["plan", str(graph), "--goal", "2,2", "-o", str(output), "--json"]
    statement = (
        "import contextlib, io, json\n"
        "from ballbotnav.cli.app import main\n"
        "text = io.StringIO()\n"
        "with contextlib.redirect_stdout(text):\n"
        "    try:\n"
        f"        main({args!r})\n"
        "    except SystemExit as exc:\n"
        "        assert exc.code in (0, None), exc.code\n"
        "assert json.loads(text.getvalue())['reach']['samples'] > 0"
    )
    assert _heavy_modules_after(statement, NOT_FOR_PLAN_WITH_REACH) == []
    assert output.is_file()


def test_a_command_after_another_in_one_process_sees_every_command(run_cli) -> None:
    """``plan`` registers itself alone; the root help after it still lists every command, in pipeline order."""
    from ballbotnav.cli.commands import NAMES

    assert run_cli("plan", "--help").code == 0
    listed = run_cli("--help").stdout.split("Commands:", 1)[1].splitlines()
    assert tuple(line.split()[0] for line in listed if line.strip()) == NAMES


@pytest.mark.parametrize("args", [("--version",), ("-v", "--version"), ("--version", "plan")])
def test_version_is_answered_before_any_command(run_cli, args: tuple[str, ...]) -> None:
    import ballbotnav

    result = run_cli(*args)
    assert result.code == 0 and result.stdout == f"ballbotnav {ballbotnav.__version__}\n" and result.stderr == ""


def test_version_after_a_command_is_that_command_s_usage_error(run_cli) -> None:
    result = run_cli("plan", "--version")
    assert result.code == 2 and "--version" in result.stderr and result.stderr.count("\n") == 1


NOT_FOR_SETTINGS = (
    "casadi", "scipy", "h5py", "matplotlib", "networkx", "rich", "PIL", "serial", "mujoco", "typer",
    "ballbotnav.primitives.planner", "ballbotnav.control.balancing", "ballbotnav.policies.policy",
    "ballbotnav.library.instances", "ballbotnav.graph.build", "ballbotnav.planning.planner",
    "ballbotnav.runtime.supervisor", "ballbotnav.runtime.surveillance", "ballbotnav.drivers.sim",
    "ballbotnav.drivers.serial.driver", "ballbotnav.emulator.firmware",
)
"""What the configuration of every stage must not load: it reads only each package's ``settings`` module."""


def test_the_whole_configuration_loads_only_settings_modules() -> None:
    assert _heavy_modules_after("import ballbotnav.stages.settings", NOT_FOR_SETTINGS) == []


def test_the_probe_sees_what_a_stage_loads_beyond_its_settings() -> None:
    assert _heavy_modules_after("import ballbotnav.stages.execute", NOT_FOR_SETTINGS) != []
