"""``ballbotnav model``: print the robot model's parameters, linearisations and LQR gains."""

from __future__ import annotations

import json as json_module
from pathlib import Path
from typing import Annotated, Any

import typer

from ballbotnav.cli.common import config_from


def model(
    config: Annotated[
        Path | None,
        typer.Option("--config", "-c", help="YAML config; its `model` and `balancing` sections are used."),
    ] = None,
    json: Annotated[bool, typer.Option("--json", help="Print machine-readable JSON.")] = False,
) -> None:
    """Show the ballbot parameters, both planar linearisations, and the balancing LQR."""
    from ballbotnav.stages.model_report import model_report

    settings = config_from(config)
    report = model_report(settings.model, settings.balancing)
    if json:
        typer.echo(json_module.dumps(report, indent=2))
        return
    for line in _render(report):
        typer.echo(line)


def _render(report: dict[str, Any]) -> list[str]:
    lines = ["Parameters (model):"]
    width = max(len(k) for k in report["params"])
    for key, value in report["params"].items():
        lines.append(f"  {key:<{width}}  {value:g}" if isinstance(value, float) else f"  {key:<{width}}  {value}")
    bal = report["balancing"]
    lines.append(f"Balancing LQR: Q = diag({', '.join(f'{q:g}' for q in bal['q_diag'])}), R = {bal['r_weight']:g}")
    for axis, plane in report["planes"].items():
        lines.append("")
        lines.append(f"Plane {axis} ({plane['description']}), state [{', '.join(plane['state'])}]:")
        lines.append("  A =")
        lines.extend("    [" + "  ".join(f"{v:10.4f}" for v in row) + "]" for row in plane["A"])
        lines.append("  B = [" + "  ".join(f"{v:.4f}" for v in plane["B"]) + "]")
        lines.append("  open-loop eigenvalues:   " + _eigs(plane["open_loop_eigenvalues"]))
        lines.append("  K = [" + "  ".join(f"{v:.4f}" for v in plane["K"]) + "]   (tau = -K z)")
        lines.append("  closed-loop eigenvalues: " + _eigs(plane["closed_loop_eigenvalues"]))
        lines.append(f"  steady lean -> ball acceleration: {plane['lean_acceleration_m_s2_per_rad']:.3f} m/s^2 per rad")
    return lines


def _eigs(pairs: list[list[float]]) -> str:
    out = []
    for re, im in pairs:
        re = 0.0 if abs(re) < 1e-12 else re
        out.append(f"{re:.4f}" if abs(im) < 1e-12 else f"{re:.4f}{im:+.4f}j")
    return ", ".join(out)
