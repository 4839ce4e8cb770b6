"""Quintic Hermite pieces: exact reproduction, C² joins, the Radau rule."""

from __future__ import annotations

import numpy as np
import pytest

from ballbotnav.primitives import hermite

EXACT_TOL = 1e-10
"""Round-off level for exact polynomial identities."""


def test_basis_meets_the_hermite_conditions() -> None:
    ends = np.array([0.0, 1.0])
    table = np.stack([hermite.basis(ends, k) for k in range(3)])  # (derivative, end, basis)
    expected = np.zeros((3, 2, 6))
    for end in range(2):
        for k in range(3):
            expected[k, end, 3 * end + k] = 1.0
    np.testing.assert_allclose(table, expected, atol=EXACT_TOL)


def test_interpolate_reproduces_a_quintic_exactly() -> None:
    rng = np.random.default_rng(4)
    coefficients = rng.normal(size=(6, 3))
    poly = [np.polynomial.Polynomial(coefficients[:, j]) for j in range(3)]

    def values(t: np.ndarray, k: int) -> np.ndarray:
        return np.stack([p.deriv(k)(t) if k else p(t) for p in poly], axis=1)

    knots = np.sort(np.concatenate([[0.0, 2.0], rng.uniform(0.0, 2.0, 7)]))
    t = np.linspace(0.0, 2.0, 333)
    for k in range(4):
        got = hermite.interpolate(knots, values(knots, 0), values(knots, 1), values(knots, 2), t, k)
        np.testing.assert_allclose(got, values(t, k), atol=1e-8 * 10**k)


def test_interpolant_is_c2_across_knots() -> None:
    rng = np.random.default_rng(5)
    knots = np.linspace(0.0, 1.0, 6)
    value, rate, acc = (rng.normal(size=(6, 2)) for _ in range(3))
    eps = 1e-11
    inner = knots[1:-1]
    for k in range(3):
        left = hermite.interpolate(knots, value, rate, acc, inner - eps, k)
        right = hermite.interpolate(knots, value, rate, acc, inner + eps, k)
        np.testing.assert_allclose(left, right, atol=1e-6)
        expected = (value, rate, acc)[k][1:-1]
        np.testing.assert_allclose(hermite.interpolate(knots, value, rate, acc, inner, k), expected, atol=1e-9)


@pytest.mark.parametrize("degree", range(5))
def test_radau_rule_is_exact_to_degree_four(degree: int) -> None:
    nodes, weights = hermite.radau_iia()
    assert nodes[-1] == 1.0
    np.testing.assert_allclose(weights @ nodes**degree, 1.0 / (degree + 1), atol=EXACT_TOL)
