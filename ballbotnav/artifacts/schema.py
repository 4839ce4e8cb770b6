"""The artifact schema: what every kind of artifact must contain (docs/artifacts.md).

This module is pure data plus a structural validator; it is the contract that
``ballbotnav check`` enforces and that ``docs/artifacts.md`` documents. A kind
lists its required root attributes, its required root datasets, and groups of
uniformly shaped members (one per primitive or policy) with their own required
attributes and datasets.
"""

from __future__ import annotations

from dataclasses import dataclass, field

SCHEMA_VERSION = 2
"""Version of the layout written by this release. Readers refuse newer files."""

OLDEST_READABLE_VERSION: dict[str, int] = {"policies": 2, "verified": 2, "library": 2}
"""Per kind, the oldest layout this release reads (version 2 packed the policy set); other kinds read every version."""

PROVENANCE_ATTRS = (
    "kind",
    "schema_version",
    "ballbotnav_version",
    "created_utc",
    "config_yaml",
    "config_sha256",
    "inputs",
)


@dataclass(frozen=True)
class GroupSchema:
    """Members of a container group, e.g. every ``/primitives/<name>``."""

    container: str
    attrs: tuple[str, ...] = ()
    datasets: tuple[str, ...] = ()
    min_members: int = 1


@dataclass(frozen=True)
class KindSchema:
    """Required content of one artifact kind."""

    kind: str
    attrs: tuple[str, ...] = ()
    datasets: tuple[str, ...] = ()
    groups: tuple[GroupSchema, ...] = field(default_factory=tuple)
    description: str = ""


_POLICY_SET = tuple(
    f"policies/{name}"
    for name in ("name", "primitive", "role", "duration_s", "sample_start", "t", "center", "gain", "lean",
                 "domain_P", "outer_P", "shape", "acceleration")
)
"""The packed policy set every ``policies``, ``verified`` and ``library`` artifact holds."""

SCHEMAS: dict[str, KindSchema] = {
    schema.kind: schema
    for schema in (
        KindSchema(
            "primitives",
            attrs=("distance_parameter_m",),
            groups=(
                GroupSchema(
                    "primitives",
                    attrs=("role", "duration_s", "displacement_m", "start_velocity", "end_velocity"),
                    datasets=("t", "position", "shape", "acceleration", "desired", "torque"),
                ),
            ),
            description="the palette of motion primitives M(d), one group per primitive",
        ),
        KindSchema(
            "policies",
            attrs=("domain_scale_m", "goal_ratio", "outer_ratio", "outer_period_s"),
            datasets=("trim_shape", *_POLICY_SET),
            description="motion policies: primitive + tracking law + domains",
        ),
        KindSchema(
            "verified",
            attrs=("domain_scale_m", "goal_ratio", "outer_ratio", "outer_period_s", "domain_scale"),
            datasets=("trim_shape", *_POLICY_SET),
            groups=(GroupSchema("verification", attrs=("verified", "samples", "failures")),),
            description="motion policies with their verification report",
        ),
        KindSchema(
            "library",
            attrs=("map_sha256", "grid_spacing_m", "coverage", "iterations"),
            datasets=(
                "palette", "policy", "origin", "heading", "duration_s", "start_center", "goal_center", *_POLICY_SET
            ),
            description="palette policies instantiated over a map",
        ),
        KindSchema(
            "graph",
            datasets=("indptr", "indices"),
            description="the gracefully-prepares graph over a library (CSR, row = from-node)",
        ),
        KindSchema(
            "tree",
            attrs=("goal_node", "goal_state", "criterion"),
            datasets=("next", "cost_to_go"),
            description="the single-goal optimal tree: next node and cost-to-go per node",
        ),
        KindSchema(
            "run",
            attrs=("outcome", "driver", "arrival_s"),
            datasets=("t", "state", "lean_ref", "policy", "events"),
            description="a logged execution on a simulated or real robot",
        ),
    )
}

KINDS = tuple(SCHEMAS)
