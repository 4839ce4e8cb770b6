"""Instantiation in map tiles (local workers, a Dask cluster) makes the library one process makes."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
import pytest

from ballbotnav.library.instances import Library
from ballbotnav.library.instantiation import (
    _footprint_rungs,
    _Grid,
    _inflated_map,
    instantiate,
)
from ballbotnav.library.scales import ScaledPalette
from ballbotnav.library.settings import InstantiateConfig
from ballbotnav.library.tiling import RungJob, split_tiles
from ballbotnav.maps.occupancy import OccupancyMap
from ballbotnav.policies.policy import PolicySet

RUNGS_M = (0.3, 0.15, 0.12)
"""Rungs of the test ladder (m): one above the palette's verified 0.15 m and one below it."""
CONFIG = InstantiateConfig(coverage_samples=3000)
"""Three grids and the margin grids, as by default."""
SMALL_TILE_M = 0.7
"""A tile side (m) that cuts the lab into about fifty tiles."""


class _Future:
    """A finished future of an in-process fake client."""

    def __init__(self, value: Any) -> None:
        self.value = value

    def result(self) -> Any:
        return self.value

    def cancel(self) -> bool:
        return False

    def release(self) -> None:
        self.released = True


class _InProcessClient:
    """What :func:`instantiate` uses of a ``distributed.Client``, run at once in this process."""

    def __init__(self) -> None:
        self.submitted = 0
        self.scattered: list[_Future] = []

    def scatter(self, value: Any, broadcast: bool, hash: bool) -> _Future:  # noqa: A002 - Dask's keyword
        assert broadcast and not hash
        self.scattered.append(_Future(value))
        return self.scattered[-1]

    def submit(self, fn: Any, *args: Any, pure: bool = True) -> _Future:
        assert not pure
        self.submitted += 1
        return _Future(fn(*[a.value if isinstance(a, _Future) else a for a in args]))


@pytest.fixture(scope="module")
def ladder(lab_policies: PolicySet) -> ScaledPalette:
    return ScaledPalette.build(lab_policies, RUNGS_M)


def _assert_same_library(tiled: Library, whole: Library) -> None:
    for field in ("policy", "turns", "origin", "scale_m"):
        np.testing.assert_array_equal(getattr(tiled, field), getattr(whole, field), err_msg=field)
    assert tiled.grid_spacing_m == whole.grid_spacing_m
    assert tiled.coverage == whole.coverage
    untimed = [[dataclasses.replace(report, seconds=0.0) for report in lib.history] for lib in (tiled, whole)]
    assert untimed[0] == untimed[1]


@pytest.mark.parametrize("budget", [10**9, 3000, 50], ids=["every-rung", "budget-cuts-a-rung", "budget-cuts-tiles"])
def test_tiles_on_a_client_make_the_same_library(ladder: ScaledPalette, lab_map: OccupancyMap, budget: int) -> None:
    config = dataclasses.replace(CONFIG, refined_instance_budget=budget)
    whole = instantiate(ladder, lab_map, config)
    client = _InProcessClient()
    tiled = instantiate(ladder, lab_map, dataclasses.replace(config, tile_m=SMALL_TILE_M), client=client)
    _assert_same_library(tiled, whole)
    assert client.submitted > 10 * len(whole.history)  # many tiles per grid
    assert len(client.scattered) == 1 and client.scattered[0].released  # the state went out once, then freed
    if budget < 10**9:  # the budget really cut: fewer instances than with every rung
        assert len(whole) < len(instantiate(ladder, lab_map, dataclasses.replace(config, refined_instance_budget=10**9)))


def test_local_worker_processes_make_the_same_library(lab_policies: PolicySet, lab_map: OccupancyMap) -> None:
    config = dataclasses.replace(CONFIG, max_iterations=2, margin_within_m=None)
    whole = instantiate(lab_policies, lab_map, config)
    tiled = instantiate(lab_policies, lab_map, dataclasses.replace(config, workers=2, tile_m=1.5))
    _assert_same_library(tiled, whole)


def test_a_dask_cluster_makes_the_same_library(lab_policies: PolicySet, lab_map: OccupancyMap) -> None:
    distributed = pytest.importorskip("distributed")
    config = dataclasses.replace(CONFIG, max_iterations=2, margin_within_m=None, tile_m=1.5)
    whole = instantiate(lab_policies, lab_map, config)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None) as cluster:
        with distributed.Client(cluster) as client:
            tiled = instantiate(lab_policies, lab_map, config, client=client)
    _assert_same_library(tiled, whole)


def test_tiles_partition_the_points_and_their_windows_hold_every_read(
    ladder: ScaledPalette, lab_map: OccupancyMap
) -> None:
    rungs = _footprint_rungs(ladder.policies, ladder, None, CONFIG.collision_domain)
    inflated = _inflated_map(lab_map, CONFIG, None)
    grid = _Grid.build(inflated, rungs.reach_cells(inflated.resolution_m) + 2)
    spacing = 0.125
    points = grid.points(spacing, 0)
    tile_cells = 9
    tiles = split_tiles(grid, points, RungJob(spacing=spacing), tile_cells)
    assert len(tiles) > 4
    together = np.concatenate([t.points for t in tiles])
    assert together.shape == points.shape
    assert {tuple(p) for p in together.tolist()} == {tuple(p) for p in points.tolist()}
    anchors, _ = grid.anchors(points, spacing)
    rows, cols = grid.blocked.shape
    for tile in tiles:
        a, _ = grid.anchors(tile.points, spacing)
        assert np.ptp(a // tile_cells, axis=0).max() == 0  # one tile of anchor cells
        row0, row1, col0, col1 = tile.bounds
        assert row0 == max(0, a[:, 0].min() - grid.pad) and row1 == min(rows, a[:, 0].max() + grid.pad + 1)
        assert col0 == max(0, a[:, 1].min() - grid.pad) and col1 == min(cols, a[:, 1].max() + grid.pad + 1)
        window = grid.window(tile.bounds)
        shifted, _ = window.anchors(tile.points, spacing)
        np.testing.assert_array_equal(shifted, a - [row0, col0])
    assert split_tiles(grid, points[:0], RungJob(spacing=spacing), tile_cells) == []


def test_tile_settings_are_checked() -> None:
    from ballbotnav.config import parse_section
    from ballbotnav.errors import ConfigError

    parsed = parse_section(InstantiateConfig, {"workers": 4, "tile_m": 12.5}, source="c.yaml", path="instantiate")
    assert (parsed.workers, parsed.tile_m) == (4, 12.5)
    for bad in ({"workers": 0}, {"tile_m": 0.0}, {"tile_m": -math.inf}):
        with pytest.raises(ConfigError, match="instantiate"):
            parse_section(InstantiateConfig, bad, source="c.yaml", path="instantiate")
