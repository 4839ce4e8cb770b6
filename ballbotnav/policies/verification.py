"""Stage ``verify``: check every policy's funnel on the 3D model and size the domains.

Verification (docs/method.md §6) simulates the 3D ballbot under the full control
architecture — the inner balancing loop and the policy's tracking law — from
seeded states of each policy's start domain: the 8 ends of its principal axes,
uniform points on its surface and uniform points inside it, each with a
perturbed initial lean and lean rate and its own sensor-noise stream
(:mod:`ballbotnav.policies.funnel`), in the palette orientation and (by
default) turned by 90°. A second family samples the *switch region* (the
start domain shrunk by ``switch_ratio``, with a lean and lean rate near the
plan's), the states from which the supervisor may enter a policy discretely
(``switch_samples`` per policy; docs/navigation.md). A policy passes only if
every sample of both families stays inside ``D'(t)`` for all t, ends inside
``G`` at ``t_f`` and keeps its lean inside the balancing domain.

Domain sizing
-------------
All domains scale with the common trim-domain scale σ (position radius of the
trim domains, m). :func:`verify_policies` looks for the largest σ within the
configured bounds at which *every* policy passes
(:func:`~ballbotnav.policies.sizing.largest_passing_scale`): screening trials
with the first ``screening_samples`` samples of every policy bracket it from
the policies' scale by ``bracket_factor`` and bisect the bracket
``bisection_steps`` times; a trial stops at the first failure (the first
failing sample stops its policy, the first failing policy cancels the rest).
The chosen scale is then verified with every sample; a pass there is
complete, so its reports are exact; if it fails, full trials step down by the
bisection's resolution. If even the minimum scale fails,
:class:`~ballbotnav.errors.InfeasibleError` names every policy that failed
there.

Parallelism
-----------
One task per policy and trial (:mod:`ballbotnav.policies.tasks`): a picklable
:class:`~ballbotnav.policies.tasks.VerificationTask` run by
:func:`~ballbotnav.policies.tasks.run_task`. Tasks go to a
``concurrent.futures``-style executor (only ``submit``, ``result`` and
``cancel`` are used): by default a local process pool with ``workers``
processes, each building its simulator once in an initializer; or any
executor the caller gives, e.g. ``distributed.Client(address)`` or its
``get_executor()`` (:func:`~ballbotnav.policies.tasks.dask_executor`). A
task's result depends only on the task and results are collected in a fixed
order, so results are identical for any number of workers.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
from collections.abc import Callable, Iterator, Sequence

import numpy as np

from ballbotnav.control.settings import BalancingConfig
from ballbotnav.errors import InfeasibleError
from ballbotnav.model.params import BallbotParams
from ballbotnav.policies.funnel import (
    PlantSettings,
    SampleOutcome,
    SampleSet,
    make_samples,
    simulate_samples,
)
from ballbotnav.policies.policy import Policy, PolicySet
from ballbotnav.policies.settings import AXIS_SAMPLES, VerificationConfig
from ballbotnav.policies.sizing import (
    SizingBounds,
    ladder,
    largest_passing_scale,
    same_scale,
)
from ballbotnav.policies.tasks import (
    Executor,
    PolicyReport,
    VerificationTask,
    dask_executor,
    failure_bound,
    local_executor,
    run_tasks,
)
from ballbotnav.types import ProgressCallback, no_progress

__all__ = [
    "AXIS_SAMPLES",
    "PolicyReport",
    "ScaleTrial",
    "VerificationConfig",
    "VerificationResult",
    "dask_executor",
    "failure_bound",
    "local_executor",
    "plant_settings",
    "resimulate",
    "verify_at_scale",
    "verify_policies",
]


# ====================================================================== results
@dataclasses.dataclass(frozen=True)
class ScaleTrial:
    """One trial of domain sizing.

    Attributes
    ----------
    scale_m : float
        Trim-domain scale tried (m).
    passed : bool
        Every policy passed there.
    samples_per_policy : int
        Samples simulated per policy.
    screening : bool
        A screening trial (fewer samples, stopped at the first failure) rather
        than a full one.
    """

    scale_m: float
    passed: bool
    samples_per_policy: int = 0
    screening: bool = False


@dataclasses.dataclass(frozen=True, eq=False)
class VerificationResult:
    """What :func:`verify_policies` returns.

    Attributes
    ----------
    policies : PolicySet
        The policies at the chosen scale.
    scale_m : float
        The chosen trim-domain scale (m).
    reports : tuple[PolicyReport, ...]
        Per policy, in palette order, at the chosen scale.
    trials : tuple[ScaleTrial, ...]
        Every scale tried, in order.
    config : VerificationConfig
        The configuration used (samples, noise, plant): what :func:`resimulate` needs.
    plant : BallbotParams or None
        The simulated robot when it differed from the design (None: the design itself).
    ladder : tuple[ScaleTrial, ...]
        With ``ladder``: the rungs from the largest verified scale down to
        the chosen one and on down to the smallest verified one (top first),
        neighbours at most ``1 / goal_ratio`` apart, each a full trial (passed
        or not).
    largest_scale_m : tuple[float, ...]
        Per policy (palette order), the largest scale at which all its samples
        passed in a complete trial (0 if none; only meaningful with ``ladder``).
    """

    policies: PolicySet
    scale_m: float
    reports: tuple[PolicyReport, ...]
    trials: tuple[ScaleTrial, ...]
    config: VerificationConfig
    plant: BallbotParams | None = None
    ladder: tuple[ScaleTrial, ...] = ()
    largest_scale_m: tuple[float, ...] = ()

    @property
    def samples(self) -> int:
        """Samples simulated at the chosen scale, over every policy."""
        return sum(r.sample_count for r in self.reports)

    @property
    def failure_bound(self) -> float:
        """The largest per-policy 95 % upper bound on the failure probability."""
        return max((r.failure_bound for r in self.reports), default=1.0)

    @property
    def verified(self) -> bool:
        """Every policy passed at the chosen scale."""
        return all(r.passed for r in self.reports)

    def report(self, name: str) -> PolicyReport:
        """The report of policy ``name``."""
        for report in self.reports:
            if report.name == name:
                return report
        raise KeyError(f"no report for policy {name!r}")

    def summary(self) -> str:
        """Multi-line summary: scale, trials, one line per policy."""
        lines = [
            f"trim-domain scale {self.scale_m:.4f} m after {len(self.trials)} trial(s): "
            + ", ".join(
                f"{t.scale_m:.4f} {'screen' if t.screening else 'full'} {'pass' if t.passed else 'fail'}"
                for t in self.trials
            )
        ]
        lines += [r.summary() for r in self.reports]
        return "\n".join(lines)


def plant_settings(
    config: VerificationConfig,
    params: BallbotParams,
    balancing: BalancingConfig,
    outer_period_s: float,
    plant: BallbotParams | None = None,
) -> PlantSettings:
    """The simulated closed loop: the verification config's plant, the policies' outer period.

    ``params`` is the design (the balancing controller is built from it);
    ``plant``, if given, is the robot actually simulated.
    """
    return PlantSettings(
        params=params if plant is None else plant,
        balancing=balancing,
        friction=config.plant_friction,
        outer_period_s=outer_period_s,
        jit=config.jit,
        design_params=None if plant is None or plant == params else params,
    )


def _tasks(
    policies: PolicySet,
    samples: dict[str, SampleSet],
    plant: PlantSettings,
    config: VerificationConfig,
    stop_on_failure: bool,
) -> list[VerificationTask]:
    return [
        VerificationTask(
            policy=policy,
            samples=samples[policy.name],
            plant=plant,
            noise=config.noise,
            tracking_lean=config.initial_lean == "tracking",
            stop_on_failure=stop_on_failure,
        )
        for policy in policies
    ]


def verify_at_scale(
    policies: PolicySet,
    config: VerificationConfig,
    params: BallbotParams,
    balancing: BalancingConfig,
    *,
    executor: Executor | None = None,
    progress: ProgressCallback | None = None,
    plant: BallbotParams | None = None,
) -> tuple[PolicyReport, ...]:
    """Verify every policy at its current scale, completely (no early stop, no sizing).

    Parameters
    ----------
    policies
        The policies, at the scale to check.
    config
        Samples, noise and plant (its sizing settings are not used).
    params, balancing
        The simulated robot and its inner balancing loop.
    executor
        Where to run the tasks; None: a local process pool of ``config.workers``.
    progress
        Called as ``progress(label, done, total)`` per finished policy.
    plant
        The simulated robot when it differs from the design ``params`` (the
        balancing controller stays the design's).

    Returns
    -------
    tuple[PolicyReport, ...]
        In palette order.
    """
    settings = plant_settings(config, params, balancing, policies.outer_period_s, plant)
    samples = _sample_sets(policies, config)
    tasks = _tasks(policies, samples, settings, config, stop_on_failure=False)
    with _executor(executor, config, settings) as pool:
        _, reports = run_tasks(
            tasks, _cost_order(policies), pool, stop_early=False,
            label=f"verify at {policies.domain_scale_m:.4f} m", progress=progress or no_progress,
        )
    return tuple(reports[name] for name in policies.names)


@contextlib.contextmanager
def _executor(
    executor: Executor | None, config: VerificationConfig, plant: PlantSettings
) -> Iterator[Executor | None]:
    if executor is not None:
        yield executor
        return
    with local_executor(config.workers, plant) as pool:
        yield pool


def _sample_sets(policies: PolicySet, config: VerificationConfig) -> dict[str, SampleSet]:
    return {
        policy.name: make_samples(
            policy,
            seed=config.seed,
            surface=config.surface_samples,
            interior=config.interior_samples,
            lean_offset_rad=math.radians(config.lean_offset_deg),
            lean_rate_offset_rad_s=math.radians(config.lean_rate_offset_deg_s),
            orientations=config.orientations,
            switch=config.switch_sampling,
        )
        for policy in policies
    }


def _cost_order(policies: PolicySet, first: Sequence[str] = ()) -> list[str]:
    """Names in run order: ``first`` (recent failures), then longest (most expensive) first."""
    rest = sorted(
        (p for p in policies if p.name not in first), key=lambda p: (-p.duration_s, policies.names.index(p.name))
    )
    return list(first) + [p.name for p in rest]


# ====================================================================== stage
def verify_policies(
    policies: PolicySet,
    config: VerificationConfig,
    params: BallbotParams,
    balancing: BalancingConfig,
    progress: ProgressCallback | None = None,
    executor: Executor | None = None,
    plant: BallbotParams | None = None,
) -> VerificationResult:
    """Stage function of ``verify``: size the domains and verify every policy.

    Parameters
    ----------
    policies
        The synthesized policies (their scale is the starting point).
    config
        Samples, noise, plant, scale bounds, workers.
    params
        Physical parameters of the simulated robot.
    balancing
        The inner balancing loop's weights.
    progress
        Called as ``progress(label, done, total)`` per finished task of each trial.
    executor
        Where to run the tasks; None: a local process pool of ``config.workers``.
    plant
        The simulated robot when it differs from the design ``params``: the
        policies and the balancing controller stay the design's, the 3D model
        is this robot.

    Returns
    -------
    VerificationResult
        The policies at the largest verified scale with exact per-policy reports.

    Raises
    ------
    InfeasibleError
        If some policy fails at the smallest allowed scale (or, with
        ``size_domains`` false, at the given scale); the message names it.
    """
    report_progress = progress or no_progress
    settings = plant_settings(config, params, balancing, policies.outer_period_s, plant)
    samples = _sample_sets(policies, config)
    screen_count = config.screening_samples
    screening = 0 < screen_count < config.samples_per_orientation
    screen_samples = {name: s.head(screen_count) for name, s in samples.items()} if screening else samples
    trials: list[ScaleTrial] = []
    failed_recently: list[str] = []
    full: dict[float, tuple[dict[str, PolicyReport], PolicySet]] = {}
    with _executor(executor, config, settings) as pool:

        def trial(scale: float, screen: bool) -> bool:
            # stop at the first failure, except where a failure is final (to name every failing policy)
            stop = screen or (config.size_domains and not same_scale(scale, config.min_scale_m))
            scaled = policies.rescaled(scale)
            tasks = _tasks(scaled, screen_samples if screen else samples, settings, config, stop_on_failure=stop)
            kind = "screen" if screen else "verify"
            ok, reports = run_tasks(
                tasks, _cost_order(scaled, failed_recently), pool, stop_early=stop,
                label=f"{kind} at {scale:.4f} m", progress=report_progress,
            )
            count = len(next(iter(tasks)).samples) if tasks else 0
            trials.append(ScaleTrial(scale_m=scale, passed=ok, samples_per_policy=count, screening=screen))
            for name in (n for n in scaled.names if n in reports and not reports[n].passed):
                if name not in failed_recently:
                    failed_recently.insert(0, name)
            if not screen or (ok and not screening):  # a pass with every sample is complete
                full[scale] = (reports, scaled)
            return ok

        if not config.size_domains:
            scale = policies.domain_scale_m
            if not trial(scale, False):
                raise _infeasible(*full[scale], scale, "the given")
        else:
            bounds = SizingBounds(
                min_scale_m=config.min_scale_m,
                max_scale_m=config.max_scale_m,
                factor=config.bracket_factor,
                steps=config.bisection_steps,
                screening=screening,
            )
            start = float(np.clip(policies.domain_scale_m, config.min_scale_m, config.max_scale_m))
            scale = largest_passing_scale(trial, start, bounds)
            if scale is None:
                raise _infeasible(*full[config.min_scale_m], config.min_scale_m, "the minimum")
        ladder: list[ScaleTrial] = []
        if config.ladder:
            ladder = _climb_ladder(trial, trials, scale, policies.goal_ratio, config, screening)
    reports, scaled = full[scale]
    result = _result(scaled, reports, trials, config, plant if settings.mismatched else None)
    return dataclasses.replace(
        result, ladder=tuple(ladder), largest_scale_m=_largest_passing(policies.names, full) if ladder else ()
    )


def _climb_ladder(
    trial: Callable[[float, bool], bool],
    trials: list[ScaleTrial],
    base: float,
    goal_ratio: float,
    config: VerificationConfig,
    screening: bool,
) -> list[ScaleTrial]:
    """The ladder (:func:`~ballbotnav.policies.sizing.ladder`) as the full trials that verified each rung."""
    bounds = SizingBounds(
        min_scale_m=base, max_scale_m=max(config.ladder_max_scale_m, base), factor=config.bracket_factor,
        steps=config.bisection_steps, screening=screening,
    )
    known = {t.scale_m: t.passed for t in trials if not t.screening}
    rungs = ladder(trial, base, goal_ratio, bounds, known=known, floor=config.ladder_min_scale_m)
    full = [t for t in trials if not t.screening]
    return [next(t for t in reversed(full) if same_scale(t.scale_m, scale)) for scale, _ in rungs]


def _largest_passing(names: Sequence[str], full: dict[float, tuple[dict[str, PolicyReport], PolicySet]]) -> tuple[float, ...]:
    """Per policy, the largest scale of a complete trial in which all its samples passed."""
    largest = dict.fromkeys(names, 0.0)
    for scale, (reports, _) in full.items():
        for name, report in reports.items():
            if report.passed and report.outcome.completed and scale > largest[name]:
                largest[name] = scale
    return tuple(largest[name] for name in names)


def _infeasible(reports: dict[str, PolicyReport], policies: PolicySet, scale: float, which: str) -> InfeasibleError:
    failing = [reports[n] for n in policies.names if n in reports and not reports[n].passed]
    names = ", ".join(r.name for r in failing)
    first = failing[0].summary() if failing else ""
    return InfeasibleError(
        f"verification: {len(failing)} policy(ies) fail at {which} trim-domain scale {scale:.4f} m: {names} "
        f"(first: {first})"
    )


def _result(
    policies: PolicySet,
    reports: dict[str, PolicyReport],
    trials: list[ScaleTrial],
    config: VerificationConfig,
    plant: BallbotParams | None,
) -> VerificationResult:
    return VerificationResult(
        policies=dataclasses.replace(policies, switch_region=config.switch_region),
        scale_m=policies.domain_scale_m,
        reports=tuple(reports[name] for name in policies.names),
        trials=tuple(trials),
        config=config,
        plant=plant,
    )


# ====================================================================== check
def resimulate(
    policy: Policy,
    report: PolicyReport,
    config: VerificationConfig,
    params: BallbotParams,
    balancing: BalancingConfig,
    outer_period_s: float,
    indices: Sequence[int] | np.ndarray | None = None,
    plant: BallbotParams | None = None,
) -> SampleOutcome:
    """Re-simulate stored samples of a verified policy, for the ``check`` command.

    Parameters
    ----------
    policy
        The verified policy (at the verified scale).
    report
        Its stored report: the samples' initial states and noise seeds.
    config, params, balancing
        The stored configuration of the verification.
    outer_period_s
        The policy set's tracking period (:attr:`PolicySet.outer_period_s`).
    indices
        Which samples (default: all).
    plant
        The simulated robot of the verification, if it differed from the design.

    Returns
    -------
    SampleOutcome
        Compare with ``report.outcome.subset(indices)`` by :meth:`SampleOutcome.matches`.
    """
    index = np.arange(report.sample_count) if indices is None else np.asarray(indices, dtype=np.intp)
    samples = report.samples.subset(index)
    x0 = np.asarray(report.initial_state)[index]
    settings = plant_settings(config, params, balancing, outer_period_s, plant)
    return simulate_samples(policy, x0, samples, settings, config.noise)
