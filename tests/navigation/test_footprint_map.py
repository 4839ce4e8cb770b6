"""The library artifact keeps the map inflated by the footprint, and planning and runs take it from there."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import h5py
import numpy as np
import pytest

from ballbotnav.artifacts.library_io import load_library, save_library
from ballbotnav.errors import ArtifactError
from ballbotnav.library.instances import Library
from ballbotnav.maps.occupancy import OccupancyMap
from ballbotnav.stages.footprint_map import footprint_map
from ballbotnav.stages.settings import Config

FOOTPRINT_RADIUS_M = 0.25
"""The model's default footprint radius, which the session library was instantiated with."""


def test_instantiate_keeps_the_map_it_tested_on(lab_library: Library, lab_map: OccupancyMap) -> None:
    inflated = lab_library.inflated_map
    assert inflated is not None and inflated.inflation_radius_m == pytest.approx(FOOTPRINT_RADIUS_M)
    np.testing.assert_array_equal(inflated.occupied, lab_map.inflated(FOOTPRINT_RADIUS_M).occupied)


def test_the_stored_map_round_trips(lab_library: Library, lab_map: OccupancyMap, tmp_path: Path) -> None:
    path = tmp_path / "library.h5"
    save_library(path, lab_library, lab_map, config_yaml="{}\n")
    loaded, occupancy, _ = load_library(path)
    assert loaded.inflated_map is not None
    np.testing.assert_array_equal(loaded.inflated_map.occupied, lab_library.inflated_map.occupied)
    assert loaded.inflated_map.inflation_radius_m == lab_library.inflated_map.inflation_radius_m
    assert loaded.inflated_map.sha256 == occupancy.sha256  # the identity of the map it was inflated from
    assert footprint_map(Config(), occupancy, loaded) is loaded.inflated_map


def test_a_library_without_one_still_plans(lab_library: Library, lab_map: OccupancyMap, tmp_path: Path) -> None:
    """Older artifacts (and hand-made libraries) have no stored map: it is inflated again, to the same cells."""
    path = tmp_path / "library.h5"
    save_library(path, dataclasses.replace(lab_library, inflated_map=None), lab_map, config_yaml="{}\n")
    loaded, occupancy, _ = load_library(path)
    assert loaded.inflated_map is None
    again = footprint_map(Config(), occupancy, loaded)
    np.testing.assert_array_equal(again.occupied, lab_library.inflated_map.occupied)


def test_another_footprint_radius_inflates_again(lab_library: Library, lab_map: OccupancyMap) -> None:
    config = Config()
    config = dataclasses.replace(config, model=dataclasses.replace(config.model, footprint_radius_m=0.35))
    wider = footprint_map(config, lab_map, lab_library)
    assert wider is not lab_library.inflated_map and wider.inflation_radius_m == pytest.approx(0.35)
    np.testing.assert_array_equal(wider.occupied, lab_map.inflated(0.35).occupied)


@pytest.mark.parametrize(
    "damage, message",
    [
        (lambda inflated: np.zeros_like(inflated), "frees cells"),
        (lambda inflated: inflated[:-1], "cells but map/occupied"),
    ],
)
def test_an_inconsistent_stored_map_is_refused(
    lab_library: Library, lab_map: OccupancyMap, tmp_path: Path, damage, message: str  # noqa: ANN001
) -> None:
    path = tmp_path / "library.h5"
    save_library(path, lab_library, lab_map, config_yaml="{}\n")
    with h5py.File(path, "r+") as f:
        inflated = np.asarray(f["map/inflated"])
        del f["map/inflated"]
        f["map/inflated"] = damage(inflated)
    with pytest.raises(ArtifactError, match=message):
        load_library(path)


def test_inflated_to_grows_by_what_is_missing(lab_map: OccupancyMap) -> None:
    once = lab_map.inflated(0.1)
    assert once.inflated_to(0.1) is once and once.inflated_to(0.05) is once
    topped = once.inflated_to(FOOTPRINT_RADIUS_M)
    assert topped.inflation_radius_m == pytest.approx(FOOTPRINT_RADIUS_M)
    np.testing.assert_array_equal(topped.occupied, once.inflated(FOOTPRINT_RADIUS_M - 0.1).occupied)
    np.testing.assert_array_equal(lab_map.inflated_to(FOOTPRINT_RADIUS_M).occupied, lab_map.inflated(FOOTPRINT_RADIUS_M).occupied)
