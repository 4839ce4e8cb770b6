"""Coverage of the position-state region by start domains, against an all-instances brute force."""

from __future__ import annotations

import numpy as np
import pytest

from ballbotnav.library import coverage as coverage_module
from ballbotnav.library.coverage import (
    StartIndex,
    StartKinds,
    coverage_fraction,
    sample_region,
    scaled_families,
)
from ballbotnav.library.instances import Library
from ballbotnav.library.instantiation import instantiate
from ballbotnav.library.scales import ScaledPalette
from ballbotnav.library.settings import InstantiateConfig
from ballbotnav.library.templates import PaletteTemplates
from ballbotnav.maps.occupancy import OccupancyMap
from ballbotnav.policies.policy import Policy, PolicySet
from ballbotnav.policies.trim_domain import trim_coefficients, trim_shape

D = 0.5
"""Grid spacing (m)."""

SCALE = 0.15
"""Trim-domain position radius (m)."""

SIGMAS = 4.0
"""Allowed deviation of a sampled fraction from its expectation, in standard errors."""

K_TRIM = np.array([[0.0, 0.16, 0.0, 0.22], [0.16, 0.0, 0.22, 0.0]])


def straight(name: str, role: str, v0: tuple, v1: tuple, duration: float, samples: int = 11) -> Policy:
    """Constant-acceleration motion from v0 to v1 with constant trim-domain shape."""
    t = np.linspace(0.0, duration, samples)[:, None]
    v0, v1 = np.asarray(v0, float), np.asarray(v1, float)
    position = v0 * t + 0.5 * (v1 - v0) / duration * t**2
    velocity = v0 + (v1 - v0) / duration * t
    shape = trim_shape(*trim_coefficients(SCALE, 0.17, -0.3))
    return Policy(
        name=name, primitive=name, role=role, duration_s=duration, t=t[:, 0],
        center=np.concatenate([position, velocity], axis=1), gain=np.broadcast_to(K_TRIM, (samples, 2, 4)),
        lean=np.zeros((samples, 2)), domain_P=np.broadcast_to(shape, (samples, 4, 4)),
        outer_P=np.broadcast_to(shape / 1.3**2, (samples, 4, 4)), shape=np.zeros((samples, 4)),
        acceleration=np.broadcast_to((v1 - v0) / duration, (samples, 2)),
    )


@pytest.fixture(scope="module")
def palette() -> PolicySet:
    diag = 0.25 / np.sqrt(2.0)
    policies = (
        straight("rest", "trim", (0, 0), (0, 0), 1.0),
        straight("cruise_x", "trim", (0.25, 0), (0.25, 0), 2.0),
        straight("cruise_diag", "trim", (diag, diag), (diag, diag), D / diag),
        straight("start_x", "maneuver", (0, 0), (0.25, 0), 4.0),
    )
    return PolicySet(
        policies=policies, domain_scale_m=SCALE, trim_shape=trim_shape(*trim_coefficients(1.0, 0.17 / SCALE, -0.3)),
        goal_ratio=0.8, outer_ratio=1.3, outer_period_s=0.01,
    )


@pytest.fixture(scope="module")
def room() -> OccupancyMap:
    rows, cols = 30, 34
    occupied = np.zeros((rows, cols), dtype=bool)
    occupied[10:16, 12:18] = True
    return OccupancyMap.from_array(occupied, 0.1, (-0.21, -0.43), source="room")


@pytest.fixture(scope="module")
def library(palette: PolicySet, room: OccupancyMap) -> Library:
    config = InstantiateConfig(
        max_iterations=3, footprint_radius_m=0.2, coverage_samples=4000, velocity_box_m_s=(0.2, 0.2)
    )
    return instantiate(palette, room, config)


def brute_covered(library: Library, states: np.ndarray) -> np.ndarray:
    err = states[:, None, :] - library.start_center[None, :, :]
    levels = np.einsum("nki,kij,nkj->nk", err, library.start_shapes(), err)
    return np.any(levels <= 1.0, axis=1)


def test_start_kinds_group_equal_start_domains(palette: PolicySet) -> None:
    kinds = StartKinds.from_templates(PaletteTemplates.from_policies(palette))
    # rest (4 turns) and start_x (4 turns) start at rest; each cruise turn is its own kind
    assert len(kinds) == 1 + 4 + 4
    kind = kinds.kind.reshape(-1, 4)
    assert len(set(kind[0])) == 1 and set(kind[0]) == set(kind[3])
    assert len(set(kind[1]) | set(kind[2])) == 8


@pytest.mark.parametrize("weight", [0.0, 2.0, np.inf])
def test_covered_equals_brute_force(
    monkeypatch: pytest.MonkeyPatch, library: Library, room: OccupancyMap, weight: float
) -> None:
    monkeypatch.setattr(coverage_module, "KEY_MAJOR_WEIGHT", weight)  # sample-major, mixed, instance-major
    rng = np.random.default_rng(5)
    states = sample_region(room.inflated(0.2), (0.35, 0.35), 6000, rng)
    near = library.start_center[rng.integers(0, len(library), 2000)] + rng.normal(0, 0.08, (2000, 4))
    states = np.concatenate([states, near])
    expected = brute_covered(library, states)
    got = library.start_index().covered(states)
    np.testing.assert_array_equal(got, expected)
    assert 0.05 < expected.mean() < 0.95


def test_coverage_is_monotone_in_iterations(library: Library) -> None:
    coverage = [r.coverage for r in library.history]
    sizes = [r.instances for r in library.history]
    assert len(library.history) == 3
    assert all(a <= b for a, b in zip(coverage, coverage[1:]))
    assert all(a < b for a, b in zip(sizes, sizes[1:]))
    assert coverage[-1] > coverage[0]
    assert [r.grid_spacing_m for r in library.history] == [D, D / 2, D / 4]


def test_library_coverage_is_the_covered_fraction_of_the_samples(library: Library, room: OccupancyMap) -> None:
    samples = sample_region(room.inflated(0.2), (0.2, 0.2), 4000, 0)  # the instantiate defaults: seed 0
    assert coverage_fraction(library.start_index(), samples) == library.coverage
    assert library.coverage == pytest.approx(brute_covered(library, samples).mean())


def test_refinement_stops_at_the_target(palette: PolicySet, room: OccupancyMap) -> None:
    config = InstantiateConfig(
        max_iterations=3, coverage_target=0.01, footprint_radius_m=0.2, coverage_samples=1000
    )
    library = instantiate(palette, room, config)
    assert library.iterations == 1
    assert library.coverage >= 0.01


def test_samples_are_uniform_over_the_free_region(room: OccupancyMap) -> None:
    inflated = room.inflated(0.2)
    count = 40000
    states = sample_region(inflated, (0.3, 0.1), count, 11)
    assert np.all(inflated.is_free(states[:, :2]))
    assert np.all(np.abs(states[:, 2]) <= 0.3) and np.all(np.abs(states[:, 3]) <= 0.1)
    # the free cells left of column 12 get their share of the samples
    split = 12
    share = np.count_nonzero(~inflated.occupied[:, :split]) / np.count_nonzero(~inflated.occupied)
    got = np.mean(states[:, 0] < inflated.origin_xy[0] + split * inflated.resolution_m)
    sigma = np.sqrt(share * (1 - share) / count)
    assert abs(got - share) < SIGMAS * sigma + 1e-12
    assert abs(np.mean(states[:, 2] > 0.15) - 0.25) < SIGMAS * np.sqrt(0.25 * 0.75 / count)


def test_sampling_needs_free_space() -> None:
    full = OccupancyMap.from_array(np.ones((3, 3), dtype=bool), 0.1)
    with pytest.raises(ValueError, match="free"):
        sample_region(full, (0.1, 0.1), 10)


def test_empty_index_covers_nothing(palette: PolicySet) -> None:
    kinds = StartKinds.from_templates(PaletteTemplates.from_policies(palette))
    index = StartIndex.build(kinds, np.zeros(0, np.int64), np.zeros((0, 2), np.int64), D)
    assert not np.any(index.covered(np.zeros((5, 4))))
    with pytest.raises(ValueError, match="grid index"):
        StartIndex.build(kinds, np.zeros(1, np.int64), np.array([[2**21, 0]]), D)


@pytest.fixture(scope="module")
def scaled_library(palette: PolicySet, room: OccupancyMap) -> Library:
    config = InstantiateConfig(
        max_iterations=2, footprint_radius_m=0.2, coverage_samples=2000, velocity_box_m_s=(0.2, 0.2)
    )
    return instantiate(ScaledPalette.build(palette, [SCALE, 1.3 * SCALE, 1.7 * SCALE]), room, config)


def scaled_kinds(library: Library) -> StartKinds:
    scales = library.scales
    assert scales is not None
    factors = np.asarray(scales.scales_m) / scales.base.domain_scale_m
    family, scale = scaled_families(PaletteTemplates.from_policies(scales.base), factors)
    return StartKinds.from_templates(library.templates, family, scale)


@pytest.mark.parametrize("weight", [0.0, np.inf])
def test_nested_families_cover_like_every_instance(
    monkeypatch: pytest.MonkeyPatch, scaled_library: Library, room: OccupancyMap, weight: float
) -> None:
    monkeypatch.setattr(coverage_module, "KEY_MAJOR_WEIGHT", weight)
    library = scaled_library
    assert len(set(library.scale_m.tolist())) == 3
    rng = np.random.default_rng(8)
    states = sample_region(room.inflated(0.2), (0.35, 0.35), 6000, rng)
    near = library.start_center[rng.integers(0, len(library), 3000)] + rng.normal(0, 0.1, (3000, 4))
    states = np.concatenate([states, near])
    expected = brute_covered(library, states)
    nested = StartIndex.build(scaled_kinds(library), library.template, library.lattice, library.grid_spacing_m)
    flat = library.start_index()
    assert nested.keys.size < flat.keys.size  # only the largest rung of a family per grid point is indexed
    np.testing.assert_array_equal(nested.covered(states), expected)
    np.testing.assert_array_equal(flat.covered(states), expected)
    assert 0.05 < expected.mean() < 0.95


def test_packed_top_keys_equal_the_largest_per_family(scaled_library: Library) -> None:
    """The index keys from one sort of packed (family key, scale rank) are those of the lexsort path."""
    library = scaled_library
    kinds = scaled_kinds(library)
    rng = np.random.default_rng(4)
    for count in (1, 50, len(library)):
        pick = np.sort(rng.choice(len(library), count, replace=False))
        template, lattice = library.template[pick], library.lattice[pick]
        top = coverage_module._largest_per_family(kinds, template, lattice)
        expected = np.unique(coverage_module.lattice_keys(kinds.kind[template[top]], lattice[top]))
        np.testing.assert_array_equal(coverage_module._top_keys(kinds, template, lattice), expected)


def test_instantiate_coverage_of_a_scaled_palette_is_the_brute_force_fraction(
    scaled_library: Library, room: OccupancyMap
) -> None:
    samples = sample_region(room.inflated(0.2), (0.2, 0.2), 2000, 0)
    assert scaled_library.coverage == pytest.approx(brute_covered(scaled_library, samples).mean())


def test_families_need_distinct_scales(palette: PolicySet) -> None:
    templates = PaletteTemplates.from_policies(palette)
    family = np.zeros(len(templates), dtype=np.int64)
    scale = np.ones(len(templates))
    scale[0] = 1.0 + 1e-9
    with pytest.raises(ValueError, match="differ"):
        StartKinds.from_templates(templates, family, scale)


def test_velocity_boxes_drop_no_state_the_level_accepts(monkeypatch: pytest.MonkeyPatch, library: Library) -> None:
    """States on (just inside, just outside) the velocity extremes of start domains: the same answer with the
    velocity-box prefilter as without it (instance-major, where it applies)."""
    monkeypatch.setattr(coverage_module, "KEY_MAJOR_WEIGHT", 1e9)  # every kind instance-major
    rng = np.random.default_rng(11)
    nodes = rng.integers(0, len(library), 300)
    shapes = library.start_shapes(nodes)
    inverse = np.linalg.inv(shapes)
    states = []
    for axis in (2, 3):
        # the point of the domain's boundary farthest along the axis: e = P^-1 u_k / sqrt((P^-1)_kk)
        direction = inverse[:, :, axis] / np.sqrt(inverse[:, axis, axis])[:, None]
        for sign in (1.0, -1.0):
            for factor in (1.0 - 1e-12, 1.0, 1.0 + 1e-12):
                states.append(library.start_center[nodes] + sign * factor * direction)
    states = np.concatenate(states)
    index = library.start_index()
    with_boxes = index.covered(states)
    wide = (np.full((1, 2), -np.inf), np.full((1, 2), np.inf))
    monkeypatch.setattr(
        coverage_module.StartIndex,
        "_velocity_boxes",
        lambda self, keys: (np.repeat(wide[0], keys.size, axis=0), np.repeat(wide[1], keys.size, axis=0)),
    )
    np.testing.assert_array_equal(with_boxes, index.covered(states))
    assert with_boxes.any()
