"""The ``model`` report (stage function) and its command-line function."""

from __future__ import annotations

import json

import numpy as np

from ballbotnav.control.balancing import BalancingConfig
from ballbotnav.model.params import BallbotParams
from ballbotnav.stages.model_report import eigen_pairs, model_report

EIG_ATOL = 1e-3
REL_TOL = 1e-3


def test_report_structure_and_numbers() -> None:
    report = model_report(BallbotParams(), BalancingConfig())
    assert report["params"]["ball_radius_m"] == 0.1058
    assert set(report["planes"]) == {"x", "y"}
    y = report["planes"]["y"]  # I_xx = 12.59, the reference inertia
    assert np.array(y["A"]).shape == (4, 4) and len(y["B"]) == 4 and len(y["K"]) == 4
    np.testing.assert_allclose(np.array(y["A"])[2:, 1], [-171.82, 24.36], rtol=REL_TOL)
    np.testing.assert_allclose(y["B"], [0, 0, 5.071, -0.491], rtol=REL_TOL)
    np.testing.assert_allclose(y["open_loop_eigenvalues"], [[4.9355, 0], [0, 0], [0, 0], [-4.9355, 0]], atol=EIG_ATOL)
    np.testing.assert_allclose(y["K"], [-1, -173.19, -2.027, -48.67], rtol=REL_TOL)
    np.testing.assert_allclose(
        y["closed_loop_eigenvalues"], [[-1.089, 0.381], [-1.089, -0.381], [-3.87, 0], [-7.59, 0]], atol=EIG_ATOL
    )
    assert report["planes"]["x"]["body_inertia_kgm2"] == 12.48
    json.dumps(report)  # plain data only


def test_eigen_pairs_sorting() -> None:
    assert eigen_pairs(np.array([-1 - 2j, 3, -1 + 2j])) == [[3.0, 0.0], [-1.0, 2.0], [-1.0, -2.0]]
