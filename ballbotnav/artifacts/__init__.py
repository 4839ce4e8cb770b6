"""HDF5 artifacts: the files that join the pipeline stages (the only h5py importer)."""

from ballbotnav.artifacts.schema import KINDS, SCHEMA_VERSION, SCHEMAS
from ballbotnav.artifacts.store import (
    Artifact,
    ArtifactWriter,
    DatasetInfo,
    InputRecord,
    Provenance,
    file_sha256,
    input_record,
    open_artifact,
    write_artifact,
)
from ballbotnav.artifacts.validate import (
    provenance_problems,
    recorded_inputs,
    refuse_output,
    require_fresh_inputs,
    structure_problems,
)

__all__ = [
    "KINDS",
    "SCHEMAS",
    "SCHEMA_VERSION",
    "Artifact",
    "ArtifactWriter",
    "DatasetInfo",
    "InputRecord",
    "Provenance",
    "file_sha256",
    "input_record",
    "open_artifact",
    "provenance_problems",
    "recorded_inputs",
    "refuse_output",
    "require_fresh_inputs",
    "structure_problems",
    "write_artifact",
]
