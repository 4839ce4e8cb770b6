"""Shared fixtures: run the command line in-process and capture what it prints; the default palette.

The default palette (50 primitives) is designed once per session, with a
worker pool and its progress recorded (``tests/primitives/test_design.py``
checks both), and synthesized into policies once: the policy, navigation and
primitive tests all use these same objects.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import pytest

from ballbotnav.cli.app import main
from ballbotnav.control.settings import BalancingConfig
from ballbotnav.model.params import BallbotParams
from ballbotnav.policies.policy import PolicySet
from ballbotnav.policies.settings import PolicyConfig
from ballbotnav.policies.synthesis import synthesize_policies
from ballbotnav.primitives.design import design_palette
from ballbotnav.primitives.palette import PaletteConfig
from ballbotnav.primitives.primitive import PrimitiveSet

PALETTE_WORKERS = 2
"""Worker processes that design the default palette (the pool path; the result does not depend on it)."""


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


@dataclass(frozen=True)
class DesignedPalette:
    """The default palette as designed, with every progress report the design made."""

    primitives: PrimitiveSet
    progress: tuple[tuple[str, int, int], ...]


DEFAULT_PALETTE_GROUP = "default-palette"
"""xdist group of every test that needs a full palette: one worker designs each, not every worker."""

FULL_PALETTE_FIXTURES = ("default_palette_design", "free_policies", "fast_primitives")
"""Session fixtures that design a full palette (the default one; tests/navigation's free-end one; the fast one)."""


REALTIME_GROUP = "realtime"
"""xdist group of the wall-clock tests: they run one at a time, so that they do not starve each other."""


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Group tests on xdist workers (``--dist loadgroup``): full-palette tests on one, wall-clock tests on one."""
    for item in items:
        if any(name in getattr(item, "fixturenames", ()) for name in FULL_PALETTE_FIXTURES):
            item.add_marker(pytest.mark.xdist_group(DEFAULT_PALETTE_GROUP))
        elif item.get_closest_marker("realtime") is not None:
            item.add_marker(pytest.mark.xdist_group(REALTIME_GROUP))


@pytest.fixture(scope="session")
def default_palette_design() -> DesignedPalette:
    """The default palette designed once per session by :data:`PALETTE_WORKERS` workers, progress recorded."""
    progress: list[tuple[str, int, int]] = []
    designed = design_palette(PaletteConfig(), BallbotParams(), lambda *a: progress.append(a), workers=PALETTE_WORKERS)
    return DesignedPalette(designed, tuple(progress))


@pytest.fixture(scope="session")
def default_primitives(default_palette_design: DesignedPalette) -> PrimitiveSet:
    """The designed default palette (50 primitives)."""
    return default_palette_design.primitives


@pytest.fixture(scope="session")
def default_policies(default_primitives: PrimitiveSet) -> PolicySet:
    """The default palette's policies at the synthesized scale (default model and balancing)."""
    return synthesize_policies(default_primitives, PolicyConfig(), BallbotParams(), BalancingConfig())


from hypothesis import HealthCheck, settings  # noqa: E402

settings.register_profile(
    "ballbotnav", deadline=None, suppress_health_check=[HealthCheck.too_slow], print_blob=True
)
settings.load_profile("ballbotnav")


@pytest.fixture(scope="session")
def fast_config():
    """The configuration of ``configs/fast.yaml`` (issue #17's fast palette over the defaults)."""
    from ballbotnav.stages.settings import fast_config as make_fast_config

    return make_fast_config()


@pytest.fixture(scope="session")
def fast_primitives(fast_config) -> PrimitiveSet:
    """The fast palette designed once per session by :data:`PALETTE_WORKERS` workers."""
    return design_palette(fast_config.primitives, fast_config.model, workers=PALETTE_WORKERS)


@pytest.fixture(scope="session")
def fast_policies(fast_config, fast_primitives: PrimitiveSet) -> PolicySet:
    """The fast palette's policies at the synthesized scale (its model, default policies and balancing)."""
    return synthesize_policies(fast_primitives, fast_config.policies, fast_config.model, fast_config.balancing)
