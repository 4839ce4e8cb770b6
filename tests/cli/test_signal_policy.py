"""The signal policy in-process: a signal that lands inside a finalizer is not lost."""

from __future__ import annotations

import os
import signal
import time
import weakref

import pytest

from ballbotnav.cli.signals import RETRY_S, interrupt_policy
from ballbotnav.errors import Interrupted

FINALIZER_SLEEP_S = 0.2
"""How long the finalizer runs after the signal arrived inside it."""
WAIT_S = 2.0
"""How long the code after the finalizer runs if nothing interrupts it."""


class SignalsInItsFinalizer:
    """An object whose ``__del__`` receives SIGTERM (as a SWIG object's destructor might)."""

    def __del__(self) -> None:
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(FINALIZER_SLEEP_S)  # the handler runs here, inside __del__


def test_a_signal_inside_a_finalizer_still_interrupts() -> None:
    started = time.monotonic()
    with interrupt_policy() as flag, pytest.raises(Interrupted) as raised:
        holder = SignalsInItsFinalizer()
        del holder  # runs __del__ now
        time.sleep(WAIT_S)  # without the retry the interrupt was swallowed and this runs to the end
    assert raised.value.signum == signal.SIGTERM and flag.signum == signal.SIGTERM
    assert time.monotonic() - started < FINALIZER_SLEEP_S + RETRY_S + WAIT_S / 2
    assert signal.getitimer(signal.ITIMER_REAL) == (0.0, 0.0)


def test_a_signal_elsewhere_interrupts_at_once() -> None:
    with interrupt_policy() as flag, pytest.raises(Interrupted):
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(WAIT_S)
    assert flag.signum == signal.SIGINT and not flag.deferred


class _Collected:
    """An object whose weak-reference callback receives SIGTERM (as the garbage collector may run one)."""


def test_a_signal_inside_a_weakref_callback_still_interrupts() -> None:
    """``weakref.finalize`` runs its callback from the ``weakref`` module, whose exceptions Python swallows too."""

    def callback() -> None:
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(FINALIZER_SLEEP_S)  # the handler runs here, inside the weakref machinery

    started = time.monotonic()
    with interrupt_policy() as flag, pytest.raises(Interrupted) as raised:
        doomed = _Collected()
        weakref.finalize(doomed, callback)
        del doomed  # runs the callback now
        time.sleep(WAIT_S)  # without the deferral the interrupt was swallowed and this runs to the end
    assert raised.value.signum == signal.SIGTERM and flag.signum == signal.SIGTERM
    assert time.monotonic() - started < FINALIZER_SLEEP_S + RETRY_S + WAIT_S / 2
