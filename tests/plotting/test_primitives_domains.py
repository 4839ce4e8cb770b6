"""Primitives in position space (Fig. 3a) and one policy's domain projection (Fig. 3b)."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.collections import PolyCollection

from ballbotnav.plotting import plot_policy_domains, plot_primitives, save_figure
from ballbotnav.plotting.axes import new_figure
from ballbotnav.policies.ellipsoid import Ellipsoid
from ballbotnav.policies.policy import turn_states

LEVEL_TOL = 1e-9
"""Domain outlines must lie on the exact projected ellipse to this level."""


def test_every_primitive_is_one_line_from_start_to_end(primitives) -> None:
    figure = plot_primitives(primitives)
    ax = figure.axes[0]
    assert len(ax.lines) == len(primitives) + 2, "one line per primitive, then the end and start markers"
    for line, primitive in zip(ax.lines, primitives):
        np.testing.assert_allclose(np.column_stack(line.get_data()), primitive.position[:, :2])
        assert line.get_linestyle() == ("--" if primitive.is_trim else "-")
    ends, starts = ax.lines[-2:]
    expected_ends = np.unique(np.round([p.end_state[:2] for p in primitives], 9), axis=0)
    np.testing.assert_allclose(ends.get_xydata(), expected_ends, atol=1e-9)
    np.testing.assert_allclose(starts.get_xydata(), [[0.0, 0.0]], atol=1e-9)
    assert starts.get_zorder() > ends.get_zorder(), "the common start is not hidden under end squares"
    colors = {line.get_color() for line, p in zip(ax.lines, primitives) if not p.is_trim}
    assert len(colors) > 1, "maneuvers are coloured by family"
    assert ax.get_xlabel() == "x [m]" and ax.get_ylabel() == "y [m]"
    assert ax.get_aspect() == 1.0
    assert "d = 0.5 m" in ax.get_title()
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    trims = sum(p.is_trim for p in primitives)
    assert f"trim: rest, cruise ({trims})" in labels
    assert f"{len(primitives) - trims} maneuvers" in ax.get_title()
    assert any(label.startswith("turn (") for label in labels)


def test_grid_lines_are_multiples_of_the_distance_parameter(primitives) -> None:
    ax = plot_primitives(primitives).axes[0]
    ax.get_figure().canvas.draw()
    d = primitives.distance_parameter_m
    ticks = np.concatenate([ax.get_xticks(), ax.get_yticks()])
    np.testing.assert_allclose(ticks / d, np.round(ticks / d), atol=1e-9)


def test_four_rotations_and_desired_paths(primitives) -> None:
    ax = plot_primitives(primitives, rotations=True, desired=True).axes[0]
    assert len(ax.lines) == 2 * 4 * len(primitives) + 2
    turn = primitives["turn_left_slow"]
    ends = np.array([np.column_stack(line.get_data())[-1] for line in ax.lines[:-2]])
    for k in range(4):
        expected = turn_states(turn.position[-1], k)[:2]
        assert np.min(np.linalg.norm(ends - expected, axis=1)) < 1e-12
    assert "4 orientations" in ax.get_title()


def test_primitive_subset_and_bad_rotations(primitives) -> None:
    ax = plot_primitives(primitives, names=["move_x1"], rotations=[0, 2]).axes[0]
    assert len(ax.lines) == 2 + 2
    with pytest.raises(ValueError, match="quarter turns"):
        plot_primitives(primitives, rotations=[5])


def test_plot_into_given_axes_returns_its_figure(primitives) -> None:
    figure = new_figure()
    left, right = figure.subplots(1, 2)
    assert plot_primitives(primitives, ax=right) is figure
    assert len(left.lines) == 0 and len(right.lines) == len(primitives) + 2


def test_domain_projection_has_shadows_at_the_requested_times(policies, tmp_path) -> None:
    policy = policies["turn_left_slow"]
    figure = plot_policy_domains(policy, times=4)
    ax = figure.axes[0]
    polys = [c for c in ax.collections if isinstance(c, PolyCollection)]
    assert len(polys) == 3, "sweep, D'(t), D(t)"
    sweep, outer, inner = polys
    assert len(inner.get_paths()) == 4 and len(outer.get_paths()) == 4
    times = np.linspace(0.0, policy.duration_s, 4)
    for path, t in zip(inner.get_paths(), times):
        sample = policy.sample([t])
        exact = Ellipsoid(sample.center[0], sample.domain_P[0]).project([0, 1])
        np.testing.assert_allclose(exact.level(path.vertices[:-1]), 1.0, atol=LEVEL_TOL)
    assert len(ax.patches) == 2, "start and goal domains"
    np.testing.assert_allclose(
        policy.start_domain.project([0, 1]).level(ax.patches[0].get_xy()[:-1]), 1.0, atol=LEVEL_TOL
    )
    np.testing.assert_allclose(np.column_stack(ax.lines[0].get_data()), policy.center[:, :2])
    assert ax.get_xlabel() == "x [m]" and ax.get_ylabel() == "y [m]"
    assert "turn_left_slow" in ax.get_title()
    written = save_figure(figure, tmp_path / "domains.svg")
    head = written.read_bytes()[:200]
    assert head.startswith(b"<?xml") and b"<svg" in written.read_bytes()[:2000]


def test_domain_projection_options(policies) -> None:
    policy = policies["move_x1"]
    ax = plot_policy_domains(policy, times=np.array([0.5, 1.0]), outer=False, swept=False).axes[0]
    polys = [c for c in ax.collections if isinstance(c, PolyCollection)]
    assert len(polys) == 1 and len(polys[0].get_paths()) == 2
