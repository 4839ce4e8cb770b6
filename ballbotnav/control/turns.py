"""90° turns of the lean, apart from the tracking law so that placing policies needs no CasADi."""

from __future__ import annotations

import numpy as np

from ballbotnav.types import FloatArray


def lean_quarter_turn(turns: int) -> FloatArray:
    """(2, 2) map of the lean vector ``[roll, pitch]`` for a turn of ``turns`` × 90°.

    Pitch leans towards +x and roll towards +y, so the lean's direction in the
    plane is ``[pitch, roll]``, which turns like a position; in the order
    ``[roll, pitch]`` the map is ``S R2 S`` with the swap ``S``, which equals
    ``R2^T`` (exact 0/±1 entries).

    Parameters
    ----------
    turns
        The number of counter-clockwise quarter turns (any integer; taken modulo 4).

    Returns
    -------
    FloatArray
        The (2, 2) turn of ``[roll, pitch]``.
    """
    c, s = ((1, 0), (0, 1), (-1, 0), (0, -1))[int(turns) % 4]
    rotation = np.array([[c, -s], [s, c]], dtype=float)
    swap = np.array([[0.0, 1.0], [1.0, 0.0]])
    return swap @ rotation @ swap
