"""``instantiate.refine_within_m``: refinement grids only near obstacles, the first grid everywhere."""

from __future__ import annotations

import dataclasses

import numpy as np

from ballbotnav.library.instantiation import instantiate
from ballbotnav.library.settings import InstantiateConfig
from ballbotnav.maps.occupancy import inflate

CONFIG = InstantiateConfig(max_iterations=2, coverage_samples=2000)


def _pairs(library) -> set[tuple[int, int, int]]:
    return set(zip(library.template.tolist(), library.lattice[:, 0].tolist(), library.lattice[:, 1].tolist()))


def test_refine_within_limits_the_new_points(lab_policies, lab_map) -> None:
    every = instantiate(lab_policies, lab_map, CONFIG)
    far = instantiate(lab_policies, lab_map, dataclasses.replace(CONFIG, refine_within_m=100.0))
    none = instantiate(lab_policies, lab_map, dataclasses.replace(CONFIG, refine_within_m=0.0))
    near = instantiate(lab_policies, lab_map, dataclasses.replace(CONFIG, refine_within_m=0.3))
    assert _pairs(far) == _pairs(every)
    coarse = np.all(none.lattice % 2 == 0, axis=1)
    assert coarse.all()  # no point of the refinement grid is tested
    assert _pairs(none) <= _pairs(near) <= _pairs(every)
    assert len(none) < len(near) < len(every)
    # every new point kept lies within 0.3 m (plus a cell) of an inflated obstacle
    inflated = inflate(lab_map, 0.25)
    fine = near.origin[np.any(near.lattice % 2 == 1, axis=1)]
    from scipy import ndimage

    distance = ndimage.distance_transform_edt(~inflated.occupied) * inflated.resolution_m
    cell = np.floor((fine - np.asarray(inflated.origin_xy)) / inflated.resolution_m).astype(int)
    assert np.all(distance[cell[:, 1], cell[:, 0]] <= 0.3 + 1e-9)
