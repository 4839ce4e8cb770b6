"""``ballbotnav instantiate`` and ``ballbotnav graph``."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Annotated

import typer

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
    table,
)


def instantiate_command(
    verified: Annotated[Path, typer.Argument(help="verified.h5 from verify.")],
    map_path: Annotated[Path, typer.Option("--map", "-m", help="ROS map_server YAML, or a bare PGM with --resolution.")],
    resolution: Annotated[
        float | None, typer.Option("--resolution", help="m/pixel of a bare image map (not for a YAML map).")
    ] = None,
    config: ConfigOption = None,
    output: Annotated[Path, output_option("library.h5")] = Path("library.h5"),
    json: JsonOption = False,
    progress: ProgressOption = True,
) -> None:
    """Tile the verified policies over a map into a library, refining the grid for coverage."""
    import numpy as np

    from ballbotnav.artifacts import input_record, refuse_output
    from ballbotnav.artifacts.library_io import save_library
    from ballbotnav.artifacts.policies_io import load_verified
    from ballbotnav.stages import library as library_stage
    from ballbotnav.stages.settings import sections_from_yaml, sections_yaml

    settings = config_from(config)
    check_artifact_output(output, verified, config, *library_stage.map_files(map_path))
    policies, ladder, source = load_verified(verified)
    refuse_output(output, source)
    design = sections_from_yaml(source.provenance.config_yaml, source=f"{verified} (recorded config)")
    occupancy = library_stage.read_map(map_path, resolution)
    settings = library_stage.with_design_model(settings, design, source=config)
    started = time.perf_counter()
    with progress_bar(progress) as report:
        library = library_stage.run_instantiate(settings, policies, occupancy, report, ladder=ladder)
    elapsed = time.perf_counter() - started
    save_library(
        output,
        library,
        occupancy,
        config_yaml=sections_yaml(settings, *library_stage.INSTANTIATE_SECTIONS),
        inputs=[input_record(source, relative_to=output.parent)],
    )
    rows = [[h.iteration, h.grid_spacing_m, h.grid_points, h.tested, h.instances, h.coverage, h.seconds] for h in library.history]
    text = table(["grid", "spacing [m]", "points", "tested", "instances", "coverage", "time [s]"], rows)
    rungs = library.scales.scales_m if library.scales is not None else (library.policies.domain_scale_m,)
    per_rung = [int(np.count_nonzero(np.isclose(library.scale_m, r))) for r in rungs]
    text += (
        f"\n\n{len(library)} instances of {len(library.base_palette)} policies at {len(rungs)} scale(s) on {map_path}, "
        f"coverage {library.coverage:.1%}, {elapsed:.2f} s -> {output}"
        + ("\ninstances per scale: " + ", ".join(f"{r:.3f} m: {n}" for r, n in zip(rungs, per_rung)) if len(rungs) > 1 else "")
    )
    summary = {
        "output": str(output),
        "map": str(map_path),
        "map_sha256": library.map_sha256,
        "instances": len(library),
        "palette": len(library.base_palette),
        "scales_m": [{"scale_m": r, "instances": n} for r, n in zip(rungs, per_rung)],
        "coverage": library.coverage,
        "iterations": [
            {"spacing_m": h.grid_spacing_m, "instances": h.instances, "coverage": h.coverage, "seconds": h.seconds}
            for h in library.history
        ],
        "seconds": round(elapsed, 4),
    }
    emit(summary, as_json=json, text=text)


def graph_command(
    library_path: Annotated[Path, typer.Argument(metavar="LIBRARY", help="library.h5 from instantiate.")],
    config: ConfigOption = None,
    output: Annotated[Path, output_option("graph.h5")] = Path("graph.h5"),
    graphml: Annotated[Path | None, typer.Option("--graphml", help="Also write the graph as GraphML here.")] = None,
    json: JsonOption = False,
) -> None:
    """Link the library's instances by the gracefully-prepares relation (CSR; GraphML on request)."""
    from ballbotnav.artifacts import input_record, refuse_output
    from ballbotnav.artifacts.library_io import load_library, save_graph
    from ballbotnav.navigation.graph import write_graphml
    from ballbotnav.navigation.policy_graph import JunctionGraph
    from ballbotnav.stages import library as library_stage
    from ballbotnav.stages.settings import sections_yaml

    settings = config_from(config)
    check_artifact_output(output, library_path, config)
    if graphml is not None:
        check_output(graphml, library_path, config, output)
    library, _, source = load_library(library_path)
    refuse_output(output, source)
    if graphml is not None:
        refuse_output(graphml, source)
    started = time.perf_counter()
    graph = library_stage.run_graph(settings, library)
    elapsed = time.perf_counter() - started
    save_graph(
        output,
        graph,
        config_yaml=sections_yaml(settings, *library_stage.GRAPH_SECTIONS),
        inputs=[input_record(source, relative_to=output.parent)],
    )
    if graphml is not None:
        write_graphml(graph, library, graphml)
    csr = graph.graph if isinstance(graph, JunctionGraph) else graph
    sources = int((csr.indptr[1 : graph.nodes + 1] > csr.indptr[: graph.nodes]).sum())
    summary = {
        "output": str(output),
        "relation": graph.relation,
        "nodes": graph.nodes,
        "edges": graph.edges,
        "nodes_with_successors": sources,
        "graphml": None if graphml is None else str(graphml),
        "seconds": round(elapsed, 4),
    }
    text = (
        f"{graph.relation} graph: {graph.nodes} nodes, {graph.edges} edges "
        f"({sources} nodes with a successor), built in {elapsed:.3f} s -> {output}"
    )
    if graphml is not None:
        text += f" (GraphML: {graphml})"
    emit(summary, as_json=json, text=text)
