"""The fast palette (issue #17): cruises at 1.0 and (diagonally) 1.5 m/s, near-minimum-time moves.

The default palette (:func:`~ballbotnav.primitives.palette.default_primitive_specs`)
cruises at 0.25 and 0.5 m/s and its fastest rest-to-rest moves take 1.3-2.4
times the minimum time of the same distance (``ballbotnav limit``). This
palette is opt-in (``configs/fast.yaml``, :func:`fast_palette_config`): the
same grid (d = 0.5 m), the same planner and end conditions (so its junctions
are graceful too, see below), but

* trims along +x and the diagonal at :data:`FAST_SPEED_M_S`, and along the
  diagonal at :data:`RAPID_SPEED_M_S` too (a constant-velocity trim needs no
  lean at all; what limits the speed is the distance its start and stop
  take). There is no 1.5 m/s trim along the axes: it would cover its grid
  step in 0.33 s, too short for its domain to contract into its goal domain
  (11 of 352 samples fail at 0.15 m, margin -0.073, and with it ``verify``
  finds no scale down to 0.02 m at which the whole palette passes; the
  diagonal one, 0.47 s, passes);
* starts and stops whose distance is a whole number of grid steps, one
  step beyond what the lean bound needs so that their ends stay gentle:
  1.5 m (x) and 1.41 m (diagonal) to 1.0 m/s, 2.83 m (diagonal) to 1.5 m/s;
* speed changes between the two diagonal speeds and 45° bends at 1.0 m/s (over
  (4, 2) grid steps), so a route along an axis and a diagonal keeps its speed;
* rest-to-rest moves for every displacement up to 8 grid steps along each
  axis (the first quadrant's; the quarter turns give the rest), each within
  about 1.1-1.25 times its minimum time, so a route of up to 4 m along each
  axis is a single move (:data:`LONG_MOVES_S` holds those of 5 to 8 steps:
  with only the moves up to 4 steps, routes in a 6 m room that were longer
  stopped half-way, up to 1.71 times the minimum time);
* the default palette's four bridging moves.

Every duration was chosen a few per cent above the shortest that the shape
planner solves within :data:`FAST_LEAN_BOUND_DEG` (below the model's 5°
limit, so that the tracking law's corrections keep the closed-loop lean
within 5°), and lengthened where the feed-forward lean moved by more than
about 0.02° in the first or last outer period: a junction adds both ends,
and issue #17 allows 0.05° at a handover. The displacements are given in
grid steps and the durations in seconds, so the palette is tied to
d = :data:`FAST_DISTANCE_PARAMETER_M`.
"""

from __future__ import annotations

import math

from ballbotnav.primitives.palette import PaletteConfig, PrimitiveSpec

FAST_SPEED_M_S = 1.0
"""Cruise speed of the 'fast' trims (m/s)."""

RAPID_SPEED_M_S = 1.5
"""Cruise speed of the 'rapid' (diagonal) trim (m/s): the palette's fastest; ``configs/fast.yaml``
raises ``model.trim_speed_limit_m_s`` to it."""

FAST_LEAN_BOUND_DEG = 4.3
"""Largest planned lean of the fast palette (deg): 0.7° below the model's limit, room for the feedback."""

FAST_DISTANCE_PARAMETER_M = 0.5
"""Grid spacing d the fast palette's steps and durations are made for (m)."""

_R2 = math.sqrt(0.5)

LONG_MOVES_S: dict[tuple[int, int], float] = {
    (5, 0): 4.48,
    (5, 1): 4.58,
    (1, 5): 4.58,
    (5, 2): 4.68,
    (2, 5): 4.68,
    (5, 3): 4.89,
    (3, 5): 4.89,
    (5, 4): 5.1,
    (4, 5): 5.1,
    (5, 5): 5.41,
    (6, 1): 4.99,
    (1, 6): 4.99,
    (6, 2): 5.1,
    (2, 6): 5.1,
    (6, 3): 5.3,
    (3, 6): 5.3,
    (6, 4): 5.51,
    (4, 6): 5.51,
    (6, 5): 5.71,
    (5, 6): 5.71,
    (7, 0): 5.41,
    (7, 1): 5.41,
    (1, 7): 5.41,
    (7, 2): 5.51,
    (2, 7): 5.51,
    (7, 3): 5.61,
    (3, 7): 5.61,
    (7, 4): 5.82,
    (4, 7): 5.82,
    (7, 5): 6.02,
    (5, 7): 6.02,
    (7, 6): 6.23,
    (6, 7): 6.23,
    (7, 7): 6.44,
    (8, 1): 5.82,
    (1, 8): 5.82,
    (8, 2): 5.92,
    (2, 8): 5.92,
    (8, 3): 6.02,
    (3, 8): 6.02,
    (8, 4): 6.13,
    (4, 8): 6.13,
    (8, 5): 6.23,
    (5, 8): 6.23,
    (8, 6): 6.44,
    (6, 8): 6.44,
    (8, 7): 6.64,
    (7, 8): 6.64,
}
"""Durations (s) of the rest-to-rest moves of 5 to 8 grid steps along an axis (2.5-4 m), by displacement in grid
steps (the first quadrant's, both orders): each 3 % and 0.05 s above a duration the shape planner solves within
:data:`FAST_LEAN_BOUND_DEG`, found by lengthening in steps of 0.1 s from a first guess below the axis moves' trend,
and (5, 1) and (1, 5) 0.1 s more, whose ends made a junction step of 0.0504° (0.039° at most now, tested). With
them every displacement up to (8, 8) steps is a single move: the longest that fit a 6 m room's routes."""


def _x(v: float) -> tuple[float, float]:
    return (v, 0.0)


def _y(v: float) -> tuple[float, float]:
    return (0.0, v)


def _diag(v: float) -> tuple[float, float]:
    return (v * _R2, v * _R2)


def _move_name(i: int, j: int) -> str:
    """The name of the rest-to-rest move by (i, j) grid steps: ``move_x5``, ``move_diag7``, ``move_x6_y1``."""
    return f"move_x{i}" if j == 0 else f"move_diag{i}" if i == j else f"move_x{i}_y{j}"


def fast_primitive_specs() -> tuple[PrimitiveSpec, ...]:
    """The fast palette's primitives (first quadrant, d = 0.5 m); see the module docstring.

    Returns
    -------
    tuple[PrimitiveSpec, ...]
        4 trims (rest; cruises along +x at 1.0 m/s and along the diagonal at
        1.0 and 1.5 m/s) and the maneuvers joining them.
    """
    fast, rapid = FAST_SPEED_M_S, RAPID_SPEED_M_S
    zero = (0.0, 0.0)
    m = "maneuver"
    return (
        # trims
        PrimitiveSpec("rest", "trim", (0, 0), zero, zero),
        PrimitiveSpec("cruise_x_fast", "trim", (1, 0), _x(fast), _x(fast)),
        PrimitiveSpec("cruise_diag_fast", "trim", (1, 1), _diag(fast), _diag(fast)),
        PrimitiveSpec("cruise_diag_rapid", "trim", (1, 1), _diag(rapid), _diag(rapid)),
        # rest-to-rest moves: every displacement up to (4, 4) grid steps
        PrimitiveSpec("move_x1", m, (1, 0), zero, zero, 2.4),
        PrimitiveSpec("move_x2", m, (2, 0), zero, zero, 3.1),
        PrimitiveSpec("move_x3", m, (3, 0), zero, zero, 3.6),
        PrimitiveSpec("move_x4", m, (4, 0), zero, zero, 4.1),
        PrimitiveSpec("move_diag1", m, (1, 1), zero, zero, 2.8),
        PrimitiveSpec("move_diag2", m, (2, 2), zero, zero, 3.6),
        PrimitiveSpec("move_diag3", m, (3, 3), zero, zero, 4.3),
        PrimitiveSpec("move_knight_x", m, (2, 1), zero, zero, 3.3),
        PrimitiveSpec("move_knight_y", m, (1, 2), zero, zero, 3.3),
        PrimitiveSpec("move_long_knight_x", m, (3, 1), zero, zero, 3.8),
        PrimitiveSpec("move_long_knight_y", m, (1, 3), zero, zero, 3.8),
        PrimitiveSpec("move_x3_y2", m, (3, 2), zero, zero, 3.9),
        PrimitiveSpec("move_x2_y3", m, (2, 3), zero, zero, 3.9),
        PrimitiveSpec("move_x4_y1", m, (4, 1), zero, zero, 4.3),
        PrimitiveSpec("move_x1_y4", m, (1, 4), zero, zero, 4.3),
        PrimitiveSpec("move_x4_y2", m, (4, 2), zero, zero, 4.4),
        PrimitiveSpec("move_x2_y4", m, (2, 4), zero, zero, 4.4),
        PrimitiveSpec("move_x4_y3", m, (4, 3), zero, zero, 4.6),
        PrimitiveSpec("move_x3_y4", m, (3, 4), zero, zero, 4.6),
        PrimitiveSpec("move_diag4", m, (4, 4), zero, zero, 4.9),
        # longer straight and diagonal rest-to-rest moves: 3 and 4 m, 4.24 and 5.66 m
        PrimitiveSpec("move_x6", m, (6, 0), zero, zero, 5.05),
        PrimitiveSpec("move_x8", m, (8, 0), zero, zero, 5.9),
        PrimitiveSpec("move_diag6", m, (6, 6), zero, zero, 6.0),
        PrimitiveSpec("move_diag8", m, (8, 8), zero, zero, 6.9),
        # every other displacement up to (8, 8) grid steps
        *(PrimitiveSpec(_move_name(i, j), m, (i, j), zero, zero, t) for (i, j), t in LONG_MOVES_S.items()),
        # bridging moves onto the refinement grids' sub-lattices (d/2, d/4), as in the default palette
        PrimitiveSpec("bridge_x_half", m, (1, 0), zero, zero, 2.0, divisor=2),
        PrimitiveSpec("bridge_x_quarter", m, (1, 0), zero, zero, 1.5, divisor=4),
        PrimitiveSpec("bridge_diag_half", m, (1, 1), zero, zero, 2.25, divisor=2),
        PrimitiveSpec("bridge_diag_quarter", m, (1, 1), zero, zero, 1.75, divisor=4),
        # starts and stops: one grid step beyond what the lean bound needs, so the ends stay gentle
        PrimitiveSpec("start_x_fast", m, (3, 0), zero, _x(fast), 2.7),
        PrimitiveSpec("stop_x_fast", m, (3, 0), _x(fast), zero, 2.7),
        PrimitiveSpec("start_diag_fast", m, (2, 2), zero, _diag(fast), 2.8),
        PrimitiveSpec("stop_diag_fast", m, (2, 2), _diag(fast), zero, 2.8),
        PrimitiveSpec("start_diag_rapid", m, (4, 4), zero, _diag(rapid), 3.6),
        PrimitiveSpec("stop_diag_rapid", m, (4, 4), _diag(rapid), zero, 3.6),
        # speed changes between 1.0 and 1.5 m/s (diagonal)
        PrimitiveSpec("speed_up_diag", m, (3, 3), _diag(fast), _diag(rapid), 1.7),
        PrimitiveSpec("slow_down_diag", m, (3, 3), _diag(rapid), _diag(fast), 1.7),
        # 45° bends between the axis and the diagonal at 1.0 m/s
        PrimitiveSpec("bend_x_to_diag", m, (4, 2), _x(fast), _diag(fast), 2.4),
        PrimitiveSpec("bend_diag_to_x", m, (4, 2), _diag(fast), _x(fast), 2.4),
        PrimitiveSpec("bend_y_to_diag", m, (2, 4), _y(fast), _diag(fast), 2.4),
        PrimitiveSpec("bend_diag_to_y", m, (2, 4), _diag(fast), _y(fast), 2.4),
    )


def fast_palette_config() -> PaletteConfig:
    """The ``primitives`` section of ``configs/fast.yaml``: the fast palette on the default planner."""
    return PaletteConfig(
        distance_parameter_m=FAST_DISTANCE_PARAMETER_M,
        lean_bound_deg=FAST_LEAN_BOUND_DEG,
        primitives=fast_primitive_specs(),
    )
