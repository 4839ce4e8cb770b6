"""``ballbotnav inspect`` and ``ballbotnav check``."""

from __future__ import annotations

import json as json_module
from pathlib import Path
from typing import Annotated

import typer

from ballbotnav.errors import ArtifactError

EXIT_PROBLEMS = 1
EXIT_UNREADABLE = 2


def inspect(
    artifact: Annotated[Path, typer.Argument(help="An artifact written by a ballbotnav stage.")],
    json: Annotated[bool, typer.Option("--json", help="Print machine-readable JSON.")] = False,
    kind: Annotated[str | None, typer.Option(help="Refuse the file unless it is of this kind.")] = None,
) -> None:
    """Show an artifact's kind, provenance, inputs and datasets (shape, dtype, units)."""
    from ballbotnav.stages.inspection import describe_artifact

    info = describe_artifact(artifact, kind)
    if json:
        typer.echo(json_module.dumps(info, indent=2))
        return
    prov = info["provenance"]
    typer.echo(f"{info['path']}: {info['kind']} artifact (schema {prov['schema_version']})")
    typer.echo(f"  made by ballbotnav {prov['ballbotnav_version']} at {prov['created_utc']}")
    typer.echo(f"  config sha256 {prov['config_sha256'][:16]}…   file sha256 {info['sha256'][:16]}…")
    if info["inputs"]:
        typer.echo("  inputs:")
        for record in info["inputs"]:
            typer.echo(f"    {record['kind']:<10} {record['path']}  ({record['sha256'][:12]}…)")
    if info["attributes"]:
        typer.echo("  attributes:")
        for key, value in info["attributes"].items():
            typer.echo(f"    {key} = {_short(value)}")
    typer.echo(f"  datasets ({len(info['datasets'])}):")
    width = max((len(d["name"]) for d in info["datasets"]), default=0)
    for d in info["datasets"]:
        shape = "×".join(map(str, d["shape"])) or "scalar"
        columns = f"  [{', '.join(d['columns'])}]" if d["columns"] else ""
        typer.echo(f"    {d['name']:<{width}}  {shape:>10}  {d['dtype']:<8} {d['units'] or '?'}{columns}")


def _short(value: object) -> str:
    text = str(value)
    return text if len(text) <= 70 else text[:67] + "..."


def check(
    artifacts: Annotated[list[Path], typer.Argument(help="One or more artifacts to audit.")],
    kind: Annotated[str | None, typer.Option(help="Every file must be of this kind.")] = None,
) -> None:
    """Audit artifacts: integrity, schema, provenance chain and physics.

    Exit 0 if all are sound, 1 with one line per problem, 2 if a file cannot be
    read as an artifact at all.
    """
    from ballbotnav.stages.inspection import check_artifact

    unreadable = 0
    problems = 0
    for path in artifacts:
        try:
            found = check_artifact(path, kind)
        except ArtifactError as exc:
            typer.echo(f"ballbotnav: error: {' '.join(str(exc).split())}", err=True)
            unreadable += 1
            continue
        for line in found:
            typer.echo(line)
        problems += len(found)
        if not found:
            typer.echo(f"{path}: ok")
    if unreadable:
        raise typer.Exit(EXIT_UNREADABLE)
    if problems:
        raise typer.Exit(EXIT_PROBLEMS)
