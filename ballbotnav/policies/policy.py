"""Motion policies: a primitive, its tracking law and its time-varying domains.

A :class:`Policy` (docs/method.md §5) is sampled on the time grid of its primitive:

* ``center`` (N, 4): the primitive's position state ``[x, y, x', y']``;
* ``gain`` (N, 2, 4): the tracking gain ``K(t)``;
* ``lean`` (N, 2): the feed-forward lean reference ``[roll, pitch]``;
* ``domain_P`` (N, 4, 4): ``D(t) = {s : (s - c(t))^T P(t) (s - c(t)) <= 1}``
  with ``D(0) = S`` the start trim's domain and ``D(t_f) = G`` a strictly
  smaller ellipsoid inside the end trim's domain;
* ``outer_P`` (N, 4, 4): the larger ``D'(t) ⊇ D(t)``.

Between samples every quantity is interpolated linearly in time (a convex
combination of positive-definite matrices stays positive definite); outside
``[0, t_f]`` the end values hold. The tracking law is

    lean_ref(t, s) = lean(t) + K(t) (c(t) - s).

The library places every palette policy translated to a grid point and turned
by a multiple of 90°: :meth:`Policy.placed` makes that copy, and the array
functions :func:`turn_states`, :func:`turn_gains`, :func:`turn_shapes`,
:func:`turn_leans` do the same for stacks of arrays. With ``R`` the turn of
the position state (:func:`~ballbotnav.policies.trim_domain.quarter_turn`)
and ``Rl`` that of the lean (:func:`~ballbotnav.control.turns.lean_quarter_turn`):
``c' = R c + [o, 0]``, ``K' = Rl K R^T``, ``P' = R P R^T``, ``lean' = Rl lean``.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Sequence
from typing import TYPE_CHECKING, ClassVar, Literal

import numpy as np
from numpy.typing import ArrayLike

from ballbotnav.control.turns import lean_quarter_turn
from ballbotnav.policies.ellipsoid import Ellipsoid
from ballbotnav.policies.trim_domain import quarter_turn
from ballbotnav.types import FloatArray, NamedCollection, SampledMotion, frozen_array

if TYPE_CHECKING:
    from ballbotnav.policies.composition import JunctionData

Role = Literal["trim", "maneuver"]


# ---------------------------------------------------------------------- 90° turns of arrays
def turn_states(states: ArrayLike, turns: int) -> FloatArray:
    """Position states (..., 4) ``[x, y, x', y']`` turned by ``turns`` × 90°."""
    return np.asarray(states, dtype=float) @ quarter_turn(turns).T


def turn_leans(leans: ArrayLike, turns: int) -> FloatArray:
    """Lean vectors (..., 2) ``[roll, pitch]`` (or their rates) turned by ``turns`` × 90°."""
    return np.asarray(leans, dtype=float) @ lean_quarter_turn(turns).T


def turn_shape_states(shapes: ArrayLike, turns: int) -> FloatArray:
    """Shape states (..., 4) ``[roll, pitch, roll', pitch']`` turned by ``turns`` × 90°."""
    shapes = np.asarray(shapes, dtype=float)
    return np.concatenate([turn_leans(shapes[..., :2], turns), turn_leans(shapes[..., 2:], turns)], axis=-1)


def turn_accelerations(accelerations: ArrayLike, turns: int) -> FloatArray:
    """Plane vectors (..., 2) ``[x'', y'']`` turned by ``turns`` × 90°."""
    return np.asarray(accelerations, dtype=float) @ quarter_turn(turns)[:2, :2].T


def turn_gains(gains: ArrayLike, turns: int) -> FloatArray:
    """Gains (..., 2, 4) of the turned law, ``K' = Rl K R^T``.

    The turned law must answer the turned error ``R e`` with the turned lean
    ``Rl K e``, so ``K' R = Rl K``.
    """
    return lean_quarter_turn(turns) @ np.asarray(gains, dtype=float) @ quarter_turn(turns).T


def turn_shapes(shapes: ArrayLike, turns: int) -> FloatArray:
    """Ellipsoid shape matrices (..., 4, 4) of the turned domains, ``P' = R P R^T``."""
    rotation = quarter_turn(turns)
    return rotation @ np.asarray(shapes, dtype=float) @ rotation.T


# ---------------------------------------------------------------------- interpolation
def _bracket(t_grid: FloatArray, t: FloatArray) -> tuple[np.ndarray, FloatArray]:
    """Left sample index and weight of the right sample for times ``t`` (clamped to the grid)."""
    t = np.clip(np.asarray(t, dtype=float), t_grid[0], t_grid[-1])
    index = np.clip(np.searchsorted(t_grid, t, side="right") - 1, 0, t_grid.size - 2)
    weight = (t - t_grid[index]) / (t_grid[index + 1] - t_grid[index])
    return index, weight


def _lerp(values: FloatArray, index: np.ndarray, weight: FloatArray) -> FloatArray:
    w = weight.reshape(weight.shape + (1,) * (values.ndim - 1))
    return (1.0 - w) * values[index] + w * values[index + 1]


@dataclasses.dataclass(frozen=True, eq=False)
class PolicySample:
    """A policy's quantities interpolated at M times (see :meth:`Policy.sample`).

    Attributes
    ----------
    t : (M,) ; center : (M, 4) ; gain : (M, 2, 4) ; lean : (M, 2) ;
    domain_P : (M, 4, 4) ; outer_P : (M, 4, 4)
    """

    t: FloatArray
    center: FloatArray
    gain: FloatArray
    lean: FloatArray
    domain_P: FloatArray
    outer_P: FloatArray


@dataclasses.dataclass(frozen=True, eq=False)
class Policy(SampledMotion):
    """A motion policy: primitive, tracking law and time-varying domains, in its own frame.

    Attributes
    ----------
    name : str
        Policy name (the primitive's name in the palette).
    primitive : str
        Name of the primitive it executes.
    role : {"trim", "maneuver"}
    duration_s : float
        ``t_f`` (s).
    t : ndarray (N,)
        Sample times from 0 to ``t_f`` (s).
    center : ndarray (N, 4)
        Primitive position state ``[x, y, x', y']`` (m, m/s): the domains' centres.
    gain : ndarray (N, 2, 4)
        Tracking gain ``K(t)`` (rad/m, rad s/m).
    lean : ndarray (N, 2)
        Feed-forward lean reference ``[roll, pitch]`` (rad).
    domain_P : ndarray (N, 4, 4)
        Shape matrices of ``D(t)`` (1/m², s/m², s²/m²).
    outer_P : ndarray (N, 4, 4)
        Shape matrices of the outer bound ``D'(t)``.
    shape : ndarray (N, 4)
        Planned shape state ``[roll, pitch, roll', pitch']`` (rad, rad/s).
    acceleration : ndarray (N, 2)
        Planned ball acceleration ``[x'', y'']`` (m/s²).

    Every array is stored read-only: a writable one is copied, one that is
    already read-only (another policy's, or a loaded artifact's) is shared.
    """

    name: str
    primitive: str
    role: Role
    duration_s: float
    t: FloatArray
    center: FloatArray
    gain: FloatArray
    lean: FloatArray
    domain_P: FloatArray
    outer_P: FloatArray
    shape: FloatArray
    acceleration: FloatArray

    def __post_init__(self) -> None:
        what = f"policy '{self.name}'"
        if self.role not in ("trim", "maneuver"):
            raise ValueError(f"{what}: role must be 'trim' or 'maneuver', got {self.role!r}")
        t = frozen_array(self.t, shape=(None,), name=f"{what}: t", finite=True)
        if t.size < 2 or np.any(np.diff(t) <= 0.0) or t[0] != 0.0:
            raise ValueError(f"{what}: t must start at 0 and increase strictly (>= 2 samples)")
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "duration_s", float(self.duration_s))
        if abs(self.duration_s - t[-1]) > 1e-9 * max(1.0, self.duration_s):
            raise ValueError(f"{what}: duration_s = {self.duration_s} but t ends at {t[-1]}")
        n = t.size
        for name, shape in (
            ("center", (n, 4)), ("gain", (n, 2, 4)), ("lean", (n, 2)), ("domain_P", (n, 4, 4)),
            ("outer_P", (n, 4, 4)), ("shape", (n, 4)), ("acceleration", (n, 2)),
        ):
            value = getattr(self, name)
            shared = isinstance(value, np.ndarray) and not value.flags.writeable  # already frozen: no copy
            frozen = frozen_array(value, shape=shape, name=f"{what}: {name}", finite=True, copy=not shared)
            object.__setattr__(self, name, frozen)

    # ------------------------------------------------------------------ basics
    @property
    def start_state(self) -> FloatArray:
        """(4,) primitive position state at t = 0."""
        return self.center[0].copy()

    @property
    def end_state(self) -> FloatArray:
        """(4,) primitive position state at t = t_f."""
        return self.center[-1].copy()

    @property
    def start_domain(self) -> Ellipsoid:
        """``S = D(0)``: the start trim's domain."""
        return Ellipsoid(self.center[0], self.domain_P[0])

    @property
    def goal_domain(self) -> Ellipsoid:
        """``G = D(t_f)``, strictly inside the end trim's domain."""
        return Ellipsoid(self.center[-1], self.domain_P[-1])

    def domain(self, index: int) -> Ellipsoid:
        """``D(t)`` at sample ``index``."""
        return Ellipsoid(self.center[index], self.domain_P[index])

    def outer_domain(self, index: int) -> Ellipsoid:
        """``D'(t)`` at sample ``index``."""
        return Ellipsoid(self.center[index], self.outer_P[index])

    # ------------------------------------------------------------------ evaluation
    def sample(self, t: ArrayLike) -> PolicySample:
        """Every time-varying quantity interpolated at times ``t`` (M,) (clamped to [0, t_f])."""
        times = np.atleast_1d(np.asarray(t, dtype=float))
        index, weight = _bracket(self.t, times)
        return PolicySample(
            t=times,
            center=_lerp(self.center, index, weight),
            gain=_lerp(self.gain, index, weight),
            lean=_lerp(self.lean, index, weight),
            domain_P=_lerp(self.domain_P, index, weight),
            outer_P=_lerp(self.outer_P, index, weight),
        )

    def lean_reference(self, t: ArrayLike, s: ArrayLike) -> FloatArray:
        """The tracking law ``lean(t) + K(t) (c(t) - s)``, vectorised.

        Parameters
        ----------
        t
            Scalar time (s), or (n,) one time per state.
        s
            (n, 4) or (4,) measured position states.

        Returns
        -------
        ndarray (n, 2) or (2,)
            Lean references ``[roll, pitch]`` (rad).
        """
        states = np.asarray(s, dtype=float)
        single = states.ndim == 1
        states = np.atleast_2d(states)
        times = np.broadcast_to(np.asarray(t, dtype=float), states.shape[:1])
        index, weight = _bracket(self.t, times)
        error = _lerp(self.center, index, weight) - states
        out = _lerp(self.lean, index, weight) + np.einsum(
            "nij,nj->ni", _lerp(self.gain, index, weight), error
        )
        return out[0] if single else out

    def levels(self, t: ArrayLike, s: ArrayLike, outer: bool = False) -> FloatArray:
        """Levels ``(s - c(t))^T P(t) (s - c(t))`` of states (n, 4) at times (n,) or a scalar time.

        ``outer=True`` uses ``D'(t)``. Values <= 1 are inside.
        """
        states = np.atleast_2d(np.asarray(s, dtype=float))
        times = np.broadcast_to(np.asarray(t, dtype=float), states.shape[:1])
        index, weight = _bracket(self.t, times)
        matrices = _lerp(self.outer_P if outer else self.domain_P, index, weight)
        error = states - _lerp(self.center, index, weight)
        return np.einsum("ni,nij,nj->n", error, matrices, error)

    # ------------------------------------------------------------------ composition
    def junction_data(self) -> JunctionData:
        """What this policy contributes to the (gracefully) prepares tests."""
        # The composition tests' module: loading and placing policies does not need it.
        from ballbotnav.policies.composition import JunctionData

        return JunctionData(
            start_state=self.center[0],
            end_state=self.center[-1],
            start_acceleration=self.acceleration[0],
            end_acceleration=self.acceleration[-1],
            start_shape=self.shape[0],
            end_shape=self.shape[-1],
            start_gain=self.gain[0],
            end_gain=self.gain[-1],
            start_domain=self.start_domain,
            goal_domain=self.goal_domain,
        )

    # ------------------------------------------------------------------ new policies
    def placed(self, turns: int = 0, origin: ArrayLike = (0.0, 0.0)) -> Policy:
        """This policy turned by ``turns`` × 90° about its start and moved to ``origin`` (2,) m.

        The trim domains are invariant under the turns, so the start and
        goal domains of the copy are those of its turned trims.
        """
        offset = np.zeros(4)
        offset[:2] = np.asarray(origin, dtype=float).reshape(2)
        return dataclasses.replace(
            self,
            center=turn_states(self.center, turns) + offset,
            gain=turn_gains(self.gain, turns),
            lean=turn_leans(self.lean, turns),
            domain_P=turn_shapes(self.domain_P, turns),
            outer_P=turn_shapes(self.outer_P, turns),
            shape=turn_shape_states(self.shape, turns),
            acceleration=turn_accelerations(self.acceleration, turns),
        )

    def scaled(self, factor: float, name: str | None = None) -> Policy:
        """Every domain (D(t) and D'(t)) with its semi-axes multiplied by ``factor`` (> 0), optionally renamed.

        The copy shares every other (read-only) array with this policy and is
        not validated again: dividing valid shape matrices by a finite
        positive number keeps them valid. (A library at nine scales of a
        46-policy palette makes 414 of these on every load.)
        """
        return scaled_policies([self], [factor], None if name is None else [[name]])[0][0]

    def with_gain(self, gain: ArrayLike) -> Policy:
        """The same policy with another gain schedule (N, 2, 4) (e.g. for robustness studies)."""
        return dataclasses.replace(self, gain=np.asarray(gain, dtype=float))


_DOMAIN_FIELDS = ("domain_P", "outer_P")
"""The fields that :meth:`Policy.scaled` resizes."""


def _scale_factor(factor: float) -> float:
    factor = float(factor)
    if not factor > 0.0 or not np.isfinite(factor):
        raise ValueError(f"policy domain scale factor must be finite and > 0, got {factor}")
    return factor


def scaled_policies(
    policies: Sequence[Policy], factors: Sequence[float], names: Sequence[Sequence[str]] | None = None
) -> list[list[Policy]]:
    """``[[p.scaled(f, name) for p in policies] for f in factors]``, the arrays of all made at once, on first use.

    Each resized field of every copy is a read-only view into one array per
    field, made by one division the first time any copy's field is read
    (:class:`_Rescaling`): a library of eleven rungs of a 50-policy palette
    makes 550 copies on every load, one large allocation costs a fraction of
    1100 small ones (page faults), and a command that never reads the
    time-varying domains (``plan`` reads the trims' end matrices through the
    library's templates) does not pay for them at all. Every other field is
    the original's (shared, read-only). :meth:`Policy.scaled` is the case of
    one policy and one factor.

    Parameters
    ----------
    policies
        The policies to resize.
    factors
        Semi-axis factors (each finite and > 0), one block of copies per factor.
    names
        Optional new names, ``names[i][k]`` for policy ``k`` at factor ``i``.

    Raises
    ------
    ValueError
        If a factor is not finite and > 0, a result would not be finite, or
        ``names`` does not match.
    """
    factor = np.array([_scale_factor(f) for f in factors], dtype=float)
    policies = list(policies)
    if names is not None and (len(names) != factor.size or any(len(row) != len(policies) for row in names)):
        raise ValueError(f"names must give {len(policies)} names for each of {factor.size} factors")
    if not policies or not factor.size:
        return [[] for _ in range(factor.size)]
    rescaling = _Rescaling(policies, factor)
    blocks = []
    for i in range(factor.size):
        block = []
        for k, policy in enumerate(policies):
            copy = object.__new__(_RescaledPolicy)
            copy.__dict__.update({key: value for key, value in policy.__dict__.items() if key not in _DOMAIN_FIELDS})
            copy.__dict__["_rescaled"] = (rescaling, i, k)
            if names is not None:
                copy.__dict__["name"] = str(names[i][k])
            block.append(copy)
        blocks.append(block)
    return blocks


class _Rescaling:
    """The domain fields of many policies divided by the squares of several factors, each field at first use.

    Made by :func:`scaled_policies`, which checks here, before any copy
    exists, that every result will be finite: a bound from each policy's
    largest entry, and the whole division only when that bound does not
    settle it.
    """

    def __init__(self, policies: Sequence[Policy], factor: FloatArray) -> None:
        self._policies = tuple(policies)
        self._divisor = np.square(factor)[:, None, None, None]
        self._bounds = np.cumsum([0] + [p.t.size for p in self._policies])
        self._stacked: dict[str, FloatArray] = {}
        for field in _DOMAIN_FIELDS:
            largest = max(np.abs(getattr(p, field)).max() for p in self._policies)
            with np.errstate(all="ignore"):
                bounded = np.isfinite(largest / self._divisor.min())  # one bound instead of every entry
            if not bounded:
                self._refuse_non_finite(field, self._stacked_field(field))

    def domains(self, field: str, rung: int, policy: int) -> FloatArray:
        """Field ``field`` of policy ``policy`` at factor ``rung``: a read-only view (N, 4, 4)."""
        stacked = self._stacked.get(field)
        if stacked is None:
            stacked = self._stacked_field(field)
        return stacked[rung, self._bounds[policy] : self._bounds[policy + 1]]

    def _stacked_field(self, field: str) -> FloatArray:
        joined = np.concatenate([getattr(p, field) for p in self._policies])
        with np.errstate(all="ignore"):  # a non-finite result is refused by __init__
            stacked = joined[None] / self._divisor
        stacked.setflags(write=False)
        self._stacked[field] = stacked
        return stacked

    def _refuse_non_finite(self, field: str, stacked: FloatArray) -> None:
        finite = np.all(np.isfinite(stacked), axis=(2, 3))
        if not np.all(finite):
            rung, sample = np.argwhere(~finite)[0]
            culprit = self._policies[int(np.searchsorted(self._bounds, sample, side="right")) - 1]
            factor = float(np.sqrt(self._divisor[rung, 0, 0, 0]))
            raise ValueError(f"policy '{culprit.name}': scaling by {factor:g} makes {field} non-finite")


def _rescaled_field(field: str) -> functools.cached_property[FloatArray]:
    def read(self: _RescaledPolicy) -> FloatArray:
        rescaling, rung, policy = self.__dict__["_rescaled"]
        return rescaling.domains(field, rung, policy)

    read.__doc__ = f"``{field}`` of the original divided by the factor squared (computed on first use)."
    return functools.cached_property(read)


class _RescaledPolicy(Policy):
    """A :class:`Policy` made by :func:`scaled_policies`: its resized domains are views made on first read.

    Every other field, and everything done with it, is a :class:`Policy`'s;
    :func:`dataclasses.replace` gives a copy that holds all its fields itself.
    """

    domain_P = _rescaled_field("domain_P")  # type: ignore[assignment]
    outer_P = _rescaled_field("outer_P")  # type: ignore[assignment]

    def __getstate__(self) -> dict[str, object]:
        """Pickled with its own domains (views pickle as copies), not the shared :class:`_Rescaling`."""
        state = {key: value for key, value in self.__dict__.items() if key != "_rescaled"}
        state.update({field: getattr(self, field) for field in _DOMAIN_FIELDS})
        return state


@dataclasses.dataclass(frozen=True)
class SwitchRegion:
    """Where a policy may be entered discretely (a switch, not a graceful handover).

    The states of a policy's switch region are those whose position state lies
    in its start domain shrunk by ``ratio`` and whose shape state lies in the
    box ``±[lean_rad, lean_rad, lean_rate_rad_s, lean_rate_rad_s]`` around the
    plan's initial shape. Verification samples this region as its own family;
    the supervisor switches into a policy only from states inside it.

    Attributes
    ----------
    ratio : float
        Position part: the start domain scaled by this, in (0, 1].
    lean_rad : float
        Half-width of the roll and pitch box (rad).
    lean_rate_rad_s : float
        Half-width of the roll- and pitch-rate box (rad/s).
    """

    ratio: float
    lean_rad: float
    lean_rate_rad_s: float

    def __post_init__(self) -> None:
        if not 0.0 < self.ratio <= 1.0:
            raise ValueError(f"switch ratio must lie in (0, 1], got {self.ratio}")
        if not (self.lean_rad >= 0.0 and self.lean_rate_rad_s >= 0.0):
            raise ValueError("switch box half-widths must be >= 0")

    @property
    def box(self) -> FloatArray:
        """(4,) half-widths of the shape box ``[roll, pitch, roll rate, pitch rate]``."""
        return np.array([self.lean_rad, self.lean_rad, self.lean_rate_rad_s, self.lean_rate_rad_s])

    def shape_holds(self, planned_shape: ArrayLike, shape: ArrayLike) -> FloatArray:
        """Whether measured shape states (n, 4) lie in the box around planned shapes (n, 4) or (4,)."""
        deviation = np.abs(np.atleast_2d(np.asarray(shape, dtype=float)) - np.asarray(planned_shape, dtype=float))
        return np.all(deviation <= self.box, axis=-1)


@dataclasses.dataclass(frozen=True, eq=False)
class PolicySet(NamedCollection[Policy]):
    """The policy palette: one policy per primitive, with the common trim-domain scale.

    Attributes
    ----------
    policies : tuple[Policy, ...]
        In primitive order (trims first).
    domain_scale_m : float
        Position radius of every trim domain (m): a trim domain is
        ``{e : e^T (trim_shape / domain_scale_m²) e <= 1}``.
    trim_shape : ndarray (4, 4)
        Trim-domain shape at scale 1 m: rotation-invariant ``[[aI, cI], [cI, bI]]``
        whose XY shadow is the unit disc.
    goal_ratio : float
        Goal domain = trim domain of the end trim scaled by this (< 1).
    outer_ratio : float
        ``D'(t)`` = ``D(t)`` scaled by this (>= 1).
    outer_period_s : float
        Period of the tracking law the feed-forward was designed for (s): run
        ``lean_reference`` every this many seconds and hold it in between.
    switch_region : SwitchRegion or None
        The verified switch region of every policy (None: not verified for
        discrete switches; the supervisor then switches on position alone).
    """

    _items_field: ClassVar[str] = "policies"
    _item_word: ClassVar[str] = "policy"

    policies: tuple[Policy, ...]
    domain_scale_m: float
    trim_shape: FloatArray
    goal_ratio: float
    outer_ratio: float
    outer_period_s: float
    switch_region: SwitchRegion | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "policies", tuple(self.policies))
        self._check_unique_names()
        object.__setattr__(self, "trim_shape", frozen_array(self.trim_shape, shape=(4, 4), name="trim_shape", finite=True))
        if not self.domain_scale_m > 0.0:
            raise ValueError(f"domain_scale_m must be > 0, got {self.domain_scale_m}")
        if not 0.0 < self.goal_ratio < 1.0:
            raise ValueError(f"goal_ratio must lie in (0, 1), got {self.goal_ratio}")
        if not self.outer_ratio >= 1.0:
            raise ValueError(f"outer_ratio must be >= 1, got {self.outer_ratio}")
        if not self.outer_period_s > 0.0:
            raise ValueError(f"outer_period_s must be > 0, got {self.outer_period_s}")

    @property
    def trims(self) -> tuple[Policy, ...]:
        """The trim policies."""
        return tuple(p for p in self.policies if p.is_trim)

    def trim_domain(self, trim_state: ArrayLike) -> Ellipsoid:
        """The canonical trim domain centred on a trim position state (4,)."""
        return Ellipsoid(np.asarray(trim_state, dtype=float), self.trim_shape / self.domain_scale_m**2)

    def rescaled(self, domain_scale_m: float) -> PolicySet:
        """All domains resized so that the trim domains have position radius ``domain_scale_m`` (m)."""
        factor = float(domain_scale_m) / self.domain_scale_m
        return dataclasses.replace(
            self, policies=tuple(scaled_policies(self.policies, [factor])[0]), domain_scale_m=float(domain_scale_m)
        )

    def subset(self, names: Sequence[str]) -> PolicySet:
        """The policies named ``names`` (in that order), same scale."""
        return dataclasses.replace(self, policies=tuple(self[n] for n in names))
