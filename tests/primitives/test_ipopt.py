"""IPOPT outcomes: a converged solve passes its status through, any other is an InfeasibleError."""

from __future__ import annotations

import pytest

from ballbotnav.errors import InfeasibleError
from ballbotnav.primitives.ipopt import solve_outcome


class _Stats:
    def __init__(self, **stats: object) -> None:
        self._stats = stats

    def stats(self) -> dict[str, object]:
        return self._stats


def test_converged_solve_gives_status_and_iterations() -> None:
    assert solve_outcome(_Stats(return_status="Solve_Succeeded", iter_count=12), "x") == ("Solve_Succeeded", 12)


@pytest.mark.parametrize(
    ("stats", "shown"),
    [
        ({"return_status": "Infeasible_Problem_Detected", "iter_count": 7}, "Infeasible_Problem_Detected after 7"),
        ({}, "unknown after -1"),
    ],
)
def test_other_outcomes_name_the_subject_and_the_status(stats: dict[str, object], shown: str) -> None:
    with pytest.raises(InfeasibleError) as info:
        solve_outcome(_Stats(**stats), "minimum time of 1 m")
    assert str(info.value) == f"minimum time of 1 m: IPOPT returned {shown} iterations"
