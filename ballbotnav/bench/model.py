"""Benchmark of the 3D model and the closed-loop simulator.

Measures (medians of several runs):

* one robot: the 3D closed loop at 500 Hz, as a multiple of real time
  (target: at least 20x);
* a batch of robots (default 256) in balancing mode and in lean-tracking mode
  with a vectorised outer-loop callable, in robot-seconds per wall-clock
  second (target: at least 500);
* the same batch with the JIT-compiled step (needs a C compiler);
* raw batched evaluation of the model's ``f`` (microseconds per state).

Run::

    python -m benchmarks.bench_model  (or: ballbotnav bench --suite model) [--repeat 5] [--batch 256] [--seconds 10] [--json]
"""

from __future__ import annotations

import argparse
import json
import math
import time
from collections.abc import Callable

import numpy as np

from ballbotnav.bench.timing import median_time
from ballbotnav.control.balancing import BalancingController
from ballbotnav.control.closed_loop import ClosedLoopSimulator, Push
from ballbotnav.model.dynamics3d import Ballbot3D
from ballbotnav.model.params import BallbotParams

SINGLE_TARGET_X_REALTIME = 20.0
BATCH_TARGET_ROBOT_S_PER_S = 500.0


def _median_time(fn: Callable[[], object], repeat: int) -> float:
    return median_time(fn, repeat)[0]


def run(repeat: int = 5, batch: int = 256, seconds: float = 10.0, batch_seconds: float = 2.0) -> dict[str, float]:
    """Run every measurement and return the figures."""
    params = BallbotParams()
    model = Ballbot3D(params)
    controller = BalancingController(params)
    start = time.perf_counter()
    simulator = ClosedLoopSimulator(model, controller)
    build_s = time.perf_counter() - start

    x0 = np.zeros(8)
    x0[5] = math.radians(5.0)
    pushes = [Push(1.0, 0.2, (20.0, 0.0))]
    single_s = _median_time(lambda: simulator.run(x0, seconds, pushes=pushes), repeat)

    rng = np.random.default_rng(0)
    xb = np.zeros((batch, 8))
    xb[:, 4:6] = rng.uniform(-0.05, 0.05, size=(batch, 2))
    xb[:, 2:4] = rng.uniform(-0.2, 0.2, size=(batch, 2))
    gain = np.array([[0.0, 0.05, 0.0, 0.1], [0.05, 0.0, 0.1, 0.0]])  # toy outer loop, (2, 4) per robot

    def outer(t: float, x: np.ndarray) -> np.ndarray:
        return -(x[:, :4] @ gain.T)

    simulator.run(xb, 0.05)  # compile the batch map once
    balance_s = _median_time(lambda: simulator.run(xb, batch_seconds, record_stride=5), repeat)
    track_s = _median_time(
        lambda: simulator.run(xb, batch_seconds, lean_reference=outer, record_stride=5), repeat
    )

    start = time.perf_counter()
    jitted = ClosedLoopSimulator(model, controller, jit=True)
    jit_build_s = time.perf_counter() - start
    if jitted.jit_compiled:
        jitted.run(xb, 0.05)
        jit_s = _median_time(lambda: jitted.run(xb, batch_seconds, record_stride=5), repeat)
        jit_rate = batch * batch_seconds / jit_s
    else:
        jit_rate = float("nan")

    us = rng.normal(size=(batch, 2))
    f_s = _median_time(lambda: [model.f(xb, us) for _ in range(20)], repeat) / 20
    return {
        "build_s": build_s,
        "single_wall_s": single_s,
        "single_sim_s": seconds,
        "single_x_realtime": seconds / single_s,
        "batch": batch,
        "batch_balancing_robot_s_per_s": batch * batch_seconds / balance_s,
        "batch_tracking_robot_s_per_s": batch * batch_seconds / track_s,
        "batch_balancing_jit_robot_s_per_s": jit_rate,
        "jit_build_s": jit_build_s,
        "f_us_per_state": f_s / batch * 1e6,
        "single_target_x_realtime": SINGLE_TARGET_X_REALTIME,
        "batch_target_robot_s_per_s": BATCH_TARGET_ROBOT_S_PER_S,
    }


def main(argv: list[str] | None = None) -> None:
    """Command-line entry point."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5, help="runs per measurement (median reported)")
    parser.add_argument("--batch", type=int, default=256, help="robots in the batch")
    parser.add_argument("--seconds", type=float, default=10.0, help="simulated time of the single run (s)")
    parser.add_argument("--batch-seconds", type=float, default=2.0, help="simulated time of the batch runs (s)")
    parser.add_argument("--json", action="store_true", help="print machine-readable JSON")
    args = parser.parse_args(argv)
    figures = run(args.repeat, args.batch, args.seconds, args.batch_seconds)
    if args.json:
        print(json.dumps(figures, indent=2))
        return
    print(f"build closed-loop step:        {figures['build_s'] * 1e3:8.1f} ms")
    print(
        f"single robot, 500 Hz:          {figures['single_x_realtime']:8.1f} x real time "
        f"(target >= {SINGLE_TARGET_X_REALTIME:g})"
    )
    print(
        f"batch {args.batch}, balancing:        {figures['batch_balancing_robot_s_per_s']:8.1f} robot-s/s "
        f"(target >= {BATCH_TARGET_ROBOT_S_PER_S:g})"
    )
    print(f"batch {args.batch}, lean tracking:    {figures['batch_tracking_robot_s_per_s']:8.1f} robot-s/s")
    print(
        f"batch {args.batch}, balancing, JIT:   {figures['batch_balancing_jit_robot_s_per_s']:8.1f} robot-s/s "
        f"(compile {figures['jit_build_s']:.2f} s)"
    )
    print(f"model.f on a batch:            {figures['f_us_per_state']:8.2f} us per state")


if __name__ == "__main__":
    main()
