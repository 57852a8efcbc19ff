"""ROS tests of the recorder node in a subprocess: SIGTERM leaves a complete bag, SIGKILL a
readable one, and the rolling ellipse appears on /diagnostics."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from rosbags.highlevel import AnyReader
from sensor_msgs.msg import JointState

from ros_harness import ProbeNode
from tow_analysis.bag_reader import read_recording
from tow_common.node_runtime import STREAM_QOS, seconds_to_stamp

pytestmark = pytest.mark.ros


def start_recorder(out: Path, *topics: str, method: str = "rigorous_sheave") -> subprocess.Popen:
    cmd = [sys.executable, "-m", "tow_bringup.cli", "node", "recorder", "--ros-args",
           "-p", f"output:={out}", "-p", f"method:={method}", "-p", "scenario_name:=unit",
           "-p", "window_s:=30.0"]
    if topics:
        cmd += ["-p", "topics:=[" + ",".join(f"'{t}'" for t in topics) + "]"]
    return subprocess.Popen(cmd, env=dict(os.environ), stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT)


class Publisher(ProbeNode):
    def __init__(self) -> None:
        super().__init__("recorder_probe")
        self.pose = self.node.create_publisher(PoseStamped, "/towfish/pose", STREAM_QOS)
        self.winch = self.node.create_publisher(JointState, "/winch/state", STREAM_QOS)
        self.diags: list[DiagnosticArray] = []
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self.diags.append, 10)


    def send(self, i: int) -> None:
        t = 0.01 * i
        msg = PoseStamped()
        msg.header.stamp = seconds_to_stamp(t)
        msg.header.frame_id = "seakeeping"
        msg.pose.position.x = math.sin(t)
        msg.pose.position.z = 0.5 * math.sin(t + 1.0)
        self.pose.publish(msg)
        js = JointState()
        js.header.stamp = seconds_to_stamp(t)
        js.name = ["winch"]
        js.position = [0.1 * t]
        self.winch.publish(js)


def wait_connected(pub: Publisher) -> None:
    ok = pub.spin_until(lambda: pub.pose.get_subscription_count() > 0
                        and pub.winch.get_subscription_count() > 0, 20.0)
    assert ok, "recorder never subscribed"
    # the writer side may see the match before the reader side has matched the writer; DDS
    # drops what is sent in between, so give discovery a moment to settle both ways
    pub.spin_until(lambda: False, 1.0)


def stop(proc: subprocess.Popen, sig: int) -> str:
    proc.send_signal(sig)
    try:
        out, _ = proc.communicate(timeout=15)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate()
    return out.decode(errors="replace")


def test_sigterm_leaves_complete_bag_with_every_message(ros_domain: int, tmp_path: Path) -> None:
    out = tmp_path / "run_rigorous_sheave"
    proc = start_recorder(out, "/towfish/pose", "/winch/state")
    pub = Publisher()
    try:
        wait_connected(pub)
        [info] = pub.node.get_publishers_info_by_topic("/towfish/pose")
        pose_hash = str(info.topic_type_hash)
        n = 300
        for i in range(n):
            pub.send(i)
            pub.executor.spin_once(timeout_sec=0.002)
        # the rolling ellipse is published once a second from the recorded poses
        got = pub.spin_until(
            lambda: any(s.name.endswith("towfish_ellipse") and s.level == b"\x00"
                        for d in pub.diags for s in d.status), 10.0)
        assert got, "no rolling ellipse on /diagnostics"
    finally:
        pub.close()
    log = stop(proc, signal.SIGTERM)
    assert proc.returncode == 0, log
    with AnyReader([out]) as reader:  # rosbags needs a properly closed file
        counts = {c.topic: c.msgcount for c in reader.connections}
        assert counts == {"/towfish/pose": n, "/winch/state": n, "/tow/run_info": 1}
        msgs = [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages()
                if c.topic == "/towfish/pose"]
    assert msgs[-1].pose.position.x == pytest.approx(math.sin(0.01 * (n - 1)))
    rec = read_recording(out)
    assert rec.complete and not rec.problems and not rec.damage
    assert rec.labels == {"method": "rigorous_sheave", "scenario": "unit"}
    assert len(rec.series["towfish"]) == n
    # as rosbag2 Jazzy writes it: the publisher's offered QoS, the graph's type hash, jazzy
    meta = yaml.safe_load((out / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["ros_distro"] == "jazzy"
    entry = next(e["topic_metadata"] for e in meta["topics_with_message_count"]
                 if e["topic_metadata"]["name"] == "/towfish/pose")
    [offered] = entry["offered_qos_profiles"]  # one publisher: the probe's STREAM_QOS
    assert offered["reliability"] == "reliable" and offered["durability"] == "transient_local"
    assert offered["history"] == "unknown" and offered["depth"] == 0  # as the middleware reports it
    assert offered["deadline"] == {"sec": 9223372036, "nsec": 854775807}
    assert entry["type_description_hash"] == pose_hash


def test_sigkill_loses_at_most_the_last_second(ros_domain: int, tmp_path: Path) -> None:
    out = tmp_path / "killed"
    proc = start_recorder(out)  # all docs/design.md topics
    pub = Publisher()
    try:
        wait_connected(pub)
        n = 200
        for i in range(n):
            pub.send(i)
            pub.executor.spin_once(timeout_sec=0.002)
        pub.spin_until(lambda: False, 2.5)  # > 2 flush periods
    finally:
        pub.close()
    stop(proc, signal.SIGKILL)
    rec = read_recording(out)
    assert not rec.complete
    assert any("truncated" in p for p in rec.problems)
    assert rec.topics["/towfish/pose"].count == n
    assert rec.topics["/winch/state"].count == n
    assert rec.method == "rigorous_sheave"


def test_existing_output_is_refused(ros_domain: int, tmp_path: Path) -> None:
    out = tmp_path / "exists"
    out.mkdir()
    (out / "exists.mcap").write_bytes(b"")
    proc = start_recorder(out)
    log, _ = proc.communicate(timeout=30)
    assert proc.returncode == 2
    assert b"already exists" in log


def test_tow_bag_record_cli_with_ctrl_c(ros_domain: int, tmp_path: Path) -> None:
    out = tmp_path / "cli_run"
    proc = subprocess.Popen(
        [sys.executable, "-m", "tow_bringup.cli", "bag", "record", "-o", str(out),
         "/towfish/pose", "/winch/state", "--method", "simplified_waterline",
         "--scenario", "flume_46cm"],
        env=dict(os.environ), stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    pub = Publisher()
    try:
        wait_connected(pub)
        for i in range(50):
            pub.send(i)
            pub.executor.spin_once(timeout_sec=0.002)
        pub.spin_until(lambda: False, 0.5)
    finally:
        pub.close()
    log = stop(proc, signal.SIGINT)
    assert proc.returncode == 0, log
    rec = read_recording(out)
    assert rec.complete
    assert rec.labels == {"method": "simplified_waterline", "scenario": "flume_46cm"}
    assert {t: s.count for t, s in rec.topics.items()} == {
        "/towfish/pose": 50, "/winch/state": 50, "/tow/run_info": 1}


def test_a_live_recorder_records_a_best_effort_sensor_driver(ros_domain: int, tmp_path: Path) -> None:
    """Ship drivers publish with sensor-data QoS (best effort): a live recording must hold them."""
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import Imu

    out = tmp_path / "live"
    proc = start_recorder(out, "/ship/imu")
    probe = ProbeNode("imu_driver")
    try:
        imu = probe.node.create_publisher(Imu, "/ship/imu", qos_profile_sensor_data)
        assert probe.spin_until(lambda: probe.node.count_subscribers("/ship/imu") >= 1, 30.0), proc.poll()
        probe.spin_until(lambda: False, 0.5)  # let the match settle on both sides
        for i in range(100):
            msg = Imu()
            msg.header.stamp = seconds_to_stamp(1.0 + 0.01 * i)
            msg.orientation.w = 1.0
            imu.publish(msg)
            probe.executor.spin_once(timeout_sec=0.005)
        probe.spin_until(lambda: False, 1.5)
    finally:
        probe.close()
    log = stop(proc, signal.SIGTERM)
    assert proc.returncode == 0, log
    rec = read_recording(out)
    assert rec.topics["/ship/imu"].count >= 90, log  # best effort on one host: a few may drop


def test_run_info_is_latched_on_the_graph_and_topics_without_publishers_stay_out(
        ros_domain: int, tmp_path: Path) -> None:
    """A recorder started before the probe subscribes still hands it /tow/run_info (transient
    local), and a requested topic nobody publishes is not in the bag (as with ros2 bag record)."""
    import json

    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import String

    out = tmp_path / "latched"
    proc = start_recorder(out, "/towfish/pose", "/ship/imu", method="none")
    probe = ProbeNode("run_info_probe")
    got: list[str] = []
    try:
        qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
        probe.node.create_subscription(String, "/tow/run_info", lambda m: got.append(m.data), qos)
        assert probe.spin_until(lambda: bool(got), 30.0), proc.poll()
        pose = probe.node.create_publisher(PoseStamped, "/towfish/pose", STREAM_QOS)
        assert probe.spin_until(lambda: pose.get_subscription_count() > 0, 20.0)
        probe.spin_until(lambda: False, 1.5)  # > one flush: the topic is admitted with its publisher
    finally:
        probe.close()
    log = stop(proc, signal.SIGTERM)
    assert proc.returncode == 0, log
    assert json.loads(got[0]) == {"method": "none", "scenario": "unit"}
    rec = read_recording(out)
    assert "/towfish/pose" in rec.topics and rec.topics["/towfish/pose"].count == 0
    assert rec.topics["/towfish/pose"].offered_qos  # admitted once its publisher was seen
    assert "/ship/imu" not in rec.topics  # requested, never published


def test_a_hole_in_a_live_stream_is_reported_by_the_recorder(ros_domain: int, tmp_path: Path) -> None:
    """Live, nothing can slow the sensors down: what the recording lacks is said on /diagnostics
    (status ``continuity``) as it happens, naming the topic and the time missing. A live
    recorder publishes no ``/recorder/progress`` (only a simulated graph waits for it)."""
    out = tmp_path / "holes"
    proc = start_recorder(out, "/towfish/pose", "/winch/state")
    pub = Publisher()
    try:
        wait_connected(pub)
        for i in [*range(150), *range(400, 550)]:  # 2.5 s of both streams missing after 1.49 s
            pub.send(i)
            pub.executor.spin_once(timeout_sec=0.002)

        def hole() -> str | None:
            for d in pub.diags:
                for s in d.status:
                    if s.name == "recorder: continuity" and s.level == b"\x01":
                        return s.message
            return None

        assert pub.spin_until(lambda: hole() is not None, 10.0), "no continuity WARN"
        message = hole() or ""
        assert "/towfish/pose: 2.50 s missing" in message and "after header.stamp 1.490 s" in message
        assert "/winch/state: 2.50 s missing" in message
        assert pub.node.count_publishers("/recorder/progress") == 0
    finally:
        pub.close()
    log = stop(proc, signal.SIGTERM)
    assert proc.returncode == 0, log
