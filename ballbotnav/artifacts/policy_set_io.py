"""Reading and writing a :class:`~ballbotnav.policies.policy.PolicySet` inside an artifact (docs/artifacts.md).

``policies``, ``verified`` and ``library`` artifacts all hold a policy set in
the same layout: root attributes, ``trim_shape`` and the group ``/policies``.
The group is packed: one row per policy in the tables ``name``, ``primitive``,
``role``, ``duration_s`` and ``sample_start``, and every policy's samples
concatenated in one dataset per quantity (``t``, ``center``, ``gain``, ...),
policy ``k`` owning rows ``sample_start[k]:sample_start[k + 1]`` — a
contiguous ragged array, as the CF conventions store ragged data. Reading a
set is then a dozen dataset reads however many policies it has (a ladder of
rungs holds hundreds), which is most of what ``plan`` spends loading a library.

This module reads and writes that layout alone, so that loading a library
(``plan``, ``simulate``) does not import the verification it does not use;
:mod:`~ballbotnav.artifacts.policies_io` adds the verification records.
"""

from __future__ import annotations

import numpy as np

from ballbotnav.artifacts import fields
from ballbotnav.artifacts.store import Artifact, ArtifactWriter
from ballbotnav.errors import ArtifactError
from ballbotnav.policies.policy import Policy, PolicySet, SwitchRegion
from ballbotnav.types import POSITION_COLUMNS, SHAPE_COLUMNS

POLICY_GROUP = "policies"
"""The group holding the packed policy set."""

_P_UNITS = "1/m^2, 1/(m m/s), 1/(m/s)^2"
SAMPLE_DATASETS = (
    ("t", "s", None),
    ("center", "m, m, m/s, m/s", POSITION_COLUMNS),
    ("gain", "rad/m, rad s/m", None),
    ("lean", "rad", ("roll", "pitch")),
    ("domain_P", _P_UNITS, None),
    ("outer_P", _P_UNITS, None),
    ("shape", "rad, rad, rad/s, rad/s", SHAPE_COLUMNS),
    ("acceleration", "m/s^2", ("ax", "ay")),
)
"""Per-sample quantities of every policy, concatenated along the first axis: (name, units, columns)."""

TABLE_DATASETS = ("name", "primitive", "role", "duration_s", "sample_start")
"""Per-policy tables of the packed group (``sample_start`` has one more row: the end of the last policy)."""

_SHAPE_MATRICES = ("domain_P", "outer_P")
"""Sample quantities that are stacks of ellipsoid shape matrices (positive definite)."""


def write_policy_set(out: ArtifactWriter, policies: PolicySet) -> None:
    """Write a policy set (root attributes, ``trim_shape`` and the packed ``/policies`` group) into an artifact."""
    out.attrs(
        domain_scale_m=policies.domain_scale_m,
        goal_ratio=policies.goal_ratio,
        outer_ratio=policies.outer_ratio,
        outer_period_s=policies.outer_period_s,
    )
    out.dataset("trim_shape", policies.trim_shape, units="1 (times 1/domain_scale_m^2)")
    region = policies.switch_region
    if region is not None:
        out.attrs(
            "switch_region",
            ratio=region.ratio,
            lean_rad=region.lean_rad,
            lean_rate_rad_s=region.lean_rate_rad_s,
        )
    group = POLICY_GROUP
    members = tuple(policies)
    out.dataset(f"{group}/name", np.array([p.name for p in members], dtype=object), units="1")
    out.dataset(f"{group}/primitive", np.array([p.primitive for p in members], dtype=object), units="1")
    out.dataset(f"{group}/role", np.array([p.role for p in members], dtype=object), units="1")
    out.dataset(f"{group}/duration_s", np.array([p.duration_s for p in members], dtype=float), units="s")
    counts = [p.t.size for p in members]
    out.dataset(f"{group}/sample_start", np.concatenate([[0], np.cumsum(counts)]).astype(np.int64), units="index")
    for name, units, columns in SAMPLE_DATASETS:
        out.dataset(
            f"{group}/{name}",
            np.concatenate([getattr(p, name) for p in members], axis=0),
            units=units,
            columns=columns,
        )


@fields.reader
def read_policy_set(artifact: Artifact) -> PolicySet:
    """The :class:`PolicySet` stored in an open ``policies``, ``verified`` or ``library`` artifact."""
    group = POLICY_GROUP
    tables = {key: artifact.read(f"{group}/{key}") for key in TABLE_DATASETS if key != "sample_start"}
    names = [str(name) for name in tables["name"]]
    count = len(names)
    for key in ("primitive", "role", "duration_s"):
        if np.shape(tables[key]) != (count,):
            raise ArtifactError(f"{artifact.path}: '{group}/{key}' has shape {np.shape(tables[key])}, expected ({count},)")
    durations = fields.finite(artifact.path, f"{group}/duration_s", tables["duration_s"], minimum=0.0)
    arrays = artifact.read_many(group, [key for key, _, _ in SAMPLE_DATASETS])
    if arrays["t"].ndim != 1:
        raise ArtifactError(f"{artifact.path}: '{group}/t' must be one-dimensional, got shape {arrays['t'].shape}")
    rows = arrays["t"].shape[0]
    starts = fields.indices(artifact.path, f"{group}/sample_start", artifact.read(f"{group}/sample_start"), 0, rows)
    if starts.shape != (count + 1,) or starts[0] != 0 or starts[-1] != rows or np.any(np.diff(starts) < 0):
        raise ArtifactError(
            f"{artifact.path}: '{group}/sample_start' must rise from 0 to {rows} in {count + 1} entries"
        )
    for key, array in arrays.items():
        if array.shape[:1] != (rows,):
            raise ArtifactError(f"{artifact.path}: '{group}/{key}' has shape {array.shape}, 't' has {rows} rows")
    for key in _SHAPE_MATRICES:
        fields.positive_definite(artifact.path, f"{group}/{key}", arrays[key])
    for array in arrays.values():
        array.setflags(write=False)  # the policies share these (read-only) rows instead of copying them
    loaded = []
    for index, name in enumerate(names):
        rows_of = slice(int(starts[index]), int(starts[index + 1]))
        try:
            loaded.append(
                Policy(
                    name=name,
                    primitive=str(tables["primitive"][index]),
                    role=str(tables["role"][index]),
                    duration_s=float(durations[index]),
                    **{key: array[rows_of] for key, array in arrays.items()},
                )
            )
        except ValueError as exc:
            raise ArtifactError(f"{artifact.path}: '{group}' row {index} ({name}): {exc}") from None
    try:
        return PolicySet(
            policies=tuple(loaded),
            domain_scale_m=float(artifact.attr("/", "domain_scale_m")),
            trim_shape=fields.positive_definite(
                artifact.path, "trim_shape", artifact.read("trim_shape")
            ),
            goal_ratio=float(artifact.attr("/", "goal_ratio")),
            outer_ratio=float(artifact.attr("/", "outer_ratio")),
            outer_period_s=float(artifact.attr("/", "outer_period_s")),
            switch_region=_read_switch_region(artifact),
        )
    except ArtifactError:
        raise
    except ValueError as exc:
        raise ArtifactError(f"{artifact.path}: {exc}") from None


def _read_switch_region(artifact: Artifact) -> SwitchRegion | None:
    if "switch_region" not in artifact.members("/"):
        return None
    attrs = artifact.attrs("switch_region")
    try:
        return SwitchRegion(
            ratio=float(attrs["ratio"]),
            lean_rad=float(attrs["lean_rad"]),
            lean_rate_rad_s=float(attrs["lean_rate_rad_s"]),
        )
    except KeyError as exc:
        raise ArtifactError(
            f"{artifact.path}: 'switch_region' has no attribute {exc}"
        ) from None
