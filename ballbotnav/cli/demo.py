"""``ballbotnav demo``: the main job — the whole pipeline on the lab map and the paper's experiments."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from ballbotnav.cli.common import (
    ConfigOption,
    JsonOption,
    ProgressOption,
    config_from,
    emit,
    progress_bar,
)
from ballbotnav.tables import table


def demo(
    out: Annotated[Path, typer.Option("--out", "-o", help="Folder for every artifact and figure.")] = Path("demo-out"),
    config: ConfigOption = None,
    json: JsonOption = False,
    progress: ProgressOption = True,
) -> None:
    """Run the pipeline on the bundled lab map, then point-point, drag and surveillance experiments."""
    from ballbotnav.experiments.demo import run_demo

    settings = config_from(config)
    with progress_bar(progress) as report:
        result = run_demo(settings, out, report)
    facts = result.facts
    rows = [[s.name, "reused" if s.reused else "ran", s.seconds, s.detail] for s in result.steps]
    text = table(["step", "", "time [s]", "result"], rows)
    text += (
        f"\n\npalette {facts['palette']} policies, library {facts['instances']} instances, {facts['edges']} edges, "
        f"coverage {facts['coverage']:.1%}; plan {facts['plan_ms']:.1f} ms\n"
        f"{_reach_line(facts.get('reach') or {})}"
        f"outcomes: {', '.join(f'{k} {v}' for k, v in facts['outcomes'].items())}\n"
        f"largest lean-reference step at a point-point handover: {facts['handover_jump_deg']:.4f}°\n"
        f"{len(result.figures)} figures; everything in {out}/ ({result.seconds:.1f} s)"
    )
    summary = {
        "out": str(out),
        "seconds": result.seconds,
        "steps": [{"name": s.name, "reused": s.reused, "seconds": s.seconds, "detail": s.detail} for s in result.steps],
        "figures": [str(p) for p in result.figures],
        **facts,
    }
    emit(summary, as_json=json, text=text)


def _reach_line(reach: dict[str, float]) -> str:
    """One line of reach beside coverage (empty when the tree has no estimate)."""
    if not reach:
        return ""
    return (
        f"reach {reach['start_domain']:.1%} of free rest states in a start domain that reaches the goal "
        f"(of {reach.get('coverage', float('nan')):.1%} in any start domain), "
        f"{reach['switch_region']:.1%} enterable at once, {reach['approach']:.1%} with approach moves\n"
    )
