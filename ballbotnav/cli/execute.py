"""``ballbotnav simulate`` and ``ballbotnav run``: execute a planned tree on a robot."""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Literal

import typer

from ballbotnav.cli.common import (
    EXIT_GOAL_NOT_REACHED,
    ConfigOption,
    JsonOption,
    check_artifact_output,
    config_from,
    emit,
    output_option,
)
from ballbotnav.errors import ConfigError

if TYPE_CHECKING:
    from collections.abc import Callable

    from ballbotnav.drivers.settings import ScriptedForce
    from ballbotnav.maps.obstacles import Obstacle
    from ballbotnav.planning.planner import Planner
    from ballbotnav.runtime.driver import Driver
    from ballbotnav.runtime.execution import RunResult, TickRecord
    from ballbotnav.stages.settings import Config

TreeArgument = Annotated[Path, typer.Argument(metavar="TREE", help="tree.h5 from plan.")]
StartOption = Annotated[str | None, typer.Option("--start", help="Start position X,Y[,VX,VY] of the simulated robot.")]
ForceOption = Annotated[
    list[str] | None, typer.Option("--push", help="A push T:FX,FY:DURATION (s, N, N, s); repeatable.")
]
DragOption = Annotated[
    list[str] | None, typer.Option("--drag", help="A drag T:FX,FY:DURATION (a longer pull); repeatable.")
]
ObstacleOption = Annotated[
    list[str] | None,
    typer.Option(
        "--obstacle",
        help="A dynamic obstacle T0:X,Y:R (disc) or T0:X,Y:WxH (box), then optionally :VX,VY and :T1; repeatable.",
    ),
]
TaskOption = Annotated[
    Path | None,
    typer.Option(
        "--task",
        help="Task YAML: 'surveillance' (moving goals, loops: replan at each goal instead of the tree's goal) "
        "and/or 'obstacles' (dynamic obstacles, as --obstacle).",
    ),
]


SimulatorOption = Annotated[
    Literal["sim", "mujoco"],
    typer.Option("--driver", help="The simulated robot: sim (the project's Lagrangian model) or mujoco (MuJoCo physics)."),
]


def simulate_command(
    tree: TreeArgument,
    driver: SimulatorOption = "sim",
    start: StartOption = None,
    push: ForceOption = None,
    drag: DragOption = None,
    obstacle: ObstacleOption = None,
    task: TaskOption = None,
    config: ConfigOption = None,
    output: Annotated[Path, output_option("run.h5")] = Path("run.h5"),
    json: JsonOption = False,
) -> None:
    """Execute the tree (or a surveillance task) on a simulated robot, as fast as the computer allows."""
    settings = config_from(config)
    check_artifact_output(output, config)
    settings = dataclasses.replace(settings, sim=dataclasses.replace(settings.sim, real_time=False))
    _execute(settings, tree, driver, start, push, drag, None, output, json, task, obstacle)


def run_command(
    tree: TreeArgument,
    driver: Annotated[
        Literal["sim", "serial", "mujoco"],
        typer.Option("--driver", help="The robot: sim (Lagrangian model), mujoco (MuJoCo physics) or serial."),
    ] = "sim",
    port: Annotated[str | None, typer.Option("--port", help="Serial device of the robot (driver serial).")] = None,
    start: StartOption = None,
    push: ForceOption = None,
    drag: DragOption = None,
    obstacle: ObstacleOption = None,
    task: TaskOption = None,
    config: ConfigOption = None,
    output: Annotated[Path, output_option("run.h5")] = Path("run.h5"),
    json: JsonOption = False,
) -> None:
    """Execute the tree (or a surveillance task) in real time on the simulated or a serial-connected robot."""
    settings = config_from(config)
    check_artifact_output(output, config)
    if driver != "serial":
        settings = dataclasses.replace(settings, sim=dataclasses.replace(settings.sim, real_time=True))
    elif start is not None or push or drag or obstacle:
        raise ConfigError(
            "--start, --push, --drag and --obstacle apply to the sim and mujoco drivers only; "
            "a real robot starts where it is"
        )
    _execute(settings, tree, driver, start, push, drag, port, output, json, task, obstacle)


def _execute(
    settings: Config,
    tree_path: Path,
    driver_name: str,
    start: str | None,
    push: list[str] | None,
    drag: list[str] | None,
    port: str | None,
    output: Path,
    as_json: bool,
    task_path: Path | None = None,
    obstacle: list[str] | None = None,
) -> None:

    from ballbotnav.artifacts.tree_io import load_tree_with_graph
    from ballbotnav.stages import execute as execute_stage
    from ballbotnav.stages import plan as plan_stage

    check_artifact_output(output, tree_path, task_path)
    task_file = None if task_path is None else execute_stage.load_task(task_path)
    task = None if task_file is None else task_file.surveillance
    forces = [execute_stage.parse_force(text, "push") for text in push or ()]
    forces += [execute_stage.parse_force(text, "drag") for text in drag or ()]
    obstacles = [execute_stage.parse_obstacle(text) for text in obstacle or ()]
    if task_file is not None and task_file.obstacles:
        if driver_name == "serial":
            raise ConfigError(
                f"{task_path}: obstacles apply to the sim and mujoco drivers only; a real robot "
                "(or robot-emulator --obstacle) reports its own"
            )
        obstacles += task_file.obstacles
    tree, tree_artifact, planning = load_tree_with_graph(tree_path, output=output)
    library = planning.library
    planner = plan_stage.planner(settings, library, planning.graph, planning.occupancy)
    if task is not None:
        execute_stage.check_task(planner, task)  # every goal, before the run log is opened
    robot = _driver(settings, driver_name, start, forces, port, planner, obstacles)
    real_time = driver_name == "serial" or settings.sim.real_time

    def work(record: Callable[[TickRecord], None]) -> RunResult:
        if task is None:
            return execute_stage.supervise(
                settings, library, tree, robot, occupancy=planning.occupancy, on_tick=record, planner=planner
            )
        return execute_stage.patrol(settings, planner, task, robot, on_tick=record)

    started = time.perf_counter()
    result = execute_stage.logged_run(
        output, settings, tree_artifact, robot, work, driver_name=driver_name, real_time=real_time
    )
    elapsed = time.perf_counter() - started
    contact = _obstacle_contact(result, obstacles, planner.footprint_radius_m)
    _summarise(result, output, elapsed, as_json, contact)
    if not result.success or contact.get("contact_ticks", 0):  # the log is written, the exit code says so
        raise typer.Exit(EXIT_GOAL_NOT_REACHED)


def _obstacle_contact(result: RunResult, obstacles: list[Obstacle], radius_m: float) -> dict[str, float | int]:
    """Clearance of the robot's footprint from the scripted obstacles over the run (empty without obstacles)."""
    if not obstacles or not result.ticks:
        return {}
    from ballbotnav.maps.obstacles import clearance

    gap = clearance(obstacles, result.t, result.state[:, :2]) - radius_m
    touching = gap < 0.0
    return {
        "min_obstacle_clearance_m": float(gap.min()),
        "contact_ticks": int(touching.sum()),
        "first_contact_s": float(result.t[touching][0] - result.t[0]) if touching.any() else float("nan"),
    }


def _driver(
    settings: Config,
    name: str,
    start: str | None,
    forces: list[ScriptedForce],
    port: str | None,
    planner: Planner,
    obstacles: list[Obstacle] | None = None,
) -> Driver:
    from ballbotnav.stages import execute as execute_stage
    from ballbotnav.stages import plan as plan_stage

    if name == "serial":
        from ballbotnav.drivers.serial.driver import SerialDriver

        serial_config = settings.serial if port is None else dataclasses.replace(settings.serial, port=port)
        return SerialDriver(config=serial_config)
    if start is None:
        raise ConfigError("--start X,Y is needed to place the simulated robot")
    state = plan_stage.parse_state(start, "--start")
    planner.check_start(state)
    return execute_stage.simulated_driver(settings, name, state, forces, obstacles or ())  # type: ignore[arg-type]


def _summarise(
    result: RunResult, output: Path, elapsed: float, as_json: bool, contact: dict[str, float | int] | None = None
) -> None:
    import numpy as np

    lean_deg = np.degrees(np.hypot(result.state[:, 4], result.state[:, 5])) if result.ticks else np.zeros(1)
    jumps = np.degrees(result.lean_jumps()) if result.ticks > 1 else np.zeros(1)
    handovers = result.jumps_at("handover") if result.ticks > 1 else np.zeros(0)
    counts = {kind: result.events.count(kind) for kind in sorted(set(result.events.kind))}
    summary = {
        "output": str(output),
        "outcome": result.outcome,
        "message": result.message,
        "duration_s": result.duration_s,
        "arrival_s": result.arrival_s if result.goals_reached else None,
        "ticks": result.ticks,
        "final_state": result.state[-1].tolist() if result.ticks else None,
        "peak_lean_deg": float(lean_deg.max()),
        "max_lean_ref_jump_deg": float(jumps.max()),
        "max_handover_jump_deg": float(np.degrees(handovers).max()) if handovers.size else 0.0,
        "events": counts,
        "goals_reached": result.goals_reached,
        "replanning_ms": [1e3 * float(v) for v in result.replan_wall_s],
        "wall_s": elapsed,
        **(contact or {}),
    }
    final = result.state[-1] if result.ticks else np.zeros(8)
    text = (
        f"{result.outcome}: {result.message}\n"
        f"{result.duration_s:.2f} s of robot time in {elapsed:.2f} s; final position ({final[0]:.3f}, {final[1]:.3f}) m, "
        f"peak lean {summary['peak_lean_deg']:.2f}°, largest lean-reference step at a handover "
        f"{summary['max_handover_jump_deg']:.4f}°\n"
        f"events: {', '.join(f'{k} {v}' for k, v in counts.items()) or 'none'} -> {output}"
    )
    if contact:
        text += (
            f"\nobstacles: closest footprint clearance {contact['min_obstacle_clearance_m']:.3f} m"
            + (f"; CONTACT for {contact['contact_ticks']} tick(s) from t = {contact['first_contact_s']:.2f} s"
               if contact["contact_ticks"] else ", no contact")
        )
    emit(summary, as_json=as_json, text=text)
