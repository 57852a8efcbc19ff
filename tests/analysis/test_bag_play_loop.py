"""tow bag play --loop keeps the recording's own header time base on every pass."""

from __future__ import annotations

import itertools
import os
import subprocess
import sys
from pathlib import Path

from rosbags.rosbag2 import StoragePlugin, Writer

from ros_harness import ProbeNode
from tow_analysis.bag_conventions import typestore
from tow_analysis.synthetic_recording import pose_stamped_cdr


class _Listener(ProbeNode):
    def __init__(self) -> None:
        super().__init__("loop_listener")
        from geometry_msgs.msg import PoseStamped

        from tow_common.node_runtime import STREAM_QOS

        self.stamps: list[float] = []
        self.node.create_subscription(
            PoseStamped, "/ship/pose",
            lambda m: self.stamps.append(m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec),
            STREAM_QOS)


def test_loop_moves_header_stamps_on_in_their_own_base(ros_domain: int, tmp_path: Path) -> None:
    """Our recordings stamp headers in simulated time and log wall time (design section 8). The
    second pass of --loop stamped them with the log time (~1.8e9 s after 0..0.3 s): a time line
    jump of decades for every node downstream. Each pass now adds one pass to the recorded
    stamps."""
    bag = tmp_path / "sim_time_bag"
    with Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conn = writer.add_connection("/ship/pose", "geometry_msgs/msg/PoseStamped", typestore=typestore())
        for k in range(30):
            t = 0.01 * k
            writer.write(conn, 1_797_000_000_000_000_000 + round(t * 1e9),
                         pose_stamped_cdr(5.0 + t, "seakeeping", (0.0, 0.0, t)))
    listener = _Listener()
    player = subprocess.Popen(
        [sys.executable, "-m", "tow_bringup.cli", "bag", "play", str(bag), "--loop"],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=dict(os.environ))
    try:
        assert listener.spin_until(lambda: len(listener.stamps) >= 75, timeout=30), listener.stamps
    finally:
        player.terminate()
        player.wait(timeout=10)
        listener.close()
    stamps = listener.stamps
    assert all(b > a for a, b in itertools.pairwise(stamps)), stamps
    assert max(stamps) < 10.0, stamps  # 5 s + a few passes of 0.3 s, not a wall-clock epoch
    passes = [s for s in stamps if s >= 5.0 + 0.3 - 1e-6]
    assert passes and abs(passes[0] - 5.3) < 1e-6, passes[:3]  # pass 2 starts one pass on
