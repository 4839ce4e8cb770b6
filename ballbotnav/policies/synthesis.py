"""Stage ``synthesize-policies``: a tracking law and domains for every primitive.

For each primitive of the palette (docs/method.md §5):

1. **Tracking law** — the reduced model (position state, lean as input) is
   linearised along the primitive and a time-varying LQR gain ``K(t)`` is
   computed by backward Riccati integration from the end trim's ARE solution,
   blended near t = 0 into the start trim's gain
   (:func:`ballbotnav.control.tracking.design_tracking_law`). All trims share
   one linearisation, hence one gain ``K_trim`` and one ARE matrix ``P_trim``,
   which are invariant under the 90° turns; so ``K1(t_f) = K2(0)`` at every
   junction, in every orientation.
2. **Feed-forward** — the lean reference that makes the inner balancing loop
   reproduce the primitive (or the planned lean, see :class:`TrackingConfig`).
   The outer loop holds its reference for one period ``h``, so the stored
   feed-forward at ``t`` is the inverse averaged over ``[t, t + h]``
   (Gauss-Legendre, on the primitive's exact piecewise-quintic trajectory):
   the torque impulse of each period then matches the plan's. Measured on the
   default palette, this cuts the nominal tracking error of the sharpest
   maneuvers (a ~40 ms torque pulse at their start) about tenfold against
   sampling the inverse at ``t``.
3. **Domains** — with ``P(t)`` the blended Riccati solution (``P_trim`` at both
   ends), normalised so that ``P_trim`` has a unit XY shadow,

       D(t)  = {e : e^T P(t) e <= σ² ρ(t)},  ρ(t) = γ^(2 t / t_f),
       D'(t) = κ D(t),

   with σ the trim-domain scale (position radius, m), γ the goal ratio and κ
   the outer ratio. Then ``S = D(0)`` is exactly the start trim's domain
   ``T = {e^T P_trim e <= σ²}`` and ``G = D(t_f) = γ T_end``, strictly inside
   the end trim's domain, so ``G1 ⊂ S2`` holds at every junction by
   construction. ``e^T P(t) e`` is the cost-to-go of the linearised closed
   loop, so the funnel shrinks along the closed loop's own Lyapunov function;
   :mod:`ballbotnav.policies.verification` checks it on the 3D model.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import casadi as ca
import numpy as np

from ballbotnav.control.balancing import BalancingController
from ballbotnav.control.settings import BalancingConfig, TrackingConfig
from ballbotnav.control.tracking import (
    design_tracking_law,
    feedforward_lean,
    linearize_reduced,
    lqr,
    plan_torque,
    reduced_jacobians_function,
    trim_jacobians,
)
from ballbotnav.errors import InfeasibleError
from ballbotnav.model.dynamics3d import Ballbot3D
from ballbotnav.model.params import BallbotParams
from ballbotnav.policies.policy import Policy, PolicySet, turn_gains, turn_shapes
from ballbotnav.policies.settings import PolicyConfig
from ballbotnav.primitives import hermite
from ballbotnav.primitives.primitive import Primitive, PrimitiveSet
from ballbotnav.types import FloatArray, ProgressCallback, no_progress

TRIM_MODEL_RTOL = 1e-9
"""Largest relative difference between the linearisations of two trims."""

FEEDFORWARD_NODES = 8
"""Gauss-Legendre nodes per outer period for the averaged feed-forward."""


@dataclasses.dataclass(frozen=True, eq=False)
class TrimLaw:
    """The LQR design shared by every trim.

    Attributes
    ----------
    gain : ndarray (2, 4)
        ``K_trim`` (invariant under the 90° turns).
    riccati : ndarray (4, 4)
        ``P_trim``, the ARE solution, of the form ``[[aI, cI], [cI, bI]]``.
    a, b : ndarray (4, 4), (4, 2)
        The trims' reduced-model linearisation.
    """

    gain: FloatArray
    riccati: FloatArray
    a: FloatArray
    b: FloatArray

    @property
    def unit_shape(self) -> FloatArray:
        """``P_trim`` normalised to a unit XY shadow (the trim domain at scale 1 m)."""
        return self.riccati * np.linalg.inv(self.riccati)[0, 0]


def _symmetrised(matrix: FloatArray, turn: Callable[[FloatArray, int], FloatArray]) -> FloatArray:
    """Average over the four 90° turns (exactly invariant), tiny entries set to zero."""
    mean = sum(turn(matrix, k) for k in range(4)) / 4.0
    mean[np.abs(mean) <= 1e-14 * np.max(np.abs(mean))] = 0.0
    return mean


def trim_law(model: Ballbot3D, config: TrackingConfig, velocities: list[FloatArray] | None = None) -> TrimLaw:
    """The shared trim LQR, after checking that all trims have one linearisation.

    Parameters
    ----------
    model
        The 3D model.
    config
        Tracking weights.
    velocities
        Trim velocities (2,) to check against rest; None checks none.

    Raises
    ------
    InfeasibleError
        If a trim's linearisation differs from the rest trim's.
    """
    a, b = trim_jacobians(model)
    for velocity in velocities or []:
        av, bv = trim_jacobians(model, velocity)
        scale = max(np.max(np.abs(a)), np.max(np.abs(b)))
        if max(np.max(np.abs(av - a)), np.max(np.abs(bv - b))) > TRIM_MODEL_RTOL * scale:
            raise InfeasibleError(
                f"trim with velocity {list(np.round(velocity, 6))} m/s has another linearisation than rest; "
                "one trim gain cannot serve all trims"
            )
    gain, riccati = lqr(a, b, config.Q, config.R)
    return TrimLaw(
        gain=_symmetrised(gain, turn_gains),
        riccati=_symmetrised(riccati, turn_shapes),
        a=a,
        b=b,
    )


def plan_state(primitive: Primitive, times: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Planned full state (M, 8) and its derivative at any times (clamped to [0, T]).

    Uses the exact piecewise-quintic Hermite form of the primitive's samples.
    """
    tau = np.clip(np.asarray(times, dtype=float), 0.0, primitive.duration_s)
    value = np.hstack([primitive.position[:, :2], primitive.shape[:, :2]])
    rate = np.hstack([primitive.position[:, 2:], primitive.shape[:, 2:]])
    acc = np.hstack([primitive.acceleration, primitive.shape_acceleration])
    q, qd, qdd = (hermite.interpolate(primitive.t, value, rate, acc, tau, k) for k in range(3))
    state = np.hstack([q[:, :2], qd[:, :2], q[:, 2:], qd[:, 2:]])
    derivative = np.hstack([qd[:, :2], qdd[:, :2], qd[:, 2:], qdd[:, 2:]])
    return state, derivative


def averaged_feedforward(
    primitive: Primitive, model: Ballbot3D, controller: BalancingController, period_s: float
) -> FloatArray:
    """(N, 2) inverse feed-forward lean averaged over ``[t, t + period_s]`` at each sample time.

    Beyond the end the primitive rests in its end trim (zero feed-forward).
    """
    nodes, weights = np.polynomial.legendre.leggauss(FEEDFORWARD_NODES)
    nodes, weights = 0.5 * (nodes + 1.0), 0.5 * weights
    times = (primitive.t[:, None] + period_s * nodes[None, :]).reshape(-1)
    state, derivative = plan_state(primitive, times)
    lean = feedforward_lean(controller, state, plan_torque(model, state, derivative))
    return np.einsum("k,nkc->nc", weights, lean.reshape(primitive.samples, FEEDFORWARD_NODES, 2))


def level_schedule(t: FloatArray, goal_ratio: float) -> FloatArray:
    """ρ(t) = γ^(2 t / t_f): 1 at the start, γ² at the end, geometric in between."""
    t = np.asarray(t, dtype=float)
    return goal_ratio ** (2.0 * t / t[-1])


def synthesize_policy(
    primitive: Primitive,
    model: Ballbot3D,
    controller: BalancingController,
    law: TrimLaw,
    config: PolicyConfig,
    jacobians: ca.Function | None = None,
) -> Policy:
    """Tracking law, feed-forward and domains of one primitive (see the module docstring).

    ``jacobians`` is :func:`~ballbotnav.control.tracking.reduced_jacobians_function`
    of ``model`` if already built (it is shared by all primitives).
    """
    x = primitive.full_state
    xdot = primitive.full_state_derivative
    t = primitive.t
    if primitive.is_trim:
        n = t.size
        gain = np.broadcast_to(law.gain, (n, 2, 4)).copy()
        cost = np.broadcast_to(law.riccati, (n, 4, 4)).copy()
    else:
        a, b = linearize_reduced(model, x, xdot, jacobians)
        designed = design_tracking_law(
            t, a, b, config.tracking, (law.gain, law.riccati), (law.gain, law.riccati)
        )
        gain, cost = designed.gain, designed.cost
    if not np.all(np.isfinite(gain)) or not np.all(np.linalg.eigvalsh(cost)[:, 0] > 0.0):
        raise InfeasibleError(f"primitive '{primitive.name}': the Riccati solution is not positive definite")
    if config.tracking.feedforward == "inverse" and not primitive.is_trim:
        lean = averaged_feedforward(primitive, model, controller, config.tracking.outer_period_s)
    else:
        lean = primitive.shape[:, :2].copy()
    domains = config.domains
    normaliser = np.linalg.inv(law.riccati)[0, 0]
    rho = level_schedule(t, domains.goal_ratio)
    domain_p = cost * normaliser / (domains.scale_m**2 * rho[:, None, None])
    domain_p[0] = law.unit_shape / domains.scale_m**2
    domain_p[-1] = law.unit_shape / (domains.scale_m * domains.goal_ratio) ** 2
    domain_p = 0.5 * (domain_p + np.swapaxes(domain_p, 1, 2))
    return Policy(
        name=primitive.name,
        primitive=primitive.name,
        role=primitive.role,
        duration_s=primitive.duration_s,
        t=t,
        center=primitive.position,
        gain=gain,
        lean=lean,
        domain_P=domain_p,
        outer_P=domain_p / domains.outer_ratio**2,
        shape=primitive.shape,
        acceleration=primitive.acceleration,
    )


def synthesize_policies(
    primitives: PrimitiveSet,
    config: PolicyConfig,
    params: BallbotParams,
    balancing: BalancingConfig,
    progress: ProgressCallback | None = None,
) -> PolicySet:
    """Stage function of ``synthesize-policies``: one policy per primitive.

    Parameters
    ----------
    primitives
        The designed primitive set.
    config
        Tracking weights and domain sizes.
    params
        Physical parameters (the design model).
    balancing
        The inner balancing loop's weights (for the feed-forward inversion).
    progress
        Called as ``progress("synthesize", done, total)``.

    Returns
    -------
    PolicySet
        At the configured trim-domain scale ``config.domains.scale_m``.

    Raises
    ------
    InfeasibleError
        If the trims do not share one linearisation or a Riccati solution
        loses definiteness; the message names the primitive.
    """
    report = progress or no_progress
    model = Ballbot3D(params)
    controller = BalancingController(params, balancing)
    law = trim_law(model, config.tracking, [p.start_velocity for p in primitives.trims])
    jacobians = reduced_jacobians_function(model)
    total = len(primitives)
    policies = []
    for done, primitive in enumerate(primitives, start=1):
        policies.append(synthesize_policy(primitive, model, controller, law, config, jacobians))
        report("synthesize", done, total)
    return PolicySet(
        policies=tuple(policies),
        domain_scale_m=config.domains.scale_m,
        trim_shape=law.unit_shape,
        goal_ratio=config.domains.goal_ratio,
        outer_ratio=config.domains.outer_ratio,
        outer_period_s=config.tracking.outer_period_s,
    )
