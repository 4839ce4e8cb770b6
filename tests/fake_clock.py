"""A fake clock for the timing rules of the drivers (``clock`` and ``sleep`` arguments).

Time moves only when a test moves it (:meth:`FakeClock.advance`, :meth:`FakeClock.set`)
or when the code under test sleeps on it (:meth:`FakeClock.sleep` moves it by the delay
at once and records the delay), so a timing rule can be checked to the tick without
waiting on the wall clock.
"""

from __future__ import annotations

import math
import threading


def before(t: float) -> float:
    """The last float before ``t``: the latest instant a rule due at ``t`` must not have fired yet."""
    return math.nextafter(t, -math.inf)


def after(t: float) -> float:
    """The first float after ``t``."""
    return math.nextafter(t, math.inf)


def first_instant(start: float, timeout: float) -> float:
    """The first clock reading ``now`` with ``now - start >= timeout`` in floating point (a timer's due time)."""
    due = start + timeout
    while due - start < timeout:
        due = after(due)
    while before(due) - start >= timeout:
        due = before(due)
    return due


class FakeClock:
    """A monotonic clock that starts at ``start`` (s) and is safe to read from several threads.

    :attr:`reads` counts the readings (how a test knows a loop that reads the clock took its turn).
    """

    def __init__(self, start: float = 0.0) -> None:
        self._now = start
        self._lock = threading.Lock()
        self.sleeps: list[float] = []
        self.reads = 0

    def __call__(self) -> float:
        with self._lock:
            self.reads += 1
            return self._now

    def set(self, now: float) -> None:
        """Move the clock to ``now`` (never back)."""
        with self._lock:
            if now < self._now:
                raise ValueError(f"a monotonic clock does not go back ({now} < {self._now})")
            self._now = now

    def advance(self, seconds: float) -> None:
        """Move the clock on by ``seconds``."""
        with self._lock:
            self._now += seconds

    def sleep(self, seconds: float) -> None:
        """What ``time.sleep`` does on this clock: the time moves on by ``seconds`` at once."""
        with self._lock:
            self.sleeps.append(seconds)
            self._now += seconds
