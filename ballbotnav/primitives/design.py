"""The primitives stage: design every primitive of a palette (``design-primitives``).

:func:`design_palette` is a pure function: config and model parameters in, a
:class:`PrimitiveSet` out. Trims are steady states written down directly;
maneuvers are planned by :class:`ShapePlanner`. Maneuvers that share a mesh
size share one compiled NLP and form a *chain* solved in palette order (with
``planner.warm_start``, each starts from the most similar maneuver solved
before it in the chain). Chains run in parallel worker processes ("spawn"
start method: call from code under ``if __name__ == "__main__":``); since a
chain's content and order depend only on the config, the result does not
depend on the number of workers.
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import math
import os
from collections.abc import Sequence

import numpy as np

from ballbotnav.errors import ConfigError, InfeasibleError
from ballbotnav.model.dynamics3d import Ballbot3D
from ballbotnav.model.params import BallbotParams
from ballbotnav.primitives.check import shape_residual
from ballbotnav.primitives.inverse_dynamics import InverseDynamics
from ballbotnav.primitives.palette import PaletteConfig, PrimitiveSpec
from ballbotnav.primitives.planner import Boundary, PlanResult, ShapePlanner
from ballbotnav.primitives.primitive import Primitive, PrimitiveSet, SolveReport
from ballbotnav.types import ProgressCallback, no_progress
from ballbotnav.workers import process_pool

TASK = "design-primitives"
"""Task name reported to the progress callback."""

RESIDUAL_REFINE = 2
"""Residual re-check points per stored sample interval at design time."""


@dataclasses.dataclass(frozen=True)
class _Context:
    """Everything a worker needs, picklable."""

    config: PaletteConfig
    params: BallbotParams


class _Designer:
    """Per-process state: the model, the planner with its NLP cache, inverse dynamics."""

    def __init__(self, context: _Context) -> None:
        self.config = context.config
        self.params = context.params
        self.model = Ballbot3D(context.params)
        torque_model = Ballbot3D(context.params, friction=True) if self.config.friction_in_torque else self.model
        self.inverse = InverseDynamics(torque_model)
        self.lean_bound = self.config.lean_bound_rad(context.params.primitive_lean_limit_deg)
        self.planner = ShapePlanner(self.model, self.config.planner, self.lean_bound)

    def trim(self, spec: PrimitiveSpec) -> Primitive:
        duration = self.config.duration_of(spec)
        velocity = np.asarray(spec.start_velocity, dtype=float)
        samples = self.config.planner.samples_per_interval * self.config.planner.mesh_intervals(duration) + 1
        primitive = Primitive.trim(spec.name, velocity, duration, samples)
        hold = self.inverse.torque(primitive.full_state[:1], primitive.full_state_derivative[:1])[0]
        return Primitive.trim(spec.name, velocity, duration, samples, torque=hold)

    def boundary(self, spec: PrimitiveSpec) -> Boundary:
        return Boundary(
            displacement=self.config.displacement_of(spec),
            start_velocity=np.asarray(spec.start_velocity, dtype=float),
            end_velocity=np.asarray(spec.end_velocity, dtype=float),
            duration_s=self.config.duration_of(spec),
        )

    def maneuver(self, spec: PrimitiveSpec, plan: PlanResult) -> Primitive:
        boundary = self.boundary(spec)
        knots = plan.knots
        intervals = knots.t.size - 1
        samples = self.config.planner.samples_per_interval
        t = np.linspace(0.0, boundary.duration_s, intervals * samples + 1)
        t[::samples] = knots.t  # the knots are samples, exactly
        q, qd, qdd = (knots.sample(t, k) for k in range(3))
        for array, source in ((q, knots.value), (qd, knots.rate), (qdd, knots.acceleration)):
            array[::samples] = source
        state = np.hstack([q[:, :2], qd[:, :2], q[:, 2:], qd[:, 2:]])
        derivative = np.hstack([qd[:, :2], qdd[:, :2], qd[:, 2:], qdd[:, 2:]])
        draft = Primitive(
            name=spec.name,
            role="maneuver",
            duration_s=boundary.duration_s,
            displacement_m=boundary.displacement,
            start_velocity=boundary.start_velocity,
            end_velocity=boundary.end_velocity,
            t=t,
            position=state[:, :4],
            shape=state[:, 4:],
            acceleration=qdd[:, :2],
            shape_acceleration=qdd[:, 2:],
            desired=boundary.nonic().evaluate(t),
            torque=self.inverse.torque(state, derivative),
            report=SolveReport(plan.status, plan.iterations, plan.cost, 0.0, 0.0),
        )
        residual = shape_residual(draft, self.model, RESIDUAL_REFINE).max_ratio
        report = SolveReport(
            status=plan.status,
            iterations=plan.iterations,
            cost=plan.cost,
            peak_lean_rad=draft.peak_lean_rad,
            max_residual_ratio=residual,
            mesh_intervals=intervals,
            solve_time_s=plan.solve_time_s,
        )
        limit = self.config.planner.max_residual_ratio
        if residual > limit:
            raise InfeasibleError(
                f"primitive '{spec.name}': shape residual {residual:.2e} of m_b g l between collocation "
                f"nodes exceeds {limit:g} (IPOPT status {plan.status}); raise planner.intervals_per_second"
            )
        if report.peak_lean_rad > self.lean_bound:
            raise InfeasibleError(
                f"primitive '{spec.name}': peak lean {math.degrees(report.peak_lean_rad):.3f} deg exceeds the "
                f"bound {math.degrees(self.lean_bound):.3f} deg between collocation nodes (IPOPT status "
                f"{plan.status}); raise planner.intervals_per_second"
            )
        return dataclasses.replace(draft, report=report)

    def chain(self, specs: Sequence[PrimitiveSpec]) -> list[Primitive]:
        """Plan maneuvers in order (warm-starting each from the most similar one before it, if enabled)."""
        solved: list[tuple[np.ndarray, PlanResult]] = []
        out = []
        for spec in specs:
            boundary = self.boundary(spec)
            key = _similarity_key(boundary)
            warm = None
            if self.config.planner.warm_start and solved:
                distances = [float(np.linalg.norm(key - other)) for other, _ in solved]
                warm = solved[int(np.argmin(distances))][1]
            plan = self.planner.solve(spec.name, boundary, warm)
            solved.append((key, plan))
            out.append(self.maneuver(spec, plan))
        return out


def _similarity_key(boundary: Boundary) -> np.ndarray:
    """Boundary conditions as one vector (m, m/s, s), for picking warm starts."""
    return np.concatenate(
        [boundary.displacement, boundary.start_velocity, boundary.end_velocity, [boundary.duration_s]]
    )


def _design_chain(context: _Context, names: tuple[str, ...]) -> list[Primitive]:
    """Worker entry point: design the maneuvers ``names`` of ``context.config`` in order."""
    specs = {s.name: s for s in context.config.primitives}
    return _Designer(context).chain([specs[n] for n in names])


def _usable_cpus() -> int:
    """CPUs this process may run on (the affinity mask, not the host's count)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


def _check_speeds(config: PaletteConfig, params: BallbotParams) -> None:
    limit = params.trim_speed_limit_m_s
    for spec in config.primitives:
        for label, velocity in (("start_velocity", spec.start_velocity), ("end_velocity", spec.end_velocity)):
            speed = float(np.hypot(*velocity))
            if speed > limit + 1e-9:
                raise ConfigError(
                    f"primitive '{spec.name}': {label} {list(velocity)} has speed {speed:.4g} m/s above the "
                    f"model's trim_speed_limit_m_s = {limit:g}"
                )


def plan_chains(config: PaletteConfig) -> list[tuple[str, ...]]:
    """Group the maneuvers of ``config`` by mesh size, in palette order.

    Returns
    -------
    list[tuple[str, ...]]
        Maneuver names per chain, longest-running chains first.
    """
    groups: dict[int, list[str]] = {}
    for spec in config.primitives:
        if spec.role == "maneuver":
            groups.setdefault(config.planner.mesh_intervals(config.duration_of(spec)), []).append(spec.name)
    # cost of a chain ~ sum of mesh sizes; schedule the heaviest first
    return [tuple(names) for _, names in sorted(groups.items(), key=lambda kv: -kv[0] * len(kv[1]))]


def design_palette(
    config: PaletteConfig,
    params: BallbotParams,
    progress: ProgressCallback | None = None,
    *,
    workers: int | None = None,
) -> PrimitiveSet:
    """Design every primitive of the palette.

    Parameters
    ----------
    config
        The palette and planner settings.
    params
        Model parameters of the 3D ballbot.
    progress
        Called as ``progress("design-primitives", done, total)`` after each chain.
    workers
        Worker processes for the maneuver chains; None uses every usable CPU
        (at most one per chain), 1 designs everything in this process.

    Returns
    -------
    PrimitiveSet
        Trims first, then maneuvers, each in palette order.

    Raises
    ------
    ConfigError
        If a primitive's speed exceeds the model's trim speed limit.
    InfeasibleError
        If a maneuver cannot be planned; the one-line message names the
        primitive and IPOPT's status.
    """
    _check_speeds(config, params)
    context = _Context(config=config, params=params)
    chains = plan_chains(config)
    total = len(config.primitives)
    report = progress if progress is not None else no_progress
    designer = _Designer(context)
    designed: dict[str, Primitive] = {}
    for spec in config.primitives:
        if spec.role == "trim":
            designed[spec.name] = designer.trim(spec)
    report(TASK, len(designed), total)
    count = min(workers if workers is not None else _usable_cpus(), len(chains))
    if count <= 1:
        for names in chains:
            for primitive in designer.chain([s for n in names for s in config.primitives if s.name == n]):
                designed[primitive.name] = primitive
            report(TASK, len(designed), total)
    else:
        with process_pool(count) as pool:
            futures = [pool.submit(_design_chain, context, names) for names in chains]
            for future in concurrent.futures.as_completed(futures):
                for primitive in future.result():
                    designed[primitive.name] = primitive
                report(TASK, len(designed), total)
    ordered = [designed[s.name] for s in config.primitives if s.role == "trim"]
    ordered += [designed[s.name] for s in config.primitives if s.role == "maneuver"]
    return PrimitiveSet(distance_parameter_m=config.distance_parameter_m, primitives=tuple(ordered))
