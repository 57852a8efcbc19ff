"""Pure replay planning for ``tow bag play``: read a rosbag2, check it, schedule its messages.

A :class:`ReplayPlan` holds what the bag is (topics and types, start, duration, message count) and
the warnings found in it, never its messages: :meth:`ReplayPlan.iter_messages` reads them again
from the file, in time order, one at a time (rosbags' readers go chunk by chunk through an MCAP
and along a cursor through a SQLite3 file), with each message's CDR bytes and its time relative
to the bag start, so the player can republish them with the original timing (optionally scaled by
``--rate``) or, in a lockstep simulated-time graph, release them as ``/clock`` advances. Memory
does not grow with the bag's length (docs/analysis.md, "Playing").

Before playing, the bag is checked in a streaming pass (and, for the exact median interval, a
second pass over the receive times only) and each problem gives one warning: an expected topic
that is missing, a rate other than the graph's, gaps in a stream, and samples with NaN or
infinite fields. The bag is replayed as recorded; the graph's input guards handle what is wrong in
it.
"""

from __future__ import annotations

import dataclasses
import heapq
import math
import time
from array import array
from collections.abc import Callable, Collection, Iterable, Iterator, Sequence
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
    """Everything a player needs: what the bag holds (types per topic, the receive time of its
    start in ns, the time of its last message in s, how many messages are played), the warnings,
    and :meth:`iter_messages`, which reads the messages in time order from the file each time it
    is called (nothing of them is kept here)."""

    path: Path
    types: dict[str, str]
    start_ns: int
    duration: float
    warnings: list[str] = field(default_factory=list)
    #: Every topic of the recording, selected or not, sorted.
    recorded_topics: list[str] = field(default_factory=list)
    #: Messages played, and the time of the first of them, s (0 unless a selection starts later).
    count: int = 0
    first_t: float = 0.0
    #: What a message's time is: ``log`` (receive time - start_ns) or ``stamp`` (header stamp -
    #: first_stamp_ns); see :func:`load_plan`.
    timing: str = "log"
    first_stamp_ns: int = 0
    #: The played topics in the order their first messages came (ties of equal stamp and receive
    #: time in a stamp-timed plan go in this order).
    topic_order: list[str] = field(default_factory=list)

    def iter_messages(self, topics: Collection[str] | None = None) -> Iterator[BagMessage]:
        """The played messages (of ``topics`` only, if given) in time order, read from the file as
        they are asked for: a receive-timed plan in rosbags' receive order (as ``ros2 bag play``),
        a stamp-timed one merged by header stamp from one stream per topic (each topic's stamps
        increase in its receive order; ties by receive time, then :attr:`topic_order`). BagError
        (one line naming the file) if the file can no longer be read."""
        wanted = [t for t in self.topic_order if topics is None or t in topics]
        if not wanted:
            return
        try:
            with AnyReader([self.path], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
                conns = [c for c in reader.connections if c.topic in wanted]
                if not conns:  # (rosbags reads every connection when given none)
                    return
                if self.timing == "log":
                    start = self.start_ns
                    for c, ts, data in reader.messages(connections=conns):
                        yield BagMessage((ts - start) * 1e-9, c.topic, c.msgtype, bytes(data))
                    return
                streams = [_stamped(reader, [c for c in conns if c.topic == topic], rank)
                           for rank, topic in enumerate(wanted)]
                first = self.first_stamp_ns
                for (stamp, _log, _rank, _seq), (topic, msgtype, data) in heapq.merge(*streams):
                    yield BagMessage((stamp - first) * 1e-9, topic, msgtype, data)
        except BagError:
            raise
        except Exception as exc:  # the file changed or went away since it was checked
            raise BagError(f"{self.path}: reading stopped: {str(exc).rstrip('.')}") from exc


def _stamped(reader: Any, conns: list[Any], rank: int) -> Iterator[tuple[tuple[int, int, int, int],
                                                                             tuple[str, str, bytes]]]:
    """((header stamp ns, receive time ns, ``rank``, sequence), (topic, type, bytes)) of one
    topic's messages in receive order, for :func:`heapq.merge` (the key is unique, so the
    payloads are never compared)."""
    if not conns:
        return
    stamp_of = _StampReader(reader)
    for seq, (c, ts, data) in enumerate(reader.messages(connections=conns)):
        raw = bytes(data)
        yield (stamp_of(raw, c.msgtype), ts, rank, seq), (c.topic, c.msgtype, raw)


class _StampReader:
    """The header stamp (ns; 0 without a header) of a message's CDR bytes: read from bytes 4-12
    when the type's first field is a ``std_msgs/msg/Header`` (every ``*Stamped`` type, Imu,
    JointState; CDR puts it right after the 4-byte encapsulation), else by deserialising it."""

    def __init__(self, reader: Any) -> None:
        self.reader = reader
        self.header_first: dict[str, bool] = {}

    def __call__(self, data: bytes, msgtype: str) -> int:
        first = self.header_first.get(msgtype)
        if first is None:
            fields = self.reader.typestore.fielddefs.get(msgtype, ((), ()))[1]
            first = self.header_first[msgtype] = bool(
                fields and fields[0][0] == "header" and fields[0][1][-1] == "std_msgs/msg/Header")
        if first and len(data) >= 12:
            order = "little" if data[1] & 1 else "big"
            sec = int.from_bytes(data[4:8], order, signed=True)
            return sec * 1_000_000_000 + int.from_bytes(data[8:12], order)
        return _header_stamp_ns(self.reader.deserialize(data, msgtype))


def _header_stamp_ns(msg: Any) -> int:
    """``header.stamp`` of a deserialised message, ns (0 without a header)."""
    stamp = getattr(getattr(msg, "header", None), "stamp", None)
    return stamp.sec * 1_000_000_000 + stamp.nanosec if stamp is not None else 0


class StreamTiming:
    """:func:`check_stream` of one topic, fed its message times one at a time (ns, in time order)
    instead of an array: memory bounded by the spread of its intervals, not by their number.

    The intervals are counted in bins :attr:`BIN_WIDTH` wide in log scale, each with its count,
    smallest and largest interval and its first interval (start, length). That gives the median
    exactly when the bins holding it hold one interval length (a steady clock), and the gaps when
    no bin straddles the gap threshold; otherwise :meth:`needs` names the bins whose exact
    intervals a second pass must give to :meth:`refine` (a bin of a 100 Hz stream spans 10 us, so
    at most 10^4 distinct lengths in ns). The warnings are then those of :func:`check_stream` on
    the same times (to the nanosecond; tests/common/test_bag_replay.py compares the two).
    """

    #: Relative width of a bin.
    BIN_WIDTH = 1e-3
    _K = 1.0 / math.log1p(BIN_WIDTH)
    _NONPOSITIVE = -(1 << 62)  # the bin of intervals <= 0 ns

    def __init__(self) -> None:
        self.n = 0
        self._last: int | None = None
        #: bin -> [count, smallest ns, largest ns, first interval's start ns, its length ns]
        self.bins: dict[int, list[int]] = {}
        #: bin -> {interval ns: [count, first start ns]} for the bins :meth:`needs` named
        self.exact: dict[int, dict[int, list[int]]] = {}
        self._wanted: set[int] = set()
        self._refine_last: int | None = None

    @classmethod
    def _bin(cls, dt: int) -> int:
        return int(math.log(dt) * cls._K) if dt > 0 else cls._NONPOSITIVE

    def add(self, t_ns: int) -> None:
        """The next message's time, ns."""
        last = self._last
        if last is not None:
            dt = t_ns - last
            key = self._bin(dt)
            b = self.bins.get(key)
            if b is None:
                self.bins[key] = [1, dt, dt, last, dt]
            else:
                b[0] += 1
                if dt < b[1]:
                    b[1] = dt
                elif dt > b[2]:
                    b[2] = dt
        self._last = t_ns
        self.n += 1

    def _value_at(self, keys: list[int], rank: int) -> tuple[int, int, int | None]:
        """(bin, smallest, exact value or None) of the interval of ``rank`` in sorted order."""
        seen = 0
        for key in keys:
            b = self.bins[key]
            if rank < seen + b[0]:
                if b[1] == b[2]:
                    return key, b[1], b[1]
                exact = self.exact.get(key)
                if exact is not None:
                    r = rank - seen
                    for dt in sorted(exact):
                        r -= exact[dt][0]
                        if r < 0:
                            return key, b[1], dt
                return key, b[1], None
            seen += b[0]
        raise IndexError(rank)

    def _median_ranks(self) -> tuple[int, int]:
        m = self.n - 1
        return (m - 1) // 2, m // 2

    def needs(self) -> set[int]:
        """The bins whose exact intervals the warnings need (see the class docstring)."""
        if self.n < 3:
            return set()
        keys = sorted(self.bins)
        lo, hi = self._median_ranks()
        need: set[int] = set()
        around: list[int] = []
        for rank in (lo, hi):
            key, _low, exact = self._value_at(keys, rank)
            b = self.bins[key]
            around += [b[1], b[2]]
            if exact is None:
                need.add(key)
        if min(around) <= 0:
            return need
        g_lo, g_hi = GAP_FACTOR * min(around), GAP_FACTOR * max(around)
        for key, b in self.bins.items():
            if b[1] != b[2] and b[1] <= g_hi and b[2] > g_lo:  # may straddle the threshold
                need.add(key)
        return need

    def start_refine(self, bins: set[int]) -> None:
        """Begin a second pass that keeps the exact intervals of ``bins``."""
        self._wanted = set(bins)
        self.exact = {key: {} for key in bins}
        self._refine_last = None

    def refine(self, t_ns: int) -> None:
        """The next message's time in the second pass (the same times as :meth:`add` got)."""
        last = self._refine_last
        self._refine_last = t_ns
        if last is None:
            return
        dt = t_ns - last
        key = self._bin(dt)
        if key in self._wanted:
            values = self.exact[key]
            v = values.get(dt)
            if v is None:
                values[dt] = [1, last]
            else:
                v[0] += 1

    def warnings(self, topic: str, rate_hz: float | None, base_ns: int) -> list[str]:
        """:func:`check_stream`'s warnings; times are reported from ``base_ns``."""
        if self.n < 2:
            return [f"{topic}: only {self.n} message(s)"]
        keys = sorted(self.bins)
        lo, hi = self._median_ranks()
        values = []
        for rank in (lo, hi):
            _key, low, exact = self._value_at(keys, rank)
            values.append(low if exact is None else exact)  # (exact once refined)
        median = (values[0] + values[1]) * 0.5e-9
        if median <= 0:
            return [f"{topic}: messages share one timestamp"]
        warnings: list[str] = []
        rate = 1.0 / median
        if rate_hz is not None and abs(rate - rate_hz) > 0.05 * rate_hz:
            warnings.append(f"{topic}: recorded at {rate:.1f} Hz, the graph runs at {rate_hz:.0f} Hz")
        limit = GAP_FACTOR * median
        count, first = 0, None
        for key, b in self.bins.items():
            if b[1] * 1e-9 > limit:
                count += b[0]
                cand = (b[3], b[4])
            elif b[2] * 1e-9 > limit:  # straddles: its exact intervals were kept (needs)
                inside = [(start, dt, c) for dt, (c, start) in self.exact.get(key, {}).items()
                          if dt * 1e-9 > limit]
                if not inside:
                    continue
                count += sum(c for _s, _dt, c in inside)
                cand = min(inside)[:2]
            else:
                continue
            first = cand if first is None or cand < first else first
        if count and first is not None:
            warnings.append(
                f"{topic}: {count} gap(s) longer than {GAP_FACTOR:.0f}x the median interval, "
                f"the first {first[1] * 1e-9:.3f} s at t = {(first[0] - base_ns) * 1e-9:.3f} s"
            )
        return warnings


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


@dataclass
class _TopicScan:
    """What the check pass keeps of one topic: counts and timing, never the messages."""

    count: int = 0
    log: StreamTiming = field(default_factory=StreamTiming)
    stamp: StreamTiming = field(default_factory=StreamTiming)
    stamped: bool = False  # a header stamp > 0 was seen
    last_stamp: int = -1
    first_log: int | None = None
    last_log: int | None = None
    nan: int = 0
    first_nan: float = 0.0


def load_plan(path: str | Path, topics: Sequence[str] | None = None,
              expected: Iterable[str] = SHIP_TOPICS,
              progress: Callable[[int, int], None] | None = None,
              timing: str = "log") -> ReplayPlan:
    """Check ``path`` (rosbag2 folder or .mcap) into a :class:`ReplayPlan`; BagError if unreadable.

    The messages are read in one streaming pass (each deserialised for its NaN check and header
    stamp, then dropped) and, when the exact median interval of a topic needs it, a second pass
    over the times alone (:class:`StreamTiming`); the plan keeps none of them.

    ``topics`` keeps only those topics (a requested topic the bag does not hold is a warning and
    nothing else is read in its place). A topic whose messages cannot be decoded (a custom type
    whose definition is neither in the bag nor in rosbags' ROS 2 Jazzy store) is left out of the
    plan with one warning, so the rest of the bag still plays. A ROS 1 bag and a file that is not
    closed (an MCAP cut short) are BagErrors naming the tool that makes them playable.
    ``progress(done, total)`` (messages checked, messages selected as the bag's index counts them;
    0 when it does not) is called every :data:`PROGRESS_PERIOD_S` wall seconds while the messages
    are checked (an hour of a ship at 100 Hz takes some 30 s).

    ``timing``: what a message's time ``t`` is. ``log``: its receive (log) time since the bag start,
    as ``ros2 bag play`` plays it. ``stamp``: its header stamp since the earliest stamp, the time
    the sensor sampled it, which a recorded motion and a lockstep replay need (a driver or network
    that delivers in bursts gives log times that clump: as times of the samples they made a spline
    of a ship at 10^5 m/s^2). ``stamp`` falls back to log times, with a warning, when a topic's
    messages carry no stamps (no header, or all zero) or do not increase strictly in receive order.
    """
    bag = Path(path)
    expected = tuple(expected)
    if timing not in ("log", "stamp"):
        raise ValueError(f"timing must be 'log' or 'stamp', got {timing!r}")
    if not bag.exists():
        raise BagError(f"{bag}: no such recording")
    if is_ros1_bag(bag):
        raise BagError(ros1_refusal(bag))
    typestore = get_typestore(Stores.ROS2_JAZZY)
    undecodable: dict[str, str] = {}
    scans: dict[str, _TopicScan] = {}
    order: list[str] = []  # topics in the order their first messages came
    first_unordered: str | None = None  # the first topic whose stamps did not increase
    min_stamp: int | None = None
    try:
        with AnyReader([bag], default_typestore=typestore) as reader:
            present = sorted({c.topic for c in reader.connections})
            conns = [c for c in reader.connections if topics is None or c.topic in topics]
            types = {c.topic: c.msgtype for c in conns}
            start_ns = reader.start_time
            total = sum(int(c.msgcount or 0) for c in conns)
            # rosbags reads every connection when given none: an empty selection reads nothing.
            stream = reader.messages(connections=conns) if conns else iter(())
            next_report = time.monotonic() + PROGRESS_PERIOD_S
            for done, (c, ts, data) in enumerate(stream):
                if progress is not None and time.monotonic() >= next_report:
                    progress(done, total)
                    next_report = time.monotonic() + PROGRESS_PERIOD_S
                topic, msgtype = c.topic, c.msgtype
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
                scan = scans.get(topic)
                if scan is None:
                    scan = scans[topic] = _TopicScan(first_log=ts)
                    order.append(topic)
                scan.count += 1
                scan.last_log = ts
                scan.log.add(ts)
                if timing == "stamp":
                    stamp = _header_stamp_ns(msg)
                    if stamp > 0:
                        scan.stamped = True
                    if stamp <= scan.last_stamp and first_unordered is None:
                        first_unordered = topic
                    scan.last_stamp = stamp
                    scan.stamp.add(stamp)
                    min_stamp = stamp if min_stamp is None else min(min_stamp, stamp)
                if _has_non_finite(msg):
                    if not scan.nan:
                        scan.first_nan = (ts - start_ns) * 1e-9
                    scan.nan += 1
    except BagError:
        raise
    except Exception as exc:
        raise BagError(_unreadable(bag, exc)) from exc
    for topic in undecodable:
        del types[topic]
        scans.pop(topic, None)
        if topic in order:
            order.remove(topic)
    timing_warnings: list[str] = []
    use = timing
    if timing == "stamp" and scans:
        unstamped = sorted(t for t, s in scans.items() if not s.stamped)
        if unstamped:
            why: str | None = f"{unstamped[0]}: messages without header stamps"
        elif first_unordered is not None:
            why = f"{first_unordered}: header stamps do not increase in receive order"
        else:
            why = None
        if why is not None:
            timing_warnings.append(f"{why}; timed by receive (log) time")
            use = "log"
    elif timing == "stamp":
        use = "log"
    count = sum(s.count for s in scans.values())
    if use == "stamp":
        first_stamp = min_stamp or 0
        first_t = 0.0
        duration = max(((s.last_stamp - first_stamp) * 1e-9 for s in scans.values()), default=0.0)
        base = first_stamp
    else:
        first_stamp = 0
        first_t = min(((s.first_log - start_ns) * 1e-9 for s in scans.values()
                       if s.first_log is not None), default=0.0)
        duration = max(((s.last_log - start_ns) * 1e-9 for s in scans.values()
                        if s.last_log is not None), default=0.0)
        base = start_ns
    plan = ReplayPlan(bag, types, start_ns, duration, recorded_topics=present, count=count,
                      first_t=first_t, timing=use, first_stamp_ns=first_stamp, topic_order=order)
    _refine(plan, scans)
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
        scan = scans.get(topic, _TopicScan())
        times = scan.stamp if use == "stamp" else scan.log
        # the graph's rate matters for the ship's streams; a USBL fix at 1 Hz or a custom topic
        # is no problem of the replay (their gaps are still named)
        ship = topic in SHIP_TOPICS or topic in expected
        plan.warnings.extend(times.warnings(topic, GRAPH_RATE_HZ if ship else None, base))
    for topic, scan in sorted(scans.items()):
        if scan.nan:
            plan.warnings.append(f"{topic}: {scan.nan} message(s) with NaN or infinite fields, "
                                 f"the first at t = {scan.first_nan:.3f} s")
    if not count:
        plan.warnings.append("the recording holds no messages")
    return plan


def _refine(plan: ReplayPlan, scans: dict[str, _TopicScan]) -> None:
    """The second pass of :func:`load_plan`, over the played messages' times alone, when a topic's
    timing check needs the exact intervals of some bins (:meth:`StreamTiming.needs`)."""
    timings = {t: (s.stamp if plan.timing == "stamp" else s.log) for t, s in scans.items()}
    needs = {t: st.needs() for t, st in timings.items()}
    needs = {t: bins for t, bins in needs.items() if bins}
    if not needs:
        return
    for topic, bins in needs.items():
        timings[topic].start_refine(bins)
    try:
        with AnyReader([plan.path], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
            conns = [c for c in reader.connections if c.topic in needs]
            if plan.timing == "log":
                for c, ts, _data in reader.messages(connections=conns):
                    timings[c.topic].refine(ts)
            else:
                stamp_of = _StampReader(reader)
                for c, _ts, data in reader.messages(connections=conns):
                    timings[c.topic].refine(stamp_of(bytes(data), c.msgtype))
    except Exception as exc:
        raise BagError(_unreadable(plan.path, exc)) from exc


def _unreadable(bag: Path, exc: Exception) -> str:
    """The one line of a recording rosbags cannot read, with the command that mends it."""
    hint = ""
    if "magic" in str(exc).lower() and bag.suffix != ".db3":
        hint = f"; if it was not closed, recover it with: tow bag repair {bag} -o NEW"
    folder = bag if bag.is_dir() else bag.parent
    if not (folder / "metadata.yaml").exists() and any(folder.glob("*.db3")):
        hint = ("; a SQLite3 bag without metadata.yaml (rosbag2 writes it on close) plays once "
                "`ros2 bag reindex` has rebuilt it (tow bag info and tow report read it as it is)")
    return f"{bag}: cannot read recording: {str(exc).rstrip('.')}{hint}"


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
        # the poses alone, 7 floats each, as they are read (the messages are not kept)
        rows, self.template, last = array("d"), None, -math.inf
        for m in plan.iter_messages([topic]):
            msg = typestore.deserialize_cdr(m.data, m.msgtype)
            q, pos = msg.pose.orientation, msg.pose.position
            row = [m.t, pos.x, pos.y, pos.z, *attitude_from_quaternion([q.x, q.y, q.z, q.w])]
            if np.all(np.isfinite(row)) and row[0] > last:
                rows.extend(row)
                last = row[0]
                self.template = self.template or msg
        self._data = np.frombuffer(rows, dtype=float).reshape(-1, 7) if rows else np.zeros((0, 7))
        self.t = self._data[:, 0]
        self._splines: tuple[Any, Any] | None = None

    @property
    def splines(self) -> tuple[Any, Any] | None:
        """The :func:`pose_splines` of the poses (None with fewer than 4), made when first asked
        for: a recording with a pose on every tick never needs them, and over an hour at 100 Hz
        they take some 170 MB to build."""
        if self._splines is None and len(self._data) >= 4:
            data = self._data
            self._splines = pose_splines(self.t, data[:, 1:4], data[:, 4:7])
        return self._splines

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
