"""The start-domain index names exactly the instances whose start domain contains a state."""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from ballbotnav.library.instances import Library
from ballbotnav.planning.start_lookup import StartLookup


def _brute_force(library: Library, state: np.ndarray) -> np.ndarray:
    error = state - library.start_center
    levels = np.einsum("ni,nij,nj->n", error, library.start_shapes(), error)
    return np.flatnonzero(levels <= 1.0)


def test_lookup_equals_brute_force_near_start_domains(lab_library: Library) -> None:
    lookup = StartLookup.build(lab_library)
    assert len(lookup) == len(lab_library)
    rng = np.random.default_rng(11)
    nodes = rng.choice(len(lab_library), 300)
    # states inside, on the edge of and just outside start domains, and anywhere
    inside = np.array([lab_library.start_domain(k).sample_interior(1, rng)[0] for k in nodes[:100]])
    surface = np.array([lab_library.start_domain(k).sample_surface(1, rng)[0] for k in nodes[100:200]])
    outside = np.array([lab_library.start_domain(k).scaled(1.05).sample_surface(1, rng)[0] for k in nodes[200:]])
    anywhere = np.column_stack([rng.uniform(-0.5, 4.0, (200, 2)), rng.uniform(-0.6, 0.6, (200, 2))])
    hits = 0
    for state in np.concatenate([inside, surface, outside, anywhere]):
        found = lookup.containing(state)
        np.testing.assert_array_equal(found, _brute_force(lab_library, state))
        hits += found.size > 0
    assert hits >= 100


@given(
    x=st.floats(-1.0, 4.5), y=st.floats(-1.0, 4.5), vx=st.floats(-0.8, 0.8), vy=st.floats(-0.8, 0.8)
)
def test_lookup_property(lab_library: Library, x: float, y: float, vx: float, vy: float) -> None:
    state = np.array([x, y, vx, vy])
    lookup = StartLookup.build(lab_library)
    np.testing.assert_array_equal(lookup.containing(state), _brute_force(lab_library, state))


def test_lookup_of_non_finite_state_is_empty(lab_library: Library) -> None:
    assert StartLookup.build(lab_library).containing([np.nan, 0.0, 0.0, 0.0]).size == 0
