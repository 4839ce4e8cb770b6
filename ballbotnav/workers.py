"""Worker process pools that never outlive the command that started them.

Every stage that fans out over processes (primitive design, verification)
uses :func:`process_pool`. Its workers

* ignore SIGINT: a Ctrl-C reaches the whole process group, and only the
  parent decides what an interrupt means (it prints one line and cleans up);
* exit on their own when the parent dies, even by SIGKILL, instead of waiting
  forever on a queue nobody feeds;
* are terminated, not waited for, when the ``with`` block is left by an
  exception or a signal, so an interrupted stage stops at once.
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import multiprocessing
import os
import signal
import threading
import time
from collections.abc import Callable, Iterator
from typing import Any

PARENT_POLL_S = 0.5
"""How often a worker checks that the process that started it is still alive."""
MANAGER_JOIN_TIMEOUT_S = 5.0
"""Longest wait (s) for a terminated pool's manager thread to wind up."""


def process_pool(
    workers: int,
    initializer: Callable[..., Any] | None = None,
    initargs: tuple[Any, ...] = (),
) -> contextlib.AbstractContextManager[concurrent.futures.ProcessPoolExecutor]:
    """A ``spawn`` process pool whose workers die with the parent.

    Parameters
    ----------
    workers
        Number of worker processes (at least 1).
    initializer, initargs
        Run once in every worker after the worker's own set-up.

    Returns
    -------
    contextlib.AbstractContextManager
        Yields the executor; leaving by an exception terminates the workers.
    """
    return _pool(workers, initializer, initargs)


@contextlib.contextmanager
def _pool(
    workers: int, initializer: Callable[..., Any] | None, initargs: tuple[Any, ...]
) -> Iterator[concurrent.futures.ProcessPoolExecutor]:
    pool = concurrent.futures.ProcessPoolExecutor(
        max_workers=max(1, workers),
        mp_context=multiprocessing.get_context("spawn"),
        initializer=_initialise_worker,
        initargs=(os.getpid(), initializer, initargs),
    )
    try:
        yield pool
    except BaseException:
        terminate(pool)
        raise
    pool.shutdown(wait=True)


def terminate(pool: concurrent.futures.ProcessPoolExecutor) -> None:
    """Stop a pool now: cancel queued work and terminate every worker process."""
    processes = list((getattr(pool, "_processes", None) or {}).values())
    manager = getattr(pool, "_executor_manager_thread", None)  # shutdown() drops the reference
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        with contextlib.suppress(Exception):
            process.terminate()
    for process in processes:
        with contextlib.suppress(Exception):
            process.join(timeout=5.0)
    # The pool's manager thread notices the dead workers and closes its wake-up pipe. Let it finish now:
    # at interpreter exit concurrent.futures wakes every manager, and on Python 3.11 a pipe the thread closes
    # at that same moment raises "Bad file descriptor" (printed as a traceback after the command's own line).
    if manager is not None:
        with contextlib.suppress(Exception):
            manager.join(timeout=MANAGER_JOIN_TIMEOUT_S)


def _initialise_worker(parent_pid: int, initializer: Callable[..., Any] | None, initargs: tuple[Any, ...]) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    watchdog = threading.Thread(target=_exit_when_orphaned, args=(parent_pid,), name="parent-watchdog", daemon=True)
    watchdog.start()
    if initializer is not None:
        initializer(*initargs)


def _exit_when_orphaned(parent_pid: int) -> None:
    while os.getppid() == parent_pid:
        time.sleep(PARENT_POLL_S)
    os._exit(1)
