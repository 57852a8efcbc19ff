"""Reading recordings of any origin, and damaged ones (no ROS needed)."""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np
import pytest
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import Writer
from rosbags.rosbag2.writer import StoragePlugin

from tow_analysis.bag_conventions import typestore
from tow_analysis.bag_reader import read_recording
from tow_analysis.bag_repair import copy_readable
from tow_analysis.bag_writer import BagWriter
from tow_analysis.errors import RecorderError, RecordingError
from tow_analysis.recording_model import method_from_name
from tow_analysis.rolling_ellipse import RollingEllipse, pose_xz_from_cdr
from tow_analysis.synthetic_recording import pose_stamped_cdr, synthetic_run
from tow_common.ros_cdr import encode_joint_state


@pytest.fixture(scope="module")
def run_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return synthetic_run(tmp_path_factory.mktemp("bags") / "run_none", duration_s=20.0,
                         method="none", scenario="unit")


def test_synthetic_bag_reads_back_exactly(run_bag: Path) -> None:
    rec = read_recording(run_bag)
    assert rec.complete and rec.problems == []
    assert rec.labels == {"method": "none", "scenario": "unit"}
    body = rec.series["towfish"]
    assert len(body) == 2000
    assert body.t[1] - body.t[0] == pytest.approx(0.01, abs=1e-9)
    # sheave x = 0.375 sin(w t) with w = 2 pi / 8
    sheave = rec.series["sheave"]
    w = 2 * math.pi / 8.0
    assert sheave["x"] == pytest.approx(0.375 * np.sin(w * sheave.t), abs=1e-9)
    assert rec.series["angle"]["position"][0] == pytest.approx(math.radians(35.0) + 0.05 * math.sin(1.0))
    assert rec.series["winch"]["effort"][0] == 1.0
    assert rec.topics["/towfish/pose"].rate_hz == pytest.approx(100.0, rel=1e-6)
    assert rec.steady() == {"trail_m": 60.0, "depth_m": 42.0, "top_angle_deg": 35.0,
                            "top_tension_n": 2500.0}


def test_rosbags_reads_our_bag_and_agrees(run_bag: Path) -> None:
    with AnyReader([run_bag]) as reader:
        conns = [c for c in reader.connections if c.topic == "/towfish/pose"]
        msgs = [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages(conns)]
    ours = read_recording(run_bag).series["towfish"]
    assert len(msgs) == len(ours)
    assert [m.pose.position.z for m in msgs[:50]] == pytest.approx(ours["z"][:50].tolist())


def test_bare_mcap_file_keeps_labels(run_bag: Path) -> None:
    rec = read_recording(run_bag / f"{run_bag.name}.mcap")
    assert rec.method == "none"
    assert len(rec.series["towfish"]) == 2000


def write_other_tool_bag(path: Path, storage: StoragePlugin) -> None:
    """A bag written by plain rosbags (uncompressed MCAP or SQLite3), no labels."""
    store = typestore()
    with Writer(path, version=9, storage_plugin=storage) as w:
        conn = w.add_connection("/towfish/pose", "geometry_msgs/msg/PoseStamped", typestore=store)
        odd = w.add_connection("/custom/thing", "std_msgs/msg/String", typestore=store)
        for i in range(100):
            t = 0.1 * i
            w.write(conn, int(t * 1e9), pose_stamped_cdr(t, "map", (math.cos(t), 0.0, math.sin(t))))
            w.write(odd, int(t * 1e9), store.serialize_cdr(
                store.types["std_msgs/msg/String"](data="x" * i), "std_msgs/msg/String"))


@pytest.mark.parametrize("storage", [StoragePlugin.MCAP, StoragePlugin.SQLITE3])
def test_bags_from_other_tools(tmp_path: Path, storage: StoragePlugin) -> None:
    path = tmp_path / "rigorous_sheave"
    write_other_tool_bag(path, storage)
    rec = read_recording(path)
    assert rec.topics["/custom/thing"].count == 100
    assert rec.topics["/custom/thing"].msgtype == "std_msgs/msg/String"
    assert len(rec.series["towfish"]) == 100
    assert rec.series["towfish"]["x"][10] == pytest.approx(math.cos(1.0))
    assert rec.method == "rigorous_sheave"  # from the folder name
    assert "sheave" not in rec.series


def test_mcap_library_writer_file(tmp_path: Path) -> None:
    """A file from the `mcap` writer (as Foxglove tools write them), zstd chunks with CRCs."""
    from mcap.well_known import MessageEncoding, SchemaEncoding
    from mcap.writer import CompressionType
    from mcap.writer import Writer as McapWriter

    store = typestore()
    msgdef, _ = store.generate_msgdef("geometry_msgs/msg/PoseStamped", ros_version=2)
    path = tmp_path / "foxglove.mcap"
    with path.open("wb") as f:
        w = McapWriter(f, compression=CompressionType.ZSTD, chunk_size=2048)
        w.start(profile="ros2", library="test")
        sid = w.register_schema("geometry_msgs/msg/PoseStamped", SchemaEncoding.ROS2, msgdef.encode())
        cid = w.register_channel("/towfish/pose", MessageEncoding.CDR, sid)
        for i in range(500):
            t = 0.01 * i
            w.add_message(cid, log_time=int(t * 1e9), publish_time=int(t * 1e9),
                          data=pose_stamped_cdr(t, "seakeeping", (t, 0.0, -t)))
        w.finish()
    rec = read_recording(path)
    assert rec.complete and not rec.problems
    assert rec.series["towfish"]["z"] == pytest.approx(-rec.series["towfish"]["x"])
    assert len(rec.series["towfish"]) == 500


def test_truncated_file_reads_what_is_there(run_bag: Path, tmp_path: Path) -> None:
    src = run_bag / f"{run_bag.name}.mcap"
    cut = tmp_path / "cut.mcap"
    data = src.read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    rec = read_recording(cut)
    assert not rec.complete
    assert any("truncated" in p and str(cut) in p for p in rec.problems)
    n = len(rec.series["towfish"])
    assert 0 < n < 2000
    assert np.all(np.diff(rec.series["towfish"].t) > 0)


def test_corrupt_chunk_is_skipped_and_named(tmp_path: Path) -> None:
    path = tmp_path / "chunks"
    with BagWriter(path) as bag:
        bag.add_topic("/towfish/pose", "geometry_msgs/msg/PoseStamped")
        for i in range(1000):
            bag.write("/towfish/pose", i * 10_000_000, pose_stamped_cdr(0.01 * i, "s", (i, 0, 0)))
            if i % 100 == 99:
                bag.flush()  # one chunk per 100 messages
    src = path / "chunks.mcap"
    bad = tmp_path / "bad.mcap"
    data = bytearray(src.read_bytes())
    # find the chunk records (opcode 0x06) and scribble over the compressed bytes of the third
    pos, chunks = 8, []
    while pos < len(data):
        op, length = data[pos], int.from_bytes(data[pos + 1 : pos + 9], "little")
        if op == 0x06:
            chunks.append((pos, length))
        if op == 0x0F:
            break
        pos += 9 + length
    assert len(chunks) == 10
    p, length = chunks[2]
    data[p + 9 + 50 : p + 9 + length] = b"\xff" * (length - 50)
    bad.write_bytes(bytes(data))
    rec = read_recording(bad)
    assert any("chunk at byte" in p and str(bad) in p for p in rec.problems)
    assert rec.topics["/towfish/pose"].count == 900
    x = rec.series["towfish"]["x"]
    assert len(x) == 900
    assert 250.0 not in x and 350.0 in x  # chunk 3 (messages 200-299) lost, the rest kept


def test_not_a_bag_and_missing_paths(tmp_path: Path) -> None:
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"hello world, not a bag")
    with pytest.raises(RecordingError, match=r"junk\.mcap: not an MCAP file"):
        read_recording(junk)
    with pytest.raises(RecordingError, match="no such file"):
        read_recording(tmp_path / "absent")
    (tmp_path / "empty").mkdir()
    with pytest.raises(RecordingError, match=r"no metadata\.yaml and no \.mcap"):
        read_recording(tmp_path / "empty")


def test_errors_derive_from_analysis_error_and_name_the_file(tmp_path: Path) -> None:
    from tow_analysis.ellipse import EllipseError, min_area_ellipse
    from tow_analysis.ellipse_cli import InputError, read_csv_points
    from tow_analysis.errors import AnalysisError
    from tow_common.errors import TowError

    for cls, builtin in ((RecordingError, RuntimeError), (RecorderError, RuntimeError),
                         (EllipseError, ValueError), (InputError, ValueError)):
        assert issubclass(cls, AnalysisError) and issubclass(cls, TowError)
        assert issubclass(cls, builtin)  # existing except clauses still catch them
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not a bag")
    with pytest.raises(RecordingError) as info:
        read_recording(junk)
    assert info.value.source == str(junk) and str(info.value).startswith(f"{junk}: not an MCAP")
    empty = tmp_path / "empty.csv"
    empty.write_text("# nothing\n")
    with pytest.raises(InputError) as csv_info:
        read_csv_points(empty)
    assert csv_info.value.source == str(empty) and str(csv_info.value) == f"{empty}: no data rows"
    with pytest.raises(ValueError, match="at least 5 points"):
        min_area_ellipse(np.zeros((3, 2)))


def test_wrong_type_on_design_topic_is_reported(tmp_path: Path) -> None:
    path = tmp_path / "odd"
    with BagWriter(path) as bag:
        bag.add_topic("/towfish/pose", "sensor_msgs/msg/JointState")
        bag.write("/towfish/pose", 1, encode_joint_state(0, 0, "", ["a"], [1.0], []))
    rec = read_recording(path)
    assert "towfish" not in rec.series
    assert any("/towfish/pose has type sensor_msgs/msg/JointState" in p for p in rec.problems)


def test_unknown_type_needs_definition_and_is_counted(tmp_path: Path) -> None:
    path = tmp_path / "custom"
    with BagWriter(path) as bag:
        with pytest.raises(RecorderError, match="unknown"):
            bag.add_topic("/x", "my_pkg/msg/Thing")
        bag.add_topic("/x", "my_pkg/msg/Thing", msgdef="float64 value\n")
        bag.write("/x", 5, b"\x00\x01\x00\x00" + b"\x00" * 8)
    rec = read_recording(path)
    assert rec.topics["/x"].msgtype == "my_pkg/msg/Thing"
    assert rec.topics["/x"].count == 1


def test_crash_is_recoverable_and_repair_makes_it_complete(tmp_path: Path) -> None:
    path = tmp_path / "crashed"
    bag = BagWriter(path, labels={"method": "simplified_sheave"})
    bag.add_topic("/towfish/pose", "geometry_msgs/msg/PoseStamped")
    for i in range(300):
        bag.write("/towfish/pose", i * 10_000_000, pose_stamped_cdr(0.01 * i, "s", (i, 0, 0)))
        if i == 199:
            bag.flush()
    # simulate a crash: the process dies without close(); only flushed data is on disk
    bag._writer.storage.bio.flush()  # what the OS would have of the unflushed buffer: nothing new
    size_after_flush = (path / "crashed.mcap").stat().st_size
    shutil.copy(path / "crashed.mcap", tmp_path / "snapshot.mcap")
    snap = tmp_path / "snap"
    snap.mkdir()
    shutil.copy(path / "metadata.yaml", snap / "metadata.yaml")
    shutil.copy(tmp_path / "snapshot.mcap", snap / "crashed.mcap")
    assert size_after_flush > 0
    rec = read_recording(snap)
    assert not rec.complete
    assert rec.topics["/towfish/pose"].count == 200
    assert rec.method == "simplified_sheave"
    n, problems = copy_readable(snap, tmp_path / "repaired")
    assert n == 200 and problems
    with AnyReader([tmp_path / "repaired"]) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
    assert counts == {"/towfish/pose": 200, "/tow/run_info": 1}  # the labels, written afresh
    repaired = read_recording(tmp_path / "repaired")
    assert repaired.method == "simplified_sheave"
    assert repaired.repaired and "crashed" not in repaired.repaired and "snap" in repaired.repaired
    assert repaired.complete and not repaired.damage
    bag.close()


def test_output_must_not_hold_a_recording(tmp_path: Path) -> None:
    (tmp_path / "there").mkdir()
    (tmp_path / "there" / "metadata.yaml").write_text("x")
    with pytest.raises(RecorderError, match="already exists"):
        BagWriter(tmp_path / "there")
    (tmp_path / "logs_only" / "logs").mkdir(parents=True)  # a folder without a recording is fine
    with BagWriter(tmp_path / "logs_only") as bag:
        bag.add_topic("/clock", "rosgraph_msgs/msg/Clock")
    assert read_recording(tmp_path / "logs_only").complete


def test_method_from_names() -> None:
    assert method_from_name(Path("runs/demo/rigorous_sheave")) == "rigorous_sheave"
    assert method_from_name(Path("runs/preliminary_simplified_waterline")) == "simplified_waterline"
    assert method_from_name(Path("runs/none/none.mcap")) == "none"
    assert method_from_name(Path("runs/whatever")) is None


def test_pose_decoder_and_rolling_ellipse() -> None:
    data = pose_stamped_cdr(12.5, "seakeeping", (1.5, 2.0, -3.0))
    assert pose_xz_from_cdr(data) == (12.5, 1.5, -3.0)
    with pytest.raises(ValueError):
        pose_xz_from_cdr(b"\x00\x01\x00\x00")
    roll = RollingEllipse(window_s=10.0)
    assert roll.health().level == 1  # waiting
    for i in range(2000):
        t = 0.01 * i
        roll.add(t, 2.0 * math.sin(t), 0.5 * math.sin(t + math.pi / 2))
    assert len(roll) <= 1001  # only the last 10 s are kept
    h = roll.health()
    assert h.level == 0
    full = math.pi * 2.0 * 0.5
    assert 0.8 * full < float(h.values["area_m2"]) <= full * (1 + 1e-6)


def test_foxglove_mcap_stack_decodes_our_bag(run_bag: Path) -> None:
    """The `mcap` reader with the `mcap-ros2-support` decoder (what Foxglove-style tools use)
    reads the summary and decodes every message from the ros2msg schemas we write."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    with (run_bag / f"{run_bag.name}.mcap").open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        assert reader.get_header().profile == "ros2"
        n, last = 0, {}
        for _schema, channel, _message, decoded in reader.iter_decoded_messages():
            n += 1
            last[channel.topic] = decoded
    assert n == summary.statistics.message_count == read_recording(run_bag).message_count
    assert last["/towfish/pose"].header.frame_id == "seakeeping"
    assert last["/winch/state"].name == ["winch"]


@pytest.mark.parametrize("msgtype", ["geometry_msgs/msg/PointStamped",
                                     "geometry_msgs/msg/PoseWithCovarianceStamped",
                                     "nav_msgs/msg/Odometry"])
def test_usbl_position_types_are_decoded(tmp_path: Path, msgtype: str) -> None:
    """A body position from a USBL comes as a point, a pose with covariance or an odometry:
    each is read as the PoseStamped's position would be (they were refused, none decoded)."""
    store = typestore()
    T = store.types
    point = T["geometry_msgs/msg/Point"]
    quat = T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0)
    zero = T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)
    path = tmp_path / "usbl"
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conn = writer.add_connection("/towfish/pose", msgtype, typestore=store)
        for i in range(40):
            t = 0.1 * i
            header = T["std_msgs/msg/Header"](
                stamp=T["builtin_interfaces/msg/Time"](sec=int(t), nanosec=round(t % 1 * 1e9)),
                frame_id="seakeeping")
            p = point(x=-30.0 + t, y=0.0, z=-20.0 - 2 * t)
            pose = T["geometry_msgs/msg/PoseWithCovariance"](
                pose=T["geometry_msgs/msg/Pose"](position=p, orientation=quat), covariance=np.zeros(36))
            if msgtype.endswith("PointStamped"):
                msg = T[msgtype](header=header, point=p)
            elif msgtype.endswith("Odometry"):
                twist = T["geometry_msgs/msg/TwistWithCovariance"](
                    twist=T["geometry_msgs/msg/Twist"](linear=zero, angular=zero), covariance=np.zeros(36))
                msg = T[msgtype](header=header, child_frame_id="towfish", pose=pose, twist=twist)
            else:
                msg = T[msgtype](header=header, pose=pose)
            writer.write(conn, round((1.0 + t) * 1e9), store.serialize_cdr(msg, msgtype))
    rec = read_recording(path)
    towfish = rec.series["towfish"]
    assert len(towfish) == 40 and not rec.problems
    assert towfish["x"] == pytest.approx(-30.0 + 0.1 * np.arange(40))
    assert towfish["z"] == pytest.approx(-20.0 - 0.2 * np.arange(40))
    assert towfish.t[5] == pytest.approx(0.5)


def test_body_position_from_another_topic(tmp_path: Path) -> None:
    """A USBL publishes the body's position on its own topic: tow report and tow ellipse read it
    with --towfish-topic (they could only read /towfish/pose)."""
    from tow_analysis.ellipse_cli import main as ellipse_main
    from tow_analysis.report_cli import main as report_main

    store = typestore()
    T = store.types
    path = tmp_path / "usbl"
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conn = writer.add_connection("/usbl/position", "geometry_msgs/msg/PointStamped", typestore=store)
        for i in range(300):
            t = 0.1 * i
            header = T["std_msgs/msg/Header"](
                stamp=T["builtin_interfaces/msg/Time"](sec=int(t), nanosec=round(t % 1 * 1e9)),
                frame_id="seakeeping")
            msg = T["geometry_msgs/msg/PointStamped"](header=header, point=T["geometry_msgs/msg/Point"](
                x=-30.0 + 0.1 * math.cos(t), y=0.0, z=-20.0 + 0.2 * math.sin(t)))
            data = store.serialize_cdr(msg, "geometry_msgs/msg/PointStamped")
            writer.write(conn, round((1.0 + t) * 1e9), data)
    rec = read_recording(path, body_topic="/usbl/position")
    assert len(rec.series["towfish"]) == 300 and rec.body_topic == "/usbl/position"
    assert report_main([str(path), "--json", "--towfish-topic", "/usbl/position"]) == 0
    assert ellipse_main([str(path), "--towfish-topic", "/usbl/position"]) == 0
    assert report_main([str(path), "--json"]) == 1  # no /towfish/pose: one error line, as before


def test_sqlite_bag_without_metadata_is_read(tmp_path: Path) -> None:
    """rosbag2 writes metadata.yaml on close: a killed `ros2 bag record` leaves only the .db3,
    which rosbags' reader refuses ('Expected metadata file ... does not exist'). It is read
    with sqlite3 itself, with one problem naming the missing file."""
    from tow_common.bag_replay import BagError, load_plan

    path = tmp_path / "killed"
    with Writer(path, version=8, storage_plugin=StoragePlugin.SQLITE3) as writer:
        conn = writer.add_connection("/towfish/pose", "geometry_msgs/msg/PoseStamped", typestore=typestore())
        for i in range(50):
            writer.write(conn, 1_000_000_000 + 10_000_000 * i,
                         pose_stamped_cdr(0.01 * i, "seakeeping", (-30.0 + 0.01 * i, 0.0, -20.0)))
    (path / "metadata.yaml").unlink()
    rec = read_recording(path)
    assert rec.topics["/towfish/pose"].count == 50 and len(rec.series["towfish"]) == 50
    assert rec.series["towfish"]["x"][10] == pytest.approx(-29.9)
    assert any("no metadata.yaml (rosbag2 writes it on close" in p for p in rec.problems)
    assert not rec.complete and rec.damage  # `tow bag info`: Closed: NO; the report marks the run
    with pytest.raises(BagError, match="ros2 bag reindex"):
        load_plan(path)
