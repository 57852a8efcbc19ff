"""Node ``imu_to_sheave``: ship motion in, sheave tow-point displacement and velocity out.

Subscribes ``/ship/pose`` (``input: pose``, default, an MRU) or ``/ship/imu`` (``input: imu``, an
IMU alone; ``imu.frame: enu_flu|ned_frd``) and publishes ``/sheave/displacement`` and
``/sheave/velocity`` (geometry_msgs/Vector3Stamped, frame ``seakeeping``, m and m/s), each stamped
with the stamp of the input that produced it; all logic is in ``tow_compensation.imu_to_sheave``.
``/diagnostics``: once a second (wall time) the input status, STALE after ``input.timeout`` s of
the node's clock without a valid message, and the input's rate (``rate /ship/imu``: counts per
period, WARN above ``input.max_rate`` Hz, in a burst or when a backlog was cut); at once when the
core's answer changes (a sample after none, none after a sample, other problems: e.g. the core
warming up or refusing an implausible estimate) and, at most 5 per second, when a message is
rejected. When the core returns no sample nothing is published on ``/sheave/*``, so the
compensator holds and reports ``/sheave/displacement`` stale.

Live (wall time) the input is subscribed best effort (it matches the sensor-data QoS of most
IMU/MRU drivers as well as reliable publishers) and a backlog is cut to the newest samples
(``node_runtime.InputStream``, drops counted). A sample stamped more than ``input.max_stamp_offset``
s (1 s) from the node's clock is dropped before the core sees it (ERROR naming topic and offset),
so it cannot make the later good samples look out of order. Remap the inputs to a real ship's
topics with ``--ros-args -r /ship/imu:=/your/imu``.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import Any

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, Vector3Stamped
from rclpy.clock import Clock as RosClock
from rclpy.clock import ClockType
from rclpy.node import Node
from rclpy.qos import ReliabilityPolicy
from sensor_msgs.msg import Imu

from tow_common.health import Health, Level
from tow_common.input_guard import check_imu_provided, health_name
from tow_common.node_runtime import (
    STREAM_QOS,
    InputStream,
    StampCheck,
    clock_rate_limits,
    deserialize_fallback,
    diagnostic_array,
    frozen_watch,
    guarded_callback,
    input_limits,
    input_qos,
    node_options,
    node_params,
    run_node,
    stamp_to_seconds,
)
from tow_common.ros_cdr import (
    CdrError,
    decode_imu,
    decode_pose_stamped,
    encode_vector3_stamped,
    header_frame_id,
)
from tow_common.scenario import get_str
from tow_compensation.imu_to_sheave import ImuToSheave, SheaveSample

DIAGNOSTICS_PERIOD = 1.0  #: s, wall
MIN_PROBLEM_INTERVAL = 0.2  #: s, wall, between immediate diagnostics for rejected messages


class ImuToSheaveNode(Node):
    """Thin wrapper: message fields -> ImuToSheave -> Vector3Stamped."""

    def __init__(self) -> None:
        super().__init__("imu_to_sheave", **node_options())
        params = node_params(self)
        self.core = ImuToSheave.from_params(params)
        cfg = self.core.config
        max_stamp_offset, max_rate = input_limits(params)
        sim_time = bool(self.get_parameter("use_sim_time").value)
        self.frozen = frozen_watch(self, params, cfg.topic)
        self.stamps = StampCheck(self, max_stamp_offset, clock_rate_limits(params))
        self.pub_disp = self.create_publisher(Vector3Stamped, "/sheave/displacement", STREAM_QOS)
        self.pub_vel = self.create_publisher(Vector3Stamped, "/sheave/velocity", STREAM_QOS)
        self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        # raw=True: the callbacks get the CDR bytes and read only the fields they use
        # (tow_common.ros_cdr), which halves the cost of a sample on the latency path
        qos = input_qos(sim_time, cfg.topic)
        if cfg.input == "pose":
            self.input = InputStream(self, PoseStamped, "/ship/pose", self.on_pose_bytes, qos, raw=True,
                                     live=not sim_time, max_rate=max_rate, report=self.publish_reports)
        else:
            self.input = InputStream(self, Imu, "/ship/imu", self.on_imu_bytes, qos, raw=True,
                                     live=not sim_time, max_rate=max_rate, report=self.publish_reports)
        steady = RosClock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(DIAGNOSTICS_PERIOD, guarded_callback(self, "status", self.publish_status,
                                                               kind="timer"), clock=steady)
        self._last_problem_wall = 0.0
        #: (sample returned?, (name, level) of the problems) of the core's last answer: a change is
        #: reported at once (e.g. the core warming up: no sample, WARN; then samples, OK).
        self._last_answer: tuple[bool, tuple[tuple[str, int], ...]] | None = None
        self.stamp_rejected = 0
        #: The header.frame_id the input must carry ("" = any): an MRU's pose must be in the
        #: seakeeping frame; IMU drivers name their own link, and imu.frame states its axes.
        self.expected_frame = get_str(params, "input.frame_id",
                                      "seakeeping" if cfg.input == "pose" else "")
        #: Why the latest message was dropped before the core (its header.frame_id, or a quantity
        #: its IMU does not provide), until a message passes: in every status meanwhile.
        self.message_problem: Health | None = None
        #: The latest refused sample's diagnostic, until a periodic status has carried it.
        self.unreported: Health | None = None
        #: Called with (header stamp, sample) before each sample is published: a compensator
        #: composed into this process (``tow_compensation.composed_node``) takes it from here.
        self.sample_sinks: list[Callable[[Any, SheaveSample], None]] = []
        self.get_logger().info(
            f"imu_to_sheave: input {cfg.input} ({self.input.topic_name}, "
            f"{'best effort' if qos.reliability == ReliabilityPolicy.BEST_EFFORT else 'reliable'}), "
            f"imu.frame {cfg.imu_frame}, sheave.offset {cfg.offset}"
        )

    def on_pose_bytes(self, data: bytes) -> None:
        try:
            f = decode_pose_stamped(data)
        except CdrError as exc:  # not XCDR1: rclpy's deserializer reads any encapsulation
            msg = self._deserialize(data, PoseStamped, exc)
            if msg is not None:
                self.on_pose(msg)
            return
        self._take_pose(Time(sec=f.sec, nanosec=f.nanosec), f.position, f.orientation,
                        self._frame_of(data))

    def on_imu_bytes(self, data: bytes) -> None:
        try:
            f = decode_imu(data)
        except CdrError as exc:
            msg = self._deserialize(data, Imu, exc)
            if msg is not None:
                self.on_imu(msg)
            return
        self._take_imu(Time(sec=f.sec, nanosec=f.nanosec), f.orientation, f.angular_velocity,
                       f.linear_acceleration, self._frame_of(data), f.covariance0)

    def _deserialize(self, data: bytes, msg_type: type, why: CdrError) -> Any:
        """rclpy's reading of ``data``, or None (and an ERROR on /diagnostics) if it has none."""
        msg, bad = deserialize_fallback(data, msg_type, why, self.core.config.topic)
        if bad is not None:
            self._forward(Time(), None, [bad])
        return msg

    def on_pose(self, msg: PoseStamped) -> None:
        p, o = msg.pose.position, msg.pose.orientation
        self._take_pose(msg.header.stamp, (p.x, p.y, p.z), (o.x, o.y, o.z, o.w), msg.header.frame_id)

    def on_imu(self, msg: Imu) -> None:
        o, w, a = msg.orientation, msg.angular_velocity, msg.linear_acceleration
        covariance0 = (float(msg.orientation_covariance[0]), float(msg.angular_velocity_covariance[0]),
                       float(msg.linear_acceleration_covariance[0]))
        self._take_imu(msg.header.stamp, (o.x, o.y, o.z, o.w), (w.x, w.y, w.z), (a.x, a.y, a.z),
                       msg.header.frame_id, covariance0)

    def _far(self, stamp: Time) -> float | None:
        """The stamp in s, or None (reported) if it is too far from the node's clock."""
        t = stamp_to_seconds(stamp)
        far = self.stamps.check(self.core.config.topic, t)
        if far is None:
            return t
        self.stamp_rejected += 1
        self.input.counter.rejected()
        self.unreported = far  # in the next status for sure, even if the rate limit holds it now
        self._forward(stamp, None, [far])
        return None

    def _frame_of(self, data: bytes) -> str:
        """The sample's header.frame_id, read only when a frame is required (latency path)."""
        return header_frame_id(data) if self.expected_frame else ""

    def _wrong_frame(self, stamp: Time, frame_id: str) -> bool:
        """True (and an ERROR naming the field, the frame and the key) if ``frame_id`` is not
        the expected input frame; the sample is then dropped before the core."""
        want = self.expected_frame
        if not want or frame_id == want:
            self.message_problem = None
            return False
        topic = self.core.config.topic
        return self._refuse(stamp, [Health(
            health_name(topic), Level.ERROR,
            f"{topic}: refused header.frame_id {frame_id!r}; the input must be in {want!r} "
            "(input.frame_id; '' accepts any frame); sample dropped",
            {"topic": topic, "field": "header.frame_id", "value": frame_id, "expected": want})])

    def _refuse(self, stamp: Time, problems: list[Health]) -> bool:
        """Drop a sample before the core for ``problems`` (ERRORs about the message itself); the
        first stays in every status until a sample passes. True."""
        self.message_problem = problems[0]
        self.input.counter.rejected()
        self._forward(stamp, None, problems)
        return True

    def _take_pose(self, stamp: Time, position: tuple[float, ...], orientation: tuple[float, ...],
                   frame_id: str) -> None:
        if self._wrong_frame(stamp, frame_id):
            return
        t = self._far(stamp)
        if t is None:
            return
        if (frozen := self.frozen.check(t, (*position, *orientation))) is not None:
            self._refuse(stamp, [frozen])
            return
        out, bad = self.core.on_pose(t, position, orientation)
        self._forward(stamp, out, bad)

    def _take_imu(
        self, stamp: Time, orientation: tuple[float, ...], angular_velocity: tuple[float, ...],
        linear_acceleration: tuple[float, ...], frame_id: str,
        covariance0: tuple[float, float, float] = (0.0, 0.0, 0.0),
    ) -> None:
        """``covariance0``: element 0 of the three covariances (-1: not provided, REP-145)."""
        if self._wrong_frame(stamp, frame_id):
            return
        if -1.0 in covariance0:
            self._refuse(stamp, check_imu_provided(self.core.config.topic, covariance0))
            return
        t = self._far(stamp)
        if t is None:
            return
        frozen = self.frozen.check(t, (*orientation, *angular_velocity, *linear_acceleration))
        if frozen is not None:
            self._refuse(stamp, [frozen])
            return
        out, bad = self.core.on_imu(t, orientation, angular_velocity, linear_acceleration)
        self._forward(stamp, out, bad)

    def _forward(self, stamp: Time, out: SheaveSample | None, bad: list[Health]) -> None:
        if out is not None:
            for sink in self.sample_sinks:  # first: the setpoint does not wait for these publishes
                sink(stamp, out)
            for pub, vec in ((self.pub_disp, out.displacement), (self.pub_vel, out.velocity)):
                x, y, z = (float(c) for c in vec)
                pub.publish(encode_vector3_stamped(stamp.sec, stamp.nanosec, "seakeeping", (x, y, z)))
        answer = (out is not None, tuple((h.name, int(h.level)) for h in bad) if bad else ())
        changed = answer != self._last_answer
        if not (changed or bad):
            return
        now = time.monotonic()
        if now - self._last_problem_wall < MIN_PROBLEM_INTERVAL:
            return  # (a change held back here is in the next 1 s status at the latest)
        self._last_problem_wall = now
        self._last_answer = answer
        if changed:  # the core's state changed: its full status now, the sample's problems first
            names = {h.name for h in bad}
            bad = [*bad, *(h for h in self.core.poll(self.clock_seconds()) if h.name not in names)]
        self.pub_diag.publish(diagnostic_array(self, bad))

    def clock_seconds(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def publish_reports(self, items: list[Health]) -> None:
        """Publish ``items`` at once (e.g. the input counter's WARN when a burst starts)."""
        self.pub_diag.publish(diagnostic_array(self, items))

    def publish_status(self) -> None:
        status = [*self.core.poll(self.clock_seconds()), *self.input.statuses()]
        for extra in (self.unreported, self.message_problem):  # refused since the last status
            if extra is not None:
                status = [extra, *(h for h in status if h.name != extra.name)]
        self.unreported = None
        self.pub_diag.publish(diagnostic_array(self, status))


def main(argv: Sequence[str] | None = None) -> int:
    """Run the node: ``tow node imu_to_sheave [--ros-args ...]``."""
    return run_node(ImuToSheaveNode, argv)
