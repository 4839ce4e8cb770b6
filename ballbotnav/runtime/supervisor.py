"""The hybrid supervisor (docs/method.md §10): a pure state machine over a plan tree.

Each tick the caller hands :meth:`Supervisor.step` the robot's clock and its
measured state; the supervisor answers with a lean reference, the driver mode
it wants and the events of the tick. It does no I/O and never sleeps, so it
runs the same against the simulator, the serial link or a test's scripted
states (:mod:`ballbotnav.runtime.execution` connects it to a driver).

Rules
-----
* **Timer.** The active policy ``k`` started at ``t0`` runs on its own clock
  ``τ = t - t0``; its lean reference is its tracking law
  ``lean(τ) + K(τ) (c(τ) - s)`` (the policy holds its end values for ``τ > t_f``).
* **Start.** A policy starts only when the state is in its start domain ``S``.
* **Handover.** A policy ends when ``τ >= t_f`` *and* the state is in its goal
  domain ``G``; the tree's next node then starts (``G ⊂ S`` makes its start
  condition hold). Its timer starts at the nominal end ``t0 + t_f`` when the
  handover comes within ``schedule_window_s`` of it, so planned trajectories
  join without a phase shift; a late handover starts at the current time.
* **Domain exit.** Every tick checks ``s ∈ D'(τ)``; on an exit (or when the
  goal domain has not been reached ``goal_wait_s`` after the timer ran out)
  the supervisor switches, discretely, to the node of lowest cost-to-go whose
  start domain contains the state — found through the library's start-domain
  index (:class:`~ballbotnav.planning.start_lookup.StartLookup`), not by
  a scan. The tree already holds that node's path: no replanning.
* **Balancing.** If no start domain that can reach the goal contains the state,
  the supervisor asks for BALANCE mode (zero lean reference; the robot holds
  its position). *Choice:* with ``resume_from_balancing`` (the default) it
  keeps looking every tick and resumes as soon as some such start domain
  contains the state again — a robot that was dragged off its funnel and let
  go picks its task up again once it settles near the library's trims; with
  it off, balancing ends the task, as in the paper. The execution layer
  decides how long to wait (:class:`~ballbotnav.runtime.settings.ExecutionConfig`).
* **Goal.** A goal node (a trim of the tree's goal set) reaches the goal
  when the state is in its goal domain and, for a goal at rest, as soon as
  that holds with the robot at rest (speed below :data:`ARRIVAL_SPEED_M_S`):
  the *arrival*, at any time of the trim's timer, usually on the tick it
  starts. The rest trim's duration is not played out first, so an arrival is
  not padded by it. A goal with a velocity (a moving trim, as in
  surveillance loops) is reached as before, when its timer has run out with
  the state in its goal domain. Either way the supervisor reports
  ``reached_goal`` (status AT_GOAL). *Hold:* after an arrival the rest trim
  keeps running to the end of its timer — its tracking law balances the
  robot at the goal, so the lean reference stays as smooth as at any
  handover — and then the supervisor asks for BALANCE. A state that leaves
  the trim's D'(τ) during the hold ends it as any domain exit does: a switch
  to the best node whose switch region holds the state (which may arrive
  again), else an approach move or balancing. A task with further goals
  calls :meth:`Supervisor.retarget`
  with the next tree in the same tick, which hands over from the goal node
  along the new tree as an ordinary handover (its timer starts at the
  arrival, or at the goal node's nominal end when the goal node ran out its
  timer).

* **Final approach.** A goal at rest that no goal domain holds (next to an
  obstacle, or off the lattice: see
  :meth:`~ballbotnav.planning.planner.Planner.goal_set`) has as goal set the
  rest nodes a short straight move away. On arrival at one of them the
  supervisor makes that move, slowly, as an approach move (status
  APPROACHING, checked by the execution layer's guard like any other), and
  reports ``reached_goal`` once the robot is at rest within
  :data:`FINAL_ARRIVAL_M` of the goal after the move's timer; it then asks
  for BALANCE, which holds the robot there. A move that does not arrive within
  the approach's ``settle_s`` ends in a search, as any approach move does
  (which, from rest in a goal node's goal domain, makes the move again); a
  refused move (an obstacle in the way, or approach moves off) leaves the
  robot balancing and the goal not reached.

Every change is an :class:`Event` with time, kind, node and a reason.

Comparison mode
---------------
To compare graceful with plain sequential composition, plan the tree on the
graph built with ``GraphConfig(relation="prepares")`` (``G1 ⊂ S2`` only) and
run the same supervisor on it; nothing else changes. With the default palette
both graphs are equal (a goal domain lies strictly inside its end trim's
domain and in no other trim's), so the runs are identical;
:func:`~ballbotnav.runtime.execution_analysis.handover_jumps` measures the
difference for palettes where they are not.
"""

from __future__ import annotations

import dataclasses
import enum
from collections.abc import Callable
from typing import Literal, get_args

import numpy as np
from numpy.typing import ArrayLike

from ballbotnav.library.instances import Library
from ballbotnav.planning.approach import Approach, ApproachMove
from ballbotnav.planning.planner import PlanTree, final_approach_m
from ballbotnav.planning.start_lookup import StartLookup
from ballbotnav.policies.composition import JUNCTION_COLUMNS
from ballbotnav.policies.policy import Policy
from ballbotnav.runtime.driver import DriverMode, RobotState
from ballbotnav.runtime.settings import SupervisorConfig
from ballbotnav.types import FloatArray, PositionState

_SHAPE_COLUMNS = slice(JUNCTION_COLUMNS.index("roll"), JUNCTION_COLUMNS.index("pitch_rate") + 1)
"""Columns of a junction vector that hold the shape state (roll, pitch and their rates)."""

EventKind = Literal[
    "start", "handover", "domain_exit", "switch", "balancing", "resume", "goal_reached",
    "replan", "stopped", "timeout", "fell", "approach", "blocked", "obstacle", "repair",
]
"""Kinds of logged events; ``stopped``, ``timeout``, ``fell``, ``obstacle`` and ``repair`` are added by the execution layer."""

EVENT_KINDS: tuple[str, ...] = get_args(EventKind)
"""Every event kind, in the order of :data:`EventKind`."""

TIME_EPS_S = 1e-9
"""A timer within this of its duration has run out."""

NO_NODE = -1
"""Node id meaning "no policy" (balancing, idle or at the goal)."""

ARRIVAL_SPEED_M_S = 0.02
"""At rest, for an arrival: a goal node whose goal-domain centre moves slower than this is a rest goal,
and the robot has arrived there once its state is in the goal domain and its speed is below this (m/s)."""

FINAL_ARRIVAL_M = 0.02
"""A final approach move has arrived when, after its timer, the robot is at rest this near the goal (m)."""


class Status(enum.Enum):
    """What the supervisor is doing."""

    IDLE = "idle"
    """No tick yet."""
    RUNNING = "running"
    """A policy is active."""
    BALANCING = "balancing"
    """No start domain contains the state; the robot balances."""
    AT_GOAL = "at_goal"
    """The goal is reached: the state arrived at rest in a rest goal node's goal domain (the goal trim then
    holds the robot there until its timer runs out: :attr:`Supervisor.holding`), or a moving goal node
    ended inside its goal domain."""
    APPROACHING = "approaching"
    """No switch region holds the state; an approach move takes the robot to one. Or the final approach move
    takes it from a goal node to a goal that no goal domain holds."""


@dataclasses.dataclass(frozen=True)
class Event:
    """One logged change of the supervisor or the task.

    Attributes
    ----------
    time_s : float
        Robot clock (s).
    kind : str
        One of :data:`EVENT_KINDS`.
    node : int
        The node concerned (the one started, left or reached); -1 for none.
    reason : str
        One line saying why.
    """

    time_s: float
    kind: EventKind
    node: int
    reason: str


@dataclasses.dataclass(frozen=True, eq=False)
class SupervisorOutput:
    """What the supervisor answers in one tick.

    Attributes
    ----------
    time_s : float
        The tick's robot time (s).
    lean_reference : ndarray (2,)
        ``[roll, pitch]`` (rad) to send while in NAVIGATE; zero otherwise.
    mode : DriverMode
        NAVIGATE while a policy runs (the goal trim's hold after an arrival included), BALANCE otherwise.
    node : int
        The active node (during the hold: the goal node), -1 when none.
    policy_time_s : float
        The active node's timer ``τ`` (s), NaN when none.
    events : tuple[Event, ...]
        What happened in this tick, in order.
    reached_goal : bool
        The goal was reached in this tick (the arrival: see the module docstring).
    status : Status
        The supervisor's status after the tick.
    """

    time_s: float
    lean_reference: FloatArray
    mode: DriverMode
    node: int
    policy_time_s: float
    events: tuple[Event, ...]
    reached_goal: bool
    status: Status


def _position(state: RobotState | ArrayLike) -> PositionState:
    if isinstance(state, RobotState):
        return state.position
    s = np.asarray(state, dtype=float).reshape(-1)
    if s.size not in (4, 8):
        raise ValueError(f"state must be a RobotState, a (4,) position state or an (8,) full state, got {s.size}")
    return s[:4]


def _shape(state: RobotState | ArrayLike) -> FloatArray | None:
    """The measured shape state, or None when only a position state was given."""
    if isinstance(state, RobotState):
        return np.asarray(state.shape, dtype=float)
    s = np.asarray(state, dtype=float).reshape(-1)
    return s[4:] if s.size == 8 else None


class Supervisor:
    """The hybrid supervisor over one library and plan tree (see the module docstring).

    Parameters
    ----------
    library
        The library the tree's nodes index.
    tree
        The plan tree to follow.
    config
        Supervisor settings (defaults if None).
    lookup
        The library's start-domain index (built here if None; pass one to
        share it with a :class:`~ballbotnav.planning.planner.Planner`).
    approach
        Approach moves on the task's map (None: balance in place when no
        switch region holds the state).

    Notes
    -----
    The object holds the state machine's state (it is the one mutable part of
    the navigation layer); placed policies are built on demand and cached.
    """

    def __init__(
        self,
        library: Library,
        tree: PlanTree,
        config: SupervisorConfig | None = None,
        *,
        lookup: StartLookup | None = None,
        approach: Approach | None = None,
    ) -> None:
        if tree.nodes != len(library):
            raise ValueError(f"tree has {tree.nodes} nodes but the library has {len(library)} instances")
        self.library = library
        self.config = config or SupervisorConfig()
        self.lookup = lookup if lookup is not None else StartLookup.build(library)
        self.approach = approach if self.config.approach.enabled else None
        if self.approach is not None:  # a shared Approach may still avoid the last run's obstacles
            self.approach.avoid((), 0.0)
        self._region = library.policies.switch_region if self.config.switch_gate == "region" else None
        self._tree = tree
        self._status = Status.IDLE
        self._node = NO_NODE
        self._t0 = 0.0
        self._end_s = 0.0
        self._holding = False
        self._move: ApproachMove | None = None
        self._final = False  # the approach move under way is the final one, from a goal node to the goal
        self._shape: FloatArray | None = None
        self._policies: dict[int, Policy] = {}
        self._blocked_all = False  # obstacles block every goal node: nothing may start
        self.approach_guard: Callable[[ApproachMove, float], bool] | None = None
        """Set by the execution layer: False refuses an approach move (e.g. one that would cross an obstacle)."""

    # ------------------------------------------------------------------ read-only view
    @property
    def tree(self) -> PlanTree:
        """The tree being followed."""
        return self._tree

    @property
    def status(self) -> Status:
        """The current status."""
        return self._status

    @property
    def node(self) -> int:
        """The active node (at the goal: the goal node), -1 when none."""
        return self._node

    def policy(self, node: int) -> Policy:
        """The placed policy of ``node`` (cached)."""
        node = int(node)
        found = self._policies.get(node)
        if found is None:
            found = self.library.instance(node)
            self._policies[node] = found
        return found

    def reset(self, tree: PlanTree | None = None) -> None:
        """Forget the task's progress (back to IDLE), optionally with a new tree."""
        if tree is not None:
            if tree.nodes != len(self.library):
                raise ValueError(f"tree has {tree.nodes} nodes but the library has {len(self.library)} instances")
            self._tree = tree
        self._status = Status.IDLE
        self._node = NO_NODE
        self._t0 = 0.0
        self._end_s = 0.0
        self._holding = False
        self._move = None
        self._final = False

    @property
    def holding(self) -> bool:
        """At the goal, the goal trim still holds the robot there (its timer has not run out)."""
        return self._status is Status.AT_GOAL and self._holding

    # ------------------------------------------------------------------ ticks
    def step(self, time_s: float, state: RobotState | ArrayLike) -> SupervisorOutput:
        """Advance the state machine by one tick.

        Parameters
        ----------
        time_s
            The robot's clock (s); must not decrease.
        state
            The measured state: a :class:`~ballbotnav.runtime.driver.RobotState`,
            a (4,) position state or an (8,) full state.

        Returns
        -------
        SupervisorOutput
        """
        t = float(time_s)
        s = _position(state)
        self._shape = _shape(state)
        events: list[Event] = []
        reached = False
        if self._status is Status.IDLE:
            self._search(t, s, events, "initial state")
        elif self._status is Status.RUNNING:
            reached = self._run(t, s, events)
        elif self._status is Status.APPROACHING:
            reached = self._approach_tick(t, s, events)
        elif self._status is Status.BALANCING and self.config.resume_from_balancing:
            self._search(t, s, events, "state while balancing")
        elif self._status is Status.AT_GOAL and self._holding:
            self._hold(t, s, events)
        if not reached and self._status is Status.RUNNING and self._arrived(s):  # a goal node started this tick
            reached = self._arrive(t, s, events)
        return self._output(t, s, events, reached)

    def retarget(self, tree: PlanTree, time_s: float, state: RobotState | ArrayLike) -> SupervisorOutput:
        """Follow a new tree (a new goal) from now on and re-answer the current tick.

        At the goal of the old tree the goal node hands over along the new
        tree exactly as in an ordinary handover (nominal schedule). A running
        policy finishes and then follows the new tree. While balancing, the
        new tree is searched at once.

        Returns
        -------
        SupervisorOutput
            The answer for this tick (replacing the one :meth:`step` gave).
        """
        if tree.nodes != len(self.library):
            raise ValueError(f"tree has {tree.nodes} nodes but the library has {len(self.library)} instances")
        t = float(time_s)
        s = _position(state)
        self._shape = _shape(state)
        self._tree = tree
        events: list[Event] = []
        reached = False
        if self._status is Status.AT_GOAL:
            node = self._node
            if tree.is_goal(node) and self._holds_goal(node, s):
                events.append(Event(t, "goal_reached", node, "the new goal node is the node just completed"))
                reached = True
            elif tree.is_goal(node):  # after a final approach the robot is not at the node; or the new goal needs one
                self._holding = False
                self._search(t, s, events, "state at the last goal")
            else:
                self._holding = False
                self._status = Status.RUNNING
                reached = self._complete(t, s, events, self._end_s)
        elif self._status in (Status.BALANCING, Status.APPROACHING):
            self._search(t, s, events, "state while balancing")
        elif self._status is Status.IDLE:
            self._search(t, s, events, "initial state")
        if not reached and self._status is Status.RUNNING and self._arrived(s):
            reached = self._arrive(t, s, events)
        return self._output(t, s, events, reached)

    def follow_repaired(
        self, tree: PlanTree | None, time_s: float, state: RobotState | ArrayLike, reason: str
    ) -> SupervisorOutput:
        """Follow a repaired tree (obstacles, :mod:`ballbotnav.planning.repair`) from now on.

        ``tree`` is the base tree with the blocked nodes removed (their
        cost-to-go is inf), or None when no goal node is free. A running
        policy that the repair blocked is left at once — a ``blocked`` event
        and a switch to the best free node whose switch region holds the
        state, else balancing — instead of being played out into the
        obstacle; one that is still free finishes and then follows the new
        tree. While balancing or approaching, the new tree is searched at once,
        so the task resumes as soon as a route reappears.
        """
        if tree is not None and tree.nodes != len(self.library):
            raise ValueError(f"tree has {tree.nodes} nodes but the library has {len(self.library)} instances")
        t = float(time_s)
        s = _position(state)
        self._shape = _shape(state)
        self._blocked_all = tree is None
        if tree is not None:
            self._tree = tree
        events: list[Event] = []
        free = tree is not None and bool(np.isfinite(tree.cost_to_go[self._node])) if self._node >= 0 else True
        if self._status is Status.RUNNING and not free:
            events.append(Event(t, "blocked", self._node, f"{self._describe(self._node)}: {reason}"))
            self._search(t, s, events, "state where the active policy was blocked")
        elif self._status is Status.APPROACHING and self._move is not None and (
            self.approach_guard is None or self.approach_guard(self._move, t)
        ):
            pass  # the move under way stays clear: keep it (a search at its end, or earlier if a node can take over)
        elif self._status in (Status.BALANCING, Status.APPROACHING):
            self._search(t, s, events, "state while balancing")
        return self._output(t, s, events, False)

    def evade(self, move: ApproachMove, time_s: float, state: RobotState | ArrayLike, reason: str) -> SupervisorOutput:
        """Make ``move`` now, to get out of an obstacle's way (an approach move that ends at a rest node).

        Only from BALANCING: a running policy is left through :meth:`follow_repaired` when an obstacle blocks
        it. After the move the supervisor searches as after any approach move.
        """
        t = float(time_s)
        s = _position(state)
        self._shape = _shape(state)
        events: list[Event] = []
        if self._status is Status.BALANCING:
            self._move = move
            self._final = False
            self._status = Status.APPROACHING
            self._node = NO_NODE
            events.append(Event(
                t, "approach", move.node,
                f"getting out of the way of {reason}: moving {float(np.hypot(*(move.target - move.start))):.2f} m "
                f"in {move.duration_s:.1f} s to {self._describe(move.node)}",
            ))
        return self._output(t, s, events, False)

    def at_rest_goal(self, node: int) -> bool:
        """Whether ``node`` is a goal node of the tree at rest (its goal-domain centre slower than
        :data:`ARRIVAL_SPEED_M_S`), which the robot reaches on arrival rather than at its timer's end."""
        node = int(node)
        if node < 0 or not self._tree.is_goal(node):
            return False
        return float(np.hypot(*self.library.goal_center[node, 2:4])) < ARRIVAL_SPEED_M_S

    # ------------------------------------------------------------------ internals
    def _start(self, node: int, start_s: float) -> None:
        self._status = Status.RUNNING
        self._node = int(node)
        self._t0 = float(start_s)

    def _search(self, t: float, s: PositionState, events: list[Event], what: str) -> None:
        """Start the best node whose switch region holds the state; else approach one, or balance."""
        candidates = self.lookup.containing(s)
        enterable = self._enterable(candidates, s)
        best = -1 if self._blocked_all else self._tree.best(enterable)
        previous = self._status
        if best >= 0 and self._final_from(best, s):  # at rest where the final approach starts: move on at once
            self._final_approach(t, s, events, best, self._final_m(best))
            return
        if best >= 0:
            kind: EventKind = {Status.IDLE: "start", Status.BALANCING: "resume", Status.APPROACHING: "resume"}.get(
                previous, "switch"
            )
            cost = self._tree.cost_to_go[best]
            events.append(Event(
                t, kind, best,
                f"{what} is in the {'switch region' if self._region is not None else 'start domain'} of "
                f"{len(enterable)} node(s); lowest cost-to-go {cost:.3f} ({self._tree.criterion}) is "
                f"{self._describe(best)}",
            ))
            self._move = None
            self._final = False
            self._start(best, t)
            return
        self._node = NO_NODE
        self._final = False
        move = None
        if self.approach is not None and not self._blocked_all and (
            self._move is not None or self.config.approach.settled(s, self._shape)
        ):
            move = self.approach.move(self._tree, t, s)
            if move is not None and self.approach_guard is not None and not self.approach_guard(move, t):
                move = None
        if move is not None:
            if self._move is None or move.node != self._move.node:
                events.append(Event(
                    t, "approach", move.node,
                    f"{what} is in no reaching node's {'switch region' if self._region is not None else 'start domain'};"
                    f" moving {float(np.hypot(*(move.target - move.start))):.2f} m in {move.duration_s:.1f} s "
                    f"to {self._describe(move.node)}",
                ))
            self._move = move
            self._status = Status.APPROACHING
            return
        self._move = None
        if previous is not Status.BALANCING:
            self._status = Status.BALANCING
            if candidates.size == 0:
                reason = f"{what} is in no start domain"
            elif enterable.size == 0:
                reason = (
                    f"{what} is in start domains of {candidates.size} node(s) but in none of their switch regions "
                    "(position near the centre, lean near the plan's)"
                )
            else:
                reason = f"{what} is only in start domains of {enterable.size} node(s) that cannot reach the goal"
            events.append(Event(t, "balancing", NO_NODE, reason))

    def _in_goal_domain(self, node: int, s: PositionState) -> bool:
        """Whether ``node``'s goal domain holds the state."""
        policy = self.policy(node)
        return float(policy.levels(policy.duration_s, s)[0]) <= 1.0

    def _at_rest_in_goal_domain(self, node: int, s: PositionState) -> bool:
        """Whether ``node`` is a rest goal node and the state is at rest in its goal domain."""
        if not self.at_rest_goal(node) or float(np.hypot(s[2], s[3])) >= ARRIVAL_SPEED_M_S:
            return False
        return self._in_goal_domain(node, s)

    def _final_m(self, node: int) -> float:
        """Length (m) of the final approach move from goal node ``node`` to the tree's goal (0: none needed)."""
        return final_approach_m(self.library, node, self._tree.goal_state)

    def _holds_goal(self, node: int, s: PositionState) -> bool:
        """Whether goal node ``node`` has reached its tree's goal with the robot in state ``s``: its goal domain
        holds the state and the goal (a goal that needs a final approach is not reached there)."""
        return self._in_goal_domain(node, s) and self._final_m(node) == 0.0

    def _final_from(self, node: int, s: PositionState) -> bool:
        """Whether ``node`` is a rest goal node whose goal domain holds the state at rest but not the goal."""
        return self._at_rest_in_goal_domain(node, s) and self._final_m(node) > 0.0

    def _enterable(self, candidates: np.ndarray, s: PositionState) -> np.ndarray:
        """The candidates whose switch region holds the state (all of them without a verified region)."""
        region = self._region
        if region is None or candidates.size == 0:
            return candidates
        library = self.library
        error = s - library.start_center[candidates]
        level = np.einsum("ni,nij,nj->n", error, library.start_shapes(candidates), error)
        inside = level <= region.ratio**2
        if self._shape is not None:  # the plan's initial shape state: columns 6..9 of the turned start junction
            planned = library.templates.start_vector[library.template[candidates], _SHAPE_COLUMNS]
            inside &= region.shape_holds(planned, self._shape)
        return candidates[inside]

    def _approach_tick(self, t: float, s: PositionState, events: list[Event]) -> bool:
        """A tick of an approach move; True when it is the final one and it arrived at the goal."""
        move = self._move
        assert move is not None
        if self._final:
            return self._final_tick(t, s, events)
        enterable = self._enterable(self.lookup.containing(s), s)
        if not self._blocked_all and self._tree.best(enterable) >= 0:
            self._search(t, s, events, "state while approaching")
        elif move.over(t, self.config.approach.settle_s):
            self._move = None
            self._search(t, s, events, "state after an approach move")
        return False

    def _final_tick(self, t: float, s: PositionState, events: list[Event]) -> bool:
        """A tick of the final approach move: the arrival at the goal, or a search once it has run out."""
        move = self._move
        assert move is not None
        goal = self._tree.goal_state[:2]
        off = float(np.hypot(*(s[:2] - goal)))
        if t >= move.start_s + move.duration_s - TIME_EPS_S and off <= FINAL_ARRIVAL_M and (
            float(np.hypot(s[2], s[3])) < ARRIVAL_SPEED_M_S
        ):
            self._move, self._final = None, False
            self._status, self._node, self._end_s, self._holding = Status.AT_GOAL, move.node, t, False
            events.append(Event(
                t, "goal_reached", move.node,
                f"arrived at rest {off:.3f} m from the goal after the final approach move from {self._describe(move.node)}",
            ))
            return True
        if move.over(t, self.config.approach.settle_s):
            self._move, self._final = None, False
            self._search(t, s, events, f"state {off:.3f} m from the goal after the final approach move")
        return False

    def _arrived(self, s: PositionState) -> bool:
        """The active node is a rest goal node and the state is at rest in its goal domain."""
        return self._at_rest_in_goal_domain(self._node, s)

    def _arrive(self, t: float, s: PositionState, events: list[Event]) -> bool:
        """The state arrived at rest in the active rest goal node's goal domain: the goal is reached, or, if that
        domain does not hold the goal, the final approach move starts."""
        node = self._node
        final_m = self._final_m(node)
        if final_m > 0.0:
            self._final_approach(t, s, events, node, final_m)
            return False
        self._status = Status.AT_GOAL
        self._end_s = t
        self._holding = True
        events.append(Event(
            t, "goal_reached", node,
            f"arrived at rest in the goal domain of goal {self._describe(node)} "
            f"at tau = {max(t - self._t0, 0.0):.3f} s of its {self.policy(node).duration_s:g} s",
        ))
        return True

    def _final_approach(self, t: float, s: PositionState, events: list[Event], node: int, length_m: float) -> None:
        """From rest in goal node ``node``'s goal domain, the move to a goal that no goal domain holds.

        Refused by the execution layer's guard (an obstacle in the way), the robot balances and the next search
        tries again; the goal is not reached meanwhile.
        """
        goal = np.asarray(self._tree.goal_state[:2], dtype=float)
        move = ApproachMove(
            node=node, waypoints=np.stack([np.asarray(s[:2], dtype=float), goal]), start_s=t,
            leg_s=np.atleast_1d(self.config.approach.final_leg_s(float(np.hypot(*(goal - s[:2]))))),
            gain=np.asarray(self.policy(node).gain[0], dtype=float),
        )
        previous = self._status
        self._node = NO_NODE
        if not self.config.approach.enabled or (self.approach_guard is not None and not self.approach_guard(move, t)):
            self._move, self._final, self._status = None, False, Status.BALANCING
            if previous is not Status.BALANCING:
                events.append(Event(
                    t, "balancing", NO_NODE,
                    f"at rest in the goal domain of {self._describe(node)}, {length_m:.3f} m from the goal, which no "
                    "goal domain holds; the final approach move is refused"
                    + (" (approach moves are off)" if not self.config.approach.enabled else " (an obstacle)"),
                ))
            return
        self._move, self._final, self._status = move, True, Status.APPROACHING
        events.append(Event(
            t, "approach", node,
            f"final approach: the goal is in no goal domain; moving {length_m:.3f} m in {move.duration_s:.1f} s "
            f"from {self._describe(node)} to the goal",
        ))

    def _hold(self, t: float, s: PositionState, events: list[Event]) -> None:
        """After an arrival: the goal trim holds until its timer runs out, or the state leaves its D'(τ)
        (then the supervisor switches as on any domain exit)."""
        node = self._node
        policy = self.policy(node)
        tau = t - self._t0
        if tau >= policy.duration_s - TIME_EPS_S:
            self._holding = False
            return
        level = float(policy.levels(max(tau, 0.0), s, outer=True)[0])
        if level > 1.0:
            self._holding = False
            events.append(Event(t, "domain_exit", node, f"left D'(t) of {self._describe(node)} during the hold at "
                                                        f"the goal, tau = {tau:.3f} s (level {level:.3f})"))
            self._search(t, s, events, "exit state")

    def _run(self, t: float, s: PositionState, events: list[Event]) -> bool:
        node = self._node
        policy = self.policy(node)
        tau = t - self._t0
        if self._arrived(s):
            return self._arrive(t, s, events)
        ended = tau >= policy.duration_s - TIME_EPS_S
        if ended and self._in_goal_domain(node, s):
            return self._complete(t, s, events, self._t0 + policy.duration_s)
        level = float(policy.levels(min(max(tau, 0.0), policy.duration_s), s, outer=True)[0])
        if level > 1.0:
            events.append(Event(t, "domain_exit", node, f"left D'(t) of {self._describe(node)} at tau = {tau:.3f} s "
                                                        f"(level {level:.3f})"))
            self._search(t, s, events, "exit state")
        elif ended and tau - policy.duration_s > self.config.goal_wait_s:
            events.append(Event(t, "domain_exit", node, f"goal domain of {self._describe(node)} not reached "
                                                        f"{self.config.goal_wait_s:g} s after its timer ran out"))
            self._search(t, s, events, "state")
        return False

    def _complete(self, t: float, s: PositionState, events: list[Event], end_s: float) -> bool:
        """The active node ended in its goal domain: goal, handover or search."""
        node = self._node
        tree = self._tree
        final_m = self._final_m(node) if tree.is_goal(node) else 0.0
        if final_m > 0.0:
            self._final_approach(t, s, events, node, final_m)
            return False
        if tree.is_goal(node):
            self._status = Status.AT_GOAL
            self._end_s = end_s
            self._holding = False
            events.append(Event(t, "goal_reached", node, f"goal node {self._describe(node)} ended in its goal domain"))
            return True
        following = int(tree.next[node])
        if following < 0:
            self._search(t, s, events, f"end state of {self._describe(node)} (no next node in the tree)")
            return False
        start = self.policy(following)
        if float(start.levels(0.0, s)[0]) > 1.0:
            self._search(t, s, events, f"end state of {self._describe(node)} (not in the next node's start domain)")
            return False
        start_s = end_s if t - end_s <= self.config.schedule_window_s else t
        events.append(Event(t, "handover", following, f"{self._describe(node)} ended in its goal domain; "
                                                     f"next in the tree is {self._describe(following)}"))
        self._start(following, start_s)
        return False

    def _output(self, t: float, s: PositionState, events: list[Event], reached: bool) -> SupervisorOutput:
        if self._status is Status.RUNNING or self.holding:
            tau = t - self._t0
            lean = self.policy(self._node).lean_reference(tau, s)
            mode, node = DriverMode.NAVIGATE, self._node
        elif self._status is Status.APPROACHING and self._move is not None:
            lean = self._move.lean_reference(t, s)
            mode, node, tau = DriverMode.NAVIGATE, NO_NODE, t - self._move.start_s
        else:
            lean, mode, node, tau = np.zeros(2), DriverMode.BALANCE, NO_NODE, float("nan")
        lean.setflags(write=False)
        return SupervisorOutput(
            time_s=t, lean_reference=lean, mode=mode, node=node, policy_time_s=tau, events=tuple(events),
            reached_goal=reached, status=self._status,
        )

    def _describe(self, node: int) -> str:
        lib = self.library
        x, y = lib.origin[node]
        return f"node {node} ({lib.palette[int(lib.policy[node])]} at ({x:g}, {y:g}), {90 * int(lib.turns[node])} deg)"
