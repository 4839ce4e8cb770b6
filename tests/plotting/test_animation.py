"""The run animation: frame selection, artists per frame, GIF output and errors."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from ballbotnav.errors import ConfigError
from ballbotnav.plotting import animate_run, save_animation
from ballbotnav.plotting.animation import MAX_FRAMES, frame_ticks
from ballbotnav.plotting.run_data import RunArrays
from ballbotnav.policies.ellipsoid import Ellipsoid

FRAMES = 8
"""Frames of the test animation (kept small: each frame is a full draw)."""

MIN_GIF_BYTES = 5_000


def test_frame_ticks_are_spaced_by_the_frame_period_and_capped() -> None:
    t = np.arange(0.0, 10.0 + 1e-9, 0.01)
    ticks = frame_ticks(t, fps=15.0, max_frames=MAX_FRAMES)
    assert ticks[0] == 0 and ticks[-1] == t.size - 1
    assert ticks.size == 151
    np.testing.assert_allclose(np.diff(t[ticks]), 1.0 / 15.0, atol=0.011)
    capped = frame_ticks(np.arange(0.0, 100.0, 0.01), fps=15.0, max_frames=MAX_FRAMES)
    assert capped.size == MAX_FRAMES and np.all(np.diff(capped) > 0)
    assert frame_ticks(np.zeros(1)).tolist() == [0]
    with pytest.raises(ValueError, match="fps"):
        frame_ticks(t, fps=0.0)
    with pytest.raises(ValueError, match="max_frames"):
        frame_ticks(t, max_frames=0)


def test_animation_frames_move_the_disc_and_the_active_domain(run_result, library, lab) -> None:
    animation = animate_run(run_result, library, lab, max_frames=FRAMES, footprint_radius_m=0.25, dpi=40)
    assert animation.frames == FRAMES
    np.testing.assert_allclose(animation.times, run_result.t[animation.ticks])
    ax = animation.figure.axes[0]
    assert len(ax.images) == 1 and ax.get_xlabel() == "x [m]" and ax.get_aspect() == 1.0
    data = RunArrays.of(run_result)
    balancing = np.flatnonzero(run_result.policy[animation.ticks] < 0)
    for frame, tick in enumerate(animation.ticks):
        trail, disc, domain, title, *_ = animation.draw_frame(frame)
        np.testing.assert_allclose(disc.center, run_result.state[tick, :2])
        assert disc.radius == 0.25
        assert len(trail.get_xdata()) == tick + 1
        node = int(run_result.policy[tick])
        assert domain.get_visible() == (node >= 0)
        if node >= 0:
            placed = library.instance(node)
            sample = placed.sample([data.timer()[tick]])
            exact = Ellipsoid(sample.center[0], sample.domain_P[0]).project([0, 1])
            np.testing.assert_allclose(exact.level(domain.get_xy()[:-1]), 1.0, atol=1e-9)
            assert f"policy {library.names[node]}" in title.get_text()
            assert str(node) not in title.get_text().split(":")[-1].replace(library.names[node], "")
        else:
            assert "balancing" in title.get_text()
    assert balancing.size == 0 or not animation.draw_frame(int(balancing[0]))[2].get_visible()


def test_gif_has_one_image_per_frame(fake_run, library, lab, tmp_path) -> None:
    animation = animate_run(fake_run, library, lab, max_frames=FRAMES, trail_s=2.0, dpi=40)
    target = save_animation(animation, tmp_path / "run.gif")
    data = target.read_bytes()
    assert data[:4] == b"GIF8" and len(data) > MIN_GIF_BYTES
    with Image.open(target) as image:
        assert image.n_frames == FRAMES
        assert image.size == (336, 336), "8.4 in at 40 dpi (840 px at the default 100 dpi)"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.gif"]


def test_animation_without_map_or_library(fake_run) -> None:
    animation = animate_run(fake_run, max_frames=3, dpi=30)
    ax = animation.figure.axes[0]
    assert len(ax.images) == 0
    _, _, domain, *_ = animation.draw_frame(1)
    assert not domain.get_visible()
    xmin, xmax = ax.get_xlim()
    assert xmin < fake_run.state[:, 0].min() and xmax > fake_run.state[:, 0].max()
    html = animation.func_animation().to_jshtml(fps=animation.fps)
    assert html.count("data:image/png;base64") == animation.frames


def test_unknown_or_unavailable_formats_are_config_errors(fake_run, tmp_path, monkeypatch) -> None:
    animation = animate_run(fake_run, max_frames=2, dpi=30)
    with pytest.raises(ConfigError, match="unknown animation format '.png'"):
        save_animation(animation, tmp_path / "run.png")
    monkeypatch.setattr("ballbotnav.plotting.animation.shutil.which", lambda name: None)
    with pytest.raises(ConfigError, match="ffmpeg"):
        save_animation(animation, tmp_path / "run.mp4")
    assert list(tmp_path.iterdir()) == []
