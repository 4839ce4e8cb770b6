"""Bridging moves: instances on the refinement grids' sub-lattices reach goals on any sub-lattice."""

from __future__ import annotations

import numpy as np
import pytest

from ballbotnav.graph.build import build_graph
from ballbotnav.library.instances import Library
from ballbotnav.library.instantiation import instantiate
from ballbotnav.library.settings import InstantiateConfig
from ballbotnav.library.templates import palette_grid_spacing
from ballbotnav.maps.occupancy import OccupancyMap
from ballbotnav.planning.planner import Planner
from ballbotnav.policies.policy import PolicySet

MOVES = ("rest", "move_x1", "move_diag1")
BRIDGES = ("bridge_x_half", "bridge_x_quarter", "bridge_diag_half", "bridge_diag_quarter")
D_M = 0.5
GOAL = (1.0, 1.0)
ROOM_M = 2.5
CELL_M = 0.05


def _room() -> OccupancyMap:
    """An empty 2.5 m square room with a one-cell wall round it."""
    cells = int(round(ROOM_M / CELL_M))
    occupied = np.zeros((cells, cells), dtype=bool)
    occupied[[0, -1], :] = True
    occupied[:, [0, -1]] = True
    return OccupancyMap.from_array(occupied, CELL_M, (-0.25, -0.25), source="empty room")


def _config(levels: int) -> InstantiateConfig:
    """``levels`` regular grids and no margin grid (tests/navigation/test_margin_grid.py has that)."""
    return InstantiateConfig(
        grid_spacing_m=D_M, max_iterations=levels, coverage_samples=2000, refined_instance_budget=10**9,
        margin_within_m=None,
    )


@pytest.fixture(scope="module")
def palette(lab_policies: PolicySet) -> PolicySet:
    return lab_policies.subset([*MOVES, *BRIDGES])


@pytest.fixture(scope="module")
def room() -> OccupancyMap:
    return _room()


def _tiled(library: Library) -> set[str]:
    names = library.policies.names
    return {names[int(k)] for k in np.unique(library.policy)}


def test_grid_spacing_comes_from_the_moving_trims(lab_policies: PolicySet, palette: PolicySet) -> None:
    """The bridges' d/4 steps do not shrink the first grid: d is a moving trim's step."""
    assert palette_grid_spacing(lab_policies) == D_M
    assert palette_grid_spacing(lab_policies.subset(["rest", "cruise_x_slow", *BRIDGES])) == D_M


@pytest.mark.parametrize(
    ("levels", "expected"),
    [(1, ()), (2, ("bridge_x_half", "bridge_diag_half")), (3, BRIDGES)],
)
def test_a_bridge_is_tiled_only_where_the_finest_grid_holds_its_end(
    palette: PolicySet, room: OccupancyMap, levels: int, expected: tuple[str, ...]
) -> None:
    library = instantiate(palette, room, _config(levels))
    assert library.grid_spacing_m == D_M / 2 ** (levels - 1)
    assert _tiled(library) & set(BRIDGES) == set(expected)
    assert set(MOVES) <= _tiled(library)


def _reaching_sub_lattices(palette: PolicySet, room: OccupancyMap) -> tuple[set[tuple[int, int]], int]:
    """The sub-lattice classes (lattice mod d/h) of the rest nodes that reach GOAL, and how many classes there are."""
    library = instantiate(palette, room, _config(3))
    tree = Planner(library, build_graph(library), occupancy=room).tree(GOAL)
    per_step = int(round(D_M / library.grid_spacing_m))
    rest = np.asarray(library.policy) == library.policies.names.index("rest")
    classes = {tuple(c) for c in (library.lattice[rest] % per_step).tolist()}
    reaching = {tuple(c) for c in (library.lattice[rest & tree.reachable] % per_step).tolist()}
    assert reaching <= classes
    return reaching, len(classes)


def test_every_sub_lattice_reaches_the_goal_with_bridges(palette: PolicySet, room: OccupancyMap) -> None:
    """All 16 sub-lattices of the d/4 grid hold rest nodes, and with bridges every one of them reaches the goal."""
    reaching, classes = _reaching_sub_lattices(palette, room)
    assert classes == 16
    assert len(reaching) == classes


def test_without_bridges_only_the_goals_own_sub_lattices_reach_it(palette: PolicySet, room: OccupancyMap) -> None:
    """The counter-check: moves of whole d never leave their sub-lattice."""
    reaching, classes = _reaching_sub_lattices(palette.subset(list(MOVES)), room)
    assert classes == 16
    assert len(reaching) < classes
