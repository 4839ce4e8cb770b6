"""Write :class:`~ballbotnav.export.topics.Record` lists as an MCAP file with ROS 2 (CDR) encodings.

The file has the ``ros2`` profile, one schema (``ros2msg``, the full
definition of :func:`ballbotnav.export.ros2_msgs.definition`, named
``package/msg/Type``) per message type and one channel (``cdr``) per topic, zstd-compressed chunks and a summary
with the message index, so ``ros2 bag play`` (with the MCAP storage plugin),
``ros2 bag info`` and Foxglove open it as it is. The MCAP libraries are the
optional extra ``ballbotnav[mcap]``; they are imported when a file is written.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from ballbotnav.errors import MissingExtraError
from ballbotnav.export.ros2_msgs import definition, schema_name
from ballbotnav.export.topics import Record

INSTALL_HINT = "MCAP export needs the 'mcap' extra: pip install 'ballbotnav[mcap]'"
"""The one line shown when the MCAP libraries are not installed."""


def ros2_writer_class() -> Any:
    """The ROS 2 MCAP writer class (:class:`MissingExtraError` if the extra is not installed)."""
    try:
        from mcap_ros2.writer import Writer
    except ImportError:
        raise MissingExtraError(INSTALL_HINT) from None
    return Writer


def write_mcap(target: Path, records: Iterable[Record], *, metadata: dict[str, str] | None = None) -> Counter[str]:
    """Write ``records`` (in the order given) to the MCAP file ``target``; returns the message count per topic.

    Parameters
    ----------
    target
        The file to create (the caller writes it atomically: a temporary, then a rename).
    records
        The messages; each topic's schema is written before its first message.
    metadata
        Written as one MCAP metadata record named ``ballbotnav`` (provenance of the export).
    """
    writer_class = ros2_writer_class()
    counts: Counter[str] = Counter()
    schemas: dict[str, Any] = {}
    with open(target, "wb") as stream:
        writer = writer_class(stream)
        try:
            if metadata:
                writer.add_metadata("ballbotnav", dict(metadata))
            for record in records:
                schema = schemas.get(record.type_name)
                if schema is None:
                    schema = schemas[record.type_name] = writer.register_msgdef(
                        schema_name(record.type_name), definition(record.type_name)
                    )
                writer.write_message(
                    record.topic, schema, record.message, log_time=record.log_time_ns,
                    publish_time=record.log_time_ns, sequence=counts[record.topic],
                )
                counts[record.topic] += 1
        finally:
            writer.finish()
    return counts
