"""Stage ``plan``: the single-goal optimal tree (Dijkstra), or one path by A*."""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

import numpy as np

from ballbotnav.config import setting
from ballbotnav.errors import GoalError
from ballbotnav.model.params import BallbotParams
from ballbotnav.navigation.library import InstantiateConfig
from ballbotnav.navigation.planning import PlanConfig, Planner, PlanPath, PlanTree
from ballbotnav.navigation.supervisor_config import SupervisorConfig
from ballbotnav.types import FloatArray

if TYPE_CHECKING:
    from ballbotnav.navigation.library import Library
    from ballbotnav.navigation.occupancy import OccupancyMap
    from ballbotnav.navigation.policy_graph import PolicyGraph
    from ballbotnav.navigation.reach import ReachReport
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
    return Planner.from_config(library, graph, plan, occupancy)


def reach(config: Config | PlanSettings, planner_: Planner, tree: PlanTree) -> ReachReport | None:
    """The reach of ``tree`` on the planner's map (None without a map, an A* tree, or 0 samples)."""
    occupancy = planner_.occupancy
    if occupancy is None or config.plan.reach.samples == 0:
        return None
    # The supervisor's modules: only the estimate needs them.
    from ballbotnav.navigation.approach import Approach
    from ballbotnav.navigation.reach import estimate_reach
    from ballbotnav.stages.execute import approach_map

    inflated = approach_map(config, occupancy)  # the map the runs' approach moves use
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
