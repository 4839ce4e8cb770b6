"""Supervised runs on the simulated robot: the paper's point-point experiments and the run loop.

Acceptance runs on the bundled lab map (docs/method.md §10): from the four starts
to (2, 2) m at rest with the fastest-time tree, undisturbed; the same with the
tree of the plain-prepares graph (comparison mode); and with a sideways drag
mid-run. The run loop's other endings (stop, timeout, balancing, link loss)
use short runs and a scripted fake driver.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from ballbotnav.control.settings import BalancingConfig
from ballbotnav.drivers.settings import PlantConfig, ScriptedForce, SimDriverConfig
from ballbotnav.drivers.sim import SimDriver
from ballbotnav.graph.build import PolicyGraph, build_graph
from ballbotnav.graph.settings import GraphConfig
from ballbotnav.library.instances import Library
from ballbotnav.maps.occupancy import OccupancyMap
from ballbotnav.model.params import BallbotParams
from ballbotnav.planning.planner import Planner, PlanTree
from ballbotnav.policies.policy import PolicySet
from ballbotnav.policies.settings import VerificationConfig
from ballbotnav.policies.verification import verify_at_scale
from ballbotnav.runtime.driver import Driver, DriverMode, RobotState
from ballbotnav.runtime.execution import RunResult, TickRecord, execute
from ballbotnav.runtime.execution_analysis import handover_jumps
from ballbotnav.runtime.settings import ExecutionConfig, SupervisorConfig
from ballbotnav.runtime.supervisor import ARRIVAL_SPEED_M_S, Supervisor

LEAN_LIMIT_RAD = math.radians(5.0)
"""Largest body lean allowed in a run (the primitives' lean bound)."""

FEEDBACK_JUMP_RAD = math.radians(0.005)
"""Largest change of the feedback part of the lean reference across a graceful handover."""

HANDOVER_STEP_LIMIT_RAD = math.radians(0.05)
"""Issue #7: across every handover of an undisturbed run the lean reference changes by at most 0.05°."""

COMPARISON_FACTOR = 10.0
"""The plain-prepares comparison's largest handover step exceeds the graceful runs' by this factor at least."""

JUMP_SLACK_RAD = math.radians(0.01)
"""Slack when comparing a handover's change of the lean reference with the plan's own changes."""

PERIOD_S = 0.01
"""The sim driver's outer period (s)."""

TIME_TOL = 1e-9
"""Tolerance on tick times (s)."""

COST_ATOL = 1e-9
"""Tolerance between tree costs (s)."""

SPLIT_ATOL = 1e-12
"""Rounding slack (rad) of the triangle inequality raw <= feed-forward + feedback."""

DRAGGED_M = 0.2
"""How far sideways the drag must have moved the robot (m)."""

DRAG = ScriptedForce(kind="drag", start_s=3.0, duration_s=1.5, force_xy=(0.0, 40.0), ramp_s=0.2)
"""A hand pulling the robot sideways (+y) while it moves along +x from (0.5, 0.5) m, then letting go."""


def _sim(start: tuple[float, float], forces: tuple[ScriptedForce, ...] = ()) -> SimDriver:
    config = SimDriverConfig(plant=PlantConfig(forces=forces))
    return SimDriver(config=config, initial_state=np.array([*start, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]))


def _run(library: Library, tree: PlanTree, planner: Planner, start: tuple[float, float], **kwargs) -> RunResult:  # noqa: ANN003
    forces = kwargs.pop("forces", ())
    supervisor = Supervisor(library, tree, kwargs.pop("supervisor", None), lookup=planner.lookup)
    with _sim(start, forces) as driver:
        return execute(driver, supervisor, **kwargs)


@pytest.fixture(scope="module")
def point_runs(lab_library: Library, lab_tree: PlanTree, lab_planner: Planner, lab_starts: tuple) -> list[RunResult]:
    return [_run(lab_library, lab_tree, lab_planner, start) for start in lab_starts]


@pytest.fixture(scope="module")
def prepares_runs(
    lab_library: Library, lab_prepares_graph: PolicyGraph, lab_planner: Planner, lab_goal: tuple, lab_starts: tuple
) -> list[RunResult]:
    tree = Planner(lab_library, lab_prepares_graph).tree(lab_goal)
    return [_run(lab_library, tree, lab_planner, start) for start in lab_starts]


def _check_reached(result: RunResult, library: Library, tree: PlanTree) -> None:
    assert result.outcome == "reached_goal", result.message
    assert result.goals_reached == 1
    assert library.goal_domain(tree.goal_node).level(result.state[-1, :4]) <= 1.0
    assert np.max(np.hypot(result.state[:, 4], result.state[:, 5])) <= LEAN_LIMIT_RAD
    assert result.events.kind[-1] == "goal_reached" and result.events.node[-1] == tree.goal_node


def test_point_point_from_four_starts(point_runs: list[RunResult], lab_library: Library, lab_tree: PlanTree) -> None:
    for result in point_runs:
        _check_reached(result, lab_library, lab_tree)
        assert result.events.count("domain_exit") == 0 and result.events.count("balancing") == 0
        assert result.events.kind[0] == "start"
        np.testing.assert_allclose(np.diff(result.t), PERIOD_S, atol=TIME_TOL)
        assert np.all(result.policy[:-1] >= 0) and result.policy[-1] == -1  # balancing after the hold
        assert np.isnan(result.policy_time).sum() == 1


def test_arrival_is_not_padded_by_the_rest_trim(
    point_runs: list[RunResult], lab_library: Library, lab_tree: PlanTree
) -> None:
    """The goal counts as reached on entering the goal node's goal domain at rest, not after its duration."""
    rest_s = float(lab_library.duration_s[lab_tree.goal_node])
    for result in point_runs:
        into_goal = [e for e in result.events.rows() if e.kind in ("start", "handover") and e.node == lab_tree.goal_node]
        goal_start = into_goal[-1].time_s
        padded_end = goal_start - result.t[0] + rest_s  # where the old rule ended the run: the trim played out
        assert result.arrival_s <= padded_end - rest_s + PERIOD_S + TIME_TOL
        assert padded_end - result.arrival_s == pytest.approx(rest_s, abs=PERIOD_S + TIME_TOL)
        at = result.state[result.arrival_tick, :4]
        assert lab_library.goal_domain(lab_tree.goal_node).level(at) <= 1.0
        assert math.hypot(at[2], at[3]) < ARRIVAL_SPEED_M_S
        reached = result.events.of_kind("goal_reached")
        assert len(reached) == 1 and reached[0].time_s == pytest.approx(result.t[0] + result.arrival_s)
        # the hold: the goal trim keeps balancing the robot in the goal domain, at rest, to its timer's end
        hold = slice(result.arrival_tick, result.ticks - 1)
        assert np.all(result.policy[hold] == lab_tree.goal_node)
        assert result.duration_s == pytest.approx(padded_end, abs=PERIOD_S + TIME_TOL)
        held = result.state[hold, :4]
        assert max(lab_library.goal_domain(lab_tree.goal_node).level(s) for s in held) <= 1.0
        assert np.all(np.hypot(held[:, 2], held[:, 3]) < ARRIVAL_SPEED_M_S)


def test_lean_reference_is_continuous_across_handovers(point_runs: list[RunResult], lab_library: Library) -> None:
    count = 0
    for result in point_runs:
        jumps = handover_jumps(result, lab_library)
        count += len(jumps)
        assert len(jumps) == result.events.count("handover")
        # the feedback correction K (c - s) does not jump: junction states and gains agree
        assert np.all(jumps.feedback <= FEEDBACK_JUMP_RAD)
        assert np.all(jumps.raw <= jumps.feedforward + jumps.feedback + SPLIT_ATOL)
        # nor does the feed-forward: the smooth trim ends start and end every maneuver flat
        assert np.all(jumps.raw <= HANDOVER_STEP_LIMIT_RAD)
        assert np.all(jumps.raw <= jumps.within_raw_max + JUMP_SLACK_RAD)
        # nor at the arrival, the goal trim's hold going on from it
        assert np.all(result.jumps_at("goal_reached") <= HANDOVER_STEP_LIMIT_RAD)
    assert count >= 8


def test_comparison_mode_plans_on_the_plain_prepares_graph(
    prepares_runs: list[RunResult], point_runs: list[RunResult], lab_library: Library, lab_graph: PolicyGraph,
    lab_prepares_graph: PolicyGraph, lab_tree: PlanTree, lab_goal: tuple,
) -> None:
    graceful = set(map(tuple, lab_graph.edge_array().tolist()))
    plain = set(map(tuple, lab_prepares_graph.edge_array().tolist()))
    assert graceful <= plain  # gracefully prepares implies prepares
    tree = Planner(lab_library, lab_prepares_graph).tree(lab_goal)
    assert tree.relation == "prepares"
    assert np.all(tree.cost_to_go <= lab_tree.cost_to_go + COST_ATOL)  # more edges can only shorten
    for result, reference in zip(prepares_runs, point_runs):
        _check_reached(result, lab_library, tree)
        if plain == graceful:  # the default palette: goal domains sit inside the end trim's domain only
            np.testing.assert_array_equal(result.policy, reference.policy)


@pytest.fixture(scope="module")
def free_prepares_planner(free_library: Library, lab_map: OccupancyMap) -> Planner:
    return Planner(free_library, build_graph(free_library, GraphConfig(relation="prepares")), occupancy=lab_map)


@pytest.mark.slow
def test_graceful_relation_rejects_the_ungraceful_palettes_junctions(
    free_library: Library, free_policies: PolicySet, free_prepares_planner: Planner
) -> None:
    graceful = set(map(tuple, build_graph(free_library).edge_array().tolist()))
    plain = set(map(tuple, free_prepares_planner.graph.edge_array().tolist()))
    assert graceful < plain and len(graceful) < len(plain) // 10
    # only trims still join gracefully: a maneuver leans at its ends, a trim does not
    names = free_library.names
    trims = {p.name for p in free_policies.trims}
    assert {names[i] for i, _ in graceful} | {names[j] for _, j in graceful} <= trims


@pytest.mark.slow
def test_comparison_mode_shows_larger_handover_jumps(
    free_library: Library, free_prepares_planner: Planner, point_runs: list[RunResult],
    lab_library: Library, lab_goal: tuple, lab_starts: tuple,
) -> None:
    tree = free_prepares_planner.tree(lab_goal)
    graceful = max(float(handover_jumps(r, lab_library).raw.max()) for r in point_runs)
    plain = []
    for start in lab_starts:
        result = _run(free_library, tree, free_prepares_planner, start)
        _check_reached(result, free_library, tree)
        jumps = handover_jumps(result, free_library)
        plain.append(float(jumps.raw.max()))
        # the jump is the feed-forward's: the lean the maneuver plans at its start against the trim's zero
        assert np.all(jumps.feedforward >= jumps.raw - jumps.feedback - SPLIT_ATOL)
    assert graceful <= HANDOVER_STEP_LIMIT_RAD < min(plain)
    assert max(plain) >= COMPARISON_FACTOR * graceful


def test_sideways_drag_exits_switches_and_still_reaches_the_goal(
    lab_library: Library, lab_tree: PlanTree, lab_planner: Planner
) -> None:
    result = _run(lab_library, lab_tree, lab_planner, (0.5, 0.5), forces=(DRAG,))
    assert result.outcome == "reached_goal", result.message
    assert lab_library.goal_domain(lab_tree.goal_node).level(result.state[-1, :4]) <= 1.0
    exits = result.events.of_kind("domain_exit")
    switches = result.events.of_kind("switch")
    assert exits and switches
    assert DRAG.start_s <= exits[0].time_s <= DRAG.start_s + DRAG.duration_s
    assert exits[0].time_s < switches[0].time_s or exits[0].time_s == switches[0].time_s
    assert np.max(result.state[:, 1]) > 0.5 + DRAGGED_M  # it really was dragged sideways
    assert result.events.count("balancing") == result.events.count("resume")  # balanced, then picked up again
    # every switch started a node whose start domain held the state at that tick
    for event in switches:
        tick = int(np.searchsorted(result.t, event.time_s))
        assert lab_library.start_domain(event.node).level(result.state[tick, :4]) <= 1.0


def test_ticks_stream_to_the_sink(lab_library: Library, lab_tree: PlanTree, lab_planner: Planner) -> None:
    records: list[TickRecord] = []
    result = _run(lab_library, lab_tree, lab_planner, (3.0, 3.0), on_tick=records.append)
    assert len(records) == result.ticks
    assert [r.index for r in records] == list(range(result.ticks))
    np.testing.assert_array_equal(np.array([r.state for r in records]), result.state)
    np.testing.assert_array_equal(np.array([r.lean_reference for r in records]), result.lean_ref)
    np.testing.assert_array_equal([r.policy for r in records], result.policy)
    streamed = [e for r in records for e in r.events]
    assert [e.kind for e in streamed] == list(result.events.kind)


def test_stop_request_stops_and_leaves_the_robot_stopped(
    lab_library: Library, lab_tree: PlanTree, lab_planner: Planner
) -> None:
    ticks = iter(range(10_000))
    supervisor = Supervisor(lab_library, lab_tree, lookup=lab_planner.lookup)
    with _sim((0.5, 0.5)) as driver:
        result = execute(driver, supervisor, stop=lambda: next(ticks) >= 50)
        assert driver.read_state().mode is DriverMode.STOP
    assert result.outcome == "stopped" and "stop requested" in result.message
    assert result.ticks == 51 and result.events.kind[-1] == "stopped"


def test_stop_during_the_hold_keeps_the_goal_reached(
    lab_library: Library, lab_tree: PlanTree, lab_planner: Planner
) -> None:
    arrived: list[float] = []

    def watch(tick: TickRecord) -> None:
        arrived.extend(e.time_s for e in tick.events if e.kind == "goal_reached")

    supervisor = Supervisor(lab_library, lab_tree, lookup=lab_planner.lookup)
    with _sim((3.0, 3.0)) as driver:
        result = execute(driver, supervisor, stop=lambda: bool(arrived), on_tick=watch)
        assert driver.read_state().mode is DriverMode.STOP
    assert result.outcome == "reached_goal" and "stop requested during the hold" in result.message
    assert result.ticks == result.arrival_tick + 2  # the arrival tick and the one that polled the stop
    assert result.events.count("stopped") == 0


def test_timeout(lab_library: Library, lab_tree: PlanTree, lab_planner: Planner) -> None:
    result = _run(lab_library, lab_tree, lab_planner, (0.5, 0.5), config=ExecutionConfig(timeout_s=1.0))
    assert result.outcome == "timeout" and result.events.kind[-1] == "timeout"
    assert result.duration_s == pytest.approx(1.0, abs=PERIOD_S + TIME_TOL)


@pytest.mark.parametrize("resume", [True, False])
def test_balancing_outcome(lab_library: Library, lab_tree: PlanTree, lab_planner: Planner, resume: bool) -> None:
    result = _run(
        lab_library, lab_tree, lab_planner, (1.75, 0.5),
        supervisor=SupervisorConfig(resume_from_balancing=resume), config=ExecutionConfig(balancing_timeout_s=0.5),
    )
    assert result.outcome == "balancing"
    assert result.events.kind[0] == "balancing"
    assert np.all(result.policy == -1) and np.all(result.lean_ref == 0.0)
    assert result.duration_s == pytest.approx(0.5 if resume else 0.0, abs=PERIOD_S + TIME_TOL)


class _LinkDropper(Driver):
    """A fake robot at rest in NAVIGATE whose link drops after some ticks."""

    def __init__(self, position: np.ndarray, drop_after: int) -> None:
        self.position = position
        self.drop_after = drop_after
        self.ticks = 0
        self.mode = DriverMode.BALANCE
        self.sent: list[np.ndarray] = []

    @property
    def period_s(self) -> float:
        return 0.01

    def read_state(self) -> RobotState:
        return RobotState(self.ticks * 0.01, self.position, np.zeros(4), self.mode, link_ok=self.ticks < self.drop_after)

    def send_lean_reference(self, lean: np.ndarray) -> None:
        self.sent.append(np.asarray(lean))

    def set_mode(self, mode: DriverMode) -> bool:
        self.mode = mode
        return True

    def wait_next_tick(self) -> RobotState:
        self.ticks += 1
        return self.read_state()

    def close(self) -> None:
        pass


def test_link_loss_stops_the_run(lab_library: Library, lab_tree: PlanTree, lab_planner: Planner) -> None:
    driver = _LinkDropper(np.array([3.0, 3.0, 0.0, 0.0]), drop_after=5)
    result = execute(driver, Supervisor(lab_library, lab_tree, lookup=lab_planner.lookup))
    assert result.outcome == "stopped" and "link to the robot was lost" in result.message
    assert result.ticks == 6 and len(driver.sent) == 5
    assert result.policy[-1] == -1


def test_run_result_validation(point_runs: list[RunResult]) -> None:
    result = point_runs[0]
    with pytest.raises(ValueError, match="outcome"):
        dataclasses.replace(result, outcome="crashed")
    with pytest.raises(ValueError, match="lean_ref must have shape"):
        dataclasses.replace(result, lean_ref=result.lean_ref[:-1])
    assert not result.state.flags.writeable
    rows = result.events.rows()
    assert len(rows) == len(result.events) and rows[0].kind == "start"


@pytest.mark.slow
def test_lab_scale_verifies(point_runs: list[RunResult], lab_library: Library) -> None:
    """The palette policies the lab runs use pass verification at the lab scale (default sampling)."""
    used = sorted({lab_library.palette[int(lab_library.policy[k])] for r in point_runs for k in np.unique(r.policy)})
    policies = lab_library.policies.subset(used)
    reports = verify_at_scale(policies, VerificationConfig(workers=1), BallbotParams(), BalancingConfig())
    failing = [r.summary() for r in reports if not r.passed]
    assert not failing, failing


def test_frozen_heap_keeps_set_up_objects_out_of_collections_and_restores() -> None:
    import gc

    from ballbotnav.runtime.execution import frozen_heap

    before = gc.get_freeze_count()
    with pytest.raises(RuntimeError), frozen_heap():
        assert gc.get_freeze_count() > before  # what was alive is now in the permanent generation
        raise RuntimeError("the loop failed")
    assert gc.get_freeze_count() == 0


SHOVE = ScriptedForce(kind="push", start_s=1.0, duration_s=0.3, force_xy=(0.0, 400.0))
"""A shove far beyond what the balancing controller can absorb."""


def test_a_lean_beyond_the_plant_limit_is_a_fall(
    lab_library: Library, lab_tree: PlanTree, lab_planner: Planner
) -> None:
    limit = BallbotParams().balancing_lean_limit_rad
    result = _run(lab_library, lab_tree, lab_planner, (0.5, 0.5), forces=(SHOVE,), fall_lean_rad=limit)
    assert result.outcome == "fell" and not result.success
    assert "fell" in result.message and "limit" in result.message
    assert result.events.count("fell") == 1
    lean = np.hypot(result.state[:, 4], result.state[:, 5])
    assert lean[-1] > limit and np.all(lean[:-1] <= limit)  # the run ends at the first tick beyond the limit
    assert result.t[-1] < SHOVE.start_s + SHOVE.duration_s + 1.0
