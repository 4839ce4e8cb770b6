"""``ballbotnav limit``: the minimum time of a rest-to-rest move under the lean limits."""

from __future__ import annotations

import math
from typing import Annotated, Any

import typer

from ballbotnav.cli.common import ConfigOption, JsonOption, config_from, emit
from ballbotnav.errors import ConfigError

DEFAULT_LEAN_RATE_DEG_S = 20.0
"""Default ``--lean-rate-deg-s`` (the solver's own default, restated here so --help imports nothing heavy)."""

RIGHT_ANGLE_DEG = 90.0


def limit(
    distance: Annotated[float, typer.Option("--distance", "-d", help="Path length D of the move (m).")],
    lean_deg: Annotated[
        float | None,
        typer.Option("--lean-deg", help="Lean bound L (°).", show_default="model.primitive_lean_limit_deg, 5°"),
    ] = None,
    lean_rate_deg_s: Annotated[
        float, typer.Option("--lean-rate-deg-s", help="Lean-rate bound R (°/s).")
    ] = DEFAULT_LEAN_RATE_DEG_S,
    speed: Annotated[
        float | None, typer.Option("--speed", help="Speed cap V (m/s).", show_default="no cap")
    ] = None,
    config: ConfigOption = None,
    json: JsonOption = False,
) -> None:
    """Minimum time of a rest-to-rest move of D metres (planar model, IPOPT), with its profile."""
    _positive("--distance", distance)
    if lean_deg is not None:
        _positive("--lean-deg", lean_deg, below=RIGHT_ANGLE_DEG)
    _positive("--lean-rate-deg-s", lean_rate_deg_s)
    if speed is not None:
        _positive("--speed", speed)
    settings = config_from(config)

    from ballbotnav.stages.limit import limit_report

    lean = settings.model.primitive_lean_limit_deg if lean_deg is None else lean_deg
    report = limit_report(settings.model, distance, lean, lean_rate_deg_s, speed)
    emit(report, as_json=json, text=_render(report))


def _positive(option: str, value: float, below: float | None = None) -> None:
    """Refuse a value that is not finite, not > 0 or (if given) not < ``below``."""
    if not math.isfinite(value) or value <= 0.0:
        raise ConfigError(f"{option} {value:g}: must be a finite number > 0")
    if below is not None and value >= below:
        raise ConfigError(f"{option} {value:g}: must be < {below:g}")


def _render(report: dict[str, Any]) -> str:
    cap = "no speed cap" if report["speed_limit_m_s"] is None else f"|speed| <= {report['speed_limit_m_s']:g} m/s"
    limits = f"|lean| <= {report['lean_limit_deg']:g}°, |lean rate| <= {report['lean_rate_limit_deg_s']:g}°/s, {cap}"
    return "\n".join(
        [
            f"minimum time, {report['distance_m']:g} m rest to rest ({limits}): {report['minimum_time_s']:.3f} s",
            f"  bang-bang bound {report['bound_s']:.3f} s",
            f"  peak speed {report['peak_speed_m_s']:.3f} m/s, peak lean {report['peak_lean_deg']:.2f}°, "
            f"peak lean rate {report['peak_lean_rate_deg_s']:.1f}°/s",
        ]
    )
