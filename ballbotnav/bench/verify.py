"""Benchmark of the ``synthesize-policies`` and ``verify`` stages on the default palette.

Measures (medians of several runs; the palette is designed once beforehand
and not timed):

* :func:`synthesize_policies` on the whole default palette (TV-LQR, averaged
  feed-forward and domains of every policy), in one process;
* :func:`verify_policies` with the default verification config — 352
  samples per policy (per orientation 8 axis points, 92 surface points, 20
  interior points and 56 switch samples; palette orientation and 90°), sensor
  noise, domain sizing by screening, bracketing and bisection, then the whole
  scale ladder (the largest scale that verifies and every rung down to the
  chosen scale, each a full trial) — on ``--workers`` local processes
  (target: at most 180 s with 2 workers on a 2-core machine);
* what the verification did: the chosen trim-domain scale, the rungs, the
  trials and the simulated robot-seconds.

Run::

    python -m benchmarks.bench_verify  (or: ballbotnav bench --suite verify) [--repeat 2] [--workers 2] [--json]
"""

from __future__ import annotations

import argparse
import json

from ballbotnav.bench.timing import median_time
from ballbotnav.control.settings import BalancingConfig
from ballbotnav.model.params import BallbotParams
from ballbotnav.policies.settings import PolicyConfig, VerificationConfig
from ballbotnav.policies.synthesis import synthesize_policies
from ballbotnav.policies.verification import VerificationResult, verify_policies
from ballbotnav.primitives.design import design_palette
from ballbotnav.primitives.palette import PaletteConfig

VERIFY_TARGET_S = 180.0
"""Whole default palette with its ladder, >= 240 samples per policy per rung, 2 workers on 2 cores."""


def _simulated_robot_seconds(result: VerificationResult) -> float:
    """Robot-seconds simulated by the full trials (the chosen scale and every rung; durations do not scale)."""
    per_trial = sum(r.sample_count * p.duration_s for r, p in zip(result.reports, result.policies, strict=True))
    full_trials = sum(not t.screening for t in result.trials)
    return float(per_trial * full_trials)


def run(repeat: int = 2, workers: int = 2) -> dict[str, object]:
    """Design the default palette once, then time synthesis and verification."""
    params = BallbotParams()
    balancing = BalancingConfig()
    design_s, primitives = median_time(lambda: design_palette(PaletteConfig(), params, workers=workers), 1)
    synth_s, policies = median_time(
        lambda: synthesize_policies(primitives, PolicyConfig(), params, balancing), max(repeat, 1)
    )
    config = VerificationConfig(workers=workers)
    verify_s, result = median_time(lambda: verify_policies(policies, config, params, balancing), repeat)
    robot_s = _simulated_robot_seconds(result)
    return {
        "policies": len(policies),
        "samples_per_policy": config.samples_per_policy,
        "samples_per_orientation": config.samples_per_orientation,
        "workers": workers,
        "design_s": design_s,
        "synthesize_s": synth_s,
        "verify_s": verify_s,
        "verify_target_s": VERIFY_TARGET_S,
        "verify_within_target": verify_s <= VERIFY_TARGET_S,
        "verified": result.verified,
        "scale_m": result.scale_m,
        "trials": len(result.trials),
        "screening_trials": sum(t.screening for t in result.trials),
        "full_trial_robot_s": robot_s,
        "worst_margin": min(r.worst_margin for r in result.reports),
        "ladder": [{"scale_m": t.scale_m, "passed": t.passed, "samples": t.samples_per_policy} for t in result.ladder],
        "largest_scale_m": min(result.largest_scale_m, default=result.scale_m),
        "trial_log": [
            {"scale_m": t.scale_m, "passed": t.passed, "screening": t.screening, "samples": t.samples_per_policy}
            for t in result.trials
        ],
    }


def main(argv: list[str] | None = None) -> None:
    """Command-line entry point."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=2, help="runs per measurement (median reported)")
    parser.add_argument("--workers", type=int, default=2, help="local worker processes for design and verification")
    parser.add_argument("--json", action="store_true", help="print the figures as JSON")
    args = parser.parse_args(argv)
    figures = run(repeat=args.repeat, workers=args.workers)
    if args.json:
        print(json.dumps(figures, indent=2))
        return
    print(f"default palette: {figures['policies']} policies, {figures['samples_per_policy']} samples per policy "
          f"({figures['samples_per_orientation']} per orientation), {figures['workers']} workers")
    print(f"design-primitives (once, not a target): {figures['design_s']:.1f} s")
    print(f"synthesize-policies (median):           {figures['synthesize_s']:.1f} s")
    status = "ok" if figures["verify_within_target"] else "OVER TARGET"
    print(f"verify (median):                        {figures['verify_s']:.1f} s  "
          f"(target <= {VERIFY_TARGET_S:.0f} s: {status})")
    print(f"  verified: {figures['verified']} at trim-domain scale {figures['scale_m']:.4f} m after "
          f"{figures['trials']} trials ({figures['screening_trials']} screening); worst margin "
          f"{figures['worst_margin']:.3f}")
    rungs = ", ".join(f"{r['scale_m']:.3f}{'' if r['passed'] else ' FAIL'}" for r in figures["ladder"])
    print(f"  ladder ({len(figures['ladder'])} rungs, m): {rungs}; every policy verifies up to "
          f"{figures['largest_scale_m']:.3f} m")
    print(f"  full trials: {figures['full_trial_robot_s']:.0f} robot-seconds simulated")
    for trial in figures["trial_log"]:
        kind = "screen" if trial["screening"] else "full  "
        print(f"    {kind} {trial['scale_m']:.4f} m  {'pass' if trial['passed'] else 'fail'}  ({trial['samples']} samples)")


if __name__ == "__main__":
    main()
