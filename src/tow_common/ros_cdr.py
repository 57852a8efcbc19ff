"""CDR bytes of the messages on the latency path, read and written without rclpy message objects.

Turning a received ``sensor_msgs/Imu`` into a Python message object costs rclpy tens of
microseconds (three covariance arrays become numpy arrays, every field a Python object), about as
much as all of imu_to_sheave's computation, and it lies on the ``/ship/imu -> /winch/setpoint``
path. The nodes on that path therefore subscribe with ``raw=True`` and read the few fields they
use here, and publish the bytes written here (rclpy's ``Publisher.publish`` takes ``bytes``).

Layout (OMG CDR version 1, "XCDR1", what Fast DDS sends for ROS 2 types): a 4-byte encapsulation
header whose first two bytes say the byte order (``00 00`` big-endian, ``00 01`` little-endian),
then the fields in declaration order, each primitive aligned to its own size (8 for float64)
counted from the end of the encapsulation header. ``std_msgs/Header`` is ``int32 sec,
uint32 nanosec, string frame_id`` (uint32 length including the NUL, then the bytes). What follows
the header, with the offset from the first float64::

    sensor_msgs/Imu:            orientation (x y z w) 0, orientation_covariance[9] 32,
                                angular_velocity (x y z) 104, angular_velocity_covariance[9] 128,
                                linear_acceleration (x y z) 200, linear_acceleration_covariance[9] 224
                                (of each covariance only element 0 is read: -1 = not provided)
    geometry_msgs/PoseStamped:  position (x y z) 0, orientation (x y z w) 24
    geometry_msgs/Vector3Stamped: vector (x y z) 0

``sensor_msgs/JointState`` (written only) is ``header, string[] name, float64[] position,
float64[] velocity, float64[] effort``: each sequence a uint32 count (aligned to 4) then its
elements, each string a uint32 length with the NUL and the bytes.

Any other encapsulation (XCDR2, or bytes too short for the layout) raises :class:`CdrError`; the
node then falls back to rclpy's own deserializer, so an unusual publisher still works, only slower.
``tests/test_ros_cdr.py`` checks every field against rclpy's and rosbags' serializers.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

from tow_common.errors import TowError

_BYTE_ORDER = {b"\x00\x00": ">", b"\x00\x01": "<"}  #: CDR_BE, CDR_LE encapsulation ids
_ORIGIN = 4  #: alignment is counted from the end of the encapsulation header

_TIME_LE = struct.Struct("<iI")  # header.stamp: sec, nanosec (written little-endian)
_STAMP = {order: struct.Struct(f"{order}iII") for order in "<>"}  # sec, nanosec, frame_id length
#: Imu: orientation, covariance[0], angular velocity, covariance[0], specific force, covariance[0]
#: (the rest of each covariance skipped; element 0 = -1 is REP-145's "not provided")
_IMU = {order: struct.Struct(f"{order}4dd64x3dd64x3dd") for order in "<>"}
_POSE = {order: struct.Struct(f"{order}7d") for order in "<>"}
_VECTOR = {order: struct.Struct(f"{order}3d") for order in "<>"}


class CdrError(TowError, ValueError):
    """The bytes are not the XCDR1 layout this module reads."""


@dataclass(frozen=True)
class ImuFields:
    """The ``sensor_msgs/Imu`` fields imu_to_sheave uses: stamp (sec, nanosec), orientation
    (x, y, z, w), angular velocity rad/s and specific force m/s^2 (x, y, z), all as sent, and
    element 0 of the orientation, angular velocity and linear acceleration covariances (REP-145:
    -1 says the sensor does not provide that quantity)."""

    sec: int
    nanosec: int
    orientation: tuple[float, float, float, float]
    angular_velocity: tuple[float, float, float]
    linear_acceleration: tuple[float, float, float]
    covariance0: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class PoseFields:
    """The ``geometry_msgs/PoseStamped`` fields: stamp, position m (x, y, z), orientation (x, y, z, w)."""

    sec: int
    nanosec: int
    position: tuple[float, float, float]
    orientation: tuple[float, float, float, float]


def _header_fields(data: bytes | memoryview) -> tuple[str, int, int, int]:
    """(byte order, sec, nanosec, length of frame_id including its NUL) of the header."""
    order = _BYTE_ORDER.get(bytes(data[:2]))
    if order is None:
        raise CdrError(f"encapsulation {bytes(data[:4]).hex()} is not XCDR1 (00 00 or 00 01)")
    try:
        sec, nanosec, length = _STAMP[order].unpack_from(data, _ORIGIN)
    except struct.error as exc:
        raise CdrError(f"{len(data)} bytes: too short for a std_msgs/Header") from exc
    return order, sec, nanosec, length


def _header(data: bytes | memoryview) -> tuple[str, int, int, int]:
    """(byte order, sec, nanosec, offset of the first float64 after the header)."""
    order, sec, nanosec, length = _header_fields(data)
    end = 12 + length  # end of frame_id, counted from the origin
    first = _ORIGIN + (end + 7) // 8 * 8  # the next float64, aligned to 8
    return order, sec, nanosec, first


def header_frame_id(data: bytes | memoryview) -> str:
    """``header.frame_id`` of a serialized stamped message (its length counts the NUL)."""
    _order, _sec, _nanosec, length = _header_fields(data)
    start = _ORIGIN + 12
    raw = bytes(data[start : start + length])
    if len(raw) != length:
        raise CdrError(f"{len(data)} bytes: frame_id of {length} bytes runs past the end")
    return raw.rstrip(b"\x00").decode("utf-8", errors="replace")


def header_stamp(data: bytes | memoryview) -> tuple[int, int]:
    """(sec, nanosec) of the ``std_msgs/Header`` that starts a serialized stamped message."""
    _order, sec, nanosec, _first = _header(data)
    return sec, nanosec


def _stamped_floats(
    data: bytes | memoryview, layouts: dict[str, struct.Struct], msgtype: str
) -> tuple[int, int, tuple[float, ...]]:
    """(sec, nanosec, the float64 fields ``layouts`` reads after the header) of ``data``."""
    order, sec, nanosec, first = _header(data)
    try:
        return sec, nanosec, layouts[order].unpack_from(data, first)
    except struct.error as exc:
        raise CdrError(f"{len(data)} bytes: too short for a {msgtype}") from exc


def decode_imu(data: bytes | memoryview) -> ImuFields:
    """The fields of a serialized ``sensor_msgs/Imu`` (see the module docstring)."""
    sec, nanosec, v = _stamped_floats(data, _IMU, "sensor_msgs/Imu")
    return ImuFields(sec, nanosec, (v[0], v[1], v[2], v[3]), (v[5], v[6], v[7]), (v[9], v[10], v[11]),
                     (v[4], v[8], v[12]))


def decode_pose_stamped(data: bytes | memoryview) -> PoseFields:
    """The fields of a serialized ``geometry_msgs/PoseStamped`` (see the module docstring)."""
    sec, nanosec, v = _stamped_floats(data, _POSE, "geometry_msgs/PoseStamped")
    return PoseFields(sec, nanosec, (v[0], v[1], v[2]), (v[3], v[4], v[5], v[6]))


def decode_vector3_stamped(data: bytes | memoryview) -> tuple[int, int, tuple[float, float, float]]:
    """(sec, nanosec, (x, y, z)) of a serialized ``geometry_msgs/Vector3Stamped``."""
    sec, nanosec, v = _stamped_floats(data, _VECTOR, "geometry_msgs/Vector3Stamped")
    return sec, nanosec, (v[0], v[1], v[2])


class _Writer:
    """Little-endian XCDR1 bytes, aligned from the end of the encapsulation header."""

    def __init__(self) -> None:
        self.buf = bytearray(b"\x00\x01\x00\x00")

    def align(self, size: int) -> None:
        self.buf += b"\x00" * (-(len(self.buf) - _ORIGIN) % size)

    def header(self, sec: int, nanosec: int, frame_id: str) -> None:
        self.buf += _TIME_LE.pack(sec, nanosec)
        self.string(frame_id)

    def string(self, text: str) -> None:
        raw = text.encode()
        self.align(4)
        self.buf += struct.pack("<I", len(raw) + 1) + raw + b"\x00"

    def doubles(self, values: tuple[float, ...] | list[float]) -> None:
        self.align(4)
        self.buf += struct.pack("<I", len(values))
        if values:
            self.align(8)
            self.buf += struct.pack(f"<{len(values)}d", *values)


def encode_vector3_stamped(
    sec: int, nanosec: int, frame_id: str, vector: tuple[float, float, float]
) -> bytes:
    """A ``geometry_msgs/Vector3Stamped`` as CDR bytes."""
    w = _Writer()
    w.header(sec, nanosec, frame_id)
    w.align(8)
    w.buf += _VECTOR["<"].pack(*vector)
    return bytes(w.buf)


def encode_joint_state(
    sec: int, nanosec: int, frame_id: str, names: list[str], position: list[float],
    velocity: list[float], effort: list[float] | None = None,
) -> bytes:
    """A ``sensor_msgs/JointState`` as CDR bytes (positions, velocities and efforts as given)."""
    w = _Writer()
    w.header(sec, nanosec, frame_id)
    w.align(4)
    w.buf += struct.pack("<I", len(names))
    for name in names:
        w.string(name)
    w.doubles(position)
    w.doubles(velocity)
    w.doubles(effort or [])
    return bytes(w.buf)
