"""`tow report` holds decoded columns, not the recording's CDR bytes (docs/reliability.md, "Memory
on long recordings"), and decoding in batches gives what decoding all at once gives.

The payload check counts the bytes objects held in lists when the reader has read the whole
recording and not yet made the series (just after ``McapScan.run``, ``_read_sqlite``,
``_read_sqlite_files``): the reader that kept every payload until decoding (``RawMessages``) held
them all there. No timing and no process memory is measured.
"""

from __future__ import annotations

import gc
import math
import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from rosbags.rosbag2 import StoragePlugin, Writer

from tow_analysis import bag_reader, cdr_columns, mcap_scan
from tow_analysis.bag_conventions import DESIGN_TOPICS, typestore
from tow_analysis.bag_reader import SERIES_TOPICS, read_recording
from tow_analysis.bag_writer import BagWriter
from tow_analysis.mcap_scan import scan_mcap
from tow_analysis.recording_model import Recording
from tow_analysis.synthetic_recording import clock_cdr, pose_stamped_cdr, synthetic_run
from tow_common.ros_cdr import encode_joint_state, encode_vector3_stamped

#: The topics the report decodes (their payloads are what must not accumulate).
DECODED = {topic for topic, _type, _fields in SERIES_TOPICS.values()} | {"/diagnostics"}


def _payload_bytes_in_lists() -> int:
    """Bytes of every ``bytes`` object (longer than 8 bytes) held in a list, after a collection."""
    gc.collect()
    total = 0
    for obj in gc.get_objects():
        if type(obj) is list:
            total += sum(len(x) for x in obj if type(x) is bytes and len(x) > 8)
    return total


def _decoded_payload_bytes(mcap: Path) -> int:
    """Bytes of the CDR payloads of :data:`DECODED` topics in one MCAP file."""
    scan = scan_mcap(mcap, DECODED)
    return sum(len(d) for raw in scan.raw.values() for d in raw.data)


def _held_after_reading(monkeypatch: pytest.MonkeyPatch, owner: Any, name: str,
                        path: Path) -> tuple[int, Recording]:
    """(payload bytes held in lists once ``owner.name``, the reading step, returns; the
    recording read), with the decoding batches small (8 kB) so the small test bag spans many."""
    monkeypatch.setattr(cdr_columns, "BATCH_BYTES", 8192, raising=False)
    held: list[int] = []
    step: Callable[..., Any] = getattr(owner, name)

    def measured(*args: Any, **kwargs: Any) -> Any:
        out = step(*args, **kwargs)
        held.append(_payload_bytes_in_lists())
        return out

    monkeypatch.setattr(owner, name, measured)
    rec = read_recording(path)
    assert held, f"{name} was not called"
    return max(held), rec


@pytest.fixture(scope="module")
def run_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """60 s of the docs/design.md topics at 100 Hz (42 000 messages, some 3 MB of payloads)."""
    return synthetic_run(tmp_path_factory.mktemp("memory") / "run", duration_s=60.0,
                         rate_hz=100.0, method="none")


def _as_sqlite(mcap: Path, out: Path) -> Path:
    """The same messages as a rosbag2 SQLite3 bag (rosbags' writer, metadata.yaml written)."""
    scan = scan_mcap(mcap, None)
    merged = sorted((t, topic, d) for topic, raw in scan.raw.items()
                    for t, d in zip(raw.log_ns, raw.data, strict=True))
    store = typestore()
    with Writer(out, version=9, storage_plugin=StoragePlugin.SQLITE3) as writer:
        conns = {topic: writer.add_connection(topic, st.msgtype, typestore=store)
                 for topic, st in scan.stats.items()}
        for t, topic, data in merged:
            writer.write(conns[topic], t, data)
    return out


def test_mcap_reading_keeps_no_payloads(monkeypatch: pytest.MonkeyPatch, run_bag: Path) -> None:
    mcap = next(run_bag.glob("*.mcap"))
    total = _decoded_payload_bytes(mcap)
    held, rec = _held_after_reading(monkeypatch, mcap_scan.McapScan, "run", run_bag)
    assert total > 2_000_000
    # at most the batches not yet decoded (8 kB a topic), not the recording's payloads
    assert held < total / 10, f"{held} of {total} payload bytes still held after the scan"
    assert len(rec.series["towfish"]) == 6000 and len(rec.diagnostics) == 60


@pytest.mark.parametrize("closed", [True, False], ids=["closed", "no_metadata"])
def test_sqlite_reading_keeps_no_payloads(monkeypatch: pytest.MonkeyPatch, run_bag: Path,
                                          tmp_path: Path, closed: bool) -> None:
    bag = _as_sqlite(next(run_bag.glob("*.mcap")), tmp_path / "db3")
    if not closed:  # a recorder that was killed leaves no metadata.yaml: read with sqlite3
        (bag / "metadata.yaml").unlink()
    total = _decoded_payload_bytes(next(run_bag.glob("*.mcap")))
    step = "_read_sqlite" if closed else "_read_sqlite_files"
    held, rec = _held_after_reading(monkeypatch, bag_reader, step, bag)
    assert held < total / 10, f"{held} of {total} payload bytes still held after {step}"
    assert len(rec.series["towfish"]) == 6000 and len(rec.diagnostics) == 60


def test_series_storage_is_numeric(run_bag: Path) -> None:
    """The report's sink of a series topic keeps float64 columns and at most a batch of bytes."""
    sinks = bag_reader.Sinks({"/towfish/pose", "/winch/state", "/diagnostics"}, "/towfish/pose")
    scan = mcap_scan.McapScan(next(run_bag.glob("*.mcap")), sinks.wanted, sinks)
    scan.run()
    pose = sinks.by_topic["/towfish/pose"]
    assert isinstance(pose, cdr_columns.SeriesColumns)
    assert pose.count == 6000 and pose.held_bytes < cdr_columns.BATCH_BYTES + 200
    assert isinstance(sinks.by_topic["/diagnostics"], cdr_columns.DiagnosticsColumns)
    assert not any(hasattr(s, "data") for s in scan.raw.values())  # no RawMessages


def _odd_bag(path: Path, *, zero_stamps: bool = False) -> Path:
    """A bag whose decoding depends on grouping: big-endian and undecodable poses among good
    ones, a JointState of the same length naming another joint (the first message of a length
    gives the layout), ones with fewer or more joints, an infinite coordinate."""
    store = typestore()
    types = store.types
    with BagWriter(path) as bag:
        for topic in ("/towfish/pose", "/winch/state", "/clock", "/sheave/displacement"):
            bag.add_topic(topic, DESIGN_TOPICS[topic])
        for i in range(1200):
            t = 0.0 if zero_stamps else i / 100.0
            sec, nsec = int(t), round((t - int(t)) * 1e9)
            log = 1_700_000_000_000_000_000 + i * 10_000_000
            x, z = -60.0 + 0.5 * math.sin(i / 50), -40.0 + 0.8 * math.cos(i / 50)
            if i == 333:
                x = math.inf
            if i % 97 == 5:  # big-endian
                stamp = types["builtin_interfaces/msg/Time"](sec=sec, nanosec=nsec)
                msg = types["geometry_msgs/msg/PoseStamped"](
                    header=types["std_msgs/msg/Header"](stamp=stamp, frame_id="seakeeping"),
                    pose=types["geometry_msgs/msg/Pose"](
                        position=types["geometry_msgs/msg/Point"](x=x, y=0.0, z=z),
                        orientation=types["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0,
                                                                          w=1.0)))
                data = bytes(store.serialize_cdr(msg, "geometry_msgs/msg/PoseStamped",
                                                 little_endian=False))
            elif i % 131 == 7:
                data = b"\x00\x01\x00\x00" + bytes(10)  # undecodable
            else:
                data = pose_stamped_cdr(t, "seakeeping", (x, 0.0, z))
            bag.write("/towfish/pose", log, data)
            if i % 50 == 3:
                js = encode_joint_state(sec, nsec, "", ["drum", "winch"], [9.0, 0.1 * i],
                                        [0.0, 0.0], [1.0, 1.0])
            elif i % 70 == 4:
                js = encode_joint_state(sec, nsec, "", ["winch"], [0.1 * i], [], [])
            elif i % 90 == 6:  # same length as the others, another joint's name
                js = encode_joint_state(sec, nsec, "", ["winxh"], [0.1 * i], [0.0], [1.0])
            else:
                js = encode_joint_state(sec, nsec, "", ["winch"], [0.1 * i], [0.0], [1.0])
            bag.write("/winch/state", log, js)
            bag.write("/clock", log, clock_cdr(t))
            bag.write("/sheave/displacement", log,
                      encode_vector3_stamped(sec, nsec, "seakeeping", (0.1, 0.0, 0.2)))
    return path


def _same(a: Recording, b: Recording) -> None:
    assert a.problems == b.problems and a.damage == b.damage
    assert a.series.keys() == b.series.keys()
    for name, s in a.series.items():
        other = b.series[name]
        assert s.t.tobytes() == other.t.tobytes(), name
        assert list(s.columns) == list(other.columns), name
        for col, v in s.columns.items():
            assert v.dtype == other[col].dtype and v.tobytes() == other[col].tobytes(), (name, col)


@pytest.mark.parametrize("zero_stamps", [False, True], ids=["stamped", "zero_stamps"])
def test_batches_decode_as_one(monkeypatch: pytest.MonkeyPatch, tmp_path: Path,
                               zero_stamps: bool) -> None:
    """Every message its own batch, or a few per batch, reads bit for bit as the whole topic in
    one batch (:func:`cdr_columns.decode_series`, the decoding before the batches)."""
    bag = _odd_bag(tmp_path / "odd", zero_stamps=zero_stamps)
    monkeypatch.setattr(cdr_columns, "BATCH_BYTES", 1 << 62, raising=False)
    whole = read_recording(bag)
    assert any("could not be decoded" in p for p in whole.problems)
    assert np.isnan(whole.series["winch"]["velocity"]).any()  # the one-joint messages
    for batch in (1, 700, 5000):
        monkeypatch.setattr(cdr_columns, "BATCH_BYTES", batch, raising=False)
        _same(whole, read_recording(bag))
    copy = tmp_path / "copy"
    shutil.copytree(bag, copy)
    (copy / "metadata.yaml").unlink()  # a folder of .mcap files: same series, other problems
    assert read_recording(copy).series.keys() == whole.series.keys()
