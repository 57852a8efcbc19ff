"""Pure replay planning for ``tow bag play``: read a rosbag2, check it, schedule its messages.

The plan keeps every message's CDR bytes and its time relative to the bag start (log time), so
the player can republish them with the original timing (optionally scaled by ``--rate``) or, in
a lockstep simulated-time graph, release them as ``/clock`` advances. Before playing, the bag is
checked and each problem gives one warning: an expected topic that is missing, a rate other than
the graph's, gaps in a stream, and samples with NaN or infinite fields. The bag is replayed as
recorded; the graph's input guards handle what is wrong in it.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from tow_common.errors import TowError

#: Topics a ship-motion bag is expected to hold (docs/design.md).
SHIP_TOPICS = ("/ship/pose", "/ship/imu")
#: Rate the graph runs at by default, Hz.
GRAPH_RATE_HZ = 100.0
#: A gap is an interval longer than this many median intervals.
GAP_FACTOR = 5.0


class BagError(TowError, RuntimeError):
    """A recording cannot be read; the message names the file and the problem."""


@dataclass(frozen=True)
class BagMessage:
    """One recorded message: time since the bag start (s), topic, type name and CDR bytes."""

    t: float
    topic: str
    msgtype: str
    data: bytes


@dataclass
class ReplayPlan:
    """Everything a player needs: messages in time order, types per topic, and warnings."""

    path: Path
    messages: list[BagMessage]
    types: dict[str, str]
    start_ns: int
    duration: float
    warnings: list[str] = field(default_factory=list)
    #: Every topic of the recording, selected or not, sorted.
    recorded_topics: list[str] = field(default_factory=list)


#: Field kinds of a message class that can hold a non-finite value (see :func:`_field_plan`).
_FLOAT, _FLOAT_ARRAY, _NESTED, _SEQUENCE = range(4)
#: Per message class: its fields that can hold a non-finite value, and their kinds.
_FIELD_PLANS: dict[type, tuple[tuple[str, int], ...]] = {}


def _field_plan(msg: Any) -> tuple[tuple[str, int], ...]:
    """The fields of a deserialised message (a rosbags dataclass) worth checking for NaN: float,
    float array, nested message, sequence; integer, string and byte fields are left out. A
    class's fields keep their kinds, so the plan is made from its first message and cached."""
    plan = []
    for f in dataclasses.fields(msg):
        v = getattr(msg, f.name)
        if isinstance(v, float):
            plan.append((f.name, _FLOAT))
        elif isinstance(v, np.ndarray):
            if v.dtype.kind == "f":
                plan.append((f.name, _FLOAT_ARRAY))
        elif dataclasses.is_dataclass(v) and not isinstance(v, type):
            plan.append((f.name, _NESTED))
        elif isinstance(v, (list, tuple)):
            plan.append((f.name, _SEQUENCE))
    return tuple(plan)


def _has_non_finite(value: Any) -> bool:
    """Whether a deserialised message (or a value in it) holds a NaN or infinite float."""
    if isinstance(value, float):
        return not math.isfinite(value)
    if isinstance(value, np.ndarray):
        return value.dtype.kind == "f" and not bool(np.all(np.isfinite(value)))
    if isinstance(value, (list, tuple)):
        return any(_has_non_finite(v) for v in value)
    cls = type(value)
    plan = _FIELD_PLANS.get(cls)
    if plan is None:
        if not dataclasses.is_dataclass(value) or isinstance(value, type):
            return False
        plan = _FIELD_PLANS[cls] = _field_plan(value)
    for name, kind in plan:
        v = getattr(value, name)
        if kind == _FLOAT:
            if not math.isfinite(v):
                return True
        elif kind == _FLOAT_ARRAY:
            if v.size and not bool(np.isfinite(v).all()):
                return True
        elif _has_non_finite(v):
            return True
    return False


def check_stream(topic: str, times: np.ndarray, rate_hz: float | None = GRAPH_RATE_HZ) -> list[str]:
    """Warnings on one topic's timing: rate other than ``rate_hz`` (None: any rate) and gaps."""
    warnings: list[str] = []
    if times.size < 2:
        return [f"{topic}: only {times.size} message(s)"]
    dt = np.diff(times)
    median = float(np.median(dt))
    if median <= 0:
        return [f"{topic}: messages share one timestamp"]
    rate = 1.0 / median
    if rate_hz is not None and abs(rate - rate_hz) > 0.05 * rate_hz:
        warnings.append(f"{topic}: recorded at {rate:.1f} Hz, the graph runs at {rate_hz:.0f} Hz")
    gaps = np.flatnonzero(dt > GAP_FACTOR * median)
    if gaps.size:
        first = int(gaps[0])
        warnings.append(
            f"{topic}: {gaps.size} gap(s) longer than {GAP_FACTOR:.0f}x the median interval, "
            f"the first {dt[first]:.3f} s at t = {times[first]:.3f} s"
        )
    return warnings


#: First bytes of a ROS 1 bag (rosbag format 2.0).
ROS1_MAGIC = b"#ROSBAG V2.0"


def is_ros1_bag(path: Path) -> bool:
    """Whether ``path`` is a ROS 1 ``.bag`` file (by its magic, else by the ``.bag`` suffix)."""
    if not path.is_file():
        return False
    try:
        with path.open("rb") as f:
            head = f.read(len(ROS1_MAGIC))
    except OSError:
        return path.suffix == ".bag"
    return head == ROS1_MAGIC or (path.suffix == ".bag" and not head.startswith(b"\x89MCAP"))


def ros1_refusal(path: Path) -> str:
    """The one line refusing a ROS 1 bag: its messages are ROS 1 serialised, not the CDR every
    reader and publisher here expects, so it is converted first."""
    return (f"{path}: a ROS 1 bag; convert it to rosbag2 first: rosbags-convert --src {path} "
            f"--dst {path.with_suffix('')}")


#: Wall seconds between two calls of load_plan's ``progress``.
PROGRESS_PERIOD_S = 2.0


def load_plan(path: str | Path, topics: Sequence[str] | None = None,
              expected: Iterable[str] = SHIP_TOPICS,
              progress: Callable[[int, int], None] | None = None,
              timing: str = "log") -> ReplayPlan:
    """Read ``path`` (rosbag2 folder or .mcap) into a :class:`ReplayPlan`; BagError if unreadable.

    ``topics`` keeps only those topics (a requested topic the bag does not hold is a warning and
    nothing else is read in its place). A topic whose messages cannot be decoded (a custom type
    whose definition is neither in the bag nor in rosbags' ROS 2 Jazzy store) is left out of the
    plan with one warning, so the rest of the bag still plays. A ROS 1 bag and a file that is not
    closed (an MCAP cut short) are BagErrors naming the tool that makes them playable.
    ``progress(done, total)`` (messages checked, messages selected) is called every
    :data:`PROGRESS_PERIOD_S` wall seconds while the messages are checked (an hour of a ship at
    100 Hz takes some 30 s).

    ``timing``: what a message's time ``t`` is. ``log``: its receive (log) time since the bag start,
    as ``ros2 bag play`` plays it. ``stamp``: its header stamp since the earliest stamp, the time
    the sensor sampled it, which a recorded motion and a lockstep replay need (a driver or network
    that delivers in bursts gives log times that clump: as times of the samples they made a spline
    of a ship at 10^5 m/s^2). ``stamp`` falls back to log times, with a warning, when a topic's
    messages carry no stamps (no header, or all zero) or do not increase strictly in receive order.
    """
    bag = Path(path)
    expected = tuple(expected)
    if not bag.exists():
        raise BagError(f"{bag}: no such recording")
    if is_ros1_bag(bag):
        raise BagError(ros1_refusal(bag))
    typestore = get_typestore(Stores.ROS2_JAZZY)
    undecodable: dict[str, str] = {}
    try:
        with AnyReader([bag], default_typestore=typestore) as reader:
            present = sorted({c.topic for c in reader.connections})
            conns = [c for c in reader.connections if topics is None or c.topic in topics]
            types = {c.topic: c.msgtype for c in conns}
            # rosbags reads every connection when given none: an empty selection reads nothing.
            raw: list[tuple[int, str, str, bytes]] = [
                (ts, c.topic, c.msgtype, bytes(data)) for c, ts, data in reader.messages(connections=conns)
            ] if conns else []
            start_ns = reader.start_time
            nan_counts: dict[str, tuple[int, float]] = {}
            kept: list[tuple[int, str, str, bytes]] = []
            stamps: list[int] = []  # header stamp of each kept message, ns (0: none)
            next_report = time.monotonic() + PROGRESS_PERIOD_S
            for done, (ts, topic, msgtype, data) in enumerate(raw):
                if progress is not None and time.monotonic() >= next_report:
                    progress(done, len(raw))
                    next_report = time.monotonic() + PROGRESS_PERIOD_S
                if topic in undecodable:
                    continue
                try:
                    msg = reader.deserialize(data, msgtype)
                except KeyError as exc:  # no definition of the type anywhere: the topic goes
                    undecodable[topic] = (f"{topic}: type {msgtype} has no message definition in "
                                          f"the recording nor in ROS 2 Jazzy ({exc}); not replayed")
                    continue
                except Exception as exc:  # a corrupt message is named, not fatal for the rest
                    raise BagError(f"{bag}: message on {topic} at {ts} ns cannot be decoded: {exc}") from exc
                kept.append((ts, topic, msgtype, data))
                stamp = getattr(getattr(msg, "header", None), "stamp", None)
                stamps.append(stamp.sec * 1_000_000_000 + stamp.nanosec if stamp is not None else 0)
                if _has_non_finite(msg):
                    count, first = nan_counts.get(topic, (0, (ts - start_ns) * 1e-9))
                    nan_counts[topic] = (count + 1, first)
            raw = kept
    except BagError:
        raise
    except Exception as exc:
        hint = ""
        if "magic" in str(exc).lower() and bag.suffix != ".db3":
            hint = f"; if it was not closed, recover it with: tow bag repair {bag} -o NEW"
        folder = bag if bag.is_dir() else bag.parent
        if not (folder / "metadata.yaml").exists() and any(folder.glob("*.db3")):
            hint = ("; a SQLite3 bag without metadata.yaml (rosbag2 writes it on close) plays once "
                    "`ros2 bag reindex` has rebuilt it (tow bag info and tow report read it as it is)")
        raise BagError(f"{bag}: cannot read recording: {str(exc).rstrip('.')}{hint}") from exc
    for topic in undecodable:
        del types[topic]
    timing_warnings: list[str] = []
    if timing == "stamp" and raw:
        why = _stamp_timing_refused(raw, stamps)
        if why is None:
            first_stamp = min(stamps)
            timed = [((st - first_stamp) * 1e-9, m) for st, m in zip(stamps, raw, strict=True)]
        else:
            timing_warnings.append(f"{why}; timed by receive (log) time")
    elif timing not in ("log", "stamp"):
        raise ValueError(f"timing must be 'log' or 'stamp', got {timing!r}")
    if timing != "stamp" or not raw or timing_warnings:
        timed = [((m[0] - start_ns) * 1e-9, m) for m in raw]
    timed.sort(key=lambda x: x[0])
    messages = [BagMessage(t, topic, msgtype, data) for t, (_, topic, msgtype, data) in timed]
    duration = messages[-1].t if messages else 0.0
    plan = ReplayPlan(bag, messages, types, start_ns, duration, recorded_topics=present)
    plan.warnings.extend(undecodable.values())
    plan.warnings.extend(timing_warnings)
    listed = ", ".join(present) or "none"
    for topic in topics or ():
        if topic not in present:
            plan.warnings.append(f"{topic}: requested but not in the recording (topics: {listed})")
    for topic in expected:  # with a selection, only those asked for (named just above)
        if topic not in present and topics is None:
            plan.warnings.append(f"{topic}: not in the recording (topics: {listed})")
    for topic in sorted(types):
        times = np.array([m.t for m in messages if m.topic == topic])
        # the graph's rate matters for the ship's streams; a USBL fix at 1 Hz or a custom topic
        # is no problem of the replay (their gaps are still named)
        ship = topic in SHIP_TOPICS or topic in expected
        plan.warnings.extend(check_stream(topic, times, GRAPH_RATE_HZ if ship else None))
    for topic, (count, first) in sorted(nan_counts.items()):
        plan.warnings.append(
            f"{topic}: {count} message(s) with NaN or infinite fields, the first at t = {first:.3f} s"
        )
    if not messages:
        plan.warnings.append("the recording holds no messages")
    return plan


def _stamp_timing_refused(raw: Sequence[tuple[int, str, str, bytes]], stamps: Sequence[int]) -> str | None:
    """Why the messages ``raw`` (log time ns, topic, type, bytes; in receive order) cannot be timed
    by their header ``stamps`` (ns; 0 for a message without a header), else None: a topic whose
    stamps are all zero (not stamped; a simulated-time recording's first stamp is 0 and counts),
    or whose stamps do not increase strictly in receive order."""
    stamped = {topic for (_, topic, _, _), stamp in zip(raw, stamps, strict=True) if stamp > 0}
    unstamped = sorted({m[1] for m in raw} - stamped)
    if unstamped:
        return f"{unstamped[0]}: messages without header stamps"
    last: dict[str, int] = {}
    for (_, topic, _, _), stamp in zip(raw, stamps, strict=True):
        if stamp <= last.get(topic, -1):
            return f"{topic}: header stamps do not increase in receive order"
        last[topic] = stamp
    return None


def restamp(data: bytes, msgtype: str, t: float, typestore: Any) -> bytes:
    """The message with its ``header.stamp`` set to ``t`` seconds (unchanged if it has none)."""
    msg = typestore.deserialize_cdr(data, msgtype)
    header = getattr(msg, "header", None)
    if header is None:
        return data
    sec, nanosec = divmod(round(t * 1e9), 1_000_000_000)
    stamp_type = typestore.types["builtin_interfaces/msg/Time"]
    header.stamp = stamp_type(sec=int(sec), nanosec=int(nanosec))
    return bytes(typestore.serialize_cdr(msg, msgtype))


def shift_stamp(data: bytes, msgtype: str, dt: float, typestore: Any) -> bytes:
    """The message with ``dt`` seconds added to its ``header.stamp`` (unchanged if it has none):
    a later pass of ``--loop`` keeps the recording's own stamps, moved on by whole passes."""
    msg = typestore.deserialize_cdr(data, msgtype)
    header = getattr(msg, "header", None)
    if header is None:
        return data
    ns = header.stamp.sec * 1_000_000_000 + header.stamp.nanosec + round(dt * 1e9)
    sec, nanosec = divmod(ns, 1_000_000_000)
    stamp_type = typestore.types["builtin_interfaces/msg/Time"]
    header.stamp = stamp_type(sec=int(sec), nanosec=int(nanosec))
    return bytes(typestore.serialize_cdr(msg, msgtype))


def pose_splines(t: np.ndarray, position: np.ndarray, attitude: np.ndarray) -> tuple[Any, Any]:
    """Cubic splines through recorded ship poses: ``t`` (N,) s, ``position`` (N, 3) m and
    ``attitude`` (N, 3) rad (unwrapped first): what ``tow batch`` reads a ``motion.type: bag``
    ship from (``tow_sim.recorded_motion``) and the lockstep player resamples it with."""
    from scipy.interpolate import CubicSpline

    return (CubicSpline(t, position, axis=0),
            CubicSpline(t, np.unwrap(attitude, axis=0), axis=0))


class PoseResampler:
    """The ``/ship/pose`` of a plan at any time of its span, for the lockstep player: the recorded
    sample where one falls on the time (within :attr:`ON_TICK_S`), else the pose of
    :func:`pose_splines` there, as ``tow batch`` interpolates it (a ship recorded at 20 or 400 Hz,
    or with jittered stamps, in a graph stepping every 0.01 s)."""

    #: A recorded sample this close to a tick (s) is the tick's pose (a 0.1 ms offset, the old
    #: release tolerance, is a 0.4 m/s^2 error in the tow point's acceleration a graph derives
    #: from consecutive poses of a 0.1 m/s ship).
    ON_TICK_S = 1e-6

    def __init__(self, plan: ReplayPlan, topic: str, typestore: Any) -> None:
        from tow_common.sheave_kinematics import attitude_from_quaternion

        self.topic, self.typestore = topic, typestore
        self.msgtype = plan.types[topic]
        rows, self.template = [], None
        for m in plan.messages:
            if m.topic != topic:
                continue
            msg = typestore.deserialize_cdr(m.data, m.msgtype)
            q, pos = msg.pose.orientation, msg.pose.position
            row = [m.t, pos.x, pos.y, pos.z, *attitude_from_quaternion([q.x, q.y, q.z, q.w])]
            if np.all(np.isfinite(row)) and (not rows or row[0] > rows[-1][0]):
                rows.append(row)
                self.template = self.template or msg
        data = np.asarray(rows, dtype=float).reshape(-1, 7)
        self.t = data[:, 0]
        self.splines = pose_splines(self.t, data[:, 1:4], data[:, 4:7]) if len(rows) >= 4 else None

    def pose_at(self, t: float, stamp: float) -> bytes | None:
        """CDR bytes of the pose at ``t`` s (plan time) stamped ``stamp`` s; None outside the span
        or with fewer than 4 samples."""
        from tow_common.sheave_kinematics import quaternion_from_attitude

        if self.splines is None or not self.t[0] <= t <= self.t[-1]:
            return None
        pos_spline, att_spline = self.splines
        pos, att = pos_spline(t), att_spline(t)
        q = quaternion_from_attitude(att)
        msg = self.template
        point, quat = msg.pose.position, msg.pose.orientation
        point.x, point.y, point.z = (float(v) for v in pos)
        quat.x, quat.y, quat.z, quat.w = (float(v) for v in q)
        sec, nanosec = divmod(round(stamp * 1e9), 1_000_000_000)
        time_type = self.typestore.types["builtin_interfaces/msg/Time"]
        msg.header.stamp = time_type(sec=int(sec), nanosec=int(nanosec))
        return bytes(self.typestore.serialize_cdr(msg, self.msgtype))
