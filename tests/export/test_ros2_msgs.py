"""The ROS 2 message definitions: complete, parsed by the MCAP library, and every exported message encodes."""

from __future__ import annotations

import pytest

from ballbotnav.export import messages as msg
from ballbotnav.export.ros2_msgs import (
    FIELDS,
    SEPARATOR,
    definition,
    dependencies,
    schema_name,
)
from ballbotnav.export.topics import TYPES

mcap_ros2 = pytest.importorskip("mcap_ros2")
from mcap_ros2._dynamic import generate_dynamic, serialize_dynamic

MARKER_DEPENDENCIES = {
    "std_msgs/Header", "builtin_interfaces/Time", "geometry_msgs/Pose", "geometry_msgs/Point",
    "geometry_msgs/Quaternion", "geometry_msgs/Vector3", "std_msgs/ColorRGBA", "builtin_interfaces/Duration",
    "sensor_msgs/CompressedImage", "visualization_msgs/UVCoordinate", "visualization_msgs/MeshFile",
}
"""What a Marker uses, directly or not (ROS 2 Humble and later)."""


@pytest.mark.parametrize("type_name", sorted(set(TYPES.values())))
def test_every_topic_type_has_a_complete_definition(type_name: str) -> None:
    text = definition(type_name)
    blocks = text.split(SEPARATOR + "\n")
    named = [block.splitlines()[0].removeprefix("MSG: ") for block in blocks[1:]]
    assert named == dependencies(type_name)
    assert len(set(named)) == len(named) and type_name not in named
    assert set(named) <= set(FIELDS)
    assert type_name in serialize_dynamic(type_name, text)


def test_a_marker_array_carries_every_type_a_marker_uses() -> None:
    assert set(dependencies("visualization_msgs/MarkerArray")) == MARKER_DEPENDENCIES | {"visualization_msgs/Marker"}


def test_bare_type_names_resolve_to_their_own_package() -> None:
    assert dependencies("nav_msgs/OccupancyGrid")[:3] == ["std_msgs/Header", "builtin_interfaces/Time",
                                                          "nav_msgs/MapMetaData"]
    assert "geometry_msgs/Pose" in dependencies("nav_msgs/OccupancyGrid")


SAMPLES = {
    "visualization_msgs/MarkerArray": msg.marker_array([
        msg.delete_all(5),
        msg.marker(5, "ns", 1, msg.LINE_STRIP, [[0.0, 1.0], [2.0, 3.0]], (1, 0, 0, 1), width_m=0.1, text_value="a"),
        msg.marker(5, "ns", 2, msg.SPHERE, [[1.0, 2.0]], (1, 0, 0, 1), width_m=0.1),
    ]),
    "sensor_msgs/JointState": msg.joint_state(1_500_000_000, ("roll", "pitch"), (0.1, -0.2), (0.0, 1.0)),
    "tf2_msgs/TFMessage": msg.transform(7, (1.0, 2.0, 0.1), (0.0, 0.0, 0.0, 1.0)),
}


@pytest.mark.parametrize("type_name", sorted(SAMPLES))
def test_messages_encode_and_decode_unchanged(type_name: str) -> None:
    text = definition(type_name)
    encoded = serialize_dynamic(type_name, text)[type_name](SAMPLES[type_name])
    decoded = generate_dynamic(type_name, text)[type_name](encoded)
    if type_name == "sensor_msgs/JointState":
        assert decoded.header.stamp.sec == 1 and decoded.header.stamp.nanosec == 500_000_000
        assert list(decoded.position) == [0.1, -0.2] and list(decoded.name) == ["roll", "pitch"]
    elif type_name == "tf2_msgs/TFMessage":
        assert decoded.transforms[0].child_frame_id == msg.BASE_FRAME
        assert decoded.transforms[0].transform.translation.y == 2.0
    else:
        markers = decoded.markers
        assert [m.action for m in markers] == [msg.DELETEALL, msg.ADD, msg.ADD]
        assert [(p.x, p.y, p.z) for p in markers[1].points] == [(0.0, 1.0, 0.0), (2.0, 3.0, 0.0)]
        assert markers[2].pose.position.x == 1.0 and not markers[2].points


@pytest.mark.parametrize("distro", ["ROS2_HUMBLE", "ROS2_JAZZY"])
@pytest.mark.parametrize("type_name", sorted(FIELDS))
def test_fields_are_the_distros_own(type_name: str, distro: str) -> None:
    """Every definition here has the fields, in order and of the types, that the distro's own has."""
    typesys = pytest.importorskip("rosbags.typesys")
    store = typesys.get_typestore(getattr(typesys.Stores, distro))
    name = schema_name(type_name)
    ours = typesys.get_types_from_msg(FIELDS[type_name], name)[name]
    assert ours[1] == store.fielddefs[name][1]
