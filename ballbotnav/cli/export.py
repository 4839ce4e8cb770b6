"""``ballbotnav export``: a run, library or tree as MCAP (ROS 2 messages; Foxglove, ros2 bag) or CSV."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from ballbotnav.cli.common import JsonOption, emit


def export(
    artifact: Annotated[Path, typer.Argument(help="A run, library or tree artifact.")],
    format_name: Annotated[
        str | None,
        typer.Option("--format", "-f", help="mcap | csv (default: by the suffix of -o, else mcap; csv: runs only)."),
    ] = None,
    output: Annotated[
        Path | None, typer.Option("--output", "-o", help="File to write (default: ARTIFACT with .mcap or .csv).")
    ] = None,
    json: JsonOption = False,
) -> None:
    """Export an artifact for other tools: MCAP with ROS 2 messages (Foxglove, ros2 bag) or CSV (PlotJuggler).

    A run becomes /tf (map -> base_link), the robot's pose, body angles, lean
    reference, planned reference, supervisor events, active domains and the
    map; a library its map and start domains; a tree those and its routes.
    Topics, clock and CSV columns: docs/export.md.
    """
    from ballbotnav.stages.export import export_artifact

    summary = export_artifact(artifact, output, format_name)
    total = sum(summary.messages.values())
    unit = "rows" if summary.format == "csv" else f"messages on {len(summary.messages)} topics"
    note = "" if summary.with_library else " (its library was not found: no reference, domains or map)"
    emit(
        {
            "source": str(summary.source),
            "output": str(summary.output),
            "kind": summary.kind,
            "format": summary.format,
            "messages": summary.messages,
            "with_library": summary.with_library,
        },
        as_json=json,
        text=f"{summary.kind} {summary.source} -> {summary.output}: {total} {unit}{note}",
    )
