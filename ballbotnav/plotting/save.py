"""Write figures to PNG, SVG or PDF atomically.

A file appears under its name only once it is complete: the figure is
written to a temporary file beside the target (``.<name>.tmp-<pid>-<hex><suffix>``)
and renamed over it with :func:`os.replace`, as the artifact layer does.
"""

from __future__ import annotations

import contextlib
import os
import secrets
from collections.abc import Callable
from pathlib import Path

from matplotlib.figure import Figure

from ballbotnav.errors import ArtifactError, ConfigError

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
    """The target as a Path, after checking that its folder exists and it is not a folder.

    Raises
    ------
    ArtifactError
        If the folder does not exist or the target is a folder.
    """
    target = Path(path)
    if target.is_dir():
        raise ArtifactError(f"{target}: is a folder, not a file name")
    if not target.parent.is_dir():
        raise ArtifactError(f"{target}: folder {target.parent} does not exist")
    return target


def write_atomically(target: Path, write: Callable[[Path], None]) -> Path:
    """Call ``write(temporary)`` and rename the temporary file to ``target``.

    The temporary keeps the target's suffix (some writers choose the format
    by it) and is removed if ``write`` fails.
    """
    temporary = target.with_name(f".{target.name}.tmp-{os.getpid()}-{secrets.token_hex(4)}{target.suffix}")
    try:
        write(temporary)
        os.replace(temporary, target)
    except BaseException:
        with contextlib.suppress(OSError):
            temporary.unlink()
        raise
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
