"""``tow bag play BAG [--rate R] [--loop] [--follow-clock] [--topics T ...]``: replay a rosbag2.

Plays the recording's messages with their original timing and publishes ``/clock`` (log time),
like ``ros2 bag play --clock``. ``--rate`` scales the speed, ``--loop`` starts again at the end
(each pass moves the recorded header stamps on by one pass, so time keeps increasing in the
stamps' own time base: the simulated time of our recordings, a sensor's clock). ``--follow-clock``
is the lockstep mode of a simulated-time graph (``tow launch`` with a ``motion.type: bag``
scenario): the player does not publish ``/clock``; it releases each message when ``/clock`` (from
tow_sim, starting at 0) reaches its time since the bag start, stamped with that time. Problems
found in the bag (missing topics, other rates, gaps, NaN samples) are printed as warnings before
playing; they are replayed as they are, and the graph's input guards deal with them.
``--restamp-now`` stamps each message with the wall time it is sent, so nodes on wall time (``tow
launch --live``) take the recording for a live ship. ``--remap /mru/imu:=/ship/imu`` publishes a
recorded topic under the name the graph reads (an IMU or MRU recorded under its driver's topic).

The bag is read as it is played (:meth:`tow_common.bag_replay.ReplayPlan.iter_messages`, one
message ahead, read again for each pass of ``--loop``): memory does not grow with its length.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Iterator, Sequence
from typing import Any

from tow_common.bag_replay import (
    BagError,
    BagMessage,
    PoseResampler,
    ReplayPlan,
    load_plan,
    restamp,
    shift_stamp,
)

#: The ship pose topic the lockstep player resamples to the graph's step, and its type.
SHIP_POSE = "/ship/pose"
POSE_TYPE = "geometry_msgs/msg/PoseStamped"


class _Player:
    def __init__(self, plan: ReplayPlan, args: argparse.Namespace):
        from rclpy.node import Node
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from rosbags.typesys import Stores, get_typestore
        from rosgraph_msgs.msg import Clock

        from tow_common.node_runtime import STREAM_QOS, message_class

        self.plan, self.args = plan, args
        self.node = Node("bag_player")
        self.typestore = get_typestore(Stores.ROS2_JAZZY)
        self.pubs = {}
        for topic, t in plan.types.items():
            if topic == "/clock":
                continue
            try:  # a type this ROS install lacks cannot be published: that topic alone is left out
                name = getattr(args, "remap_map", {}).get(topic, topic)
                self.pubs[topic] = self.node.create_publisher(message_class(t), name, STREAM_QOS)
            except ValueError as exc:
                print(f"tow bag play: warning: {plan.path}: {topic}: {exc}; not replayed",
                      file=sys.stderr)
        if plan.types and not self.pubs and set(plan.types) != {"/clock"}:
            raise BagError(f"{plan.path}: none of its topics can be published here")
        self.clock_pub = self.node.create_publisher(Clock, "/clock", 10)
        self.clock_type = Clock
        self.loop = 0
        #: This pass's messages, read from the bag as they are played, and the next one (None at
        #: the end of the pass): one message is held ahead, never the bag.
        self.stream: Iterator[BagMessage] = plan.iter_messages()
        self.pending: BagMessage | None = next(self.stream, None)
        n = plan.count
        mean_gap = (plan.duration - plan.first_t) / (n - 1) if n > 1 else 0.0
        self.loop_period = plan.duration + mean_gap  # time one pass of the bag takes, s
        #: Lockstep: one /ship/pose per /clock tick, recorded or interpolated (PoseResampler).
        self.resampler: PoseResampler | None = None
        if args.follow_clock and SHIP_POSE in self.pubs and plan.types.get(SHIP_POSE) == POSE_TYPE:
            self.resampler = PoseResampler(plan, SHIP_POSE, self.typestore)
        if args.follow_clock:
            qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
            self.node.create_subscription(Clock, "/clock", self._on_clock, qos)

    def _publish(self, msg: BagMessage, t: float, retime: bool) -> None:
        pub = self.pubs.get(msg.topic)
        if pub is None:
            return
        data = restamp(msg.data, msg.msgtype, t, self.typestore) if retime else msg.data
        pub.publish(data)

    def _advance_loop(self) -> bool:
        """Whether a message is due next (:attr:`pending`); at the end of a pass with ``--loop``
        the bag is read again from its start."""
        if self.pending is not None:
            return True
        if not self.args.loop or not self.plan.count:
            return False
        self.stream.close()
        self.stream = self.plan.iter_messages()
        self.pending = next(self.stream, None)
        self.loop += 1
        return self.pending is not None

    def _take(self) -> None:
        """Done with :attr:`pending`: read the next message."""
        self.pending = next(self.stream, None)

    def close(self) -> None:
        """Close the bag (the reader of the current pass)."""
        self.stream.close()

    def _on_clock(self, msg: Any) -> None:
        now = msg.clock.sec + 1e-9 * msg.clock.nanosec
        resampler = self.resampler
        pose_sent = False
        while self._advance_loop():
            m = self.pending
            assert m is not None
            t = m.t + self.loop * self.loop_period
            if t > now + 1e-6:
                break
            self._take()
            on_tick = abs(t - now) < 1e-4
            if resampler is not None and m.topic == resampler.topic:
                if abs(t - now) >= PoseResampler.ON_TICK_S:  # the tick's own pose is interpolated
                    continue
                pose_sent = True
            self._publish(m, now if on_tick else t, retime=True)
        else:
            print("tow bag play: end of recording", file=sys.stderr)
            raise SystemExit(0)
        if resampler is not None and not pose_sent:
            data = resampler.pose_at(now - self.loop * self.loop_period, now)
            pub = self.pubs.get(resampler.topic)
            if data is not None and pub is not None:
                pub.publish(data)

    def play_timed(self) -> None:
        import rclpy

        rate = self.args.rate
        start_wall = time.monotonic()
        has_clock = "/clock" in self.plan.types
        while rclpy.ok() and self._advance_loop():
            m = self.pending
            assert m is not None
            t = m.t + self.loop * self.loop_period
            delay = start_wall + t / rate - time.monotonic()
            if delay > 0:
                rclpy.spin_once(self.node, timeout_sec=delay)
                continue
            stamp = self.plan.start_ns * 1e-9 + t
            if not has_clock:
                clock = self.clock_type()
                sec, nanosec = divmod(round(stamp * 1e9), 1_000_000_000)
                clock.clock.sec, clock.clock.nanosec = int(sec), int(nanosec)
                self.clock_pub.publish(clock)
            if self.args.restamp_now:  # as if the ship were sending it now (live rehearsal)
                self._publish(m, time.time(), retime=True)
            elif self.loop > 0:  # the recording's own stamps (sample time), moved on by the passes
                pub = self.pubs.get(m.topic)
                if pub is not None:
                    pub.publish(shift_stamp(m.data, m.msgtype, self.loop * self.loop_period,
                                            self.typestore))
            else:
                self._publish(m, stamp, retime=False)
            self._take()


def parse_remaps(specs: Sequence[str], plan: ReplayPlan) -> tuple[dict[str, str], list[str]]:
    """``FROM:=TO`` remaps (as ``ros2 bag play --remap``) -> ({recorded topic: published topic},
    warnings). ValueError naming the spec for a malformed one, or when two topics of different
    types would be published on one name (that name could not have one publisher)."""
    remap: dict[str, str] = {}
    warnings: list[str] = []
    for spec in specs:
        src, sep, dst = spec.partition(":=")
        if not sep or not src.startswith("/") or not dst.startswith("/") or ":=" in dst:
            raise ValueError(f"--remap {spec!r}: expected /FROM:=/TO, e.g. /mru/imu:=/ship/imu")
        if src not in plan.types:
            warnings.append(f"--remap {spec}: {src} is not played (topics: "
                            f"{', '.join(sorted(plan.types)) or 'none'})")
        remap[src] = dst
    published: dict[str, str] = {}
    for topic, msgtype in plan.types.items():
        name = remap.get(topic, topic)
        if published.get(name, msgtype) != msgtype:
            raise ValueError(f"--remap: {name} would carry both {published[name]} and {msgtype}")
        published[name] = msgtype
    return remap, warnings


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``tow bag play``."""
    parser = argparse.ArgumentParser(prog="tow bag play", description=__doc__.splitlines()[0])
    parser.add_argument("bag", help="rosbag2 folder or .mcap file")
    parser.add_argument("--rate", type=float, default=1.0, help="playback speed factor (default 1)")
    parser.add_argument("--loop", action="store_true", help="start again at the end")
    parser.add_argument("--follow-clock", action="store_true",
                        help="release messages as /clock advances (lockstep simulated-time graph)")
    parser.add_argument("--topics", nargs="+", help="only these topics")
    parser.add_argument("--remap", nargs="+", default=[], metavar="FROM:=TO",
                        help="publish a recorded topic under another name, e.g. /mru/imu:=/ship/imu "
                             "(the graph reads /ship/imu and /ship/pose)")
    parser.add_argument("--restamp-now", action="store_true",
                        help="stamp headers with the wall time of publication, as a live ship would "
                             "(for nodes on wall time: tow launch --live)")
    args = parser.parse_args(argv)
    if not args.rate > 0:
        print(f"tow bag play: --rate must be positive, got {args.rate}", file=sys.stderr)
        return 2
    try:
        plan = load_plan(args.bag, args.topics, progress=lambda done, total: print(
            f"tow bag play: reading {args.bag}: {done} of {total} messages checked" if total >= done
            else f"tow bag play: reading {args.bag}: {done} messages checked",
            file=sys.stderr, flush=True),
            # lockstep releases each sample at its sample time, as tow batch interpolates it
            timing="stamp" if args.follow_clock else "log")
    except BagError as exc:
        print(f"tow bag play: {exc}", file=sys.stderr)
        return 1
    try:
        remap, remap_warnings = parse_remaps(args.remap, plan)
    except ValueError as exc:
        print(f"tow bag play: {exc}", file=sys.stderr)
        return 2
    args.remap_map = remap
    provided = tuple(f"{dst}: not in the recording" for dst in remap.values())
    for warning in [w for w in plan.warnings if not w.startswith(provided)] + remap_warnings:
        print(f"tow bag play: warning: {plan.path}: {warning}", file=sys.stderr)
    print(f"tow bag play: {plan.count} messages on {len(plan.types)} topics, "
          f"{plan.duration:.1f} s", file=sys.stderr)

    from tow_common.node_runtime import run_node
    from tow_common.stop_signal import StopSignal

    players: list[_Player] = []

    def make() -> Any:
        player = _Player(plan, args)
        players.append(player)
        if not args.follow_clock:
            player.play_timed()
            raise StopSignal("finished")  # leave run_node cleanly
        return player.node

    try:
        return run_node(make, [])
    except SystemExit as done:
        return int(done.code or 0)
    except BagError as exc:
        print(f"tow bag play: {exc}", file=sys.stderr)
        return 1
    finally:
        for player in players:
            player.close()
