"""The fault matrix of docs/reliability.md, one test per row: real nodes, a scripted ship sensor.

Every test runs the live compensation path on wall time (``imu_to_sheave+simplified_sheave``
composed in one process, ``winch_driver`` in another; flume_46cm), plays the ship's sensor from
the test process (:mod:`fault_harness`), injects one fault, and asserts

* the diagnostic: level and the words that name the problem (topic, field, key, offset);
* the setpoint: never further than ``BOUND`` from the truth while every status is OK (but the
  drum's own, ``Record.drum_only``), and the hold it should be in while the fault lasts;
* that no process died.
"""

from __future__ import annotations

import itertools
import math
import re
import signal
from collections.abc import Callable, Iterator
from contextlib import ExitStack, contextmanager

import pytest
from fault_harness import (
    ERROR,
    OK,
    RELIABLE_QOS,
    SENSOR_QOS,
    STALE,
    WARN,
    Fault,
    Sample,
    ShipScript,
    true_setpoint,
)
from geometry_msgs.msg import PoseStamped

from ros_harness import tow_node

pytestmark = pytest.mark.ros

#: |setpoint - truth| allowed while every status is OK with MRU (pose) input, m: the law on the
#: exact displacement leaves only the stamp-to-sample alignment (none: stamps are carried).
BOUND_POSE = 0.002
#: The same for IMU-only input after warm-up, m: the heave estimator's accuracy on the flume's
#: 4 cm / 2 s motion with the short cut-off configured below (docs/ship-motion.md).
BOUND_IMU = 0.01
#: Heave filter for the flume's 2 s motion, so that a test warms up in seconds, not minutes.
FLUME_HEAVE = ("heave.adaptive:=false", "heave.cutoff_period:=10.0")

SCENARIO = "scenario:=flume_46cm"


@contextmanager
def live_graph(*params: str, separate: bool = False) -> Iterator[dict]:
    """Start the live path; yields the processes by name."""
    with ExitStack() as stack:
        procs = {}
        if separate:
            procs["imu_to_sheave"] = stack.enter_context(tow_node("imu_to_sheave", SCENARIO, *params))
            procs["simplified_sheave"] = stack.enter_context(tow_node("simplified_sheave", SCENARIO, *params))
        else:
            procs["composed"] = stack.enter_context(
                tow_node("imu_to_sheave+simplified_sheave", SCENARIO, *params))
        procs["winch_driver"] = stack.enter_context(tow_node("winch_driver", SCENARIO))
        yield procs


def assert_alive(procs: dict) -> None:
    dead = {name: p.returncode for name, p in procs.items() if p.poll() is not None}
    assert not dead, f"processes died: {dead}"


@pytest.fixture
def mru(ros_domain: int) -> Iterator[ShipScript]:
    script = ShipScript("/ship/pose", SENSOR_QOS)
    yield script
    script.close()


def start(script: ShipScript, procs: dict) -> None:
    assert script.wait_for_graph(40.0), f"graph did not come up: {[p.poll() for p in procs.values()]}"


# --- streams and QoS ------------------------------------------------------------------------


@pytest.mark.parametrize("qos", [SENSOR_QOS, RELIABLE_QOS], ids=["best_effort", "reliable"])
def test_mru_drives_the_graph_with_either_qos(ros_domain: int, qos) -> None:
    script = ShipScript("/ship/pose", qos)
    try:
        with live_graph() as procs:
            start(script, procs)
            script.play(6.0)
            rec = script.record
            assert len(rec.setpoints) > 300, f"only {len(rec.setpoints)} setpoints in 6 s at 100 Hz"
            worst, n = rec.worst_error_while_ok(true_setpoint, start=1.0)
            assert n > 200, f"only {n} setpoints while every status was OK: {rec.messages(WARN)[-3:]}"
            assert worst < BOUND_POSE
            assert_alive(procs)
    finally:
        script.close()


# --- stamps ---------------------------------------------------------------------------------


@pytest.mark.parametrize("offset_s", [300.0, -300.0], ids=["ahead", "behind"])
def test_one_sample_stamped_far_off_is_refused_and_does_not_poison(mru: ShipScript, offset_s: float) -> None:
    with live_graph() as procs:
        start(mru, procs)
        t_bad = mru.now() + 3.0

        def far(t: float, s: Sample) -> Sample:
            if abs(t - t_bad) < 0.005:
                s.stamp_ns += round(offset_s * 1e9)
            return s

        mru.play(8.0, far)
        rec = mru.record
        flagged = [m for m in rec.messages(text="/ship/pose")
                   if "header.stamp" in m and re.search(r"\b(299|300)\.\d+ s (ahead of|behind)", m)]
        assert flagged, f"no diagnostic naming the topic and the 300 s offset: {rec.messages()[-5:]}"
        after = [sp for sp in rec.setpoints if sp[0] > t_bad + 1.0]
        assert len(after) > 300, "later valid samples were not accepted"
        worst, _ = rec.worst_error_while_ok(true_setpoint, start=t_bad + 1.0)
        assert worst < BOUND_POSE
        assert all(abs(sp[1] - t_bad) < 60.0 for sp in rec.setpoints), "a far-off stamp reached the winch"
        assert rec.all_ok(mru.now() - 0.5, grace=0.0), rec.levels_at(mru.now())
        assert_alive(procs)


@pytest.mark.parametrize("kind", ["duplicate", "backward"])
def test_duplicated_and_backward_stamps_are_dropped(mru: ShipScript, kind: str) -> None:
    with live_graph() as procs:
        start(mru, procs)
        t_bad = mru.now() + 2.0
        last = {"stamp": 0}

        def bad(t: float, s: Sample) -> Sample:
            if t_bad <= t < t_bad + 1.0 and round(t * 100) % 10 == 0:
                s.stamp_ns = last["stamp"] if kind == "duplicate" else last["stamp"] - 50_000_000
            last["stamp"] = s.stamp_ns
            return s

        mru.play(5.0, bad)
        rec = mru.record
        assert rec.messages(text="stamp"), f"no stamp diagnostic: {rec.messages()[-5:]}"
        stamps = [sp[1] for sp in rec.setpoints]
        assert all(b > a for a, b in itertools.pairwise(stamps)), "setpoint stamps not increasing"
        worst, n = rec.worst_error_while_ok(true_setpoint, start=1.0)
        assert n > 100 and worst < BOUND_POSE
        assert_alive(procs)


def test_a_sensor_clock_running_fast_is_refused_the_winch_holds_then_tracks_again(
        mru: ShipScript) -> None:
    """The MRU's stamps run 5 % fast (a driver stamping its sample count at a wrong nominal
    rate), then at the right rate again from where they were. On a 3 s input.clock_rate_window
    (the default is 20 s; the same check): ERROR naming the topic, the rate and the key within the
    window, the samples refused while the stamps are still well inside input.max_stamp_offset, the
    compensator holds on a stale displacement; once the stamps agree, OK and tracking again."""
    # a 1 % tolerance (the default is 0.2 %): this script, paced by a loaded machine, fell behind
    # its own stamps by 0.5 % over the 3 s window in CI, a slow "driver" itself
    with live_graph("input.clock_rate_window:=3.0", "input.max_clock_rate_error:=0.01") as procs:
        start(mru, procs)
        t0 = mru.now()
        fixed: dict[str, float] = {}

        def fast(t: float, s: Sample) -> Sample:
            s.stamp_ns += round(0.05 * (t - t0) * 1e9)
            return s

        def agreeing(t: float, s: Sample) -> Sample:
            s.stamp_ns += round(fixed.setdefault("offset", 0.05 * (t - t0)) * 1e9)
            return s

        t_fix = mru.play(5.5, fast)
        mru.play(7.0, agreeing)
        rec = mru.record
        measured = re.compile(r"/ship/pose: header\.stamp runs (\d+\.\d+) % fast against the node's clock")
        named = [(a, m) for a, n, lv, m in rec.statuses if lv == ERROR and "input.max_clock_rate_error" in m
                 and (found := measured.search(m)) and 4.0 <= float(found.group(1)) <= 6.0]
        assert named, f"the fast clock was not flagged: {rec.messages()[-5:]}"
        t_err = named[0][0]
        assert t_err < t0 + 3.0 + 1.0, f"flagged late, {t_err - t0:.2f} s after the clock went fast"
        assert not rec.messages(text="input.max_stamp_offset"), "refused for its offset, not its rate"
        held = [sp for sp in rec.setpoints if t_err + 1.2 < sp[0] < t_fix]
        assert held and max(abs(r) for *_, r in held[-5:]) < 1e-9, "the winch was not held"
        assert len({p for _, _, p, _ in held[-5:]}) == 1, "the held payout moved"
        # OK again: the newer half of the window flat (1.5 s), then the compensator's resume ramp
        # (seen 1.9 s alone, 3.5 s with the whole matrix running on a loaded 2-core machine)
        cleared = [a for a in (t_fix + 0.1 * k for k in range(60)) if rec.all_ok(a)]
        assert cleared and cleared[0] < t_fix + 5.0, f"not OK again after the fix: {rec.levels_at(mru.now())}"
        moving = [sp for sp in rec.setpoints if sp[0] > cleared[0] and sp[3] != 0.0]
        assert len(moving) > 100, "not tracking again once the stamps agree"
        assert_alive(procs)


# --- bad values -----------------------------------------------------------------------------


@pytest.mark.parametrize("value", [math.nan, math.inf], ids=["nan", "inf"])
def test_non_finite_field_holds_and_recovers(mru: ShipScript, value: float) -> None:
    with live_graph() as procs:
        start(mru, procs)
        t_bad = mru.now() + 3.0

        def corrupt(t: float, s: Sample) -> Sample:
            if t_bad <= t < t_bad + 1.0:
                s.position = (s.position[0], s.position[1], value)
            return s

        mru.play(7.0, corrupt)
        rec = mru.record
        errors = rec.messages(ERROR, "position.z")
        assert errors, f"no ERROR naming the field: {rec.messages()[-5:]}"
        assert all(math.isfinite(p) and math.isfinite(r) for _, _, p, r in rec.setpoints)
        during = [sp for sp in rec.setpoints if t_bad + 0.3 < sp[1] < t_bad + 1.0]
        assert during and max(p for *_, p, _ in during) - min(p for *_, p, _ in during) < 1e-9, \
            "the payout moved while the input was invalid"
        worst, n = rec.worst_error_while_ok(true_setpoint, start=t_bad + 2.0)
        assert n > 100 and worst < BOUND_POSE
        assert_alive(procs)


@pytest.mark.parametrize("quaternion", [(0.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 2.0)], ids=["zero", "norm2"])
def test_bad_quaternion_holds(mru: ShipScript, quaternion) -> None:
    with live_graph() as procs:
        start(mru, procs)
        t_bad = mru.now() + 2.0

        def corrupt(t: float, s: Sample) -> Sample:
            if t_bad <= t < t_bad + 1.0:
                s.orientation = quaternion
            return s

        mru.play(6.0, corrupt)
        rec = mru.record
        assert rec.messages(ERROR, "orientation"), f"no ERROR naming the orientation: {rec.messages()[-5:]}"
        worst, n = rec.worst_error_while_ok(true_setpoint, start=1.0)
        assert n > 100 and worst < BOUND_POSE
        assert_alive(procs)


def test_wrong_frame_id_is_refused(mru: ShipScript) -> None:
    with live_graph() as procs:
        start(mru, procs)

        def wrong(_t: float, s: Sample) -> Sample:
            s.frame_id = "map"
            return s

        mru.play(3.0, wrong)
        rec = mru.record
        assert rec.messages(ERROR, "frame_id"), f"no ERROR naming frame_id: {rec.messages()[-5:]}"
        moved = [p for _, _, p, _ in rec.setpoints if abs(p) > 1e-9]
        assert not moved, "a sample in an unknown frame moved the winch"
        assert_alive(procs)


def test_two_mrus_interleaved_on_one_topic_are_refused_then_tracks_again(mru: ShipScript) -> None:
    """A second MRU (mounted 5 mm higher, its own stamps 5 ms apart from the first's) publishes on
    /ship/pose beside the first: before, both were taken by turns and the setpoint jumped between
    them with every status OK. Now: ERROR naming the topic and the 2 publishers, nothing taken
    (the compensator holds on a stale displacement); OK and within the bound once it is gone."""
    with live_graph() as procs:
        start(mru, procs)
        mru.play(3.0)
        second = mru.node.create_publisher(PoseStamped, "/ship/pose", SENSOR_QOS)
        t_second = mru.now()

        def both(_t: float, s: Sample) -> Sample:
            x, y, z = s.position
            other = Sample(s.stamp_ns + 5_000_000, position=(x, y, z + 0.005), frame_id=s.frame_id)
            second.publish(mru._message(other))
            return s

        mru.play(3.0, both)
        mru.node.destroy_publisher(second)
        t_gone = mru.now()
        mru.play(4.0)
        rec = mru.record
        flagged = rec.messages(ERROR, "2 publishers")
        assert flagged and "/ship/pose" in flagged[0], f"no ERROR naming 2 publishers: {rec.messages()[-5:]}"
        worst, _ = rec.worst_error_while_ok(true_setpoint)
        assert worst < BOUND_POSE, f"a setpoint {worst * 1e3:.1f} mm off the truth with every status OK"
        held = [sp for sp in rec.setpoints if t_second + 1.5 < sp[0] < t_gone]
        assert held and all(r == 0.0 for *_, r in held[-5:]), "not holding while two MRUs publish"
        _, n_after = rec.worst_error_while_ok(true_setpoint, start=t_gone + 1.0)
        assert n_after > 150, f"not tracking again after the second MRU left: {rec.levels_at(mru.now())}"
        assert_alive(procs)


# --- dropouts -------------------------------------------------------------------------------


def one_sample(t0: float, change: Callable[[Sample], None]) -> tuple[Fault, list[float]]:
    """A fault that applies ``change`` to exactly one sample, the first at or after ``t0`` s of
    script time, and the list of the times it was applied (one, once played past ``t0``)."""
    done: list[float] = []

    def fault(t: float, s: Sample) -> Sample:
        if t >= t0 and not done:
            done.append(t)
            change(s)
        return s

    return fault, done


def test_a_one_sample_pose_spike_leaves_the_setpoint_right(mru: ShipScript) -> None:
    # one /ship/pose sample 1 m off in z (an MRU glitch): it had gone to the winch as a 1 m,
    # 150 m/s sheave displacement with every status OK; now it is replaced by its neighbours'
    # line and the setpoint stays within BOUND_POSE
    with live_graph() as procs:
        start(mru, procs)
        mru.play(2.0)
        t_spike = mru.now() + 1.0
        spike, spiked = one_sample(t_spike, lambda s: setattr(s, "position", (*s.position[:2],
                                                                             s.position[2] + 1.0)))
        mru.play(4.0, spike)
        assert len(spiked) == 1
        worst, n = mru.record.worst_error_while_ok(true_setpoint, start=t_spike - 1.0)
        assert n > 250 and worst < BOUND_POSE, (worst, n)
        assert_alive(procs)


def test_a_pose_stream_spiking_every_second_is_warned_naming_topic_and_field(mru: ShipScript) -> None:
    # one /ship/pose sample 1 m off in z every second: each is replaced, and the input status
    # says the MRU keeps spiking (3 within 10 s); before it read OK with no count
    with live_graph() as procs:
        start(mru, procs)
        mru.play(2.0)
        t0 = mru.now()
        done: list[float] = []

        def every_second(t: float, s: Sample) -> Sample:
            if t >= t0 + len(done):
                done.append(t)
                s.position = (*s.position[:2], s.position[2] + 1.0)
            return s

        mru.play(6.0, every_second)
        rec = mru.record
        assert len(done) >= 5, done
        warned = rec.messages(WARN, text="keeps spiking")
        assert warned, f"no keeps-spiking WARN: {rec.messages()[-5:]}"
        assert "/ship/pose" in warned[0] and "pose.position" in warned[0], warned[0]
        worst, n = rec.worst_error_while_ok(true_setpoint, start=t0 - 1.0)
        assert n > 100 and worst < BOUND_POSE, (worst, n)
        assert_alive(procs)


def test_three_second_dropout_holds_then_tracks_again(mru: ShipScript) -> None:
    with live_graph() as procs:
        start(mru, procs)
        mru.play(4.0)
        t_gap = mru.now()
        mru.idle(3.0)
        t_back = mru.play(6.0)
        rec = mru.record
        stale = [m for a, n, lv, m in rec.statuses if t_gap < a < t_gap + 3.0 and lv in (WARN, ERROR, STALE)]
        assert stale, "the dropout was not flagged"
        held = [sp for sp in rec.setpoints if t_gap + 1.0 < sp[0] < t_gap + 3.0]
        assert held, "no hold setpoints during the dropout"
        assert max(abs(r) for *_, r in held[-5:]) < 1e-9, "the rate did not ramp to 0 while holding"
        worst, n = rec.worst_error_while_ok(true_setpoint, start=t_gap + 3.0 + 2.0)
        assert n > 200, f"not tracking again 2 s after the dropout: {rec.levels_at(t_back)}"
        assert worst < BOUND_POSE
        assert_alive(procs)


def test_sensor_that_stops_for_good_leaves_a_finite_hold(mru: ShipScript) -> None:
    with live_graph() as procs:
        start(mru, procs)
        mru.play(3.0)
        t_stop = mru.now()
        mru.idle(6.0)
        rec = mru.record
        late = [sp for sp in rec.setpoints if sp[0] > t_stop + 2.0]
        assert late, "the compensator stopped sending (no hold setpoints)"
        assert len({p for _, _, p, _ in late}) == 1 and all(r == 0.0 for *_, r in late)
        levels = rec.levels_at(mru.now())
        assert max(levels.values()) >= WARN, levels
        assert_alive(procs)


def test_a_frozen_driver_that_republishes_its_last_sample_is_refused_then_tracks_again(
        mru: ShipScript) -> None:
    """The MRU's serial link goes; its driver goes on publishing the last sample with new stamps
    for 5 s. After input.frozen_timeout (2 s) of values repeated to the last bit: ERROR naming it,
    nothing taken (the compensator holds on a stale displacement); every status OK never comes
    with a setpoint off the truth; when the values move again, tracking again."""
    with live_graph() as procs:
        start(mru, procs)
        mru.play(3.0)
        t_freeze = mru.now()
        last: list[Sample] = []

        def frozen(t: float, s: Sample) -> Sample:
            if not last:
                last.append(s)
            kept = last[0]
            return Sample(s.stamp_ns, kept.position, kept.orientation, frame_id=s.frame_id)

        mru.play(5.0, frozen)
        t_back = mru.play(6.0)
        rec = mru.record
        named = [(a, m) for a, n, lv, m in rec.statuses
                 if lv == ERROR and "repeated to the last bit" in m and a > t_freeze]
        assert named, f"the frozen stream was not flagged: {rec.messages()[-5:]}"
        assert named[0][0] < t_freeze + 2.0 + 1.5, f"flagged late, at {named[0][0] - t_freeze:.2f} s"
        held = [sp for sp in rec.setpoints if t_freeze + 3.5 < sp[0] < t_freeze + 5.0]
        assert held and max(abs(r) for *_, r in held[-5:]) < 1e-9, "the winch was not held"
        # from the ERROR on, no setpoint comes with every status OK but off the truth (the first
        # input.frozen_timeout of a freeze cannot be told from a ship at rest: that is the delay)
        worst, _ = rec.worst_error_while_ok(true_setpoint, start=named[0][0])
        assert worst < BOUND_POSE, worst
        _, n_after = rec.worst_error_while_ok(true_setpoint, start=t_freeze + 5.0 + 2.0)
        assert n_after > 200, f"not tracking again after the freeze: {rec.levels_at(t_back)}"
        assert_alive(procs)


# --- limits ---------------------------------------------------------------------------------


def test_setpoint_beyond_the_envelope_is_refused_at_the_edge(mru: ShipScript) -> None:
    """A steady 15 m displacement asks for ~ +10 m of payout on the 1.2 m flume line."""
    with live_graph() as procs:
        start(mru, procs)

        def far(_t: float, s: Sample) -> Sample:
            s.position = (15.0, 0.0, 0.0)
            return s

        mru.play(4.0, far)
        rec = mru.record
        errors = rec.messages(ERROR, "payout")
        assert errors, f"no ERROR about the payout limit: {rec.messages()[-5:]}"
        assert max(p for _, _, p, _ in rec.setpoints) <= 0.3 + 1e-9, "setpoint beyond the cable's envelope"
        assert_alive(procs)


# --- processes ------------------------------------------------------------------------------


def test_compensator_killed_mid_run_leaves_the_winch_holding(mru: ShipScript) -> None:
    with live_graph(separate=True) as procs:
        start(mru, procs)
        mru.play(3.0)
        procs["simplified_sheave"].send_signal(signal.SIGKILL)
        procs["simplified_sheave"].wait(5)
        t_kill = mru.now()
        mru.play(4.0)
        rec = mru.record
        winch = [m for a, n, lv, m in rec.statuses if a > t_kill and "winch_driver" in n and lv >= WARN]
        assert winch, f"winch_driver did not report the lost setpoints: {rec.messages()[-5:]}"
        alive = {k: v for k, v in procs.items() if k != "simplified_sheave"}
        assert_alive(alive)


def test_winch_driver_killed_mid_run_leaves_the_rest_running(mru: ShipScript) -> None:
    with live_graph(separate=True) as procs:
        start(mru, procs)
        mru.play(2.0)
        procs["winch_driver"].send_signal(signal.SIGKILL)
        procs["winch_driver"].wait(5)
        t_kill = mru.now()
        mru.play(3.0)
        after = [sp for sp in mru.record.setpoints if sp[0] > t_kill + 0.5]
        assert len(after) > 150, "the compensator stopped when the winch_driver died"
        assert_alive({k: v for k, v in procs.items() if k != "winch_driver"})


# --- IMU-only input -------------------------------------------------------------------------

#: flume-scale warm-up: a fixed 10 s cut-off for the 2 s motion and a 10 s gravity window
#: (about 37 s before OK: docs/ship-motion.md), and the flume's drift tolerance (5 mm + 0.1 Hs;
#: the 0.1 m default is ship scale).
FLUME_IMU = ("input:=imu", *FLUME_HEAVE, "heave.gravity_window:=10.0", "heave.max_drift:=0.005")


@contextmanager
def warmed_moving_imu() -> Iterator[tuple[ShipScript, dict]]:
    """The heaving rig's best-effort IMU (4 cm / 2 s, a 0.5 mg bias on every axis) on the live
    path with the flume-scale warm-up, played until its estimate is OK; yields the script and the
    processes."""
    bias = 0.5e-3 * 9.80665
    script = ShipScript("/ship/imu", SENSOR_QOS, bias=(bias, bias, bias))
    try:
        with live_graph(*FLUME_IMU) as procs:
            start(script, procs)
            rec = script.record
            script.play(60.0, until=lambda: bool(rec.messages(OK, "imu_to_sheave: input")))
            assert rec.messages(OK, "imu_to_sheave: input"), f"never OK: {rec.messages()[-3:]}"
            yield script, procs
    finally:
        script.close()


@pytest.fixture
def imu(ros_domain: int) -> Iterator[ShipScript]:
    # a still IMU that reports standard gravity and a 0.5 mg bias on every axis (a MEMS unit):
    # the estimator assumed 9.81 before, which alone gave metres of false heave
    bias = 0.5e-3 * 9.80665
    script = ShipScript("/ship/imu", SENSOR_QOS, still=True, bias=(bias, bias, bias))
    yield script
    script.close()


def test_still_imu_with_standard_gravity_and_bias_warms_up_then_holds_within_a_centimetre(
        imu: ShipScript) -> None:
    with live_graph(*FLUME_IMU) as procs:
        start(imu, procs)
        end = imu.play(60.0, until=lambda: bool(imu.record.messages(OK, "imu_to_sheave: input")))
        rec = imu.record
        warming = rec.messages(WARN, "warming up")
        assert warming, f"no 'warming up' WARN: {rec.messages()[-5:]}"
        ok_at = next((a for a, n, lv, _ in rec.statuses if "imu_to_sheave: input" in n and lv == OK), None)
        assert ok_at is not None and ok_at > 20.0, f"OK at {ok_at} s: earlier than any warm-up"
        imu.play(8.0)
        worst = max((abs(p) for a, _, p, _ in rec.setpoints if a > ok_at), default=None)
        assert worst is not None and worst < 0.01, f"|setpoint| {worst} m after OK (end {end:.1f} s)"
        assert max(abs(p) for _, _, p, _ in rec.setpoints) < 0.01, "the winch moved during the warm-up"
        assert_alive(procs)


def test_ned_imu_on_an_enu_configuration_is_an_error_naming_imu_frame(ros_domain: int) -> None:
    # an NED/FRD IMU at rest reports the specific force along -z: -g
    script = ShipScript("/ship/imu", SENSOR_QOS, still=True, gravity=-9.80665)
    try:
        with live_graph(*FLUME_IMU) as procs:
            start(script, procs)
            script.play(6.0)
            rec = script.record
            assert rec.messages(ERROR, "imu.frame"), f"no ERROR naming imu.frame: {rec.messages()[-5:]}"
            assert all(abs(p) < 1e-9 for _, _, p, _ in rec.setpoints), "the winch moved"
            assert_alive(procs)
    finally:
        script.close()


def test_imu_without_orientation_is_refused_naming_the_covariance(ros_domain: int) -> None:
    # a bare MEMS IMU (no AHRS): REP-145 says orientation_covariance[0] = -1, and the driver fills
    # the orientation with a placeholder (here the identity the harness sends): taken as a
    # measurement, a level ship whatever it does
    script = ShipScript("/ship/imu", SENSOR_QOS, covariance0=(-1.0, 0.0, 0.0))
    try:
        with live_graph(*FLUME_IMU) as procs:
            start(script, procs)
            script.play(6.0)
            rec = script.record
            named = rec.messages(ERROR, "orientation_covariance[0]")
            assert named and "does not provide orientation" in named[0], rec.messages()[-5:]
            assert not rec.messages(OK, "imu_to_sheave: input"), "OK for an IMU without orientation"
            assert all(abs(p) < 1e-9 for _, _, p, _ in rec.setpoints), "the winch moved"
            assert_alive(procs)
    finally:
        script.close()


def test_moving_imu_survives_a_far_stamp_and_a_three_second_dropout(ros_domain: int) -> None:
    # the done-when of issue 10 with IMU-only input: a best-effort IMU on the heaving rig (4 cm,
    # 2 s, with the 0.5 mg bias), warmed up; one sample stamped 300 s ahead (refused, nothing
    # else changes), then 3 s of silence: WARN re-acquiring, the winch holds, and tracking again
    # 5 design periods (5 x 1 s for the 10 s cut-off) after the data returns, within BOUND_IMU
    with warmed_moving_imu() as (script, procs):
        rec = script.record
        t_bad = script.now() + 2.0

        def far(t: float, s: Sample) -> Sample:
            if abs(t - t_bad) < 0.005:
                s.stamp_ns += round(300.0 * 1e9)
            return s

        script.play(5.0, far)
        assert [m for m in rec.messages(ERROR, "/ship/imu") if "300" in m or "299" in m], \
            f"the far stamp was not named: {rec.messages()[-3:]}"
        worst, n = rec.worst_error_while_ok(true_setpoint, start=t_bad + 1.0)
        assert n > 100 and worst < BOUND_IMU, (worst, n)
        t_gap = script.now()
        script.idle(3.0)
        t_back = script.now()
        script.play(12.0)
        assert rec.messages(WARN, "re-acquiring"), f"no 're-acquiring' WARN: {rec.messages()[-5:]}"
        held = [sp for sp in rec.setpoints if t_gap + 1.0 < sp[0] < t_back + 4.0]
        assert held and max(abs(r) for *_, r in held[-5:]) < 1e-9, "not holding while re-acquiring"
        ok_again = next((a for a, name, lv, _ in rec.statuses
                         if a > t_back and "imu_to_sheave: input" in name and lv == OK), None)
        assert ok_again is not None and ok_again - t_back < 5.0 + 1.5, (ok_again, t_back)
        worst, n = rec.worst_error_while_ok(true_setpoint, start=t_back)
        assert n > 400, f"not tracking after the re-acquisition: {rec.levels_at(script.now())}"
        assert worst < BOUND_IMU, worst
        assert rec.all_ok(script.now() - 0.5, grace=0.0), rec.levels_at(script.now())
        assert_alive(procs)


def test_accelerometer_bias_step_while_ok_is_an_error_then_refitted(ros_domain: int) -> None:
    # the heaving rig's IMU (4 cm / 2 s, 0.5 mg bias measured at warm-up), OK; then its z bias
    # steps by 1 mg (a MEMS bias shifting with temperature). Unchecked that was 50 mm of heave on
    # the 40 mm motion at OK; now ERROR "heave estimate drifting" naming heave.max_drift within
    # 4 wave periods (6.4 s seen live, 5.3 s in the core's test: the slow part needs a few
    # periods), the winch holds, and after the re-fit (2 x 5 design periods) OK and tracking again
    with warmed_moving_imu() as (script, procs):
        rec = script.record
        script.play(3.0)
        t_step = script.now()

        def stepped(_t: float, s: Sample) -> Sample:
            ax, ay, az = s.linear_acceleration
            s.linear_acceleration = (ax, ay, az + 1e-3 * 9.80665)
            return s

        script.play(16.0, stepped)
        drifting = [(a, m) for a, n, lv, m in rec.statuses
                    if a > t_step and lv == ERROR and "heave estimate drifting" in m]
        assert drifting, f"no drift ERROR: {rec.messages()[-5:]}"
        t_err, message = drifting[0]
        assert t_err - t_step < 8.0 and "heave.max_drift" in message, (t_err - t_step, message)
        held = [sp for sp in rec.setpoints if t_err + 1.0 < sp[0] < t_err + 6.0]
        assert held and max(abs(r) for *_, r in held[-5:]) < 1e-9, "not holding after the drift"
        script.play(8.0, stepped)
        worst, n = rec.worst_error_while_ok(true_setpoint, start=t_err)
        assert n > 300, f"not tracking after the re-fit: {rec.levels_at(script.now())}"
        assert worst < BOUND_IMU, worst
        assert_alive(procs)


def test_a_one_sample_acceleration_spike_while_ok_leaves_the_setpoint_right(ros_domain: int) -> None:
    # one sample of the heaving rig's IMU 0.5 g off (a glitch within the 16 g full scale):
    # unguarded it was a velocity step that put the heave 63 mm off the 40 mm motion with status
    # OK; now it is replaced by its neighbours' line, and the setpoint stays within BOUND_IMU
    with warmed_moving_imu() as (script, procs):
        rec = script.record
        t_spike = script.now() + 2.0
        spike, spiked = one_sample(t_spike, lambda s: setattr(
            s, "linear_acceleration", (*s.linear_acceleration[:2], s.linear_acceleration[2] + 0.5 * 9.80665)))
        script.play(8.0, spike)
        assert len(spiked) == 1
        worst, n = rec.worst_error_while_ok(true_setpoint, start=t_spike - 1.0)
        assert n > 400, f"not tracking through the spike: {rec.levels_at(script.now())}"
        assert worst < BOUND_IMU, worst
        assert_alive(procs)
