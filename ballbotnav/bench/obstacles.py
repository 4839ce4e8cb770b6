"""Benchmark of dynamic obstacles: tree repair against a full Dijkstra, and seeded obstacle scenarios.

On the bundled lab map (goal (2, 2) m), with the default palette at the
verified scale 0.15 m and the default verification's switch region on one
grid of d = 0.5 m (as :mod:`ballbotnav.bench.reach`'s ``single_scale``):

* **Repair.** :data:`REPAIR_OBSTACLES` seeded discs (radius 0.15–0.4 m) at
  free positions, one at a time: the blocked nodes
  (:class:`~ballbotnav.planning.blocking.BlockingIndex`), the repair
  (:class:`~ballbotnav.planning.repair.TreeRepairer`) and, for comparison,
  a full Dijkstra on the graph without the blocked nodes. Median and p99 in
  ms; targets: repair median <= 1 ms, p99 <= 5 ms. The same on the 30 m x
  30 m warehouse library (:func:`~ballbotnav.bench.warehouse.warehouse_map`,
  one grid, goal in the far corner; target p99 <= 50 ms), on its graph
  factored through junction states (``graph.form: junction``, what a large
  map is planned on; ``repair_warehouse``) and on the explicit graph
  (``repair_warehouse_explicit``), the same discs on both.
* **Scenarios** (``runs`` in all, shared evenly by the bundled maps and their
  goals (:data:`~ballbotnav.bench.reach.GOALS`), half of each kind, seeded):
  from a random free start, the robot's undisturbed route is simulated; then
  every fair placement of an obstacle on it is found at once and one is drawn:
  either a static disc (radius 0.15–0.3 m) dropped on the route ahead of the
  robot, at a random time in the first half of its motion, its edge at least
  the robot's stopping distance beyond its footprint along the route and in
  a straight line (:func:`stopping_distance`); or a person (disc of 0.25 m)
  crossing the route at 1 m/s, square to it, from up to 2 m to its side (from
  where a wall or an obstacle is nearer: stepping out from behind it) to up
  to 2 m beyond, in free space only, passing the crossing point up to 1.5 s
  before or after the robot would, such that the robot driving on would touch
  them and the robot braking would not (:func:`_person_candidates`). A route
  on which nothing fits is drawn again (counted in ``drawn``). So is a drop
  that *closes the map*: one after which the goal is no longer connected to
  the robot's position on the map inflated by the footprint (a grid flood
  fill, :func:`solvable`: the disc closes the only corridor or covers the
  goal). No robot could reach the goal then, so such a drop measures nothing
  of this one; the bundled maps are small and walled, and about one drop in
  ten closed them (``drawn["map_closed"]`` counts them). A person goes, so
  every crossing leaves the map open. A scenario is *solvable* when, besides,
  some goal node of the tree stays unblocked (:func:`goal_nodes_free`: a disc
  a few centimetres beyond the goal's footprint still meets the goal's rest
  funnels, and nothing verified ends at the goal then); such drops stay in
  the count, as failures of the library. Open on the map is not solvable for
  the library in another way too: where the library has one corridor (the
  lab's left column reaches the goal only along the bottom row), a drop
  there leaves no route however free the map is. Reported per map and in
  all: reached the goal (of all, and of the solvable), *contacts* (the
  footprint ever overlapping an obstacle — must be 0), falls, the other
  outcomes, the peak lean, and one row per scenario.

Run::

    ballbotnav bench --suite obstacles [--json] [--no-progress]
    python -m ballbotnav.bench.obstacles --figure BENCH.json MAP ROW OUT.png   # draw one measured scenario
"""

from __future__ import annotations

import math
import os
import time
from typing import Any

import numpy as np
from scipy.sparse.csgraph import dijkstra

from ballbotnav.bench.palettes import single_scale, synthesized_palette
from ballbotnav.bench.reach import GOALS, START_MARGIN_M
from ballbotnav.bench.warehouse import warehouse_map
from ballbotnav.drivers.sim import SimDriver
from ballbotnav.graph.build import build_graph
from ballbotnav.graph.junction import build_junction_graph
from ballbotnav.graph.policy_graph import JunctionGraph
from ballbotnav.library.coverage import sample_region
from ballbotnav.library.instantiation import instantiate
from ballbotnav.library.settings import InstantiateConfig
from ballbotnav.library.templates import IntArray
from ballbotnav.maps.obstacles import Obstacle, clearance
from ballbotnav.maps.ros_map import load_map
from ballbotnav.model.params import BallbotParams
from ballbotnav.planning.approach import Approach
from ballbotnav.planning.blocking import BlockingIndex
from ballbotnav.planning.planner import Planner, PlanTree
from ballbotnav.planning.repair import TreeRepairer
from ballbotnav.resources import bundled_path
from ballbotnav.runtime.execution import RunResult, execute
from ballbotnav.runtime.obstacle_watch import ObstacleWatch
from ballbotnav.runtime.supervisor import Supervisor
from ballbotnav.types import FloatArray, ProgressCallback, no_progress

GOAL = (2.0, 2.0)
REPAIR_OBSTACLES = 200
RUNS = 100
PERSON_RADIUS_M = 0.25
PERSON_SPEED_M_S = 1.0
SEED = 0
REPAIR_MEDIAN_TARGET_MS = 1.0
REPAIR_P99_TARGET_MS = 5.0
WAREHOUSE_M = 30.0
"""Side of the warehouse hall of the repair figures (m): :func:`~ballbotnav.bench.warehouse.warehouse_map`."""
WAREHOUSE_RESOLUTION_M = 0.05
WAREHOUSE_GOAL = (WAREHOUSE_M - 1.5, WAREHOUSE_M - 1.5)
"""The warehouse tree's goal (m): the far corner of the perimeter aisle, as in the planning bench."""
WAREHOUSE_REPAIR_MEDIAN_TARGET_MS = 10.0
"""No median target is set for the warehouse; this one is ours (ms)."""
WAREHOUSE_REPAIR_P99_TARGET_MS = 50.0
SUCCESS_TARGET = 0.95
FOOTPRINT_MARGIN_M = BallbotParams().footprint_radius_m
STOPPING_DISTANCE_M = 0.5
"""Least distance (m) between a dropped obstacle's edge and the robot's footprint along the route."""
STOPPING_TIME_S = 1.4
"""The balancing robot stops from speed v within about v times this (m): it must lean back before it brakes."""
FAIR_MARGIN_M = 0.1
"""A braking robot must miss a crossing person by this much for the crossing to be fair (m): the braking model
follows the route, the robot leaves it by centimetres, so a crossing the model only just avoids cannot be
(without it, three bench crossings the model missed by less than this touched by 5-29 mm)."""
REACTION_S = 0.5
"""A crossing is fair if the robot could avoid it driving on as before for this long, then braking (s): a
robot accelerating when it is blocked speeds up for a few tenths of a second more (seen in the bench: 0.32 to
0.64 m/s in 0.1 s after a block)."""
PERSON_WALK_M = 4.0
"""A crossing person walks this far, square to the route, centred on the crossing point (m)."""
PATH_STEP_M = 0.05
"""Spacing of the points at which a person's walk is checked against the map (m)."""
MOVING_SPEED_M_S = 0.05
"""The robot moves, for placing an obstacle, while faster than this (m/s)."""
MAX_DRAWS_PER_RUN = 20
"""Starts drawn per scenario at most, before a map's scenarios are given up (counted in ``drawn``)."""
CROSSING_STRIDE = 5
"""Every this many ticks of a route is a candidate point for a person to cross."""
CROSSING_OFFSETS_S = tuple(np.round(np.arange(-1.5, 1.51, 0.25), 2))
"""How long before the robot would (after, if negative) a person may pass the crossing point (s)."""
PERSON_CHECK_S = 0.05
"""Time step at which a crossing person is checked against the robot's route (s)."""


def run(
    repeat: int = 1, runs: int = RUNS, maps: tuple[str, ...] = tuple(GOALS), progress: ProgressCallback = no_progress,
    warehouse: bool = True,
) -> dict[str, Any]:
    """Repair timings (on the lab) and scenario outcomes on ``maps``.

    Parameters
    ----------
    repeat
        Accepted for the bench interface; every figure is already a distribution.
    runs
        Scenarios in all, shared evenly by ``maps``.
    maps
        Bundled map names (keys of :data:`~ballbotnav.bench.reach.GOALS`).
    progress
        Told ``(task, done, total)`` as each map's scenarios are run.
    warehouse
        Also time the repair on the 30 m x 30 m warehouse library (against its full Dijkstra).

    Returns
    -------
    dict
        ``repair`` (lab), ``repair_warehouse``, ``maps`` (per map: counts and
        one row per scenario), ``scenarios`` (all maps) and ``seconds`` (wall
        time per part).
    """
    del repeat  # every figure is already a distribution
    started = time.perf_counter()
    params = BallbotParams()
    policies = single_scale(synthesized_palette(params))
    rng = np.random.default_rng(SEED)
    figures: dict[str, Any] = {"goal": list(GOALS["lab"]), "maps": {}, "seconds": {}}
    figures["seconds"]["palette"] = time.perf_counter() - started
    per_map = [runs // len(maps) + (index < runs % len(maps)) for index in range(len(maps))]
    for name, count in zip(maps, per_map, strict=True):
        started = time.perf_counter()
        occupancy = load_map(bundled_path("maps", f"{name}.yaml"))
        library = instantiate(policies, occupancy, InstantiateConfig(max_iterations=1))
        planner = Planner(library, build_graph(library), occupancy=occupancy)
        tree = planner.tree(GOALS[name])
        inflated = occupancy.inflated(params.footprint_radius_m)
        if name == "lab":
            figures["instances"] = len(library)
            figures["repair"] = _repair_figures(planner, tree, inflated, params.footprint_radius_m, rng)
        figures["maps"][name] = _scenarios(
            planner, tree, occupancy, inflated, params, count, rng, GOALS[name], progress, f"obstacles {name}"
        )
        figures["seconds"][name] = time.perf_counter() - started
    figures["scenarios"] = _totals(list(figures["maps"].values()))
    figures["scenarios"]["drawn"] = {
        key: sum(part["drawn"][key] for part in figures["maps"].values()) for key in next(iter(figures["maps"].values()))["drawn"]
    }
    if warehouse:
        started = time.perf_counter()
        hall = warehouse_map(WAREHOUSE_M, WAREHOUSE_M, WAREHOUSE_RESOLUTION_M, seed=0)
        library = instantiate(policies, hall, InstantiateConfig(max_iterations=1))
        figures["warehouse_instances"] = len(library)
        for key, graph in (("repair_warehouse", build_junction_graph(library)),
                           ("repair_warehouse_explicit", build_graph(library))):
            planner = Planner(library, graph, occupancy=hall)
            figures[key] = _repair_figures(
                planner, planner.tree(WAREHOUSE_GOAL), hall.inflated(params.footprint_radius_m),
                params.footprint_radius_m, np.random.default_rng(SEED), WAREHOUSE_REPAIR_MEDIAN_TARGET_MS,
                WAREHOUSE_REPAIR_P99_TARGET_MS,
            )
            figures[key]["graph_form"] = "junction" if isinstance(graph, JunctionGraph) else "explicit"
            figures[key]["search_edges"] = int(planner.search_graph.edges)
        figures["seconds"]["warehouse"] = time.perf_counter() - started
    figures["seconds"]["total"] = sum(figures["seconds"].values())
    return figures


def stopping_distance(speed_m_s: float) -> float:
    """Distance (m) the balancing robot needs to stop from ``speed_m_s``, with margin: the bench's bound."""
    return max(STOPPING_DISTANCE_M, STOPPING_TIME_S * abs(float(speed_m_s)))


def braking_distance(speed_m_s: FloatArray, within_s: FloatArray) -> FloatArray:
    """Least distance (m) the robot covers within ``within_s`` when it brakes from ``speed_m_s``: the bench's model.

    It comes to rest after :func:`stopping_distance`, decelerating evenly
    over twice :data:`STOPPING_TIME_S` (the distance at half the speed);
    before then it has covered the part of that distance a uniform
    deceleration covers.
    """
    total = np.maximum(STOPPING_DISTANCE_M, STOPPING_TIME_S * np.abs(np.asarray(speed_m_s, dtype=float)))
    fraction = np.clip(np.asarray(within_s, dtype=float) / (2.0 * STOPPING_TIME_S), 0.0, 1.0)
    return total * fraction * (2.0 - fraction)


def _percentiles(values: list[float]) -> dict[str, float]:
    array = np.asarray(values, dtype=float)
    return {"median": float(np.median(array)), "p99": float(np.percentile(array, 99)), "max": float(array.max())}


def _repair_figures(
    planner: Planner, tree: PlanTree, inflated: Any, radius: float, rng: np.random.Generator,
    median_target_ms: float = REPAIR_MEDIAN_TARGET_MS, p99_target_ms: float = REPAIR_P99_TARGET_MS,
) -> dict[str, Any]:
    """Blocking, repair and a full Dijkstra after each of :data:`REPAIR_OBSTACLES` seeded discs, one at a time.

    The full Dijkstra is the comparison the issue asks for: the search graph
    (a junction graph's instances and states) without the blocked instances
    is cut out and solved from the free goal nodes (both timed, as a planner
    without a repair would have to).
    """
    started = time.perf_counter()
    repairer = TreeRepairer.build(planner, tree)
    build_s = time.perf_counter() - started
    index = BlockingIndex.build(planner.library, radius)
    block_ms, repair_ms, full_ms, blocked_counts, affected_counts = [], [], [], [], []
    reversed_graph = planner.reversed_graph
    for center in sample_region(inflated, (0.0, 0.0), REPAIR_OBSTACLES, rng)[:, :2]:
        obstacle = Obstacle.disc((float(center[0]), float(center[1])), float(rng.uniform(0.15, 0.4)))
        started = time.perf_counter()
        blocked = index.blocked([obstacle], 0.0)
        block_ms.append(1e3 * (time.perf_counter() - started))
        repair = repairer.repair(blocked)
        repair_ms.append(1e3 * repair.seconds)
        affected_counts.append(repair.affected)
        started = time.perf_counter()
        removed = np.zeros(reversed_graph.shape[0], dtype=bool)  # a junction graph's states are never blocked
        removed[: tree.nodes] = blocked
        keep = np.flatnonzero(~removed)
        local = np.full(removed.size, -1)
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
        "affected_nodes_median": float(np.median(affected_counts)),
        "nodes": tree.nodes,
        "repair_median_target_ms": median_target_ms,
        "repair_p99_target_ms": p99_target_ms,
        "load_average": list(os.getloadavg()),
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

    Every placement the rules allow on ``route`` is found at once and one is
    drawn uniformly (:func:`_drop_candidates`, :func:`_person_candidates`), so
    a route is given up only when nothing fits on it. ``walkable`` is the map
    inflated by the person's radius: a person walks only where it is free.
    """
    moving = np.flatnonzero(np.hypot(route.state[:, 2], route.state[:, 3]) > MOVING_SPEED_M_S)
    if moving.size < 10:
        return None
    travelled = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(route.state[:, :2], axis=0).T))])
    if kind == "drop":
        radius = float(rng.uniform(0.15, 0.3))
        when, ahead = _drop_candidates(route, travelled, moving, radius)
        if when.size == 0:
            return None
        pick = int(rng.integers(when.size))
        x, y = route.state[ahead[pick], :2]
        return Obstacle.disc((float(x), float(y)), radius, appear_s=float(route.t[when[pick]]))
    crossing, origin, across, appear, walk = _person_candidates(route, travelled, moving, walkable)
    if crossing.size == 0:
        return None
    pick = int(rng.integers(crossing.size))
    velocity = across[pick] * PERSON_SPEED_M_S
    return Obstacle.disc(
        (float(origin[pick, 0]), float(origin[pick, 1])), PERSON_RADIUS_M, appear_s=float(appear[pick]),
        velocity=(float(velocity[0]), float(velocity[1])),
        disappear_s=float(appear[pick] + walk[pick] / PERSON_SPEED_M_S),
    )


def _drop_candidates(
    route: RunResult, travelled: FloatArray, moving: IntArray, radius: float
) -> tuple[IntArray, IntArray]:
    """Every fair drop of ``radius`` on ``route``: the tick it appears and the route point it lands on.

    It appears while the robot moves, in the first half of its motion, and
    lands on the route beyond the robot's stopping distance
    (:func:`stopping_distance` at the robot's speed then) from the footprint,
    along the route and in a straight line (a route that bends back towards
    the robot does not bring the drop nearer).
    """
    when = np.arange(moving[0], moving[moving.size // 2])
    speed = np.hypot(route.state[when, 2], route.state[when, 3])
    gap = radius + FOOTPRINT_MARGIN_M + np.maximum(STOPPING_DISTANCE_M, STOPPING_TIME_S * speed)
    ahead = np.searchsorted(travelled, travelled[when] + gap)
    fits = ahead < moving[-1]
    ahead = np.minimum(ahead, moving[-1])
    straight = np.hypot(*(route.state[ahead, :2] - route.state[when, :2]).T)
    fits &= straight >= gap
    return when[fits], ahead[fits]


def _person_candidates(
    route: RunResult, travelled: FloatArray, moving: IntArray, walkable: Any
) -> tuple[IntArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    """Every fair crossing of ``route`` by a person: where, from where, which way, when, how far.

    A person crosses the route at a route point the robot passes while
    moving (every :data:`CROSSING_STRIDE` ticks), square to the route's
    heading there, at :data:`PERSON_SPEED_M_S`. They walk where ``walkable``
    is free, from up to half of :data:`PERSON_WALK_M` to one side (from
    nearer where a wall or an obstacle is nearer: they step out from behind
    it) to up to as far beyond, at least their size and the footprint's
    beyond the route (they leave the robot's lane before they go), and they
    appear when they start walking. They pass the crossing point
    :data:`CROSSING_OFFSETS_S` before the robot would (after, for a negative
    offset). A crossing is kept when it is a threat and can be avoided:

    * the robot driving on along its route would touch them (footprint and
      person overlap);
    * a robot that brakes along its route when they appear would not, by
      :data:`FAIR_MARGIN_M`: it goes on as it drove for :data:`REACTION_S`
      (a balancing robot that leans forward must lean back before it slows
      down), then stops from the speed it has then (:func:`braking_distance`).

    Both are checked every :data:`PERSON_CHECK_S` while the person walks.
    Returns, per candidate: the crossing tick, the start point (n, 2), the
    unit direction (n, 2), the start time and the length walked (m).
    """
    steps = np.arange(round(PERSON_WALK_M / 2.0 / PATH_STEP_M) + 1) * PATH_STEP_M  # along the walk from the route
    reach = PERSON_RADIUS_M + FOOTPRINT_MARGIN_M
    crossing = moving[:-1][::CROSSING_STRIDE]
    velocity = route.state[crossing, 2:4]
    normal = np.stack([-velocity[:, 1], velocity[:, 0]], axis=1) / np.hypot(*velocity.T)[:, None]
    crossing = np.repeat(crossing, 2)
    across = np.stack([normal, -normal], axis=1).reshape(-1, 2)  # both sides of every crossing point
    point = route.state[crossing, :2]

    def free_length(direction: FloatArray) -> FloatArray:
        """How far from the crossing point along ``direction`` (n, 2) the map stays walkable (m, capped)."""
        free = walkable.is_free(point[:, None, :] + steps[None, :, None] * direction[:, None, :])
        first = np.where(np.all(free, axis=1), steps.size, np.argmin(free, axis=1))
        return steps[np.maximum(first - 1, 0)] * (first > 0)

    side, beyond = free_length(-across), free_length(across)
    keep = beyond >= reach
    crossing, across, point, side, beyond = crossing[keep], across[keep], point[keep], side[keep], beyond[keep]
    # every crossing point and side with every offset
    count, offsets = crossing.size, np.asarray(CROSSING_OFFSETS_S, dtype=float)
    crossing, across, point, beyond = (np.repeat(v, offsets.size, axis=0) for v in (crossing, across, point, beyond))
    passing = route.t[crossing] - np.tile(offsets, count)  # the person at the crossing point
    lead = np.minimum(np.repeat(side, offsets.size), passing * PERSON_SPEED_M_S)
    appear = passing - lead / PERSON_SPEED_M_S
    walk = lead + beyond
    keep = (lead > 0.0) & (appear >= 0.0)
    crossing, across, point, passing, lead, appear, walk = (
        v[keep] for v in (crossing, across, point, passing, lead, appear, walk)
    )
    origin = point - across * lead[:, None]
    # where the person is, and where the robot would be, every PERSON_CHECK_S while the person walks
    when = appear[:, None] + np.arange(math.ceil(PERSON_WALK_M / PERSON_SPEED_M_S / PERSON_CHECK_S) + 1) * (
        PERSON_CHECK_S
    )
    walking = when <= (appear + walk / PERSON_SPEED_M_S)[:, None]
    person = origin[:, None, :] + ((when - appear[:, None]) * PERSON_SPEED_M_S)[..., None] * across[:, None, :]
    driving = np.stack([np.interp(when, route.t, route.state[:, axis]) for axis in range(2)], axis=-1)
    # braking: as driving for REACTION_S (the lean must turn round first), then stopping from the speed then
    react = appear + REACTION_S
    start = np.minimum(np.searchsorted(route.t, react), route.t.size - 1)
    speed = np.hypot(route.state[start, 2], route.state[start, 3])
    along = np.where(
        when <= react[:, None], np.interp(when, route.t, travelled),
        np.interp(react, route.t, travelled)[:, None] + braking_distance(speed[:, None], when - react[:, None]),
    )
    along = np.minimum(along, travelled[-1])
    braking = np.stack([np.interp(along, travelled, route.state[:, axis]) for axis in range(2)], axis=-1)

    def touches(robot: FloatArray, margin_m: float) -> np.ndarray:
        """(n,) whether the robot at ``robot`` (n, times, 2) ever comes within reach (plus a margin) of the person."""
        return np.any(walking & (np.hypot(*np.moveaxis(robot - person, -1, 0)) < reach + margin_m), axis=1)

    fits = touches(driving, 0.0) & ~touches(braking, FAIR_MARGIN_M)
    return crossing[fits], origin[fits], across[fits], appear[fits], walk[fits]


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


def goal_nodes_free(index: BlockingIndex, tree: PlanTree, obstacle: Obstacle) -> bool:
    """Whether some goal node of ``tree`` stays unblocked by ``obstacle`` once it is there (:class:`BlockingIndex`).

    A standing obstacle next to the goal can block every goal node while the
    map leaves room for the footprint: the goal's verified rest funnels
    (their outer domains, grown by the footprint) meet it, and the library
    has no way left to end at the goal. A moving obstacle that goes frees
    them again.

    Parameters
    ----------
    index
        The blocking index of the tree's library (the robot's footprint).
    tree
        The tree the robot follows.
    obstacle
        The scenario's obstacle, tested at its appearance.

    Returns
    -------
    bool
    """
    if math.isfinite(obstacle.disappear_s):
        return True
    blocked = index.blocked([obstacle], obstacle.appear_s)
    return not bool(np.all(blocked[np.asarray(tree.goal_nodes)]))


def _scenarios(
    planner: Planner, tree: PlanTree, occupancy: Any, inflated: Any, params: BallbotParams, runs: int,
    rng: np.random.Generator, goal: tuple[float, float], progress: ProgressCallback = no_progress, task: str = "",
) -> dict[str, Any]:
    approach = Approach(planner.library, inflated)
    index = BlockingIndex.build(planner.library, params.footprint_radius_m)
    clear = inflated.inflated(START_MARGIN_M)
    walkable = occupancy.inflated(PERSON_RADIUS_M)
    rows = []
    drawn = {"starts": 0, "not_reached": 0, "no_fit": 0, "map_closed": 0}
    progress(task, 0, runs)
    while len(rows) < runs and drawn["starts"] < MAX_DRAWS_PER_RUN * runs:
        drawn["starts"] += 1
        start = sample_region(clear, (0.0, 0.0), 1, rng)[0]
        route = _drive(planner, tree, approach, start, [])
        if route.outcome != "reached_goal":
            drawn["not_reached"] += 1
            continue  # only starts the tree serves undisturbed
        kind = "drop" if len(rows) % 2 == 0 else "person"
        obstacle = _scenario_obstacle(kind, route, rng, walkable)
        if obstacle is None:
            drawn["no_fit"] += 1
            continue
        at_drop = route.state[min(int(np.searchsorted(route.t, obstacle.appear_s)), route.t.size - 1), :2]
        if not solvable(inflated, obstacle, at_drop, goal, params.footprint_radius_m):
            drawn["map_closed"] += 1
            continue  # the goal is cut off on the map itself: no robot could reach it
        result = _drive(planner, tree, approach, start, [obstacle])
        gap = clearance([obstacle], result.t, result.state[:, :2]) - params.footprint_radius_m
        goal_free = goal_nodes_free(index, tree, obstacle)
        rows.append({
            "kind": kind, "start": start[:2].tolist(), "outcome": result.outcome,
            "solvable": goal_free,
            "goal_nodes_free": goal_free,
            "contact": bool(np.any(gap < 0.0)), "min_clearance_m": float(gap.min()),
            "peak_lean_deg": math.degrees(float(np.max(np.hypot(result.state[:, 4], result.state[:, 5])))),
            "blocked_events": int(result.events.count("blocked")),
            "duration_s": result.duration_s, "undisturbed_s": route.duration_s,
            "obstacle": {"center": list(obstacle.center), "radius_m": obstacle.half_size[0],
                         "appear_s": obstacle.appear_s, "disappear_s": obstacle.disappear_s,
                         "velocity": list(obstacle.velocity)},
        })
        progress(task, len(rows), runs)
    return {**_totals([{"rows": rows}]), "drawn": drawn}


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


def scenario_figure(name: str, row: dict[str, Any], path: str) -> RunResult:
    """Run one bench scenario again (a ``row`` of map ``name`` from the bench's figures) and save its run figure.

    The figure is :func:`~ballbotnav.plotting.runs.plot_run`'s: the obstacle
    outlined when perceived, the ``blocked`` event, the route the tree planned
    before the block (dotted) and the path the repaired tree took. The run is
    deterministic, so it is the run the bench measured.

    Returns
    -------
    RunResult
        The run drawn.
    """
    from ballbotnav.plotting import plot_run
    from ballbotnav.plotting.save import save_figure

    params = BallbotParams()
    policies = single_scale(synthesized_palette(params))
    occupancy = load_map(bundled_path("maps", f"{name}.yaml"))
    library = instantiate(policies, occupancy, InstantiateConfig(max_iterations=1))
    planner = Planner(library, build_graph(library), occupancy=occupancy)
    tree = planner.tree(GOALS[name])
    inflated = occupancy.inflated(params.footprint_radius_m)
    spec = row["obstacle"]
    obstacle = Obstacle.disc(
        tuple(spec["center"]), spec["radius_m"], appear_s=spec["appear_s"],
        disappear_s=spec.get("disappear_s", math.inf), velocity=tuple(spec["velocity"]),
    )
    start = np.array([*row["start"], 0.0, 0.0])
    result = _drive(planner, tree, Approach(library, inflated), start, [obstacle])
    save_figure(plot_run(result, library, occupancy, tree=tree, footprint_radius_m=params.footprint_radius_m), path)
    return result


def main(argv: list[str] | None = None) -> int:
    """``python -m ballbotnav.bench.obstacles --figure BENCH.json MAP ROW OUT.png``: draw one measured scenario."""
    import argparse
    import json

    parser = argparse.ArgumentParser(description="Draw one scenario of a `bench --suite obstacles --json` report.")
    parser.add_argument("--figure", nargs=4, metavar=("BENCH_JSON", "MAP", "ROW", "OUT_PNG"), required=True)
    args = parser.parse_args(argv)
    report, name, index, out = args.figure
    with open(report, encoding="utf-8") as handle:
        figures = json.load(handle)
    row = figures["suites"]["obstacles"]["maps"][name]["rows"][int(index)]
    result = scenario_figure(name, row, out)
    print(f"{name} row {index} ({row['kind']}): {result.outcome}, figure {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
