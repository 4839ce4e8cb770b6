"""Reading and writing ``primitives`` artifacts (docs/artifacts.md)."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from pathlib import Path

from ballbotnav.artifacts import fields
from ballbotnav.artifacts.store import (
    Artifact,
    InputRecord,
    open_artifact,
    write_artifact,
)
from ballbotnav.artifacts.validate import require_fresh_inputs
from ballbotnav.errors import ArtifactError
from ballbotnav.primitives.primitive import Primitive, PrimitiveSet, SolveReport
from ballbotnav.types import POSITION_COLUMNS, SHAPE_COLUMNS

KIND = "primitives"

_DATASETS = (
    ("t", "s", None),
    ("position", "m, m, m/s, m/s", POSITION_COLUMNS),
    ("shape", "rad, rad, rad/s, rad/s", SHAPE_COLUMNS),
    ("acceleration", "m/s^2", ("ax", "ay")),
    ("shape_acceleration", "rad/s^2", ("roll_acc", "pitch_acc")),
    ("desired", "m", ("x", "y")),
    ("torque", "N m", ("tau_x", "tau_y")),
)
_REPORT_FIELDS = tuple(f.name for f in dataclasses.fields(SolveReport))


def save_primitives(
    path: str | Path, primitives: PrimitiveSet, *, config_yaml: str, inputs: Sequence[InputRecord] = ()
) -> None:
    """Write a :class:`PrimitiveSet` as a ``primitives`` artifact, atomically."""
    with write_artifact(path, KIND, config_yaml=config_yaml, inputs=inputs) as out:
        out.attrs(distance_parameter_m=primitives.distance_parameter_m, palette_order=list(primitives.names))
        for primitive in primitives:
            group = f"primitives/{primitive.name}"
            out.attrs(
                group,
                role=primitive.role,
                duration_s=primitive.duration_s,
                displacement_m=primitive.displacement_m.tolist(),
                start_velocity=primitive.start_velocity.tolist(),
                end_velocity=primitive.end_velocity.tolist(),
                **{f"solver_{name}": getattr(primitive.report, name) for name in _REPORT_FIELDS},
            )
            for name, units, columns in _DATASETS:
                out.dataset(f"{group}/{name}", getattr(primitive, name), units=units, columns=columns)


@fields.reader
def read_primitives(artifact: Artifact) -> PrimitiveSet:
    """Build the :class:`PrimitiveSet` stored in an open ``primitives`` artifact."""
    order = artifact.attr("/", "palette_order") if "palette_order" in artifact.attrs("/") else None
    names = list(order) if order is not None else artifact.members("primitives")
    loaded = []
    for name in names:
        group = f"primitives/{name}"
        attrs = artifact.attrs(group)
        try:
            report = SolveReport(**{field: attrs[f"solver_{field}"] for field in _REPORT_FIELDS})
            arrays = {key: artifact.read(f"{group}/{key}") for key, _, _ in _DATASETS}
            loaded.append(
                Primitive(
                    name=name,
                    role=attrs["role"],
                    duration_s=attrs["duration_s"],
                    displacement_m=attrs["displacement_m"],
                    start_velocity=attrs["start_velocity"],
                    end_velocity=attrs["end_velocity"],
                    report=report,
                    **arrays,
                )
            )
        except KeyError as exc:
            raise ArtifactError(f"{artifact.path}: '{group}' has no attribute {exc}") from None
        except ArtifactError:
            raise
        except ValueError as exc:
            raise ArtifactError(f"{artifact.path}: '{group}': {exc}") from None
    return PrimitiveSet(distance_parameter_m=float(artifact.attr("/", "distance_parameter_m")), primitives=tuple(loaded))


def load_primitives(path: str | Path) -> tuple[PrimitiveSet, Artifact]:
    """Open, validate and read a ``primitives`` artifact.

    Returns the set and the artifact (closed; its path, kind, sha256 and
    provenance remain available for :func:`~ballbotnav.artifacts.input_record`).
    """
    with open_artifact(path, KIND) as artifact:
        require_fresh_inputs(artifact)
        return read_primitives(artifact), artifact
