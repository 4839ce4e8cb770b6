"""``ballbotnav campaign``: seeded random pushes during point-point runs on a simulated robot (sim or mujoco)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Literal

import typer

from ballbotnav.cli.common import (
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
    from ballbotnav.experiments.campaign import CampaignReport


def campaign(
    tree: Annotated[Path, typer.Argument(metavar="TREE", help="tree.h5 from plan.")],
    runs: Annotated[int, typer.Option("--runs", "-n", help="Number of pushed runs.")] = 20,
    seed: Annotated[int, typer.Option("--seed", help="Seed of the random pushes.")] = 0,
    start: Annotated[
        list[str] | None,
        typer.Option("--start", help="A start position X,Y (at rest); repeatable. Default: the demo's lab starts."),
    ] = None,
    max_force: Annotated[
        float | None,
        typer.Option(
            "--max-force",
            help="Largest push magnitude (N); magnitudes are uniform below it.",
            show_default="40 N (ballbotnav.experiments.campaign.DEFAULT_MAX_FORCE_N)",
        ),
    ] = None,
    drag: Annotated[
        bool, typer.Option("--drag", help="Drags (ramped pulls of 0.5-1 s) instead of pushes (steps of 0.1-0.3 s).")
    ] = False,
    driver: Annotated[
        Literal["sim", "mujoco"],
        typer.Option("--driver", help="The simulated robot: sim (the project's Lagrangian model) or mujoco."),
    ] = "sim",
    config: ConfigOption = None,
    progress: ProgressOption = True,
    json: JsonOption = False,
) -> None:
    """Push the simulated robot at random during point-point runs and report how often it recovers."""
    import numpy as np

    from ballbotnav.artifacts.tree_io import load_tree_with_graph
    from ballbotnav.experiments import campaign as campaign_stage
    from ballbotnav.stages import plan as plan_stage

    if max_force is None:
        max_force = campaign_stage.DEFAULT_MAX_FORCE_N
    if runs < 1:
        raise ConfigError(f"--runs {runs}: need at least one run")
    starts = None if not start else np.array([plan_stage.parse_state(text, "--start")[:2] for text in start])
    settings = config_from(config)
    plan_tree, _, planning = load_tree_with_graph(tree)
    library, occupancy = planning.library, planning.occupancy
    with progress_bar(progress) as report:
        result = campaign_stage.run_campaign(settings, library, plan_tree, occupancy, runs, seed, starts, max_force,
                                             report, kind="drag" if drag else "push", driver=driver)
    summary = result.summary()
    emit(summary, as_json=json, text=_text(result))


def _rate(value: float) -> str:
    return "-" if math.isnan(value) else f"{value:.1%}"


def _text(result: CampaignReport) -> str:
    import numpy as np

    rows = []
    for name, part in (("all", result.overall), ("within reach", result.within_reach),
                       ("beyond reach", result.beyond_reach)):
        rows.append([name, part.runs, part.successes, _rate(part.success_rate), part.falls])
    recovery = result.recovery_s
    impulse, force = result.largest_recovered()
    recovery_text = (f"recovery {float(np.median(recovery)):.2f} s median, {float(recovery.max()):.2f} s max"
                     if recovery.size else "no run recovered")
    return (
        f"{len(result.rows)} {result.kind}s up to {result.max_force_n:g} N (seed {result.seed}, driver "
        f"{result.driver}) from "
        f"{len(result.starts)} start(s); fall = lean beyond {result.lean_limit_deg:g}°\n"
        + table(["runs", "n", "reached goal", "success", "falls"], rows)
        + f"\n{recovery_text}; largest push recovered {impulse:.2f} N·s, {force:.1f} N peak"
    )
