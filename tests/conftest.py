"""Shared fixtures: run the command line in-process and capture what it prints."""

from __future__ import annotations

from dataclasses import dataclass

import pytest

from ballbotnav.cli.app import main


@dataclass(frozen=True)
class CliResult:
    """Exit code and output of one in-process ``ballbotnav`` invocation."""

    code: int
    stdout: str
    stderr: str


@pytest.fixture
def run_cli(capsys: pytest.CaptureFixture[str]):
    """Call ``ballbotnav ARGS...`` in-process; returns a :class:`CliResult`."""

    def run(*args: str) -> CliResult:
        capsys.readouterr()
        with pytest.raises(SystemExit) as exit_info:
            main([str(a) for a in args])
        captured = capsys.readouterr()
        code = exit_info.value.code
        return CliResult(code=0 if code is None else int(code), stdout=captured.out, stderr=captured.err)

    return run


from hypothesis import HealthCheck, settings  # noqa: E402

settings.register_profile(
    "ballbotnav", deadline=None, suppress_health_check=[HealthCheck.too_slow], print_blob=True
)
settings.load_profile("ballbotnav")
