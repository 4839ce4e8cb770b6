"""Benchmark of dynamic obstacles: tree repair against a full Dijkstra, and seeded obstacle scenarios.

On the bundled lab map (goal (2, 2) m), with the default palette at the
verified scale 0.15 m and the default verification's switch region on one
grid of d = 0.5 m (as :mod:`ballbotnav.bench.reach`'s ``single_scale``):

* **Repair.** :data:`REPAIR_OBSTACLES` seeded discs (radius 0.15–0.4 m) at
  free positions: the blocked nodes
  (:class:`~ballbotnav.planning.blocking.BlockingIndex`), the repair
  (:class:`~ballbotnav.planning.repair.TreeRepairer`) and, for comparison,
  a full Dijkstra on the graph without the blocked nodes. Median and p99 in
  ms; targets: repair median <= 1 ms, p99 <= 5 ms.
* **Scenarios** (``runs`` in all, shared evenly by the bundled maps and their
  goals (:data:`~ballbotnav.bench.reach.GOALS`), half of each kind, seeded):
  from a random free start, the robot's undisturbed route is simulated; then
  either a static disc (radius 0.15–0.3 m) is dropped on the route ahead of
  the robot at a random time, its edge at least the robot's stopping
  distance beyond its footprint along the route (:func:`stopping_distance`),
  or a person (disc of 0.25 m) crosses the route at 1 m/s, square to it,
  from 2 m to its side to 2 m beyond, so as to meet the robot where it would
  be; a person walks only where the map is free (a path through a wall is
  drawn again). A scenario is *solvable* when the goal stays connected to the
  robot's position around the obstacle on the map inflated by the footprint
  (a grid flood fill: a dropped disc that closes the only corridor, or covers
  the goal, leaves nothing to find; a person is gone after 4 s, so every
  person scenario is solvable). Reported per map and in all: reached the
  goal (of all, and of the solvable), *contacts* (the footprint ever
  overlapping an obstacle — must be 0), falls, the other outcomes, and the
  peak lean.

Run::

    ballbotnav bench --suite obstacles [--json]
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np
from scipy.sparse.csgraph import dijkstra

from ballbotnav.bench.palettes import single_scale, synthesized_palette
from ballbotnav.bench.reach import GOALS, START_MARGIN_M
from ballbotnav.drivers.sim import SimDriver
from ballbotnav.model.params import BallbotParams
from ballbotnav.planning.approach import Approach
from ballbotnav.planning.blocking import BlockingIndex
from ballbotnav.library.coverage import sample_region
from ballbotnav.runtime.execution import RunResult, execute
from ballbotnav.graph.build import build_graph
from ballbotnav.library.instantiation import instantiate
from ballbotnav.library.settings import InstantiateConfig
from ballbotnav.maps.ros_map import load_map
from ballbotnav.maps.obstacles import Obstacle, clearance
from ballbotnav.runtime.obstacle_watch import ObstacleWatch
from ballbotnav.planning.planner import Planner, PlanTree
from ballbotnav.planning.repair import TreeRepairer
from ballbotnav.runtime.supervisor import Supervisor
from ballbotnav.resources import bundled_path

GOAL = (2.0, 2.0)
REPAIR_OBSTACLES = 200
RUNS = 100
PERSON_RADIUS_M = 0.25
PERSON_SPEED_M_S = 1.0
SEED = 0
REPAIR_MEDIAN_TARGET_MS = 1.0
REPAIR_P99_TARGET_MS = 5.0
SUCCESS_TARGET = 0.95
FOOTPRINT_MARGIN_M = BallbotParams().footprint_radius_m
STOPPING_DISTANCE_M = 0.5
"""Least distance (m) between a dropped obstacle's edge and the robot's footprint along the route."""
STOPPING_TIME_S = 1.4
"""The balancing robot stops from speed v within about v times this (m): it must lean back before it brakes."""
PERSON_WALK_M = 4.0
"""A crossing person walks this far, square to the route, centred on the crossing point (m)."""
PATH_STEP_M = 0.05
"""Spacing of the points at which a person's walk is checked against the map (m)."""


def run(repeat: int = 1, runs: int = RUNS, maps: tuple[str, ...] = tuple(GOALS)) -> dict[str, Any]:
    """Repair timings (on the lab) and scenario outcomes on ``maps`` (``repeat`` is accepted for the bench interface)."""
    del repeat  # every figure is already a distribution
    params = BallbotParams()
    policies = single_scale(synthesized_palette(params))
    rng = np.random.default_rng(SEED)
    figures: dict[str, Any] = {"goal": list(GOALS["lab"]), "maps": {}}
    per_map = [runs // len(maps) + (index < runs % len(maps)) for index in range(len(maps))]
    for name, count in zip(maps, per_map, strict=True):
        occupancy = load_map(bundled_path("maps", f"{name}.yaml"))
        library = instantiate(policies, occupancy, InstantiateConfig(max_iterations=1))
        planner = Planner(library, build_graph(library), occupancy=occupancy)
        tree = planner.tree(GOALS[name])
        inflated = occupancy.inflated(params.footprint_radius_m)
        if name == "lab":
            figures["instances"] = len(library)
            figures["repair"] = _repair_figures(planner, tree, inflated, params.footprint_radius_m, rng)
        figures["maps"][name] = _scenarios(planner, tree, occupancy, inflated, params, count, rng, GOALS[name])
    figures["scenarios"] = _totals(list(figures["maps"].values()))
    return figures


def stopping_distance(speed_m_s: float) -> float:
    """Distance (m) the balancing robot needs to stop from ``speed_m_s``, with margin: the bench's bound."""
    return max(STOPPING_DISTANCE_M, STOPPING_TIME_S * abs(float(speed_m_s)))


def _percentiles(values: list[float]) -> dict[str, float]:
    array = np.asarray(values, dtype=float)
    return {"median": float(np.median(array)), "p99": float(np.percentile(array, 99)), "max": float(array.max())}


def _repair_figures(
    planner: Planner, tree: PlanTree, inflated: Any, radius: float, rng: np.random.Generator
) -> dict[str, Any]:
    started = time.perf_counter()
    repairer = TreeRepairer.build(planner, tree)
    build_s = time.perf_counter() - started
    index = BlockingIndex.build(planner.library, radius)
    block_ms, repair_ms, full_ms, blocked_counts = [], [], [], []
    reversed_graph = planner.reversed_graph
    for center in sample_region(inflated, (0.0, 0.0), REPAIR_OBSTACLES, rng)[:, :2]:
        obstacle = Obstacle.disc((float(center[0]), float(center[1])), float(rng.uniform(0.15, 0.4)))
        started = time.perf_counter()
        blocked = index.blocked([obstacle], 0.0)
        block_ms.append(1e3 * (time.perf_counter() - started))
        repair = repairer.repair(blocked)
        repair_ms.append(1e3 * repair.seconds)
        started = time.perf_counter()
        keep = np.flatnonzero(~blocked)
        local = np.full(tree.nodes, -1)
        local[keep] = np.arange(keep.size)
        goals = tree.goal_nodes[~blocked[tree.goal_nodes]]
        if goals.size:
            dijkstra(reversed_graph[keep][:, keep], directed=True, indices=local[goals], min_only=True)
        full_ms.append(1e3 * (time.perf_counter() - started))
        blocked_counts.append(int(blocked.sum()))
    return {
        "obstacles": REPAIR_OBSTACLES,
        "build_s": build_s,
        "blocked_nodes_median": float(np.median(blocked_counts)),
        "blocking_ms": _percentiles(block_ms),
        "repair_ms": _percentiles(repair_ms),
        "full_dijkstra_ms": _percentiles(full_ms),
        "repair_median_target_ms": REPAIR_MEDIAN_TARGET_MS,
        "repair_p99_target_ms": REPAIR_P99_TARGET_MS,
    }


def _drive(planner: Planner, tree: PlanTree, approach: Approach, start: np.ndarray,
           obstacles: list[Obstacle]) -> RunResult:
    supervisor = Supervisor(planner.library, tree, lookup=planner.lookup, approach=approach)
    watch = ObstacleWatch(planner, planner.footprint_radius_m)
    state = np.array([*start[:2], 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    with SimDriver(initial_state=state, obstacles=obstacles) as driver:
        return execute(driver, supervisor, obstacles=watch, fall_lean_rad=BallbotParams().balancing_lean_limit_rad)


def _scenario_obstacle(kind: str, route: RunResult, rng: np.random.Generator, walkable: Any) -> Obstacle | None:
    """A static drop ahead of the robot, or a person crossing its route where it will be (None: none fits).

    ``walkable`` is the map inflated by the person's radius: a person walks only where it is free.
    """
    moving = np.flatnonzero(np.hypot(route.state[:, 2], route.state[:, 3]) > 0.05)
    if moving.size < 10:
        return None
    when = int(rng.integers(moving[0], moving[moving.size // 2]))
    radius = float(rng.uniform(0.15, 0.3)) if kind == "drop" else PERSON_RADIUS_M
    travelled = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(route.state[:, :2], axis=0).T))])
    # far enough ahead along the route that the robot can stop short of it
    speed = float(np.hypot(*route.state[when, 2:4]))
    reach = travelled[when] + radius + FOOTPRINT_MARGIN_M + stopping_distance(speed)
    ahead = int(np.searchsorted(travelled, reach))
    if ahead >= moving[-1]:
        return None
    x, y = route.state[ahead, :2]
    if kind == "drop" and float(np.hypot(*(route.state[when, :2] - (x, y)))) < reach - travelled[when]:
        return None  # the route bends back towards the robot: too close in a straight line
    if kind == "drop":
        return Obstacle.disc((float(x), float(y)), radius, appear_s=float(route.t[when]))
    heading = route.state[ahead, 2:4] / max(float(np.hypot(*route.state[ahead, 2:4])), 1e-9)
    across = np.array([-heading[1], heading[0]]) * (1.0 if rng.random() < 0.5 else -1.0)
    lead = PERSON_WALK_M / 2.0  # the person starts 2 m to the side, arriving when the robot would be there
    start_s = max(float(route.t[ahead]) - lead / PERSON_SPEED_M_S, 0.0)
    origin = np.array([x, y]) - across * PERSON_SPEED_M_S * (float(route.t[ahead]) - start_s)
    walk = origin + np.linspace(0.0, PERSON_WALK_M, round(PERSON_WALK_M / PATH_STEP_M) + 1)[:, None] * across
    if not np.all(walkable.is_free(walk)):
        return None  # people do not walk through walls
    return Obstacle.disc(
        (float(origin[0]), float(origin[1])), PERSON_RADIUS_M, appear_s=start_s,
        velocity=(float(across[0] * PERSON_SPEED_M_S), float(across[1] * PERSON_SPEED_M_S)),
        disappear_s=start_s + PERSON_WALK_M / PERSON_SPEED_M_S,
    )


def solvable(inflated: Any, obstacle: Obstacle, robot_xy: np.ndarray, goal_xy: tuple[float, float],
             footprint_radius_m: float) -> bool:
    """Whether the goal stays connected to the robot around a standing ``obstacle`` (grid flood fill).

    ``inflated`` is the map grown by the footprint; the obstacle is grown by
    it too. A moving obstacle that disappears leaves the map as it was.
    """
    if math.isfinite(obstacle.disappear_s):
        return True
    from scipy import ndimage

    centres = inflated.cell_centres()
    lo = np.asarray(obstacle.center) - np.asarray(obstacle.half_size) - footprint_radius_m
    hi = np.asarray(obstacle.center) + np.asarray(obstacle.half_size) + footprint_radius_m
    if obstacle.box:
        covered = np.all((centres >= lo) & (centres <= hi), axis=-1)
    else:
        covered = np.hypot(*np.moveaxis(centres - np.asarray(obstacle.center), -1, 0)) <= (
            obstacle.half_size[0] + footprint_radius_m)
    free = ~inflated.occupied & ~covered
    labels, _ = ndimage.label(free)
    (ri, rj), (gi, gj) = inflated.world_to_cell(np.stack([robot_xy, np.asarray(goal_xy, dtype=float)]))
    return bool(free[ri, rj] and free[gi, gj] and labels[ri, rj] == labels[gi, gj])


def _scenarios(
    planner: Planner, tree: PlanTree, occupancy: Any, inflated: Any, params: BallbotParams, runs: int,
    rng: np.random.Generator, goal: tuple[float, float],
) -> dict[str, Any]:
    approach = Approach(planner.library, inflated)
    clear = inflated.inflated(START_MARGIN_M)
    walkable = occupancy.inflated(PERSON_RADIUS_M)
    rows = []
    while len(rows) < runs:
        start = sample_region(clear, (0.0, 0.0), 1, rng)[0]
        route = _drive(planner, tree, approach, start, [])
        if route.outcome != "reached_goal":
            continue  # only starts the tree serves undisturbed
        kind = "drop" if len(rows) % 2 == 0 else "person"
        obstacle = _scenario_obstacle(kind, route, rng, walkable)
        if obstacle is None:
            continue
        result = _drive(planner, tree, approach, start, [obstacle])
        gap = clearance([obstacle], result.t, result.state[:, :2]) - params.footprint_radius_m
        at_drop = route.state[int(np.searchsorted(route.t, obstacle.appear_s)), :2]
        rows.append({
            "kind": kind, "start": start[:2].tolist(), "outcome": result.outcome,
            "solvable": solvable(inflated, obstacle, at_drop, goal, params.footprint_radius_m),
            "contact": bool(np.any(gap < 0.0)), "min_clearance_m": float(gap.min()),
            "peak_lean_deg": math.degrees(float(np.max(np.hypot(result.state[:, 4], result.state[:, 5])))),
            "blocked_events": int(result.events.count("blocked")),
            "obstacle": {"center": list(obstacle.center), "radius_m": obstacle.half_size[0],
                         "appear_s": obstacle.appear_s, "velocity": list(obstacle.velocity)},
        })
    return _totals([{"rows": rows}])


def _totals(parts: list[dict[str, Any]]) -> dict[str, Any]:
    """Outcome counts of scenario rows (of one map, or of every map's rows together)."""
    rows = [row for part in parts for row in part["rows"]]
    reached = sum(r["outcome"] == "reached_goal" for r in rows)
    solvable_rows = [r for r in rows if r["solvable"]]
    reached_solvable = sum(r["outcome"] == "reached_goal" for r in solvable_rows)
    outcomes: dict[str, int] = {}
    for r in rows:
        outcomes[r["outcome"]] = outcomes.get(r["outcome"], 0) + 1
    return {
        "runs": len(rows),
        "reached": reached,
        "success_rate": reached / max(len(rows), 1),
        "solvable": len(solvable_rows),
        "reached_solvable": reached_solvable,
        "success_rate_solvable": reached_solvable / max(len(solvable_rows), 1),
        "success_target": SUCCESS_TARGET,
        "contacts": sum(r["contact"] for r in rows),
        "contacts_by_kind": {kind: sum(r["contact"] for r in rows if r["kind"] == kind) for kind in ("drop", "person")},
        "falls": outcomes.get("fell", 0),
        "outcomes": outcomes,
        "peak_lean_deg": max((r["peak_lean_deg"] for r in rows), default=0.0),
        "rows": rows,
    }
