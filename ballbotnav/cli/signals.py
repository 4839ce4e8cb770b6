"""The command line's signal policy: SIGINT, SIGTERM and SIGHUP end a command cleanly.

The first signal raises :class:`~ballbotnav.errors.Interrupted` in the main
thread; every artifact writer, run log and worker pool cleans up on its way
out, and the command prints one line and exits ``128 + signum``. A second
signal while that clean-up runs ends the process at once with the same code.
A signal that lands inside a finalizer (``__del__``, where Python would
swallow the exception) is raised again :data:`RETRY_S` later, by SIGALRM.
This module imports nothing heavy, so the policy is in force before the rest
of the command line is imported.
"""

from __future__ import annotations

import _weakrefset
import contextlib
import os
import signal
import sys
import threading
import weakref
from collections.abc import Iterator
from types import FrameType

from ballbotnav.errors import Interrupted

HANDLED_SIGNALS: tuple[signal.Signals, ...] = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
"""The signals that end a command cleanly."""


RETRY_S = 0.05
"""Delay (s) before raising again a signal that arrived inside a finalizer."""

_WEAKREF_FILES = frozenset({weakref.__file__, _weakrefset.__file__})
"""Where weak-reference callbacks run (``WeakValueDictionary``'s ``remove``, ``finalize``): Python swallows their
exceptions as it does a ``__del__``'s."""


class InterruptFlag:
    """Remembers the first signal received, for errors that native code raised in its place."""

    def __init__(self) -> None:
        self.signum: int | None = None
        self.deferred = False


def _in_finalizer(frame: FrameType | None) -> bool:
    """Whether the interrupted code runs inside a ``__del__`` method or a weak-reference callback.

    Python swallows an exception that leaves a finalizer (it prints "Exception
    ignored in ..." and carries on), so an :class:`Interrupted` raised there
    would be lost and the command would run on. CasADi's SWIG objects, among
    others, run ``__del__`` all the time, and the garbage collector runs the
    callbacks of weak dictionaries (seen once in a full test run: a SIGTERM
    in ``WeakValueDictionary``'s ``remove`` printed a traceback). Code of the
    ``weakref`` modules that is not a callback is deferred too: the signal
    is then raised :data:`RETRY_S` later, which costs nothing.
    """
    while frame is not None:
        code = frame.f_code
        if code.co_name == "__del__" or code.co_filename in _WEAKREF_FILES:
            return True
        frame = frame.f_back
    return False


def exit_code_for(signum: int) -> int:
    """The shell's convention: ``128 + signum`` (130 for SIGINT, 143 for SIGTERM)."""
    return 128 + int(signum)


def report_interrupt(signum: int) -> int:
    """Print the one line an interrupted command prints, and return its exit code."""
    sys.stderr.write(f"ballbotnav: interrupted by {signal_name(signum)}\n")
    sys.stderr.flush()
    return exit_code_for(signum)


def signal_name(signum: int) -> str:
    """``SIGINT`` for 2, and so on."""
    try:
        return signal.Signals(signum).name
    except ValueError:
        return f"signal {signum}"


@contextlib.contextmanager
def interrupt_policy() -> Iterator[InterruptFlag]:
    """Install the policy for the duration of a command (main thread only; elsewhere a no-op)."""
    flag = InterruptFlag()
    if threading.current_thread() is not threading.main_thread():
        yield flag
        return

    def raise_or_defer(frame: FrameType | None) -> None:
        if _in_finalizer(frame):  # raising here would be swallowed: raise again once the finalizer is done
            flag.deferred = True
            signal.setitimer(signal.ITIMER_REAL, RETRY_S)
            return
        flag.deferred = False
        raise Interrupted(flag.signum if flag.signum is not None else signal.SIGINT)

    def on_signal(signum: int, frame: FrameType | None) -> None:
        if flag.signum is not None and not flag.deferred:  # a second signal during clean-up: stop now
            os._exit(exit_code_for(flag.signum))
        if flag.signum is None:
            flag.signum = signum
        raise_or_defer(frame)

    def on_retry(signum: int, frame: FrameType | None) -> None:
        if flag.deferred:
            raise_or_defer(frame)

    # SIGHUP ignored by the parent (nohup) stays ignored. SIGINT is always handled: a shell that
    # starts a background job ignores it there, yet `kill -INT` must still stop the command cleanly.
    previous = {
        sig: signal.signal(sig, on_signal)
        for sig in HANDLED_SIGNALS
        if sig == signal.SIGINT or signal.getsignal(sig) is not signal.SIG_IGN
    }
    previous[signal.SIGALRM] = signal.signal(signal.SIGALRM, on_retry)
    try:
        yield flag
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0.0)
        for sig, handler in previous.items():
            signal.signal(sig, handler)
