"""Hostile maps: everything is checked before anything is allocated or decoded."""

from __future__ import annotations

import time
import tracemalloc
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from ballbotnav.errors import MapError
from ballbotnav.maps.ros_map import (
    BYTES_PER_PIXEL,
    MAX_MAP_EXTENT_M,
    MAX_MAP_MEMORY_BYTES,
    MAX_MAP_PIXELS,
    check_image_size,
    load_image_map,
    load_map,
)

HUGE_SIDE = 9000
HEADER_CHECK_SECONDS = 2.0
HEADER_CHECK_BYTES = 64 * 1024 * 1024


def map_yaml(folder: Path, image: str, resolution: str = "0.05", origin: str = "[0.0, 0.0, 0.0]") -> Path:
    path = folder / "map.yaml"
    path.write_text(
        f"image: {image}\nresolution: {resolution}\norigin: {origin}\nnegate: 0\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.196\n"
    )
    return path


def small_pgm(folder: Path) -> Path:
    image = folder / "small.pgm"
    image.write_bytes(b"P5\n4 4\n255\n" + bytes([254] * 16))
    return image


def test_a_huge_png_is_refused_from_its_header_in_bounded_memory(tmp_path: Path) -> None:
    from PIL import Image

    image = tmp_path / "huge.png"
    Image.new("1", (HUGE_SIDE, HUGE_SIDE), 1).save(image)
    tracemalloc.start()
    started = time.perf_counter()
    try:
        with pytest.raises(MapError, match="pixel limit"):
            load_map(map_yaml(tmp_path, image.name))
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert time.perf_counter() - started < HEADER_CHECK_SECONDS and peak < HEADER_CHECK_BYTES


def test_a_huge_pgm_header_is_refused_before_decoding(tmp_path: Path) -> None:
    image = tmp_path / "huge.pgm"
    image.write_bytes(f"P5\n{HUGE_SIDE} {HUGE_SIDE}\n255\n".encode() + bytes(16))
    with pytest.raises(MapError, match="pixel limit"):
        load_image_map(image, 0.05)


@pytest.mark.parametrize(
    ("image", "resolution", "origin", "fragment"),
    [
        ("/dev/zero", "0.05", "[0, 0, 0]", "not a regular file"),
        ("/dev/null", "0.05", "[0, 0, 0]", "not a regular file"),
        (None, "0.05", "[1e300, 0, 0]", "origin[0]"),
        (None, "0.05", "[0, -1e8, 0]", "origin[1]"),
        (None, "1e-9", "[0, 0, 0]", "resolution"),
        (None, "1e9", "[0, 0, 0]", "resolution"),
    ],
)
def test_bad_map_values_are_refused(
    tmp_path: Path, image: str | None, resolution: str, origin: str, fragment: str
) -> None:
    name = image if image is not None else small_pgm(tmp_path).name
    with pytest.raises(MapError) as failure:
        load_map(map_yaml(tmp_path, name, resolution, origin))
    assert fragment in str(failure.value) and "\n" not in str(failure.value)


def test_a_map_yaml_that_is_a_device_is_refused(tmp_path: Path) -> None:
    link = tmp_path / "zero.yaml"
    link.symlink_to("/dev/zero")
    with pytest.raises(MapError, match="not a regular file"):
        load_map(link)


def test_the_map_extent_is_bounded(tmp_path: Path) -> None:
    with pytest.raises(MapError, match="wider than"):
        check_image_size(1000, 10, "m.pgm", resolution_m=2 * MAX_MAP_EXTENT_M / 1000)


@given(st.integers(0, 200_000), st.integers(0, 200_000))
def test_image_size_check_matches_the_memory_budget(width: int, height: int) -> None:
    fits = width > 0 and height > 0 and width * height * BYTES_PER_PIXEL <= MAX_MAP_MEMORY_BYTES
    try:
        check_image_size(width, height, "m.png")
    except MapError:
        assert not fits
    else:
        assert fits and width * height <= MAX_MAP_PIXELS
