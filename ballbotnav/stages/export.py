"""Stage ``export``: a run, library or tree artifact as MCAP (ROS 2 messages) or CSV.

A run exports its ticks and events (and, when its library is still found up
its provenance chain, the planned reference, the active domains and the map);
a library its map and start domains; a tree those and its routes. The output
is written atomically (a hidden temporary beside it, renamed when complete),
so a failed export leaves no partial file and the previous one unchanged.
docs/export.md documents what is written.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from ballbotnav import __version__
from ballbotnav.artifacts import open_artifact
from ballbotnav.artifacts.library_io import load_library
from ballbotnav.artifacts.run_io import read_run
from ballbotnav.artifacts.store import Artifact
from ballbotnav.artifacts.tree_io import load_tree_with_graph
from ballbotnav.artifacts.validate import refuse_output
from ballbotnav.errors import ArtifactError, ConfigError
from ballbotnav.export.csv_file import write_csv
from ballbotnav.export.mcap_file import ros2_writer_class, write_mcap
from ballbotnav.export.series import run_series
from ballbotnav.export.topics import EPOCH, Record, library_records, run_records
from ballbotnav.paths import atomic_file, check_target
from ballbotnav.stages.figures import run_context
from ballbotnav.stages.settings import sections_from_yaml

SUFFIXES: dict[str, str] = {"mcap": ".mcap", "csv": ".csv"}
"""Each format and the suffix its output must have."""

EXPORTABLE = ("run", "library", "tree")
"""The artifact kinds ``export`` reads."""


@dataclasses.dataclass(frozen=True)
class ExportSummary:
    """What an export wrote.

    Attributes
    ----------
    source, output : Path
    kind : str
        The kind of the exported artifact.
    format : str
        ``mcap`` or ``csv``.
    messages : dict
        Messages per topic (MCAP); ``{"rows": n}`` for CSV.
    with_library : bool
        Whether the run's library was found (a run exported without it has no reference, domains or map).
    """

    source: Path
    output: Path
    kind: str
    format: str
    messages: dict[str, int]
    with_library: bool


def resolve_format(format_name: str | None, output: Path | None) -> str:
    """The format asked for, or the one ``output``'s suffix names (MCAP when there is neither).

    Raises
    ------
    ConfigError
        If the format is unknown, or ``output`` does not end in the format's suffix.
    """
    if format_name is not None:
        format_name = format_name.lower()
    if format_name is None:
        suffix = "" if output is None else output.suffix.lower()
        format_name = next((name for name, known in SUFFIXES.items() if known == suffix), "mcap")
    if format_name not in SUFFIXES:
        raise ConfigError(f"--format {format_name}: unknown export format (use {' or '.join(SUFFIXES)})")
    wanted = SUFFIXES[format_name]
    if output is not None and output.suffix.lower() != wanted:
        shown = f"'{output.suffix}'" if output.suffix else "no suffix"
        raise ConfigError(f"{output}: a {format_name} export's name must end in {wanted}, not {shown}")
    return format_name


def default_output(source: Path, format_name: str) -> Path:
    """``source`` with the format's suffix, beside it."""
    return source.with_suffix(SUFFIXES[format_name])


def export_artifact(source: Path, output: Path | None = None, format_name: str | None = None) -> ExportSummary:
    """Export the artifact ``source`` to ``output`` (default: beside it, with the format's suffix).

    Raises
    ------
    ConfigError
        Unknown format, a suffix that does not fit it, CSV of a library or tree.
    ArtifactError
        An unreadable input, an input of another kind, or an output that may
        not be written (an input under any name, a folder, a missing folder).
    MissingExtraError
        MCAP asked for and the MCAP libraries not installed.
    """
    if output is not None:  # first: an output that is the input is the graver mistake
        check_target(output, [source])
    chosen = resolve_format(format_name, output)
    target = default_output(source, chosen) if output is None else output
    check_target(target, [source])
    if chosen == "mcap":
        ros2_writer_class()  # a missing extra is reported before any artifact is read
    with open_artifact(source, EXPORTABLE) as artifact:
        refuse_output(target, artifact)
        if artifact.kind != "run" and chosen == "csv":
            raise ConfigError(
                f"--format csv: CSV holds a run's ticks; export the {artifact.kind} artifact {source} as mcap"
            )
        if artifact.kind == "run":
            return _export_run(artifact, target, chosen)
        return _export_layers(artifact, target)


def _export_run(artifact: Artifact, target: Path, format_name: str) -> ExportSummary:
    run = read_run(artifact)
    library, occupancy = run_context(artifact)
    try:
        series = run_series(run, library)
    except ValueError as exc:
        raise ArtifactError(f"{artifact.path}: {exc}") from None
    if format_name == "csv":
        with atomic_file(target, ".csv") as temporary:
            rows = write_csv(temporary, series)
        return ExportSummary(artifact.path, target, "run", "csv", {"rows": rows}, library is not None)
    radius = sections_from_yaml(artifact.provenance.config_yaml, f"{artifact.path} (recorded config)").model.ball_radius_m
    records = run_records(series, ball_radius_m=radius, library=library, occupancy=occupancy)
    counts = _write(target, records, artifact)
    return ExportSummary(artifact.path, target, "run", "mcap", counts, library is not None)


def _export_layers(artifact: Artifact, target: Path) -> ExportSummary:
    if artifact.kind == "library":
        library, occupancy, _ = load_library(artifact.path)
        records = library_records(library, occupancy)
    else:
        tree, _, inputs = load_tree_with_graph(artifact.path, output=target)
        records = library_records(inputs.library, inputs.occupancy, tree)
    counts = _write(target, records, artifact)
    return ExportSummary(artifact.path, target, artifact.kind, "mcap", counts, True)


def _write(target: Path, records: list[Record], artifact: Artifact) -> dict[str, int]:
    metadata = {
        "source": artifact.path.name,
        "source_kind": artifact.kind,
        "source_sha256": artifact.sha256,
        "ballbotnav_version": __version__,
        "clock": f"log time = robot time in ns after the {EPOCH} epoch",
    }
    with atomic_file(target, ".mcap") as temporary:
        counts = write_mcap(temporary, records, metadata=metadata)
    return dict(counts)
