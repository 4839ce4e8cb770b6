"""A building's library is exported as an even subsample of its start domains and routes, not all of them."""

from __future__ import annotations

import numpy as np
import pytest

from ballbotnav.export import topics
from ballbotnav.export.topics import LIBRARY_OUTLINE_POINTS, evenly


def test_evenly_keeps_the_first_and_last_and_all_of_a_few() -> None:
    nodes = np.arange(10, 110)
    picked = evenly(nodes, 7)
    assert picked.size == 7 and picked[0] == 10 and picked[-1] == 109 and np.all(np.diff(picked) > 0)
    np.testing.assert_array_equal(evenly(nodes[:5], 7), nodes[:5])


def test_library_and_tree_markers_are_capped(lab_library, lab_tree, lab_map, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(topics, "MAX_EXPORTED_DOMAINS", 3)
    monkeypatch.setattr(topics, "MAX_EXPORTED_POINTS", 11)
    records = topics.library_records(lab_library, lab_map, lab_tree)
    markers = {marker["ns"]: marker for record in records if record.topic != topics.MAP for marker in record.message["markers"]}
    domains = [m for name, m in markers.items() if name.startswith("start_domains@")]
    starts = [m for name, m in markers.items() if name.startswith("starts@")]
    assert domains and all(len(m["points"]) == 3 * 2 * LIBRARY_OUTLINE_POINTS for m in domains)
    assert all(len(m["points"]) == 11 for m in starts)
    assert len(markers["routes"]["points"]) == 2 * 11
