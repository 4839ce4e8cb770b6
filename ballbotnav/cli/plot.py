"""``ballbotnav plot``: the figure of an artifact (PNG, SVG or PDF by suffix; GIF/MP4 for animations)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from ballbotnav.cli.common import check_output


def plot(
    artifact: Annotated[Path, typer.Argument(help="Any artifact: primitives, policies, verified, library, graph, tree, run.")],
    output: Annotated[Path | None, typer.Option("--output", "-o", help="Figure file (default: ARTIFACT with .png).")] = None,
    kind: Annotated[
        str | None,
        typer.Option("--kind", help="primitives | domains | library | tree | run | angles | animation (default by artifact)."),
    ] = None,
    policy: Annotated[str | None, typer.Option("--policy", help="Which policy's domains to draw (policies/verified).")] = None,
) -> None:
    """Draw the figure of an artifact: primitives, domains, library, tree, run, body angles or an animation."""
    from ballbotnav.stages.figures import figure_of

    target = output if output is not None else artifact.with_suffix(".png")
    check_output(target, artifact)
    written = figure_of(artifact, target, kind, policy)
    typer.echo(f"{artifact} -> {written}")
