"""The ROS 2 topics of an export: which messages a run, a library or a tree becomes, and when.

Every message is a :class:`Record`: topic, message type, log time and the
message as a mapping (:mod:`ballbotnav.export.messages`). The clock
(:data:`EPOCH`) is the run's own: a tick at robot time ``t`` is logged at
``round(t · 10⁹)`` ns after the Unix epoch, and every header stamp is its log
time, so an export is the same bytes each time it is made. What does not change
over a run (the map, the library's domains, the planned path) is logged once,
at the first tick; a library or a tree has no ticks and logs everything at 0.
The topics, frames and types are documented in docs/export.md.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator
from typing import Any

import numpy as np

from ballbotnav.export import messages as msg
from ballbotnav.export.series import RunSeries, lean_quaternion
from ballbotnav.library.instances import Library
from ballbotnav.library.templates import IntArray
from ballbotnav.maps.obstacles import Obstacle
from ballbotnav.maps.occupancy import OccupancyMap
from ballbotnav.planning.planner import PlanTree
from ballbotnav.policies.outline import xy_shadows
from ballbotnav.types import FloatArray

EPOCH = "unix"
"""Log times are robot time in ns after 1970-01-01T00:00:00Z (robot time 0 s: the epoch)."""

TF = "/tf"
POSE = "/ballbot/pose"
TWIST = "/ballbot/twist"
BODY_ANGLES = "/ballbot/body_angles"
LEAN_REFERENCE = "/ballbot/lean_reference"
ROBOT_PATH = "/ballbot/path"
REFERENCE = "/plan/reference"
PLANNED_PATH = "/plan/path"
EVENTS = "/supervisor/events"
ACTIVE_NODE = "/supervisor/active_node"
DOMAINS = "/supervisor/domains"
OBSTACLES = "/perception/obstacles"
MAP = "/map"
LIBRARY_DOMAINS = "/library/start_domains"
TREE_ROUTES = "/tree/routes"

TYPES: dict[str, str] = {
    TF: "tf2_msgs/TFMessage",
    POSE: "geometry_msgs/PoseStamped",
    TWIST: "geometry_msgs/TwistStamped",
    BODY_ANGLES: "sensor_msgs/JointState",
    LEAN_REFERENCE: "sensor_msgs/JointState",
    ROBOT_PATH: "nav_msgs/Path",
    REFERENCE: "geometry_msgs/PoseStamped",
    PLANNED_PATH: "nav_msgs/Path",
    EVENTS: "std_msgs/String",
    ACTIVE_NODE: "std_msgs/Int64",
    DOMAINS: "visualization_msgs/MarkerArray",
    OBSTACLES: "visualization_msgs/MarkerArray",
    MAP: "nav_msgs/OccupancyGrid",
    LIBRARY_DOMAINS: "visualization_msgs/MarkerArray",
    TREE_ROUTES: "visualization_msgs/MarkerArray",
}
"""The message type of every topic."""

LEAN_JOINTS = ("roll", "pitch")
"""Joint names of the lean topics: body roll (lean towards +y) and pitch (towards +x)."""

RUN_OUTLINE_POINTS = 72
"""Vertices of the active node's start and goal domain outlines."""
LIBRARY_OUTLINE_POINTS = 16
MAX_EXPORTED_DOMAINS = 5_000
"""Start-domain outlines exported per scale at most (160 k outline points); more are evenly subsampled."""
MAX_EXPORTED_POINTS = 100_000
"""Start centres per scale, and tree route steps, exported at most; more are evenly subsampled."""
"""Vertices of each start domain outline of a library (thousands of them in one message)."""
LINE_WIDTH_M = 0.01
ROUTE_WIDTH_M = 0.005
START_POINT_SIZE_M = 0.02
GOAL_SIZE_M = 0.08

START_RGBA = (0.0, 0.62, 0.45, 1.0)
GOAL_RGBA = (0.9, 0.62, 0.0, 1.0)
LIBRARY_RGBA = (0.34, 0.71, 0.91, 0.5)
ROUTE_RGBA = (0.0, 0.45, 0.7, 0.8)
OBSTACLE_RGBA = (0.8, 0.47, 0.65, 1.0)
OBSTACLE_OUTLINE_POINTS = 32
"""Vertices of a disc obstacle's outline."""


@dataclasses.dataclass(frozen=True)
class Record:
    """One message to write: on ``topic``, of ``TYPES[topic]``, logged (and stamped) at ``log_time_ns``."""

    topic: str
    log_time_ns: int
    message: dict[str, Any]

    @property
    def type_name(self) -> str:
        """The message type, ``package/Type``."""
        return TYPES[self.topic]


def time_ns(seconds: float) -> int:
    """Robot time (s) as a log time (ns on :data:`EPOCH`), rounded to the nearest nanosecond."""
    return round(float(seconds) * msg.NS_PER_S)


def run_records(series: RunSeries, *, ball_radius_m: float, library: Library | None = None,
                occupancy: OccupancyMap | None = None) -> list[Record]:
    """Every message of a run, in log-time order (ties in topic order).

    Parameters
    ----------
    series
        The run (:func:`~ballbotnav.export.series.run_series`).
    ball_radius_m
        Height of the ball centre, where ``base_link`` is (m).
    library, occupancy
        The library the run executed and its map (None: no domains, no map).
    """
    if len(series) == 0:
        return []
    records = list(_tick_records(series, ball_radius_m))
    first = time_ns(series.t[0])
    records.append(Record(ROBOT_PATH, first, msg.path(first, [
        msg.pose_stamped(time_ns(t), (x, y, ball_radius_m)) for t, x, y in zip(series.t, *series.state[:, :2].T)
    ])))
    if series.has_reference:
        planned = np.flatnonzero(np.isfinite(series.reference[:, 0]))
        records.append(Record(PLANNED_PATH, first, msg.path(first, [
            msg.pose_stamped(time_ns(series.t[i]), (*series.reference[i, :2], ball_radius_m)) for i in planned.tolist()
        ])))
    for index, time_s in enumerate(series.event_time_s.tolist()):
        records.append(Record(EVENTS, time_ns(time_s), msg.text(event_line(series, index))))
    records.extend(_obstacle_records(series))
    if library is not None:
        records.extend(_domain_records(series, library))
    if occupancy is not None:
        records.append(Record(MAP, first, msg.occupancy_grid(first, occupancy)))
    order = {topic: rank for rank, topic in enumerate(TYPES)}
    records.sort(key=lambda record: (record.log_time_ns, order[record.topic]))
    return records


def _tick_records(series: RunSeries, ball_radius_m: float) -> Iterator[Record]:
    orientation = lean_quaternion(series.state[:, 4], series.state[:, 5])
    for i in range(len(series)):
        stamp = time_ns(series.t[i])
        x, y, vx, vy, roll, pitch, roll_rate, pitch_rate = series.state[i].tolist()
        centre = (x, y, ball_radius_m)
        yield Record(TF, stamp, msg.transform(stamp, centre, orientation[i]))
        yield Record(POSE, stamp, msg.pose_stamped(stamp, centre, orientation[i]))
        yield Record(TWIST, stamp, msg.twist_stamped(stamp, (vx, vy, 0.0)))
        yield Record(BODY_ANGLES, stamp, msg.joint_state(stamp, LEAN_JOINTS, (roll, pitch), (roll_rate, pitch_rate)))
        yield Record(LEAN_REFERENCE, stamp, msg.joint_state(stamp, LEAN_JOINTS, series.lean_ref[i]))
        yield Record(ACTIVE_NODE, stamp, msg.integer(series.policy[i]))
        if np.isfinite(series.reference[i, 0]):
            yield Record(REFERENCE, stamp, msg.pose_stamped(stamp, (*series.reference[i, :2], ball_radius_m)))


def event_line(series: RunSeries, index: int) -> str:
    """The text of event ``index``: ``KIND node=N [NAME]: REASON`` (name and reason when known)."""
    kind, node, reason = series.event_kind[index], int(series.event_node[index]), series.event_reason[index]
    name = series.library_names[node] if 0 <= node < len(series.library_names) else ""
    line = f"{kind} node={node}" + (f" [{name}]" if name else "")
    return f"{line}: {reason}" if reason else line


def _domain_records(series: RunSeries, library: Library) -> Iterator[Record]:
    """At every activation, the active node's start and goal domain outlines (a DELETEALL first)."""
    for tick, node in series.activations():
        stamp = time_ns(series.t[tick])
        markers = [msg.delete_all(stamp)]
        if node >= 0:
            start, goal = library.start_domain(node), library.goal_domain(node)
            outlines = xy_shadows(np.stack([start.center, goal.center]), np.stack([start.shape, goal.shape]),
                                  RUN_OUTLINE_POINTS)
            markers.append(msg.marker(stamp, "start_domain", 0, msg.LINE_STRIP, msg.closed(outlines[0]), START_RGBA,
                                      width_m=LINE_WIDTH_M, text_value=library.names[node]))
            markers.append(msg.marker(stamp, "goal_domain", 1, msg.LINE_STRIP, msg.closed(outlines[1]), GOAL_RGBA,
                                      width_m=LINE_WIDTH_M, text_value=library.names[node]))
        yield Record(DOMAINS, stamp, msg.marker_array(markers))


def _obstacle_records(series: RunSeries) -> Iterator[Record]:
    """The perceived obstacles' outlines at every tick that perceived any (a DELETEALL first), and a DELETEALL
    at the first tick after the last one that did."""
    log = series.obstacles
    times = log.times()
    for time_s in times.tolist():
        stamp = time_ns(time_s)
        markers = [msg.delete_all(stamp)]
        for index, obstacle in enumerate(log.at(time_s)):
            markers.append(msg.marker(stamp, "obstacles", index, msg.LINE_STRIP, msg.closed(obstacle_outline(obstacle)),
                                      OBSTACLE_RGBA, width_m=LINE_WIDTH_M))
        yield Record(OBSTACLES, stamp, msg.marker_array(markers))
    if times.size:
        after = np.flatnonzero(series.t > times[-1])
        if after.size:
            stamp = time_ns(series.t[after[0]])
            yield Record(OBSTACLES, stamp, msg.marker_array([msg.delete_all(stamp)]))


def obstacle_outline(obstacle: Obstacle) -> FloatArray:
    """(n, 2) outline of a disc (:data:`OBSTACLE_OUTLINE_POINTS` vertices) or the four corners of a box."""
    cx, cy = obstacle.center
    hx, hy = obstacle.half_size
    if obstacle.box:
        return np.array([[cx - hx, cy - hy], [cx + hx, cy - hy], [cx + hx, cy + hy], [cx - hx, cy + hy]])
    angle = np.linspace(0.0, 2.0 * np.pi, OBSTACLE_OUTLINE_POINTS, endpoint=False)
    return np.column_stack([cx + hx * np.cos(angle), cy + hx * np.sin(angle)])


def evenly(nodes: IntArray, most: int) -> IntArray:
    """At most ``most`` of ``nodes``, evenly spaced through them (all of them when they are few enough)."""
    if nodes.size <= most:
        return nodes
    return nodes[np.linspace(0, nodes.size - 1, most).round().astype(np.int64)]


def library_records(library: Library, occupancy: OccupancyMap, tree: PlanTree | None = None) -> list[Record]:
    """The map, the library's start domains (and, with ``tree``, its routes and goal), all logged at 0 ns.

    The start domains are one ``LINE_LIST`` marker per scale (namespace
    ``start_domains@SCALEm``, outlines of :data:`LIBRARY_OUTLINE_POINTS`
    vertices) and one ``POINTS`` marker of the start centres per scale. A
    building's library has millions of instances, more than a viewer draws
    and than memory holds as messages: each scale's markers show at most
    :data:`MAX_EXPORTED_DOMAINS` of its instances (the ``starts`` points all
    of them up to :data:`MAX_EXPORTED_POINTS`), evenly spaced in instance order.
    """
    records = [Record(MAP, 0, msg.occupancy_grid(0, occupancy))]
    markers = []
    scales = library.scale_m
    for rung, scale in enumerate(np.unique(scales)[::-1].tolist()):
        every = np.flatnonzero(scales == scale)
        nodes = evenly(every, MAX_EXPORTED_DOMAINS)
        outlines = xy_shadows(library.start_center[nodes], library.start_shapes(nodes), LIBRARY_OUTLINE_POINTS)
        markers.append(msg.marker(0, f"start_domains@{scale:g}m", rung, msg.LINE_LIST, msg.segments(outlines),
                                  LIBRARY_RGBA, width_m=ROUTE_WIDTH_M))
        starts = evenly(every, MAX_EXPORTED_POINTS)
        markers.append(msg.marker(0, f"starts@{scale:g}m", rung, msg.POINTS, library.start_center[starts, :2],
                                  LIBRARY_RGBA, width_m=START_POINT_SIZE_M))
    records.append(Record(LIBRARY_DOMAINS, 0, msg.marker_array(markers)))
    if tree is not None:
        records.append(Record(TREE_ROUTES, 0, msg.marker_array(tree_markers(tree, library))))
    return records


def tree_markers(tree: PlanTree, library: Library) -> list[dict[str, Any]]:
    """Markers of a tree: every route step (start centre of a node → of its next node), goal domains, goal.

    At most :data:`MAX_EXPORTED_POINTS` route steps, evenly spaced in node order (see :func:`library_records`).
    """
    nodes = evenly(np.flatnonzero(np.asarray(tree.next) >= 0), MAX_EXPORTED_POINTS)
    nxt = np.asarray(tree.next)[nodes]
    steps = np.stack([library.start_center[nodes, :2], library.start_center[nxt, :2]], axis=1).reshape(-1, 2)
    goals = np.asarray(tree.goal_nodes if tree.goal_nodes is not None else [tree.goal_node], dtype=np.int64)
    outlines = xy_shadows(library.goal_center[goals], library.goal_shapes(goals), RUN_OUTLINE_POINTS)
    return [
        msg.marker(0, "routes", 0, msg.LINE_LIST, steps, ROUTE_RGBA, width_m=ROUTE_WIDTH_M),
        msg.marker(0, "goal_domains", 1, msg.LINE_LIST, msg.segments(outlines), GOAL_RGBA, width_m=LINE_WIDTH_M),
        msg.marker(0, "goal", 2, msg.SPHERE, np.asarray(tree.goal_state)[None, :2], GOAL_RGBA, width_m=GOAL_SIZE_M),
    ]
