"""The ``graph`` config section, apart from the graph builders.

This module imports nothing heavier than numpy, so the whole configuration
(:mod:`ballbotnav.stages.settings`) loads quickly; the modules that do the
work read these classes from here.
"""

from __future__ import annotations

import dataclasses
from typing import Literal

from ballbotnav.config import setting
from ballbotnav.policies.settings import JunctionTolerance

Relation = Literal["gracefully_prepares", "prepares"]


@dataclasses.dataclass(frozen=True)
class GraphConfig:
    """Configuration of the ``graph`` stage (the ``graph`` config section)."""

    relation: Relation = setting(
        "gracefully_prepares",
        doc="edge relation: gracefully_prepares (conditions i-iii) or prepares (G1 inside S2 only)",
    )
    tolerance: JunctionTolerance = setting(JunctionTolerance(), doc="how closely policies must agree at a junction")
    form: Literal["explicit", "junction"] = setting(
        "explicit",
        doc="explicit = every edge stored, as the paper has it; junction = edges through (start class, grid point) "
        "states: the same paths and costs with ~10x fewer edges stored, faster trees and repairs, for large maps "
        "(GraphML expands it, up to MAX_EXPANDED_EDGES)",
    )


