"""Tick pacing against a clock that can be swapped: the drivers' real-time waits.

A driver that keeps time with the host (the serial driver always, the sim
driver with ``real_time``) reads a :data:`Clock` and waits with a
:data:`Sleep`; both default to the wall clock (``time.monotonic`` and
``time.sleep``). Tests pass a fake clock instead and check the timing rules
exactly, without waiting.
"""

from __future__ import annotations

import time
from collections.abc import Callable

Clock = Callable[[], float]
"""Seconds on a monotonic clock (default ``time.monotonic``)."""

Sleep = Callable[[float], None]
"""Waits the given seconds on the same clock (default ``time.sleep``)."""


class TickPacer:
    """Ticks of a fixed period on a clock, never run ahead and never caught up in a burst.

    Each :meth:`wait` sleeps until one period after the previous tick's
    deadline (the first tick's deadline is one period after its call). A tick
    that starts more than a period late counts as an overrun
    (:attr:`overruns`) and the schedule restarts from then; a tick late by a
    period or less does not sleep and keeps the schedule.

    Parameters
    ----------
    clock
        Where the time is read.
    sleep
        How a tick waits on ``clock``.
    """

    def __init__(self, clock: Clock = time.monotonic, sleep: Sleep = time.sleep) -> None:
        self.clock = clock
        self.sleep = sleep
        self.overruns = 0
        self._deadline: float | None = None

    def wait(self, period_s: float) -> None:
        """Wait until the next tick, ``period_s`` (s) after the previous deadline."""
        now = self.clock()
        if self._deadline is None:
            self._deadline = now
        self._deadline += period_s
        delay = self._deadline - now
        if delay > 0:
            self.sleep(delay)
        elif -delay > period_s:
            self.overruns += 1
            self._deadline = now
