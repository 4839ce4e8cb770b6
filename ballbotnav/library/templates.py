"""Per-orientation data of a policy palette: the *templates* of a library.

A template is one palette policy turned by ``turns`` × 90° about its start and
placed at the world origin; every library instance (docs/method.md §7) is a
template translated to a grid point. Template ``t`` of a palette of P
policies is policy ``t // 4`` turned by ``t % 4``, so there are ``T = 4 P``.

Everything the library, the coverage estimate and the graph need about an
instance that does not depend on where it sits is computed here once per
template, with the same array operations that
:meth:`~ballbotnav.policies.policy.Policy.placed` applies (the quarter turns
have exact 0/±1 entries, so the results equal the placed policy's bit for
bit):

* start and goal domain centres (relative to the grid point) and shapes,
* the junction vectors (:data:`~ballbotnav.policies.composition.JUNCTION_COLUMNS`)
  and gains at both ends,
* duration and XY path length (the weights of the time and distance criteria).
"""

from __future__ import annotations

import dataclasses
import weakref
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from ballbotnav.bounds import BRIDGE_DIVISORS
from ballbotnav.policies.policy import (
    Policy,
    PolicySet,
    turn_accelerations,
    turn_gains,
    turn_leans,
    turn_shape_states,
    turn_shapes,
    turn_states,
)
from ballbotnav.types import FloatArray, frozen_array

TURNS = 4
"""Orientations per palette policy (multiples of 90°)."""

SYMMETRY_RTOL = 1e-12
"""Relative tolerance under which a turned policy counts as the same as an earlier orientation."""

GRID_MULTIPLE_ATOL = 1e-6
"""Largest distance (m) of a palette displacement from a multiple of the grid spacing."""

IntArray = NDArray[np.int64]


@dataclasses.dataclass(frozen=True, eq=False)
class PaletteTemplates:
    """The ``T = 4 P`` turned copies of a palette, at the origin.

    Attributes
    ----------
    names : tuple[str, ...]
        The palette's policy names (P,).
    policy, turns : ndarray (T,) int
        Palette index ``t // 4`` and quarter turns ``t % 4`` of template ``t``.
    duration_s : ndarray (T,)
        Duration of the policy (s).
    length_m : ndarray (T,)
        XY path length of the primitive (m): sum of the sample-to-sample steps.
    start_center, goal_center : ndarray (T, 4)
        Centres of ``S`` and ``G`` relative to the grid point (m, m/s).
    start_shape, goal_shape : ndarray (T, 4, 4)
        Shape matrices of ``S`` and ``G``, turned: ``R P R^T``.
    start_vector, end_vector : ndarray (T, 10)
        Junction vectors at t = 0 and t = t_f (position relative to the grid point).
    start_gain, end_gain : ndarray (T, 2, 4)
        ``K(0)`` and ``K(t_f)``, turned: ``Rl K R^T``.
    distinct : ndarray (T,) bool
        False for an orientation that reproduces a smaller one of the same
        policy (e.g. turns 1-3 of a rest trim): the library skips those.
    """

    names: tuple[str, ...]
    policy: IntArray
    turns: IntArray
    duration_s: FloatArray
    length_m: FloatArray
    start_center: FloatArray
    goal_center: FloatArray
    start_shape: FloatArray
    goal_shape: FloatArray
    start_vector: FloatArray
    end_vector: FloatArray
    start_gain: FloatArray
    end_gain: FloatArray
    distinct: np.ndarray

    def __post_init__(self) -> None:
        for field in dataclasses.fields(self):
            value = getattr(self, field.name)
            if isinstance(value, np.ndarray):
                object.__setattr__(self, field.name, frozen_array(np.ascontiguousarray(value), value.dtype, copy=False))

    def __len__(self) -> int:
        return int(self.policy.size)

    @classmethod
    def from_policies(cls, policies: PolicySet) -> PaletteTemplates:
        """The templates of every policy of ``policies`` in every orientation.

        Computed once per palette object and then reused (the palette and its
        policies are frozen, and so are the templates): a fresh
        ``instantiate`` of the same palette does not turn it again.
        """
        if cls is not PaletteTemplates:
            return cls._computed(policies)
        made = _TEMPLATES_OF.get(policies)
        if made is None:
            made = _TEMPLATES_OF[policies] = cls._computed(policies)
        return made

    @classmethod
    def _computed(cls, policies: PolicySet) -> PaletteTemplates:
        """Compute the templates of every policy of ``policies`` in every orientation (no memo)."""
        palette = policies.policies
        if not palette:
            raise ValueError("the policy palette is empty")
        first = np.array([p.center[0] for p in palette])
        last = np.array([p.center[-1] for p in palette])
        acc0 = np.array([p.acceleration[0] for p in palette])
        acc1 = np.array([p.acceleration[-1] for p in palette])
        shape0 = np.array([p.shape[0] for p in palette])
        shape1 = np.array([p.shape[-1] for p in palette])
        gain0 = np.array([p.gain[0] for p in palette])
        gain1 = np.array([p.gain[-1] for p in palette])
        p0 = np.array([p.domain_P[0] for p in palette])
        p1 = np.array([p.domain_P[-1] for p in palette])
        length = np.array(
            [float(np.sum(np.linalg.norm(np.diff(p.center[:, :2], axis=0), axis=1))) for p in palette]
        )
        duration = np.array([p.duration_s for p in palette])

        def per_turn(function, values: FloatArray) -> FloatArray:  # noqa: ANN001
            # (P, ...) -> (T, ...) with template t = 4 p + k
            return np.stack([function(values, k) for k in range(TURNS)], axis=1).reshape(
                (len(palette) * TURNS,) + values.shape[1:]
            )

        start_center = per_turn(turn_states, first)
        goal_center = per_turn(turn_states, last)
        start_vector = np.concatenate(
            [start_center, per_turn(turn_accelerations, acc0), per_turn(turn_shape_states, shape0)], axis=1
        )
        end_vector = np.concatenate(
            [goal_center, per_turn(turn_accelerations, acc1), per_turn(turn_shape_states, shape1)], axis=1
        )
        return cls(
            names=policies.names,
            policy=np.repeat(np.arange(len(palette), dtype=np.int64), TURNS),
            turns=np.tile(np.arange(TURNS, dtype=np.int64), len(palette)),
            duration_s=np.repeat(duration, TURNS),
            length_m=np.repeat(length, TURNS),
            start_center=start_center,
            goal_center=goal_center,
            start_shape=per_turn(turn_shapes, p0),
            goal_shape=per_turn(turn_shapes, p1),
            start_vector=start_vector,
            end_vector=end_vector,
            start_gain=per_turn(turn_gains, gain0),
            end_gain=per_turn(turn_gains, gain1),
            distinct=np.concatenate([_distinct_turns(p) for p in palette]),
        )

    def at_scales(self, factors: Sequence[float], names: Sequence[str]) -> PaletteTemplates:
        """These templates with their domains resized by each of ``factors`` in turn (block ``r`` = factor ``r``).

        The same as :meth:`from_policies` of the palette rescaled by each factor
        (:meth:`~ballbotnav.policies.policy.Policy.scaled` divides the shape
        matrices by the factor squared; the quarter turns only permute and
        negate entries, so turning and scaling commute exactly), without
        recomputing what scaling leaves unchanged. ``names`` are the ``R P``
        policy names.
        """
        count = len(self.names)
        blocks = len(factors)
        if len(names) != blocks * count:
            raise ValueError(f"{len(names)} names for {blocks} scales of {count} policies")
        divisor = np.repeat(np.asarray([float(f) ** 2 for f in factors]), len(self))[:, None, None]

        def tiled(values: np.ndarray) -> np.ndarray:
            return np.tile(values, (blocks,) + (1,) * (values.ndim - 1))

        return dataclasses.replace(
            self,
            names=tuple(names),
            policy=np.concatenate([self.policy + r * count for r in range(blocks)]),
            turns=tiled(self.turns),
            duration_s=tiled(self.duration_s),
            length_m=tiled(self.length_m),
            start_center=tiled(self.start_center),
            goal_center=tiled(self.goal_center),
            start_shape=tiled(self.start_shape) / divisor,
            goal_shape=tiled(self.goal_shape) / divisor,
            start_vector=tiled(self.start_vector),
            end_vector=tiled(self.end_vector),
            start_gain=tiled(self.start_gain),
            end_gain=tiled(self.end_gain),
            distinct=tiled(self.distinct),
        )

    def block(self, first_policy: int, count: int) -> PaletteTemplates:
        """The templates of policies ``first_policy .. first_policy + count - 1``, renumbered from 0."""
        rows = slice(first_policy * TURNS, (first_policy + count) * TURNS)
        values = {
            f.name: getattr(self, f.name)[rows] for f in dataclasses.fields(self) if f.name not in ("names", "policy")
        }
        return PaletteTemplates(
            names=self.names[first_policy : first_policy + count], policy=self.policy[rows] - first_policy, **values
        )

    def index(self, policy: IntArray, turns: IntArray) -> IntArray:
        """Template ids ``4 policy + turns`` (vectorised)."""
        return np.asarray(policy, dtype=np.int64) * TURNS + np.asarray(turns, dtype=np.int64) % TURNS


_TEMPLATES_OF: weakref.WeakKeyDictionary[PolicySet, PaletteTemplates] = weakref.WeakKeyDictionary()
""":meth:`PaletteTemplates.from_policies` by palette object (palettes compare and hash by identity)."""


def _same(a: FloatArray, b: FloatArray) -> bool:
    scale = max(float(np.max(np.abs(a), initial=0.0)), float(np.max(np.abs(b), initial=0.0)), 1.0)
    return bool(np.max(np.abs(a - b), initial=0.0) <= SYMMETRY_RTOL * scale)


def _distinct_turns(policy: Policy) -> np.ndarray:
    """(4,) False for turns that reproduce the policy of a smaller turn exactly.

    The centre trajectory is compared first (it differs between the turns of
    every moving policy); the other time series only where it matches.
    """
    series = (
        (turn_gains, policy.gain), (turn_leans, policy.lean), (turn_shapes, policy.domain_P),
        (turn_shapes, policy.outer_P), (turn_shape_states, policy.shape), (turn_accelerations, policy.acceleration),
    )
    centers = [turn_states(policy.center, k) for k in range(TURNS)]
    out = np.ones(TURNS, dtype=bool)
    for k in range(1, TURNS):
        for j in range(k):
            if _same(centers[k], centers[j]) and all(_same(turn(v, k), turn(v, j)) for turn, v in series):
                out[k] = False
                break
    return out


def palette_grid_spacing(policies: PolicySet, atol: float = GRID_MULTIPLE_ATOL) -> float:
    """The distance parameter ``d`` of a palette, from its policies' displacements.

    A moving trim covers exactly one grid step, so ``d`` is the smallest
    non-zero displacement component (|Δx| or |Δy|) of the moving trims; a
    palette without moving trims takes it over all policies (so one with
    bridging moves and no moving trim needs the spacing given). Every
    displacement must be a multiple of ``d / 16`` (the finest steps a bridging
    move may take, :data:`~ballbotnav.bounds.BRIDGE_DIVISORS`).

    Raises
    ------
    ValueError
        If no policy moves, or a displacement is not a multiple of ``d / 16``;
        give the grid spacing explicitly then.
    """
    displacement = np.array([p.end_state[:2] - p.start_state[:2] for p in policies])
    components = np.abs(displacement.ravel())
    moving = components[components > atol]
    if moving.size == 0:
        raise ValueError("no policy of the palette moves: the grid spacing cannot be inferred, give it explicitly")
    trims = np.array([p.is_trim for p in policies for _ in range(2)])
    trim_steps = components[trims & (components > atol)]
    spacing = float(np.min(trim_steps if trim_steps.size else moving))
    finest = spacing / max(BRIDGE_DIVISORS)
    multiples = components / finest
    off = np.abs(multiples - np.round(multiples)) * finest > atol
    if np.any(off):
        name = policies.policies[int(np.flatnonzero(off.reshape(-1, 2).any(axis=1))[0])].name
        raise ValueError(
            f"policy '{name}': displacement is not a multiple of the inferred grid spacing {spacing:g} m "
            f"(or of {finest:g} m for a bridging move); give the grid spacing explicitly"
        )
    # designed end points sit on the grid to solver precision: drop the last digits
    return float(round(spacing, 9))


def row_kinds(values: FloatArray) -> tuple[IntArray, IntArray]:
    """(n,) id of each row of ``values`` (n, ...) among its distinct rows, and the first row of each id.

    Rows are compared bit for bit (one opaque byte string per row, sorted
    once): equal floats with different bits (``0.0`` and ``-0.0``) get
    different ids, which only splits a group, never merges two.
    """
    flat = np.ascontiguousarray(values).reshape(values.shape[0], -1)
    rows = flat.view(np.dtype((np.void, flat.dtype.itemsize * flat.shape[1]))).reshape(-1)
    _, first, inverse = np.unique(rows, return_index=True, return_inverse=True)
    return inverse.reshape(-1).astype(np.int64), first.astype(np.int64)


def start_classes(templates: PaletteTemplates) -> IntArray:
    """(T,) start class of each template: equal start vector, gains and start-domain shape (bit for bit)."""
    rows = np.concatenate(
        [templates.start_vector, templates.start_gain.reshape(len(templates), -1),
         templates.start_shape.reshape(len(templates), -1)],
        axis=1,
    )
    return row_kinds(rows)[0]
