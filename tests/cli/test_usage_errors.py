"""Usage errors of every shape: exit 2, one line naming what was wrong and where help is, no traceback."""

from __future__ import annotations

import subprocess
import sys

import pytest

EXIT_USER_ERROR = 2

USAGE_ERRORS = [
    (("nosuchcmd",), "nosuchcmd", "ballbotnav --help"),
    (("model", "--bogus"), "--bogus", "ballbotnav model --help"),
    (("synthesize-policies",), "primitives", "ballbotnav synthesize-policies --help"),
    (("plan", "graph.h5", "--goal", "2,2", "--criterion", "fast"), "fast", "ballbotnav plan --help"),
    (("plan", "graph.h5", "--goal"), "--goal", "--help"),
    (("verify", "policies.h5", "--workers", "many"), "--workers", "ballbotnav verify --help"),
    (("--bogus",), "--bogus", "ballbotnav --help"),
]


@pytest.mark.parametrize(("args", "names", "hint"), USAGE_ERRORS)
def test_usage_error_is_one_line_and_exit_2(run_cli, args: tuple[str, ...], names: str, hint: str) -> None:
    result = run_cli(*args)
    assert result.code == EXIT_USER_ERROR, (result.stdout, result.stderr)
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert names in lines[0] and hint in lines[0] and "Traceback" not in result.stderr


def test_verbose_is_accepted_after_the_subcommand(run_cli) -> None:
    quiet = run_cli("model", "--bogus")
    loud = run_cli("model", "--bogus", "-v")
    assert quiet.code == loud.code == EXIT_USER_ERROR
    assert "Traceback" in loud.stderr and "Traceback" not in quiet.stderr
    assert run_cli("model", "--json", "-v").code == 0


def test_no_arguments_prints_the_help_and_exits_2(run_cli) -> None:
    result = run_cli()
    assert result.code == EXIT_USER_ERROR
    assert "Usage" in result.stdout and "design-primitives" in result.stdout


def test_the_installed_entry_point_reports_usage_errors(tmp_path) -> None:
    """The whole process, through ``python -m``: nothing between the shell and the one line."""
    done = subprocess.run(
        [sys.executable, "-m", "ballbotnav", "nosuchcmd"], capture_output=True, text=True, cwd=tmp_path, timeout=120
    )
    assert done.returncode == EXIT_USER_ERROR
    assert done.stderr.count("\n") == 1 and "nosuchcmd" in done.stderr


def test_repeated_in_process_calls_register_each_command_once(run_cli) -> None:
    """main() run many times in one process (as here) keeps one copy of every command."""
    from ballbotnav.cli.app import app

    run_cli("model", "--bogus")
    run_cli("model", "--bogus")
    assert [info.name for info in app.registered_commands] == ["model"]  # only what the call runs, once
    run_cli()
    names = [info.name for info in app.registered_commands]
    run_cli()
    assert [info.name for info in app.registered_commands] == names
    assert len(names) == len(set(names)) and {"plan", "model", "verify"} <= set(names)
