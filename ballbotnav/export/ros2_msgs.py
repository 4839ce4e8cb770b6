"""ROS 2 message definitions of the exported topics, in the ``ros2msg`` schema encoding.

An MCAP file with the ``ros2`` profile carries, for each message type, its
definition followed by the definition of every type it uses (each after a
``MSG: package/Type`` separator line), so a reader needs no ROS installation to
decode it. :func:`definition` builds that text from :data:`FIELDS`, the field
lists of the standard types used here, as ROS 2 Humble and later define them
(``visualization_msgs/Marker`` with its texture and mesh-file fields). Only
fields, in order, matter to the wire format (CDR); comments are left out and the
constants only where a reader needs them. The schema of a type is named as ROS 2
names the type, ``package/msg/Type`` (:func:`schema_name`), as the MCAP ``ros2``
profile asks.
"""

from __future__ import annotations

import re

SEPARATOR = "=" * 80
"""The line between a definition and each of its dependencies."""

FIELDS: dict[str, str] = {
    "builtin_interfaces/Time": "int32 sec\nuint32 nanosec",
    "builtin_interfaces/Duration": "int32 sec\nuint32 nanosec",
    "std_msgs/Header": "builtin_interfaces/Time stamp\nstring frame_id",
    "std_msgs/String": "string data",
    "std_msgs/Int64": "int64 data",
    "std_msgs/ColorRGBA": "float32 r\nfloat32 g\nfloat32 b\nfloat32 a",
    "geometry_msgs/Point": "float64 x\nfloat64 y\nfloat64 z",
    "geometry_msgs/Vector3": "float64 x\nfloat64 y\nfloat64 z",
    "geometry_msgs/Quaternion": "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1",
    "geometry_msgs/Pose": "Point position\nQuaternion orientation",
    "geometry_msgs/PoseStamped": "std_msgs/Header header\nPose pose",
    "geometry_msgs/Transform": "Vector3 translation\nQuaternion rotation",
    "geometry_msgs/TransformStamped": "std_msgs/Header header\nstring child_frame_id\nTransform transform",
    "geometry_msgs/Twist": "Vector3 linear\nVector3 angular",
    "geometry_msgs/TwistStamped": "std_msgs/Header header\nTwist twist",
    "tf2_msgs/TFMessage": "geometry_msgs/TransformStamped[] transforms",
    "nav_msgs/Path": "std_msgs/Header header\ngeometry_msgs/PoseStamped[] poses",
    "nav_msgs/MapMetaData": (
        "builtin_interfaces/Time map_load_time\nfloat32 resolution\nuint32 width\nuint32 height\n"
        "geometry_msgs/Pose origin"
    ),
    "nav_msgs/OccupancyGrid": "std_msgs/Header header\nMapMetaData info\nint8[] data",
    "sensor_msgs/JointState": (
        "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\nfloat64[] effort"
    ),
    "sensor_msgs/CompressedImage": "std_msgs/Header header\nstring format\nuint8[] data",
    "visualization_msgs/UVCoordinate": "float32 u\nfloat32 v",
    "visualization_msgs/MeshFile": "string filename\nuint8[] data",
    "visualization_msgs/Marker": (
        "int32 ARROW=0\nint32 CUBE=1\nint32 SPHERE=2\nint32 CYLINDER=3\nint32 LINE_STRIP=4\nint32 LINE_LIST=5\n"
        "int32 CUBE_LIST=6\nint32 SPHERE_LIST=7\nint32 POINTS=8\nint32 TEXT_VIEW_FACING=9\nint32 MESH_RESOURCE=10\n"
        "int32 TRIANGLE_LIST=11\nint32 ARROW_STRIP=12\n"
        "int32 ADD=0\nint32 MODIFY=0\nint32 DELETE=2\nint32 DELETEALL=3\n"
        "std_msgs/Header header\nstring ns\nint32 id\nint32 type\nint32 action\ngeometry_msgs/Pose pose\n"
        "geometry_msgs/Vector3 scale\nstd_msgs/ColorRGBA color\nbuiltin_interfaces/Duration lifetime\n"
        "bool frame_locked\ngeometry_msgs/Point[] points\nstd_msgs/ColorRGBA[] colors\nstring texture_resource\n"
        "sensor_msgs/CompressedImage texture\nUVCoordinate[] uv_coordinates\nstring text\nstring mesh_resource\n"
        "MeshFile mesh_file\nbool mesh_use_embedded_materials"
    ),
    "visualization_msgs/MarkerArray": "Marker[] markers",
}
"""Each type's own fields, one per line (``type name`` or ``type NAME=value``)."""

PRIMITIVES = frozenset({
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32", "uint32",
    "int64", "uint64", "string", "wstring",
})
"""The built-in field types, which need no definition."""

_ARRAY = re.compile(r"\[[^\]]*\]$")


def field_types(type_name: str) -> list[str]:
    """The full names of the message types the fields of ``type_name`` use, in field order.

    A bare type (``Pose`` in ``geometry_msgs/PoseStamped``) belongs to the
    package of the type that names it; ``Header`` alone is ``std_msgs/Header``.
    """
    package = type_name.split("/", 1)[0]
    found = []
    for line in FIELDS[type_name].splitlines():
        kind = _ARRAY.sub("", line.split()[0])
        if kind in PRIMITIVES or "=" in line:
            continue
        if "/" not in kind:
            kind = "std_msgs/Header" if kind == "Header" else f"{package}/{kind}"
        found.append(kind)
    return found


def dependencies(type_name: str) -> list[str]:
    """Every message type ``type_name`` uses, directly or not, each once, depth first in field order."""
    order: list[str] = []

    def visit(name: str) -> None:
        for used in field_types(name):
            if used not in order and used != type_name:
                order.append(used)
                visit(used)

    visit(type_name)
    return order


def schema_name(type_name: str) -> str:
    """The name of ``type_name``'s schema in a ``ros2`` MCAP file: ``package/msg/Type`` (as ROS 2 names it)."""
    package, name = type_name.split("/", 1)
    return f"{package}/msg/{name}"


def definition(type_name: str) -> str:
    """The ``ros2msg`` schema text of ``type_name``: its fields, then each dependency's after a separator.

    Raises
    ------
    KeyError
        If ``type_name`` (or a type it uses) is not in :data:`FIELDS`.
    """
    parts = [FIELDS[type_name]]
    for used in dependencies(type_name):
        parts.append(f"{SEPARATOR}\nMSG: {used}\n{FIELDS[used]}")
    return "\n".join(parts) + "\n"
