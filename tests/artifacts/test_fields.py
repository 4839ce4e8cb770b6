"""The readers' value checks on stacks of shape matrices (``artifacts.fields.positive_definite``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from ballbotnav.artifacts import fields
from ballbotnav.errors import ArtifactError

PATH = Path("library.h5")


def _stack(count: int, size: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    factor = rng.normal(size=(count, size, size))
    return factor @ factor.transpose(0, 2, 1) + size * np.eye(size)


@pytest.mark.parametrize("size", [1, 2, 4, 8])
def test_a_symmetric_positive_definite_stack_passes_unchanged(size: int) -> None:
    stack = _stack(50, size, size)
    np.testing.assert_array_equal(fields.positive_definite(PATH, "domain_P", stack), stack)


@pytest.mark.parametrize(("size", "row", "column"), [(2, 0, 1), (4, 3, 1), (4, 0, 3), (8, 6, 2)])
def test_the_first_asymmetric_matrix_is_named(size: int, row: int, column: int) -> None:
    stack = _stack(40, size, 7)
    stack[17, row, column] += 1e-3 * np.abs(stack[17]).max()  # above the tolerance in either triangle
    stack[29, column, row] += 1e-3 * np.abs(stack[29]).max()
    with pytest.raises(ArtifactError, match=r"library\.h5: 'domain_P'\[17\] is not symmetric"):
        fields.positive_definite(PATH, "domain_P", stack)


def test_a_rounding_level_asymmetry_is_accepted_and_an_indefinite_matrix_named() -> None:
    stack = _stack(30, 4, 3)
    stack[5, 0, 2] *= 1.0 + 0.1 * fields.SYMMETRY_RTOL
    fields.positive_definite(PATH, "outer_P", stack)
    stack[11] = -stack[11]
    with pytest.raises(ArtifactError, match=r"'outer_P'\[11\] is not positive definite"):
        fields.positive_definite(PATH, "outer_P", stack)


def test_non_square_and_non_finite_stacks_are_refused() -> None:
    with pytest.raises(ArtifactError, match="square matrices"):
        fields.positive_definite(PATH, "domain_P", np.zeros((3, 4, 2)))
    stack = _stack(4, 4, 1)
    stack[2, 1, 1] = np.nan
    with pytest.raises(ArtifactError, match="domain_P"):
        fields.positive_definite(PATH, "domain_P", stack)
