"""``ballbotnav sim2sim``: the demo's experiments on the sim and the mujoco drivers, side by side."""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from ballbotnav.cli.common import (
    EXIT_GOAL_NOT_REACHED,
    ConfigOption,
    JsonOption,
    ProgressOption,
    config_from,
    emit,
    progress_bar,
)
from ballbotnav.errors import ConfigError
from ballbotnav.tables import table

if TYPE_CHECKING:
    from ballbotnav.experiments.sim2sim import Sim2SimReport


def sim2sim(
    tree: Annotated[Path, typer.Argument(metavar="TREE", help="tree.h5 to the demo goal, from plan.")],
    loop_graph: Annotated[
        Path | None,
        typer.Option("--loop-graph", help="graph.h5 of the surveillance map (demo: graph_loop.h5); without it no loops."),
    ] = None,
    pushes: Annotated[
        int, typer.Option("--pushes", "-n", help="Pushed runs of a campaign on each driver (0: none).")
    ] = 0,
    seed: Annotated[int, typer.Option("--seed", help="Seed of the campaign's pushes.")] = 0,
    max_force: Annotated[
        float | None,
        typer.Option("--max-force", help="Largest push (N).", show_default="40 N, as campaign"),
    ] = None,
    config: ConfigOption = None,
    progress: ProgressOption = True,
    json: JsonOption = False,
) -> None:
    """Run the demo's experiments (and a push campaign) on the sim and the mujoco drivers and compare them."""
    from ballbotnav.artifacts.library_io import load_graph_and_library
    from ballbotnav.artifacts.tree_io import load_tree_with_graph
    from ballbotnav.experiments import campaign as campaign_stage
    from ballbotnav.experiments import sim2sim as stage
    from ballbotnav.stages import plan as plan_stage

    if pushes < 0 or pushes > campaign_stage.MAX_RUNS:
        raise ConfigError(f"--pushes {pushes}: need between 0 and {campaign_stage.MAX_RUNS} runs")
    settings = config_from(config)
    plan_tree, _, planning = load_tree_with_graph(tree)
    loop_planner = None
    if loop_graph is not None:
        loop = load_graph_and_library(loop_graph)
        loop_planner = plan_stage.planner(settings, loop.library, loop.graph, loop.occupancy)
    force = campaign_stage.DEFAULT_MAX_FORCE_N if max_force is None else max_force
    with progress_bar(progress) as report:
        result = stage.run_sim2sim(settings, planning.library, plan_tree, planning.occupancy, loop_planner,
                                   pushes=pushes, seed=seed, max_force=force, progress=report)
    emit(result.summary(), as_json=json, text=_text(result))
    if not result.success:
        raise typer.Exit(EXIT_GOAL_NOT_REACHED)


def _opt(value: float | None, spec: str) -> str:
    if value is None or math.isnan(value):
        return "-"
    return format(value, spec)


def _text(result: Sim2SimReport) -> str:
    rows = []
    for experiment in result.experiments:
        sim, mj = experiment.runs["sim"], experiment.runs["mujoco"]
        rows.append([
            experiment.name,
            sim.outcome + (" FELL" if sim.fell else ""), mj.outcome + (" FELL" if mj.fell else ""),
            _opt(sim.arrival_s, ".2f"), _opt(mj.arrival_s, ".2f"),
            f"{sim.peak_lean_deg:.2f}", f"{mj.peak_lean_deg:.2f}",
            f"{1e3 * experiment.rms_deviation_m:.1f}", f"{1e3 * experiment.max_deviation_m:.1f}",
            _opt(None if mj.max_slip_m_s is None else 1e3 * mj.max_slip_m_s, ".1f"),
            _opt(None if mj.slip_distance_m is None else 1e3 * mj.slip_distance_m, ".1f"),
            _opt(mj.travel_m, ".2f"), _opt(mj.max_friction_use, ".3f"), _opt(mj.max_yaw_deg, ".3f"),
        ])
    headers = ["experiment", "sim", "mujoco", "arrival sim [s]", "arrival mujoco [s]", "peak lean sim [°]",
               "peak lean mujoco [°]", "dev RMS [mm]", "dev max [mm]", "slip max [mm/s]", "slip [mm]",
               "travel [m]", "mu used", "yaw max [°]"]
    cfg = result.mujoco
    text = (
        f"MuJoCo: mu {cfg['friction']:g}, condim {cfg['condim']}, time step {cfg['timestep_s']:g} s, "
        f"drive friction {cfg['drive_friction'] if cfg['drive_friction_on'] else 'off'}\n"
        + table(headers, rows)
    )
    if result.campaigns:
        campaign_rows = []
        for name, report in result.campaigns.items():
            overall = report.overall
            recovery = report.recovery_s
            campaign_rows.append([
                name, overall.runs, overall.successes, f"{overall.success_rate:.1%}", overall.falls,
                f"{max((r.peak_lean_deg for r in report.rows), default=0.0):.2f}",
                f"{float(recovery.max()):.2f}" if recovery.size else "-",
            ])
        first = next(iter(result.campaigns.values()))
        text += (
            f"\n\n{len(first.rows)} {'pushes' if first.kind == 'push' else 'drags'} up to {first.max_force_n:g} N (seed {first.seed}), "
            "the same on both drivers\n"
            + table(["driver", "runs", "reached goal", "success", "falls", "peak lean [°]", "recovery max [s]"],
                    campaign_rows)
        )
    return text + ("\nall experiments reached the goal on both drivers" if result.success
                   else "\nNOT every experiment reached the goal on both drivers")
