"""Reach: from how much of the free space a tree brings the robot to its goal.

The single-goal tree serves every start only where some node that reaches the
goal can take over. Reach measures that on seeded uniform samples of the free
positions of the map inflated by the footprint:

* ``coverage`` — rest states inside the start domain of *any* library node,
  reaching or not: the most ``start_domain`` can be for this library (what
  the verified domain sizes fit into the map);
* ``start_domain`` — rest states inside the start domain of a node with a
  finite cost-to-go (the library's promise: a graceful entry exists);
* ``moving`` — the same for states moving at up to ``moving_speed_m_s``;
* ``switch_region`` — rest states inside the verified switch region of such a
  node, i.e. where the supervisor may switch into it at once (equal to
  ``start_domain`` for a library without a verified switch region);
* ``approach`` — rest states that are in such a switch region or from which an
  approach move (:mod:`ballbotnav.planning.approach`) goes to one: what a
  robot started or let go there actually does.

``start_domain`` well below ``coverage`` means covered states whose nodes
cannot reach the goal (a region cut off, or a palette that cannot join its
instances); ``coverage`` itself is low where much of the free space lies
close to obstacles, since a verified domain's swept outer domain must be
clear. Low ``start_domain`` reach with high ``approach`` reach means the robot gets
there, but partly on unverified slow moves; low ``approach`` reach means parts
of the map are cut off (narrow passages the palette cannot pass, or an
``approach.max_distance_m`` that is too short).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ballbotnav.library.coverage import StartIndex, StartKinds, sample_region
from ballbotnav.library.instances import Library
from ballbotnav.maps.occupancy import OccupancyMap
from ballbotnav.planning.approach import Approach
from ballbotnav.planning.planner import PlanTree
from ballbotnav.planning.settings import ReachConfig
from ballbotnav.types import FloatArray


@dataclasses.dataclass(frozen=True)
class ReachReport:
    """Reach fractions of one tree (see the module docstring); each in [0, 1]."""

    samples: int
    seed: int
    coverage: float
    start_domain: float
    moving: float
    switch_region: float
    approach: float

    def as_dict(self) -> dict[str, float | int]:
        """Plain mapping for summaries and artifacts."""
        return dataclasses.asdict(self)


def reach_index(library: Library, tree: PlanTree, shrink: float = 1.0, rest_shape_box: FloatArray | None = None) -> StartIndex:
    """A start-domain index of the nodes that can reach the tree's goal.

    ``shrink`` < 1 indexes the start domains shrunk towards their centres
    (the switch regions' position part); with ``rest_shape_box`` only the
    templates whose planned initial shape lies within that box of zero (a
    robot at rest with no lean) are indexed.
    """
    reaching = np.flatnonzero(tree.reachable)
    if rest_shape_box is not None:
        start_shape = np.array([p.shape[0] for p in library.policies.policies])  # rotation keeps the |box| test
        admitted = np.all(np.abs(start_shape) <= rest_shape_box, axis=1)
        template_ok = admitted[np.asarray(library.templates.policy)]
        reaching = reaching[template_ok[np.asarray(library.template)[reaching]]]
    kinds = StartKinds.from_templates(library.templates)
    if shrink != 1.0:
        kinds = dataclasses.replace(kinds, shape=kinds.shape / shrink**2)
    return StartIndex.build(kinds, library.template[reaching], library.lattice[reaching], library.grid_spacing_m)


def estimate_reach(
    library: Library,
    tree: PlanTree,
    inflated: OccupancyMap,
    config: ReachConfig | None = None,
    *,
    approach: Approach | None = None,
) -> ReachReport:
    """Reach of ``tree`` on the map ``inflated`` (obstacles grown by the footprint).

    Parameters
    ----------
    library, tree
        The library and a tree over it.
    inflated
        The map inflated by the footprint: its free cells are where the robot may stand.
    config
        Sample count, seed and speed bound.
    approach
        Approach moves on ``inflated`` (built with defaults if None).

    Returns
    -------
    ReachReport
    """
    cfg = config if config is not None else ReachConfig()
    count = int(cfg.samples)
    if count == 0:
        return ReachReport(
            samples=0, seed=cfg.seed, coverage=0.0, start_domain=0.0, moving=0.0, switch_region=0.0, approach=0.0
        )
    rng = np.random.default_rng(cfg.seed)
    rest = sample_region(inflated, (0.0, 0.0), count, rng)
    moving = _moving_samples(inflated, count, cfg.moving_speed_m_s, rng)
    index = reach_index(library, tree)
    in_start = index.covered(rest)
    in_any = in_start.copy()
    if not np.all(in_start):
        in_any[~in_start] = library.start_index().covered(rest[~in_start])
    region = library.policies.switch_region
    if region is None:
        enterable = in_start.copy()
    else:
        enterable = reach_index(library, tree, region.ratio, region.box).covered(rest)
    approach = approach if approach is not None else Approach(library, inflated)
    approached = enterable.copy()
    approached[~enterable] = approach.can_approach(tree, rest[~enterable, :2])
    return ReachReport(
        samples=count,
        seed=cfg.seed,
        coverage=float(np.mean(in_any)),
        start_domain=float(np.mean(in_start)),
        moving=float(np.mean(index.covered(moving))),
        switch_region=float(np.mean(enterable)),
        approach=float(np.mean(approached)),
    )


def _moving_samples(inflated: OccupancyMap, count: int, speed: float, rng: np.random.Generator) -> FloatArray:
    """Free positions with velocities uniform in the disc of radius ``speed``."""
    states = sample_region(inflated, (0.0, 0.0), count, rng)
    angle = rng.uniform(0.0, 2.0 * np.pi, count)
    radius = speed * np.sqrt(rng.random(count))
    states[:, 2] = radius * np.cos(angle)
    states[:, 3] = radius * np.sin(angle)
    return states
