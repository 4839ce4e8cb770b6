"""``ballbotnav robot-emulator``: serve the simulated robot on a pseudo-terminal.

Prints the device path (one line, on stdout) for the host to open as its
serial port, then serves the serial protocol until SIGINT or SIGTERM (or
until a ``vanish`` fault closes the port).
"""

from __future__ import annotations

import dataclasses
import signal
import sys
import threading
from types import FrameType
from typing import Annotated

import typer

from ballbotnav.cli.common import ConfigOption, config_from


def robot_emulator(
    config: ConfigOption = None,
    time_scale: Annotated[
        float | None,
        typer.Option(
            "--time-scale",
            help="Robot-clock seconds per wall-clock second; 0.5 runs the physics in slow motion "
            "(for loaded machines). The link timing stays in wall-clock time.",
        ),
    ] = None,
    seed: Annotated[
        int | None, typer.Option("--seed", help="Seed of the sensor noise (and of the link faults).")
    ] = None,
    faults: Annotated[
        str | None,
        typer.Option(
            "--faults",
            help="Link faults, e.g. 'flip=1e-3,drop=0.01,dup=0.01,delay=2:0.3,blackout=5:0.5:to_host,vanish=10' "
            "(probabilities per byte / frame; times in seconds after the host's first frame).",
        ),
    ] = None,
    obstacle: Annotated[
        list[str] | None,
        typer.Option(
            "--obstacle",
            help="A dynamic obstacle the robot perceives and reports: T0:X,Y:R (disc) or T0:X,Y:WxH (box), "
            "then optionally :VX,VY and :T1 (robot-clock seconds); repeatable.",
        ),
    ] = None,
) -> None:
    """Emulate the robot: print the pseudo-terminal path, serve the serial protocol until SIGINT/SIGTERM."""
    from ballbotnav.config import override
    from ballbotnav.emulator.firmware import RobotEmulator
    from ballbotnav.emulator.link_faults import parse_fault_spec
    from ballbotnav.stages.execute import parse_obstacle

    loaded = config_from(config)
    params, balancing, settings = loaded.model, loaded.balancing, loaded.emulator
    if time_scale is not None:
        settings = override(settings, "time_scale", time_scale, source="--time-scale")
    if seed is not None:
        settings = override(settings, "plant.seed", seed, source="--seed")
    if faults:
        settings = dataclasses.replace(settings, faults=parse_fault_spec(faults, base=settings.faults))
    obstacles = [parse_obstacle(text) for text in obstacle or ()]
    stop = threading.Event()

    def request_stop(signum: int, frame: FrameType | None) -> None:
        stop.set()

    previous = {sig: signal.signal(sig, request_stop) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        with RobotEmulator(params, balancing, settings, obstacles=obstacles) as emulator:
            path = emulator.open()
            typer.echo(path)
            sys.stdout.flush()
            typer.echo(
                f"robot-emulator: serving on {path} (time scale {settings.time_scale:g}"
                + (f", {len(obstacles)} obstacle(s)" if obstacles else "")
                + "); stop with Ctrl-C or SIGTERM",
                err=True,
            )
            emulator.serve(stop)
            if emulator.status().vanished and not stop.is_set():
                typer.echo("robot-emulator: port closed by the 'vanish' fault", err=True)
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
