"""Node ``imu_to_sheave``: ship motion in, sheave tow-point displacement and velocity out.

Subscribes ``/ship/pose`` (``input: pose``, default, an MRU) or ``/ship/imu`` (``input: imu``, an
IMU alone; ``imu.frame: enu_flu|ned_frd``) and publishes ``/sheave/displacement`` and
``/sheave/velocity`` (geometry_msgs/Vector3Stamped, frame ``seakeeping``, m and m/s), each stamped
with the stamp of the input that produced it; all logic is in ``tow_compensation.imu_to_sheave``.
``/diagnostics``: once a second (wall time) the input status, STALE after ``input.timeout`` s of
the node's clock without a valid message, and at once (at most 5 per second) when a message is
rejected. Remap the inputs to a real ship's topics with ``--ros-args -r /ship/imu:=/your/imu``.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, Vector3Stamped
from rclpy.clock import Clock as RosClock
from rclpy.clock import ClockType
from rclpy.node import Node
from sensor_msgs.msg import Imu

from tow_compensation.health import Health
from tow_compensation.imu_to_sheave import ImuToSheave, SheaveSample
from tow_compensation.node_runtime import (
    STREAM_QOS,
    diagnostic_array,
    node_options,
    node_params,
    run_node,
    stamp_to_seconds,
)

DIAGNOSTICS_PERIOD = 1.0  #: s, wall
MIN_PROBLEM_INTERVAL = 0.2  #: s, wall, between immediate diagnostics for rejected messages


class ImuToSheaveNode(Node):
    """Thin wrapper: message fields -> ImuToSheave -> Vector3Stamped."""

    def __init__(self) -> None:
        super().__init__("imu_to_sheave", **node_options())
        self.core = ImuToSheave.from_params(node_params(self))
        cfg = self.core.config
        self.pub_disp = self.create_publisher(Vector3Stamped, "/sheave/displacement", STREAM_QOS)
        self.pub_vel = self.create_publisher(Vector3Stamped, "/sheave/velocity", STREAM_QOS)
        self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        if cfg.input == "pose":
            sub = self.create_subscription(PoseStamped, "/ship/pose", self.on_pose, STREAM_QOS)
        else:
            sub = self.create_subscription(Imu, "/ship/imu", self.on_imu, STREAM_QOS)
        steady = RosClock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(DIAGNOSTICS_PERIOD, self.publish_status, clock=steady)
        self._last_problem_wall = 0.0
        #: Called with (header stamp, sample) before each sample is published: a compensator
        #: composed into this process (``tow_compensation.composed_node``) takes it from here.
        self.sample_sinks: list[Callable[[Any, SheaveSample], None]] = []
        self.get_logger().info(
            f"imu_to_sheave: input {cfg.input} ({sub.topic_name}), imu.frame {cfg.imu_frame}, "
            f"sheave.offset {cfg.offset}"
        )

    def on_pose(self, msg: PoseStamped) -> None:
        p, o = msg.pose.position, msg.pose.orientation
        stamp = stamp_to_seconds(msg.header.stamp)
        out, bad = self.core.on_pose(stamp, (p.x, p.y, p.z), (o.x, o.y, o.z, o.w))
        self._forward(msg, out, bad)

    def on_imu(self, msg: Imu) -> None:
        o, w, a = msg.orientation, msg.angular_velocity, msg.linear_acceleration
        out, bad = self.core.on_imu(
            stamp_to_seconds(msg.header.stamp), (o.x, o.y, o.z, o.w), (w.x, w.y, w.z), (a.x, a.y, a.z)
        )
        self._forward(msg, out, bad)

    def _forward(self, msg: PoseStamped | Imu, out: SheaveSample | None, bad: list[Health]) -> None:
        if out is not None:
            for sink in self.sample_sinks:  # first: the setpoint does not wait for these publishes
                sink(msg.header.stamp, out)
            for pub, vec in ((self.pub_disp, out.displacement), (self.pub_vel, out.velocity)):
                v = Vector3Stamped()
                v.header.stamp = msg.header.stamp
                v.header.frame_id = "seakeeping"
                v.vector.x, v.vector.y, v.vector.z = (float(x) for x in vec)
                pub.publish(v)
        if bad and time.monotonic() - self._last_problem_wall >= MIN_PROBLEM_INTERVAL:
            self._last_problem_wall = time.monotonic()
            self.pub_diag.publish(diagnostic_array(self, bad))

    def publish_status(self) -> None:
        now = self.get_clock().now().nanoseconds * 1e-9
        self.pub_diag.publish(diagnostic_array(self, self.core.poll(now)))


def main(argv: Sequence[str] | None = None) -> int:
    """Run the node: ``tow node imu_to_sheave [--ros-args ...]``."""
    return run_node(ImuToSheaveNode, argv)
