"""Benchmark: latency /ship/imu -> /winch/setpoint across processes, and the graph's speed.

Part 1 (latency, issue 6 target: p99 under 2 ms): this process publishes ``/ship/imu`` at 100 Hz
on wall time; ``imu_to_sheave`` (``input:=imu``) and ``simplified_sheave`` run as separate
processes, exactly as ``tow launch --live`` starts them. Every setpoint carries the stamp of the
IMU sample that caused it, so the latency is the wall time from publishing that sample to
receiving its setpoint here: three DDS hops and two nodes' processing.

Part 2 (real-time factor, target: a 60 s scenario through the graph in under 60 s of wall time):
``tow launch preliminary --method rigorous_sheave --duration 60`` end to end, start-up included.

Run: ``.venv/bin/python benchmarks/bench_graph_latency.py [--samples 3000] [--skip-graph]``.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time

import numpy as np

from tow_compensation.middleware import DomainLease, apply_host_only
from tow_compensation.process_group import ProcessGroup


def measure_latency(samples: int, log_dir: str) -> np.ndarray:
    """Latencies (s) of ``samples`` IMU messages to their setpoints."""
    from pathlib import Path

    lease = DomainLease()
    env = dict(os.environ)
    apply_host_only(env)
    env["ROS_DOMAIN_ID"] = str(lease.domain)
    os.environ["ROS_DOMAIN_ID"] = str(lease.domain)
    group = ProcessGroup(Path(log_dir), env)
    base = [sys.executable, "-m", "tow_compensation.cli", "node"]
    group.start("imu_to_sheave", [*base, "imu_to_sheave", "--ros-args", "-p", "scenario:=preliminary",
                                  "-p", "input:=imu"])
    group.start("simplified_sheave",
                [*base, "simplified_sheave", "--ros-args", "-p", "scenario:=preliminary"])
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import Imu, JointState

    from tow_compensation.node_runtime import STREAM_QOS

    rclpy.init(domain_id=lease.domain)
    node = rclpy.create_node("latency_probe")
    sent: dict[int, float] = {}
    lat: list[float] = []

    def on_setpoint(msg: JointState) -> None:
        now = time.perf_counter()
        # The nodes carry stamps as float seconds, exact to ~0.2 us at epoch times: match in us.
        key = round((msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec) / 1000)
        if key in sent:
            lat.append(now - sent.pop(key))

    pub = node.create_publisher(Imu, "/ship/imu", STREAM_QOS)
    node.create_subscription(JointState, "/winch/setpoint", on_setpoint, STREAM_QOS)
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    try:
        deadline = time.monotonic() + 30
        while node.count_subscribers("/ship/imu") < 1 or node.count_publishers("/winch/setpoint") < 1:
            ex.spin_once(timeout_sec=0.1)
            if time.monotonic() > deadline or group.failed():
                raise RuntimeError("nodes did not come up; see " + log_dir)
        msg = Imu()
        msg.header.frame_id = "base_link"
        msg.orientation.w = 1.0
        msg.linear_acceleration.z = 9.81
        period = 0.01
        next_t = time.perf_counter()
        warmup = 200
        for i in range(samples + warmup):
            next_t += period
            while (wait := next_t - time.perf_counter()) > 0:
                ex.spin_once(timeout_sec=wait)
            stamp = node.get_clock().now()
            msg.header.stamp = stamp.to_msg()
            msg.linear_acceleration.z = 9.81 + 0.5 * np.sin(2 * np.pi * 0.1 * i * period)
            if i >= warmup:
                sent[round(stamp.nanoseconds / 1000)] = time.perf_counter()
            pub.publish(msg)
        end = time.monotonic() + 1.0
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.05)
    finally:
        node.destroy_node()
        rclpy.shutdown()
        group.stop_all()
        lease.close()
    if len(lat) < 0.9 * samples:
        print(f"warning: only {len(lat)} of {samples} setpoints matched their IMU sample", file=sys.stderr)
    return np.asarray(lat)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=3000)
    parser.add_argument("--skip-graph", action="store_true")
    args = parser.parse_args()
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        lat = measure_latency(args.samples, tmp) * 1e3
    print("latency /ship/imu -> /winch/setpoint (imu_to_sheave + simplified_sheave, 2 processes, 100 Hz)")
    print(f"  samples {lat.size}   median {np.median(lat):.3f} ms   p99 {np.percentile(lat, 99):.3f} ms"
          f"   max {lat.max():.3f} ms   target p99 < 2 ms")
    if args.skip_graph:
        return
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        proc = subprocess.run(
            [sys.executable, "-m", "tow_compensation.cli", "launch", "preliminary", "--method",
             "rigorous_sheave", "--duration", "60", "--record", f"{tmp}/run"],
            capture_output=True, text=True,
        )
        wall = time.perf_counter() - start
    if proc.returncode != 0:
        print(proc.stderr[-2000:], file=sys.stderr)
        raise SystemExit("graph run failed")
    print("graph run: tow launch preliminary --method rigorous_sheave --duration 60 (start-up included)")
    print(f"  60 s simulated in {wall:.1f} s wall: real-time factor {60.0 / wall:.2f}   target > 1.0")


if __name__ == "__main__":
    main()
