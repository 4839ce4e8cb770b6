"""The hybrid supervisor as a pure state machine, driven by scripted states (no simulator).

An *ideal robot* follows the active policy's nominal trajectory exactly; the
tests then disturb that sequence of states (teleport it into another start
domain, out of every domain, just outside a goal domain) and check the
events and outputs against the rules in the supervisor's docstring.
"""

from __future__ import annotations

import numpy as np
import pytest

from ballbotnav.library.instances import Library
from ballbotnav.planning.planner import Planner, PlanTree, as_goal_state
from ballbotnav.runtime.driver import DriverMode, RobotState
from ballbotnav.runtime.settings import SupervisorConfig
from ballbotnav.runtime.supervisor import NO_NODE, Status, Supervisor, SupervisorOutput

DT = 0.01
"""Tick period of the scripted runs (s)."""

TIME_TOL = 1e-9
"""Tolerance on event times (s)."""

LEAN_ATOL = 1e-12
"""Tolerance (rad) between the supervisor's lean reference and the policy law evaluated directly."""

NOWHERE = np.array([1.75, 0.5, 0.0, 0.0])
"""A free rest state between grid points: in no start domain of the lab library."""


def _next_state(sup: Supervisor, out: SupervisorOutput, state: np.ndarray) -> np.ndarray:
    """The ideal robot: the active policy's centre one tick later (stays put without a policy)."""
    if out.node < 0:
        return state
    policy = sup.policy(out.node)
    return policy.sample(min(out.policy_time_s + DT, policy.duration_s)).center[0]


def _run(sup: Supervisor, state: np.ndarray, t0: float = 0.0, ticks: int = 6000,
         disturb=None) -> tuple[list[SupervisorOutput], np.ndarray, float]:  # noqa: ANN001
    outputs = []
    t = t0
    for i in range(ticks):
        if disturb is not None:
            state = disturb(i, t, state)
        out = sup.step(t, state)
        outputs.append(out)
        if out.reached_goal:
            break
        state = _next_state(sup, out, state)
        t += DT
    return outputs, state, t


def _events(outputs: list[SupervisorOutput]) -> list:
    return [e for out in outputs for e in out.events]


def test_ideal_run_follows_the_tree_with_handovers_on_schedule(
    lab_library: Library, lab_tree: PlanTree, lab_planner: Planner, lab_starts: tuple
) -> None:
    for start in lab_starts:
        sup = Supervisor(lab_library, lab_tree, lookup=lab_planner.lookup)
        outputs, state, _ = _run(sup, as_goal_state(start))
        events = _events(outputs)
        kinds = [e.kind for e in events]
        path = lab_tree.path_from(lab_tree.best(lab_planner.start_nodes(start)))
        assert kinds == ["start"] + ["handover"] * (len(path) - 1) + ["goal_reached"]
        assert [e.node for e in events[:-1]] == path.tolist()
        ends = np.cumsum(lab_library.duration_s[path])
        # each handover comes on the first tick at or after the previous policy's end
        for event, end in zip(events[1:-1], ends):
            assert end - TIME_TOL <= event.time_s < end + DT + TIME_TOL
        # the ideal robot arrives at rest in the goal node's goal domain as the goal node starts: the
        # goal is reached then, not after the rest trim's duration
        assert events[-1].time_s == pytest.approx(events[-2].time_s, abs=TIME_TOL)
        assert events[-1].time_s < ends[-1] - lab_library.duration_s[path[-1]] + DT
        assert "arrived at rest" in events[-1].reason
        assert outputs[-1].reached_goal and outputs[-1].status is Status.AT_GOAL
        assert lab_library.goal_domain(lab_tree.goal_node).level(state) <= 1.0
        # the hold: the goal trim keeps running to the end of its timer, then the robot balances
        assert outputs[-1].mode is DriverMode.NAVIGATE and outputs[-1].node == lab_tree.goal_node
        assert sup.holding
        t_hold, held = outputs[-1].time_s, state
        while sup.holding:
            t_hold += DT
            out = sup.step(t_hold, held)
            assert out.events == () and not out.reached_goal
            held = _next_state(sup, out, held) if out.node >= 0 else held
        assert out.mode is DriverMode.BALANCE and out.node == NO_NODE
        assert t_hold == pytest.approx(events[-1].time_s + lab_library.duration_s[path[-1]], abs=DT + TIME_TOL)
        running = [o for o in outputs[:-1]]
        assert all(o.mode is DriverMode.NAVIGATE and o.node >= 0 for o in running)
        # the lean reference is the active policy's tracking law
        probe = running[len(running) // 2]
        policy = sup.policy(probe.node)
        expected = policy.lean_reference(probe.policy_time_s, policy.sample(probe.policy_time_s).center[0])
        np.testing.assert_allclose(probe.lean_reference, expected, atol=LEAN_ATOL)
        after = sup.step(t_hold + DT, held)
        assert after.events == () and after.status is Status.AT_GOAL and after.node == NO_NODE


def test_a_push_during_the_hold_is_a_domain_exit(
    lab_library: Library, lab_tree: PlanTree, lab_planner: Planner
) -> None:
    sup = Supervisor(lab_library, lab_tree, lookup=lab_planner.lookup)
    outputs, state, _ = _run(sup, as_goal_state((3.0, 3.0)))
    assert outputs[-1].reached_goal and sup.holding
    t = outputs[-1].time_s + DT
    out = sup.step(t, state)
    assert out.mode is DriverMode.NAVIGATE and out.events == ()
    out = sup.step(t + DT, NOWHERE)  # pushed out of the goal trim's D'(t), into no start domain
    assert [e.kind for e in out.events] == ["domain_exit", "balancing"]
    assert "during the hold" in out.events[0].reason and not sup.holding
    assert out.mode is DriverMode.BALANCE and out.status is Status.BALANCING and not out.reached_goal
    out = sup.step(t + 2 * DT, as_goal_state((3.0, 3.0)))  # put down elsewhere: it heads for the goal again
    assert [e.kind for e in out.events] == ["resume"] and out.status is Status.RUNNING


def test_domain_exit_switches_to_the_best_containing_node(
    lab_library: Library, lab_tree: PlanTree, lab_planner: Planner
) -> None:
    sup = Supervisor(lab_library, lab_tree, lookup=lab_planner.lookup)
    target = np.array([3.0, 3.0, 0.0, 0.0])  # a reachable rest state elsewhere

    def teleport(i: int, t: float, state: np.ndarray) -> np.ndarray:
        return target if i == 150 else state

    outputs, state, _ = _run(sup, as_goal_state((0.5, 0.5)), disturb=teleport)
    events = _events(outputs)
    kinds = [e.kind for e in events]
    exit_index = kinds.index("domain_exit")
    assert kinds[exit_index + 1] == "switch"
    assert events[exit_index].time_s == pytest.approx(150 * DT)
    assert "left D'(t)" in events[exit_index].reason
    # the brute-force best: lowest cost-to-go among every start domain containing the state
    error = target - lab_library.start_center
    inside = np.flatnonzero(np.einsum("ni,nij,nj->n", error, lab_library.start_shapes(), error) <= 1.0)
    assert events[exit_index + 1].node == lab_tree.best(inside)
    assert kinds[-1] == "goal_reached"
    assert lab_library.goal_domain(lab_tree.goal_node).level(state) <= 1.0


@pytest.mark.parametrize("resume", [True, False])
def test_no_start_domain_means_balancing_then_resume(
    lab_library: Library, lab_tree: PlanTree, lab_planner: Planner, resume: bool
) -> None:
    sup = Supervisor(lab_library, lab_tree, SupervisorConfig(resume_from_balancing=resume), lookup=lab_planner.lookup)
    out = sup.step(0.0, as_goal_state((0.5, 0.5)))
    assert out.events[0].kind == "start"
    out = sup.step(DT, NOWHERE)
    assert [e.kind for e in out.events] == ["domain_exit", "balancing"]
    assert out.mode is DriverMode.BALANCE and out.node == NO_NODE and out.status is Status.BALANCING
    np.testing.assert_array_equal(out.lean_reference, 0.0)
    assert np.isnan(out.policy_time_s)
    again = sup.step(2 * DT, NOWHERE)
    assert again.events == () and again.status is Status.BALANCING
    back = sup.step(3 * DT, as_goal_state((3.0, 3.0)))
    if resume:
        assert [e.kind for e in back.events] == ["resume"] and back.mode is DriverMode.NAVIGATE
        assert back.policy_time_s == 0.0
    else:
        assert back.events == () and back.status is Status.BALANCING


def test_initial_state_in_no_start_domain_balances(lab_library: Library, lab_tree: PlanTree) -> None:
    sup = Supervisor(lab_library, lab_tree)
    out = sup.step(0.0, RobotState(0.0, NOWHERE, np.zeros(4), DriverMode.BALANCE))
    assert [e.kind for e in out.events] == ["balancing"]
    assert "initial state is in no start domain" in out.events[0].reason


def test_goal_domain_wait_times_out_into_a_switch(
    lab_library: Library, lab_tree: PlanTree, lab_planner: Planner
) -> None:
    config = SupervisorConfig(goal_wait_s=0.3)
    sup = Supervisor(lab_library, lab_tree, config, lookup=lab_planner.lookup)
    out = sup.step(0.0, as_goal_state((3.0, 3.0)))
    node = out.node
    policy = sup.policy(node)
    end = policy.end_state
    # just outside the goal domain G (0.095 m along x at zero velocity error) but inside D'(t_f) (0.124 m)
    held = end + np.array([0.11, 0.0, 0.0, 0.0])
    assert policy.goal_domain.level(held) > 1.0 and policy.levels(policy.duration_s, held, outer=True)[0] < 1.0
    t = policy.duration_s
    events = []
    while t < policy.duration_s + 0.5:
        events += list(sup.step(t, held).events)
        t += DT
    exits = [e for e in events if e.kind == "domain_exit"]
    assert exits and "not reached 0.3 s after its timer ran out" in exits[0].reason
    assert exits[0].time_s > policy.duration_s + config.goal_wait_s - TIME_TOL


def test_late_handover_restarts_the_timer(lab_library: Library, lab_planner: Planner) -> None:
    far = lab_planner.tree((0.5, 0.5))  # from (3, 3) the first move is not followed by the goal node
    sup = Supervisor(lab_library, far, lookup=lab_planner.lookup)
    first = sup.step(0.0, as_goal_state((3.0, 3.0))).node
    assert not far.is_goal(int(far.next[first]))
    policy = sup.policy(first)
    late = policy.duration_s + 0.2
    sup.step(policy.duration_s, policy.end_state + np.array([0.11, 0.0, 0.0, 0.0]))
    out = sup.step(late, policy.end_state)
    assert [e.kind for e in out.events] == ["handover"]
    assert out.policy_time_s == pytest.approx(0.0, abs=TIME_TOL)
    on_time = Supervisor(lab_library, far, lookup=lab_planner.lookup)
    on_time.step(0.0, as_goal_state((3.0, 3.0)))
    out = on_time.step(policy.duration_s + 0.004, policy.end_state)
    assert out.policy_time_s == pytest.approx(0.004, abs=TIME_TOL)  # nominal schedule kept


def test_retarget_at_the_goal_hands_over_along_the_new_tree(
    lab_library: Library, lab_tree: PlanTree, lab_planner: Planner
) -> None:
    sup = Supervisor(lab_library, lab_tree, lookup=lab_planner.lookup)
    outputs, state, t = _run(sup, as_goal_state((3.0, 3.0)))
    assert outputs[-1].reached_goal
    second = lab_planner.tree((0.5, 0.5))
    out = sup.retarget(second, outputs[-1].time_s, state)
    assert [e.kind for e in out.events] == ["handover"]
    assert out.node == second.next[lab_tree.goal_node]
    assert out.mode is DriverMode.NAVIGATE
    outputs, state, _ = _run(sup, _next_state(sup, out, state), t0=outputs[-1].time_s + DT)
    assert outputs[-1].reached_goal
    assert lab_library.goal_domain(second.goal_node).level(state) <= 1.0
    same = sup.retarget(second, outputs[-1].time_s, state)
    assert same.reached_goal and [e.kind for e in same.events] == ["goal_reached"]


def test_inputs_are_checked(lab_library: Library, lab_tree: PlanTree, lab_planner: Planner) -> None:
    sup = Supervisor(lab_library, lab_tree, lookup=lab_planner.lookup)
    full = np.concatenate([as_goal_state((3.0, 3.0)), np.zeros(4)])
    assert sup.step(0.0, full).node >= 0
    with pytest.raises(ValueError, match="state must be"):
        sup.step(DT, np.zeros(3))
    small = Planner(lab_library, lab_planner.graph).tree((2.0, 2.0))
    sup.reset(small)
    assert sup.status is Status.IDLE and sup.node == NO_NODE
