"""Stages ``simulate`` and ``run``: the hybrid supervisor executing a tree on a robot.

The supervisor only knows the driver interface; this module picks the driver
(the simulated robot or the serial link) and streams every tick into the run
log as it goes.
"""

from __future__ import annotations

import contextlib
import dataclasses
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Literal

import numpy as np

from ballbotnav.artifacts import Artifact, input_record, open_artifact
from ballbotnav.artifacts.run_io import RunLogWriter
from ballbotnav.config import parse_section, read_yaml
from ballbotnav.drivers.settings import ScriptedForce
from ballbotnav.drivers.sim import SimDriver
from ballbotnav.errors import ConfigError
from ballbotnav.library.instances import Library
from ballbotnav.maps.obstacles import Obstacle
from ballbotnav.maps.occupancy import OccupancyMap
from ballbotnav.planning.approach import Approach
from ballbotnav.planning.planner import Planner, PlanTree
from ballbotnav.runtime.driver import Driver
from ballbotnav.runtime.execution import RunResult, TickRecord, execute, frozen_heap
from ballbotnav.runtime.obstacle_watch import ObstacleWatch
from ballbotnav.runtime.settings import (
    ExecutionConfig,
    SupervisorConfig,
    SurveillanceTask,
)
from ballbotnav.runtime.supervisor import Supervisor
from ballbotnav.runtime.surveillance import SurveillanceMission, run_surveillance
from ballbotnav.safe_yaml import short_repr
from ballbotnav.stages.footprint_map import footprint_map
from ballbotnav.stages.sections import sections_yaml
from ballbotnav.stages.settings import Config
from ballbotnav.types import FloatArray

SECTIONS = ("model", "balancing", "supervisor", "execution", "sim")
SERIAL_SECTIONS = ("supervisor", "execution", "serial")
MUJOCO_SECTIONS = SECTIONS + ("mujoco",)

SimulatorName = Literal["sim", "mujoco"]
"""The simulated robots: the Lagrangian model (``sim``) or MuJoCo (``mujoco``)."""
SIMULATORS: tuple[SimulatorName, ...] = ("sim", "mujoco")


def sections_for(driver: str) -> tuple[str, ...]:
    """The config sections a run on ``driver`` (``sim``, ``mujoco`` or ``serial``) records."""
    return {"sim": SECTIONS, "mujoco": MUJOCO_SECTIONS, "serial": SERIAL_SECTIONS}[driver]


def parse_force(text: str, kind: str = "push") -> ScriptedForce:
    """``T:FX,FY:DURATION`` (s, N, N, s) from the command line as a scripted force.

    Raises
    ------
    ConfigError
        If the text does not have that form, a value is not a finite number,
        the start is negative, the duration not positive, or a force
        component beyond ±``MAX_FORCE_N`` (:mod:`ballbotnav.drivers.sim`).
    """
    parts = text.split(":")
    try:
        if len(parts) != 3:
            raise ValueError
        start = float(parts[0])
        fx, fy = (float(v) for v in parts[1].split(","))
        duration = float(parts[2])
    except ValueError:
        raise ConfigError(
            f"--{kind} {short_repr(text)}: expected T:FX,FY:DURATION (s, N, N, s), e.g. 3:0,40:0.3"
        ) from None
    fields = {"kind": kind, "start_s": start, "duration_s": duration, "force_xy": [fx, fy]}
    return parse_section(ScriptedForce, fields, source=f"--{kind} {short_repr(text)}")


def parse_obstacle(text: str) -> Obstacle:
    """``T0:X,Y:R[:VX,VY[:T1]]`` or ``T0:X,Y:WxH[:VX,VY[:T1]]`` from the command line as a dynamic obstacle.

    Raises
    ------
    ConfigError
        One line naming the text, if it does not have that form or a value is out of range.
    """
    try:
        return Obstacle.parse(text)
    except ValueError as exc:
        raise ConfigError(f"--{exc}") from None


def sim_driver(
    config: Config, start: FloatArray, forces: Sequence[ScriptedForce] = (), obstacles: Sequence[Obstacle] = ()
) -> SimDriver:
    """The simulated robot at rest (zero lean) at a start position state, with scripted forces and obstacles."""
    initial = np.zeros(8)
    initial[:4] = start
    plant = dataclasses.replace(
        config.sim.plant,
        initial_state=tuple(float(v) for v in initial),
        forces=tuple(config.sim.plant.forces) + tuple(forces),
    )
    return SimDriver(
        config.model, config.balancing, dataclasses.replace(config.sim, plant=plant), obstacles=tuple(obstacles)
    )


def simulated_driver(
    config: Config,
    name: SimulatorName,
    start: FloatArray,
    forces: Sequence[ScriptedForce] = (),
    obstacles: Sequence[Obstacle] = (),
) -> SimDriver:
    """The simulated robot ``name`` (``sim``: the Lagrangian model, ``mujoco``: MuJoCo) at rest at ``start``.

    Both take the ``sim`` section (period, watchdog, plant: friction, lean
    limit, noise, forces); ``mujoco`` adds the ``mujoco`` section's physics.

    Raises
    ------
    ConfigError
        If ``name`` is neither.
    DriverError
        If ``name`` is ``mujoco`` and the ``mujoco`` package is not installed.
    """
    if name == "sim":
        return sim_driver(config, start, forces, obstacles)
    if name != "mujoco":
        raise ConfigError(f"--driver {short_repr(name)}: expected one of {', '.join(SIMULATORS)}")
    from ballbotnav.drivers.mujoco_driver import MujocoDriver  # noqa: PLC0415 - the optional extra, on demand

    initial = np.zeros(8)
    initial[:4] = start
    plant = dataclasses.replace(config.sim.plant, forces=tuple(config.sim.plant.forces) + tuple(forces))
    return MujocoDriver(
        config.model, config.balancing, dataclasses.replace(config.sim, plant=plant), config.mujoco,
        initial_state=initial, obstacles=tuple(obstacles),
    )


TASK_SECTIONS = ("surveillance", "obstacles")
"""Sections a task file may have (at least one)."""

_OBSTACLE_KEYS = ("appear_s", "center", "radius", "size", "velocity", "disappear_s")


@dataclasses.dataclass(frozen=True)
class TaskFile:
    """A task file: a surveillance task, dynamic obstacles, or both.

    Attributes
    ----------
    surveillance : SurveillanceTask or None
        Goals and loops; None: a point-point run to the tree's goal.
    obstacles : tuple of Obstacle
        Dynamic obstacles for the simulated robot (added to ``--obstacle``).
    """

    surveillance: SurveillanceTask | None = None
    obstacles: tuple[Obstacle, ...] = ()


def load_task(path: Path) -> TaskFile:
    """A task file: YAML with a ``surveillance`` section (goals with velocities, loops), an ``obstacles`` list, or both.

    Each obstacle is the ``--obstacle`` text (``"T0:X,Y:R[:VX,VY[:T1]]"``, or
    a box ``WxH``) or a mapping with ``appear_s``, ``center: [x, y]``, either
    ``radius`` or ``size: [w, h]``, and optionally ``velocity: [vx, vy]`` and
    ``disappear_s``.

    Raises
    ------
    ConfigError
        If the file is missing or malformed, or the task or an obstacle is invalid (naming the entry).
    """
    data = read_yaml(path)
    unknown = [key for key in data if key not in TASK_SECTIONS]
    if unknown or not data:
        raise ConfigError(
            f"{path}: a task file has the sections 'surveillance' and/or 'obstacles' "
            f"(found: {', '.join(map(str, data)) or 'none'})"
        )
    surveillance = None
    if "surveillance" in data:
        surveillance = parse_section(SurveillanceTask, data["surveillance"], source=str(path), path="surveillance")
    entries = data.get("obstacles") or []
    if not isinstance(entries, list):
        raise ConfigError(f"{path}: obstacles: expected a list, got {short_repr(entries)}")
    obstacles = tuple(_task_obstacle(path, index, entry) for index, entry in enumerate(entries))
    return TaskFile(surveillance=surveillance, obstacles=obstacles)


def _task_obstacle(path: Path, index: int, entry: object) -> Obstacle:
    where = f"{path}: obstacles[{index}]"
    if isinstance(entry, str):
        try:
            return Obstacle.parse(entry)
        except ValueError as exc:
            raise ConfigError(f"{where}: {exc}") from None
    if not isinstance(entry, dict):
        raise ConfigError(f"{where}: expected the --obstacle text or a mapping, got {short_repr(entry)}")
    unknown = [str(key) for key in entry if key not in _OBSTACLE_KEYS]
    if unknown:
        raise ConfigError(f"{where}: unknown key '{unknown[0]}' (known: {', '.join(_OBSTACLE_KEYS)})")
    if ("radius" in entry) == ("size" in entry):
        raise ConfigError(f"{where}: give either 'radius' (a disc) or 'size: [w, h]' (a box)")
    try:
        if "radius" in entry:
            radius = float(entry["radius"])
            half, box = (radius, radius), False
        else:
            width, height = (float(v) for v in entry["size"])
            half, box = (width / 2.0, height / 2.0), True
        return Obstacle(
            center=tuple(float(v) for v in entry.get("center", ())),  # type: ignore[arg-type]
            half_size=half,
            box=box,
            appear_s=float(entry.get("appear_s", 0.0)),
            disappear_s=float(entry.get("disappear_s", float("inf"))),
            velocity=tuple(float(v) for v in entry.get("velocity", (0.0, 0.0))),  # type: ignore[arg-type]
        )
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{where}: {' '.join(str(exc).split())}") from None


def check_task(planner: Planner, task: SurveillanceTask) -> None:
    """Check every goal of a surveillance task (on the map, in a trim's goal domain) before a run starts.

    Raises
    ------
    GoalError
        Naming the first goal that cannot be used.
    """
    SurveillanceMission(planner, task)


def patrol(
    config: Config,
    planner: Planner,
    task: SurveillanceTask,
    driver: Driver,
    *,
    on_tick: Callable[[TickRecord], None] | None = None,
) -> RunResult:
    """Execute a surveillance task: replan at every goal change, loop through the goals.

    The tree of every goal is repaired around the obstacles the robot reports, as in :func:`supervise`.
    """
    approach = approach_for(config, planner.library, planner.occupancy)
    return run_surveillance(
        driver, planner, task, config.supervisor, config.execution, on_tick=on_tick,
        fall_lean_rad=config.model.balancing_lean_limit_rad, approach=approach,
        obstacles=ObstacleWatch(planner, planner.footprint_radius_m),
    )


def approach_for(config: Config, library: Library, occupancy: OccupancyMap | None) -> Approach | None:
    """Approach moves on the library's map, inflated by the footprint (None without a map or when disabled)."""
    if occupancy is None or not config.supervisor.approach.enabled:
        return None
    return Approach(library, footprint_map(config, occupancy, library), config.supervisor.approach)


def supervise(
    config: Config,
    library: Library,
    tree: PlanTree,
    driver: Driver,
    *,
    occupancy: OccupancyMap | None = None,
    on_tick: Callable[[TickRecord], None] | None = None,
    stop: Callable[[], bool] | None = None,
    planner: Planner | None = None,
) -> RunResult:
    """Execute a point-point task: the supervisor follows ``tree`` on ``driver`` until the run ends.

    With the library's ``occupancy`` the supervisor may make approach moves
    (:mod:`ballbotnav.planning.approach`); without it, it balances in place
    when no switch region holds the state. A body lean beyond the model's
    balancing lean limit is a fall: the run ends with outcome ``fell``. With
    the ``planner`` (of the tree's library and graph) the tree is repaired
    around the obstacles the robot reports
    (:class:`~ballbotnav.runtime.obstacle_watch.ObstacleWatch`).
    """
    supervisor = Supervisor(library, tree, config.supervisor, approach=approach_for(config, library, occupancy))
    watch = None if planner is None else ObstacleWatch(planner, planner.footprint_radius_m)
    return execute(
        driver, supervisor, config=config.execution, on_tick=on_tick, stop=stop,
        fall_lean_rad=config.model.balancing_lean_limit_rad, obstacles=watch,
    )


def logged_run(
    output: Path,
    config: Config,
    source: Artifact | Path,
    driver: Driver,
    work: Callable[[Callable[[TickRecord], None]], RunResult],
    *,
    driver_name: str = "sim",
    real_time: bool = False,
) -> RunResult:
    """Run ``work`` on ``driver`` while streaming its ticks and events into a run log at ``output``.

    The log records the config sections of ``driver_name``
    (:func:`sections_for`) and ``source`` (the tree or graph the run follows,
    open or by path) as its input. ``work(on_tick)`` is :func:`supervise` or :func:`patrol`
    with ``on_tick`` passed on. An exception aborts the log (no partial file
    remains) and propagates; otherwise the log is finished with the outcome.
    ``real_time``: keep the garbage collector's full passes off the loop
    (:func:`~ballbotnav.runtime.execution.frozen_heap`).
    """
    if not isinstance(source, Artifact):
        with open_artifact(source) as source:
            pass  # its provenance record is all the log needs
    log = RunLogWriter(
        output,
        driver=driver_name,
        config_yaml=sections_yaml(config, *sections_for(driver_name)),
        inputs=[input_record(source, relative_to=output.parent)],
    )

    def record(tick: TickRecord) -> None:
        log.tick(tick.time_s, tick.state, tick.lean_reference, tick.policy, tick.obstacles)
        for event in tick.events:
            log.event(event.time_s, event.kind, event.node, event.reason)

    try:
        with frozen_heap() if real_time else contextlib.nullcontext(), driver:
            result = work(record)
    except BaseException:
        log.abort()
        raise
    replan_ms = 1e3 * np.asarray(result.replan_wall_s, dtype=float)
    log.finish(
        result.outcome,
        result.message,
        goals_reached=result.goals_reached,
        replanning_ms=replan_ms if replan_ms.size else np.zeros(0),
        arrival_s=result.arrival_s,
    )
    return result


__all__ = [
    "MUJOCO_SECTIONS",
    "SIMULATORS",
    "ExecutionConfig",
    "SimulatorName",
    "SupervisorConfig",
    "TaskFile",
    "check_task",
    "load_task",
    "logged_run",
    "parse_force",
    "parse_obstacle",
    "patrol",
    "sections_for",
    "sim_driver",
    "simulated_driver",
    "supervise",
]
