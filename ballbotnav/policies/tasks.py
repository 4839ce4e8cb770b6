"""Verification tasks: the picklable work unit, its report, and running a batch on an executor.

A :class:`VerificationTask` is one policy at one scale with its samples;
:func:`run_task` (what the workers run) simulates it and returns a
:class:`PolicyReport`. :func:`run_tasks` submits a batch to any
``concurrent.futures``-style executor — only ``submit``, ``result`` and
``cancel`` are used, so a :class:`~concurrent.futures.ProcessPoolExecutor`
(:func:`local_executor`), a ``distributed.Client`` or its ``get_executor()``
(:func:`dask_executor`) all work — or runs it in this process.
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import dataclasses
import math
from collections.abc import Callable, Iterator, Sequence
from typing import Any, Protocol

import numpy as np

from ballbotnav.control.settings import SensorNoise
from ballbotnav.errors import InfeasibleError
from ballbotnav.policies.funnel import (
    SWITCH,
    PlantSettings,
    SampleOutcome,
    SampleSet,
    initial_states,
    simulate_samples,
    warm_worker,
)
from ballbotnav.policies.policy import Policy
from ballbotnav.types import FloatArray, ProgressCallback
from ballbotnav.workers import process_pool

CONFIDENCE = 0.95
"""Confidence level of the failure-probability bounds verification reports."""


def failure_bound(failures: int, samples: int, confidence: float = CONFIDENCE) -> float:
    """One-sided upper confidence bound on a policy's failure probability (Clopper-Pearson).

    The samples are independent draws from the verified region (axis points
    aside), so ``failures`` out of ``samples`` bounds the probability that a
    state drawn the same way fails. With no failure the bound is
    ``1 - (1 - confidence)^(1/samples)``, about ``3 / samples`` at 95 %.

    Parameters
    ----------
    failures, samples
        Failed and simulated samples (``0 <= failures <= samples``).
    confidence
        One-sided confidence level in (0, 1).

    Returns
    -------
    float
        The bound in [0, 1]; 1 for no samples.
    """
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must lie in (0, 1), got {confidence}")
    if samples <= 0 or failures >= samples:
        return 1.0
    if failures == 0:
        return 1.0 - (1.0 - confidence) ** (1.0 / samples)
    from scipy.stats import beta

    return float(beta.ppf(confidence, failures + 1, samples - failures))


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
    def switch_failures(self) -> int:
        """Failed samples of the switch family (:data:`~ballbotnav.policies.funnel.SWITCH`)."""
        return int(np.count_nonzero(~self.outcome.passed & (self.samples.kind == SWITCH)))

    @property
    def failure_bound(self) -> float:
        """One-sided 95 % upper bound on the failure probability these samples give."""
        return failure_bound(self.failures, self.sample_count)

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
        text = (
            f"{self.name}: {self.sample_count} samples, {self.failures} failed, worst margin {self.worst_margin:.3f}, "
            f"failure probability <= {self.failure_bound:.3g} (95 %)"
        )
        index = self.failing_sample
        if index is not None:
            o = self.outcome
            text += (
                f"; sample {index} (D' radius {o.outer_radius[index]:.3f}, goal radius {o.goal_radius[index]:.3f}, "
                f"peak lean {math.degrees(o.peak_lean_rad[index]):.2f} deg)"
            )
        return text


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
        Start each sample at the planned lean plus the tracking law's correction (else the planned lean).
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


@contextlib.contextmanager
def local_executor(workers: int, plant: PlantSettings) -> Iterator[concurrent.futures.Executor | None]:
    """A process pool of ``workers`` processes that each build the simulator once (None for 1 worker).

    Uses the ``spawn`` start method so workers never inherit CasADi or thread state.
    """
    if workers <= 1:
        yield None
        return
    with process_pool(workers, warm_worker, (plant,)) as pool:
        yield pool


SCHEDULER_TIMEOUT_S = 10.0
"""How long a Dask client tries to reach its scheduler (s)."""


def dask_executor(address: str, timeout_s: float | None = None) -> Any:
    """A ``concurrent.futures``-compatible executor on the Dask cluster at ``address``.

    Needs the optional ``distributed`` package. The workers build their
    simulator on first use and keep it (one per worker process); run the
    workers with one thread each. The executor keeps its client alive; call
    its ``shutdown()`` (or the client's ``close()``) when done.

    Raises
    ------
    InfeasibleError
        If ``distributed`` is not installed or the scheduler cannot be reached.
    """
    return dask_client(address, timeout_s).get_executor()


def dask_client(address: str, timeout_s: float | None = None, *, task: str = "verification") -> Any:
    """A ``distributed.Client`` of the Dask cluster at ``address`` (close it when done).

    ``timeout_s``: how long to try to reach the scheduler (default :data:`SCHEDULER_TIMEOUT_S`).

    Raises
    ------
    InfeasibleError
        If ``distributed`` is not installed or the scheduler cannot be reached
        (``task`` names what needed the cluster).
    """
    try:
        import distributed
    except ImportError:  # pragma: no cover - depends on the environment
        raise InfeasibleError(f"{task} on a Dask cluster needs the 'distributed' package") from None
    _check_scheduler_address(address)
    try:
        return distributed.Client(address, timeout=SCHEDULER_TIMEOUT_S if timeout_s is None else timeout_s)
    except (OSError, TimeoutError) as exc:
        raise InfeasibleError(f"cannot reach the Dask scheduler at {address}: {exc}") from None


def _check_scheduler_address(address: str) -> None:
    """Refuse an address Dask cannot parse (no port of a TCP or TLS one) before a client is made of it.

    A client made of a malformed address raises, and one more client in the
    same process can then hang; parsing first costs nothing.
    """
    from distributed.comm import parse_address
    from distributed.comm.addressing import parse_host_port

    try:
        scheme, location = parse_address(address)
        if scheme in ("tcp", "tls"):
            parse_host_port(location)
    except ValueError as exc:
        raise InfeasibleError(
            f"--scheduler {address!r} is not a Dask scheduler address ({exc}); give e.g. tcp://host:8786"
        ) from None


def run_tasks(
    tasks: list[VerificationTask],
    order: Sequence[str],
    executor: Executor | None,
    *,
    stop_early: bool,
    label: str,
    progress: ProgressCallback,
) -> tuple[bool, dict[str, PolicyReport]]:
    """Run a batch of tasks and collect their reports.

    Parameters
    ----------
    tasks
        One task per policy.
    order
        Policy names in the order to submit (and collect) them.
    executor
        Where to run them; None runs them here, one after the other.
    stop_early
        Stop at the first failing policy (in ``order``) and cancel the
        tasks not started yet. Results are collected in ``order``, so which
        reports come back does not depend on timing or worker count.
    label, progress
        ``progress(label, done, total)`` after each collected report.

    Returns
    -------
    passed : bool
        Every policy passed (False as soon as one failed).
    reports : dict[str, PolicyReport]
        The collected reports by policy name.
    """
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
