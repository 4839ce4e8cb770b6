"""ROS 2 messages as plain mappings, field for field as :mod:`ballbotnav.export.ros2_msgs` defines them.

Each builder returns a ``dict`` that the MCAP writer encodes with the type's
definition; nothing here imports ROS or the MCAP libraries. Times are
nanoseconds on the export's clock (:data:`ballbotnav.export.topics.EPOCH`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ballbotnav.maps.occupancy import OccupancyMap

NS_PER_S = 1_000_000_000
MAP_FRAME = "map"
"""The fixed world frame: the map's x, y (m), z up; every position of ballbotnav is in it."""
BASE_FRAME = "base_link"
"""The robot's body frame: origin at the ball centre, z along the body axis."""

LINE_STRIP = 4
LINE_LIST = 5
SPHERE = 2
POINTS = 8
ADD = 0
DELETEALL = 3
OCCUPIED = 100
FREE = 0
IDENTITY = (0.0, 0.0, 0.0, 1.0)


def stamp(time_ns: int) -> dict[str, int]:
    """A ``builtin_interfaces/Time`` of ``time_ns`` nanoseconds."""
    seconds, nanoseconds = divmod(int(time_ns), NS_PER_S)
    return {"sec": seconds, "nanosec": nanoseconds}


def header(time_ns: int, frame: str = MAP_FRAME) -> dict[str, Any]:
    """A ``std_msgs/Header``."""
    return {"stamp": stamp(time_ns), "frame_id": frame}


def point(x: float, y: float, z: float = 0.0) -> dict[str, float]:
    """A ``geometry_msgs/Point`` (or ``Vector3``)."""
    return {"x": float(x), "y": float(y), "z": float(z)}


def quaternion(q: Sequence[float]) -> dict[str, float]:
    """A ``geometry_msgs/Quaternion`` from ``[x, y, z, w]``."""
    return {"x": float(q[0]), "y": float(q[1]), "z": float(q[2]), "w": float(q[3])}


def pose(position: Sequence[float], orientation: Sequence[float] = IDENTITY) -> dict[str, Any]:
    """A ``geometry_msgs/Pose``."""
    return {"position": point(*position), "orientation": quaternion(orientation)}


def pose_stamped(time_ns: int, position: Sequence[float], orientation: Sequence[float] = IDENTITY) -> dict[str, Any]:
    """A ``geometry_msgs/PoseStamped`` in the map frame."""
    return {"header": header(time_ns), "pose": pose(position, orientation)}


def transform(time_ns: int, position: Sequence[float], orientation: Sequence[float]) -> dict[str, Any]:
    """A ``tf2_msgs/TFMessage`` with the one transform map → base_link."""
    return {
        "transforms": [
            {
                "header": header(time_ns),
                "child_frame_id": BASE_FRAME,
                "transform": {"translation": point(*position), "rotation": quaternion(orientation)},
            }
        ]
    }


def twist_stamped(time_ns: int, linear: Sequence[float]) -> dict[str, Any]:
    """A ``geometry_msgs/TwistStamped`` in the map frame with zero angular velocity."""
    return {"header": header(time_ns), "twist": {"linear": point(*linear), "angular": point(0.0, 0.0)}}


def joint_state(
    time_ns: int, names: Sequence[str], position: Sequence[float], velocity: Sequence[float] = ()
) -> dict[str, Any]:
    """A ``sensor_msgs/JointState`` (``effort`` empty)."""
    return {
        "header": header(time_ns, BASE_FRAME),
        "name": list(names),
        "position": [float(v) for v in position],
        "velocity": [float(v) for v in velocity],
        "effort": [],
    }


def path(time_ns: int, poses: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """A ``nav_msgs/Path`` of ``PoseStamped`` mappings."""
    return {"header": header(time_ns), "poses": list(poses)}


def text(value: str) -> dict[str, str]:
    """A ``std_msgs/String``."""
    return {"data": value}


def integer(value: int) -> dict[str, int]:
    """A ``std_msgs/Int64``."""
    return {"data": int(value)}


def color(rgba: Sequence[float]) -> dict[str, float]:
    """A ``std_msgs/ColorRGBA``."""
    return {"r": float(rgba[0]), "g": float(rgba[1]), "b": float(rgba[2]), "a": float(rgba[3])}


def marker(
    time_ns: int,
    namespace: str,
    marker_id: int,
    kind: int,
    points: ArrayLike,
    rgba: Sequence[float],
    *,
    width_m: float,
    action: int = ADD,
    text_value: str = "",
) -> dict[str, Any]:
    """A ``visualization_msgs/Marker`` in the map frame from (n, 2) or (n, 3) points (m).

    ``width_m`` is the line width (``scale.x``) of lines, the point size of
    ``POINTS``, the diameter of a ``SPHERE`` (drawn at the first point).
    """
    xyz = np.asarray(points, dtype=float)
    xyz = np.zeros((0, 3)) if xyz.size == 0 else xyz.reshape(-1, xyz.shape[-1])
    if xyz.shape[1] == 2:
        xyz = np.column_stack([xyz, np.zeros(len(xyz))])  # on the floor
    centre = (0.0, 0.0, 0.0)
    vertices = xyz.tolist()
    if kind == SPHERE:
        centre, vertices = tuple(vertices[0]), []
    return {
        "header": header(time_ns),
        "ns": namespace,
        "id": int(marker_id),
        "type": int(kind),
        "action": int(action),
        "pose": pose(centre),
        "scale": point(width_m, width_m, width_m),
        "color": color(rgba),
        "lifetime": {"sec": 0, "nanosec": 0},
        "frame_locked": False,
        "points": [point(x, y, z) for x, y, z in vertices],
        "colors": [],
        "texture_resource": "",
        "texture": {"header": header(time_ns), "format": "", "data": b""},
        "uv_coordinates": [],
        "text": text_value,
        "mesh_resource": "",
        "mesh_file": {"filename": "", "data": b""},
        "mesh_use_embedded_materials": False,
    }


def delete_all(time_ns: int) -> dict[str, Any]:
    """A ``Marker`` that removes every marker shown before on its topic."""
    return marker(time_ns, "", 0, LINE_STRIP, np.zeros((0, 2)), (0.0, 0.0, 0.0, 0.0), width_m=0.0, action=DELETEALL)


def marker_array(markers: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """A ``visualization_msgs/MarkerArray``."""
    return {"markers": list(markers)}


def closed(outline: ArrayLike) -> np.ndarray:
    """(n + 1, 2) a polygon's vertices with the first repeated at the end (for a ``LINE_STRIP``)."""
    vertices = np.asarray(outline, dtype=float)
    return np.vstack([vertices, vertices[:1]])


def segments(outlines: ArrayLike) -> np.ndarray:
    """(2 n m, 2) the edges of (n, m, 2) polygons as point pairs (for one ``LINE_LIST``)."""
    polygons = np.asarray(outlines, dtype=float)
    following = np.roll(polygons, -1, axis=1)
    return np.stack([polygons, following], axis=2).reshape(-1, 2)


def occupancy_grid(time_ns: int, occupancy: OccupancyMap) -> dict[str, Any]:
    """A ``nav_msgs/OccupancyGrid``: occupied cells 100, free 0, row 0 the lowest y (as the map stores it)."""
    rows, cols = occupancy.occupied.shape
    cells = np.where(occupancy.occupied, OCCUPIED, FREE).astype(np.int8).reshape(-1)
    ox, oy = occupancy.origin_xy
    return {
        "header": header(time_ns),
        "info": {
            "map_load_time": stamp(time_ns),
            "resolution": float(occupancy.resolution_m),
            "width": int(cols),
            "height": int(rows),
            "origin": pose((float(ox), float(oy), 0.0)),
        },
        "data": cells.tolist(),
    }
