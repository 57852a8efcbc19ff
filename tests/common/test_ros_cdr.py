"""The CDR reader of imu_to_sheave against rclpy's and rosbags' serializers."""

from __future__ import annotations

import numpy as np
import pytest
from geometry_msgs.msg import PoseStamped
from rclpy.serialization import serialize_message
from rosbags.typesys import Stores, get_typestore
from sensor_msgs.msg import Imu

from tow_common.ros_cdr import CdrError, decode_imu, decode_pose_stamped, header_frame_id


def _imu(rng: np.random.Generator, frame_id: str) -> Imu:
    m = Imu()
    m.header.frame_id = frame_id
    m.header.stamp.sec = int(rng.integers(0, 2**31 - 1))
    m.header.stamp.nanosec = int(rng.integers(0, 10**9))
    o, w, a = m.orientation, m.angular_velocity, m.linear_acceleration
    o.x, o.y, o.z, o.w, w.x, w.y, w.z, a.x, a.y, a.z = (float(v) for v in rng.normal(size=10))
    # distinct covariances: a decoder that reads them instead of the vectors fails
    m.orientation_covariance = rng.normal(size=9) + 100.0
    m.angular_velocity_covariance = rng.normal(size=9) + 200.0
    m.linear_acceleration_covariance = rng.normal(size=9) + 300.0
    return m


@pytest.mark.parametrize("frame_id", ["", "a", "base_link", "imu_link_7", "x" * 13])  # all paddings
def test_imu_fields_equal_the_message(frame_id: str) -> None:
    rng = np.random.default_rng(len(frame_id))
    m = _imu(rng, frame_id)
    f = decode_imu(serialize_message(m))
    assert (f.sec, f.nanosec) == (m.header.stamp.sec, m.header.stamp.nanosec)
    o, w, a = m.orientation, m.angular_velocity, m.linear_acceleration
    assert f.orientation == (o.x, o.y, o.z, o.w)
    assert f.angular_velocity == (w.x, w.y, w.z)
    assert f.linear_acceleration == (a.x, a.y, a.z)
    assert f.covariance0 == (m.orientation_covariance[0], m.angular_velocity_covariance[0],
                             m.linear_acceleration_covariance[0])


def test_big_endian_imu_from_rosbags() -> None:
    store = get_typestore(Stores.ROS2_JAZZY)
    cls = store.types
    header = cls["std_msgs/msg/Header"](cls["builtin_interfaces/msg/Time"](sec=12, nanosec=345), "imu")
    q = cls["geometry_msgs/msg/Quaternion"](x=0.1, y=0.2, z=0.3, w=0.9)
    w = cls["geometry_msgs/msg/Vector3"](x=1.0, y=2.0, z=3.0)
    a = cls["geometry_msgs/msg/Vector3"](x=-1.0, y=-2.0, z=9.81)
    cov = np.arange(9, dtype=float)
    msg = cls["sensor_msgs/msg/Imu"](header, q, cov - 1.0, w, cov + 5.0, a, cov + 7.0)
    for little in (True, False):
        f = decode_imu(bytes(store.serialize_cdr(msg, "sensor_msgs/msg/Imu", little_endian=little)))
        assert (f.sec, f.nanosec) == (12, 345)
        assert f.orientation == (0.1, 0.2, 0.3, 0.9)
        assert f.angular_velocity == (1.0, 2.0, 3.0)
        assert f.linear_acceleration == (-1.0, -2.0, 9.81)
        assert f.covariance0 == (-1.0, 5.0, 7.0)


@pytest.mark.parametrize("frame_id", ["", "seakeeping", "abcdefg"])
def test_pose_fields_equal_the_message(frame_id: str) -> None:
    m = PoseStamped()
    m.header.frame_id = frame_id
    m.header.stamp.sec, m.header.stamp.nanosec = 7, 999_999_999
    p, o = m.pose.position, m.pose.orientation
    p.x, p.y, p.z, o.x, o.y, o.z, o.w = 0.5, -1.5, 2.5, 0.0, 0.1, 0.2, 0.97
    f = decode_pose_stamped(serialize_message(m))
    assert (f.sec, f.nanosec) == (7, 999_999_999)
    assert f.position == (0.5, -1.5, 2.5)
    assert f.orientation == (0.0, 0.1, 0.2, 0.97)


def test_other_encapsulations_and_short_bytes_are_refused() -> None:
    data = serialize_message(_imu(np.random.default_rng(0), "base_link"))
    with pytest.raises(CdrError, match="not XCDR1"):
        decode_imu(b"\x00\x07\x00\x00" + data[4:])  # XCDR2 little-endian
    with pytest.raises(CdrError, match="too short for a sensor_msgs/Imu"):
        decode_imu(data[:100])
    with pytest.raises(CdrError, match="too short for a std_msgs/Header"):
        decode_imu(data[:8])


@pytest.mark.parametrize("frame_id", ["", "s", "seakeeping", "abcdefghijk"])
def test_written_vector3_stamped_reads_back_in_rclpy(frame_id: str) -> None:
    from geometry_msgs.msg import Vector3Stamped
    from rclpy.serialization import deserialize_message

    from tow_common.ros_cdr import decode_vector3_stamped, encode_vector3_stamped

    data = encode_vector3_stamped(17, 123_456_789, frame_id, (0.25, -1.5, 1e-9))
    m = deserialize_message(data, Vector3Stamped)
    assert (m.header.stamp.sec, m.header.stamp.nanosec, m.header.frame_id) == (17, 123_456_789, frame_id)
    assert (m.vector.x, m.vector.y, m.vector.z) == (0.25, -1.5, 1e-9)
    assert decode_vector3_stamped(data) == (17, 123_456_789, (0.25, -1.5, 1e-9))


@pytest.mark.parametrize("names", [[], ["winch"], ["tow_line", "a", "winch_drum"]])
@pytest.mark.parametrize("frame_id", ["", "ab", "base_link"])
def test_written_joint_state_reads_back_in_rclpy(names: list[str], frame_id: str) -> None:
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState

    from tow_common.ros_cdr import encode_joint_state

    pos = [0.5 * i - 0.3 for i in range(len(names))]
    vel = [1.0 + i for i in range(len(names))]
    eff = [2.0] * len(names) if len(names) > 1 else []
    data = encode_joint_state(3, 4, frame_id, names, pos, vel, eff)
    m = deserialize_message(data, JointState)
    assert (m.header.stamp.sec, m.header.stamp.nanosec, m.header.frame_id) == (3, 4, frame_id)
    assert list(m.name) == names
    assert list(m.position) == pos and list(m.velocity) == vel and list(m.effort) == eff


@pytest.mark.parametrize("frame_id", ["", "seakeeping", "base_link", "imu_link_with_a_long_name_éè"])
def test_header_frame_id_reads_what_rclpy_wrote(frame_id: str) -> None:
    rng = np.random.default_rng(7)
    for msg in (_imu(rng, frame_id), PoseStamped()):
        msg.header.frame_id = frame_id
        assert header_frame_id(serialize_message(msg)) == frame_id
    with pytest.raises(CdrError):
        header_frame_id(serialize_message(_imu(rng, frame_id))[:10])
