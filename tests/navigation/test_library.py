"""Instantiation: swept footprints, the vectorised collision test and the Library type.

The fast path (rasterised row runs + free-run gathers) is compared with an
independent brute force that places every candidate policy with
``Policy.placed``, takes the XY shadow of every sampled outer domain and tests
every map cell's grown closed square against it (centre, corners, edges).
Kept instances are also checked by sampling their continuous sweep.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from ballbotnav.config import parse_section
from ballbotnav.errors import ConfigError, MapError
from ballbotnav.library.footprint import Footprints, rasterise, swept_shadows
from ballbotnav.library.instances import Library, heading_to_turns
from ballbotnav.library.instantiation import instantiate
from ballbotnav.library.settings import InstantiateConfig
from ballbotnav.library.templates import PaletteTemplates, palette_grid_spacing
from ballbotnav.maps.occupancy import OccupancyMap
from ballbotnav.policies.policy import Policy, PolicySet, turn_shapes
from ballbotnav.policies.trim_domain import trim_coefficients, trim_shape

D = 0.5
"""Grid spacing of the synthetic palette (m)."""

SCALE, GOAL, OUTER = 0.15, 0.8, 1.3
"""Trim-domain radius (m), goal ratio and outer ratio of the synthetic palette."""

LEVEL_TOL = 1e-9
"""Slack on an ellipse level when the brute force decides that a cell square touches it."""

FOOTPRINT_M = 0.2
"""Footprint radius used on the test maps (m)."""

SWEEP_SAMPLES = 400
"""Random (time, point) samples of the continuous sweep per kept instance."""

K_TRIM = np.array([[0.0, 0.16, 0.0, 0.22], [0.16, 0.0, 0.22, 0.0]])
"""A tracking gain invariant under the quarter turns."""


# ---------------------------------------------------------------------- a synthetic palette
def _quintic(p0: float, v0: float, p1: float, v1: float, duration: float, t: np.ndarray) -> tuple:
    """Position, velocity, acceleration of the quintic with zero end accelerations."""
    s = t / duration
    h00, h10, h01, h11 = (
        1 - 10 * s**3 + 15 * s**4 - 6 * s**5,
        s - 6 * s**3 + 8 * s**4 - 3 * s**5,
        10 * s**3 - 15 * s**4 + 6 * s**5,
        -4 * s**3 + 7 * s**4 - 3 * s**5,
    )
    d00, d10, d01, d11 = (
        -30 * s**2 + 60 * s**3 - 30 * s**4,
        1 - 18 * s**2 + 32 * s**3 - 15 * s**4,
        30 * s**2 - 60 * s**3 + 30 * s**4,
        -12 * s**2 + 28 * s**3 - 15 * s**4,
    )
    a00, a10, a01, a11 = (
        -60 * s + 180 * s**2 - 120 * s**3,
        -36 * s + 96 * s**2 - 60 * s**3,
        60 * s - 180 * s**2 + 120 * s**3,
        -24 * s + 84 * s**2 - 60 * s**3,
    )
    pos = h00 * p0 + h10 * duration * v0 + h01 * p1 + h11 * duration * v1
    vel = (d00 * p0 + d10 * duration * v0 + d01 * p1 + d11 * duration * v1) / duration
    acc = (a00 * p0 + a10 * duration * v0 + a01 * p1 + a11 * duration * v1) / duration**2
    return pos, vel, acc


def synthetic_policy(name: str, end: tuple, v0: tuple, v1: tuple, duration: float, samples: int = 21) -> Policy:
    """A policy along quintic position trajectories with trim domains shrinking to the goal ratio."""
    t = np.linspace(0.0, duration, samples)
    axes = [_quintic(0.0, v0[k], end[k] * D, v1[k], duration, t) for k in range(2)]
    center = np.stack([axes[0][0], axes[1][0], axes[0][1], axes[1][1]], axis=1)
    acceleration = np.stack([axes[0][2], axes[1][2]], axis=1)
    shape = trim_shape(*trim_coefficients(1.0, 1.15, -0.35))
    rho = GOAL ** (2.0 * t / duration)
    domain = shape[None] / (SCALE**2 * rho[:, None, None])
    role = "trim" if name.startswith(("rest", "cruise")) else "maneuver"
    return Policy(
        name=name, primitive=name, role=role, duration_s=duration, t=t, center=center,
        gain=np.broadcast_to(K_TRIM, (samples, 2, 4)), lean=np.zeros((samples, 2)),
        domain_P=domain, outer_P=domain / OUTER**2, shape=np.zeros((samples, 4)), acceleration=acceleration,
    )


def synthetic_palette() -> PolicySet:
    zero, slow_x, slow_y = (0.0, 0.0), (0.25, 0.0), (0.0, 0.25)
    policies = (
        synthetic_policy("rest", (0, 0), zero, zero, 1.0),
        synthetic_policy("cruise_x", (1, 0), slow_x, slow_x, 2.0),
        synthetic_policy("move_x1", (1, 0), zero, zero, 2.5),
        synthetic_policy("start_x", (1, 0), zero, slow_x, 4.0),
        synthetic_policy("stop_x", (1, 0), slow_x, zero, 4.0),
        synthetic_policy("turn_left", (1, 1), slow_x, slow_y, 4.0),
        synthetic_policy("knight", (2, 1), zero, zero, 3.5, samples=31),
    )
    return PolicySet(
        policies=policies, domain_scale_m=SCALE, trim_shape=trim_shape(*trim_coefficients(1.0, 1.15, -0.35)),
        goal_ratio=GOAL, outer_ratio=OUTER, outer_period_s=0.01,
    )


@pytest.fixture(scope="module")
def palette() -> PolicySet:
    return synthetic_palette()


def small_map(origin: tuple[float, float] = (-0.33, -0.61), resolution: float = 0.1) -> OccupancyMap:
    """A 2.6 m x 2.4 m room with two boxes; the origin puts grid points off cell corners."""
    rows, cols = int(round(2.4 / resolution)), int(round(2.6 / resolution))
    y, x = np.mgrid[0:rows, 0:cols]
    cx = origin[0] + (x + 0.5) * resolution
    cy = origin[1] + (y + 0.5) * resolution
    occupied = ((cx > 0.6) & (cx < 0.9) & (cy > 0.4) & (cy < 1.0)) | ((cx > 1.5) & (cy > 1.3) & (cy < 1.5))
    return OccupancyMap.from_array(occupied, resolution, origin, source="test room")


# ---------------------------------------------------------------------- brute force
def box_meets_ellipse(center: np.ndarray, inverse: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """(n,) whether closed boxes [lo, hi] (n, 2) meet the ellipse {(p-c)^T inverse^-1 (p-c) <= 1}."""
    q = np.linalg.inv(inverse)

    def level(px: np.ndarray, py: np.ndarray) -> np.ndarray:
        dx, dy = px - center[0], py - center[1]
        return q[0, 0] * dx * dx + 2 * q[0, 1] * dx * dy + q[1, 1] * dy * dy

    best = np.where(np.all((center >= lo) & (center <= hi), axis=1), 0.0, np.inf)
    for y in (lo[:, 1], hi[:, 1]):  # horizontal edges: minimise the level along x
        dx = np.clip(-q[0, 1] * (y - center[1]) / q[0, 0], lo[:, 0] - center[0], hi[:, 0] - center[0])
        best = np.minimum(best, level(center[0] + dx, y))
    for x in (lo[:, 0], hi[:, 0]):
        dy = np.clip(-q[0, 1] * (x - center[0]) / q[1, 1], lo[:, 1] - center[1], hi[:, 1] - center[1])
        best = np.minimum(best, level(x, center[1] + dy))
    return best <= 1.0 + LEVEL_TOL


def sweep_margins(center_xy: np.ndarray) -> np.ndarray:
    step = np.linalg.norm(np.diff(center_xy, axis=0), axis=1)
    margin = np.zeros(center_xy.shape[0])
    margin[:-1] = step
    margin[1:] = np.maximum(margin[1:], step)
    return margin


def brute_cells(policy: Policy, occupancy: OccupancyMap) -> set[tuple[int, int]]:
    """World cells (row, col) whose grown closed square meets a sampled outer shadow of ``policy``."""
    res = occupancy.resolution_m
    origin = np.asarray(occupancy.origin_xy)
    margins = sweep_margins(policy.center[:, :2])
    cells: set[tuple[int, int]] = set()
    for k in range(policy.samples):
        inverse = np.linalg.inv(policy.outer_P[k])[:2, :2]
        c = policy.center[k, :2]
        half = np.sqrt(np.diag(inverse)) + margins[k]
        j0, i0 = np.floor((c - half - origin) / res).astype(int) - 1
        j1, i1 = np.floor((c + half - origin) / res).astype(int) + 1
        i, j = (a.ravel() for a in np.mgrid[i0 : i1 + 1, j0 : j1 + 1])
        corner = origin + np.stack([j, i], axis=1) * res
        hit = box_meets_ellipse(c, inverse, corner - margins[k], corner + res + margins[k])
        cells.update(zip(i[hit].tolist(), j[hit].tolist()))
    return cells


def brute_clear(policy: Policy, inflated: OccupancyMap) -> bool:
    rows, cols = inflated.shape
    for i, j in brute_cells(policy, inflated):
        if not (0 <= i < rows and 0 <= j < cols) or inflated.occupied[i, j]:
            return False
    return True


def sweep_points(policy: Policy, count: int, rng: np.random.Generator) -> np.ndarray:
    """Random points of the continuous XY sweep of D'(t): interior and boundary of random-time shadows."""
    times = rng.uniform(0.0, policy.duration_s, count)
    sampled = policy.sample(times)
    inverse = np.linalg.inv(sampled.outer_P)[:, :2, :2]
    factor = np.linalg.cholesky(inverse)
    direction = rng.standard_normal((count, 2))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    radius = np.where(rng.random(count) < 0.5, 1.0, np.sqrt(rng.random(count)))
    return sampled.center[:, :2] + np.einsum("nij,nj->ni", factor, direction * radius[:, None])


# ---------------------------------------------------------------------- footprints
@pytest.mark.parametrize("phase", [(0.0, 0.0), (0.5, 0.0), (0.3, 0.8), (0.999, 0.25)])
@pytest.mark.parametrize("tolerance", [0.0, 0.005])
def test_rasterised_footprints_equal_a_per_cell_check(palette: PolicySet, phase, tolerance: float) -> None:
    res = 0.05
    shadows = swept_shadows(palette, "outer", tolerance_m=tolerance)
    runs = rasterise(shadows, res, phase)
    for slot in range(shadows.slots):
        mine = set(map(tuple, runs.cells(slot).tolist()))
        select = shadows.slot == slot
        expected: set[tuple[int, int]] = set()
        for c, inverse, m in zip(shadows.center[select], shadows.inverse[select], shadows.margin[select]):
            u = c / res + np.asarray(phase)
            half = np.sqrt(np.diag(inverse)) / res + m / res
            i, j = (a.ravel() for a in np.mgrid[
                int(np.floor(u[1] - half[1])) - 1 : int(np.floor(u[1] + half[1])) + 2,
                int(np.floor(u[0] - half[0])) - 1 : int(np.floor(u[0] + half[0])) + 2,
            ])
            corner = np.stack([j, i], axis=1).astype(float)
            hit = box_meets_ellipse(u, inverse / res**2, corner - m / res, corner + 1 + m / res)
            expected.update(zip(i[hit].tolist(), j[hit].tolist()))
        assert mine == expected, f"template {shadows.template_ids[slot]} at phase {phase}"


def test_decimated_sweep_covers_the_continuous_sweep(palette: PolicySet) -> None:
    rng = np.random.default_rng(3)
    footprints = Footprints(palette, "outer")
    assert footprints.shadows.slot.size < swept_shadows(palette, "outer", tolerance_m=0.0).slot.size
    res = 0.05
    for phase in [(0.0, 0.0), (0.37, 0.71)]:
        runs = footprints.runs(res, phase)
        for slot, template in enumerate(footprints.shadows.template_ids):
            policy = palette.policies[template // 4].placed(template % 4)
            points = sweep_points(policy, SWEEP_SAMPLES, rng)
            cells = np.floor(points / res + np.asarray(phase)).astype(int)[:, ::-1]
            swept = set(map(tuple, runs.cells(slot).tolist()))
            assert set(map(tuple, cells.tolist())) <= swept, f"template {template}"


def test_rest_trim_has_one_orientation(palette: PolicySet) -> None:
    distinct = PaletteTemplates.from_policies(palette).distinct.reshape(-1, 4)
    np.testing.assert_array_equal(distinct[0], [True, False, False, False])
    assert np.all(distinct[1:])


def test_templates_match_placed_policies(palette: PolicySet) -> None:
    templates = PaletteTemplates.from_policies(palette)
    for t in range(len(templates)):
        placed = palette.policies[t // 4].placed(t % 4).junction_data()
        np.testing.assert_array_equal(templates.start_vector[t], placed.start_vector)
        np.testing.assert_array_equal(templates.end_vector[t], placed.end_vector)
        np.testing.assert_array_equal(templates.end_gain[t], placed.end_gain)
        np.testing.assert_array_equal(templates.goal_shape[t], placed.goal_domain.shape)
        np.testing.assert_array_equal(templates.start_center[t], placed.start_domain.center)


# ---------------------------------------------------------------------- instantiation
@pytest.fixture(scope="module")
def room() -> OccupancyMap:
    return small_map()


@pytest.fixture(scope="module")
def room_library(palette: PolicySet, room: OccupancyMap) -> Library:
    config = InstantiateConfig(max_iterations=2, footprint_radius_m=FOOTPRINT_M, coverage_samples=2000)
    return instantiate(palette, room, config, footprints=Footprints(palette, "outer", tolerance_m=0.0))


@pytest.mark.slow
def test_instantiation_equals_brute_force(palette: PolicySet, room: OccupancyMap, room_library: Library) -> None:
    inflated = room.inflated(FOOTPRINT_M)
    h = room_library.grid_spacing_m
    assert h == pytest.approx(D / 2)
    x0, x1, y0, y1 = room.extent
    ix = np.arange(math.ceil(x0 / h), math.floor(x1 / h) + 1)
    iy = np.arange(math.ceil(y0 / h), math.floor(y1 / h) + 1)
    templates = PaletteTemplates.from_policies(palette)
    expected = set()
    for gx in ix:
        for gy in iy:
            origin = np.array([gx * h, gy * h])
            if not inflated.is_free(origin):
                continue
            for t in np.flatnonzero(templates.distinct):
                if brute_clear(palette.policies[t // 4].placed(t % 4, origin), inflated):
                    expected.add((int(t), int(gx), int(gy)))
    got = set(zip(room_library.template.tolist(), *room_library.lattice.T.tolist()))
    assert got == expected
    assert len(got) > 50


def test_instances_are_sorted_by_template_then_grid_row_and_column(room_library: Library) -> None:
    lattice = room_library.lattice
    order = np.lexsort((lattice[:, 0], lattice[:, 1], room_library.template))
    np.testing.assert_array_equal(order, np.arange(len(room_library)))
    keys = np.stack([room_library.template, lattice[:, 1], lattice[:, 0]], axis=1)
    assert np.unique(keys, axis=0).shape[0] == len(room_library)  # each (template, grid point) once


def test_kept_instances_do_not_touch_obstacles(palette: PolicySet, room: OccupancyMap) -> None:
    rng = np.random.default_rng(7)
    config = InstantiateConfig(max_iterations=3, footprint_radius_m=FOOTPRINT_M, coverage_samples=500)
    library = instantiate(palette, room, config)  # decimated sweep, several grid phases
    inflated = room.inflated(FOOTPRINT_M)
    circle = FOOTPRINT_M * (1 - 1e-9) * np.stack(
        [np.cos(np.linspace(0, 2 * np.pi, 16, endpoint=False)), np.sin(np.linspace(0, 2 * np.pi, 16, endpoint=False))],
        axis=1,
    )
    for k in rng.choice(len(library), size=min(len(library), 300), replace=False):
        points = sweep_points(library.instance(k), 100, rng)
        assert np.all(inflated.is_free(points)), f"instance {k} ({library.names[k]})"
        body = (points[:, None, :] + circle[None]).reshape(-1, 2)
        assert np.all(room.is_free(body)), f"instance {k} ({library.names[k]}) touches an obstacle"


def test_outside_the_map_counts_as_obstacle(palette: PolicySet) -> None:
    free = OccupancyMap.from_array(np.zeros((20, 20), dtype=bool), 0.1, (0.0, 0.0))
    config = InstantiateConfig(max_iterations=1, footprint_radius_m=1e-3, coverage_samples=200)
    library = instantiate(palette, free, config, footprints=Footprints(palette, "outer", tolerance_m=0.0))
    assert len(library) > 0
    for k in range(len(library)):
        cells = np.array(sorted(brute_cells(library.instance(k), free)))
        assert cells.min() >= 0 and cells[:, 0].max() < 20 and cells[:, 1].max() < 20


def test_grid_is_anchored_in_world_coordinates(palette: PolicySet) -> None:
    # the map origin is not a multiple of d, the grid points still are
    room = small_map(origin=(-0.37, -0.29), resolution=0.05)
    config = InstantiateConfig(max_iterations=1, footprint_radius_m=FOOTPRINT_M, coverage_samples=200)
    library = instantiate(palette, room, config)
    np.testing.assert_array_equal(library.origin, library.lattice * D)
    rest = library.origin[library.policy == 0]
    assert {tuple(o) for o in rest.tolist()} >= {(0.5, 1.5), (1.5, 0.5)}
    finer = instantiate(palette, room, dataclasses.replace(config, max_iterations=3))
    np.testing.assert_array_equal(finer.origin, finer.lattice * (D / 4))


def test_outer_domain_is_the_safer_choice(palette: PolicySet, room: OccupancyMap) -> None:
    config = InstantiateConfig(max_iterations=1, footprint_radius_m=FOOTPRINT_M, coverage_samples=200)
    outer = instantiate(palette, room, config)
    inner = instantiate(palette, room, dataclasses.replace(config, collision_domain="domain"))
    keys = lambda lib: set(zip(lib.template.tolist(), *lib.lattice.T.tolist()))  # noqa: E731
    assert keys(outer) < keys(inner)


def test_footprint_radius_comes_from_the_model_by_default(palette: PolicySet, room: OccupancyMap) -> None:
    from ballbotnav.model.params import BallbotParams

    params = dataclasses.replace(BallbotParams(), footprint_radius_m=FOOTPRINT_M)
    config = InstantiateConfig(max_iterations=1, coverage_samples=200)
    by_params = instantiate(palette, room, config, params)
    by_config = instantiate(palette, room, dataclasses.replace(config, footprint_radius_m=FOOTPRINT_M))
    np.testing.assert_array_equal(by_params.template, by_config.template)
    # an already inflated map is not inflated twice
    pre = instantiate(palette, room.inflated(FOOTPRINT_M), config, params)
    np.testing.assert_array_equal(pre.template, by_config.template)


def test_no_free_cell_is_a_map_error(palette: PolicySet) -> None:
    tiny = OccupancyMap.from_array(np.zeros((4, 4), dtype=bool), 0.1, (0.0, 0.0), source="tiny.yaml")
    with pytest.raises(MapError, match="tiny.yaml"):
        instantiate(palette, tiny, InstantiateConfig(footprint_radius_m=0.25))


# ---------------------------------------------------------------------- the Library type
def test_library_instances_are_the_placed_policies(room_library: Library) -> None:
    for k in np.linspace(0, len(room_library) - 1, 25).astype(int):
        policy = room_library.instance(k)
        np.testing.assert_array_equal(room_library.start_center[k], policy.center[0])
        np.testing.assert_array_equal(room_library.goal_center[k], policy.center[-1])
        np.testing.assert_array_equal(room_library.start_shapes([k])[0], policy.domain_P[0])
        np.testing.assert_array_equal(room_library.goal_domain(k).shape, policy.domain_P[-1])
        base = room_library.policies.policies[room_library.policy[k]]
        turned = turn_shapes(base.domain_P[-1], room_library.turns[k])
        np.testing.assert_array_equal(room_library.goal_shapes([k])[0], turned)
        assert room_library.duration_s[k] == policy.duration_s
        assert room_library.heading[k] == pytest.approx(room_library.turns[k] * math.pi / 2)
    with pytest.raises(IndexError):
        room_library.instance(len(room_library))


def test_library_records_its_provenance(room: OccupancyMap, room_library: Library) -> None:
    assert room_library.map_sha256 == room.sha256
    assert room_library.iterations == len(room_library.history) == 2
    assert room_library.coverage == room_library.history[-1].coverage
    assert room_library.palette == tuple(p.name for p in room_library.policies)
    assert [r.grid_spacing_m for r in room_library.history] == [D, D / 2]


def test_library_validates_its_arrays(palette: PolicySet) -> None:
    good = dict(
        policies=palette, policy=[0, 1], turns=[0, 3], origin=[[0.5, 1.0], [1.0, -0.5]],
        grid_spacing_m=0.5, map_sha256="x", coverage=0.5, iterations=1,
    )
    assert len(Library(**good)) == 2
    for change, message in [
        ({"origin": [[0.5, 1.1], [1.0, -0.5]]}, "multiples"),
        ({"turns": [0, 4]}, "turns"),
        ({"policy": [0, 99]}, "indices"),
        ({"coverage": 1.5}, "coverage"),
        ({"turns": [0]}, "shape"),
    ]:
        with pytest.raises(ValueError, match=message):
            Library(**{**good, **change})


def test_heading_to_turns() -> None:
    headings = [0.0, math.pi / 2, math.pi, -math.pi / 2, 2 * math.pi]
    np.testing.assert_array_equal(heading_to_turns(headings), [0, 1, 2, 3, 0])
    with pytest.raises(ValueError, match="90"):
        heading_to_turns([0.1])


def test_grid_spacing_is_inferred_from_the_palette(palette: PolicySet) -> None:
    assert palette_grid_spacing(palette) == D
    odd = dataclasses.replace(
        palette, policies=palette.policies + (synthetic_policy("odd", (4 / 3, 0), (0, 0), (0, 0), 2.0),)
    )
    with pytest.raises(ValueError, match="odd"):
        palette_grid_spacing(odd)
    with pytest.raises(ValueError, match="moves"):
        palette_grid_spacing(palette.subset(["rest"]))
    bridged = dataclasses.replace(
        palette, policies=palette.policies + (synthetic_policy("bridge", (1 / 8, 0), (0, 0), (0, 0), 2.0),)
    )
    assert palette_grid_spacing(bridged) == D  # a bridging move's d/8 is not the grid


def test_instantiate_config_is_a_config_section() -> None:
    config = parse_section(
        InstantiateConfig, {"max_iterations": 2, "velocity_box_m_s": [0.2, 0.1], "collision_domain": "domain"},
        source="test.yaml", path="instantiate",
    )
    assert config.velocity_box_m_s == (0.2, 0.1)
    with pytest.raises(ConfigError, match="instantiate.collision_domain"):
        parse_section(InstantiateConfig, {"collision_domain": "inner"}, source="test.yaml", path="instantiate")
    with pytest.raises(ConfigError, match="instantiate.coverage_target"):
        parse_section(InstantiateConfig, {"coverage_target": 1.5}, source="test.yaml", path="instantiate")
