"""Worker pools: an interrupted pool is wound up before the command exits, so exit prints nothing more."""

from __future__ import annotations

import time

import pytest

from ballbotnav.workers import process_pool


def _sleep(seconds: float) -> float:
    time.sleep(seconds)
    return seconds


class _Interrupted(Exception):
    pass


def test_a_terminated_pool_has_no_live_manager_thread_left() -> None:
    """Python 3.11 wakes every pool manager at interpreter exit; one still closing its pipe then raises
    "Bad file descriptor" after the command's one-line message. Leaving the pool by an exception joins it."""
    with pytest.raises(_Interrupted):
        with process_pool(2) as pool:
            for _ in range(4):
                pool.submit(_sleep, 30.0)
            manager, wakeup = pool._executor_manager_thread, pool._executor_manager_thread_wakeup
            raise _Interrupted
    assert manager is not None and not manager.is_alive()
    assert wakeup._closed  # so the wake-up at interpreter exit does nothing
