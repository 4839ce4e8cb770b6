"""Reading a child process's output in tests without ever hanging the suite."""

from __future__ import annotations

import select
from typing import IO

import pytest


def read_line(stream: IO[str] | None, timeout_s: float, what: str = "the child process") -> str:
    """The next line ``stream`` (a subprocess pipe) gives within ``timeout_s``; fails the test otherwise.

    A bare ``readline()`` blocks for ever when the child hangs before printing;
    this waits for the pipe to become readable first.
    """
    assert stream is not None, f"{what}: no pipe to read"
    ready, _, _ = select.select([stream], [], [], timeout_s)
    if not ready:
        pytest.fail(f"{what} printed nothing within {timeout_s:g} s")
    return stream.readline()
