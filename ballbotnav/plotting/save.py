"""Write figures to PNG, SVG or PDF atomically.

A file appears under its name only once it is complete: the figure is
written to a temporary file beside the target (``.tmp-<hash>-<pid>-<hex><suffix>``,
:func:`ballbotnav.paths.temporary_sibling`) and renamed over it with
:func:`os.replace`, as the artifact layer does.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

from matplotlib.figure import Figure

from ballbotnav import paths
from ballbotnav.errors import ConfigError

FIGURE_FORMATS = {".png": "png", ".svg": "svg", ".pdf": "pdf"}
"""File suffix (lower case) → matplotlib format of :func:`save_figure`."""

DEFAULT_DPI = 150.0
"""Resolution of saved raster figures (dots per inch)."""


def figure_format(path: str | os.PathLike[str]) -> str:
    """The matplotlib format of a figure file name, from its suffix.

    Raises
    ------
    ConfigError
        If the suffix is not .png, .svg or .pdf.
    """
    target = Path(path)
    suffix = target.suffix.lower()
    if suffix not in FIGURE_FORMATS:
        known = ", ".join(FIGURE_FORMATS)
        shown = f"'{target.suffix}'" if target.suffix else "no suffix"
        raise ConfigError(f"{target}: unknown figure format {shown} (use {known})")
    return FIGURE_FORMATS[suffix]


def check_target(path: str | os.PathLike[str]) -> Path:
    """The target as a Path, after the checks of :func:`ballbotnav.paths.check_target`.

    Raises
    ------
    ArtifactError
        If the folder does not exist, the target is a folder, or it exists and is not a regular file.
    """
    return paths.check_target(path)


def write_atomically(target: Path, write: Callable[[Path], None]) -> Path:
    """Call ``write(temporary)`` and rename the temporary file to ``target``.

    The temporary keeps the target's suffix (some writers choose the format
    by it) and is removed if ``write`` fails; a file-system fault is a
    one-line ArtifactError (:func:`ballbotnav.paths.atomic_file`).
    """
    with paths.atomic_file(target, target.suffix) as temporary:
        write(temporary)
    return target


def save_figure(figure: Figure, path: str | os.PathLike[str], *, dpi: float = DEFAULT_DPI) -> Path:
    """Save a figure as PNG, SVG or PDF (chosen by the suffix), atomically.

    Parameters
    ----------
    figure
        The figure, e.g. returned by one of the ``plot_*`` functions.
    path
        Target file ending in .png, .svg or .pdf (any case). Its folder must exist.
    dpi
        Resolution of raster output (dots per inch).

    Returns
    -------
    Path
        The written file.

    Raises
    ------
    ConfigError
        If the suffix names no supported format.
    ArtifactError
        If the folder does not exist or the path is a folder.
    """
    fmt = figure_format(path)
    target = check_target(path)
    return write_atomically(target, lambda temporary: figure.savefig(temporary, format=fmt, dpi=dpi))
