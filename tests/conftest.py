"""Shared fixtures: run the command line in-process and capture what it prints."""

from __future__ import annotations

import os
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


class FailingOs:
    """The ``os`` module, except that one function fails with one errno (monkeypatch it into a module)."""

    def __init__(self, function: str, code: int) -> None:
        self._function = function
        self._code = code

    def __getattr__(self, name: str) -> object:
        if name == self._function:
            return self._fail
        return getattr(os, name)

    def _fail(self, *args: object, **kwargs: object) -> None:
        raise OSError(self._code, os.strerror(self._code))


@pytest.fixture
def failing_os() -> type[FailingOs]:
    """:class:`FailingOs`, to build an ``os`` whose one function fails: ``failing_os("write", errno.EIO)``."""
    return FailingOs


from hypothesis import HealthCheck, settings  # noqa: E402

settings.register_profile(
    "ballbotnav", deadline=None, suppress_health_check=[HealthCheck.too_slow], print_blob=True
)
settings.load_profile("ballbotnav")
