"""The bundled maps in maps/ and the warehouse generator in benchmarks/.

The committed files must be exactly what maps/make_maps.py writes, load with
the ROS map_server rules, and leave room for the paper's navigation tasks
after inflation by the ballbot's footprint radius.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest
from scipy import ndimage

from ballbotnav.maps.occupancy import OccupancyMap, inflate
from ballbotnav.maps.ros_map import load_map, read_map_metadata

REPO = Path(__file__).resolve().parents[2]
MAPS = REPO / "maps"
BUNDLED = ("lab", "lab_loop", "office", "cluttered")

FOOTPRINT_RADIUS_M = 0.25
"""The ballbot's footprint radius (the default of docs/method.md §2.4)."""

GRID_D_M = 0.5
"""The paper's distance parameter d."""

LAB_GOAL = (2.0, 2.0)
LAB_STARTS = ((0.5, 0.5), (3.0, 0.5), (0.5, 3.0), (3.0, 3.0))
LAB_FREE_SIDE_M = 3.5

MIN_TASK_CLEARANCE_M = 0.45
"""Least clearance (m) around the lab's goal and starts: footprint plus room for a domain."""


def _load_module(name: str, path: Path) -> ModuleType:
    spec = importlib.util.spec_from_file_location(name, path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def make_maps() -> ModuleType:
    return _load_module("bundled_make_maps", MAPS / "make_maps.py")


@pytest.fixture(scope="module")
def warehouse() -> ModuleType:
    import ballbotnav.bench.warehouse as module

    return module


def components(occupancy: OccupancyMap) -> tuple[np.ndarray, int]:
    return ndimage.label(~occupancy.occupied)


def same_component(occupancy: OccupancyMap, points: list[tuple[float, float]]) -> bool:
    labels, _ = components(occupancy)
    ij = occupancy.world_to_cell(np.array(points))
    found = labels[ij[:, 0], ij[:, 1]]
    return bool(found[0] > 0 and np.all(found == found[0]))


# ---------------------------------------------------------------------------- all maps
def test_committed_maps_are_what_the_script_writes(make_maps: ModuleType) -> None:
    rendered = make_maps.render_all()
    assert set(rendered) == {f"{name}.{ext}" for name in BUNDLED for ext in ("yaml", "pgm")}
    for name, content in rendered.items():
        assert (MAPS / name).read_bytes() == content, f"maps/{name} is stale: run python maps/make_maps.py"


@pytest.mark.parametrize("name", BUNDLED)
def test_bundled_map_loads_in_map_server_format(name: str) -> None:
    meta = read_map_metadata(MAPS / f"{name}.yaml")
    assert meta.resolution_m == 0.05 and meta.mode == "trinary" and not meta.negate
    assert meta.image == MAPS / f"{name}.pgm" and meta.image.read_bytes()[:2] == b"P5"
    occupancy = load_map(MAPS / f"{name}.yaml")
    assert occupancy.origin_xy == (-0.5, -0.5)
    assert occupancy.unknown.any(), "the band outside the walls is unknown space"
    assert components(inflate(occupancy, FOOTPRINT_RADIUS_M))[1] == 1, "free space must stay connected"
    assert f"`{name}.yaml`" in (MAPS / "README.md").read_text(encoding="utf-8")


# ---------------------------------------------------------------------------- lab
def test_lab_free_area_spans_the_paper_square() -> None:
    occupancy = load_map(MAPS / "lab.yaml")
    centres = occupancy.cell_centres()[~occupancy.occupied]
    res = occupancy.resolution_m
    np.testing.assert_allclose(centres.min(axis=0), (res / 2, res / 2))
    np.testing.assert_allclose(centres.max(axis=0), (LAB_FREE_SIDE_M - res / 2,) * 2)
    # walls just outside the free square
    assert not occupancy.is_free([(-0.05, 1.0), (3.55, 1.0), (1.0, -0.05), (1.0, 3.55)]).any()
    boxes = ndimage.label(occupancy.occupied & ~occupancy.unknown)[1] - 1  # minus the wall ring
    assert boxes == 3


def test_lab_goal_and_starts_have_room() -> None:
    occupancy = load_map(MAPS / "lab.yaml")
    inflated = inflate(occupancy, FOOTPRINT_RADIUS_M)
    points = [LAB_GOAL, *LAB_STARTS]
    assert inflated.is_free(points).all()
    ij = occupancy.world_to_cell(np.array(points))
    assert np.all(occupancy.clearance_m()[ij[:, 0], ij[:, 1]] >= MIN_TASK_CLEARANCE_M - 1e-9)
    assert same_component(inflated, points)
    for start in LAB_STARTS[:3]:  # each of these has a box on its straight line to the goal
        line = np.linspace(start, LAB_GOAL, 200)
        assert not inflated.is_free(line).all()


def test_lab_loop_has_a_central_box_and_a_free_loop() -> None:
    occupancy = load_map(MAPS / "lab_loop.yaml")
    inflated = inflate(occupancy, FOOTPRINT_RADIUS_M)
    assert not occupancy.is_free((1.75, 1.75))
    corners = [(1.0, 1.0), (2.5, 1.0), (2.5, 2.5), (1.0, 2.5)]
    for a, b in zip(corners, corners[1:] + corners[:1]):
        assert inflated.is_free(np.linspace(a, b, 100)).all()


# ---------------------------------------------------------------------------- office, cluttered
def test_office_rooms_join_only_through_the_doorway() -> None:
    occupancy = load_map(MAPS / "office.yaml")
    inflated = inflate(occupancy, FOOTPRINT_RADIUS_M)
    assert same_component(inflated, [(1.5, 1.5), (4.5, 1.5)])
    wall_x = np.full(200, 3.25)
    ys = np.linspace(0.0, 4.0, 200)
    passable = inflated.is_free(np.column_stack([wall_x, ys]))
    assert passable.any()
    assert np.all((ys[passable] > 1.4) & (ys[passable] < 2.6))
    assert inflated.is_free(np.column_stack([np.linspace(2.5, 4.0, 50), np.full(50, 2.0)])).all()


def test_cluttered_room_is_cluttered_but_passable() -> None:
    occupancy = load_map(MAPS / "cluttered.yaml")
    obstacles = ndimage.label(occupancy.occupied & ~occupancy.unknown)[1] - 1
    assert obstacles >= 10
    inflated = inflate(occupancy, FOOTPRINT_RADIUS_M)
    assert same_component(inflated, [(0.5, 0.5), (3.0, 3.0), (5.5, 5.5)])


# ---------------------------------------------------------------------------- warehouse
def test_warehouse_files_load_and_are_seeded(warehouse: ModuleType, tmp_path: Path) -> None:
    pgm, text = warehouse.make_warehouse(30, 30, 0.05, seed=0)
    assert pgm[:2] == b"P5" and "image: warehouse.pgm" in text
    assert warehouse.make_warehouse(30, 30, 0.05, seed=0) == (pgm, text)
    assert warehouse.make_warehouse(30, 30, 0.05, seed=1)[0] != pgm
    occupancy = load_map(warehouse.write_warehouse(tmp_path, width_m=30, height_m=30, resolution=0.05, seed=0))
    assert occupancy.shape == (600, 600) and occupancy.extent == (0.0, 30.0, 0.0, 30.0)
    assert 0.5 < occupancy.free_fraction < 0.95


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_warehouse_aisles_fit_the_robot(warehouse: ModuleType, seed: int) -> None:
    occupancy = warehouse.warehouse_map(24, 18, 0.05, seed)
    inflated = inflate(occupancy, FOOTPRINT_RADIUS_M)
    assert components(inflated)[1] == 1
    racks = warehouse.rack_rectangles(24, 18, np.random.default_rng(seed))
    assert racks, "at least one rack row"
    rows = sorted({(y0, y1) for _, y0, _, y1 in racks})
    gaps = [b[0] - a[1] for a, b in zip(rows, rows[1:])]
    assert min(gaps, default=warehouse.MIN_AISLE_M) >= warehouse.MIN_AISLE_M
    # every grid line of d = 0.5 m that runs along the middle of an aisle is free end to end of its racks
    for (_, top), (bottom, _) in zip(rows, rows[1:]):
        y = GRID_D_M * np.round((top + bottom) / 2 / GRID_D_M)
        xs = np.linspace(warehouse.WALL_M + 1.0, 24 - warehouse.WALL_M - 1.0, 300)
        assert inflated.is_free(np.column_stack([xs, np.full_like(xs, y)])).all()
