"""Pieces every stage command shares: options, config loading, progress, output.

Importing this module (and the command modules) stays cheap — typer and the
standard library only — so that ``--version`` and ``--help`` start fast; the
configuration schema and rich are imported when a command runs.
"""

from __future__ import annotations

import contextlib
import json as json_module
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

from ballbotnav.errors import ArtifactError
from ballbotnav.paths import check_target

if TYPE_CHECKING:
    from ballbotnav.stages.settings import Config
    from ballbotnav.types import ProgressCallback

ConfigOption = Annotated[
    Path | None,
    typer.Option("--config", "-c", help="YAML config file (any subset of configs/default.yaml)."),
]
JsonOption = Annotated[bool, typer.Option("--json", help="Print the summary as JSON.")]
ProgressOption = Annotated[bool, typer.Option("--progress/--no-progress", help="Show a progress bar.")]


def output_option(default: str) -> Any:
    """The ``-o/--output`` option of a stage, with its default file name."""
    return typer.Option("--output", "-o", help=f"Artifact to write (default {default}).")


def config_from(path: Path | None) -> Config:
    """Load the config file given on the command line (defaults if None)."""
    from ballbotnav.stages.settings import load_config

    return load_config(path)


def check_output(path: Path, *inputs: Path | None) -> Path:
    """Refuse an output path before any work is done (see :func:`ballbotnav.paths.check_target`).

    Parameters
    ----------
    path
        The file the command will write.
    inputs
        Every file the command reads (artifacts, config, map, task; None is
        skipped): the output may not be one of them under any name.
    """
    return check_target(path, inputs)


EXIT_GOAL_NOT_REACHED = 3
"""Exit code of ``simulate`` and ``run`` when the run ended without reaching its goal (any outcome but ``reached_goal``)."""

ARTIFACT_SUFFIXES = (".h5", ".hdf5")
"""The file-name suffixes an artifact output may have (compared case-insensitively)."""


def check_artifact_output(path: Path, *inputs: Path | None) -> Path:
    """Refuse an artifact output path that :func:`check_output` refuses or that does not end in ``.h5``/``.hdf5``.

    Parameters
    ----------
    path
        The ``-o/--output`` of a stage command.
    inputs
        Every file the command reads, as for :func:`check_output`.

    Returns
    -------
    Path
        ``path``, unchanged.

    Raises
    ------
    ArtifactError
        If the suffix is not an HDF5 one (e.g. ``-o tree.yaml``, ``-o run``), the
        path is a folder or its folder does not exist.
    """
    check_output(path, *inputs)  # first: an output that is an input is the graver mistake
    if path.suffix.lower() not in ARTIFACT_SUFFIXES:
        shown = f"'{path.suffix}'" if path.suffix else "no suffix"
        raise ArtifactError(f"{path}: an artifact is an HDF5 file; its name must end in .h5 or .hdf5, not {shown}")
    return path


@contextlib.contextmanager
def progress_bar(enabled: bool = True) -> Iterator[ProgressCallback]:
    """A :data:`ProgressCallback` that drives a rich progress bar on stderr."""
    from rich.console import Console
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
    )

    console = Console(stderr=True)
    if not enabled or not console.is_terminal:
        yield _quiet
        return
    with Progress(
        TextColumn("{task.description:<28}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        console=console,
        transient=True,
    ) as bar:
        tasks: dict[str, Any] = {}

        def report(task: str, done: int, total: int) -> None:
            if task not in tasks:
                tasks[task] = bar.add_task(task, total=total)
            bar.update(tasks[task], completed=done, total=total)

        yield report


def _quiet(task: str, done: int, total: int) -> None:
    return None


def emit(summary: dict[str, Any], *, as_json: bool, text: str) -> None:
    """Print a stage summary: JSON for scripts, a short text for people."""
    if as_json:
        typer.echo(json_module.dumps(summary, indent=2, default=_json_default))
    else:
        typer.echo(text)


def _json_default(value: Any) -> Any:
    if hasattr(value, "tolist"):
        return value.tolist()
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")
