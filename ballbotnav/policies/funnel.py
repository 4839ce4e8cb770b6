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

Each sample runs on the policy in a given orientation (quarter turns, see
:meth:`Policy.placed`): the body's roll and pitch inertias differ, so the
policy turned by 90° is a slightly different control problem (180° and 270°
are mirror images of 0° and 90°). All samples of a policy, in every
orientation, run as one batch.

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

from ballbotnav.control.balancing import BalancingController
from ballbotnav.control.closed_loop import ClosedLoopSimulator
from ballbotnav.control.settings import BalancingConfig, SensorNoise
from ballbotnav.model.dynamics3d import Ballbot3D
from ballbotnav.model.params import BallbotParams
from ballbotnav.policies.policy import Policy
from ballbotnav.policies.settings import SwitchSampling
from ballbotnav.types import FloatArray, frozen_array

AXIS, SURFACE, INTERIOR, SWITCH = 0, 1, 2, 3
"""Values of :attr:`SampleSet.kind`: the handover family (axis, surface, interior points) and switch samples."""

SWITCH_CORNERS = 16
"""The first switch samples of each orientation take the 16 corners of the shape box."""

_TIME_TOL = 1e-9


@dataclasses.dataclass(frozen=True)
class PlantSettings:
    """Everything that defines the simulated closed loop (hashable: it keys the per-process simulator).

    Attributes
    ----------
    params : BallbotParams
        The simulated robot (the plant).
    balancing : BalancingConfig
    friction : bool
        Joint friction in the plant (and its compensation in the controller).
    outer_period_s : float
        Period of the tracking law (s).
    jit : bool
        JIT-compile the closed-loop step (falls back to the interpreter).
    design_params : BallbotParams or None
        The parameters the inner balancing controller was designed with, when
        the simulated robot differs from the design (None: the plant's own).
    """

    params: BallbotParams
    balancing: BalancingConfig
    friction: bool = False
    outer_period_s: float = 0.01
    jit: bool = False
    design_params: BallbotParams | None = None

    @property
    def controller_params(self) -> BallbotParams:
        """The parameters the balancing controller is built from."""
        return self.design_params if self.design_params is not None else self.params

    @property
    def mismatched(self) -> bool:
        """Whether the simulated robot differs from the one the controller was designed for."""
        return self.design_params is not None and self.design_params != self.params


@functools.lru_cache(maxsize=4)
def simulator_for(plant: PlantSettings) -> ClosedLoopSimulator:
    """The closed-loop simulator of ``plant``, built once per process and then reused.

    This per-process memo of compiled CasADi functions is what a worker
    initializer warms up; it holds no results.
    """
    model = Ballbot3D(plant.params, friction=plant.friction)
    controller = BalancingController(plant.controller_params, plant.balancing, friction=plant.friction)
    return ClosedLoopSimulator(model, controller, outer_period_s=plant.outer_period_s, jit=plant.jit)


def warm_worker(plant: PlantSettings) -> None:
    """Worker initializer: build (and compile) the simulator of ``plant`` in this process."""
    simulator_for(plant)


@dataclasses.dataclass(frozen=True, eq=False)
class SampleSet:
    """Seeded samples of a start domain, independent of its scale.

    Attributes
    ----------
    kind : ndarray (n,) int
        :data:`AXIS`, :data:`SURFACE` or :data:`INTERIOR` (handover samples,
        whose lean starts at the tracking law's) or :data:`SWITCH` (switch
        samples, whose lean starts at the plan's).
    turns : ndarray (n,) int
        Orientation of the policy the sample is run on, in quarter turns
        (:meth:`Policy.placed`).
    unit : ndarray (n, 4)
        Normalised coordinates ``u``: the initial position state is
        ``c(0) + A u`` with ``A = P_S^{-1/2}`` (``|u| = 1`` on the surface), in
        the turned policy's frame.
    shape_offset : ndarray (n, 4)
        Perturbation of the initial shape state ``[roll, pitch, roll', pitch']`` (rad, rad/s).
    noise_seed : ndarray (n,) int
        Seed of each sample's sensor-noise stream.
    """

    kind: np.ndarray
    turns: np.ndarray
    unit: FloatArray
    shape_offset: FloatArray
    noise_seed: np.ndarray

    def __post_init__(self) -> None:
        n = np.asarray(self.kind).shape[0]
        for name, shape, dtype in (
            ("kind", (n,), np.int64), ("turns", (n,), np.int64), ("unit", (n, 4), float),
            ("shape_offset", (n, 4), float), ("noise_seed", (n,), np.int64),
        ):
            array = frozen_array(getattr(self, name), dtype)
            if array.shape != shape:
                raise ValueError(f"SampleSet.{name} must have shape {shape}, got {array.shape}")
            object.__setattr__(self, name, array)

    def __len__(self) -> int:
        return int(self.kind.shape[0])

    def subset(self, indices: np.ndarray) -> SampleSet:
        """The samples at ``indices``."""
        index = np.asarray(indices, dtype=np.intp)
        return SampleSet(
            self.kind[index], self.turns[index], self.unit[index], self.shape_offset[index], self.noise_seed[index]
        )

    def head(self, count: int) -> SampleSet:
        """The first ``count`` handover and the first ``count`` switch samples of every orientation (for screening)."""
        switch = self.kind == SWITCH
        index = [
            np.flatnonzero((self.turns == k) & (switch == family))[: int(count)]
            for k in np.unique(self.turns)
            for family in (False, True)
        ]
        return self.subset(np.sort(np.concatenate(index)) if index else np.zeros(0, dtype=np.intp))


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
    orientations: tuple[int, ...] = (0,),
    switch: SwitchSampling = SwitchSampling(),
) -> SampleSet:
    """Handover samples of the start domain, then switch samples of the switch region, per orientation.

    Handover family: the 8 axis points and ``surface`` uniform points of the
    start domain's surface, plus ``interior`` points; surface points are
    uniform in direction in the domain's normalised coordinates, interior
    points uniform in volume; each sample's shape perturbation is uniform in
    the box ``±[lean, lean, rate, rate]`` (added to the tracking law's lean).
    Switch family (``switch.count > 0``): the 8 axis points of the start domain
    shrunk by ``switch.ratio`` and ``switch.count`` points of it, half on its
    surface and half inside; shape perturbations (added to the plan's lean)
    at the 16 corners of the switch box first, then uniform in it. The same
    points are used in every orientation of ``orientations`` (quarter turns),
    each with its own noise seed. Everything is drawn from
    ``(seed, CRC-32 of the policy name)``.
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
    if switch.count > 0:
        switch_unit, switch_offset = _switch_samples(rng, axes, switch)
        unit = np.concatenate([unit, switch_unit])
        offset = np.concatenate([offset, switch_offset])
        kind = np.concatenate([kind, np.full(switch_unit.shape[0], SWITCH)])
    count = len(orientations)
    total = unit.shape[0] * count
    seeds = np.array(
        [np.random.SeedSequence([int(seed), key, i]).generate_state(1)[0] for i in range(total)], dtype=np.int64
    )
    turns = np.repeat(np.asarray(orientations, dtype=np.int64), unit.shape[0])
    return SampleSet(
        kind=np.tile(kind, count),
        turns=turns,
        unit=np.tile(unit, (count, 1)),
        shape_offset=np.tile(offset, (count, 1)),
        noise_seed=seeds,
    )


def _switch_samples(rng: np.random.Generator, axes: FloatArray, switch: SwitchSampling) -> tuple[FloatArray, FloatArray]:
    """Unit coordinates (inside the ratio-shrunk ball) and shape offsets (box corners first) of the switch family."""
    n = int(switch.count)
    directions = rng.standard_normal((n, 4))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    radii = np.ones(n)
    radii[n // 2 :] = rng.random(n - n // 2) ** 0.25
    unit = np.concatenate([axes, -axes, directions * radii[:, None]]) * switch.ratio
    bounds = np.array([switch.lean_rad, switch.lean_rad, switch.lean_rate_rad_s, switch.lean_rate_rad_s])
    signs = rng.uniform(-1.0, 1.0, size=(unit.shape[0], 4))
    corners = np.array(np.meshgrid(*[[-1.0, 1.0]] * 4, indexing="ij")).reshape(4, -1).T
    head = min(SWITCH_CORNERS, unit.shape[0])
    signs[:head] = corners[:head]
    return unit, signs * bounds


def initial_states(policy: Policy, samples: SampleSet, tracking_lean: bool = True) -> FloatArray:
    """(n, 8) initial full states of the samples, each in its orientation of ``policy`` at its current scale.

    The position state is ``c(0) + P_S^{-1/2} u``. With ``tracking_lean`` the
    initial lean of a handover sample is the planned lean plus the tracking
    law's correction ``K(0) (c(0) - s)`` at that state (the lean of a robot
    handed over by a preceding policy with the same gain), otherwise the
    planned lean; a switch sample (:data:`SWITCH`) always starts at the
    planned lean (a robot that was balancing, not tracking). The lean rate is
    the planned one. The shape offsets are added on top.
    """
    out = np.empty((len(samples), 8))
    for turns in np.unique(samples.turns):
        rows = samples.turns == turns
        placed = policy.placed(int(turns))
        start = placed.start_domain
        position = start.center + samples.unit[rows] @ start.sqrt_inverse_shape
        shape = np.broadcast_to(placed.shape[0], (position.shape[0], 4)).copy()
        if tracking_lean:
            handover = samples.kind[rows] != SWITCH
            correction = (placed.center[0] - position) @ placed.gain[0].T
            shape[handover, :2] += correction[handover]
        out[rows] = np.hstack([position, shape + samples.shape_offset[rows]])
    return out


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
            object.__setattr__(self, name, frozen_array(getattr(self, name)))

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
    out = np.empty((len(samples), steps, 8))
    for stream, seed in zip(out, samples.noise_seed):  # each sample's own stream, drawn in place
        np.random.default_rng(int(seed)).standard_normal(out=stream)
    out *= std
    return out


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

    All samples run in one batch; each follows its orientation
    (``samples.turns``) of the policy.

    Parameters
    ----------
    policy
        The policy (at the scale whose domains are checked), in the palette frame.
    x0
        (n, 8) initial states, e.g. from :func:`initial_states`.
    samples
        The samples ``x0`` came from (orientations and noise seeds).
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
    x = np.array(x0, dtype=float).reshape(-1, 8)
    n = x.shape[0]
    m, dt, period = sim.inner_steps, sim.dt, sim.outer_period_s
    t_final = policy.duration_s
    n_outer = max(1, int(math.ceil(t_final / period - _TIME_TOL)))
    limit = plant.params.balancing_lean_limit_rad

    orientations, group = np.unique(samples.turns, return_inverse=True)
    placed = [policy.placed(int(k)) for k in orientations]
    t_outer = period * np.arange(n_outer)
    t_inner = (t_outer[:, None] + dt * np.arange(1, m + 1)).reshape(-1)
    outer = [p.sample(t_outer) for p in placed]
    inner = [p.sample(t_inner) for p in placed]
    # per-orientation arrays, indexed by each sample's group
    center_outer = np.stack([o.center for o in outer])  # (G, n_outer, 4)
    gain_outer = np.stack([o.gain for o in outer])
    lean_outer = np.stack([o.lean for o in outer])
    center_inner = np.stack([i.center for i in inner])  # (G, n_inner, 4)
    outer_p_inner = np.stack([i.outer_P for i in inner])  # (G, n_inner, 4, 4)
    active = t_inner <= t_final + _TIME_TOL
    std = None if noise is None else noise.std
    if std is not None and not np.any(std > 0):
        std = None
    noise_all = _noise(samples, n_outer * m, std)

    outer_level = np.empty(n)
    for g, p in enumerate(placed):
        outer_level[group == g] = p.levels(0.0, x[group == g, :4], outer=True)
    peak = np.hypot(x[:, 4], x[:, 5])
    completed = True
    block_start = x
    last_states = None
    for j in range(n_outer):
        block = slice(j * m, (j + 1) * m)
        noise_block = None if noise_all is None else noise_all[:, block]
        measured = x if noise_block is None else x + noise_block[:, 0]
        error = center_outer[group, j] - measured[:, :4]
        ref = lean_outer[group, j] + np.einsum("nij,nj->ni", gain_outer[group, j], error)
        states, _ = sim.step(x, ref, noise=noise_block)
        diff = states[:, :, :4] - center_inner[group, block]
        level = np.einsum("nki,nkij,nkj->nk", diff, outer_p_inner[group, block], diff)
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
        final = _final_state(t_final, block_start, last_states, t_outer[-1], dt)
        goal_level = np.empty(n)
        for g, p in enumerate(placed):
            goal_level[group == g] = p.goal_domain.level(final[group == g])
        goal_level = np.where(np.isfinite(goal_level), goal_level, np.inf)
        goal_radius = np.sqrt(np.maximum(goal_level, 0.0))
    else:
        goal_radius = np.full(n, np.nan)
    return SampleOutcome(
        outer_radius=np.sqrt(np.maximum(outer_level, 0.0)),
        goal_radius=goal_radius,
        peak_lean_rad=peak,
        lean_limit_rad=limit,
        completed=completed,
    )


def _final_state(
    t_final: float, block_start: FloatArray, states: FloatArray, t_block: float, dt: float
) -> FloatArray:
    """Position states (n, 4) at t_f, interpolated between the inner steps of the last outer period."""
    trajectory = np.concatenate([block_start[:, None, :4], states[:, :, :4]], axis=1)
    offset = (t_final - t_block) / dt
    k = int(np.clip(math.floor(offset), 0, trajectory.shape[1] - 2))
    w = offset - k
    return (1.0 - w) * trajectory[:, k] + w * trajectory[:, k + 1]
