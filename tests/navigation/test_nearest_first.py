"""``nearest_first`` is the stable argsort's first columns, ties included (brute force: numpy's sort)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from ballbotnav.planning.approach import nearest_first

LEVELS = 6
"""Distances drawn from this many values, so that ties are common."""


@settings(max_examples=200, deadline=None)
@given(
    arrays(np.int64, st.tuples(st.integers(0, 7), st.integers(1, 30)), elements=st.integers(0, LEVELS - 1)),
    st.integers(0, 35),
)
def test_equals_the_stable_argsort(levels: np.ndarray, count: int) -> None:
    distance = levels.astype(float) / LEVELS
    want = np.argsort(distance, axis=1, kind="stable")[:, :count]
    np.testing.assert_array_equal(nearest_first(distance, count), want)


def test_on_a_large_random_table() -> None:
    rng = np.random.default_rng(3)
    distance = rng.random((500, 900))
    distance[:, 10] = distance[:, 20]
    np.testing.assert_array_equal(nearest_first(distance, 8), np.argsort(distance, axis=1, kind="stable")[:, :8])
