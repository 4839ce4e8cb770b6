"""Loading maps in the ROS map_server convention: YAML keys, pixel rules, PGM parsing.

Pixel rules and orientation are checked against values computed here from
the convention (REFERENCES.md, "ROS map_server map format"); parsers are
fuzzed with hypothesis so that bad input only ever raises MapError.
"""

from __future__ import annotations

import hashlib
import io
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from ballbotnav.errors import MapError
from ballbotnav.maps.image import Raster, decode_image
from ballbotnav.maps.occupancy import OccupancyMap
from ballbotnav.maps.ros_map import (
    DEFAULT_FREE_THRESH,
    classify_pixels,
    load_image_map,
    load_map,
    read_map_metadata,
    save_map,
)

COORD_TOL = 1e-9
"""Absolute tolerance (m) on cell-centre coordinates."""

FUZZ = settings(max_examples=150, suppress_health_check=[HealthCheck.function_scoped_fixture])
"""Hypothesis settings for the parser fuzzers (tmp_path is reused across examples)."""

VALID_KEYS = {
    "image": "map.pgm",
    "resolution": 0.05,
    "origin": [-1.0, 2.0, 0.0],
    "negate": 0,
    "occupied_thresh": 0.65,
    "free_thresh": 0.196,
}


# ---------------------------------------------------------------------------- helpers
def pgm_bytes(grey: np.ndarray, *, maxval: int = 255, ascii_body: bool = False, comment: str = "") -> bytes:
    """A PGM file of a (rows, cols) image, top row first, written independently of the loader."""
    note = f"# {comment}\n" if comment else ""
    header = f"{'P2' if ascii_body else 'P5'}\n{note}{grey.shape[1]} {grey.shape[0]}\n{maxval}\n".encode()
    if ascii_body:
        return header + "\n".join(" ".join(str(int(v)) for v in row) for row in grey).encode() + b"\n"
    dtype = np.uint8 if maxval < 256 else np.dtype(">u2")
    return header + np.asarray(grey, dtype=dtype).tobytes()


def write_map(
    folder: Path,
    grey: np.ndarray | None = None,
    image_bytes: bytes | None = None,
    *,
    write_image: bool = True,
    **keys: object,
) -> Path:
    """Write ``map.yaml`` (VALID_KEYS updated by keys; a key set to None is left out) and its image."""
    fields = {**VALID_KEYS, **keys}
    if write_image:
        if image_bytes is None:
            image_bytes = pgm_bytes(np.full((4, 5), 254) if grey is None else grey)
        (folder / str(fields["image"])).write_bytes(image_bytes)
    yaml_path = folder / "map.yaml"
    yaml_path.write_text(yaml.safe_dump({k: v for k, v in fields.items() if v is not None}), encoding="utf-8")
    return yaml_path


def expected_free(grey: np.ndarray, negate: bool, occupied_thresh: float, free_thresh: float) -> np.ndarray:
    """The trinary rule on a grey image, rows flipped to row 0 = lowest y."""
    shade = grey / 255.0
    occ = shade if negate else 1.0 - shade
    return (occ < free_thresh)[::-1]


def assert_one_line(error: pytest.ExceptionInfo[MapError], *names: object) -> None:
    message = str(error.value)
    assert "\n" not in message and message.strip() == message
    for name in names:
        assert str(name) in message, f"{name!r} not in {message!r}"


# ---------------------------------------------------------------------------- pixel rules
def grey_raster(*values: float) -> Raster:
    return Raster(colour=np.array(values, dtype=float).reshape(1, -1, 1) / 255.0)


def classes(raster: Raster, **kwargs: object) -> list[str]:
    options = {"mode": "trinary", "negate": False, "occupied_thresh": 0.65, "free_thresh": 0.196, **kwargs}
    free, unknown = classify_pixels(raster, **options)  # type: ignore[arg-type]
    return ["free" if f else "unknown" if u else "occupied" for f, u in zip(free.ravel(), unknown.ravel())]


def test_map_saver_grey_values() -> None:
    assert classes(grey_raster(254, 0, 205)) == ["free", "occupied", "unknown"]
    # with the 0.25 free threshold, map_saver's unknown grey 205 (occ 0.196) reads as free
    assert classes(grey_raster(205), free_thresh=0.25) == ["free"]


@pytest.mark.parametrize("grey", [0, 51, 89, 128, 200, 255])
def test_trinary_inequalities_are_strict(grey: int) -> None:
    occ = 1.0 - grey / 255.0
    assert classes(grey_raster(grey), occupied_thresh=occ, free_thresh=max(occ - 0.5, 0.0)) != ["occupied"]
    if occ > 0.0:
        assert classes(grey_raster(grey), occupied_thresh=min(occ + 0.3, 1.0), free_thresh=occ) == ["unknown"]
    assert classes(grey_raster(grey), occupied_thresh=min(np.nextafter(occ, 2.0), 1.0), free_thresh=0.0) in (
        ["unknown"],
        ["free"],
    )


def test_trinary_threshold_edges() -> None:
    assert classes(grey_raster(0), occupied_thresh=1.0, free_thresh=0.5) == ["unknown"]
    assert classes(grey_raster(255), occupied_thresh=0.5, free_thresh=0.0) == ["unknown"]
    assert classes(grey_raster(1), occupied_thresh=1.0 - 2 / 255.0, free_thresh=0.0) == ["occupied"]


def test_negate_swaps_dark_and_light() -> None:
    assert classes(grey_raster(0, 254, 255, 50), negate=True) == ["free", "occupied", "occupied", "unknown"]


def test_scale_mode_partial_and_transparent() -> None:
    colour = np.array([[255, 0, 128, 128]], dtype=float).reshape(1, 4, 1) / 255.0
    alpha = np.array([[1.0, 1.0, 1.0, 0.5]])
    free, unknown = classify_pixels(
        Raster(colour=colour, alpha=alpha), mode="scale", negate=False, occupied_thresh=0.65, free_thresh=0.196
    )
    np.testing.assert_array_equal(free, [[True, False, False, False]])
    np.testing.assert_array_equal(unknown, [[False, False, False, True]])  # 128 is partly occupied, not unknown


def test_trinary_mode_averages_alpha_in() -> None:
    colour = np.ones((1, 2, 3))
    alpha = np.array([[1.0, 0.0]])
    raster = Raster(colour=colour, alpha=alpha)
    # transparent white: shade (3 + 0) / 4 = 0.75, occ 0.25 -> unknown with 0.65 / 0.196
    assert classes(raster) == ["free", "unknown"]


def test_rgb_channels_are_averaged() -> None:
    raster = Raster(colour=np.array([[[1.0, 0.0, 0.0], [1.0, 1.0, 0.8]]]))
    assert classes(raster) == ["occupied", "free"]  # occ 2/3 > 0.65; occ 0.067 < 0.196


def test_raw_mode_reads_percent_and_ignores_negate() -> None:
    raster = grey_raster(0, 19, 20, 100, 101, 255)
    expected = ["free", "free", "occupied", "occupied", "unknown", "unknown"]
    assert classes(raster, mode="raw", free_thresh=0.2) == expected
    assert classes(raster, mode="raw", free_thresh=0.2, negate=True) == expected


# ---------------------------------------------------------------------------- orientation, placement
def test_top_image_row_is_highest_y(tmp_path: Path) -> None:
    grey = np.full((3, 4), 254)
    grey[0, 0] = 0  # top-left pixel
    occupancy = load_map(write_map(tmp_path, grey, origin=[1.0, -2.0, 0.0], resolution=0.5))
    assert occupancy.occupied[2, 0] and occupancy.occupied.sum() == 1
    assert not occupancy.is_free((1.0 + 0.25, -2.0 + 1.5 - 0.25))
    assert occupancy.origin_xy == (1.0, -2.0)
    np.testing.assert_allclose(occupancy.cell_centres()[2, 0], (1.25, -0.75), atol=COORD_TOL)
    np.testing.assert_allclose(occupancy.cell_centres()[0, 3], (1.0 + 3.5 * 0.5, -2.0 + 0.25), atol=COORD_TOL)


def test_sha256_covers_yaml_then_image(tmp_path: Path) -> None:
    yaml_path = write_map(tmp_path)
    occupancy = load_map(yaml_path)
    expected = hashlib.sha256(yaml_path.read_bytes() + (tmp_path / "map.pgm").read_bytes()).hexdigest()
    assert occupancy.sha256 == expected
    assert occupancy.source == str(yaml_path)


@pytest.mark.parametrize("negate", [0, 1, True, False, "1", "false"])
def test_negate_spellings(tmp_path: Path, negate: object) -> None:
    grey = np.array([[0, 254]])
    occupancy = load_map(write_map(tmp_path, grey, negate=negate))
    negated = negate in (1, True, "1")
    np.testing.assert_array_equal(occupancy.occupied, [[not negated, negated]])


def test_optional_mode_extra_keys_and_yaml11_exponent(tmp_path: Path) -> None:
    yaml_path = write_map(tmp_path, mode=None, comment_key="ignored")
    text = yaml_path.read_text().replace("resolution: 0.05", "resolution: 5e-2")
    yaml_path.write_text(text)
    meta = read_map_metadata(yaml_path)
    assert meta.mode == "trinary" and meta.resolution_m == pytest.approx(0.05)
    assert meta.image == tmp_path / "map.pgm"


def test_image_path_absolute_or_relative_to_the_yaml_folder(tmp_path: Path) -> None:
    (tmp_path / "images").mkdir()
    (tmp_path / "images" / "a.pgm").write_bytes(pgm_bytes(np.array([[0, 254]])))
    relative = write_map(tmp_path, image="images/a.pgm", write_image=False)
    np.testing.assert_array_equal(load_map(relative).occupied, [[True, False]])
    absolute = write_map(tmp_path, image=str(tmp_path / "images" / "a.pgm"), write_image=False)
    np.testing.assert_array_equal(load_map(absolute).occupied, [[True, False]])


def test_unknown_cells_are_obstacles_and_recorded(tmp_path: Path) -> None:
    occupancy = load_map(write_map(tmp_path, np.array([[205, 254, 0]])))
    np.testing.assert_array_equal(occupancy.occupied, [[True, False, True]])
    np.testing.assert_array_equal(occupancy.unknown, [[True, False, False]])


# ---------------------------------------------------------------------------- PGM variants
def test_p2_p5_comments_and_maxval(tmp_path: Path) -> None:
    grey = np.array([[0, 100, 205, 254], [255, 30, 254, 0]])
    reference = load_image_map(_write(tmp_path / "a.pgm", pgm_bytes(grey)), 0.1).occupied
    ascii_map = load_image_map(_write(tmp_path / "b.pgm", pgm_bytes(grey, ascii_body=True, comment="x")), 0.1)
    wide = load_image_map(_write(tmp_path / "c.pgm", pgm_bytes(grey * 257, maxval=65535)), 0.1)
    np.testing.assert_array_equal(ascii_map.occupied, reference)
    np.testing.assert_array_equal(wide.occupied, reference)
    header_comments = b"P5 # magic\n# a comment line\n4 # width\n2\n255\n" + np.uint8(grey).tobytes()
    np.testing.assert_array_equal(load_image_map(_write(tmp_path / "d.pgm", header_comments), 0.1).occupied, reference)
    small = decode_image(b"P2 2 1 15\n15 0\n")
    np.testing.assert_allclose(small.colour.ravel(), [1.0, 0.0])


def test_binary_sample_above_maxval_reads_as_full_intensity() -> None:
    # Pillow rescales a binary raster to 8 bits and clips; only ASCII samples above maxval are refused
    np.testing.assert_allclose(decode_image(b"P5\n2 1\n15\n\x10\x00").colour.ravel(), [1.0, 0.0])


def test_ppm_colour_is_averaged(tmp_path: Path) -> None:
    data = b"P6\n2 1\n255\n" + bytes([255, 0, 0, 255, 255, 204])
    occupancy = load_image_map(_write(tmp_path / "c.ppm", data), 1.0)
    np.testing.assert_array_equal(occupancy.occupied, [[True, False]])


def test_bare_image_needs_resolution_and_hash_records_it(tmp_path: Path) -> None:
    path = _write(tmp_path / "m.pgm", pgm_bytes(np.array([[0, 254]])))
    with pytest.raises(MapError) as error:
        load_map(path)
    assert_one_line(error, path, "resolution")
    a = load_map(path, resolution_m=0.05)
    b = load_map(path, resolution_m=0.1, origin_xy=(1.0, 2.0))
    assert a.sha256 != b.sha256 and b.origin_xy == (1.0, 2.0) and b.resolution_m == 0.1
    yaml_path = write_map(tmp_path)
    with pytest.raises(MapError) as error:
        load_map(yaml_path, resolution_m=0.05)
    assert_one_line(error, yaml_path)


def test_save_map_round_trip(tmp_path: Path) -> None:
    rng = np.random.default_rng(3)
    occupied = rng.uniform(size=(7, 9)) < 0.3
    unknown = occupied & (rng.uniform(size=(7, 9)) < 0.5)
    original = OccupancyMap.from_array(occupied, 0.05, (-1.5, 2.25), unknown=unknown)
    loaded = load_map(save_map(original, tmp_path / "saved.yaml"))
    np.testing.assert_array_equal(loaded.occupied, original.occupied)
    np.testing.assert_array_equal(loaded.unknown, original.unknown)
    assert loaded.origin_xy == original.origin_xy and loaded.resolution_m == 0.05
    assert read_map_metadata(tmp_path / "saved.yaml").free_thresh == DEFAULT_FREE_THRESH


# ---------------------------------------------------------------------------- PNG via Pillow
def test_png_matches_pgm(tmp_path: Path) -> None:
    from PIL import Image as image_module  # pillow is a dependency: no skip
    grey = np.array([[0, 254, 205], [254, 254, 0]], dtype=np.uint8)
    buffer = io.BytesIO()
    image_module.fromarray(grey, mode="L").save(buffer, format="PNG")
    png = load_map(write_map(tmp_path, image="m.png", image_bytes=buffer.getvalue()))
    pgm = load_map(write_map(tmp_path, grey))
    np.testing.assert_array_equal(png.occupied, pgm.occupied)
    np.testing.assert_array_equal(png.unknown, pgm.unknown)


def test_png_transparency_in_scale_mode(tmp_path: Path) -> None:
    from PIL import Image as image_module  # pillow is a dependency: no skip
    rgba = np.zeros((1, 3, 4), dtype=np.uint8)
    rgba[..., :3] = 255
    rgba[0, :, 3] = [255, 0, 255]
    rgba[0, 2, :3] = 0
    buffer = io.BytesIO()
    image_module.fromarray(rgba, mode="RGBA").save(buffer, format="PNG")
    occupancy = load_map(write_map(tmp_path, image="m.png", image_bytes=buffer.getvalue(), mode="scale"))
    np.testing.assert_array_equal(occupancy.occupied, [[False, True, True]])
    np.testing.assert_array_equal(occupancy.unknown, [[False, True, False]])


def test_png_without_pillow_is_a_clear_map_error(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "PIL", None)
    yaml_path = write_map(tmp_path, image="m.png", image_bytes=b"\x89PNG\r\n\x1a\n" + bytes(20))
    with pytest.raises(MapError) as error:
        load_map(yaml_path)
    assert_one_line(error, tmp_path / "m.png", "Pillow")


# ---------------------------------------------------------------------------- bad maps
BAD_YAML = [
    ({"image": None}, "'image' is missing"),
    ({"resolution": None}, "'resolution' is missing"),
    ({"origin": None}, "'origin' is missing"),
    ({"negate": None}, "'negate' is missing"),
    ({"occupied_thresh": None}, "'occupied_thresh' is missing"),
    ({"free_thresh": None}, "'free_thresh' is missing"),
    ({"resolution": 0}, "resolution"),
    ({"resolution": -0.05}, "resolution"),
    ({"resolution": "fine"}, "resolution"),
    ({"resolution": True}, "resolution"),
    ({"resolution": float("inf")}, "resolution"),
    ({"resolution": [0.05]}, "resolution"),
    ({"origin": [0.0, 0.0]}, "exactly 3"),
    ({"origin": [0.0, 0.0, 0.0, 0.0]}, "exactly 3"),
    ({"origin": "0 0 0"}, "exactly 3"),
    ({"origin": [0.0, "x", 0.0]}, "origin[1]"),
    ({"origin": [0.0, 0.0, float("nan")]}, "origin[2]"),
    ({"origin": [0.0, 0.0, 0.3]}, "origin yaw 0.3 is not 0"),
    ({"origin": [0.0, 0.0, -1.5707963]}, "origin yaw -1.5707963 is not 0"),
    ({"origin": [0.0, 0.0, "1e-3"]}, "origin yaw 0.001 is not 0"),
    ({"occupied_thresh": 1.5}, "occupied_thresh"),
    ({"free_thresh": -0.1}, "free_thresh"),
    ({"free_thresh": 0.7}, "less than occupied_thresh"),
    ({"free_thresh": 0.65}, "less than occupied_thresh"),
    ({"occupied_thresh": "high"}, "occupied_thresh"),
    ({"negate": 2}, "negate"),
    ({"negate": 0.5}, "negate"),
    ({"mode": "ternary"}, "mode"),
    ({"mode": 3}, "mode"),
    ({"image": ""}, "image"),
    ({"image": 7}, "image"),
    ({"image": "missing.pgm"}, "does not exist"),
]


@pytest.mark.parametrize(("keys", "message"), BAD_YAML)
def test_bad_yaml_keys_raise_one_line_map_error(tmp_path: Path, keys: dict, message: str) -> None:
    fields = {**VALID_KEYS, **keys}
    (tmp_path / "map.pgm").write_bytes(pgm_bytes(np.full((2, 2), 254)))
    yaml_path = tmp_path / "map.yaml"
    yaml_path.write_text(yaml.safe_dump({k: v for k, v in fields.items() if v is not None}), encoding="utf-8")
    with pytest.raises(MapError) as error:
        load_map(yaml_path)
    assert_one_line(error, message)
    assert str(yaml_path) in str(error.value) or str(tmp_path / "missing.pgm") in str(error.value)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (b"- a list\n- of things\n", "mapping"),
        (b"image: [unclosed\n", "malformed YAML"),
        (b"\xff\xfe\x00bad", "UTF-8"),
        (b"", "mapping"),
        (b"resolution: !!float nope\n", "malformed YAML"),
    ],
)
def test_unreadable_yaml(tmp_path: Path, text: bytes, message: str) -> None:
    yaml_path = _write(tmp_path / "m.yaml", text)
    with pytest.raises(MapError) as error:
        load_map(yaml_path)
    assert_one_line(error, yaml_path, message)


def test_missing_yaml_and_image_directory(tmp_path: Path) -> None:
    with pytest.raises(MapError) as error:
        load_map(tmp_path / "nope.yaml")
    assert_one_line(error, tmp_path / "nope.yaml", "does not exist")
    (tmp_path / "dir.pgm").mkdir()
    with pytest.raises(MapError) as error:
        load_map(write_map(tmp_path, image="dir.pgm", write_image=False))
    assert_one_line(error, "directory")


BAD_IMAGES = [
    (b"", "empty"),
    (b"P5", "truncated"),
    (b"P5\n4 2\n", "truncated"),
    (b"P5\n4 2\n255", "truncated"),
    (b"P5\nfour 2\n255\n", "malformed"),
    (b"P54 2 255\n", "malformed"),
    (b"P5\n0 2\n255\n", "zero size"),
    (b"P5\n4 0\n255\n", "zero size"),
    (b"P5\n4 2\n0\n" + bytes(8), "maxval"),
    (b"P5\n4 2\n70000\n" + bytes(16), "maxval"),
    (b"P5\n4 2\n255\n" + bytes(7), "truncated"),
    (b"P5\n4 2\n65535\n" + bytes(15), "truncated"),
    (b"P2\n2 1\n15\n16 0\n", "exceeds maxval"),
    (b"P2\n2 1\n255\n1\n", "truncated"),
    (b"P2\n2 1\n255\n1 x\n", "malformed"),
    (b"P2\n2 1\n255\n1 -2\n", "malformed"),
    (b"P2\n1 1\n255\n99999999999999999999999\n", "exceeds maxval"),
    (b"just some text, not an image", "not an image"),
]


@pytest.mark.parametrize(("data", "message"), BAD_IMAGES)
def test_bad_images_raise_one_line_map_error(tmp_path: Path, data: bytes, message: str) -> None:
    yaml_path = write_map(tmp_path, image_bytes=data)
    with pytest.raises(MapError) as error:
        load_map(yaml_path)
    assert_one_line(error, tmp_path / "map.pgm", message)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"resolution_m": 0.0}, "resolution"),
        ({"resolution_m": 0.05, "origin_xy": (0.0,)}, "origin"),
        ({"resolution_m": 0.05, "mode": "fuzzy"}, "mode"),
    ],
)
def test_bad_bare_image_arguments(tmp_path: Path, kwargs: dict, message: str) -> None:
    path = _write(tmp_path / "m.pgm", pgm_bytes(np.array([[0]])))
    with pytest.raises(MapError) as error:
        load_image_map(path, **kwargs)
    assert_one_line(error, path, message)


# ---------------------------------------------------------------------------- fuzzing
@FUZZ
@given(data=st.binary(max_size=300))
def test_random_yaml_bytes_only_raise_map_error(tmp_path: Path, data: bytes) -> None:
    (tmp_path / "map.pgm").write_bytes(pgm_bytes(np.full((2, 2), 254)))
    yaml_path = _write(tmp_path / "fuzz.yaml", data)
    try:
        load_map(yaml_path)
    except MapError as error:
        assert "\n" not in str(error) and str(yaml_path) in str(error)


yaml_values = st.recursive(
    st.none()
    | st.booleans()
    | st.integers()
    | st.floats()
    | st.text(max_size=12)
    | st.sampled_from(["map.pgm", "trinary", "raw", "scale"]),
    lambda children: st.lists(children, max_size=4) | st.dictionaries(st.text(max_size=6), children, max_size=3),
    max_leaves=8,
)


@FUZZ
@given(
    overrides=st.dictionaries(st.sampled_from([*VALID_KEYS, "mode", "other"]), yaml_values, max_size=4),
    removed=st.sets(st.sampled_from(list(VALID_KEYS)), max_size=2),
)
def test_random_yaml_fields_only_raise_map_error(tmp_path: Path, overrides: dict, removed: set) -> None:
    (tmp_path / "map.pgm").write_bytes(pgm_bytes(np.full((2, 3), 254)))
    fields = {k: v for k, v in {**VALID_KEYS, **overrides}.items() if k not in removed}
    yaml_path = _write(tmp_path / "fuzz.yaml", yaml.safe_dump(fields).encode())
    try:
        occupancy = load_map(yaml_path)
    except MapError as error:
        assert "\n" not in str(error)
    else:
        assert occupancy.shape == (2, 3) and occupancy.resolution_m > 0


@FUZZ
@given(
    header=st.sampled_from(
        [b"", b"P5\n", b"P2\n", b"P6\n", b"P5\n3 2\n255\n", b"P2\n3 2\n255\n", b"P5 3 2 65535 ", b"\x89PNG\r\n\x1a\n"]
    ),
    body=st.binary(max_size=64),
)
def test_random_image_bytes_only_raise_map_error(tmp_path: Path, header: bytes, body: bytes) -> None:
    yaml_path = write_map(tmp_path, image_bytes=header + body)
    try:
        occupancy = load_map(yaml_path)
    except MapError as error:
        assert "\n" not in str(error) and str(tmp_path / "map.pgm") in str(error)
    else:
        assert occupancy.occupied.ndim == 2 and occupancy.occupied.size > 0


@FUZZ
@given(
    grey=hnp.arrays(
        np.uint8,
        st.tuples(st.integers(1, 12), st.integers(1, 12)),
        elements=st.sampled_from([0, 1, 50, 128, 205, 254, 255]) | st.integers(0, 255),
    ),
    resolution=st.floats(0.001, 10.0),
    origin=st.tuples(st.floats(-1e3, 1e3), st.floats(-1e3, 1e3), st.sampled_from([0.0, -0.0, 0])),
    negate=st.booleans(),
    thresholds=st.tuples(st.floats(0.0, 1.0), st.floats(0.0, 1.0)).filter(lambda t: t[0] < t[1]),
    ascii_body=st.booleans(),
)
def test_valid_random_maps_round_trip(
    tmp_path: Path,
    grey: np.ndarray,
    resolution: float,
    origin: tuple[float, float, float],
    negate: bool,
    thresholds: tuple[float, float],
    ascii_body: bool,
) -> None:
    free_thresh, occupied_thresh = thresholds
    yaml_path = write_map(
        tmp_path,
        image_bytes=pgm_bytes(grey, ascii_body=ascii_body),
        resolution=resolution,
        origin=list(origin),
        negate=int(negate),
        occupied_thresh=occupied_thresh,
        free_thresh=free_thresh,
    )
    occupancy = load_map(yaml_path)
    np.testing.assert_array_equal(occupancy.occupied, ~expected_free(grey, negate, occupied_thresh, free_thresh))
    rows, cols = grey.shape
    assert occupancy.shape == (rows, cols)
    corner = occupancy.cell_centres()[rows - 1, cols - 1]
    expected_corner = np.array(origin[:2]) + (np.array([cols, rows]) - 0.5) * resolution
    np.testing.assert_allclose(corner, expected_corner, rtol=1e-12, atol=COORD_TOL)


def _write(path: Path, data: bytes) -> Path:
    path.write_bytes(data)
    return path
