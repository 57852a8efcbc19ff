"""The bag reader: open a rosbag2 / MCAP recording and read it into the data model (pure: no rclpy).

:func:`read_recording` accepts a rosbag2 folder (``metadata.yaml`` plus ``.mcap`` or ``.db3``
files), a folder of ``.mcap`` files without metadata, or a bare ``.mcap`` file, from any tool
(this project's recorder, ``ros2 bag record``, Foxglove, rosbags). It returns a
:class:`tow_analysis.recording_model.Recording`: per-topic statistics, the run labels
(:mod:`tow_analysis.bag_conventions`) and the docs/design.md topics of :data:`SERIES_TOPICS`
decoded into series (:mod:`tow_analysis.cdr_columns`).

The messages of the topics decoded are decoded as they are read (:class:`Sinks`: a
:class:`tow_analysis.cdr_columns.SeriesColumns` per series topic, buffering about a megabyte of
CDR bytes at a time), so what a report holds grows with the float64 columns it keeps (32 bytes a
pose), not with the messages' bytes.

MCAP files are read by :mod:`tow_analysis.mcap_scan`, which loses only the damaged part of a
file cut short, a corrupt chunk or trailing garbage; SQLite3 bags go through rosbags'
``AnyReader``. Every problem is listed in ``Recording.problems`` naming the file (and topic), and
those that lost or spoilt data also in ``Recording.damage``; only when nothing at all can be read
is :class:`tow_analysis.errors.RecordingError` raised.

The run labels come from ``metadata.yaml`` ``custom_data``, else the copy of it inside the
``.mcap``; a label neither holds is taken from the ``/tow/run_info`` message (what is left of the
labels after a converter such as ``rosbags-convert`` dropped ``custom_data``). Also read, for
``tow bag info``: ``ros_distro``, the data files' size, and per topic its serialization format and
the QoS profiles its publishers offered (``metadata.yaml``, else the MCAP channel metadata).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import yaml

from tow_analysis.bag_conventions import (
    DESIGN_TOPICS,
    ROSBAG2_METADATA,
    RUN_INFO_TOPIC,
    RUN_INFO_TYPE,
    labels_from_custom_data,
    labels_from_mcap_metadata,
    labels_from_run_info,
    normalise_type,
    typestore,
)
from tow_analysis.cdr_columns import DiagnosticsColumns, SeriesColumns
from tow_analysis.errors import RecordingError
from tow_analysis.mcap_scan import McapScan
from tow_analysis.recording_model import CountedMessages, MessageSink, Recording, TopicStats
from tow_common.bag_replay import is_ros1_bag, ros1_refusal

#: Which series the analysis decodes: name -> (topic, expected type, fields).
SERIES_TOPICS: dict[str, tuple[str, str, tuple[str, ...]]] = {
    "towfish": ("/towfish/pose", "geometry_msgs/msg/PoseStamped", ("x", "y", "z")),
    "ship": ("/ship/pose", "geometry_msgs/msg/PoseStamped", ("x", "y", "z")),
    "sheave": ("/sheave/displacement", "geometry_msgs/msg/Vector3Stamped", ("x", "y", "z")),
    "sheave_velocity": ("/sheave/velocity", "geometry_msgs/msg/Vector3Stamped", ("x", "y", "z")),
    "winch": ("/winch/state", "sensor_msgs/msg/JointState", ("position", "velocity", "effort")),
    "setpoint": ("/winch/setpoint", "sensor_msgs/msg/JointState",
                 ("position", "velocity", "effort")),
    "angle": ("/tow/angle", "sensor_msgs/msg/JointState", ("position", "velocity", "effort")),
    "clock": ("/clock", "rosgraph_msgs/msg/Clock", ()),
}


#: Other types a body or ship position may come as (a USBL driver's, a navigation filter's):
#: their position is read as that of the PoseStamped of :data:`SERIES_TOPICS` would be.
POSITION_TYPES: frozenset[str] = frozenset({
    "geometry_msgs/msg/PointStamped",
    "geometry_msgs/msg/PoseWithCovarianceStamped",
    "nav_msgs/msg/Odometry",
})


def accepts(expected: str, msgtype: str) -> bool:
    """True when a topic of type ``msgtype`` is decoded as a series expecting ``expected``."""
    return msgtype == expected or (expected == "geometry_msgs/msg/PoseStamped"
                                   and msgtype in POSITION_TYPES)


@dataclass
class RunInfoLabels:
    """The ``/tow/run_info`` messages as they are read: the labels of the first readable one and
    why each one before it was not (only the bytes of none are kept)."""

    labels: dict[str, str] | None = None
    errors: list[str] = field(default_factory=list)

    def add(self, log_ns: int, data: bytes) -> None:
        """One message (``log_ns`` ns unused): read its labels unless some are already read."""
        if self.labels is not None:
            return
        try:
            self.labels = labels_from_run_info(data)
        except ValueError as exc:
            self.errors.append(str(exc))


class Sinks:
    """The sink of each wanted topic, made when the topic is first met (its first type decides,
    as it does the type the report checks): the series topics of :data:`SERIES_TOPICS` of a type
    they accept go to a :class:`SeriesColumns` (decoded as read), ``/diagnostics`` of its type to
    a :class:`DiagnosticsColumns`, ``/tow/run_info`` to a :class:`RunInfoLabels`; other wanted
    topics are only counted (:class:`CountedMessages`). No sink keeps CDR bytes beyond a batch."""

    def __init__(self, wanted: set[str], body_topic: str,
                 expected: dict[str, int] | None = None) -> None:
        self.wanted, self.body_topic = wanted, body_topic
        #: Messages per topic the recording says it holds (metadata.yaml), to size the columns.
        self.expected = expected or {}
        self.by_topic: dict[str, MessageSink | None] = {}

    def series_topic(self, name: str) -> str:
        """The topic series ``name`` is read from (``towfish``: the body topic)."""
        return self.body_topic if name == "towfish" else SERIES_TOPICS[name][0]

    def __call__(self, topic: str, msgtype: str) -> MessageSink | None:
        """The sink of ``topic`` (made on the first call, with that call's ``msgtype``); None
        for a topic not wanted."""
        if topic in self.by_topic:
            return self.by_topic[topic]
        sink: MessageSink | None = None
        if topic in self.wanted:
            fields: list[str] = []
            for name, (_topic, expected, names) in SERIES_TOPICS.items():
                if self.series_topic(name) == topic and accepts(expected, msgtype):
                    fields += [f for f in names if f not in fields]
            if topic == RUN_INFO_TOPIC:
                sink = RunInfoLabels()
            elif any(self.series_topic(name) == topic and accepts(v[1], msgtype)
                     for name, v in SERIES_TOPICS.items()):
                sink = SeriesColumns(topic, msgtype, tuple(fields),
                                     expected=self.expected.get(topic, 0))
            elif topic == "/diagnostics" and msgtype == DESIGN_TOPICS["/diagnostics"]:
                sink = DiagnosticsColumns(topic, msgtype)
            else:
                sink = CountedMessages(topic, msgtype)
        self.by_topic[topic] = sink
        return sink


class BagFiles(NamedTuple):
    """Where a recording's data is: its data files, storage id (``mcap`` or ``sqlite3``), the
    ``rosbag2_bagfile_information`` of its ``metadata.yaml`` (None without one), problems and
    the damage among them (unreadable metadata, listed files missing)."""

    files: list[Path]
    storage: str
    metadata: dict[str, Any] | None
    problems: list[str]
    damage: list[str]

    def labels(self) -> dict[str, str]:
        """The run labels of ``metadata.yaml`` (empty without one)."""
        return labels_from_custom_data(self.metadata.get("custom_data") if self.metadata else None)


def locate(path: Path) -> BagFiles:
    """The data files of a bag folder, a folder of ``.mcap`` files or a single file; raises
    :class:`RecordingError` when there are none."""
    problems: list[str] = []
    damage: list[str] = []
    if not path.exists():
        raise RecordingError("no such file or folder", source=str(path))
    if path.is_file():
        if path.name == "metadata.yaml":
            return locate(path.parent)
        if is_ros1_bag(path):
            raise RecordingError(ros1_refusal(path).split(": ", 1)[1], source=str(path))
        storage = "sqlite3" if path.suffix == ".db3" else "mcap"
        return BagFiles([path], storage, None, problems, damage)
    meta_file = path / "metadata.yaml"
    meta: dict[str, Any] | None = None
    if meta_file.exists():
        try:
            loaded = yaml.safe_load(meta_file.read_text(encoding="utf8"))
            meta = loaded["rosbag2_bagfile_information"]
        except (yaml.YAMLError, KeyError, TypeError) as exc:
            problems.append(f"{meta_file}: unreadable metadata ({exc}); scanning data files")
            damage.append(problems[-1])
    if meta is not None:
        storage = str(meta.get("storage_identifier", "mcap"))
        files = [path / f for f in meta.get("relative_file_paths", [])]
        missing = [f for f in files if not f.exists()]
        for f in missing:
            problems.append(f"{f}: listed in metadata.yaml but missing")
            damage.append(problems[-1])
        files = [f for f in files if f.exists()]
        if not files:
            files = sorted(path.glob("*.mcap")) + sorted(path.glob("*.db3"))
        return BagFiles(files, storage, meta, problems, damage)
    files = sorted(path.glob("*.mcap"))
    if not files:
        files = sorted(path.glob("*.db3"))
        if not files:
            raise RecordingError("no metadata.yaml and no .mcap or .db3 files", source=str(path))
        problems.append(f"{path}: no metadata.yaml (rosbag2 writes it on close: was the recorder "
                        "stopped?); read the .db3 files directly")
        damage.append(problems[-1])  # not closed: the report marks the run (its end may be cut)
        return BagFiles(files, "sqlite3", None, problems, damage)
    problems.append(f"{path}: no metadata.yaml; read the .mcap files directly")
    return BagFiles(files, "mcap", None, problems, damage)


def _read_sqlite(files: list[Path], folder: Path, sinks: Sinks,
                 stats: dict[str, TopicStats], problems: list[str], damage: list[str]) -> None:
    """Count (and hand the wanted topics to ``sinks``) a SQLite3 bag through rosbags'
    ``AnyReader``."""
    from rosbags.highlevel import AnyReader, AnyReaderError

    try:
        # A Humble bag stores no message definitions: ROS 2 Jazzy's decode its standard types.
        with AnyReader([folder], default_typestore=typestore()) as reader:
            into: dict[str, MessageSink | None] = {}
            for c in reader.connections:
                fmt = str(getattr(c.ext, "serialization_format", "cdr"))
                stats.setdefault(c.topic, TopicStats(c.topic, normalise_type(c.msgtype),
                                                     serialization_format=fmt))
                into[c.topic] = sinks(c.topic, normalise_type(c.msgtype))
            for c, ts, data in reader.messages():
                st = stats[c.topic]
                st.count += 1
                st.first_ns = ts if st.first_ns is None else min(st.first_ns, ts)
                st.last_ns = ts if st.last_ns is None else max(st.last_ns, ts)
                sink = into[c.topic]
                if sink is not None:
                    sink.add(ts, bytes(data))
    except (AnyReaderError, Exception) as exc:
        if not stats:
            source = str(files[0] if files else folder)
            raise RecordingError(f"cannot read: {exc}", source=source) from exc
        problems.append(f"{folder}: reading stopped: {exc}")
        damage.append(problems[-1])


def _read_sqlite_files(files: list[Path], sinks: Sinks, stats: dict[str, TopicStats],
                       problems: list[str], damage: list[str]) -> None:
    """Count (and hand the wanted topics to ``sinks``) rosbag2 SQLite3 files read with ``sqlite3`` itself:
    a bag without ``metadata.yaml`` (rosbag2 writes it on close, so a recorder that was killed
    leaves only the ``.db3``), which rosbags' reader refuses. Opened read-only; a file that is
    not a rosbag2 database, or cannot be read to the end, is a problem naming it."""
    import sqlite3

    for f in files:
        try:
            with sqlite3.connect(f"file:{f}?mode=ro", uri=True) as con:
                topics = {row[0]: row[1:] for row in con.execute(
                    "SELECT id, name, type, serialization_format, offered_qos_profiles FROM topics")}
                for name, msgtype, fmt, qos in topics.values():
                    stats.setdefault(name, TopicStats(name, normalise_type(msgtype),
                                                      serialization_format=fmt or "cdr",
                                                      offered_qos=_qos_list(qos)))
                into = {name: sinks(name, normalise_type(msgtype))
                        for name, msgtype, _fmt, _qos in topics.values()}
                for topic_id, ts, data in con.execute(
                        "SELECT topic_id, timestamp, data FROM messages ORDER BY timestamp"):
                    if topic_id not in topics:
                        continue
                    name = topics[topic_id][0]
                    st = stats[name]
                    st.count += 1
                    st.first_ns = ts if st.first_ns is None else min(st.first_ns, ts)
                    st.last_ns = ts if st.last_ns is None else max(st.last_ns, ts)
                    sink = into[name]
                    if sink is not None:
                        sink.add(int(ts), bytes(data))
        except sqlite3.Error as exc:
            if not stats:
                raise RecordingError(f"cannot read as a rosbag2 SQLite3 file: {exc}", source=str(f)) from exc
            problems.append(f"{f}: reading stopped: {exc}")
            damage.append(problems[-1])


def _read_mcap(files: list[Path], sinks: Sinks, rec: Recording,
               stats: dict[str, TopicStats], labels: dict[str, str]) -> dict[str, str]:
    """Scan the MCAP files into ``stats`` and ``sinks``; returns the labels (those given, else
    the first found inside a file)."""
    errors: list[RecordingError] = []
    for f in files:
        scan = McapScan(f, sinks.wanted, sinks)
        try:
            scan.run()
        except RecordingError as exc:
            errors.append(exc)
            continue
        rec.problems.extend(scan.problems)
        rec.damage.extend(scan.damage)
        rec.complete &= scan.complete
        for topic, meta in scan.channel_metadata.items():
            st = scan.stats.get(topic)
            if st is not None and not st.offered_qos:
                st.offered_qos = _qos_list(meta.get("offered_qos_profiles"))
        record = scan.metadata.get(ROSBAG2_METADATA, {})
        if rec.ros_distro is None:
            rec.ros_distro = record.get("ROS_DISTRO") or _distro_of(record)
        for topic, st in scan.stats.items():
            agg = stats.setdefault(topic, TopicStats(topic, st.msgtype, serialization_format=(
                st.serialization_format or "cdr"), offered_qos=st.offered_qos))
            agg.count += st.count
            agg.add_times(st.first_ns, st.last_ns)
        if not labels:
            labels = labels_from_mcap_metadata(scan.metadata)
    if errors and not stats:
        if len(errors) == 1:
            raise errors[0]
        raise RecordingError("; ".join(str(e) for e in errors))
    rec.problems.extend(str(e) for e in errors)
    rec.damage.extend(str(e) for e in errors)
    return labels


def _qos_list(value: Any) -> list[dict[str, Any]]:
    """QoS profiles of a ``metadata.yaml`` entry or an MCAP channel's metadata: a list (version
    9) or a YAML string of one (older bags, channels); [] when absent or unreadable."""
    if isinstance(value, str):
        try:
            value = yaml.safe_load(value) if value.strip() else []
        except yaml.YAMLError:
            return []
    return [dict(v) for v in value if isinstance(v, dict)] if isinstance(value, list) else []


def _distro_of(record: dict[str, str]) -> str | None:
    """``ros_distro`` of the metadata.yaml copy in a ``rosbag2`` MCAP metadata record."""
    try:
        inner = yaml.safe_load(record.get("serialized_metadata", "") or "")
    except yaml.YAMLError:
        return None
    distro = inner.get("ros_distro") if isinstance(inner, dict) else None
    return str(distro) if distro else None


def _labels_from_run_info(rec: Recording, sink: MessageSink | None) -> dict[str, str]:
    """The labels of the first readable ``/tow/run_info`` message ({} without one); each
    unreadable one before it is a problem."""
    if not isinstance(sink, RunInfoLabels):
        return {}
    for error in sink.errors:
        rec.problems.append(f"{rec.path}: topic {RUN_INFO_TOPIC}: {error}; ignored")
    return sink.labels or {}


def _promised_counts(metadata: dict[str, Any] | None, bag_size: int) -> dict[str, int]:
    """Messages per topic ``metadata.yaml`` lists (at most ``bag_size``, bytes: a count no file
    of that size can hold is not believed); {} without metadata."""
    out: dict[str, int] = {}
    for entry in (metadata or {}).get("topics_with_message_count", []) or []:
        try:
            name = (entry.get("topic_metadata", {}) or {}).get("name")
            count = int(entry.get("message_count", 0) or 0)
        except (AttributeError, TypeError, ValueError):
            continue
        if name and 0 < count <= bag_size:
            out[str(name)] = out.get(str(name), 0) + count
    return out


def read_recording(
    path: str | Path, *, decode: bool = True, topics: Iterable[str] | None = None,
    body_topic: str = "/towfish/pose",
) -> Recording:
    """Read a recording (see the module docstring). ``decode=False`` only counts (bag info).

    ``topics`` restricts which topics are decoded (default: the docs/design.md ones the analysis
    uses). ``body_topic`` is where the body position (series ``towfish``) is read from, in place
    of ``/towfish/pose`` (a USBL's topic). Raises :class:`RecordingError` when nothing at all is
    readable.
    """
    path = Path(path)
    bag = locate(path)
    wanted: set[str] | None
    if not decode:
        wanted = set()
    elif topics is not None:
        wanted = set(topics)
    else:
        wanted = {v[0] for v in SERIES_TOPICS.values()} | {"/diagnostics", body_topic}
    wanted.add(RUN_INFO_TOPIC)  # one message: the labels a converter may have left alone
    rec = Recording(path=path, files=bag.files, storage=bag.storage, problems=bag.problems,
                    damage=list(bag.damage), body_topic=body_topic)
    rec.bag_size = sum(f.stat().st_size for f in bag.files if f.exists())
    if bag.metadata is not None and bag.metadata.get("ros_distro"):
        rec.ros_distro = str(bag.metadata["ros_distro"])
    stats: dict[str, TopicStats] = {}
    sinks = Sinks(wanted, body_topic, _promised_counts(bag.metadata, rec.bag_size))
    labels = bag.labels()
    rec.labels_source = "custom_data" if labels else None
    if bag.storage == "sqlite3" and bag.metadata is None:  # not closed: no metadata.yaml
        rec.complete = False  # (rosbag2 writes it on close: `tow bag info` says Closed: NO)
        _read_sqlite_files(bag.files, sinks, stats, rec.problems, rec.damage)
    elif bag.storage == "sqlite3":
        folder = path if path.is_dir() else path.parent
        _read_sqlite(bag.files, folder, sinks, stats, rec.problems, rec.damage)
    else:
        labels = _read_mcap(bag.files, sinks, rec, stats, labels)
        if labels and rec.labels_source is None:
            rec.labels_source = "mcap metadata"
    if bag.metadata is not None:  # counts promised by metadata.yaml but not found (crash, cut)
        for entry in bag.metadata.get("topics_with_message_count", []) or []:
            tm = entry.get("topic_metadata", {}) or {}
            name = tm.get("name")
            if not name:
                continue
            if name not in stats:
                stats[name] = TopicStats(name, normalise_type(str(tm.get("type", ""))))
            st = stats[name]
            st.serialization_format = str(tm.get("serialization_format") or st.serialization_format)
            st.offered_qos = _qos_list(tm.get("offered_qos_profiles")) or st.offered_qos
            promised = int(entry.get("message_count", 0) or 0)
            if st.count < promised:
                rec.problems.append(
                    f"{path}: topic {name}: metadata.yaml lists {promised} messages, "
                    f"{st.count} readable"
                )
                rec.damage.append(rec.problems[-1])
    rec.topics = dict(sorted(stats.items()))
    info_stats = rec.topics.get(RUN_INFO_TOPIC)
    if info_stats is not None and info_stats.msgtype == RUN_INFO_TYPE:
        from_topic = _labels_from_run_info(rec, sinks.by_topic.get(RUN_INFO_TOPIC))
        missing = {k: v for k, v in from_topic.items() if k not in labels}
        if missing:
            labels = {**labels, **missing}
            rec.labels_source = rec.labels_source or RUN_INFO_TOPIC
    rec.labels = labels
    if decode:
        _decode_all(rec, sinks)
    return rec


def _decode_all(rec: Recording, sinks: Sinks) -> None:
    """Put the wanted :data:`SERIES_TOPICS` and ``/diagnostics`` of the right type, decoded as
    they were read, into ``rec``; a topic of another type is named in ``rec.problems`` and left
    undecoded."""
    store = typestore()
    where = rec.path
    for name, (_topic, expected, fields) in SERIES_TOPICS.items():
        topic = sinks.series_topic(name)
        if topic not in sinks.wanted:
            continue
        st = rec.topics.get(topic)
        if st is None:
            continue
        if not accepts(expected, st.msgtype):
            known = "" if st.msgtype in store.types else " (unknown type)"
            rec.problems.append(
                f"{where}: topic {topic} has type {st.msgtype}{known}, expected {expected}; "
                "not decoded"
            )
            continue
        sink = sinks.by_topic.get(topic)
        if not isinstance(sink, SeriesColumns) or not len(sink):
            continue
        before = len(rec.problems)
        rec.series[name] = sink.series(rec.problems, where, fields)
        rec.damage.extend(rec.problems[before:])  # messages that could not be decoded
    sink = sinks.by_topic.get("/diagnostics")
    st = rec.topics.get("/diagnostics")
    if isinstance(sink, DiagnosticsColumns | CountedMessages) and sink.count and st is not None:
        if st.msgtype == DESIGN_TOPICS["/diagnostics"] and isinstance(sink, DiagnosticsColumns):
            rec.diagnostics = sink.diagnostics(rec.problems, where)
        else:
            rec.problems.append(f"{where}: topic /diagnostics has type {st.msgtype}; not decoded")
