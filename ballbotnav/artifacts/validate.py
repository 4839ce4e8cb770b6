"""Structural and provenance checks of artifacts, one line per problem.

:func:`structure_problems` compares an open artifact with its kind's schema;
:func:`provenance_problems` re-hashes the recorded configuration and walks the
chain of upstream artifacts. :func:`require_fresh_inputs` is what a stage calls
before it trusts an input: it raises :class:`~ballbotnav.errors.StaleInputError`
when an upstream artifact changed after the input was made from it.
"""

from __future__ import annotations

from pathlib import Path

from ballbotnav.artifacts.schema import SCHEMAS
from ballbotnav.artifacts.store import (
    Artifact,
    file_sha256,
    open_artifact,
    resolve_input,
    text_sha256,
)
from ballbotnav.errors import ArtifactError, CorruptArtifactError, StaleInputError
from ballbotnav.paths import check_target
from ballbotnav.safe_yaml import YamlProblem, load_yaml


def structure_problems(artifact: Artifact) -> list[str]:
    """Missing attributes or datasets, datasets without units, columns that do not fit."""
    schema = SCHEMAS[artifact.kind]
    path = artifact.path
    problems: list[str] = []
    root_attrs = artifact.attrs("/")
    problems += [f"{path}: missing root attribute '{key}'" for key in schema.attrs if key not in root_attrs]
    problems += [f"{path}: missing dataset '{name}'" for name in schema.datasets if not artifact.has(name)]
    for group in schema.groups:
        if not artifact.has(group.container):
            problems.append(f"{path}: missing group '{group.container}'")
            continue
        members = artifact.members(group.container)
        if len(members) < group.min_members:
            problems.append(f"{path}: group '{group.container}' has no members")
        for member in members:
            where = f"{group.container}/{member}"
            attrs = artifact.attrs(where)
            problems += [f"{path}: '{where}' has no attribute '{key}'" for key in group.attrs if key not in attrs]
            problems += [
                f"{path}: missing dataset '{where}/{name}'" for name in group.datasets if not artifact.has(f"{where}/{name}")
            ]
    for info in artifact.datasets():
        if info.units is None:
            problems.append(f"{path}: dataset '{info.name}' has no 'units' attribute")
        if info.columns is not None and (not info.shape or info.shape[-1] != len(info.columns)):
            problems.append(f"{path}: dataset '{info.name}' has {len(info.columns)} columns but shape {info.shape}")
    problems += artifact.read_all()
    return problems


def provenance_problems(artifact: Artifact, *, _seen: set[Path] | None = None) -> list[str]:
    """Config hash mismatches and stale or missing inputs, up the whole chain."""
    seen = set() if _seen is None else _seen
    seen.add(artifact.path.resolve())
    path = artifact.path
    problems: list[str] = []
    provenance = artifact.provenance
    if text_sha256(provenance.config_yaml) != provenance.config_sha256:
        problems.append(f"{path}: config_sha256 does not match the recorded config_yaml")
    try:
        load_yaml(provenance.config_yaml)
    except YamlProblem:
        problems.append(f"{path}: the recorded config_yaml is not valid YAML")
    for record in provenance.inputs:
        upstream = resolve_input(path, record)
        if not upstream.exists():
            problems.append(f"{path}: input {record.path} ({record.kind}) is missing")
            continue
        if file_sha256(upstream) != record.sha256:
            problems.append(f"{path}: input {record.path} ({record.kind}) has changed since (stale: sha256 mismatch)")
            continue
        if upstream.resolve() in seen:
            continue
        try:
            with open_artifact(upstream, record.kind) as parent:
                problems += provenance_problems(parent, _seen=seen)
        except ArtifactError as exc:
            problems.append(f"{path}: input {record.path}: {exc}")
    return problems


def recorded_inputs(artifact: Artifact) -> list[Path]:
    """Where the upstream artifacts recorded in an artifact's provenance are now."""
    return [resolve_input(artifact.path, record) for record in artifact.provenance.inputs]


def require_fresh_inputs(artifact: Artifact) -> dict[Path, str]:
    """Raise :class:`StaleInputError` if an upstream artifact that still exists has changed.

    Inputs that are no longer present are tolerated (artifacts may be copied
    elsewhere on their own); ``ballbotnav check`` reports them.

    Returns
    -------
    dict
        The hash of every input found (where it is now → its sha256), for a
        caller that opens one of them next (:func:`open_artifact`'s ``sha256``).
    """
    hashes: dict[Path, str] = {}
    for record in artifact.provenance.inputs:
        upstream = resolve_input(artifact.path, record)
        if not upstream.exists():
            continue
        hashes[upstream] = file_sha256(upstream)
        if hashes[upstream] != record.sha256:
            raise StaleInputError(
                f"{artifact.path}: stale — its input {record.path} ({record.kind}) has changed since it was made; "
                "re-run the stage that made it"
            )
    return hashes


def refuse_output(output: Path | None, *artifacts: Artifact) -> None:
    """Refuse (ArtifactError) an output that is one of the opened artifacts or an input they record.

    A stage hashes, and trusts, the upstream artifacts of its inputs, so
    overwriting one would make its own input stale, or lose it. None: no output.
    """
    if output is not None:
        check_target(output, [source for artifact in artifacts for source in (artifact.path, *recorded_inputs(artifact))])


def upstream_path(artifact: Artifact, kind: str) -> Path:
    """Where the input of ``kind`` recorded in an artifact's provenance is now.

    Raises
    ------
    CorruptArtifactError
        If the artifact records no such input, or the file is no longer there.
    """
    for record in artifact.provenance.inputs:
        if record.kind == kind:
            location = resolve_input(artifact.path, record)
            if not location.exists():
                raise CorruptArtifactError(
                    f"{artifact.path}: its input {record.path} ({kind}) is missing; keep the pipeline's artifacts together"
                )
            return location
    raise CorruptArtifactError(f"{artifact.path}: records no '{kind}' input")
