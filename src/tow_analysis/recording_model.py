"""The data model of a recording read for analysis: topics, run labels, decoded series, statuses.

:class:`Recording` is what :func:`tow_analysis.bag_reader.read_recording` returns: per-topic
statistics (:class:`TopicStats`: type, count, first and last receive time, mean rate), the run
labels, the docs/design.md topics decoded into :class:`Series` (time in s, columns in SI units),
the ``/diagnostics`` statuses (:class:`Diagnostic`) and the problems met while reading.
:class:`RawMessages` holds one topic's undecoded CDR messages (``tow bag repair`` copies them);
the report's reader instead hands each message to a :class:`MessageSink` that decodes it as it
comes (:class:`tow_analysis.cdr_columns.SeriesColumns`) and keeps no bytes.
"""

from __future__ import annotations

from array import array
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from tow_common.methods import METHODS

FloatArray = NDArray[np.float64]

#: Run labels recognised in a folder or file name: the methods, and ``stationary`` (the
#: stationary tow-point case of the flume, paper section IV).
NAMED_RUNS = (*METHODS, "stationary")

#: Keys of the docs/design.md ``steady`` object, looked for in ``/diagnostics`` status values.
STEADY_KEYS = ("trail_m", "depth_m", "top_angle_deg", "top_tension_n")


@dataclass
class TopicStats:
    """What a recording holds on one topic (times are receive times, ns)."""

    topic: str
    msgtype: str
    count: int = 0
    first_ns: int | None = None
    last_ns: int | None = None
    serialization_format: str = "cdr"
    #: QoS profiles the publishers offered, rosbag2 version-9 form (tow_analysis.bag_qos).
    offered_qos: list[dict[str, Any]] = field(default_factory=list)

    @property
    def duration_s(self) -> float:
        """Receive-time span from the first to the last message, s (0 without messages)."""
        if self.first_ns is None or self.last_ns is None:
            return 0.0
        return (self.last_ns - self.first_ns) * 1e-9

    @property
    def rate_hz(self) -> float:
        """Mean message rate, ``(count - 1) / duration``, Hz (0 for fewer than 2 messages)."""
        d = self.duration_s
        return (self.count - 1) / d if self.count > 1 and d > 0 else 0.0

    def add_times(self, first_ns: int | None, last_ns: int | None) -> None:
        """Widen ``first_ns``/``last_ns`` (ns) to include the given receive times."""
        for v in (first_ns, last_ns):
            if v is not None:
                self.first_ns = v if self.first_ns is None else min(self.first_ns, v)
                self.last_ns = v if self.last_ns is None else max(self.last_ns, v)


class MessageSink(Protocol):
    """Where a reader puts the messages of one topic, one at a time, in the order read."""

    def add(self, log_ns: int, data: bytes) -> None:
        """One message: receive time ``log_ns`` (ns) and its CDR bytes."""


class RawMessages:
    """One topic's undecoded messages: receive times ``log_ns`` (ns, packed int64: 8 bytes a
    message, not a 32-byte int object) and CDR bytes ``data`` (a :class:`MessageSink` that keeps
    everything)."""

    __slots__ = ("data", "log_ns", "msgtype", "topic")

    def __init__(self, topic: str, msgtype: str) -> None:
        self.topic, self.msgtype = topic, msgtype
        self.log_ns: array[int] = array("q")
        self.data: list[bytes] = []

    def add(self, log_ns: int, data: bytes) -> None:
        """Keep one message: receive time ``log_ns`` (ns) and its CDR bytes."""
        self.log_ns.append(log_ns)
        self.data.append(data)


class CountedMessages:
    """A :class:`MessageSink` that only counts (a wanted topic of a type nothing decodes)."""

    __slots__ = ("count", "msgtype", "topic")

    def __init__(self, topic: str, msgtype: str) -> None:
        self.topic, self.msgtype, self.count = topic, msgtype, 0

    def __len__(self) -> int:
        return self.count

    def add(self, log_ns: int, data: bytes) -> None:
        """Count one message (its bytes are not kept)."""
        self.count += 1


@dataclass
class Series:
    """A decoded time series: ``t`` (N,) s and named columns (N,) each, SI units."""

    topic: str
    t: FloatArray
    columns: dict[str, FloatArray]

    def __len__(self) -> int:
        return len(self.t)

    def __getitem__(self, name: str) -> FloatArray:
        return self.columns[name]

    def after(self, t0: float) -> Series:
        """The part with ``t >= t0`` (s): views of the columns when that part is the end of the
        series (``t`` in time order, as read), copies otherwise."""
        keep = self.t >= t0
        i = int(np.argmax(keep)) if keep.any() else len(keep)
        if keep[i:].all():
            return Series(self.topic, self.t[i:], {k: v[i:] for k, v in self.columns.items()})
        return Series(self.topic, self.t[keep], {k: v[keep] for k, v in self.columns.items()})


@dataclass
class Diagnostic:
    """One ``diagnostic_msgs/DiagnosticStatus`` of a recording (time ``t`` in s)."""

    t: float
    level: int
    name: str
    message: str
    values: dict[str, str]


@dataclass
class Recording:
    """A recording read by :func:`tow_analysis.bag_reader.read_recording`."""

    path: Path
    files: list[Path]
    storage: str
    topics: dict[str, TopicStats] = field(default_factory=dict)
    labels: dict[str, str] = field(default_factory=dict)
    series: dict[str, Series] = field(default_factory=dict)
    diagnostics: list[Diagnostic] = field(default_factory=list)
    problems: list[str] = field(default_factory=list)
    complete: bool = True
    #: ``ros_distro`` the recording declares (metadata.yaml, else the .mcap's copy), or None.
    ros_distro: str | None = None
    #: Bytes of the data files (``Bag size`` of ``ros2 bag info``).
    bag_size: int = 0
    #: The problems that make the data itself untrustworthy (each also in ``problems``): not
    #: closed, cut short, corrupt or skipped chunks, messages metadata.yaml promises but the files
    #: do not hold, undecodable messages. Empty for a clean recording.
    damage: list[str] = field(default_factory=list)
    #: Where the labels came from: ``custom_data``, ``mcap metadata``, ``/tow/run_info``, or None.
    labels_source: str | None = None
    #: The topic the body position (series ``towfish``) was read from: ``/towfish/pose``, or the
    #: one named by ``tow report --towfish-topic`` (a USBL's topic).
    body_topic: str = "/towfish/pose"

    @property
    def message_count(self) -> int:
        """Messages on all topics."""
        return sum(s.count for s in self.topics.values())

    @property
    def start_ns(self) -> int | None:
        """Earliest receive time, ns (None without messages)."""
        firsts = [s.first_ns for s in self.topics.values() if s.first_ns is not None]
        return min(firsts) if firsts else None

    @property
    def end_ns(self) -> int | None:
        """Latest receive time, ns (None without messages)."""
        lasts = [s.last_ns for s in self.topics.values() if s.last_ns is not None]
        return max(lasts) if lasts else None

    @property
    def duration_s(self) -> float:
        """Receive-time span of the whole recording, s."""
        s, e = self.start_ns, self.end_ns
        return (e - s) * 1e-9 if s is not None and e is not None else 0.0

    @property
    def method(self) -> str | None:
        """Compensation method: label ``tow.method``, else a method name in the path."""
        if self.labels.get("method"):
            return self.labels["method"]
        return method_from_name(self.path)

    @property
    def scenario(self) -> str | None:
        """Scenario label ``tow.scenario``, else None."""
        return self.labels.get("scenario") or None

    def steady(self) -> dict[str, float] | None:
        """The settled-tow values of docs/design.md (m, m, deg, N) from the last ``/diagnostics``
        status carrying them (tow_sim publishes them), else None."""
        for diag in reversed(self.diagnostics):
            if all(k in diag.values for k in STEADY_KEYS):
                try:
                    return {k: float(diag.values[k]) for k in STEADY_KEYS}
                except ValueError:
                    continue
        return None

    @property
    def repaired(self) -> str | None:
        """What ``tow bag repair`` noted when it made this recording (label ``tow.repaired``),
        else None."""
        return self.labels.get("repaired") or None

    def lockstep_breaks(self) -> list[Diagnostic]:
        """tow_sim's WARNs that it stepped past inputs that had not arrived (``stale_inputs``):
        the run then depends on machine timing and no longer equals a lockstep run."""
        return [d for d in self.diagnostics if "stale_inputs" in d.values]


def method_from_name(path: Path) -> str | None:
    """A docs/design.md method named by the file or folder (longest match wins), else None."""
    names = [path.stem.lower(), path.name.lower()]
    if path.suffix == ".mcap":
        names.append(path.parent.name.lower())
    for name in names:
        hits = [m for m in NAMED_RUNS if m == name or name.endswith(m) or name.startswith(m)]
        if hits:
            return max(hits, key=len)
    return None


def xz(series: Series) -> FloatArray:
    """(N, 2) x, z columns (m) of a position series, rows with NaN dropped."""
    p = np.stack([series["x"], series["z"]], axis=1)
    return p[np.isfinite(p).all(axis=1)]
