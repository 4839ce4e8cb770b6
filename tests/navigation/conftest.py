"""Session fixtures for the navigation tests: the default palette tiled over the bundled lab maps.

The default palette (50 primitives, ``tests/conftest.py``) is designed and synthesized once per
session (about 8 s) and rescaled to :data:`LAB_SCALE_M`, the trim-domain
radius used by every planning, supervision and execution test.

Why 0.15 m: the whole default palette verifies at every scale tried — the
``verify`` stage's own sizing (default :class:`VerificationConfig`: 240
samples per policy over two orientations, sensor noise) finds the largest
scale at its 0.5 m bound, and :func:`verify_at_scale` with the same config
passes all 42 policies at 0.15 m (worst margin 0.15) and 0.12 m (0.11); the
slow test ``test_execution.py::test_lab_scale_verifies`` re-checks the
policies the lab runs use. On the lab map the D'(t) footprint (1.3 × 0.15 m)
plus the 0.25 m inflation still fits beside the walls at the four starts
0.5 m from them; at 0.17 m and above the boxes cut the starts off the goal.

The comparison mode of docs/method.md §5.4 composes by the plain prepares relation:
:func:`free_policies` is the same palette designed with ``end_conditions:
free`` (only positions and velocities pinned at the ends, so its junctions are
not graceful), tiled over the lab the same way.

One instantiation grid (spacing d = 0.5 m) is used, which keeps the
libraries small and the tests fast; the bridging moves between refined
sub-lattices are not tiled on it (test_bridging.py covers them).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from ballbotnav.control.settings import BalancingConfig
from ballbotnav.graph.build import PolicyGraph, build_graph
from ballbotnav.graph.settings import GraphConfig
from ballbotnav.library.instances import Library
from ballbotnav.library.instantiation import instantiate
from ballbotnav.library.settings import InstantiateConfig
from ballbotnav.maps.occupancy import OccupancyMap
from ballbotnav.maps.ros_map import load_map
from ballbotnav.model.params import BallbotParams
from ballbotnav.planning.planner import Planner, PlanTree
from ballbotnav.policies.policy import PolicySet
from ballbotnav.policies.settings import PolicyConfig
from ballbotnav.policies.synthesis import synthesize_policies
from ballbotnav.primitives.design import design_palette
from ballbotnav.primitives.palette import PaletteConfig, PlannerSettings

MAPS = Path(__file__).resolve().parents[2] / "maps"
"""The bundled maps."""

LAB_SCALE_M = 0.15
"""Trim-domain radius of the test library (m); see the module docstring."""

LAB_GOAL = (2.0, 2.0)
"""The paper's point-point goal (m), at rest."""

LAB_STARTS = ((0.5, 0.5), (3.0, 0.5), (0.5, 3.0), (3.0, 3.0))
"""The four starts of the paper's point-point runs (m), at rest."""

LAB_INSTANTIATE = InstantiateConfig(max_iterations=1)
"""One grid of spacing d (see the module docstring)."""


@pytest.fixture(scope="session")
def nav_params() -> BallbotParams:
    return BallbotParams()


@pytest.fixture(scope="session")
def nav_balancing() -> BalancingConfig:
    return BalancingConfig()


@pytest.fixture(scope="session")
def lab_policies(default_policies: PolicySet) -> PolicySet:
    """The default palette's policies (``tests/conftest.py``, default model) at the lab scale."""
    return default_policies.rescaled(LAB_SCALE_M)


@pytest.fixture(scope="session")
def free_policies(nav_params: BallbotParams, nav_balancing: BalancingConfig) -> PolicySet:
    """The default palette designed with free ends (not graceful), at the lab scale."""
    config = dataclasses.replace(PaletteConfig(), planner=PlannerSettings(end_conditions="free"))
    primitives = design_palette(config, nav_params, workers=1)
    return synthesize_policies(primitives, PolicyConfig(), nav_params, nav_balancing).rescaled(LAB_SCALE_M)


@pytest.fixture(scope="session")
def free_library(free_policies: PolicySet, lab_map: OccupancyMap) -> Library:
    return instantiate(free_policies, lab_map, LAB_INSTANTIATE)


@pytest.fixture(scope="session")
def lab_map() -> OccupancyMap:
    return load_map(MAPS / "lab.yaml")


@pytest.fixture(scope="session")
def lab_library(lab_policies: PolicySet, lab_map: OccupancyMap) -> Library:
    return instantiate(lab_policies, lab_map, LAB_INSTANTIATE)


@pytest.fixture(scope="session")
def lab_graph(lab_library: Library) -> PolicyGraph:
    return build_graph(lab_library)


@pytest.fixture(scope="session")
def lab_prepares_graph(lab_library: Library) -> PolicyGraph:
    """The plain-prepares graph (G1 inside S2 only) of the lab library: the comparison mode."""
    return build_graph(lab_library, GraphConfig(relation="prepares"))


@pytest.fixture(scope="session")
def lab_planner(lab_library: Library, lab_graph: PolicyGraph, lab_map: OccupancyMap) -> Planner:
    return Planner(lab_library, lab_graph, occupancy=lab_map)


@pytest.fixture(scope="session")
def lab_tree(lab_planner: Planner) -> PlanTree:
    """The fastest-time tree to (2, 2) m at rest."""
    return lab_planner.tree(LAB_GOAL)


@pytest.fixture(scope="session")
def loop_map() -> OccupancyMap:
    return load_map(MAPS / "lab_loop.yaml")


@pytest.fixture(scope="session")
def loop_planner(lab_policies: PolicySet, loop_map: OccupancyMap) -> Planner:
    """Planner on the surveillance map (one central box)."""
    library = instantiate(lab_policies, loop_map, LAB_INSTANTIATE)
    return Planner(library, build_graph(library), occupancy=loop_map)


@pytest.fixture(scope="session")
def lab_goal() -> tuple[float, float]:
    return LAB_GOAL


@pytest.fixture(scope="session")
def lab_starts() -> tuple[tuple[float, float], ...]:
    return LAB_STARTS
