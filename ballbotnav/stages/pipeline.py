"""One runner for the stages that write an artifact: load, check, run, save with provenance, summarise.

Every artifact stage (``design-primitives`` … ``plan``) is one ``write``
function in its stage module, built from the pieces here:

1. :func:`upstream` loads the input artifact and refuses an output that would
   overwrite it (under any name);
2. the stage merges the config the input was made with, where it must
   (:meth:`Upstream.recorded_config`);
3. :func:`run_stage` runs the work, timing it, saves the result atomically
   with its provenance (the config sections the stage depends on, and a
   record of each input) and builds the summary.

The command line (:mod:`ballbotnav.cli`), the demo
(:mod:`ballbotnav.experiments.demo`) and the Python API (``examples/``) call
the same ``write`` functions, so an artifact is the same whoever made it.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, Generic, TypeVar

from ballbotnav.artifacts import Artifact, input_record, refuse_output
from ballbotnav.errors import ConfigError
from ballbotnav.stages.sections import sections_yaml

if TYPE_CHECKING:
    from ballbotnav.stages.settings import Config

T = TypeVar("T")
U = TypeVar("U")


@dataclasses.dataclass(frozen=True)
class Summary:
    """How a stage reports what it made.

    Attributes
    ----------
    fields
        The ``--json`` summary (JSON-serialisable; arrays via ``tolist``).
    text
        The summary people read: a table and a few lines.
    headline
        One line, e.g. ``"46 primitives"`` (the demo's step table).
    """

    fields: dict[str, Any]
    text: str
    headline: str


@dataclasses.dataclass(frozen=True)
class StageOutcome(Generic[T]):
    """What one run of an artifact stage made.

    Attributes
    ----------
    output
        The artifact written.
    value
        The object saved in it (a primitive set, policy set, library, graph, tree …).
    seconds
        Wall time of the stage's work (s), without loading and saving.
    summary
        Its :class:`Summary`.
    """

    output: Path
    value: T
    seconds: float
    summary: Summary


@dataclasses.dataclass(frozen=True)
class Upstream(Generic[U]):
    """An input artifact of a stage: what was read from it, and the open artifact for its provenance."""

    path: Path
    value: U
    artifact: Artifact

    def recorded_config(self) -> Config:
        """The configuration the input was made with (the sections its provenance records)."""
        from ballbotnav.stages.settings import (
            sections_from_yaml,  # every section: not needed by ``plan``
        )

        return sections_from_yaml(self.artifact.provenance.config_yaml, source=f"{self.path} (recorded config)")


def upstream(path: Path, load: Callable[[Path], tuple[U, Artifact]], *, output: Path) -> Upstream[U]:
    """Load an input artifact with ``load`` and refuse ``output`` if it is that artifact under any name.

    Raises
    ------
    ArtifactError
        If the input is missing, corrupt or of another kind, or ``output`` is the input.
    """
    value, artifact = load(path)
    refuse_output(output, artifact)
    return Upstream(path=Path(path), value=value, artifact=artifact)


def with_recorded_model(config: Config, source: Upstream[Any], *, config_path: Path | None, made: str) -> Config:
    """``config`` with the robot model ``source`` was made for, which the stage must keep.

    Parameters
    ----------
    config
        The user's configuration.
    source
        The input artifact.
    config_path
        The user's config file, None for the built-in defaults (then the recorded model is taken silently).
    made
        How the input was made, for the message: e.g. ``"the primitives were designed with"``.

    Raises
    ------
    ConfigError
        If the user's config file gives another model than the recorded one.
    """
    recorded = source.recorded_config()
    if config_path is not None and config.model != recorded.model:
        raise ConfigError(
            f"{config_path}: section 'model' differs from the one {made}; "
            "re-run the pipeline from design-primitives with this config"
        )
    return dataclasses.replace(config, model=recorded.model)


def run_stage(
    *,
    config: Any,
    sections: Sequence[str],
    output: Path,
    inputs: Sequence[Upstream[Any]],
    make: Callable[[], T],
    save: Callable[..., object],
    describe: Callable[[T, float], Summary],
) -> StageOutcome[T]:
    """Run a stage's work, save its artifact with provenance, and summarise it.

    Parameters
    ----------
    config
        The configuration the work used (a :class:`~ballbotnav.stages.settings.Config`, or the sections of
        it a stage loaded alone); the ``sections`` of it are recorded.
    sections
        The config sections the stage depends on (its ``SECTIONS``).
    output
        The artifact to write (atomically: an interrupted stage leaves no partial file).
    inputs
        The input artifacts, recorded by path relative to ``output``'s folder and hash.
    make
        The work; its result is saved.
    save
        ``save(output, value, config_yaml=..., inputs=...)``: the artifact kind's writer.
    describe
        ``describe(value, seconds)``: the summary.

    Returns
    -------
    StageOutcome
        What was made, the work's wall time and the summary.
    """
    started = time.perf_counter()
    value = make()
    seconds = time.perf_counter() - started
    save(
        output,
        value,
        config_yaml=sections_yaml(config, *sections),
        inputs=[input_record(source.artifact, relative_to=output.parent) for source in inputs],
    )
    return StageOutcome(output=output, value=value, seconds=seconds, summary=describe(value, seconds))
