"""The CSV export round-trips exactly: every number written is the number read back."""

from __future__ import annotations

import types
from pathlib import Path

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ballbotnav.export.csv_file import COLUMNS, EVENT_SEPARATOR, read_csv, write_csv
from ballbotnav.export.series import run_series

FUZZ = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
finite = st.floats(allow_nan=False, allow_infinity=False, width=64)
KINDS = ("start", "handover", "domain_exit", "switch", "balancing", "goal_reached")


@st.composite
def runs(draw: st.DrawFn) -> types.SimpleNamespace:
    count = draw(st.integers(min_value=1, max_value=12))
    steps = draw(st.lists(st.floats(min_value=1e-6, max_value=10.0), min_size=count, max_size=count))
    t = np.cumsum(steps)
    state = np.array(draw(st.lists(st.lists(finite, min_size=8, max_size=8), min_size=count, max_size=count)))
    lean = np.array(draw(st.lists(st.lists(finite, min_size=2, max_size=2), min_size=count, max_size=count)))
    policy = np.array(draw(st.lists(st.integers(min_value=-1, max_value=50), min_size=count, max_size=count)))
    ticks = draw(st.lists(st.integers(min_value=0, max_value=count - 1), max_size=6))
    events = sorted((float(t[i]), draw(st.sampled_from(KINDS)), int(policy[i])) for i in ticks)
    table = types.SimpleNamespace(time_s=np.array([e[0] for e in events]), kind=[e[1] for e in events],
                                  node=np.array([e[2] for e in events], dtype=np.int64))
    return types.SimpleNamespace(t=t, state=state, lean_ref=lean, policy=policy, events=table)


@FUZZ
@given(run=runs())
def test_csv_round_trip(tmp_path: Path, run: types.SimpleNamespace) -> None:
    series = run_series(run)
    target = tmp_path / "run.csv"
    assert write_csv(target, series) == len(series)
    back = read_csv(target)
    assert tuple(back) == COLUMNS
    np.testing.assert_array_equal(back["t_s"], series.t)
    np.testing.assert_array_equal(np.column_stack([back[c] for c in COLUMNS[1:9]]), series.state)
    np.testing.assert_array_equal(np.column_stack([back[c] for c in COLUMNS[9:11]]), series.lean_ref)
    np.testing.assert_array_equal(back["node"], series.policy)
    np.testing.assert_array_equal(back["node_time_s"], series.timer)  # NaN (empty cell) while balancing
    assert np.isnan(back["ref_x_m"]).all()  # no library: no reference
    kinds = [k for cell in back["events"] for k in cell.split(EVENT_SEPARATOR) if k]
    assert sorted(kinds) == sorted(series.event_kind)
