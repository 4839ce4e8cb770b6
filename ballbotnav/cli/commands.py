"""The list of subcommands, registered on the root app in pipeline order.

A command module defines plain functions with ``Annotated`` typer options; it
is listed here once the stage behind it works. A command line that names a
subcommand registers that one alone: importing the other command modules and
building their options would cost every command tens of milliseconds.
"""

from __future__ import annotations

import importlib

import typer

COMMANDS: tuple[tuple[str, str, str], ...] = (
    ("design-primitives", "design", "design_primitives_command"),
    ("synthesize-policies", "policies", "synthesize_policies_command"),
    ("verify", "policies", "verify_command"),
    ("instantiate", "library", "instantiate_command"),
    ("graph", "library", "graph_command"),
    ("plan", "plan", "plan_command"),
    ("simulate", "execute", "simulate_command"),
    ("run", "execute", "run_command"),
    ("model", "model", "model"),
    ("limit", "limit", "limit"),
    ("campaign", "campaign", "campaign"),
    ("plot", "plot", "plot"),
    ("export", "export", "export"),
    ("demo", "demo", "demo"),
    ("robot-emulator", "emulator", "robot_emulator"),
    ("inspect", "inspection", "inspect"),
    ("bench", "bench", "bench"),
    ("check", "inspection", "check"),
)
"""Each subcommand's name, its module in :mod:`ballbotnav.cli` and its function there."""

NAMES = tuple(name for name, _, _ in COMMANDS)
"""The subcommand names, in pipeline order."""


def register(app: typer.Typer, only: str | None = None) -> None:
    """Attach every working subcommand to ``app``, or only one of them.

    Parameters
    ----------
    app
        The root app; commands registered on it before are replaced.
    only
        The name of the one subcommand to attach (one of :data:`NAMES`), or
        None for all of them.
    """
    app.registered_commands.clear()  # a second command line in one process starts afresh
    for name, module, function in COMMANDS:
        if only is None or name == only:
            command = getattr(importlib.import_module(f"ballbotnav.cli.{module}"), function)
            app.command(name)(command)
