"""``ballbotnav bench``: the speed figures of every stage, as medians of several runs."""

from __future__ import annotations

import contextlib
import inspect
import json as json_module
import os
import platform
import sys
import time
from collections.abc import Iterator
from typing import TYPE_CHECKING, Annotated

import typer

from ballbotnav.cli.common import progress_bar
from ballbotnav.errors import ConfigError

if TYPE_CHECKING:
    from ballbotnav.types import ProgressCallback

MAX_REPEAT = 1_000
"""Most runs per measurement."""


def bench(
    suite: Annotated[
        list[str] | None, typer.Option("--suite", "-s", help="Suite to run (repeatable; default: all).")
    ] = None,
    repeat: Annotated[
        int, typer.Option("--repeat", "-r", min=1, max=MAX_REPEAT, help="Runs per measurement (median).")
    ] = 3,
    json: Annotated[bool, typer.Option("--json", help="Print machine-readable JSON.")] = False,
    progress: Annotated[
        bool,
        typer.Option(
            "--progress/--no-progress",
            help="Report the progress of the suites that take long (obstacles) on stderr: a bar on a terminal, "
            "else a line per step.",
        ),
    ] = True,
    palette: Annotated[
        list[str] | None,
        typer.Option(
            "--palette",
            help="Palette of the suites that take one (arrival): 'default', 'fast' (configs/fast.yaml) or a "
            "config file; repeatable, one report per palette.",
        ),
    ] = None,
) -> None:
    """Measure each stage's speed against its target (medians of REPEAT runs)."""
    from ballbotnav.bench import suites

    available = suites()
    chosen = list(available) if not suite else suite
    unknown = [name for name in chosen if name not in available]
    if unknown:
        raise ConfigError(f"--suite: unknown suite '{unknown[0]}' (known: {', '.join(available)})")
    palettes = list(palette) if palette else []
    results = {}
    with _progress(progress) as report:
        for name in chosen:
            runner = available[name]
            extra = {"progress": report} if "progress" in inspect.signature(runner).parameters else {}
            if not palettes or "palette" not in inspect.signature(runner).parameters:
                if not json:
                    typer.echo(f"running {name} ...", err=True)
                results[name] = runner(repeat=repeat, **extra)
                continue
            for chosen_palette in palettes:
                key = name if len(palettes) == 1 else f"{name}[{chosen_palette}]"
                if not json:
                    typer.echo(f"running {key} ...", err=True)
                results[key] = runner(repeat=repeat, palette=chosen_palette, **extra)
    report = {
        "machine": {"python": platform.python_version(), "processor": platform.machine(), "cpus": _cpus()},
        "repeat": repeat,
        "suites": results,
    }
    if json:
        typer.echo(json_module.dumps(report, indent=2, default=float))
        return
    for name, figures in results.items():
        typer.echo(f"\n[{name}]")
        width = max(len(k) for k in figures)
        for key, value in figures.items():
            if _is_table(value):
                typer.echo(f"  {key}:")
                for row in value:
                    typer.echo("    " + ", ".join(f"{k} {_shown(v)}" for k, v in row.items()))
                continue
            typer.echo(f"  {key:<{width}}  {_shown(value)}")


@contextlib.contextmanager
def _progress(enabled: bool) -> Iterator[ProgressCallback]:
    """A progress bar on a terminal; elsewhere (a log file, a pipe) one line on stderr per report."""
    if not enabled:
        yield lambda task, done, total: None
        return
    if sys.stderr.isatty():
        with progress_bar() as bar:
            yield bar
        return
    started = time.monotonic()

    def line(task: str, done: int, total: int) -> None:
        typer.echo(f"{task}: {done}/{total} ({time.monotonic() - started:.0f} s)", err=True)

    yield line


def _is_table(value: object) -> bool:
    """A list of rows (dicts), printed one row a line."""
    return isinstance(value, list) and bool(value) and all(isinstance(row, dict) for row in value)


def _shown(value: object) -> str:
    if isinstance(value, float):
        return f"{value:.4g}"
    if isinstance(value, list) and all(isinstance(v, float) for v in value):
        return "(" + ", ".join(f"{v:g}" for v in value) + ")"
    return str(value)


def _cpus() -> int:
    return os.cpu_count() or 1
