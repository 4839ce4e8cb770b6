"""Runs, libraries and trees as files other tools open: MCAP with ROS 2 messages, and CSV.

The package turns in-memory objects into records and files and knows nothing
of HDF5 (the stage :mod:`ballbotnav.stages.export` reads the artifacts):

=====================  ===========================================================
module                 job
=====================  ===========================================================
series                 a run's ticks with timer, planned reference, names, body pose
ros2_msgs              the ROS 2 message definitions (``ros2msg`` schema text)
messages               ROS 2 messages as plain mappings
topics                 which messages a run, library or tree becomes, and when
mcap_file              writes the records as MCAP (the optional ``mcap`` extra)
csv_file               a run as CSV, one row per tick, and reading it back
=====================  ===========================================================

docs/export.md documents the topics, frames, clock and CSV columns.
"""
