"""The template-level containment groups: the dense (goal domain, start domain) table equals the sorted keys."""

from __future__ import annotations

import numpy as np
import pytest

from ballbotnav.graph import build
from ballbotnav.graph.settings import GraphConfig
from ballbotnav.library.instances import Library


def _triples(library: Library, relation: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    present = np.flatnonzero(np.bincount(library.template, minlength=len(library.templates)))
    triples = build._graceful_triples if relation == "gracefully_prepares" else build._prepares_triples
    first, second, offset, _ = triples(library.templates, present, library.grid_spacing_m, GraphConfig().tolerance)
    return first, second, offset


@pytest.mark.parametrize("relation", ["gracefully_prepares", "prepares"])
def test_dense_groups_give_the_levels_of_the_sorted_keys(
    lab_library: Library, relation: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Same levels, bit for bit, with the dense groups as with the sort of the packed keys."""
    first, second, offset = _triples(lab_library, relation)
    if relation == "gracefully_prepares":  # one offset per domain pair: the table is used
        assert build._junction_groups(lab_library.templates, first, second, offset) is not None
    levels = build._containment_levels(lab_library.templates, first, second, offset, lab_library.grid_spacing_m)
    monkeypatch.setattr(build, "_junction_groups", lambda *args: None)
    sorted_keys = build._containment_levels(lab_library.templates, first, second, offset, lab_library.grid_spacing_m)
    np.testing.assert_array_equal(levels, sorted_keys)


def test_dense_groups_partition_like_the_keys(lab_library: Library) -> None:
    """Two triples share a dense group exactly when they share (shapes, centres, offset)."""
    first, second, offset = _triples(lab_library, "gracefully_prepares")
    member, group = build._junction_groups(lab_library.templates, first, second, offset)
    t = lab_library.templates
    rows = np.concatenate(
        [t.goal_shape[first].reshape(first.size, -1), t.goal_center[first], t.start_shape[second].reshape(first.size, -1),
         t.start_center[second], offset],
        axis=1,
    )
    kinds = build._row_kinds(rows)[0]
    np.testing.assert_array_equal(group[member], np.arange(member.size))
    # the same partition: the map group -> kind is one-to-one
    pairs = np.unique(np.stack([group, kinds], axis=1), axis=0)
    assert pairs.shape[0] == member.size == np.unique(kinds).size


def test_no_dense_groups_when_a_domain_pair_has_two_offsets(lab_library: Library) -> None:
    """A pair of domains met at two grid offsets is two groups: the table cannot tell them apart, so it is not used."""
    first, second, offset = _triples(lab_library, "gracefully_prepares")
    moved = offset[:1] + np.array([[1, 0]])
    first, second, offset = np.append(first, first[0]), np.append(second, second[0]), np.concatenate([offset, moved])
    assert build._junction_groups(lab_library.templates, first, second, offset) is None
    levels = build._containment_levels(lab_library.templates, first, second, offset, lab_library.grid_spacing_m)
    alone = build._containment_levels(
        lab_library.templates, first[-1:], second[-1:], offset[-1:], lab_library.grid_spacing_m
    )
    np.testing.assert_array_equal(levels[-1:], alone)
