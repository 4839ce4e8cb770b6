"""Real-time tick pacing on a fake clock (:class:`~ballbotnav.runtime.pacing.TickPacer`, the sim driver's
``real_time``): the rules exactly, without waiting.

The period and the start are powers of two, so every deadline and delay below
is exact in floating point.
"""

from __future__ import annotations

import pytest
from fake_clock import FakeClock

from ballbotnav.drivers.settings import SimDriverConfig
from ballbotnav.drivers.sim import SimDriver
from ballbotnav.model.params import BallbotParams
from ballbotnav.runtime.pacing import TickPacer

PERIOD = 2.0**-6
START = 4.0


def pacer() -> tuple[TickPacer, FakeClock]:
    clock = FakeClock(START)
    return TickPacer(clock, clock.sleep), clock


def test_ticks_on_time_sleep_to_one_period_after_the_last_deadline() -> None:
    ticks, clock = pacer()
    for k in range(1, 5):
        ticks.wait(PERIOD)
        assert clock() == START + k * PERIOD
    assert clock.sleeps == [PERIOD] * 4 and ticks.overruns == 0


def test_work_during_a_tick_shortens_its_sleep_to_the_same_deadline() -> None:
    ticks, clock = pacer()
    ticks.wait(PERIOD)
    clock.advance(PERIOD / 4)
    ticks.wait(PERIOD)
    assert clock.sleeps == [PERIOD, 3 * PERIOD / 4]
    assert clock() == START + 2 * PERIOD


def test_a_tick_late_by_one_period_keeps_the_schedule_and_is_no_overrun() -> None:
    ticks, clock = pacer()
    ticks.wait(PERIOD)  # deadline START + P
    clock.advance(2 * PERIOD)  # the next tick starts at START + 3P, one period after its deadline START + 2P
    ticks.wait(PERIOD)
    assert ticks.overruns == 0 and len(clock.sleeps) == 1  # no sleep: already late
    ticks.wait(PERIOD)  # deadline START + 3P: exactly now, no sleep
    assert len(clock.sleeps) == 1
    ticks.wait(PERIOD)  # back on the schedule
    assert clock.sleeps[-1] == PERIOD and clock() == START + 4 * PERIOD


def test_a_tick_late_by_more_than_a_period_is_an_overrun_and_restarts_the_schedule() -> None:
    ticks, clock = pacer()
    ticks.wait(PERIOD)
    clock.advance(2 * PERIOD + PERIOD / 8)  # late by a period and an eighth
    ticks.wait(PERIOD)
    assert ticks.overruns == 1 and len(clock.sleeps) == 1
    late = clock()
    ticks.wait(PERIOD)  # a full period from the restart: time is never caught up in a burst
    assert clock.sleeps[-1] == PERIOD and clock() == late + PERIOD


def test_sim_driver_real_time_ticks_wait_for_the_clock() -> None:
    clock = FakeClock(START)
    driver = SimDriver(BallbotParams(), config=SimDriverConfig(real_time=True), clock=clock, sleep=clock.sleep)
    for _ in range(5):
        driver.wait_next_tick()
    assert clock.sleeps == [pytest.approx(driver.period_s)] * 5
    assert clock() == pytest.approx(START + 5 * driver.period_s)
    assert driver.robot.time_s == pytest.approx(5 * driver.period_s)  # simulated time keeps pace
    clock.advance(3 * driver.period_s)  # a stalled tick
    driver.wait_next_tick()
    assert driver.overruns == 1 and len(clock.sleeps) == 5


def test_sim_driver_without_real_time_never_reads_the_clock() -> None:
    def clock() -> float:
        raise AssertionError("the clock was read")

    driver = SimDriver(BallbotParams(), config=SimDriverConfig(real_time=False), clock=clock)
    for _ in range(3):
        driver.wait_next_tick()
    assert driver.overruns == 0
