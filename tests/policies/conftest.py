"""Session fixtures for the policy tests: a small designed palette and its policies.

The small palette has the rest trim, the slow cruise along +x and three
maneuvers planned by the real shape planner (rest-to-rest move, start, and a
90° left turn that ends at the cruise turned by 90°), so it has junctions in
several orientations. The default palette and its policies for the slow tests
(``default_primitives``, ``default_policies``) come from ``tests/conftest.py``.
"""

from __future__ import annotations

import dataclasses

import pytest

from ballbotnav.control.settings import BalancingConfig
from ballbotnav.model.params import BallbotParams
from ballbotnav.policies.policy import PolicySet
from ballbotnav.policies.settings import PolicyConfig
from ballbotnav.policies.synthesis import synthesize_policies
from ballbotnav.primitives.design import design_palette
from ballbotnav.primitives.palette import PaletteConfig, default_primitive_specs
from ballbotnav.primitives.primitive import PrimitiveSet

SMALL_PALETTE = ("rest", "cruise_x_slow", "move_x1", "start_x_slow", "turn_left_slow")


@pytest.fixture(scope="session")
def params() -> BallbotParams:
    return BallbotParams()


@pytest.fixture(scope="session")
def balancing() -> BalancingConfig:
    return BalancingConfig()


@pytest.fixture(scope="session")
def small_primitives(params: BallbotParams) -> PrimitiveSet:
    specs = {spec.name: spec for spec in default_primitive_specs()}
    config = dataclasses.replace(PaletteConfig(), primitives=tuple(specs[name] for name in SMALL_PALETTE))
    return design_palette(config, params, workers=1)


@pytest.fixture(scope="session")
def small_policies(small_primitives: PrimitiveSet, params: BallbotParams, balancing: BalancingConfig) -> PolicySet:
    return synthesize_policies(small_primitives, PolicyConfig(), params, balancing)
