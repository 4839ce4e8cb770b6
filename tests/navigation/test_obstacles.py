"""Dynamic obstacles: parsing, the blocking test against brute force, and tree repair against a fresh Dijkstra."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.sparse.csgraph import dijkstra

from ballbotnav.graph.junction import build_junction_graph
from ballbotnav.library.instances import Library
from ballbotnav.maps.obstacles import Obstacle, segment_box_distance
from ballbotnav.planning.blocking import BlockingIndex, template_boxes
from ballbotnav.planning.planner import Planner, PlanTree
from ballbotnav.planning.repair import TreeRepairer

FOOTPRINT_M = 0.25
COST_RTOL = 1e-12
"""Repaired and fresh costs are sums of the same durations, possibly in another order."""
DISTANCE_ATOL = 1e-9
"""Exact segment-to-box distance against dense sampling (m)."""
BLOCK_SETS = 12

finite = st.floats(-50.0, 50.0, allow_nan=False).map(lambda v: round(v, 6))
positive = st.floats(0.01, 5.0, allow_nan=False).map(lambda v: round(v, 6))


@given(t0=st.floats(0.0, 100.0).map(lambda v: round(v, 6)), x=finite, y=finite, size=positive,
       box=st.booleans(), moving=st.booleans(), vx=finite, vy=finite, lasting=positive)
def test_obstacle_text_round_trips(t0, x, y, size, box, moving, vx, vy, lasting) -> None:
    text = f"{t0!r}:{x!r},{y!r}:" + (f"{size!r}x{2 * size!r}" if box else f"{size!r}")
    if moving:
        text += f":{vx!r},{vy!r}:{t0 + lasting!r}"
    obstacle = Obstacle.parse(text)
    assert obstacle.center == (x, y) and obstacle.appear_s == t0 and obstacle.box == box
    assert obstacle.half_size == ((size / 2, size) if box else (size, size))
    assert obstacle.velocity == ((vx, vy) if moving else (0.0, 0.0))
    assert obstacle.disappear_s == (t0 + lasting if moving else math.inf)


@given(st.text(max_size=30))
def test_malformed_obstacle_text_is_one_line_naming_it(text: str) -> None:
    try:
        Obstacle.parse(text)
    except ValueError as exc:
        message = str(exc)
        assert message.startswith("obstacle ") and "\n" not in message


@pytest.mark.parametrize(
    ("text", "fragment"),
    [
        ("1:0,0", "expected T0:X,Y:R"),
        ("1:0,0:0", "size must be finite and > 0"),
        ("1:0,0:1:0,0:0.5", "appear (1) < disappear (0.5)"),
        ("-1:0,0:1", "0 <= appear (-1)"),
        ("1:0,0:2x0", "size must be finite and > 0"),
    ],
)
def test_bad_obstacles_are_refused(text: str, fragment: str) -> None:
    with pytest.raises(ValueError, match="obstacle ") as info:
        Obstacle.parse(text)
    assert fragment in str(info.value)


def test_obstacle_moves_only_while_present() -> None:
    obstacle = Obstacle.parse("2:1,1:0.3:0.5,0:6")
    assert not obstacle.active(1.9) and obstacle.active(2.0) and not obstacle.active(6.0)
    np.testing.assert_allclose(obstacle.center_at(4.0), [2.0, 1.0])
    a, b, present = obstacle.window(5.0, np.array([0.5, 3.0]))
    np.testing.assert_allclose(a, [5.0, 5.0])
    np.testing.assert_allclose(b, [5.5, 6.0])
    assert present.all() and not obstacle.window(6.0, np.array([1.0]))[2].any()


def test_segment_box_distance_matches_dense_sampling() -> None:
    rng = np.random.default_rng(0)
    count = 400
    a, b = rng.uniform(-3, 3, (count, 2)), rng.uniform(-3, 3, (count, 2))
    b[:20] = a[:20]  # points
    b[20:40, 0] = a[20:40, 0]  # vertical segments
    b[40:60, 1] = a[40:60, 1]  # horizontal segments
    lo = rng.uniform(-1, 0, (count, 2))
    hi = lo + rng.uniform(0.1, 1.0, (count, 2))
    fast = segment_box_distance(a, b, lo, hi)
    s = np.linspace(0.0, 1.0, 20001)
    points = a[:, None] + s[None, :, None] * (b - a)[:, None]
    gap = np.maximum(np.maximum(lo[:, None] - points, points - hi[:, None]), 0.0)
    dense = np.hypot(gap[..., 0], gap[..., 1]).min(axis=1)
    assert np.all(fast <= dense + DISTANCE_ATOL)
    step = np.hypot(*(b - a).T) / (s.size - 1)
    assert np.all(fast >= dense - step - DISTANCE_ATOL)


def test_template_boxes_hold_every_sampled_outer_domain(lab_library: Library) -> None:
    lo, hi = template_boxes(lab_library)
    for k in np.random.default_rng(1).choice(len(lab_library), 60, replace=False):
        placed = lab_library.instance(int(k))
        half = np.sqrt(np.diagonal(np.linalg.inv(placed.outer_P), axis1=1, axis2=2)[:, :2])
        origin = lab_library.origin[k]
        template = lab_library.template[k]
        assert np.all(placed.center[:, :2] - half >= origin + lo[template] - 1e-9)
        assert np.all(placed.center[:, :2] + half <= origin + hi[template] + 1e-9)


def _brute_force_blocked(
    index: BlockingIndex, obstacle: Obstacle, time_s: float, standstill_s: float = 0.0
) -> np.ndarray:
    """Every instance tested, no buckets."""
    a, b, live = obstacle.window(time_s, index.duration_s + standstill_s)
    out = np.zeros(index.duration_s.size, dtype=bool)
    p, q = obstacle.center_at(a[live]), obstacle.center_at(b[live])
    half = np.asarray(obstacle.half_size)
    lo, hi = index.lo[live], index.hi[live]
    if obstacle.box:
        out[live] = segment_box_distance(p, q, lo - half, hi + half) <= 0.0
    else:
        out[live] = segment_box_distance(p, q, lo, hi) <= half[0]
    return out


@pytest.mark.parametrize(
    "text", ["0:2,2:0.3", "0:1.5,1:0.4x1.2", "1:0,2:0.3:1,0", "0:3.2,0.4:0.2:0,0.5:4", "5:2,2:0.3", "0:30,30:0.5"]
)
def test_blocking_index_equals_testing_every_instance(lab_library: Library, text: str) -> None:
    index = BlockingIndex.build(lab_library, FOOTPRINT_M)
    obstacle = Obstacle.parse(text)
    for time_s in (0.0, 2.0, 4.5):
        for standstill_s in (0.0, 2.0):
            mine = np.zeros(len(lab_library), dtype=bool)
            mine[index.blocked_by(obstacle, time_s, standstill_s)] = True
            np.testing.assert_array_equal(mine, _brute_force_blocked(index, obstacle, time_s, standstill_s))
    assert index.blocked([obstacle], 0.0).sum() == np.count_nonzero(_brute_force_blocked(index, obstacle, 0.0))


def test_a_standstill_blocks_where_the_robot_would_wait_in_a_walker_s_way(lab_library: Library) -> None:
    """An instance the walker reaches only after it ends is blocked with a standstill window, not without."""
    index = BlockingIndex.build(lab_library, FOOTPRINT_M)
    walker = Obstacle.parse("0:0.5,0.5:0.2:0,1")  # up the map at 1 m/s
    plain = index.blocked([walker], 0.0)
    waiting = index.blocked([walker], 0.0, standstill_s=2.0)
    assert np.all(waiting >= plain) and waiting.sum() > plain.sum()
    late = np.flatnonzero(waiting & ~plain)
    far = index.lo[late, 1] - (0.5 + index.duration_s[late] * 1.0)  # where its box starts beyond the walker at its end
    assert np.all(far >= -walker.half_size[0] - 1e-9)


def test_a_moving_obstacle_blocks_what_it_will_cross(lab_library: Library) -> None:
    """A disc heading towards an instance blocks it before it arrives, and only while the instance would run."""
    index = BlockingIndex.build(lab_library, FOOTPRINT_M)
    still = set(index.blocked_by(Obstacle.parse("0:0.5,2:0.2"), 0.0).tolist())
    moving = set(index.blocked_by(Obstacle.parse("0:0.5,2:0.2:1,0"), 0.0).tolist())
    assert still < moving
    gone = Obstacle.parse("0:0.5,2:0.2:0,0:1")
    assert index.blocked_by(gone, 1.0).size == 0
    assert index.footprint_hits([gone], (0.5, 2.3), 0.5) and not index.footprint_hits([gone], (0.5, 2.3), 1.5)


def _fresh(planner: Planner, tree: PlanTree, blocked: np.ndarray) -> np.ndarray:
    """Costs-to-go of a multi-source Dijkstra on the search graph with the blocked instances removed."""
    nodes = planner.reversed_graph.shape[0]  # a junction graph's states come after its instances
    removed = np.zeros(nodes, dtype=bool)
    removed[: tree.nodes] = blocked
    keep = np.flatnonzero(~removed)
    local = np.full(nodes, -1)
    local[keep] = np.arange(keep.size)
    goals = tree.goal_nodes[~blocked[tree.goal_nodes]]
    cost = np.full(nodes, np.inf)
    reduced = planner.reversed_graph[keep][:, keep]
    cost[keep] = dijkstra(reduced, directed=True, indices=local[goals], min_only=True)
    return cost[: tree.nodes]


@pytest.fixture(scope="module")
def junction_planner(lab_library: Library, lab_map) -> Planner:
    """The lab library's graph factored through junction states: the repair runs on instances and states."""
    return Planner(lab_library, build_junction_graph(lab_library), occupancy=lab_map)


@pytest.fixture(params=["explicit", "junction"])
def repair_case(request, lab_planner: Planner, lab_tree: PlanTree) -> tuple[Planner, PlanTree]:
    """A planner on either graph form of the lab library, and its tree to (2, 2) m."""
    if request.param == "explicit":
        return lab_planner, lab_tree
    planner = request.getfixturevalue("junction_planner")
    return planner, planner.tree((2.0, 2.0))


def _block_sets(library: Library, tree: PlanTree) -> list[np.ndarray]:
    rng = np.random.default_rng(7)
    sets = [np.zeros(tree.nodes, dtype=bool)]
    for _ in range(BLOCK_SETS):
        center = rng.uniform(0.3, 3.7, 2)
        sets.append(np.hypot(*(library.origin - center).T) < rng.uniform(0.2, 1.0))
    for fraction in (0.001, 0.01, 0.1):
        sets.append(rng.random(tree.nodes) < fraction)
    on_route = np.zeros(tree.nodes, dtype=bool)
    on_route[tree.path_from(int(np.flatnonzero(tree.reachable)[-1]))[1:-1]] = True
    sets.append(on_route)
    return sets


def test_repaired_tree_equals_a_fresh_dijkstra(repair_case, lab_graph, lab_library: Library) -> None:
    planner, base = repair_case
    repairer = TreeRepairer.build(planner, base)
    weight = planner.node_cost
    graph = lab_graph  # the explicit graph (a junction graph expands to it edge for edge)
    for blocked in _block_sets(lab_library, base):
        repair = repairer.repair(blocked)
        fresh = _fresh(planner, base, blocked)
        tree = repair.tree
        if tree is None:  # every goal node blocked
            assert np.all(blocked[base.goal_nodes]) and not np.any(np.isfinite(fresh))
            continue
        np.testing.assert_array_equal(np.isfinite(tree.cost_to_go), np.isfinite(fresh))
        np.testing.assert_allclose(tree.cost_to_go, fresh, rtol=COST_RTOL, atol=0.0)
        # the next pointers realise the costs through unblocked successors
        route = np.flatnonzero(np.isfinite(tree.cost_to_go) & (tree.next >= 0))
        successor = tree.next[route]
        assert not np.any(blocked[successor])
        np.testing.assert_allclose(
            tree.cost_to_go[route], weight[route] + tree.cost_to_go[successor], rtol=COST_RTOL, atol=0.0
        )
        for node, nxt in zip(route[:: max(1, route.size // 200)], successor[:: max(1, route.size // 200)]):
            assert nxt in graph.indices[graph.indptr[node] : graph.indptr[node + 1]]
        assert repair.affected >= int(np.count_nonzero(blocked & base.reachable))
        assert repair.affected <= base.nodes


def test_a_repaired_tree_survives_the_next_repairs(repair_case, lab_library: Library) -> None:
    """A repairer reuses its buffers: no repaired tree may share them (one repair after another, large and small)."""
    planner, base = repair_case
    repairer = TreeRepairer.build(planner, base)
    sets = [blocked for blocked in _block_sets(lab_library, base) if blocked.any()]
    kept = [(blocked, repairer.repair(blocked).tree) for blocked in sets]
    for blocked, tree in kept:
        if tree is not None:
            np.testing.assert_allclose(tree.cost_to_go, _fresh(planner, base, blocked), rtol=COST_RTOL, atol=0.0)


def test_unblocked_repair_is_the_base_tree_and_all_goals_blocked_is_none(repair_case) -> None:
    planner, base = repair_case
    repairer = TreeRepairer.build(planner, base)
    same = repairer.repair(np.zeros(base.nodes, dtype=bool))
    np.testing.assert_array_equal(same.tree.next, base.next)
    np.testing.assert_array_equal(same.tree.cost_to_go, base.cost_to_go)
    assert same.affected == 0
    blocked = np.zeros(base.nodes, dtype=bool)
    blocked[base.goal_nodes] = True
    assert repairer.repair(blocked).tree is None
    with pytest.raises(ValueError, match="entries"):
        repairer.repair(np.zeros(3, dtype=bool))


def test_junction_repair_affects_the_instances_whose_route_meets_a_block(
    junction_planner: Planner, lab_library: Library
) -> None:
    """On a junction graph the affected instances are those whose route (through states) meets a blocked one."""
    base = junction_planner.tree((2.0, 2.0))
    repairer = TreeRepairer.build(junction_planner, base)
    route_next = repairer.route_next
    reachable = np.flatnonzero(base.reachable)
    rng = np.random.default_rng(5)
    blocked = np.zeros(base.nodes, dtype=bool)
    blocked[rng.choice(reachable, 25, replace=False)] = True

    def meets(node: int) -> bool:
        while node >= 0:
            if blocked[node]:
                return True
            node = int(route_next[node])
        return False

    np.testing.assert_array_equal(repairer.affected(blocked), [int(k) for k in reachable if meets(int(k))])
