"""``ballbotnav plan``: the single-goal optimal tree over the graph (or one A* path)."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Annotated, Literal

import typer

from ballbotnav.cli.common import ConfigOption, JsonOption, check_artifact_output, emit, output_option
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
    import numpy as np

    from ballbotnav.artifacts import input_record
    from ballbotnav.artifacts.library_io import load_graph_and_library
    from ballbotnav.artifacts.tree_io import save_tree
    from ballbotnav.config import override
    from ballbotnav.stages import plan as plan_stage
    from ballbotnav.stages.sections import load_sections, sections_yaml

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
    planning = load_graph_and_library(graph_path, output=output, junction=True)
    graph, graph_artifact, library = planning.graph, planning.graph_artifact, planning.library
    planner = plan_stage.planner(settings, library, graph, planning.occupancy)
    started = time.perf_counter()
    if start_state is None:
        tree = plan_stage.run(planner, goal_state)
        path_nodes = None
    else:
        tree, path = plan_stage.run_path(planner, start_state, goal_state)
        path_nodes = path.nodes
    elapsed = time.perf_counter() - started
    estimate = plan_stage.reach(settings, planner, tree) if path_nodes is None and reach else None
    save_tree(
        output,
        tree,
        config_yaml=sections_yaml(settings, *plan_stage.SECTIONS),
        inputs=[input_record(graph_artifact, relative_to=output.parent)],
        path_nodes=path_nodes,
        seconds=elapsed,
        reach=None if estimate is None else estimate.as_dict(),
    )
    reachable = int(tree.reachable.sum())
    goal_policy = library.palette[library.policy[tree.goal_node]]
    unit = "s" if tree.criterion == "time" else "m"
    finite = tree.cost_to_go[np.isfinite(tree.cost_to_go)]
    summary = {
        "output": str(output),
        "goal_state": goal_state.tolist(),
        "goal_node": tree.goal_node,
        "goal_policy": goal_policy,
        "goal_nodes": [int(n) for n in tree.goal_nodes],
        "criterion": tree.criterion,
        "nodes": tree.nodes,
        "reachable": reachable,
        "max_cost_to_go": float(finite.max()) if finite.size else 0.0,
        "path": None if path_nodes is None else [int(n) for n in path_nodes],
        "reach": None if estimate is None else estimate.as_dict(),
        "seconds": elapsed,
    }
    text = (
        f"goal ({', '.join(f'{v:g}' for v in goal_state)}) -> node {tree.goal_node} ({goal_policy})"
        + (f" and {tree.goal_nodes.size - 1} more goal node(s)" if tree.goal_nodes.size > 1 else "")
        + "; "
        f"{reachable} of {tree.nodes} nodes reach it (worst cost-to-go {summary['max_cost_to_go']:.2f} {unit}); "
        f"planned in {elapsed * 1e3:.1f} ms -> {output}"
    )
    if estimate is not None:
        text += (
            f"\nreach ({estimate.samples} free rest states): {estimate.start_domain:.1%} in a start domain of a node "
            f"that reaches the goal (of {estimate.coverage:.1%} in any start domain; {estimate.moving:.1%} moving at "
            f"<= {settings.plan.reach.moving_speed_m_s:g} m/s), "
            f"{estimate.switch_region:.1%} enterable at once, {estimate.approach:.1%} with approach moves"
        )
    if path_nodes is not None:
        text += f"\nA* path of {len(path_nodes)} policies: " + " -> ".join(
            library.palette[library.policy[n]] for n in path_nodes
        )
    emit(summary, as_json=json, text=text)
