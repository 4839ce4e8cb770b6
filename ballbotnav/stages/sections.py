"""The configuration sections one stage reads, loaded without building every other section.

:class:`~ballbotnav.stages.settings.Config` holds every section. Its modules
are light (each package's ``settings.py``), but building it still creates and
checks every section's defaults, the primitive palette among them. A command
that must start fast and reads only a few sections (``plan``) declares them
as a frozen dataclass of the same fields as ``Config`` (name, type and
default; e.g. :class:`~ballbotnav.stages.plan.PlanSettings`) and loads it
with :func:`load_sections`. Without a file that costs only its own sections.
With a file, the whole file is still checked against ``Config``, so an
unknown key or a bad value in any section is refused with the same message
by every command.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any, TypeVar

from ballbotnav.config import dump_yaml, to_plain

S = TypeVar("S")


def load_sections(sections: type[S], path: str | Path | None) -> S:
    """Load a YAML config file over the built-in defaults, keeping only the fields of ``sections``.

    Parameters
    ----------
    sections
        A frozen dataclass whose fields are sections of
        :class:`~ballbotnav.stages.settings.Config`, with the same names,
        types and defaults.
    path
        The config file, or None for the built-in defaults.

    Returns
    -------
    sections
        The sections as :func:`~ballbotnav.stages.settings.load_config` would
        give them.

    Raises
    ------
    ConfigError
        If the file is missing or malformed, or a key of any section is
        unknown, mistyped or out of range.
    """
    if path is None:
        return sections()
    # Every section's code, imported only when there is a file to check against all of them.
    from ballbotnav.stages.settings import load_config

    config = load_config(path)
    return sections(
        **{
            field.name: getattr(config, field.name)
            for field in dataclasses.fields(sections)
        }
    )


def sections_yaml(config: Any, *sections: str) -> str:
    """YAML text of the named sections of a config, as recorded in a stage's artifact.

    Parameters
    ----------
    config
        A :class:`~ballbotnav.stages.settings.Config`, or the sections of it
        that a stage loaded with :func:`load_sections`.
    sections
        The names of the sections to record, in order.

    Returns
    -------
    str
        The sections as YAML, keys in declaration order.
    """
    return dump_yaml({name: to_plain(getattr(config, name)) for name in sections})
