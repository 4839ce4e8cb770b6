"""The bucketed goal lookup names exactly the trims a full scan of every goal domain does."""

from __future__ import annotations

import numpy as np

from ballbotnav.library.instances import Library
from ballbotnav.planning.goal_lookup import GoalLookup


def _scan(library: Library, trims: np.ndarray, state: np.ndarray) -> np.ndarray:
    error = state - library.goal_center[trims]
    levels = np.einsum("ni,nij,nj->n", error, library.goal_shapes(trims), error)
    return trims[levels <= 1.0]


def test_goal_lookup_equals_the_full_scan(lab_planner) -> None:
    library, trims = lab_planner.library, lab_planner.trim_nodes
    lookup = GoalLookup.build(library, trims)
    rng = np.random.default_rng(4)
    # goal-domain centres (with small offsets), grid points and uniform states, at rest and moving
    centres = library.goal_center[rng.choice(trims, 200)] + rng.normal(0.0, 0.05, (200, 4))
    grid = np.c_[np.round(rng.uniform(0, 3.5, (100, 2)) / 0.5) * 0.5, np.zeros((100, 2))]
    uniform = np.c_[rng.uniform(-0.5, 4.0, (200, 2)), rng.uniform(-0.3, 0.3, (200, 2))]
    hits = 0
    for state in np.concatenate([centres, grid, uniform]):
        got, distance = lookup.containing(library, state)
        want = _scan(library, trims, state)
        np.testing.assert_array_equal(got, want)
        np.testing.assert_array_equal(distance, np.linalg.norm(state - library.goal_center[want], axis=1))
        hits += got.size > 0
    assert hits > 100


def test_planner_goal_set_uses_the_lookup(lab_planner, lab_goal) -> None:
    state = np.array([*lab_goal, 0.0, 0.0])
    np.testing.assert_array_equal(lab_planner.goal_set(lab_goal), _scan(lab_planner.library, lab_planner.trim_nodes, state))
