"""The ``model`` report: parameters, planar linearisations and balancing gains.

A pure function from configuration sections to a plain dictionary (JSON-able),
used by ``ballbotnav model``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ballbotnav.config import to_plain
from ballbotnav.control.balancing import BalancingController
from ballbotnav.control.settings import BalancingConfig
from ballbotnav.model.params import BallbotParams
from ballbotnav.types import PLANAR_COLUMNS

PLANE_DESCRIPTIONS = {
    "x": "motion along x, body pitch, inertia I_yy",
    "y": "motion along y, body roll, inertia I_xx",
}


def eigen_pairs(values: np.ndarray) -> list[list[float]]:
    """Eigenvalues as ``[re, im]`` pairs, sorted by decreasing real part then imaginary part."""
    values = np.asarray(values, dtype=complex)
    order = np.lexsort((-values.imag, -values.real))
    return [[float(values[i].real), float(values[i].imag)] for i in order]


def model_report(params: BallbotParams, balancing: BalancingConfig) -> dict[str, Any]:
    """Build the report of the ``model`` command.

    Parameters
    ----------
    params
        Physical parameters (``model`` section).
    balancing
        LQR weights (``balancing`` section).

    Returns
    -------
    dict
        ``params`` and ``balancing`` (the resolved sections) and
        ``planes.x`` / ``planes.y``, each with ``description``, ``state``,
        ``body_inertia_kgm2``, ``A`` (4x4), ``B`` (4), ``open_loop_eigenvalues``,
        ``K`` (4), ``closed_loop_eigenvalues`` (lists of ``[re, im]``) and
        ``lean_acceleration_m_s2_per_rad`` (steady ball acceleration per rad of lean).
    """
    controller = BalancingController(params, balancing)
    planes: dict[str, Any] = {}
    for axis, gain in controller.gains.items():
        a, b, _ = params.planar_constants(axis)
        planes[axis] = {
            "description": PLANE_DESCRIPTIONS[axis],
            "state": list(PLANAR_COLUMNS),
            "body_inertia_kgm2": params.body_inertia(axis),
            "A": gain.A.tolist(),
            "B": gain.B.tolist(),
            "open_loop_eigenvalues": eigen_pairs(gain.open_loop_eigenvalues),
            "K": gain.K.tolist(),
            "closed_loop_eigenvalues": eigen_pairs(gain.closed_loop_eigenvalues),
            "lean_acceleration_m_s2_per_rad": b * params.gravity_m_s2 / (a + b),
        }
    return {"params": to_plain(params), "balancing": to_plain(balancing), "planes": planes}
