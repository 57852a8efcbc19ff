"""tow bag play's replay plan: timing kept, each problem of a bag named once."""

from __future__ import annotations

import math
import os
import shutil
from pathlib import Path

import pytest
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from tow_common.bag_replay import BagError, check_stream, load_plan, restamp

TS = get_typestore(Stores.ROS2_JAZZY)


def _pose(t: float, z: float):
    Time = TS.types["builtin_interfaces/msg/Time"]
    Header = TS.types["std_msgs/msg/Header"]
    Pose = TS.types["geometry_msgs/msg/Pose"]
    Point = TS.types["geometry_msgs/msg/Point"]
    Quat = TS.types["geometry_msgs/msg/Quaternion"]
    PoseStamped = TS.types["geometry_msgs/msg/PoseStamped"]
    sec, ns = divmod(round(t * 1e9), 1_000_000_000)
    return PoseStamped(
        header=Header(stamp=Time(sec=sec, nanosec=ns), frame_id="seakeeping"),
        pose=Pose(position=Point(x=0.0, y=0.0, z=z), orientation=Quat(x=0.0, y=0.0, z=0.0, w=1.0)),
    )


def _write(path: Path, times: list[float], zs: list[float],
           storage: StoragePlugin = StoragePlugin.MCAP) -> Path:
    with Writer(path, version=9, storage_plugin=storage) as writer:
        conn = writer.add_connection("/ship/pose", "geometry_msgs/msg/PoseStamped", typestore=TS)
        for t, z in zip(times, zs, strict=True):
            data = TS.serialize_cdr(_pose(100.0 + t, z), "geometry_msgs/msg/PoseStamped")
            writer.write(conn, round((100.0 + t) * 1e9), data)
    return path


def test_plan_keeps_timing_relative_to_start(tmp_path: Path) -> None:
    times = [0.01 * k for k in range(200)]
    plan = load_plan(_write(tmp_path / "bag", times, [0.0] * 200))
    messages = list(plan.iter_messages())
    assert len(messages) == plan.count == 200
    assert messages[0].t == 0.0
    assert messages[-1].t == pytest.approx(1.99, abs=1e-9) and plan.duration == messages[-1].t
    assert plan.types == {"/ship/pose": "geometry_msgs/msg/PoseStamped"}
    # /ship/imu is missing: exactly one warning says so, nothing else is wrong.
    assert plan.warnings == [plan.warnings[0]]
    assert "/ship/imu: not in the recording" in plan.warnings[0]


def test_plan_names_gap_rate_and_nan(tmp_path: Path) -> None:
    times = [0.02 * k for k in range(100)] + [3.0 + 0.02 * k for k in range(100)]
    zs = [0.0] * 200
    zs[150] = math.nan
    plan = load_plan(_write(tmp_path / "bag", times, zs), expected=())
    text = "\n".join(plan.warnings)
    assert "recorded at 50.0 Hz" in text
    assert "1 gap(s)" in text and "t = 1.980 s" in text
    assert "1 message(s) with NaN" in text and "t = 4.000 s" in text


def test_missing_file_is_named(tmp_path: Path) -> None:
    with pytest.raises(BagError, match="no such recording"):
        load_plan(tmp_path / "nope")


def test_corrupt_file_is_named(tmp_path: Path) -> None:
    bad = tmp_path / "broken.mcap"
    bad.write_bytes(b"\x89MCAP0\r\n" + b"garbage" * 10)
    with pytest.raises(BagError, match=r"broken\.mcap"):
        load_plan(bad)


def test_check_stream_quiet_on_regular_100hz() -> None:
    import numpy as np

    assert check_stream("/x", np.arange(0, 5, 0.01)) == []


def test_restamp_sets_header_only() -> None:
    data = TS.serialize_cdr(_pose(1.0, 0.5), "geometry_msgs/msg/PoseStamped")
    out = TS.deserialize_cdr(restamp(data, "geometry_msgs/msg/PoseStamped", 2.999999999, TS),
                             "geometry_msgs/msg/PoseStamped")
    assert (out.header.stamp.sec, out.header.stamp.nanosec) == (2, 999999999)
    assert out.pose.position.z == 0.5


def _write_imu_and_custom(path: Path, storage: StoragePlugin = StoragePlugin.MCAP) -> Path:
    """A bag with /ship/imu only plus a topic of a custom type (definition in the bag)."""
    import numpy as np
    from rosbags.typesys import get_types_from_msg

    store = get_typestore(Stores.ROS2_JAZZY)
    store.register(get_types_from_msg("float64 foo", "acme_msgs/msg/Thing"))
    vec = store.types["geometry_msgs/msg/Vector3"]
    imu_msg = store.types["sensor_msgs/msg/Imu"](
        header=_pose(0.0, 0.0).header, orientation=_pose(0.0, 0.0).pose.orientation,
        orientation_covariance=np.zeros(9), angular_velocity=vec(x=0.0, y=0.0, z=0.0),
        angular_velocity_covariance=np.zeros(9), linear_acceleration=vec(x=0.0, y=0.0, z=9.81),
        linear_acceleration_covariance=np.zeros(9))
    with Writer(path, version=8 if storage == StoragePlugin.SQLITE3 else 9,
                storage_plugin=storage) as writer:
        imu = writer.add_connection("/ship/imu", "sensor_msgs/msg/Imu", typestore=store)
        thing = writer.add_connection("/acme/thing", "acme_msgs/msg/Thing", typestore=store)
        for k in range(50):
            t_ns = round((100.0 + 0.01 * k) * 1e9)
            writer.write(imu, t_ns, TS.serialize_cdr(imu_msg, "sensor_msgs/msg/Imu"))
            writer.write(thing, t_ns, store.serialize_cdr(store.types["acme_msgs/msg/Thing"](foo=1.0),
                                                          "acme_msgs/msg/Thing"))
    return path


def test_selecting_absent_topics_reads_nothing(tmp_path: Path) -> None:
    """rosbags reads every connection when given none: a selection of topics the bag does not
    hold used to replay the whole bag (and ``motion.type: bag`` to decode an IMU as a pose)."""
    plan = load_plan(_write(tmp_path / "bag", [0.01 * k for k in range(20)], [0.0] * 20),
                     ["/mru/pose"])
    assert list(plan.iter_messages()) == [] and plan.count == 0 and plan.types == {}
    assert any("/mru/pose: requested but not in the recording (topics: /ship/pose)" in w
               for w in plan.warnings)
    assert not any(w.startswith("/ship/imu") for w in plan.warnings)  # not asked for


def test_recorded_motion_without_ship_pose_is_one_line(tmp_path: Path) -> None:
    from tow_common.scenario import ScenarioError
    from tow_sim.recorded_motion import RecordedMotion

    bag = _write_imu_and_custom(tmp_path / "imu_only")
    with pytest.raises(ScenarioError, match=r"no /ship/pose in the recording \(topics: "
                       r"/acme/thing, /ship/imu\)") as err:
        RecordedMotion.from_bag(bag)
    assert err.value.key == "motion.bag"


def test_topic_without_definition_is_left_out_not_fatal(tmp_path: Path) -> None:
    """A Humble-era SQLite3 bag stores no message definitions: its standard topics still play,
    a custom type is left out with one warning naming it."""
    import sqlite3

    bag = _write_imu_and_custom(tmp_path / "humble", StoragePlugin.SQLITE3)
    db = next(bag.glob("*.db3"))
    with sqlite3.connect(db) as con:
        con.execute("DELETE FROM message_definitions")
    plan = load_plan(bag)
    assert set(plan.types) == {"/ship/imu"} and len(list(plan.iter_messages())) == plan.count == 50
    assert any("/acme/thing: type acme_msgs/msg/Thing has no message definition" in w
               and "not replayed" in w for w in plan.warnings)
    from tow_analysis.bag_reader import read_recording

    rec = read_recording(bag)  # the analysis reads it too (it refused it: no type definitions)
    assert rec.topics["/ship/imu"].count == 50 and rec.topics["/acme/thing"].count == 50


def test_ros1_bag_is_refused_naming_the_converter(tmp_path: Path) -> None:
    """A ROS 1 bag's messages are not CDR: played as they are they would be garbage."""
    from rosbags.rosbag1 import Writer as Ros1Writer

    from tow_analysis.bag_reader import read_recording
    from tow_analysis.errors import RecordingError

    ros1 = get_typestore(Stores.ROS1_NOETIC)
    bag = tmp_path / "ship.bag"
    with Ros1Writer(bag) as writer:
        conn = writer.add_connection("/ship/pose", "geometry_msgs/msg/PoseStamped", typestore=ros1)
        msg = ros1.types["geometry_msgs/msg/PoseStamped"](
            header=ros1.types["std_msgs/msg/Header"](
                seq=0, stamp=ros1.types["builtin_interfaces/msg/Time"](sec=1, nanosec=0), frame_id="x"),
            pose=ros1.types["geometry_msgs/msg/Pose"](
                position=ros1.types["geometry_msgs/msg/Point"](x=0.0, y=0.0, z=0.0),
                orientation=ros1.types["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0)))
        writer.write(conn, 1_000_000_000, ros1.serialize_ros1(msg, "geometry_msgs/msg/PoseStamped"))
    with pytest.raises(BagError, match=r"a ROS 1 bag; convert it to rosbag2 first: rosbags-convert"):
        load_plan(bag)
    with pytest.raises(RecordingError, match=r"ship\.bag.*rosbags-convert"):
        read_recording(bag)


def test_unclosed_mcap_names_repair(tmp_path: Path) -> None:
    bag = _write(tmp_path / "bag", [0.01 * k for k in range(200)], [0.0] * 200)
    mcap = next(bag.glob("*.mcap"))
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(mcap.read_bytes()[: mcap.stat().st_size // 2])
    with pytest.raises(BagError, match=r"tow bag repair .*cut\.mcap -o NEW"):
        load_plan(cut)


def test_nan_deep_in_a_message_is_found_and_progress_is_told(tmp_path: Path,
                                                              monkeypatch: pytest.MonkeyPatch) -> None:
    """The NaN scan walks each class's float fields from a cached plan (a 1 h bag took 42 s
    in silence, now about 30 s with progress): a NaN in a nested array is still found."""
    import numpy as np

    import tow_common.bag_replay as bag_replay

    store = get_typestore(Stores.ROS2_JAZZY)
    vec = store.types["geometry_msgs/msg/Vector3"]
    path = tmp_path / "imu"
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conn = writer.add_connection("/ship/imu", "sensor_msgs/msg/Imu", typestore=store)
        for k in range(30):
            cov = np.zeros(9)
            if k == 20:
                cov[4] = math.nan
            msg = store.types["sensor_msgs/msg/Imu"](
                header=_pose(0.01 * k, 0.0).header, orientation=_pose(0.0, 0.0).pose.orientation,
                orientation_covariance=np.zeros(9), angular_velocity=vec(x=0.0, y=0.0, z=0.0),
                angular_velocity_covariance=np.zeros(9),
                linear_acceleration=vec(x=0.0, y=math.inf if k == 25 else 0.0, z=9.81),
                linear_acceleration_covariance=cov)
            data = store.serialize_cdr(msg, "sensor_msgs/msg/Imu")
            writer.write(conn, round((100.0 + 0.01 * k) * 1e9), data)
    monkeypatch.setattr(bag_replay, "PROGRESS_PERIOD_S", 0.0)
    calls: list[tuple[int, int]] = []
    plan = load_plan(path, progress=lambda done, total: calls.append((done, total)))
    assert any("/ship/imu: 2 message(s) with NaN or infinite fields, the first at t = 0.200 s" in w
               for w in plan.warnings)
    assert calls and calls[-1][1] == 30 and all(d < 30 for d, _ in calls)


def test_bag_play_remap_renames_and_refuses_bad_specs(tmp_path: Path,
                                                      capsys: pytest.CaptureFixture[str]) -> None:
    """An MRU recorded under its driver's topic is played under the graph's name (there was no
    way to: --topics only selects)."""
    from tow_analysis.bag_player import main, parse_remaps

    bag = _write(tmp_path / "bag", [0.01 * k for k in range(10)], [0.0] * 10)
    plan = load_plan(bag)
    remap, warnings = parse_remaps(["/ship/pose:=/mru/pose"], plan)
    assert remap == {"/ship/pose": "/mru/pose"} and warnings == []
    _, warnings = parse_remaps(["/nope:=/ship/imu"], plan)
    assert warnings == ["--remap /nope:=/ship/imu: /nope is not played (topics: /ship/pose)"]
    for bad in ("ship/pose:=/x", "/ship/pose=/x", "/ship/pose:="):
        with pytest.raises(ValueError, match="expected /FROM:=/TO"):
            parse_remaps([bad], plan)
    assert main([str(bag), "--remap", "/ship/pose=/x"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1] == "tow bag play: --remap '/ship/pose=/x': expected /FROM:=/TO, e.g. /mru/imu:=/ship/imu"


def _write_bursts(path: Path, stamp_zero: bool = False) -> Path:
    """2 s of a 0.5 Hz, 0.3 m heave sampled at 100 Hz but received in bursts of 10 every 0.1 s
    (a driver or a network that batches): log times clump, header stamps are the sample times."""
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conn = writer.add_connection("/ship/pose", "geometry_msgs/msg/PoseStamped", typestore=TS)
        for k in range(400):
            t = 0.01 * k
            log = 100.0 + 0.1 * (k // 10 + 1) + 1e-5 * (k % 10)
            msg = _pose(0.0 if stamp_zero else 50.0 + t, 0.3 * math.sin(math.pi * t))
            writer.write(conn, round(log * 1e9), TS.serialize_cdr(msg, "geometry_msgs/msg/PoseStamped"))
    return path


def test_recorded_motion_builds_its_splines_only_when_a_state_is_asked(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The launch preflight checks the coverage and the frames of a motion.type: bag recording;
    it built the cubic splines of the whole recording too (an hour at 100 Hz: 275 MB). They are
    built on the first state, and are those tow batch always evaluated (bit for bit)."""
    import numpy as np

    import tow_sim.recorded_motion as recorded
    from tow_common.bag_replay import pose_splines
    from tow_common.scenario import ScenarioError
    from tow_sim.recorded_motion import RecordedMotion

    built: list[int] = []

    def counted(*args: object) -> object:
        built.append(1)
        return pose_splines(*args)  # type: ignore[arg-type]

    monkeypatch.setattr(recorded, "pose_splines", counted)
    times = [0.01 * k for k in range(300)]
    bag = _write(tmp_path / "bag", times, [0.2 * math.sin(3.0 * t) for t in times])
    motion = RecordedMotion.from_params({"motion.bag": str(bag)})
    motion.check_covers(2.5)  # what the preflight asks
    with pytest.raises(ScenarioError, match="longer than the ship motion"):
        motion.check_covers(10.0)
    assert not built
    pos, att = pose_splines(motion.t, motion.position, motion.attitude)
    for t in (0.0, 0.333, 1.5, 2.99):
        state = motion.state(t)
        assert state.position.tobytes() == pos(t).tobytes()
        assert state.velocity.tobytes() == pos(t, 1).tobytes()
        assert state.attitude.tobytes() == att(t).tobytes()
        assert np.array_equal(motion.pose(t)[0], pos(t))
    assert len(built) == 1


def test_recorded_motion_is_timed_by_header_stamps(tmp_path: Path) -> None:
    """Timed by receive time the bursts made a ship of 10^5 m/s^2 (tow batch blew up); by stamp
    the spline is the motion. Timed play keeps log times, as ros2 bag play does."""
    from tow_sim.recorded_motion import RecordedMotion

    bag = _write_bursts(tmp_path / "bursts")
    motion = RecordedMotion.from_bag(bag)
    assert motion.duration == pytest.approx(3.99, abs=1e-9)
    for t in (0.5, 1.25, 2.0, 3.3):
        state = motion.state(t)
        assert state.position[2] == pytest.approx(0.3 * math.sin(math.pi * t), abs=1e-6)
        assert state.acceleration[2] == pytest.approx(-0.3 * math.pi**2 * math.sin(math.pi * t), abs=1e-3)
    plan = load_plan(bag, timing="stamp", expected=())
    assert [m.t for m in list(plan.iter_messages())[:3]] == pytest.approx([0.0, 0.01, 0.02], abs=1e-12)
    assert plan.warnings == []
    assert list(load_plan(bag, expected=()).iter_messages())[1].t == pytest.approx(1e-5, abs=1e-9)  # log


def test_stamp_timing_falls_back_to_log_time_with_a_warning(tmp_path: Path) -> None:
    plan = load_plan(_write_bursts(tmp_path / "zero", stamp_zero=True), timing="stamp", expected=())
    assert "/ship/pose: messages without header stamps; timed by receive (log) time" \
        in plan.warnings
    assert list(plan.iter_messages())[1].t == pytest.approx(1e-5, abs=1e-9)



def test_a_first_stamp_of_zero_is_a_time(tmp_path: Path) -> None:
    """A simulated-time recording starts at stamp 0 (the shipped bag does): it is timed by its
    stamps, without a warning."""
    path = tmp_path / "from_zero"
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conn = writer.add_connection("/ship/pose", "geometry_msgs/msg/PoseStamped", typestore=TS)
        for k in range(50):
            data = TS.serialize_cdr(_pose(0.01 * k, 0.0), "geometry_msgs/msg/PoseStamped")
            writer.write(conn, round((7.0 + 0.013 * k) * 1e9), data)
    plan = load_plan(path, timing="stamp", expected=())
    assert plan.warnings == []
    assert list(plan.iter_messages())[1].t == pytest.approx(0.01, abs=1e-12)


def _write_frame(path: Path, frame: str) -> Path:
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conn = writer.add_connection("/ship/pose", "geometry_msgs/msg/PoseStamped", typestore=TS)
        for k in range(20):
            msg = _pose(0.01 * k, 0.1 * k)
            msg.header.frame_id = frame
            writer.write(conn, round((1.0 + 0.01 * k) * 1e9),
                         TS.serialize_cdr(msg, "geometry_msgs/msg/PoseStamped"))
    return path


def test_recorded_motion_takes_only_the_frames_the_graph_takes(tmp_path: Path) -> None:
    """An MRU's poses in 'odom': tow batch measured them while tow launch of the same scenario
    held for 30 s a step (tow_sim and imu_to_sheave refuse the frame). Now both refuse in one
    line naming the field and value; input.frame_id '' takes '' (and seakeeping) as the graph."""
    from tow_common.scenario import ScenarioError
    from tow_sim.recorded_motion import RecordedMotion

    odom = _write_frame(tmp_path / "odom", "odom")
    with pytest.raises(ScenarioError, match=r"20 of 20 /ship/pose samples have header.frame_id "
                       r"'odom', not 'seakeeping'") as err:
        RecordedMotion.from_params({"motion.bag": str(odom)})
    assert err.value.key == "motion.bag"
    with pytest.raises(ScenarioError, match=r"tow_sim takes a ship pose only in '' or 'seakeeping'"):
        RecordedMotion.from_params({"motion.bag": str(odom)}, frame_id="odom")
    empty = _write_frame(tmp_path / "empty", "")
    with pytest.raises(ScenarioError, match=r"header\.frame_id ''"):
        RecordedMotion.from_params({"motion.bag": str(empty)})
    assert RecordedMotion.from_params({"motion.bag": str(empty)}, frame_id="").t.size == 20
    seakeeping = _write_frame(tmp_path / "sk", "seakeeping")
    assert RecordedMotion.from_params({"motion.bag": str(seakeeping)}).t.size == 20


def test_recorded_motion_refuses_nan_poses_as_the_graph_would_hold_on_them(tmp_path: Path) -> None:
    """tow batch dropped NaN poses and interpolated across them without a word; the graph of the
    same scenario held 30 s on each (tow_sim refuses it)."""
    from tow_common.scenario import ScenarioError
    from tow_sim.recorded_motion import RecordedMotion

    zs = [0.01 * k for k in range(40)]
    zs[12] = zs[13] = math.nan
    bag = _write(tmp_path / "nan", [0.01 * k for k in range(40)], zs)
    with pytest.raises(ScenarioError, match=r"2 of 40 /ship/pose samples hold NaN or infinite values "
                       r"or a zero quaternion, the first at t = 0\.120 s") as err:
        RecordedMotion.from_bag(bag)
    assert err.value.key == "motion.bag"


def test_lockstep_resampler_gives_the_batch_pose_at_each_tick(tmp_path: Path) -> None:
    """A ship recorded at 20 Hz (or 400 Hz, or jittered) in a graph stepping every 0.01 s: the
    lockstep player published the recorded poses as they came, so tow_sim waited 30 s for 4 steps
    in 5 (20 Hz) or differenced poses 2.5 ms apart as 10 ms (400 Hz: area 80x the batch's). It
    now sends one pose a tick, the recorded one on the tick, else the batch's spline there."""
    from tow_common.bag_replay import PoseResampler
    from tow_sim.recorded_motion import RecordedMotion

    times = [0.05 * k for k in range(41)]
    bag = _write(tmp_path / "twenty_hz", times, [0.2 * math.sin(1.3 * t) for t in times])
    plan = load_plan(bag, ["/ship/pose"], timing="stamp")
    resampler = PoseResampler(plan, "/ship/pose", TS)
    motion = RecordedMotion.from_bag(bag)
    for tick in (0.0, 0.01, 0.37, 1.23, 2.0):
        msg = TS.deserialize_cdr(resampler.pose_at(tick, 42.0 + tick), "geometry_msgs/msg/PoseStamped")
        assert msg.pose.position.z == pytest.approx(float(motion.pose(tick)[0][2]), abs=1e-15)
        stamp = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        assert stamp == pytest.approx(42.0 + tick, abs=1e-9) and msg.header.frame_id == "seakeeping"
    on_knot = TS.deserialize_cdr(resampler.pose_at(0.05, 0.05), "geometry_msgs/msg/PoseStamped")
    assert on_knot.pose.position.z == 0.2 * math.sin(1.3 * 0.05)  # the spline holds the knots
    assert resampler.pose_at(2.01, 2.01) is None  # past the recording


def test_shipped_bag_has_a_pose_on_every_tick() -> None:
    """The shipped motion bag is played as recorded, bit for bit: a pose within
    PoseResampler.ON_TICK_S of every 0.01 s tick."""
    import numpy as np

    from tow_common.bag_replay import PoseResampler

    bag = Path(__file__).resolve().parents[2] / "bags" / "dsto_style_ship_motion"
    plan = load_plan(bag, ["/ship/pose", "/ship/imu"], timing="stamp")
    t = np.array([m.t for m in plan.iter_messages(["/ship/pose"])])
    assert np.max(np.abs(t - np.round(t / 0.01) * 0.01)) < PoseResampler.ON_TICK_S
    assert np.array_equal(np.round(t / 0.01), np.arange(t.size))


def test_launch_plays_only_the_ship_topics_of_a_motion_bag(tmp_path: Path) -> None:
    """A recording of a run (or a ship bag with the body's USBL track) also holds /towfish/pose,
    /winch/*, ...: replayed into the graph they were recorded beside the simulated body."""
    from tow_bringup.launch import NodeSpec, _child_argv
    from tow_common.scenario import load_scenario

    scenario = load_scenario("flume_46cm")
    argv = _child_argv(NodeSpec("bag_player", ()), scenario)
    assert argv[argv.index("--topics") + 1:] == ["/ship/pose", "/ship/imu"]


def test_rate_is_checked_on_the_ship_streams_only(tmp_path: Path) -> None:
    """A 1 Hz USBL fix or a custom topic beside the ship got 'recorded at 1.0 Hz, the graph runs
    at 100 Hz': not a problem of the replay. Gaps are still named on every topic."""
    path = tmp_path / "usbl"
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        ship = writer.add_connection("/ship/pose", "geometry_msgs/msg/PoseStamped", typestore=TS)
        usbl = writer.add_connection("/usbl/pose", "geometry_msgs/msg/PoseStamped", typestore=TS)
        for k in range(300):
            data = TS.serialize_cdr(_pose(0.01 * k, 0.0), "geometry_msgs/msg/PoseStamped")
            writer.write(ship, round((1.0 + 0.01 * k) * 1e9), data)
            if k % 100 == 0 or k == 299:
                writer.write(usbl, round((1.0 + 0.01 * k) * 1e9), data)
    plan = load_plan(path, expected=("/ship/pose",))
    assert not any("/usbl/pose: recorded at" in w for w in plan.warnings), plan.warnings
    assert plan.warnings == []
    slow = load_plan(path, expected=("/usbl/pose",))  # a topic the caller expects at the graph's rate
    assert any("/usbl/pose: recorded at 1.0 Hz" in w for w in slow.warnings), slow.warnings


def test_a_recorded_motion_is_read_once_per_recording(tmp_path: Path) -> None:
    """``tow batch --method all`` builds the motion once per method: the recording is decoded
    once, and again only when its files change."""
    from tow_sim.recorded_motion import RecordedMotion

    bag = tmp_path / "motion"
    shutil.copytree(Path(__file__).resolve().parents[2] / "bags" / "dsto_style_ship_motion", bag)
    params = {"motion.type": "bag", "motion.bag": str(bag)}
    first = RecordedMotion.from_params(params)
    assert RecordedMotion.from_params(params) is first
    data = next(f for f in sorted(bag.iterdir()) if f.suffix == ".mcap")
    stat = data.stat()
    os.utime(data, ns=(stat.st_atime_ns, stat.st_mtime_ns + 1_000_000_000))  # written again
    again = RecordedMotion.from_params(params)
    assert again is not first and (again.t == first.t).all()


def test_streamed_timing_check_gives_the_warnings_of_the_whole_array() -> None:
    """The player no longer holds a topic's times: StreamTiming, fed them one at a time (with
    its second pass where the median or the gap threshold falls inside a bin), gives the
    warnings check_stream gives on the whole array: steady clocks, jittered receive times, bursts,
    gaps near 5 medians, repeated times, too few messages."""
    import numpy as np

    from tow_common.bag_replay import StreamTiming

    rng = np.random.default_rng(7)
    cases = {
        "steady 100 Hz": np.arange(2000) * 10_000_000,
        "jittered 100 Hz": np.cumsum(rng.normal(10_000_000, 400_000, 3000)).astype(np.int64),
        "50 Hz with gaps": np.concatenate([np.arange(500) * 20_000_000,
                                           12_000_000_000 + np.arange(500) * 20_000_000]),
        "gap at 5 medians": np.cumsum(np.r_[[10_000_000] * 50, 50_000_000, 50_000_001,
                                            [10_000_000] * 50, 49_999_999]),
        "jitter and gaps": np.cumsum(np.where(rng.random(4000) < 0.01, 80_000_000,
                                              rng.integers(9_000_000, 11_000_000, 4000))),
        "bursts": np.cumsum(np.where(np.arange(1000) % 10 == 0, 100_000_000, 10_000)),
        "repeated times": np.repeat(np.arange(100) * 10_000_000, 3),
        "one message": np.array([5]),
        "two messages": np.array([5, 10_000_005]),
        "1 Hz": np.arange(30) * 1_000_000_000 + rng.integers(0, 1000, 30),
    }
    for name, ns in cases.items():
        base = int(ns[0]) - 1_000_000_000
        times = (ns - base) * 1e-9
        want = check_stream("/x", times)
        timing = StreamTiming()
        for t in ns:
            timing.add(int(t))
        bins = timing.needs()
        if bins:
            timing.start_refine(bins)
            for t in ns:
                timing.refine(int(t))
        assert timing.warnings("/x", 100.0, base) == want, name
        assert len(timing.bins) < 1000, name  # bounded by the spread of the intervals


def _counting_reader(monkeypatch: pytest.MonkeyPatch) -> list[list[int]]:
    """Instrument rosbags' AnyReader.messages: one counter per iterator opened, of the messages
    it has handed out so far."""
    from rosbags.highlevel import AnyReader

    opened: list[list[int]] = []
    original = AnyReader.messages

    def counting(self, *args, **kwargs):
        box = [0]
        opened.append(box)
        for item in original(self, *args, **kwargs):
            box[0] += 1
            yield item

    monkeypatch.setattr(AnyReader, "messages", counting)
    return opened


@pytest.mark.parametrize("storage", [StoragePlugin.MCAP, StoragePlugin.SQLITE3])
def test_the_player_reads_the_bag_as_it_plays_it(ros_domain: int, tmp_path: Path, storage: StoragePlugin,
                                                 monkeypatch: pytest.MonkeyPatch) -> None:
    """An hour at 100 Hz took 585 MB: the player read every message into a list before the
    first was sent. Each message is now read from the bag when it is due: at every publication
    the reader of the pass has handed out at most one message more than were sent in it, on each
    pass of --loop too (the recording's check before it reads the bag and keeps none of it)."""
    import argparse

    import rclpy

    from tow_analysis.bag_player import _Player

    n = 300
    bag = _write(tmp_path / "bag", [0.01 * k for k in range(n)], [0.001 * k for k in range(n)], storage)
    opened = _counting_reader(monkeypatch)
    plan = load_plan(bag)
    checked = len(opened)  # the check's own passes (each read to the end, then closed)
    sent: dict[int, int] = {}  # iterator index -> messages published from it
    ahead: list[int] = []
    stamps: list[float] = []

    class FakePublisher:
        def publish(self, data: bytes) -> None:
            current = len(opened) - 1
            sent[current] = sent.get(current, 0) + 1
            ahead.append(opened[current][0] - sent[current])
            msg = TS.deserialize_cdr(data, "geometry_msgs/msg/PoseStamped")
            stamps.append(msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec)
            if len(stamps) == 2 * n + n // 2:  # two and a half passes of --loop: stop
                rclpy.shutdown()

    rclpy.init()
    try:
        args = argparse.Namespace(rate=1e6, loop=True, follow_clock=False, restamp_now=False,
                                  remap_map={})
        player = _Player(plan, args)
        player.pubs = {topic: FakePublisher() for topic in player.pubs}
        player.play_timed()
        player.close()
        player.node.destroy_node()
    finally:
        if rclpy.ok():
            rclpy.shutdown()
    assert len(stamps) == 2 * n + n // 2
    assert max(ahead) <= 1, max(ahead)  # (the player of a list: n - 1)
    assert len(opened) - checked == 3  # one reader per pass
    # the passes keep the recording's stamps, moved on by one pass each (--loop's time base)
    assert stamps[n] == pytest.approx(stamps[0] + 3.0, abs=1e-6)
    assert stamps[2 * n + 7] == pytest.approx(stamps[7] + 6.0, abs=1e-6)


def test_a_stamp_timed_plan_is_merged_lazily_in_stamp_order(tmp_path: Path,
                                                            monkeypatch: pytest.MonkeyPatch) -> None:
    """The lockstep player (stamp timing) merges one stream per topic by header stamp: in stamp
    order across topics, as the sort of the whole list was, holding one message per stream."""
    import numpy as np

    path = tmp_path / "two_topics"
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        pose = writer.add_connection("/ship/pose", "geometry_msgs/msg/PoseStamped", typestore=TS)
        other = writer.add_connection("/usbl/pose", "geometry_msgs/msg/PoseStamped", typestore=TS)
        for k in range(200):
            log = round((100.0 + 0.01 * k) * 1e9)
            writer.write(pose, log, TS.serialize_cdr(_pose(20.0 + 0.01 * k, 0.0),
                                                     "geometry_msgs/msg/PoseStamped"))
            # the second stream arrives 0.25 s late: receive order is not stamp order
            writer.write(other, log + 250_000_000,
                         TS.serialize_cdr(_pose(20.005 + 0.01 * k, 0.0), "geometry_msgs/msg/PoseStamped"))
    opened = _counting_reader(monkeypatch)
    plan = load_plan(path, timing="stamp", expected=())
    assert plan.timing == "stamp" and plan.count == 400 and plan.warnings == []
    before = len(opened)
    stream = plan.iter_messages()
    got = []
    for m in stream:
        got.append(m)
        assert sum(box[0] for box in opened[before:]) <= len(got) + 2  # one ahead per topic
    assert len(opened) - before == 2
    t = np.array([m.t for m in got])
    assert np.all(np.diff(t) > 0) and t[0] == 0.0 and t[-1] == pytest.approx(plan.duration)
    assert [m.topic for m in got[:4]] == ["/ship/pose", "/usbl/pose"] * 2


def test_header_stamps_are_read_from_the_bytes_as_deserialising_gives_them() -> None:
    """The stamp-timed stream reads a header-first type's stamp from CDR bytes 4-12 (either byte
    order); other types are deserialised."""
    from tow_common.bag_replay import _header_stamp_ns, _StampReader

    class Reader:  # what _StampReader uses of rosbags' AnyReader
        typestore = TS

        def deserialize(self, data: bytes, msgtype: str) -> object:
            return TS.deserialize_cdr(data, msgtype)

    stamp_of = _StampReader(Reader())
    pose = _pose(1234.000000567, 0.5)
    for little in (True, False):
        data = bytes(TS.serialize_cdr(pose, "geometry_msgs/msg/PoseStamped", little_endian=little))
        assert stamp_of(data, "geometry_msgs/msg/PoseStamped") == 1_234_000_000_567
    clock = TS.types["rosgraph_msgs/msg/Clock"](clock=pose.header.stamp)  # no header: 0
    assert stamp_of(bytes(TS.serialize_cdr(clock, "rosgraph_msgs/msg/Clock")), "rosgraph_msgs/msg/Clock") == 0
    assert _header_stamp_ns(pose) == 1_234_000_000_567
