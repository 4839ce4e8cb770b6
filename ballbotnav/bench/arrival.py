"""Benchmark of arrival: point-point run times against the minimum-time limit (issue #17).

Every run is a simulated point-point run from rest to rest. Its *arrival* is
the run's ``arrival_s`` (the first tick with the state at rest in the goal
node's goal domain, :mod:`ballbotnav.runtime.supervisor`); its *ratio* is
the arrival over the minimum time of a rest-to-rest move of the route's length
under the same limits (the ``limit`` solver, :mod:`ballbotnav.primitives.minimum_time`:
the model's primitive lean limit, 5°, and 20°/s lean rate, no speed cap). 1 is
unbeatable.

Runs
----
* ``room``: an empty 6 m × 6 m room (:func:`empty_room`, made in code: free
  space x, y in [0, 6] m inside a one-cell wall). Four moves from (1, 1) m —
  1, 2 and 4 m along x and the 5.66 m diagonal to (5, 5) — and
  :data:`RANDOM_PAIRS` seeded random pairs of rest points of the library (its
  rest trims' centres, at least :data:`MIN_PAIR_DISTANCE_M` apart, the start
  in a switch region that reaches the goal).
* ``lab``: the bundled lab map, the four demo starts to the demo goal (2, 2) m
  (:class:`~ballbotnav.stages.scenario.DemoConfig`).

The route length of a run (:func:`route_length_m`) estimates the length of
the shortest collision-free path, erring short where the grid allows: the
shortest 8-connected path over the free cells of the map inflated by the
footprint radius less one cell diagonal (the map's inflation blocks a cell
whose square comes within the radius of an obstacle cell's, so shrinking the
radius by the diagonal keeps free every cell that holds a position whose
footprint disc is clear), diagonal steps only where both side cells are free,
then shortened by string pulling (a segment replaces a stretch of the path
wherever it stays in free cells, checked every quarter cell): an any-angle
path through that free space, never shorter than the straight line; in the
empty room it is the straight line. Through cell centres, it can still run a
few per cent long round a sharp corner (about 3 % round the end of a thin
wall, tested). The minimum time of a straight move of that length bounds the
time of any route of that length from below (a turn only adds time).

Palette: the default palette (or, with ``palette``, the fast one of
``configs/fast.yaml`` or any config file's, :func:`~ballbotnav.bench.palettes.palette_config`)
designed and synthesized once, rescaled to :data:`SCALE_M` with the default
verification's switch region (as ``bench --suite reach``'s ``single_scale``:
the full default verification passes with it, and so does the fast
palette's, see CHANGELOG). The room is tiled on one grid (d = 0.5 m): in
open space every move fits there. The lab is tiled as the default pipeline
tiles it (:func:`lab_library`: the scale ladder and every grid), because its
passages admit most moves only at the rungs below 0.15 m.

Reported per run: arrival, minimum time, ratio, the issue's own arrival
measure (first tick within 2 cm of the goal at < 2 cm/s, during the run or
its balancing hold), peak lean, peak lean rate and the largest lean-reference
step at a handover (the handover into the goal node included: there the
reference goes to the balancing hold's zero). Summaries: median and worst
ratios against the issue's targets (:data:`ROOM_MEDIAN_TARGET`,
:data:`ROOM_WORST_TARGET`, :data:`LAB_TARGET`), and whether every run reached
the goal within the lean and handover limits, each with pass or fail.

Run::

    ballbotnav bench --suite arrival [--palette default --palette fast] [--json]
"""

from __future__ import annotations

import dataclasses
import math
import statistics
from collections.abc import Sequence
from typing import Any

import numpy as np
import scipy.sparse
from scipy.sparse.csgraph import dijkstra

from ballbotnav.bench.library import default_ladder
from ballbotnav.bench.palettes import (
    palette_config,
    single_scale,
    synthesized_config_palette,
    synthesized_palette,
)
from ballbotnav.drivers.sim import SimDriver
from ballbotnav.graph.build import build_graph
from ballbotnav.library.instances import Library
from ballbotnav.library.instantiation import instantiate
from ballbotnav.library.settings import InstantiateConfig
from ballbotnav.maps.occupancy import OccupancyMap
from ballbotnav.maps.ros_map import load_map
from ballbotnav.model.params import BallbotParams
from ballbotnav.planning.planner import Planner, PlanTree
from ballbotnav.policies.policy import PolicySet
from ballbotnav.primitives.minimum_time import MinimumTimeProblem, MinimumTimeSolver
from ballbotnav.resources import bundled_path
from ballbotnav.runtime.execution import RunResult, execute
from ballbotnav.runtime.supervisor import ARRIVAL_SPEED_M_S, Supervisor
from ballbotnav.stages.scenario import DemoConfig
from ballbotnav.types import FloatArray

SCALE_M = 0.15
"""Trim-domain radius the palette is rescaled to (m), as ``bench --suite reach``'s ``single_scale``."""

ROOM_SIZE_M = 6.0
"""Side of the empty room's free square (m)."""

ROOM_RESOLUTION_M = 0.05
"""Cell side of the empty room's map (m)."""

ROOM_START = (1.0, 1.0)
"""Start of the room's fixed moves (m)."""

ROOM_MOVES: dict[str, tuple[float, float]] = {
    "1 m": (2.0, 1.0),
    "2 m": (3.0, 1.0),
    "4 m": (5.0, 1.0),
    "5.66 m": (5.0, 5.0),
}
"""Goals of the room's fixed moves from :data:`ROOM_START` (issue #17's distances; 5.66 m: the diagonal)."""

RANDOM_PAIRS = 20
"""Seeded random start/goal pairs in the room."""

SEED = 17
"""Seed of the random pairs."""

MIN_PAIR_DISTANCE_M = 0.5
"""Random pairs are at least this far apart (m): one grid step."""

MAX_DRAWS_PER_PAIR = 200
"""Random draws per pair before the bench gives up (the room's rest points all reach each other)."""

ROOM_MEDIAN_TARGET = 1.25
"""Issue #17: median arrival ratio in the empty room."""

ROOM_WORST_TARGET = 1.4
"""Issue #17: worst arrival ratio in the empty room."""

LAB_TARGET = 1.5
"""Issue #17: worst arrival ratio of the lab's four demo runs."""

LEAN_LIMIT_DEG = 5.0
"""Issue #17: peak lean of every run (deg)."""

HANDOVER_STEP_LIMIT_DEG = 0.05
"""Issue #17: largest lean-reference step at a handover (deg)."""

ISSUE_POSITION_TOL_M = 0.02
"""The issue's own arrival measure: within this of the goal position (m) ..."""

ISSUE_SPEED_TOL_M_S = 0.02
"""... at a speed below this (m/s)."""

LINE_OF_SIGHT_STEP = 0.25
"""String pulling checks a segment every this many cells."""

_NEIGHBOURS = ((0, 1, 1.0), (1, 0, 1.0), (1, 1, math.sqrt(2.0)), (1, -1, math.sqrt(2.0)))
"""Half of the 8-neighbourhood (row step, column step, length in cells); the graph is undirected."""


# ---------------------------------------------------------------------------------------------- maps
def empty_room(size_m: float = ROOM_SIZE_M, resolution_m: float = ROOM_RESOLUTION_M) -> OccupancyMap:
    """An empty square room: free space ``[0, size_m]²`` inside a wall one cell thick.

    Parameters
    ----------
    size_m
        Side of the free square (m); a whole number of cells.
    resolution_m
        Cell side (m).

    Returns
    -------
    OccupancyMap
        Origin at ``(-resolution_m, -resolution_m)``, so that the free cells span ``[0, size_m]``.
    """
    cells = round(size_m / resolution_m)
    if cells < 1 or not math.isclose(cells * resolution_m, size_m, rel_tol=1e-9):
        raise ValueError(f"size_m {size_m} must be a positive whole number of cells of {resolution_m} m")
    grid = np.ones((cells + 2, cells + 2), dtype=bool)
    grid[1:-1, 1:-1] = False
    source = f"empty {size_m:g} m x {size_m:g} m room"
    return OccupancyMap.from_array(grid, resolution_m, (-resolution_m, -resolution_m), source=source)


def route_length_m(occupancy: OccupancyMap, start_xy: Sequence[float], goal_xy: Sequence[float],
                   radius_m: float) -> float:
    """Length (m) of the shortest collision-free route between two points (see the module docstring).

    Parameters
    ----------
    occupancy
        The raw map.
    start_xy, goal_xy
        End points (m); both must be free in the inflated map.
    radius_m
        The robot's footprint radius (m); the map is inflated by it less one cell diagonal.

    Returns
    -------
    float
        The string-pulled grid path's length; inf if no path joins the points.

    Raises
    ------
    ValueError
        If an end point is not free in the inflated map.
    """
    clearance = max(radius_m - math.sqrt(2.0) * occupancy.resolution_m, 0.0)
    inflated = occupancy.inflated(clearance)
    start, goal = np.asarray(start_xy, dtype=float), np.asarray(goal_xy, dtype=float)
    for name, point in (("start", start), ("goal", goal)):
        if not bool(inflated.is_free(point)):
            raise ValueError(f"{name} {tuple(point)} is not free in the map inflated by {clearance:g} m")
    cells = _grid_path(inflated, start, goal)
    if cells is None:
        return math.inf
    points = np.vstack([start, inflated.cell_to_world(cells)[1:-1], goal]) if len(cells) > 2 else np.vstack(
        [start, goal]
    )
    pulled = _string_pull(inflated, points)
    return float(np.sum(np.linalg.norm(np.diff(pulled, axis=0), axis=1)))


def _grid_path(inflated: OccupancyMap, start: FloatArray, goal: FloatArray) -> np.ndarray | None:
    """(n, 2) cells of the shortest 8-connected path over the free cells, or None if there is none."""
    free = ~np.asarray(inflated.occupied)
    rows, cols = free.shape
    index = np.full(free.shape, -1, dtype=np.int64)
    index[free] = np.arange(int(free.sum()))
    heads, tails, weights = [], [], []
    for di, dj, length in _NEIGHBOURS:
        i0, i1 = max(0, -di), rows - max(0, di)
        j0, j1 = max(0, -dj), cols - max(0, dj)
        here = free[i0:i1, j0:j1]
        there = free[i0 + di:i1 + di, j0 + dj:j1 + dj]
        ok = here & there
        if di and dj:  # no corner cutting: both side cells free
            ok &= free[i0 + di:i1 + di, j0:j1] & free[i0:i1, j0 + dj:j1 + dj]
        heads.append(index[i0:i1, j0:j1][ok])
        tails.append(index[i0 + di:i1 + di, j0 + dj:j1 + dj][ok])
        weights.append(np.full(int(ok.sum()), length))
    count = int(free.sum())
    graph = scipy.sparse.csr_matrix(
        (np.concatenate(weights), (np.concatenate(heads), np.concatenate(tails))), shape=(count, count)
    )
    source, target = (int(index[tuple(inflated.world_to_cell(p))]) for p in (start, goal))
    distance, predecessors = dijkstra(graph, directed=False, indices=source, return_predecessors=True)
    if not math.isfinite(float(distance[target])):
        return None
    chain = [target]
    while chain[-1] != source:
        chain.append(int(predecessors[chain[-1]]))
    where = np.argwhere(free)  # row-major, the order of ``index``
    return where[np.array(chain[::-1])]


def _string_pull(inflated: OccupancyMap, points: FloatArray) -> FloatArray:
    """The path's points with every stretch that a free segment can replace replaced by it (greedy, farthest first)."""
    kept = [points[0]]
    anchor = 0
    while anchor < len(points) - 1:
        reach = anchor + 1
        for candidate in range(len(points) - 1, anchor + 1, -1):
            if _clear(inflated, points[anchor], points[candidate]):
                reach = candidate
                break
        kept.append(points[reach])
        anchor = reach
    return np.array(kept)


def _clear(inflated: OccupancyMap, a: FloatArray, b: FloatArray) -> bool:
    """The segment from ``a`` to ``b`` lies in free cells (sampled every :data:`LINE_OF_SIGHT_STEP` cells)."""
    steps = max(math.ceil(float(np.linalg.norm(b - a)) / (LINE_OF_SIGHT_STEP * inflated.resolution_m)), 1)
    samples = a + np.linspace(0.0, 1.0, steps + 1)[:, None] * (b - a)
    return bool(np.all(inflated.is_free(samples)))


# ---------------------------------------------------------------------------------------------- runs
@dataclasses.dataclass
class _Limits:
    """The minimum-time solver and its solutions by route length (one solve per distinct length)."""

    params: BallbotParams
    solver: MinimumTimeSolver
    cache: dict[float, float] = dataclasses.field(default_factory=dict)

    def minimum_s(self, distance_m: float) -> float:
        key = round(distance_m, 9)
        if key not in self.cache:
            problem = MinimumTimeProblem(key, self.params.primitive_lean_limit_rad)
            self.cache[key] = float(self.solver.solve(problem).duration_s)
        return self.cache[key]


def measure_run(
    library: Library, planner: Planner, tree: PlanTree, occupancy: OccupancyMap, start_xy: Sequence[float],
    limits: _Limits, name: str,
) -> dict[str, Any]:
    """Simulate one point-point run from rest at ``start_xy`` along ``tree`` and report its figures.

    Returns
    -------
    dict
        ``name``, ``start``, ``goal``, ``straight_m``, ``route_m``, ``outcome``, ``arrival_s``,
        ``minimum_s``, ``ratio``, ``within_2cm_s`` (the issue's measure; NaN if never), ``peak_lean_deg``,
        ``peak_lean_rate_deg_s`` and ``max_handover_step_deg``.
    """
    goal = np.asarray(tree.goal_state[:2], dtype=float)
    start = np.asarray(start_xy, dtype=float)
    route = route_length_m(occupancy, start, goal, limits.params.footprint_radius_m)
    supervisor = Supervisor(library, tree, lookup=planner.lookup)
    with SimDriver(limits.params, initial_state=np.array([*start, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])) as driver:
        result = execute(driver, supervisor)
    arrival = result.arrival_s if result.success else math.nan
    minimum = limits.minimum_s(route) if math.isfinite(route) else math.nan
    return {
        "name": name,
        "start": [float(v) for v in start],
        "goal": [float(v) for v in goal],
        "straight_m": float(np.linalg.norm(goal - start)),
        "route_m": route,
        "outcome": result.outcome,
        "arrival_s": arrival,
        "minimum_s": minimum,
        "ratio": arrival / minimum,
        "within_2cm_s": _within_2cm_s(result, goal),
        "peak_lean_deg": math.degrees(float(np.max(np.hypot(result.state[:, 4], result.state[:, 5])))),
        "peak_lean_rate_deg_s": math.degrees(float(np.max(np.hypot(result.state[:, 6], result.state[:, 7])))),
        "max_handover_step_deg": math.degrees(float(np.max(result.jumps_at("handover"), initial=0.0))),
    }


def _within_2cm_s(result: RunResult, goal: FloatArray) -> float:
    """The issue's arrival measure: the first tick within 2 cm of the goal at < 2 cm/s (s from the start)."""
    near = np.linalg.norm(result.state[:, :2] - goal, axis=1) < ISSUE_POSITION_TOL_M
    slow = np.hypot(result.state[:, 2], result.state[:, 3]) < ISSUE_SPEED_TOL_M_S
    ticks = np.flatnonzero(near & slow)
    return float(result.t[ticks[0]] - result.t[0]) if ticks.size else math.nan


def random_pairs(library: Library, planner: Planner, count: int, seed: int) -> list[tuple[FloatArray, FloatArray]]:
    """``count`` seeded (start, goal) pairs of rest points of ``library``, each start reaching its goal.

    Rest points are the goal-domain centres of the rest trim instances. A pair
    is kept when its points are at least :data:`MIN_PAIR_DISTANCE_M` apart and
    the start lies in a start domain of a node that reaches the goal.

    Raises
    ------
    RuntimeError
        If too many draws in a row fail.
    """
    rest = np.array([p.is_trim for p in library.policies.policies], dtype=bool)[library.policy]
    rest &= np.hypot(library.goal_center[:, 2], library.goal_center[:, 3]) < ARRIVAL_SPEED_M_S
    points = np.unique(np.round(library.goal_center[rest, :2], 9), axis=0)
    rng = np.random.default_rng(seed)
    trees: dict[tuple[float, float], PlanTree] = {}
    pairs: list[tuple[FloatArray, FloatArray]] = []
    while len(pairs) < count:
        for _ in range(MAX_DRAWS_PER_PAIR):
            start, goal = points[rng.choice(len(points), size=2, replace=False)]
            if np.linalg.norm(goal - start) < MIN_PAIR_DISTANCE_M:
                continue
            key = (float(goal[0]), float(goal[1]))
            tree = trees.get(key)
            if tree is None:
                tree = trees[key] = planner.tree(goal)
            if tree.best(planner.start_nodes(start)) >= 0:
                pairs.append((start, goal))
                break
        else:
            raise RuntimeError(f"no reachable pair of rest points in {MAX_DRAWS_PER_PAIR} draws")
    return pairs


def summarise(room: list[dict[str, Any]], lab: list[dict[str, Any]]) -> dict[str, Any]:
    """Median and worst ratios against the targets, and the limits every run must keep, with pass or fail."""
    room_ratios = [r["ratio"] for r in room]
    lab_ratios = [r["ratio"] for r in lab]
    runs = room + lab
    reached = sum(r["outcome"] == "reached_goal" for r in runs)
    peak_lean = max((r["peak_lean_deg"] for r in runs), default=0.0)
    step = max((r["max_handover_step_deg"] for r in runs), default=0.0)

    def verdict(ok: bool) -> str:
        return "pass" if ok else "fail"

    room_median = _median(room_ratios)
    room_worst = _worst(room_ratios)
    lab_worst = _worst(lab_ratios)
    return {
        "room_median_ratio": room_median,
        "room_median_target": ROOM_MEDIAN_TARGET,
        "room_median": verdict(room_median <= ROOM_MEDIAN_TARGET),
        "room_worst_ratio": room_worst,
        "room_worst_target": ROOM_WORST_TARGET,
        "room_worst": verdict(room_worst <= ROOM_WORST_TARGET),
        "lab_median_ratio": _median(lab_ratios),
        "lab_worst_ratio": lab_worst,
        "lab_target": LAB_TARGET,
        "lab": verdict(lab_worst <= LAB_TARGET),
        "reached": f"{reached} of {len(runs)}",
        "all_reached": verdict(reached == len(runs)),
        "peak_lean_deg": peak_lean,
        "peak_lean_target_deg": LEAN_LIMIT_DEG,
        "peak_lean": verdict(peak_lean <= LEAN_LIMIT_DEG),
        "max_handover_step_deg": step,
        "handover_step_target_deg": HANDOVER_STEP_LIMIT_DEG,
        "handover_step": verdict(step <= HANDOVER_STEP_LIMIT_DEG),
    }


def _median(values: list[float]) -> float:
    """Median; NaN (a failed run) or no values give NaN."""
    return statistics.median(values) if values and not any(math.isnan(v) for v in values) else math.nan


def _worst(values: list[float]) -> float:
    """Largest; NaN (a failed run) or no values give NaN."""
    return max(values) if values and not any(math.isnan(v) for v in values) else math.nan


def default_policies(params: BallbotParams) -> PolicySet:
    """The default palette, designed and synthesized, at :data:`SCALE_M` with the default switch region."""
    return single_scale(synthesized_palette(params), SCALE_M)


def room_runs(policies: PolicySet, limits: _Limits, pairs: int = RANDOM_PAIRS, seed: int = SEED) -> list[dict[str, Any]]:
    """The room's fixed moves and ``pairs`` random pairs."""
    room = empty_room()
    library = instantiate(policies, room, InstantiateConfig(max_iterations=1))
    planner = Planner(library, build_graph(library), occupancy=room)
    runs = []
    for name, goal in ROOM_MOVES.items():
        runs.append(measure_run(library, planner, planner.tree(goal), room, ROOM_START, limits, name))
    for index, (start, goal) in enumerate(random_pairs(library, planner, pairs, seed)):
        runs.append(measure_run(library, planner, planner.tree(goal), room, start, limits, f"random {index}"))
    return runs


def lab_library(policies: PolicySet) -> tuple[Library, OccupancyMap]:
    """The lab map tiled as the default pipeline tiles it, and the map.

    The palette at the scale ladder that the default verification finds for
    the default palette (:func:`~ballbotnav.bench.library.default_ladder`:
    0.727 m down to 0.106 m, spaced as ``verify`` spaces them) on every grid
    of the default instantiation (three grids, then the margin grids). The
    lab's passages are narrower than the 0.15 m rung's outer domain allows
    for most moves: on one grid at one scale a run from (0.5, 3) m went all
    the way round the room (ratio 4.8 with the fast palette, 2.3 this way).
    """
    lab = load_map(bundled_path("maps", DemoConfig().map))
    return instantiate(default_ladder(policies), lab, InstantiateConfig()), lab


def lab_runs(policies: PolicySet, limits: _Limits) -> tuple[list[dict[str, Any]], tuple[float, ...]]:
    """The lab's four demo starts to the demo goal, on :func:`lab_library`, and its rungs (m)."""
    demo = DemoConfig()
    library, lab = lab_library(policies)
    planner = Planner(library, build_graph(library), occupancy=lab)
    tree = planner.tree(demo.goal)
    runs = [
        measure_run(library, planner, tree, lab, start.xy, limits, f"lab from ({start.x:g}, {start.y:g})")
        for start in demo.starts
    ]
    return runs, library.scales.scales_m if library.scales is not None else (policies.domain_scale_m,)


def palette_policies(palette: str) -> tuple[BallbotParams, PolicySet]:
    """The model and the policies of ``palette`` (a :func:`~ballbotnav.bench.palettes.palette_config` name) at :data:`SCALE_M`."""
    if palette == "default":
        params = BallbotParams()
        return params, default_policies(params)
    config = palette_config(palette)
    return config.model, single_scale(synthesized_config_palette(config), SCALE_M)


def run(repeat: int = 1, pairs: int = RANDOM_PAIRS, palette: str = "default") -> dict[str, Any]:
    """Every run's figures and the summary (``repeat`` is accepted for the bench interface).

    Parameters
    ----------
    repeat
        Ignored: the figures are not timings.
    pairs
        Random room pairs.
    palette
        ``"default"``, ``"fast"`` or a config file (:func:`~ballbotnav.bench.palettes.palette_config`).
    """
    del repeat  # figures, not timings
    params, policies = palette_policies(palette)
    limits = _Limits(params, MinimumTimeSolver(params))
    room = room_runs(policies, limits, pairs)
    lab, rungs = lab_runs(policies, limits)
    figures: dict[str, Any] = {
        "palette": palette,
        "policies": len(policies.policies),
        "scale_m": SCALE_M,
        "lab_rungs_m": list(rungs),
        "lean_limit_deg": math.degrees(params.primitive_lean_limit_rad),
        "lean_rate_limit_deg_s": math.degrees(MinimumTimeProblem(1.0, params.primitive_lean_limit_rad)
                                              .lean_rate_limit_rad_s),
        "room_runs": room,
        "lab_runs": lab,
    }
    figures.update(summarise(room, lab))
    return figures
