"""ROS: `tow node ship_motion` and `tow node imu_to_sheave` talk across processes (own domain)."""

from __future__ import annotations

import math
import time
from collections.abc import Iterator

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, Vector3Stamped
from rosgraph_msgs.msg import Clock

from ros_harness import ProbeNode, tow_node
from tow_common.node_runtime import STREAM_QOS, seconds_to_stamp, stamp_to_seconds
from tow_common.sheave_kinematics import displacement_from_rotation, rotation_from_quaternion

pytestmark = pytest.mark.ros

OFFSET = (-5.5, 0.0, 2.5)


class Probe(ProbeNode):
    def __init__(self) -> None:
        super().__init__("sheave_probe")
        self.poses: list[PoseStamped] = []
        self.disp: list[Vector3Stamped] = []
        self.vel: list[Vector3Stamped] = []
        self.diags: list[DiagnosticArray] = []
        self.node.create_subscription(PoseStamped, "/ship/pose", self.poses.append, STREAM_QOS)
        self.node.create_subscription(Vector3Stamped, "/sheave/displacement", self.disp.append, STREAM_QOS)
        self.node.create_subscription(Vector3Stamped, "/sheave/velocity", self.vel.append, STREAM_QOS)
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self.diags.append, 10)
        self.pub_clock = self.node.create_publisher(Clock, "/clock", STREAM_QOS)
        self.pub_pose = self.node.create_publisher(PoseStamped, "/ship/pose", STREAM_QOS)


    def statuses(self, name_part: str) -> list:
        return [s for d in self.diags for s in d.status if name_part in s.name]


@pytest.fixture
def probe(ros_domain: int) -> Iterator[Probe]:
    p = Probe()
    yield p
    p.close()


def _expected(pose: PoseStamped) -> np.ndarray:
    p, o = pose.pose.position, pose.pose.orientation
    R = rotation_from_quaternion([o.x, o.y, o.z, o.w])
    return displacement_from_rotation([p.x, p.y, p.z], R, OFFSET)


def test_ship_motion_and_imu_to_sheave_in_lockstep_sim_time(probe: Probe) -> None:
    common = ("scenario:=preliminary", "use_sim_time:=true")
    # ship_motion is the one /ship/pose publisher here: with the probe's (idle) one beside it,
    # imu_to_sheave refuses the topic (two publishers, InputStream)
    probe.node.destroy_publisher(probe.pub_pose)
    with tow_node("ship_motion", *common) as sm, tow_node("imu_to_sheave", *common) as its:
        node = probe.node
        up = probe.spin_until(
            lambda: node.count_subscribers("/clock") >= 3
            and node.count_subscribers("/ship/pose") >= 2
            and node.count_publishers("/ship/pose") == 1
            and node.count_publishers("/sheave/displacement") >= 1,
            30.0,
        )
        assert up, f"graph did not come up: ship_motion rc={sm.poll()}, imu_to_sheave rc={its.poll()}"
        # handshake: tick until the first output arrives (an early message can be lost while
        # discovery completes), then run 60 lockstep ticks on from there
        k0 = 0
        while not probe.disp and k0 < 200:
            probe.pub_clock.publish(Clock(clock=seconds_to_stamp(0.01 * k0)))
            probe.spin_until(lambda: len(probe.disp) >= 1, 0.1)
            k0 += 1
        assert probe.disp, "no /sheave/displacement during the handshake"
        probe.spin_until(lambda: False, 0.3)
        probe.poses.clear()
        probe.disp.clear()
        probe.vel.clear()
        ticks = 60
        for k in range(1, ticks + 1):  # lockstep like tow_sim: next tick after the output for this one
            probe.pub_clock.publish(Clock(clock=seconds_to_stamp(0.01 * (k0 + k))))
            got = probe.spin_until(lambda k=k: len(probe.disp) >= k and len(probe.vel) >= k, 5.0)
            assert got, f"no /sheave/displacement for tick {k0 + k}"
        probe.spin_until(lambda: False, 0.3)  # nothing extra may arrive
        # exactly one pose per 10 ms tick, stamped with the tick, and the sheave output with the same stamp
        assert [stamp_to_seconds(p.header.stamp) for p in probe.poses] == pytest.approx(
            [0.01 * (k0 + k) for k in range(1, ticks + 1)], abs=1e-9
        )
        assert len(probe.disp) == ticks
        for pose, disp in zip(probe.poses, probe.disp, strict=True):
            assert disp.header.stamp == pose.header.stamp and disp.header.frame_id == "seakeeping"
            got = np.array([disp.vector.x, disp.vector.y, disp.vector.z])
            np.testing.assert_allclose(got, _expected(pose), atol=1e-9)
        # Table 2 motion: any 0.6 s window of the sheave height spans at least 0.26 m
        assert np.ptp([d.vector.z for d in probe.disp]) > 0.2
        # the velocity is the derivative of the displacement (3-point backward difference)
        z = np.array([d.vector.z for d in probe.disp])
        vz = np.array([v.vector.z for v in probe.vel])
        np.testing.assert_allclose(vz[2:], (1.5 * z[2:] - 2 * z[1:-1] + 0.5 * z[:-2]) / 0.01, atol=1e-6)


def test_imu_to_sheave_reports_bad_and_stale_input(probe: Probe) -> None:
    # the stamps below count from one clock reading at the start, and the test takes seconds:
    # a wide stamp-offset tolerance (the offset check has tests of its own)
    with tow_node("imu_to_sheave", "scenario:=preliminary", "input.timeout:=0.5",
                  "input.max_stamp_offset:=30.0") as its:
        node = probe.node
        assert probe.spin_until(lambda: node.count_subscribers("/ship/pose") >= 1 and
                                node.count_publishers("/sheave/displacement") >= 1, 30.0), its.poll()

        def pose(stamp: float, z: float, w: float = 1.0) -> None:
            msg = PoseStamped()
            msg.header.stamp = seconds_to_stamp(stamp)
            msg.header.frame_id = "seakeeping"  # an MRU's pose (another frame is refused)
            msg.pose.position.z = z
            msg.pose.orientation.w = w
            probe.pub_pose.publish(msg)

        now = time.time()
        for i in range(100):  # the first message can be lost while discovery completes
            pose(now - 0.1 + 0.001 * i, 0.25)
            if probe.spin_until(lambda: len(probe.disp) >= 1, 0.1):
                break
        probe.spin_until(lambda: False, 0.2)
        probe.disp.clear()
        pose(now, 0.25)
        assert probe.spin_until(lambda: len(probe.disp) == 1, 5.0)
        pose(now + 0.01, math.nan)
        assert probe.spin_until(lambda: len(probe.disp) == 2, 5.0)
        held = probe.disp[-1].vector
        assert (held.x, held.y, held.z) == (0.0, 0.0, 0.25)  # held, never NaN
        named = lambda: any("pose.position.z" in s.message for s in probe.statuses("input"))  # noqa: E731
        assert probe.spin_until(named, 5.0)
        pose(now + 0.01, 0.3)  # duplicated stamp: dropped
        probe.spin_until(lambda: False, 0.4)
        assert len(probe.disp) == 2
        pose(now + 0.3, 0.3, w=3.0)  # not a unit quaternion: held
        assert probe.spin_until(lambda: len(probe.disp) == 3, 5.0)
        assert probe.disp[-1].vector.z == 0.25
        # bytes that neither the node's CDR reader nor rclpy can read: reported, the node goes on
        probe.spin_until(lambda: False, 0.3)  # past the 0.2 s between immediate problem reports
        probe.pub_pose.publish(b"\x00\x01\x00\x00" + bytes(6))
        undecodable = lambda: any("cannot be decoded" in s.message for s in probe.statuses("input"))  # noqa: E731
        assert probe.spin_until(undecodable, 5.0), [s.message for s in probe.statuses("input")]
        pose(now + 0.35, 0.3)
        assert probe.spin_until(lambda: len(probe.disp) == 4, 5.0), its.poll()
        assert probe.disp[-1].vector.z == pytest.approx(0.3, abs=1e-12)
        # no more input: STALE within the 1 s status period after the 0.5 s timeout
        assert probe.spin_until(lambda: any(s.level == bytes([3]) for s in probe.statuses("input")), 5.0)
        assert all(math.isfinite(d.vector.z) for d in probe.disp)
