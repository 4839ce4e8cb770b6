"""Stage ``verify``: check every policy's funnel on the 3D model and size the domains.

Verification (DESIGN.md §5) simulates the 3D ballbot under the full control
architecture — the inner balancing loop and the policy's tracking law — from
seeded states of each policy's start domain: the 8 ends of its principal axes,
uniform points on its surface and uniform points inside it, each with a
perturbed initial lean and lean rate and its own sensor-noise stream
(:mod:`ballbotnav.policies.funnel`). A policy passes only if every sample
stays inside ``D'(t)`` for all t, ends inside ``G`` at ``t_f`` and keeps its
lean inside the balancing domain.

Domain sizing
-------------
All domains scale with the common trim-domain scale σ (position radius of the
trim domains, m). :func:`verify_policies` looks for the largest σ within the
configured bounds at which *every* policy passes: it starts at the policies'
scale, brackets upwards or downwards by ``bracket_factor`` and then bisects
(geometrically) ``bisection_steps`` times. Trials that fail stop early (the
first failing sample stops its policy, the first failing policy cancels the
rest of the trial); the trial at the chosen scale always runs completely, so
its reports are exact. If even the minimum scale fails, :class:`InfeasibleError`
names the policies that failed there.

Parallelism
-----------
One task per policy and trial: :func:`run_task` on a picklable
:class:`VerificationTask`. Tasks go to a ``concurrent.futures``-style executor
(only ``submit``, ``result`` and ``cancel`` are used): by default a local
:class:`~concurrent.futures.ProcessPoolExecutor` with ``workers`` processes,
each warming its simulator once in an initializer; or any executor the caller
gives, e.g. ``distributed.Client(address)`` or its ``get_executor()``
(:func:`dask_executor`). A task's result depends only on the task, so results
are identical for any number of workers.
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import dataclasses
import math
import multiprocessing
from collections.abc import Callable, Iterator, Sequence
from typing import Any, Literal, Protocol

import numpy as np

from ballbotnav.config import setting
from ballbotnav.control.balancing import BalancingConfig
from ballbotnav.control.closed_loop import SensorNoise
from ballbotnav.errors import InfeasibleError
from ballbotnav.model.params import BallbotParams
from ballbotnav.policies.funnel import (
    PlantSettings,
    SampleOutcome,
    SampleSet,
    initial_states,
    make_samples,
    simulate_samples,
    warm_worker,
)
from ballbotnav.policies.policy import Policy, PolicySet
from ballbotnav.types import FloatArray, ProgressCallback, no_progress

AXIS_SAMPLES = 8
"""Ends of the principal axes of a 4D start domain, always sampled."""

_SCALE_RTOL = 1e-9


@dataclasses.dataclass(frozen=True)
class VerificationConfig:
    """Configuration of the ``verify`` stage (the ``verification`` config section)."""

    surface_samples: int = setting(
        92, ge=0, doc="uniform samples on the start domain's surface, besides its 8 axis points"
    )
    interior_samples: int = setting(20, ge=0, doc="uniform samples inside the start domain")
    seed: int = setting(0, ge=0, doc="master seed of samples, perturbations and sensor noise")
    noise: SensorNoise = setting(
        SensorNoise(position_std=(0.001, 0.001, 0.005, 0.005), shape_std=(0.0005, 0.0005, 0.002, 0.002)),
        doc="sensor noise seen by both loops",
    )
    lean_offset_deg: float = setting(
        0.2, unit="deg", ge=0.0, doc="initial roll and pitch perturbed uniformly within ± this"
    )
    lean_rate_offset_deg_s: float = setting(
        0.5, unit="deg/s", ge=0.0, doc="initial roll and pitch rates perturbed uniformly within ± this"
    )
    initial_lean: Literal["tracking", "planned"] = setting(
        "tracking",
        doc="initial lean: the tracking law's reference at the sample ('tracking', as after a graceful "
        "handover) or the planned lean",
    )
    outer_period_s: float = setting(0.01, unit="s", gt=0.0, doc="period of the tracking law (>= 100 Hz)")
    plant_friction: bool = setting(False, doc="simulate ball friction (compensated by the balancing loop)")
    jit: bool = setting(True, doc="JIT-compile the closed-loop step with the system C compiler if there is one")
    min_scale_m: float = setting(0.02, unit="m", gt=0.0, doc="smallest trim-domain scale tried")
    max_scale_m: float = setting(0.6, unit="m", gt=0.0, doc="largest trim-domain scale tried")
    bracket_factor: float = setting(2.0, gt=1.0, doc="step between scales while bracketing")
    bisection_steps: int = setting(4, ge=0, doc="bisection steps once the largest scale is bracketed")
    size_domains: bool = setting(True, doc="search the largest scale; false: verify at the policies' scale only")
    workers: int = setting(2, ge=1, doc="local worker processes (1: run in this process)")

    def __post_init__(self) -> None:
        if self.min_scale_m > self.max_scale_m:
            raise ValueError(
                f"min_scale_m = {self.min_scale_m:g} must not exceed max_scale_m = {self.max_scale_m:g}"
            )
        if AXIS_SAMPLES + self.surface_samples + self.interior_samples < 1:
            raise ValueError("verification needs at least one sample")

    @property
    def samples_per_policy(self) -> int:
        """Samples per policy: axis points, surface points, interior points."""
        return AXIS_SAMPLES + self.surface_samples + self.interior_samples


# ====================================================================== results
@dataclasses.dataclass(frozen=True, eq=False)
class PolicyReport:
    """Verification of one policy at one scale.

    Attributes
    ----------
    name : str
        Policy name.
    samples : SampleSet
        The seeded samples (scale-free: normalised coordinates, shape offsets, noise seeds).
    initial_state : ndarray (n, 8)
        The samples' initial full states at this scale.
    outcome : SampleOutcome
        Per-sample radii in D'(t) and G, peak leans.
    """

    name: str
    samples: SampleSet
    initial_state: FloatArray
    outcome: SampleOutcome

    @property
    def sample_count(self) -> int:
        """Number of samples."""
        return len(self.samples)

    @property
    def failures(self) -> int:
        """Number of failed samples."""
        return self.outcome.failures

    @property
    def passed(self) -> bool:
        """Every sample passed (and the run was complete)."""
        return self.failures == 0

    @property
    def worst_margin(self) -> float:
        """Smallest sample margin (>= 0 when the policy passes)."""
        return float(np.min(self.outcome.margin))

    @property
    def failing_sample(self) -> int | None:
        """Index of the worst failing sample, or None if all passed."""
        if self.passed:
            return None
        margin = np.where(self.outcome.passed, np.inf, self.outcome.margin)
        return int(np.argmin(margin))

    def summary(self) -> str:
        """One line: name, samples, failures, worst margin, failing sample."""
        text = f"{self.name}: {self.sample_count} samples, {self.failures} failed, worst margin {self.worst_margin:.3f}"
        index = self.failing_sample
        if index is not None:
            o = self.outcome
            text += (
                f"; sample {index} (D' radius {o.outer_radius[index]:.3f}, goal radius {o.goal_radius[index]:.3f}, "
                f"peak lean {math.degrees(o.peak_lean_rad[index]):.2f} deg)"
            )
        return text


@dataclasses.dataclass(frozen=True)
class ScaleTrial:
    """One trial of domain sizing: the scale (m) and whether every policy passed there."""

    scale_m: float
    passed: bool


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
    """

    policies: PolicySet
    scale_m: float
    reports: tuple[PolicyReport, ...]
    trials: tuple[ScaleTrial, ...]
    config: VerificationConfig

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
            + ", ".join(f"{t.scale_m:.4f} {'pass' if t.passed else 'fail'}" for t in self.trials)
        ]
        lines += [r.summary() for r in self.reports]
        return "\n".join(lines)


# ====================================================================== tasks
@dataclasses.dataclass(frozen=True, eq=False)
class VerificationTask:
    """One policy at one scale: everything a worker needs (picklable).

    Attributes
    ----------
    policy : Policy
        At the scale being tried.
    samples : SampleSet
    plant : PlantSettings
    noise : SensorNoise
    tracking_lean : bool
        Start each sample at the tracking law's lean reference (else the planned lean).
    stop_on_failure : bool
        Stop at the first failing sample.
    """

    policy: Policy
    samples: SampleSet
    plant: PlantSettings
    noise: SensorNoise
    tracking_lean: bool
    stop_on_failure: bool


def run_task(task: VerificationTask) -> PolicyReport:
    """Simulate one task (the function the workers run)."""
    x0 = initial_states(task.policy, task.samples, task.tracking_lean)
    outcome = simulate_samples(
        task.policy, x0, task.samples, task.plant, task.noise, stop_on_failure=task.stop_on_failure
    )
    return PolicyReport(name=task.policy.name, samples=task.samples, initial_state=x0, outcome=outcome)


class Executor(Protocol):
    """What verification needs of an executor: ``submit(fn, arg)`` returning a future."""

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> Any:  # pragma: no cover - protocol
        """Schedule ``fn(*args)`` and return a future with ``result()`` and ``cancel()``."""


def plant_settings(config: VerificationConfig, params: BallbotParams, balancing: BalancingConfig) -> PlantSettings:
    """The simulated closed loop described by a verification config."""
    return PlantSettings(
        params=params,
        balancing=balancing,
        friction=config.plant_friction,
        outer_period_s=config.outer_period_s,
        jit=config.jit,
    )


@contextlib.contextmanager
def local_executor(workers: int, plant: PlantSettings) -> Iterator[concurrent.futures.Executor | None]:
    """A process pool of ``workers`` processes that each build the simulator once (None for 1 worker).

    Uses the ``spawn`` start method so workers never inherit CasADi or thread state.
    """
    if workers <= 1:
        yield None
        return
    pool = concurrent.futures.ProcessPoolExecutor(
        max_workers=workers,
        mp_context=multiprocessing.get_context("spawn"),
        initializer=warm_worker,
        initargs=(plant,),
    )
    try:
        yield pool
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def dask_executor(address: str) -> Any:
    """A ``concurrent.futures``-compatible executor on the Dask cluster at ``address``.

    Needs the optional ``distributed`` package. The workers build their
    simulator on first use and keep it (one per worker process); run the
    workers with one thread each.

    Raises
    ------
    InfeasibleError
        If ``distributed`` is not installed or the scheduler cannot be reached.
    """
    try:
        import distributed
    except ImportError:  # pragma: no cover - depends on the environment
        raise InfeasibleError("verification on a Dask cluster needs the 'distributed' package") from None
    try:
        client = distributed.Client(address)
    except (OSError, TimeoutError) as exc:
        raise InfeasibleError(f"cannot reach the Dask scheduler at {address}: {exc}") from None
    return client.get_executor()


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


def _run_trial(
    tasks: list[VerificationTask],
    order: Sequence[str],
    executor: Executor | None,
    *,
    stop_early: bool,
    label: str,
    progress: ProgressCallback,
) -> tuple[bool, dict[str, PolicyReport]]:
    """Run a trial's tasks (in ``order``); with ``stop_early`` stop at the first failing policy."""
    by_name = {task.policy.name: task for task in tasks}
    queue = [by_name[name] for name in order]
    total = len(queue)
    reports: dict[str, PolicyReport] = {}
    if executor is None:
        for done, task in enumerate(queue, start=1):
            report = run_task(task)
            reports[report.name] = report
            progress(label, done, total)
            if stop_early and not report.passed:
                return False, reports
        return all(r.passed for r in reports.values()), reports
    futures = [executor.submit(run_task, task) for task in queue]
    try:
        for done, future in enumerate(futures, start=1):
            report = future.result()
            reports[report.name] = report
            progress(label, done, total)
            if stop_early and not report.passed:
                return False, reports
    finally:
        for future in futures:
            future.cancel()
    return all(r.passed for r in reports.values()), reports


def verify_at_scale(
    policies: PolicySet,
    config: VerificationConfig,
    params: BallbotParams,
    balancing: BalancingConfig,
    *,
    executor: Executor | None = None,
    progress: ProgressCallback | None = None,
) -> tuple[PolicyReport, ...]:
    """Verify every policy at its current scale, completely (no early stop).

    Returns
    -------
    tuple[PolicyReport, ...]
        In palette order.
    """
    plant = plant_settings(config, params, balancing)
    samples = _sample_sets(policies, config)
    tasks = _tasks(policies, samples, plant, config, stop_on_failure=False)
    with _executor(executor, config, plant) as pool:
        _, reports = _run_trial(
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
    plant = plant_settings(config, params, balancing)
    samples = _sample_sets(policies, config)
    trials: list[ScaleTrial] = []
    failed_recently: list[str] = []
    with _executor(executor, config, plant) as pool:

        def trial(scale: float, *, complete: bool) -> tuple[bool, dict[str, PolicyReport], PolicySet]:
            scaled = policies.rescaled(scale)
            tasks = _tasks(scaled, samples, plant, config, stop_on_failure=not complete)
            ok, reports = _run_trial(
                tasks, _cost_order(scaled, failed_recently), pool, stop_early=not complete,
                label=f"verify at {scale:.4f} m", progress=report_progress,
            )
            trials.append(ScaleTrial(scale_m=scale, passed=ok))
            for name in (n for n in scaled.names if n in reports and not reports[n].passed):
                if name not in failed_recently:
                    failed_recently.insert(0, name)
            return ok, reports, scaled

        if not config.size_domains:
            ok, reports, scaled = trial(policies.domain_scale_m, complete=True)
            if not ok:
                raise _infeasible(reports, scaled, policies.domain_scale_m, "the given")
            return _result(scaled, reports, trials, config)
        best = _search(trial, policies.domain_scale_m, config)
    return _result(best[2], best[1], trials, config)


def _search(trial, start: float, config: VerificationConfig):  # noqa: ANN001, ANN202
    """Bracket and bisect the largest passing scale; returns the passing trial's (ok, reports, policies)."""
    lo_scale, hi_scale = config.min_scale_m, config.max_scale_m
    scale = float(np.clip(start, lo_scale, hi_scale))
    at_min = _close(scale, lo_scale)
    ok, reports, scaled = trial(scale, complete=True)
    best = None
    upper = None
    if ok:
        best = (ok, reports, scaled)
        lower = scale
        while upper is None and not _close(lower, hi_scale):
            candidate = min(lower * config.bracket_factor, hi_scale)
            result = trial(candidate, complete=False)
            if result[0]:
                result = _complete(trial, candidate, result)
                best, lower = result, candidate
            else:
                upper = candidate
    else:
        if at_min:
            raise _infeasible(reports, scaled, scale, "the minimum")
        upper = scale
        while best is None:
            candidate = max(upper / config.bracket_factor, lo_scale)
            minimum = _close(candidate, lo_scale)
            result = trial(candidate, complete=minimum)
            if result[0]:
                best, lower = _complete(trial, candidate, result), candidate
            elif minimum:
                raise _infeasible(result[1], result[2], candidate, "the minimum")
            else:
                upper = candidate
    if upper is not None:
        for _ in range(config.bisection_steps):
            middle = math.sqrt(lower * upper)
            result = trial(middle, complete=False)
            if result[0]:
                best, lower = _complete(trial, middle, result), middle
            else:
                upper = middle
    return best


def _complete(trial, scale: float, result):  # noqa: ANN001, ANN202
    """A passing trial with early stopping ran every sample to the end; it is complete as it is."""
    ok, reports, scaled = result
    if all(r.outcome.completed for r in reports.values()) and len(reports) == len(scaled):
        return result
    return trial(scale, complete=True)


def _close(a: float, b: float) -> bool:
    return abs(a - b) <= _SCALE_RTOL * max(abs(a), abs(b))


def _infeasible(reports: dict[str, PolicyReport], policies: PolicySet, scale: float, which: str) -> InfeasibleError:
    failing = [reports[n] for n in policies.names if n in reports and not reports[n].passed]
    names = ", ".join(r.name for r in failing)
    first = failing[0].summary() if failing else ""
    return InfeasibleError(
        f"verification: {len(failing)} policy(ies) fail at {which} trim-domain scale {scale:.4f} m: {names} "
        f"(first: {first})"
    )


def _result(
    policies: PolicySet, reports: dict[str, PolicyReport], trials: list[ScaleTrial], config: VerificationConfig
) -> VerificationResult:
    return VerificationResult(
        policies=policies,
        scale_m=policies.domain_scale_m,
        reports=tuple(reports[name] for name in policies.names),
        trials=tuple(trials),
        config=config,
    )


# ====================================================================== check
def resimulate(
    policy: Policy,
    report: PolicyReport,
    config: VerificationConfig,
    params: BallbotParams,
    balancing: BalancingConfig,
    indices: Sequence[int] | np.ndarray | None = None,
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
    indices
        Which samples (default: all).

    Returns
    -------
    SampleOutcome
        Compare with ``report.outcome.subset(indices)`` by :meth:`SampleOutcome.matches`.
    """
    index = np.arange(report.sample_count) if indices is None else np.asarray(indices, dtype=np.intp)
    samples = report.samples.subset(index)
    x0 = np.asarray(report.initial_state)[index]
    return simulate_samples(policy, x0, samples, plant_settings(config, params, balancing), config.noise)
