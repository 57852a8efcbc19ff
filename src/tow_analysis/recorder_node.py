"""Node ``recorder``: record topics to a rosbag2 (MCAP) folder and publish the rolling ellipse.

Parameters: ``output`` (bag folder to create, default ``recording_<UTC time>``), ``topics``
(string list, default every topic of docs/design.md; other topics get their type from the
graph once they appear), ``method`` and ``scenario_name`` (run labels stored in
``metadata.yaml`` ``custom_data`` as ``tow.method``/``tow.scenario``), ``window_s`` (rolling
ellipse window, default 60 s), ``flush_period_s`` (default 1 s).

Subscriptions are ``raw=True``: the CDR bytes go straight into the bag (no deserialisation), with
the wall-clock receive time as the bag timestamp (rosbag2's default; header stamps keep the
simulated time). A steady-clock timer flushes every ``flush_period_s`` and publishes the rolling
95 % ellipse area of ``/towfish/pose`` x, z on ``/diagnostics`` (computed on a worker thread,
:class:`tow_analysis.rolling_ellipse.EllipseWorker`, so that it never holds the subscriptions
up); on Ctrl-C or SIGTERM the bag is closed properly. The writing logic is
:class:`tow_analysis.bag_writer.BagWriter`.

Losses are reported, not left to the report: status ``continuity`` names every hole in a written
stream's ``header.stamp`` (:class:`tow_analysis.stream_continuity.StampGaps`) and every sample the
middleware says was lost (the subscriptions' ``message_lost`` QoS event). In simulated time the
recorder also publishes ``/recorder/progress`` (``rosgraph_msgs/Clock``: the newest
``/towfish/pose`` stamp it has written), which tow_sim's lockstep waits for, so a recorder that is
held up holds the simulation up instead of losing what its queues cannot keep.

Fault injection (tests): environment variable ``TOW_RECORDER_STALL=AT_S,STALL_S`` makes the write
path sleep ``STALL_S`` wall seconds once, at the first ``/towfish/pose`` stamped ``>= AT_S``.
"""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock as ClockMsg
from std_msgs.msg import String

from tow_analysis.bag_conventions import (
    DESIGN_TOPICS,
    RUN_INFO_TOPIC,
    normalise_type,
    run_info_text,
    typestore,
)
from tow_analysis.bag_qos import profile_from_rclpy
from tow_analysis.bag_writer import BagWriter
from tow_analysis.errors import RecorderError
from tow_analysis.rolling_ellipse import EllipseWorker, RollingEllipse, pose_xz_from_cdr
from tow_analysis.rolling_ellipse import warm_up as warm_up_ellipse
from tow_analysis.stream_continuity import ProgressReport, StampGaps, continuity_health
from tow_common.health import Health, Level
from tow_common.node_runtime import (
    LIVE_SENSOR_QOS,
    RECORDER_PROGRESS_QOS,
    RECORDER_PROGRESS_TOPIC,
    SENSOR_TOPICS,
    STREAM_QOS,
    diagnostic_array,
    message_class,
    node_options,
    run_node,
    seconds_to_stamp,
    stopping,
)
from tow_common.ros_cdr import header_stamp

#: Deep reliable queue: the recorder must not drop messages under a burst.
RECORD_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                        history=HistoryPolicy.KEEP_LAST)

#: ``/tow/run_info``: latched, so a recorder started later still gets it.
RUN_INFO_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.TRANSIENT_LOCAL,
                          history=HistoryPolicy.KEEP_LAST)


#: The message types whose CDR starts with a ``std_msgs/Header``: their stamps are checked for gaps.
STAMPED_TYPES = frozenset({
    "geometry_msgs/msg/PoseStamped", "geometry_msgs/msg/Vector3Stamped", "sensor_msgs/msg/Imu",
    "sensor_msgs/msg/JointState", "visualization_msgs/msg/Marker",
})
#: Topics with a header that are not one stream (every node publishes /diagnostics).
UNCHECKED_TOPICS = frozenset({"/diagnostics"})
#: Environment variable of the fault injection (module docstring).
STALL_ENV = "TOW_RECORDER_STALL"


def warm_up() -> None:
    """Compile or load every numba kernel of the rolling ellipse (:func:`rolling_ellipse.warm_up`)."""
    warm_up_ellipse()


def stall_from_env(value: str | None) -> tuple[float, float] | None:
    """``(at_s, stall_s)`` of ``TOW_RECORDER_STALL=AT_S,STALL_S``; None when unset."""
    if not value:
        return None
    try:
        at, stall = (float(v) for v in value.split(","))
    except ValueError as exc:
        raise RecorderError(f"{STALL_ENV}={value!r}: expected AT_S,STALL_S (two numbers, s)") from exc
    return at, stall



class RecorderNode(Node):
    """Thin wrapper around :class:`BagWriter` and :class:`RollingEllipse`."""

    def __init__(self) -> None:
        super().__init__("recorder", **node_options())
        p = {name: prm.value for name, prm in self.get_parameters_by_prefix("").items()}
        output = p.get("output") or time.strftime("recording_%Y%m%d_%H%M%S", time.gmtime())
        requested = p.get("topics") or list(DESIGN_TOPICS)
        if isinstance(requested, str):  # "-p topics:=/a,/b" arrives as one string
            requested = [t.strip() for t in requested.split(",") if t.strip()]
        # /tow/run_info is ours: the writer puts it into the bag, we publish it (below)
        topics = [t for t in dict.fromkeys(requested) if t != RUN_INFO_TOPIC]
        labels = {"method": str(p.get("method") or ""),
                  "scenario": str(p.get("scenario_name") or p.get("scenario") or "")}
        # what the report excludes (tow launch): the interval asked for, the motion's fade-in
        asked = {"settle_s": p.get("settle_s"), "build_up_s": p.get("build_up_s")}
        labels.update({k: str(v) for k, v in asked.items() if v not in (None, "")})
        self.writer = BagWriter(Path(str(output)), labels=labels,
                                flush_period_s=float(p.get("flush_period_s", 1.0)))
        self.ellipse = RollingEllipse(window_s=float(p.get("window_s", 60.0)))
        self.ellipse_worker = EllipseWorker(self.ellipse)
        self.gaps: dict[str, StampGaps] = {}  # stamped topic -> its holes
        self.lost: dict[str, int] = {}  # topic -> samples the middleware reports lost
        self.progress = ProgressReport()
        self.stall = stall_from_env(os.environ.get(STALL_ENV))
        self.pending = [t for t in topics if t not in DESIGN_TOPICS]
        self.bad_messages = 0
        self.subs: list[tuple[Any, str, bool]] = []
        self.types: dict[str, str] = {}  # subscribed topic -> type (in the bag once published)
        self.sim_time = bool(self.get_parameter("use_sim_time").value)
        warm_up()  # load the compiled ellipse kernels now, not in the first timer callback
        for topic in topics:
            if topic in DESIGN_TOPICS:
                self.subscribe(topic, DESIGN_TOPICS[topic])
        self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.pub_info = self.create_publisher(String, RUN_INFO_TOPIC, RUN_INFO_QOS)
        # what a lockstep sim waits for (tow_sim.lockstep.RecorderGate); none live
        self.pub_progress = (self.create_publisher(ClockMsg, RECORDER_PROGRESS_TOPIC,
                                                   RECORDER_PROGRESS_QOS)
                             if self.sim_time else None)
        labelled = {k: v for k, v in labels.items() if v}
        if labelled:
            self.pub_info.publish(String(data=run_info_text(labelled)))
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(self.writer.flush_period_s, self.on_timer, clock=steady)
        self.get_logger().info(f"recording {len(topics)} topics to {self.writer.path}")

    def subscribe(self, topic: str, msgtype: str) -> None:
        """Subscribe to ``topic`` (raw CDR); it enters the bag with its publishers (:meth:`admit`)."""
        if normalise_type(msgtype) not in typestore().types:  # the writer needs its definition
            raise RecorderError(f"message type {msgtype} is unknown to the ROS 2 Jazzy type store",
                                source=str(self.writer.path), topic=topic)
        self.types[topic] = msgtype
        is_pose = topic == "/towfish/pose"
        # In a simulated-time graph the streams come from our transient-local publishers: ask for
        # their history too, so that a subscription matched late still records the first samples.
        ours = self.sim_time and topic in DESIGN_TOPICS and topic != "/diagnostics"
        # Live, the ship's sensor drivers mostly publish best effort (sensor-data QoS), which a
        # reliable subscription never matches: record those streams best effort (it matches both).
        sensor = not self.sim_time and topic in SENSOR_TOPICS
        qos = STREAM_QOS if ours else LIVE_SENSOR_QOS if sensor else RECORD_QOS
        if normalise_type(msgtype) in STAMPED_TYPES and topic not in UNCHECKED_TOPICS:
            self.gaps[topic] = StampGaps()
        events = SubscriptionEventCallbacks(
            message_lost=lambda info, t=topic: self.on_lost(t, int(info.total_count_change)))
        sub = self.create_subscription(
            message_class(msgtype), topic,
            lambda data, t=topic, pose=is_pose: self.on_message(t, data, pose),
            qos, raw=True, event_callbacks=events,
        )
        self.subs.append((sub, topic, is_pose))

    def admit(self, topic: str, need_publisher: bool) -> bool:
        """Add ``topic`` to the bag with the QoS its publishers offer and the type hash the graph
        reports, as rosbag2 does; with ``need_publisher`` only once a publisher is seen. True
        when the topic is in the bag."""
        if topic in self.writer.topics:
            return True
        infos = self.get_publishers_info_by_topic(topic)
        if not infos and need_publisher:
            return False
        qos = [profile_from_rclpy(i.qos_profile) for i in infos]
        hashes = {str(i.topic_type_hash) for i in infos}
        type_hash = hashes.pop() if len(hashes) == 1 else None
        self.writer.add_topic(topic, self.types[topic], qos=qos,
                              type_hash=type_hash if type_hash and type_hash.startswith("RIHS01_")
                              else None)
        return True

    def on_lost(self, topic: str, count: int) -> None:
        """The middleware says ``count`` samples of ``topic`` were lost (QoS event)."""
        self.lost[topic] = self.lost.get(topic, 0) + count
        self._warn(f"{topic}: the middleware reports {count} sample(s) lost "
                   f"({self.lost[topic]} in all)")

    def _warn(self, text: str) -> None:
        """A WARN in the log; once stopping (the drain) on stderr only: rosout is gone then."""
        if stopping(self.context):
            print(f"[WARN] [recorder]: {text}", file=sys.stderr, flush=True)
        else:
            self.get_logger().warn(text)

    def on_message(self, topic: str, data: bytes, is_pose: bool) -> None:
        if topic not in self.writer.topics:
            self.admit(topic, need_publisher=False)
        self.writer.write(topic, time.time_ns(), data)
        gaps = self.gaps.get(topic)
        if gaps is not None:
            try:
                sec, nanosec = header_stamp(data)
            except ValueError:
                pass  # (bytes of another layout: the bag has them as they came)
            else:
                gap = gaps.add(sec + 1e-9 * nanosec)
                if gap is not None:
                    self._warn(f"{topic}: {gap.step:.2f} s hole in header.stamp after "
                               f"{gap.after:.3f} s (samples lost, or never sent)")
        if is_pose:
            try:
                t, x, z = pose_xz_from_cdr(data)
            except ValueError:
                self.bad_messages += 1
                return
            self.ellipse.add(t, x, z)
            if self.stall is not None and t >= self.stall[0]:
                self._stall(self.stall[1])
            if self.pub_progress is not None and self.progress.wrote(t):
                self.publish_progress()

    def _stall(self, seconds: float) -> None:
        """The fault injection: hold the executor thread ``seconds`` (once; a stop ends it)."""
        self.stall = None
        self._warn(f"{STALL_ENV}: stalling the write path for {seconds:g} s")
        end = time.monotonic() + seconds
        while time.monotonic() < end and not stopping(self.context):
            time.sleep(0.05)

    def publish_progress(self) -> None:
        """``/recorder/progress`` = the newest ``/towfish/pose`` stamp written."""
        if self.pub_progress is None:
            return
        try:
            self.pub_progress.publish(ClockMsg(clock=seconds_to_stamp(self.progress.take())))
        except Exception:
            if not stopping(self.context):
                raise

    def discover(self) -> None:
        """Subscribe to requested non-DESIGN topics once the graph shows their type."""
        if not self.pending:
            return
        known = dict(self.get_topic_names_and_types())
        for topic in list(self.pending):
            types = known.get(topic)
            if types:
                try:
                    self.subscribe(topic, types[0])
                    self.pending.remove(topic)
                except (RecorderError, ImportError, AttributeError) as exc:
                    self.get_logger().warn(f"cannot record {topic}: {exc}")
                    self.pending.remove(topic)

    def on_timer(self) -> None:
        self.writer.flush()
        if self.progress.due():
            self.publish_progress()
        self.discover()
        for topic in self.types:
            self.admit(topic, need_publisher=True)
        written = self.writer.counts()
        counts = {t: written.get(t, 0) for t in self.types}
        status = Health(
            "recording",
            Level.WARN if self.pending or self.bad_messages else Level.OK,
            f"{sum(counts.values())} messages to {self.writer.path}"
            + (f"; waiting for {', '.join(self.pending)}" if self.pending else "")
            + (f"; {self.bad_messages} unreadable /towfish/pose" if self.bad_messages else ""),
            {t: str(n) for t, n in counts.items()},
        )
        ellipse = self.ellipse_worker.poll()  # (computed on the worker: one period old)
        continuity = continuity_health(self.gaps, self.lost)
        msg = diagnostic_array(self, [ellipse, status, continuity])
        try:
            self.pub_diag.publish(msg)
        except Exception:
            if not stopping(self.context):
                raise
            # SIGTERM/Ctrl-C shut the context down while this callback ran: nothing to publish to

    def drain(self, budget_s: float = 2.0) -> int:
        """Write what DDS has delivered but the executor has not handed over yet (after a
        SIGTERM/Ctrl-C stopped spinning); returns the number of messages taken."""
        end = time.monotonic() + budget_s
        taken = 0
        for sub, topic, is_pose in self.subs:
            while time.monotonic() < end:
                try:
                    with sub.handle:
                        got = sub.handle.take_message(sub.msg_type, sub.raw)
                except Exception:
                    break
                if got is None:
                    break
                self.on_message(topic, got[0], is_pose)
                taken += 1
        return taken

    def destroy_node(self) -> None:
        try:
            self.ellipse_worker.close()
            self.drain()
        finally:
            self.writer.close()  # summary, footer and final metadata.yaml
        super().destroy_node()


def main(argv: Sequence[str] | None = None) -> int:
    """Run the recorder node (``tow node recorder --ros-args -p output:=PATH``)."""
    try:
        return run_node(RecorderNode, argv)
    except RecorderError as exc:
        print(f"tow recorder: {exc}", file=sys.stderr)
        return 2
