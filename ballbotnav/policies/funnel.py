"""Simulating a policy's funnel on the 3D model from seeded samples of its start domain.

This is the work unit of verification (:mod:`ballbotnav.policies.verification`):
:func:`simulate_samples` runs one policy from a batch of initial states under
the full control architecture — the inner balancing loop at its own rate
(:class:`~ballbotnav.control.closed_loop.ClosedLoopSimulator`) and the
policy's tracking law sampled every outer period — and measures, per sample,

* the largest normalised radius ``sqrt((s - c)^T P' (s - c))`` in ``D'(t)``
  over every inner step of ``[0, t_f]`` (<= 1: stayed inside),
* the normalised radius in the goal domain ``G`` at ``t_f`` (the state at
  ``t_f`` interpolated between the two inner steps around it),
* the peak lean magnitude ``hypot(roll, pitch)``.

Every sample has its own noise seed, so a sample's outcome does not depend on
the batch it was run in: any subset can be re-simulated (:func:`simulate_samples`
with a subset of a :class:`SampleSet`).

The compiled simulator is built once per process (:func:`simulator_for`) and
reused by every task that runs there.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import zlib

import numpy as np

from ballbotnav.control.balancing import BalancingConfig, BalancingController
from ballbotnav.control.closed_loop import ClosedLoopSimulator, SensorNoise
from ballbotnav.model.dynamics3d import Ballbot3D
from ballbotnav.model.params import BallbotParams
from ballbotnav.policies.policy import Policy
from ballbotnav.types import FloatArray

AXIS, SURFACE, INTERIOR = 0, 1, 2
"""Values of :attr:`SampleSet.kind`."""

_TIME_TOL = 1e-9


@dataclasses.dataclass(frozen=True)
class PlantSettings:
    """Everything that defines the simulated closed loop (hashable: it keys the per-process simulator).

    Attributes
    ----------
    params : BallbotParams
    balancing : BalancingConfig
    friction : bool
        Joint friction in the plant (and its compensation in the controller).
    outer_period_s : float
        Period of the tracking law (s).
    jit : bool
        JIT-compile the closed-loop step (falls back to the interpreter).
    """

    params: BallbotParams
    balancing: BalancingConfig
    friction: bool = False
    outer_period_s: float = 0.01
    jit: bool = False


@functools.lru_cache(maxsize=4)
def simulator_for(plant: PlantSettings) -> ClosedLoopSimulator:
    """The closed-loop simulator of ``plant``, built once per process and then reused.

    This per-process memo of compiled CasADi functions is what a worker
    initializer warms up; it holds no results.
    """
    model = Ballbot3D(plant.params, friction=plant.friction)
    controller = BalancingController(plant.params, plant.balancing, friction=plant.friction)
    return ClosedLoopSimulator(model, controller, outer_period_s=plant.outer_period_s, jit=plant.jit)


def warm_worker(plant: PlantSettings) -> None:
    """Worker initializer: build (and compile) the simulator of ``plant`` in this process."""
    simulator_for(plant)


def _frozen(array: FloatArray, dtype: type = float) -> np.ndarray:
    out = np.array(array, dtype=dtype)
    out.setflags(write=False)
    return out


@dataclasses.dataclass(frozen=True, eq=False)
class SampleSet:
    """Seeded samples of a start domain, independent of its scale.

    Attributes
    ----------
    kind : ndarray (n,) int
        :data:`AXIS`, :data:`SURFACE` or :data:`INTERIOR`.
    unit : ndarray (n, 4)
        Normalised coordinates ``u``: the initial position state is
        ``c(0) + A u`` with ``A = P_S^{-1/2}`` (``|u| = 1`` on the surface).
    shape_offset : ndarray (n, 4)
        Perturbation of the initial shape state ``[roll, pitch, roll', pitch']`` (rad, rad/s).
    noise_seed : ndarray (n,) int
        Seed of each sample's sensor-noise stream.
    """

    kind: np.ndarray
    unit: FloatArray
    shape_offset: FloatArray
    noise_seed: np.ndarray

    def __post_init__(self) -> None:
        n = np.asarray(self.kind).shape[0]
        for name, shape, dtype in (
            ("kind", (n,), np.int64), ("unit", (n, 4), float), ("shape_offset", (n, 4), float),
            ("noise_seed", (n,), np.int64),
        ):
            array = _frozen(getattr(self, name), dtype)
            if array.shape != shape:
                raise ValueError(f"SampleSet.{name} must have shape {shape}, got {array.shape}")
            object.__setattr__(self, name, array)

    def __len__(self) -> int:
        return int(self.kind.shape[0])

    def subset(self, indices: np.ndarray) -> SampleSet:
        """The samples at ``indices``."""
        index = np.asarray(indices, dtype=np.intp)
        return SampleSet(self.kind[index], self.unit[index], self.shape_offset[index], self.noise_seed[index])


def policy_seed(name: str) -> int:
    """A stable 32-bit number for a policy name (CRC-32), so seeds do not depend on palette order."""
    return zlib.crc32(name.encode("utf-8"))


def make_samples(
    policy: Policy,
    *,
    seed: int,
    surface: int,
    interior: int,
    lean_offset_rad: float,
    lean_rate_offset_rad_s: float,
) -> SampleSet:
    """The 8 axis points and ``surface`` uniform points of the start domain's surface, plus ``interior`` points.

    Surface points are uniform in direction in the domain's normalised
    coordinates; interior points uniform in volume. Each sample's shape
    perturbation is uniform in the box ``±[lean, lean, rate, rate]``.
    Everything is drawn from ``(seed, CRC-32 of the policy name)``.
    """
    key = policy_seed(policy.name)
    rng = np.random.default_rng([int(seed), key])
    axes = policy.start_domain.axes.T  # unit eigenvectors of P_S, rows
    units = [axes, -axes]
    directions = rng.standard_normal((int(surface) + int(interior), 4))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    units.append(directions[: int(surface)])
    radii = rng.random(int(interior)) ** 0.25
    units.append(directions[int(surface) :] * radii[:, None])
    unit = np.concatenate(units)
    kind = np.concatenate([np.full(8, AXIS), np.full(int(surface), SURFACE), np.full(int(interior), INTERIOR)])
    bounds = np.array([lean_offset_rad, lean_offset_rad, lean_rate_offset_rad_s, lean_rate_offset_rad_s])
    offset = rng.uniform(-1.0, 1.0, size=(unit.shape[0], 4)) * bounds
    seeds = np.array(
        [np.random.SeedSequence([int(seed), key, i]).generate_state(1)[0] for i in range(unit.shape[0])],
        dtype=np.int64,
    )
    return SampleSet(kind=kind, unit=unit, shape_offset=offset, noise_seed=seeds)


def initial_states(policy: Policy, samples: SampleSet, tracking_lean: bool = True) -> FloatArray:
    """(n, 8) initial full states of the samples for ``policy`` at its current scale.

    The position state is ``c(0) + P_S^{-1/2} u``. With ``tracking_lean`` the
    initial lean is the planned lean plus the tracking law's correction
    ``K(0) (c(0) - s)`` at that state (the lean of a robot handed over by a
    preceding policy with the same gain), otherwise the planned lean; the
    lean rate is the planned one. The shape offsets are added on top.
    """
    start = policy.start_domain
    position = start.center + samples.unit @ start.sqrt_inverse_shape
    shape = np.broadcast_to(policy.shape[0], (len(samples), 4)).copy()
    if tracking_lean:
        shape[:, :2] += (policy.center[0] - position) @ policy.gain[0].T
    return np.hstack([position, shape + samples.shape_offset])


@dataclasses.dataclass(frozen=True, eq=False)
class SampleOutcome:
    """Per-sample results of a funnel simulation.

    Attributes
    ----------
    outer_radius : ndarray (n,)
        Largest normalised radius in ``D'(t)`` over ``[0, t_f]`` (inf if the state blew up).
    goal_radius : ndarray (n,)
        Normalised radius in ``G`` at ``t_f`` (nan if the run stopped early).
    peak_lean_rad : ndarray (n,)
        Largest ``hypot(roll, pitch)`` (rad).
    lean_limit_rad : float
        The balancing-domain lean limit the samples were held to.
    completed : bool
        False if the run stopped at the first failure (the radii cover only the simulated part).
    """

    outer_radius: FloatArray
    goal_radius: FloatArray
    peak_lean_rad: FloatArray
    lean_limit_rad: float
    completed: bool

    def __post_init__(self) -> None:
        for name in ("outer_radius", "goal_radius", "peak_lean_rad"):
            object.__setattr__(self, name, _frozen(getattr(self, name)))

    def __len__(self) -> int:
        return int(self.outer_radius.shape[0])

    @property
    def margin(self) -> FloatArray:
        """(n,) smallest of ``1 - outer_radius``, ``1 - goal_radius``, ``1 - peak_lean / limit``; >= 0 passes."""
        with np.errstate(invalid="ignore"):
            parts = np.stack(
                [1.0 - self.outer_radius, 1.0 - self.goal_radius, 1.0 - self.peak_lean_rad / self.lean_limit_rad]
            )
        parts = np.where(np.isnan(parts), -np.inf, parts)
        return parts.min(axis=0)

    @property
    def passed(self) -> np.ndarray:
        """(n,) whether each sample stayed in D'(t), ended in G and kept its lean (never for an unfinished run)."""
        return (self.margin >= 0.0) & self.completed

    @property
    def failures(self) -> int:
        """Number of samples that did not pass."""
        return int(np.count_nonzero(~self.passed))

    def subset(self, indices: np.ndarray) -> SampleOutcome:
        """The outcomes at ``indices``."""
        index = np.asarray(indices, dtype=np.intp)
        return SampleOutcome(
            self.outer_radius[index], self.goal_radius[index], self.peak_lean_rad[index],
            self.lean_limit_rad, self.completed,
        )

    def matches(self, other: SampleOutcome, atol: float = 1e-6) -> bool:
        """Whether two outcomes of the same samples agree: same pass/fail, radii and leans within ``atol``."""
        if len(self) != len(other) or self.completed != other.completed:
            return False
        same = np.array_equal(self.passed, other.passed)
        for mine, theirs in (
            (self.outer_radius, other.outer_radius), (self.goal_radius, other.goal_radius),
            (self.peak_lean_rad, other.peak_lean_rad),
        ):
            same &= bool(np.allclose(mine, theirs, rtol=0.0, atol=atol, equal_nan=True))
        return bool(same)


def _noise(samples: SampleSet, steps: int, std: FloatArray | None) -> FloatArray | None:
    if std is None:
        return None
    streams = [np.random.default_rng(int(s)).standard_normal((steps, 8)) for s in samples.noise_seed]
    return np.stack(streams) * std


def simulate_samples(
    policy: Policy,
    x0: FloatArray,
    samples: SampleSet,
    plant: PlantSettings,
    noise: SensorNoise | None,
    *,
    stop_on_failure: bool = False,
) -> SampleOutcome:
    """Run ``policy`` on the 3D closed loop from the initial states ``x0`` (n, 8).

    Parameters
    ----------
    policy
        The policy (at the scale whose domains are checked).
    x0
        (n, 8) initial states, e.g. from :func:`initial_states`.
    samples
        The samples ``x0`` came from (for their noise seeds).
    plant
        The simulated closed loop.
    noise
        Sensor noise, drawn per sample from its seed; None for none.
    stop_on_failure
        Stop as soon as one sample has left ``D'(t)`` or the balancing
        domain (the outcome is then marked incomplete).

    Returns
    -------
    SampleOutcome
    """
    sim = simulator_for(plant)
    x = np.array(x0, dtype=float)
    n = x.shape[0]
    m, dt, period = sim.inner_steps, sim.dt, sim.outer_period_s
    t_final = policy.duration_s
    n_outer = max(1, int(math.ceil(t_final / period - _TIME_TOL)))
    limit = plant.params.balancing_lean_limit_rad

    t_outer = period * np.arange(n_outer)
    outer = policy.sample(t_outer)
    t_inner = (t_outer[:, None] + dt * np.arange(1, m + 1)).reshape(-1)
    inner = policy.sample(t_inner)
    active = t_inner <= t_final + _TIME_TOL
    std = None if noise is None else noise.std
    if std is not None and not np.any(std > 0):
        std = None
    noise_all = _noise(samples, n_outer * m, std)

    outer_level = np.asarray(policy.levels(0.0, x[:, :4], outer=True))
    peak = np.hypot(x[:, 4], x[:, 5])
    completed = True
    block_start = x
    last_states = None
    for j in range(n_outer):
        block = slice(j * m, (j + 1) * m)
        noise_block = None if noise_all is None else noise_all[:, block]
        measured = x if noise_block is None else x + noise_block[:, 0]
        error = outer.center[j] - measured[:, :4]
        ref = outer.lean[j] + error @ outer.gain[j].T
        states, _ = sim.step(x, ref, noise=noise_block)
        diff = states[:, :, :4] - inner.center[block]
        level = np.einsum("nki,kij,nkj->nk", diff, inner.outer_P[block], diff)
        level = np.where(np.isfinite(level), level, np.inf)
        outer_level = np.maximum(outer_level, np.where(active[block], level, -np.inf).max(axis=1))
        lean = np.hypot(states[:, :, 4], states[:, :, 5])
        lean = np.where(np.isfinite(lean), lean, np.inf)
        peak = np.maximum(peak, np.where(active[block], lean, 0.0).max(axis=1))
        block_start, last_states = x, states
        x = states[:, -1]
        if stop_on_failure and j < n_outer - 1 and (np.any(outer_level > 1.0) or np.any(peak > limit)):
            completed = False
            break
    if completed:
        goal_radius = _goal_radius(policy, block_start, last_states, t_outer[-1], dt)
    else:
        goal_radius = np.full(n, np.nan)
    return SampleOutcome(
        outer_radius=np.sqrt(np.maximum(outer_level, 0.0)),
        goal_radius=goal_radius,
        peak_lean_rad=peak,
        lean_limit_rad=limit,
        completed=completed,
    )


def _goal_radius(
    policy: Policy, block_start: FloatArray, states: FloatArray, t_block: float, dt: float
) -> FloatArray:
    """Normalised radius in G of the state at t_f, interpolated inside the last outer period."""
    trajectory = np.concatenate([block_start[:, None, :4], states[:, :, :4]], axis=1)
    offset = (policy.duration_s - t_block) / dt
    k = int(np.clip(math.floor(offset), 0, trajectory.shape[1] - 2))
    w = offset - k
    final = (1.0 - w) * trajectory[:, k] + w * trajectory[:, k + 1]
    level = policy.goal_domain.level(final)
    level = np.where(np.isfinite(level), level, np.inf)
    return np.sqrt(np.maximum(level, 0.0))
