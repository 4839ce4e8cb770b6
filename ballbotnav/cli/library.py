"""``ballbotnav instantiate`` and ``ballbotnav graph``."""

from __future__ import annotations

import contextlib
from pathlib import Path
from typing import Annotated

import typer

from ballbotnav.bounds import MAX_WORKERS
from ballbotnav.cli.common import (
    ConfigOption,
    JsonOption,
    ProgressOption,
    check_artifact_output,
    check_output,
    config_from,
    emit,
    output_option,
    progress_bar,
)


def instantiate_command(
    verified: Annotated[Path, typer.Argument(help="verified.h5 from verify.")],
    map_path: Annotated[Path, typer.Option("--map", "-m", help="ROS map_server YAML, or a bare PGM with --resolution.")],
    resolution: Annotated[
        float | None, typer.Option("--resolution", help="m/pixel of a bare image map (not for a YAML map).")
    ] = None,
    config: ConfigOption = None,
    output: Annotated[Path, output_option("library.h5")] = Path("library.h5"),
    workers: Annotated[
        int | None,
        typer.Option(
            "--workers", "-j", min=1, max=MAX_WORKERS,
            help="Test the map in tiles on this many local processes (default from config: 1, untiled).",
        ),
    ] = None,
    scheduler: Annotated[
        str | None,
        typer.Option(
            "--scheduler", help="Test the map in tiles on the Dask distributed cluster at this address, e.g. "
            "tcp://host:8786.",
        ),
    ] = None,
    json: JsonOption = False,
    progress: ProgressOption = True,
) -> None:
    """Tile the verified policies over a map into a library, refining the grid for coverage."""
    from ballbotnav.config import override
    from ballbotnav.policies.tasks import dask_client
    from ballbotnav.stages import library as library_stage

    settings = config_from(config)
    if workers is not None:
        settings = override(settings, "instantiate.workers", workers, source="--workers")
    check_artifact_output(output, verified, config, *library_stage.map_files(map_path))
    with contextlib.ExitStack() as stack:
        client = None
        if scheduler is not None:
            client = dask_client(scheduler, task="instantiation")
            stack.callback(client.close)
        report = stack.enter_context(progress_bar(progress))
        outcome = library_stage.write_library(
            verified, map_path, settings, output, report, resolution_m=resolution, config_path=config, client=client
        )
    emit(outcome.summary.fields, as_json=json, text=outcome.summary.text)


def graph_command(
    library_path: Annotated[Path, typer.Argument(metavar="LIBRARY", help="library.h5 from instantiate.")],
    config: ConfigOption = None,
    output: Annotated[Path, output_option("graph.h5")] = Path("graph.h5"),
    graphml: Annotated[Path | None, typer.Option("--graphml", help="Also write the graph as GraphML here.")] = None,
    json: JsonOption = False,
) -> None:
    """Link the library's instances by the gracefully-prepares relation (CSR; GraphML on request)."""
    from ballbotnav.stages import library as library_stage

    settings = config_from(config)
    check_artifact_output(output, library_path, config)
    if graphml is not None:
        check_output(graphml, library_path, config, output)
    outcome = library_stage.write_graph(library_path, settings, output, graphml=graphml)
    emit(outcome.summary.fields, as_json=json, text=outcome.summary.text)
