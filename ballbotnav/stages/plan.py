"""Stage ``plan``: the single-goal optimal tree (Dijkstra), or one path by A*."""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ballbotnav.artifacts.library_io import PlanningInputs, load_graph_and_library
from ballbotnav.artifacts.tree_io import save_tree
from ballbotnav.config import setting
from ballbotnav.errors import GoalError
from ballbotnav.library.settings import InstantiateConfig
from ballbotnav.model.params import BallbotParams
from ballbotnav.planning.planner import Planner, PlanPath, PlanTree, final_approach_m
from ballbotnav.planning.settings import PlanConfig
from ballbotnav.runtime.settings import SupervisorConfig
from ballbotnav.stages.pipeline import StageOutcome, Summary, Upstream, run_stage
from ballbotnav.types import FloatArray

if TYPE_CHECKING:
    from ballbotnav.graph.policy_graph import PolicyGraph
    from ballbotnav.library.instances import Library
    from ballbotnav.maps.occupancy import OccupancyMap
    from ballbotnav.planning.reach import ReachReport
    from ballbotnav.stages.settings import Config

SECTIONS = ("plan", "supervisor")
"""Config sections recorded in a tree (the reach estimate also uses ``supervisor.approach``)."""


@dataclasses.dataclass(frozen=True)
class PlanSettings:
    """The sections of :class:`~ballbotnav.stages.settings.Config` that ``plan`` reads.

    Loaded by :func:`~ballbotnav.stages.sections.load_sections`, so that
    ``ballbotnav plan`` does not import the other stages to build their
    defaults. The fields are named, typed and defaulted as in ``Config``.
    """

    model: BallbotParams = setting(BallbotParams(), doc="physical parameters and limits of the robot")
    instantiate: InstantiateConfig = setting(InstantiateConfig(), doc="instantiate: the library over a map")
    plan: PlanConfig = setting(PlanConfig(), doc="plan: the criterion and the goal")
    supervisor: SupervisorConfig = setting(SupervisorConfig(), doc="the hybrid supervisor")


def parse_state(text: str, what: str) -> FloatArray:
    """``"X,Y"`` or ``"X,Y,VX,VY"`` from the command line as a (4,) position state (m, m/s).

    Raises
    ------
    GoalError
        If a field is not a number or the count is not 2 or 4.
    """
    fields = [field.strip() for field in text.split(",")]
    try:
        values = [float(field) for field in fields]
    except ValueError:
        bad = next(field for field in fields if not _is_number(field))
        raise GoalError(f"{what} '{text}': '{bad}' is not a number (expected X,Y or X,Y,VX,VY)") from None
    if len(values) not in (2, 4) or not all(np.isfinite(values)):
        raise GoalError(f"{what} '{text}': expected X,Y or X,Y,VX,VY with finite numbers")
    return np.array(values + [0.0] * (4 - len(values)))


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def planner(
    config: Config | PlanSettings, library: Library, graph: PolicyGraph, occupancy: OccupancyMap | None
) -> Planner:
    """A planner for the configured criterion on a library, its graph and its map."""
    plan = config.plan
    if plan.footprint_radius_m is None:
        plan = dataclasses.replace(plan, footprint_radius_m=config.model.footprint_radius_m)
    return Planner.from_config(library, graph, plan, occupancy, config.supervisor.approach)


def reach(config: Config | PlanSettings, planner_: Planner, tree: PlanTree) -> ReachReport | None:
    """The reach of ``tree`` on the planner's map (None without a map, an A* tree, or 0 samples)."""
    occupancy = planner_.occupancy
    if occupancy is None or config.plan.reach.samples == 0:
        return None
    # The supervisor's modules: only the estimate needs them.
    from ballbotnav.planning.approach import Approach
    from ballbotnav.planning.reach import estimate_reach
    from ballbotnav.stages.footprint_map import footprint_map

    inflated = footprint_map(config, occupancy, planner_.library)  # the map the runs' approach moves use
    approach = Approach(planner_.library, inflated, config.supervisor.approach)
    return estimate_reach(planner_.library, tree, inflated, config.plan.reach, approach=approach)


def run(planner_: Planner, goal: FloatArray) -> PlanTree:
    """The optimal tree towards ``goal``; raises GoalError for an unusable goal."""
    return planner_.tree(goal)


def run_path(planner_: Planner, start: FloatArray, goal: FloatArray) -> tuple[PlanTree, PlanPath]:
    """One optimal path by A*, and the tree that follows only that path (other nodes unreachable)."""
    path = planner_.path(start, goal)
    count = len(planner_.library)
    nxt = np.full(count, -1, dtype=np.int64)
    cost = np.full(count, np.inf)
    nodes = path.nodes
    node_cost = planner_.node_cost
    nxt[nodes[:-1]] = nodes[1:]
    cost[nodes[-1]] = 0.0
    for i in range(len(nodes) - 2, -1, -1):  # along one path only: at most a few dozen nodes
        cost[nodes[i]] = cost[nodes[i + 1]] + node_cost[nodes[i]]
    tree = PlanTree(
        goal_node=int(nodes[-1]),
        goal_state=np.asarray(goal, dtype=float),
        criterion=planner_.criterion,
        next=nxt,
        cost_to_go=cost,
        relation=planner_.graph.relation,
    )
    return tree, path


@dataclasses.dataclass(frozen=True)
class Planned:
    """What ``plan`` makes: the tree, the A* path when one was asked for, the reach estimate.

    ``seconds`` is the planning time alone (the tree or the path), without the reach estimate.
    """

    tree: PlanTree
    path: PlanPath | None
    reach: ReachReport | None
    seconds: float


def write_tree(
    graph: Path,
    config: Config | PlanSettings,
    goal: FloatArray,
    output: Path,
    *,
    start: FloatArray | None = None,
    estimate_reach: bool = True,
) -> StageOutcome[Planned]:
    """Plan towards ``goal`` on a ``graph`` artifact (and its library) and save the tree to ``output``.

    With ``start``, one A* path instead of the whole tree (no reach estimate).

    Raises
    ------
    ArtifactError
        If the graph or its library cannot be read, or ``output`` is one of them.
    GoalError
        If the goal (or start) is unusable: off the map, in an obstacle, in no goal domain.
    """
    inputs = load_graph_and_library(graph, output=output, junction=True)
    source = Upstream(path=Path(graph), value=inputs, artifact=inputs.graph_artifact)

    def plan() -> Planned:
        planner_ = planner(config, inputs.library, inputs.graph, inputs.occupancy)
        started = time.perf_counter()
        if start is None:
            tree, path = run(planner_, goal), None
        else:
            tree, path = run_path(planner_, start, goal)
        seconds = time.perf_counter() - started
        estimate = reach(config, planner_, tree) if path is None and estimate_reach else None
        return Planned(tree=tree, path=path, reach=estimate, seconds=seconds)

    def save(path: Path, planned: Planned, **provenance: object) -> None:
        save_tree(
            path,
            planned.tree,
            path_nodes=None if planned.path is None else planned.path.nodes,
            seconds=planned.seconds,
            reach=None if planned.reach is None else planned.reach.as_dict(),
            **provenance,
        )

    return run_stage(
        config=config,
        sections=SECTIONS,
        output=output,
        inputs=(source,),
        make=plan,
        save=save,
        describe=lambda planned, _: summarise(config, planned, inputs, output),
    )


def summarise(config: Config | PlanSettings, planned: Planned, inputs: PlanningInputs, output: Path) -> Summary:
    """The stage summary: the goal node(s), how many nodes reach them, the planning time, the reach estimate."""
    tree, estimate, library = planned.tree, planned.reach, inputs.library
    path_nodes = None if planned.path is None else planned.path.nodes
    reachable = int(tree.reachable.sum())
    goal_policy = library.palette[library.policy[tree.goal_node]]
    unit = "s" if tree.criterion == "time" else "m"
    finite = tree.cost_to_go[np.isfinite(tree.cost_to_go)]
    worst = float(finite.max()) if finite.size else 0.0
    offset = float(np.hypot(*(library.goal_center[tree.goal_node, :2] - tree.goal_state[:2])))
    final_m = final_approach_m(library, tree.goal_node, tree.goal_state)
    approach_m = None if planned.path is None else planned.path.approach_m
    fields = {
        "output": str(output),
        "goal_state": tree.goal_state.tolist(),
        "goal_node": tree.goal_node,
        "goal_policy": goal_policy,
        "goal_nodes": [int(n) for n in tree.goal_nodes],
        "criterion": tree.criterion,
        "nodes": tree.nodes,
        "reachable": reachable,
        "max_cost_to_go": worst,
        "goal_offset_m": offset,
        "goal_in_domain": final_m == 0.0,
        "final_approach_m": final_m,
        "approach_m": approach_m,
        "path": None if path_nodes is None else [int(n) for n in path_nodes],
        "reach": None if estimate is None else estimate.as_dict(),
        "seconds": planned.seconds,
    }
    headline = f"{reachable} of {tree.nodes} nodes reach the goal ({planned.seconds * 1e3:.1f} ms)"
    text = (
        f"goal ({', '.join(f'{v:g}' for v in tree.goal_state)}) -> node {tree.goal_node} ({goal_policy})"
        + (f" and {tree.goal_nodes.size - 1} more goal node(s)" if tree.goal_nodes.size > 1 else "")
        + "; "
        f"{reachable} of {tree.nodes} nodes reach it (worst cost-to-go {worst:.2f} {unit}); "
        f"planned in {planned.seconds * 1e3:.1f} ms -> {output}"
    )
    if final_m > 0.0:
        text += (
            f"\nno verified goal domain holds the goal (too near an obstacle, or off the lattice): a run ends with a "
            f"final approach move of {final_m:.3f} m from the goal node (at most {config.plan.approach_leg_m:g} m from "
            f"any of the {tree.goal_nodes.size})"
        )
    if estimate is not None:
        text += (
            f"\nreach ({estimate.samples} free rest states): {estimate.start_domain:.1%} in a start domain of a node "
            f"that reaches the goal (of {estimate.coverage:.1%} in any start domain; {estimate.moving:.1%} moving at "
            f"<= {config.plan.reach.moving_speed_m_s:g} m/s), "
            f"{estimate.switch_region:.1%} enterable at once, {estimate.approach:.1%} with approach moves"
        )
    if path_nodes is not None:
        text += f"\nA* path of {len(path_nodes)} policies: " + (
            f"approach move of {approach_m:.3f} m -> " if approach_m else ""
        ) + " -> ".join(library.palette[library.policy[n]] for n in path_nodes) + (
            f" -> final approach move of {final_m:.3f} m" if final_m else ""
        )
    return Summary(fields=fields, text=text, headline=headline)
