"""CDR messages -> numpy columns: vectorised decoding of fixed-layout messages, rosbags fallback.

Messages of one topic with the same byte length share one CDR layout (little-endian XCDR1), so
their fields are sliced out of one ``(n, length)`` uint8 array instead of being deserialised one
by one:

* ``geometry_msgs/PoseStamped``: stamp at bytes 4-12, position x y z in the 56 bytes before the
  end (then the orientation quaternion);
* ``geometry_msgs/Vector3Stamped``: stamp, vector x y z in the last 24 bytes;
* ``rosgraph_msgs/Clock``: 12 bytes, the stamp;
* the body position also as ``geometry_msgs/PointStamped``, ``PoseWithCovarianceStamped`` or
  ``nav_msgs/Odometry`` (a USBL's types, :data:`tow_analysis.bag_reader.POSITION_TYPES`): through
  rosbags, :func:`position_of`;
* ``sensor_msgs/JointState``: the offsets of element ``k`` (the joint named in
  :data:`JOINT_NAMES`, else the first) of position, velocity and effort are found by walking the
  first message, and every message of the group is checked to have the same sequence counts.

Anything else (big-endian, other layouts, other types) goes through rosbags' deserialiser, as do
the ``/diagnostics`` arrays (:func:`decode_diagnostics`). The report's reader feeds the messages
as it reads them to a :class:`SeriesColumns` (decoded a batch of about a megabyte at a time into
float64 columns, the bytes then dropped; the same series as :func:`decode_series` on all of them)
and a :class:`DiagnosticsColumns`. Times are s (the header stamp, or the
receive time when all stamps are zero), positions m, angles rad, as recorded.
"""

from __future__ import annotations

from array import array
from collections.abc import Iterator
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from tow_analysis.bag_conventions import typestore
from tow_analysis.recording_model import Diagnostic, FloatArray, RawMessages, Series
from tow_common.joint_state import joint_index

#: Joint name expected in each JointState topic (the first joint is used if it is absent).
JOINT_NAMES = {"/winch/state": "winch", "/winch/setpoint": "winch", "/tow/angle": "tow_line"}


def _u32(b: bytes, o: int) -> int:
    """Little-endian uint32 at byte ``o``."""
    return int.from_bytes(b[o : o + 4], "little")


def _string(b: bytes, o: int) -> tuple[str, int]:
    """(CDR string at byte ``o``: uint32 length with the NUL, then the bytes; offset after it)."""
    n = _u32(b, o)
    if o + 4 + n > len(b):
        raise ValueError("string runs past the end of its message")
    return b[o + 4 : o + 4 + n].decode("utf8", errors="replace"), o + 4 + n


def _stamps(arr: NDArray[np.uint8]) -> FloatArray:
    """Header stamps (s) of a group of equal-length messages, from bytes 4-12."""
    sec = arr[:, 4:8].copy().view("<i4")[:, 0].astype(float)
    nsec = arr[:, 8:12].copy().view("<u4")[:, 0].astype(float)
    return sec + 1e-9 * nsec


def _f64(arr: NDArray[np.uint8], offset: int) -> FloatArray:
    """The little-endian float64 column at byte ``offset`` of a group of messages."""
    return arr[:, offset : offset + 8].copy().view("<f8")[:, 0]


def _by_length(data: list[bytes]) -> Iterator[tuple[NDArray[np.intp], NDArray[np.uint8]]]:
    """Groups of equal-length messages: (indices, (n, L) uint8 array)."""
    lengths = np.fromiter((len(d) for d in data), dtype=np.int64, count=len(data))
    for L in np.unique(lengths):
        idx = np.flatnonzero(lengths == L)
        if len(idx) == len(data):
            joined = b"".join(data)
        else:
            joined = b"".join([data[i] for i in idx])
        yield idx, np.frombuffer(joined, dtype=np.uint8).reshape(len(idx), int(L))


def _joint_layout(msg: bytes, want: str | None) -> tuple[list[int], list[int], int] | None:
    """Offsets of position/velocity/effort element ``k`` (joint ``want`` or 0) in one
    JointState message, the offsets of the three count fields, and k; None if absent."""
    o = 4 + 8
    o += 4 + _u32(msg, o)  # frame_id
    o += -(o - 4) % 4
    n_names = _u32(msg, o)
    o += 4
    names = []
    for _ in range(n_names):
        o += -(o - 4) % 4
        s, o = _string(msg, o)
        names.append(s.rstrip("\x00"))
    k = joint_index(names, want) if want is not None else 0
    if k is None:
        return None
    data_offsets, count_offsets = [], []
    for _ in range(3):
        o += -(o - 4) % 4
        n = _u32(msg, o)
        count_offsets.append(o)
        o += 4
        if n:
            o += -(o - 4) % 8
        data_offsets.append(o + 8 * k if n > k else -1)
        o += 8 * n
    if o != len(msg):
        return None
    return data_offsets, count_offsets, k


def position_of(msg: object) -> object | None:
    """The point (x, y, z, m) a message carries: ``vector`` of a Vector3Stamped, ``point`` of a
    PointStamped, ``pose.position`` of a PoseStamped, ``pose.pose.position`` of a
    PoseWithCovarianceStamped or nav_msgs/Odometry (what a USBL driver publishes); None if none."""
    for path in (("pose", "position"), ("pose", "pose", "position"), ("point",), ("vector",)):
        value: object | None = msg
        for name in path:
            value = getattr(value, name, None)
        if value is not None and hasattr(value, "x"):
            return value
    return None


#: Payload bytes a :class:`SeriesColumns` buffers before decoding them as one batch (and
#: releasing them): large enough for the vectorised decoding to pay (some 13 000 poses), small
#: enough that the buffers of all topics stay a few MB whatever the recording's length.
BATCH_BYTES = 1 << 20


#: A JointState layout (:func:`_joint_layout`, None: none) and the bytes of the message it was
#: found in, per message length: what the first message of that length on the topic says.
JointLayouts = dict[int, tuple[tuple[list[int], list[int], int] | None, bytes]]


def _decode_batch(
    data: list[bytes], msgtype: str, topic: str, fields: tuple[str, ...],
    layouts: JointLayouts | None = None,
) -> tuple[FloatArray, dict[str, FloatArray], int]:
    """Per message of ``data`` (in order): stamp (s), the ``fields`` columns (NaN where a message
    has none), and how many messages could not be decoded at all (stamp NaN). Vectorised per
    group of equal length, rosbags for the odd ones (the module docstring). A JointState group
    takes its layout from the first message of its length in ``layouts`` (filled in here from
    the group's first message when absent), so that a topic read in batches is read as it is in
    one: by the first message of each length of the whole topic."""
    layouts = {} if layouts is None else layouts
    n = len(data)
    t = np.full(n, np.nan)
    cols = {f: np.full(n, np.nan) for f in fields}
    odd: list[int] = []
    for idx, arr in _by_length(data):
        if arr.shape[1] < 12 or arr[0, 1] != 1 or not (arr[:, 1] == 1).all():
            odd.extend(idx.tolist())  # big-endian or tiny: rare, leave to rosbags
            continue
        L = arr.shape[1]
        if msgtype == "geometry_msgs/msg/PoseStamped" and L >= 4 + 12 + 56:
            t[idx] = _stamps(arr)
            for j, f in enumerate(fields):
                cols[f][idx] = _f64(arr, L - 56 + 8 * j)
        elif msgtype == "geometry_msgs/msg/Vector3Stamped" and L >= 4 + 12 + 24:
            t[idx] = _stamps(arr)
            for j, f in enumerate(fields):
                cols[f][idx] = _f64(arr, L - 24 + 8 * j)
        elif msgtype == "rosgraph_msgs/msg/Clock" and L == 12:
            t[idx] = _stamps(arr)
        elif msgtype == "sensor_msgs/msg/JointState":
            if L not in layouts:
                try:
                    found = _joint_layout(data[idx[0]], JOINT_NAMES.get(topic))
                except (ValueError, IndexError):
                    found = None
                layouts[L] = (found, data[idx[0]])
            layout = layouts[L][0]
            first = np.frombuffer(layouts[L][1], dtype=np.uint8)
            same = layout is not None and all(
                (arr[:, c : c + 4] == first[c : c + 4]).all() for c in layout[1]
            )
            if not same or layout is None:
                odd.extend(idx.tolist())
                continue
            t[idx] = _stamps(arr)
            for f, off in zip(fields, layout[0], strict=True):
                if off >= 0:
                    cols[f][idx] = _f64(arr, off)
        else:
            odd.extend(idx.tolist())
    bad = 0
    if odd:
        store = typestore()
        for i in odd:
            try:
                msg = store.deserialize_cdr(data[i], msgtype)
            except Exception:
                bad += 1
                continue
            stamp = getattr(getattr(msg, "header", None), "stamp", None) or getattr(msg, "clock", None)
            if stamp is not None:
                t[i] = stamp.sec + 1e-9 * stamp.nanosec
            if msgtype.endswith("/JointState"):
                names = list(msg.name)
                want = JOINT_NAMES.get(topic)
                k = joint_index(names, want) if want is not None else 0
                for f in fields:
                    arr_f = getattr(msg, f)
                    if k is not None and len(arr_f) > k:
                        cols[f][i] = float(arr_f[k])
            else:
                vec = position_of(msg)
                if vec is not None:
                    for f in fields:
                        cols[f][i] = float(getattr(vec, f))
    return t, cols, bad


def _grown(column: FloatArray, filled: int, size: int) -> FloatArray:
    """A column of capacity ``size`` holding the first ``filled`` values of ``column``."""
    out = np.empty(size)
    out[:filled] = column[:filled]
    return out


class SeriesColumns:
    """One topic's messages decoded as they are read: float64 columns, not CDR bytes.

    :meth:`add` buffers the payloads until :data:`BATCH_BYTES` are held, then decodes them as one
    batch (:func:`_decode_batch`) into float64 columns, in the order the messages came, and drops
    the bytes: what is kept is 8 bytes a message for the stamp and for each of ``fields`` (32 B a
    pose), plus the receive time (8 B) only as long as every stamp so far is zero (then the
    receive times stand in for them, as :func:`decode_series` always did). The columns are
    allocated for ``expected`` messages (the count metadata.yaml promises; the pages of messages
    that never come are never touched) and doubled when more come, so they are not copied as
    they grow and are, in time order (the usual case), the series' own arrays.
    :meth:`series` gives what :func:`decode_series` gives on all the messages at once.
    """

    __slots__ = ("_bad", "_cols", "_layouts", "_log", "_n", "_pending", "_pending_bytes",
                 "_pending_log", "_stamped", "_t", "batch_bytes", "count", "fields", "msgtype",
                 "topic")

    def __init__(self, topic: str, msgtype: str, fields: tuple[str, ...],
                 batch_bytes: int | None = None, expected: int = 0) -> None:
        self.topic, self.msgtype, self.fields = topic, msgtype, fields
        self.batch_bytes = BATCH_BYTES if batch_bytes is None else batch_bytes
        self.count = 0  # messages added
        self._pending: list[bytes] = []
        self._pending_log: array[int] = array("q")
        self._pending_bytes = 0
        self._n = 0  # messages decoded into the columns
        size = max(0, expected)
        self._t: FloatArray = np.empty(size)  # capacity size; [:_n] filled
        self._cols: dict[str, FloatArray] = {f: np.empty(size) for f in fields}
        self._log: array[int] | None = array("q")  # receive times ns, while all stamps are zero
        self._stamped = False  # some decoded stamp is not zero
        self._bad = 0
        self._layouts: JointLayouts = {}  # the first JointState of each length (a few)

    def __len__(self) -> int:
        return self.count

    def add(self, log_ns: int, data: bytes) -> None:
        """One message: receive time ``log_ns`` (ns) and its CDR bytes (decoded, then released,
        once :attr:`batch_bytes` are buffered)."""
        self._pending.append(data)
        self._pending_log.append(log_ns)
        self._pending_bytes += len(data)
        self.count += 1
        if self._pending_bytes >= self.batch_bytes:
            self.flush()

    @property
    def held_bytes(self) -> int:
        """CDR bytes buffered and not yet decoded (at most about :attr:`batch_bytes`)."""
        return self._pending_bytes

    def flush(self) -> None:
        """Decode the buffered messages into the columns and release their bytes."""
        if not self._pending:
            return
        t, cols, bad = _decode_batch(self._pending, self.msgtype, self.topic, self.fields,
                                     self._layouts)
        self._bad += bad
        if not self._stamped and np.nanmax(np.abs(t), initial=0.0) != 0.0:
            self._stamped, self._log = True, None
        if self._log is not None:
            self._log.extend(self._pending_log)
        n, m = self._n, len(t)
        if n + m > len(self._t):  # more than expected: double the capacity
            size = max(2 * len(self._t), n + m, 1024)
            self._t = _grown(self._t, n, size)
            self._cols = {f: _grown(v, n, size) for f, v in self._cols.items()}
        self._t[n : n + m] = t
        for f in self.fields:
            self._cols[f][n : n + m] = cols[f]
        self._n = n + m
        self._pending, self._pending_log, self._pending_bytes = [], array("q"), 0

    def series(self, problems: list[str], where: Path,
               fields: tuple[str, ...] | None = None) -> Series:
        """The messages as a :class:`Series` sorted by time (s) with the ``fields`` columns
        (default all of :attr:`fields`); the undecodable ones are dropped and counted in
        ``problems`` (naming ``where``), as :func:`decode_series` does."""
        self.flush()
        fields = self.fields if fields is None else fields
        n = self.count
        if self._bad:
            problems.append(f"{where}: topic {self.topic}: {self._bad} of {n} messages could not "
                            f"be decoded as {self.msgtype}; dropped")
        t = self._t[:n]
        if n and self._log is not None:  # header stamps all zero: use receive time
            t = np.asarray(self._log, dtype=np.int64) * 1e-9
        cols = {f: self._cols[f][:n] for f in fields}
        keep = np.isfinite(t)
        for v in cols.values():
            keep &= np.isfinite(v) | np.isnan(v)
        if not keep.all():
            t, cols = t[keep], {k: v[keep] for k, v in cols.items()}
        if t.size > 1 and not (t[1:] >= t[:-1]).all():  # (a stable sort of sorted t is no-op)
            order = np.argsort(t, kind="stable")
            t, cols = t[order], {k: v[order] for k, v in cols.items()}
        # in time order and all kept (the usual case): the series are views of the columns
        return Series(self.topic, t, cols)


def decode_series(
    raw: RawMessages, fields: tuple[str, ...], problems: list[str], where: Path
) -> Series:
    """One topic's messages as a :class:`Series` sorted by time (s), with the ``fields`` columns
    (x y z of a pose or vector, m; position velocity effort of a joint). Vectorised, with rosbags
    as the fallback for odd messages; messages nothing can read are dropped and counted in
    ``problems`` (naming ``where``). All the messages are decoded as one batch (the reader feeds
    a :class:`SeriesColumns` instead, which holds no CDR bytes)."""
    columns = SeriesColumns(raw.topic, raw.msgtype, fields, batch_bytes=1 << 62)
    for log, data in zip(raw.log_ns, raw.data, strict=True):
        columns.add(log, data)
    return columns.series(problems, where)


class DiagnosticsColumns:
    """A ``/diagnostics`` topic decoded as it is read: each ``DiagnosticArray`` is deserialised
    when it comes and only its statuses (:class:`Diagnostic`) are kept, not its bytes."""

    __slots__ = ("bad", "count", "msgtype", "statuses", "topic")

    def __init__(self, topic: str, msgtype: str) -> None:
        self.topic, self.msgtype = topic, msgtype
        self.statuses: list[Diagnostic] = []
        self.count = 0
        self.bad = 0  # arrays that could not be deserialised

    def __len__(self) -> int:
        return self.count

    def add(self, log_ns: int, data: bytes) -> None:
        """One array: receive time ``log_ns`` (ns, the time of a status whose array has no
        stamp) and its CDR bytes."""
        self.count += 1
        try:
            msg = typestore().deserialize_cdr(data, self.msgtype)
        except Exception:
            self.bad += 1
            return
        t = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec or log_ns * 1e-9
        for s in msg.status:
            level = s.level if isinstance(s.level, int) else int.from_bytes(bytes(s.level), "little")
            self.statuses.append(
                Diagnostic(t, level, s.name, s.message, {kv.key: kv.value for kv in s.values}))

    def diagnostics(self, problems: list[str], where: Path) -> list[Diagnostic]:
        """Every status, in the order read; the arrays that could not be deserialised are
        counted in ``problems`` (naming ``where``)."""
        if self.bad:
            problems.append(f"{where}: topic {self.topic}: {self.bad} messages could not be decoded")
        return self.statuses


def decode_diagnostics(raw: RawMessages, problems: list[str], where: Path) -> list[Diagnostic]:
    """Every status of a ``/diagnostics`` topic (time s: the array's stamp, else the receive
    time); arrays that cannot be deserialised are counted in ``problems``."""
    columns = DiagnosticsColumns(raw.topic, raw.msgtype)
    for log, data in zip(raw.log_ns, raw.data, strict=True):
        columns.add(log, data)
    return columns.diagnostics(problems, where)
