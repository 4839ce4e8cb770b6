"""``ballbotnav plan``: the single-goal optimal tree over the graph (or one A* path)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Literal

import typer

from ballbotnav.cli.common import (
    ConfigOption,
    JsonOption,
    check_artifact_output,
    emit,
    output_option,
)
from ballbotnav.errors import GoalError


def plan_command(
    graph_path: Annotated[Path, typer.Argument(metavar="GRAPH", help="graph.h5 from graph.")],
    goal: Annotated[str | None, typer.Option("--goal", "-g", help="Goal state X,Y (at rest) or X,Y,VX,VY.")] = None,
    start: Annotated[
        str | None, typer.Option("--start", help="Plan one path from X,Y[,VX,VY] by A* instead of the whole tree.")
    ] = None,
    criterion: Annotated[
        Literal["time", "distance"] | None, typer.Option("--criterion", help="Minimise time (default) or distance.")
    ] = None,
    config: ConfigOption = None,
    output: Annotated[Path, output_option("tree.h5")] = Path("tree.h5"),
    reach: Annotated[
        bool,
        typer.Option("--reach/--no-reach", help="Estimate and store the tree's reach (plan.reach.samples states)."),
    ] = True,
    json: JsonOption = False,
) -> None:
    """Plan the optimal tree towards a goal state: every node's next node and cost-to-go."""
    from ballbotnav.config import override
    from ballbotnav.stages import plan as plan_stage
    from ballbotnav.stages.sections import load_sections

    settings = load_sections(plan_stage.PlanSettings, config)  # its sections alone: not every stage's code
    if criterion is not None:
        settings = override(settings, "plan.criterion", criterion, source="--criterion")
    if goal is not None:
        goal_state = plan_stage.parse_state(goal, "--goal")
    elif settings.plan.goal is not None:
        goal_state = plan_stage.parse_state(",".join(map(str, settings.plan.goal)), "plan.goal")
    else:
        raise GoalError("no goal: give --goal X,Y[,VX,VY] or plan.goal in the config")
    start_state = None if start is None else plan_stage.parse_state(start, "--start")
    check_artifact_output(output, graph_path, config)
    outcome = plan_stage.write_tree(
        graph_path, settings, goal_state, output, start=start_state, estimate_reach=reach
    )
    emit(outcome.summary.fields, as_json=json, text=outcome.summary.text)
