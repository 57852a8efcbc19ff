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
the ``/diagnostics`` arrays (:func:`decode_diagnostics`). Times are s (the header stamp, or the
receive time when all stamps are zero), positions m, angles rad, as recorded.
"""

from __future__ import annotations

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


def decode_series(
    raw: RawMessages, fields: tuple[str, ...], problems: list[str], where: Path
) -> Series:
    """One topic's messages as a :class:`Series` sorted by time (s), with the ``fields`` columns
    (x y z of a pose or vector, m; position velocity effort of a joint). Vectorised, with rosbags
    as the fallback for odd messages; messages nothing can read are dropped and counted in
    ``problems`` (naming ``where``)."""
    n = len(raw.data)
    t = np.full(n, np.nan)
    cols = {f: np.full(n, np.nan) for f in fields}
    log_t = np.asarray(raw.log_ns, dtype=np.int64) * 1e-9
    odd: list[int] = []
    for idx, arr in _by_length(raw.data):
        if arr.shape[1] < 12 or arr[0, 1] != 1 or not (arr[:, 1] == 1).all():
            odd.extend(idx.tolist())  # big-endian or tiny: rare, leave to rosbags
            continue
        L = arr.shape[1]
        if raw.msgtype == "geometry_msgs/msg/PoseStamped" and L >= 4 + 12 + 56:
            t[idx] = _stamps(arr)
            for j, f in enumerate(fields):
                cols[f][idx] = _f64(arr, L - 56 + 8 * j)
        elif raw.msgtype == "geometry_msgs/msg/Vector3Stamped" and L >= 4 + 12 + 24:
            t[idx] = _stamps(arr)
            for j, f in enumerate(fields):
                cols[f][idx] = _f64(arr, L - 24 + 8 * j)
        elif raw.msgtype == "rosgraph_msgs/msg/Clock" and L == 12:
            t[idx] = _stamps(arr)
        elif raw.msgtype == "sensor_msgs/msg/JointState":
            try:
                layout = _joint_layout(raw.data[idx[0]], JOINT_NAMES.get(raw.topic))
            except (ValueError, IndexError):
                layout = None
            first = arr[0]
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
    if odd:
        store = typestore()
        bad = 0
        for i in odd:
            try:
                msg = store.deserialize_cdr(raw.data[i], raw.msgtype)
            except Exception:
                bad += 1
                continue
            stamp = getattr(getattr(msg, "header", None), "stamp", None) or getattr(msg, "clock", None)
            if stamp is not None:
                t[i] = stamp.sec + 1e-9 * stamp.nanosec
            if raw.msgtype.endswith("/JointState"):
                names = list(msg.name)
                want = JOINT_NAMES.get(raw.topic)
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
        if bad:
            problems.append(f"{where}: topic {raw.topic}: {bad} of {n} messages could not be "
                            f"decoded as {raw.msgtype}; dropped")
    if n and np.nanmax(np.abs(t), initial=0.0) == 0.0:
        t = log_t.copy()  # header stamps all zero: use receive time
    keep = np.isfinite(t)
    for v in cols.values():
        keep &= np.isfinite(v) | np.isnan(v)
    order = np.argsort(t[keep], kind="stable")
    return Series(raw.topic, t[keep][order], {k: v[keep][order] for k, v in cols.items()})


def decode_diagnostics(raw: RawMessages, problems: list[str], where: Path) -> list[Diagnostic]:
    """Every status of a ``/diagnostics`` topic (time s: the array's stamp, else the receive
    time); arrays that cannot be deserialised are counted in ``problems``."""
    store = typestore()
    out: list[Diagnostic] = []
    bad = 0
    for data, log in zip(raw.data, raw.log_ns, strict=True):
        try:
            msg = store.deserialize_cdr(data, raw.msgtype)
        except Exception:
            bad += 1
            continue
        t = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec or log * 1e-9
        for s in msg.status:
            level = s.level if isinstance(s.level, int) else int.from_bytes(bytes(s.level), "little")
            out.append(Diagnostic(t, level, s.name, s.message, {kv.key: kv.value for kv in s.values}))
    if bad:
        problems.append(f"{where}: topic {raw.topic}: {bad} messages could not be decoded")
    return out
