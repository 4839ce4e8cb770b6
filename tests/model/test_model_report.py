"""The ``model`` report (stage function) and its command-line function."""

from __future__ import annotations

import json

import numpy as np
import reference_numbers as ref

from ballbotnav.control.settings import BalancingConfig
from ballbotnav.model.params import BallbotParams
from ballbotnav.stages.model_report import eigen_pairs, model_report

EIG_ATOL = 1e-3
REL_TOL = 1e-3


def pairs(values: tuple[complex, ...]) -> list[list[float]]:
    """Eigenvalues as the report's ``[re, im]`` pairs."""
    return [[complex(v).real, complex(v).imag] for v in values]


def test_report_structure_and_numbers() -> None:
    report = model_report(BallbotParams(), BalancingConfig())
    assert report["params"]["ball_radius_m"] == ref.PUBLISHED_PARAMS["ball_radius_m"]
    assert set(report["planes"]) == {"x", "y"}
    y = report["planes"]["y"]  # I_xx, the reference inertia of docs/method.md §2.5
    assert np.array(y["A"]).shape == (4, 4) and len(y["B"]) == 4 and len(y["K"]) == 4
    assert y["body_inertia_kgm2"] == ref.REFERENCE_INERTIA_KGM2
    np.testing.assert_allclose(np.array(y["A"])[2:, 1], np.array(ref.PLANAR_A_LOWER)[:, 1], rtol=REL_TOL)
    np.testing.assert_allclose(y["B"], ref.PLANAR_B, rtol=REL_TOL)
    np.testing.assert_allclose(y["open_loop_eigenvalues"], pairs(ref.OPEN_LOOP_EIGENVALUES), atol=EIG_ATOL)
    np.testing.assert_allclose(y["K"], ref.BALANCING_GAIN, rtol=REL_TOL)
    np.testing.assert_allclose(y["closed_loop_eigenvalues"], pairs(ref.CLOSED_LOOP_EIGENVALUES), atol=EIG_ATOL)
    assert report["planes"]["x"]["body_inertia_kgm2"] == ref.PUBLISHED_PARAMS["body_inertia_yy_kgm2"]
    json.dumps(report)  # plain data only


def test_eigen_pairs_sorting() -> None:
    assert eigen_pairs(np.array([-1 - 2j, 3, -1 + 2j])) == [[3.0, 0.0], [-1.0, 2.0], [-1.0, -2.0]]
