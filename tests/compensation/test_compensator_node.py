"""A compensator node in its own process: good input tracks the law, bad input is reported and held."""

from __future__ import annotations

import itertools
import math
import signal
import time

import pytest

from ros_harness import ProbeNode, tow_node
from tow_common.middleware import apply_host_only

apply_host_only()

from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from geometry_msgs.msg import Vector3Stamped  # noqa: E402
from rclpy.time import Time  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from tow_common.node_runtime import STREAM_QOS, seconds_to_stamp, stamp_to_seconds  # noqa: E402
from tow_common.scenario import load_scenario  # noqa: E402
from tow_compensation.compensator import Compensator  # noqa: E402

STALE_TIMEOUT = 2.0
LEAD = 1.0  # s, see test_rigorous_sheave_node_tracks_good_input_and_survives_bad_input


class Harness(ProbeNode):
    """Test-side node: publishes the compensator's inputs, collects setpoints and diagnostics."""

    def __init__(self) -> None:
        super().__init__("compensator_test_harness", spin_period=0.05)
        self.pub_disp = self.node.create_publisher(Vector3Stamped, "/sheave/displacement", STREAM_QOS)
        self.pub_vel = self.node.create_publisher(Vector3Stamped, "/sheave/velocity", STREAM_QOS)
        self.pub_angle = self.node.create_publisher(JointState, "/tow/angle", STREAM_QOS)
        self.setpoints: list[JointState] = []
        self.diagnostics: list[str] = []
        self.node.create_subscription(JointState, "/winch/setpoint", self.setpoints.append, STREAM_QOS)
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, 10)

    def _on_diag(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            values = " ".join(f"{kv.key}={kv.value}" for kv in status.values)
            self.diagnostics.append(f"[{status.level[0]}] {status.name}: {status.message} {values}")


    def wait_for_rigorous_node(self, node_process) -> None:
        """Until the node under test (a rigorous law: it takes the angle) has matched the harness'
        displacement and angle publishers and publishes /winch/setpoint (30 s)."""
        assert self.spin_until(lambda: (self.pub_disp.get_subscription_count() > 0
                                        and self.pub_angle.get_subscription_count() > 0
                                        and self.node.count_publishers("/winch/setpoint") > 0),
                               30.0), f"node did not come up: {node_process.poll()}"

    def vector(self, pub, stamp: float, xyz: tuple[float, float, float], stamp_ns: int | None = None) -> None:
        msg = Vector3Stamped()
        exact = stamp_ns is not None
        msg.header.stamp = Time(nanoseconds=stamp_ns).to_msg() if exact else seconds_to_stamp(stamp)
        msg.header.frame_id = "seakeeping"
        msg.vector.x, msg.vector.y, msg.vector.z = xyz
        pub.publish(msg)

    def angle(self, stamp: float, value: float, name: str = "tow_line") -> None:
        msg = JointState()
        msg.header.stamp = seconds_to_stamp(stamp)
        msg.name = [name]
        msg.position = [value]
        self.pub_angle.publish(msg)

    def sample(self, stamp: float, d: tuple[float, float, float], v=(0.0, 0.0, 0.0), angle=None,
               stamp_ns: int | None = None) -> None:
        if angle is not None:
            self.angle(stamp, angle)
        self.vector(self.pub_vel, stamp, v, stamp_ns)
        self.vector(self.pub_disp, stamp, d, stamp_ns)

    def has_setpoint(self, stamp: float) -> bool:
        return any(abs(stamp_to_seconds(m.header.stamp) - stamp) < 1e-6 for m in self.setpoints)

    def diag_has(self, *words: str, since: int = 0) -> bool:
        return any(all(w in line for w in words) for line in self.diagnostics[since:])


@pytest.fixture
def node_process(ros_domain):
    # The stamps run LEAD s ahead of the node's clock and count from readings taken seconds apart:
    # a wide stamp-offset tolerance (the check has tests of its own in test_live_qos.py).
    # No ramp after a hold (compensator.hold_ramp_time 0; the core tests cover it): the node may
    # hold at start-up before the first sample arrives, and the test compares setpoints with the law.
    with tow_node("rigorous_sheave", "scenario:=preliminary", f"compensator.stale_timeout:={STALE_TIMEOUT}",
                  f"compensator.angle_stale_timeout:={STALE_TIMEOUT}",
                  "input.max_stamp_offset:=60.0",
                  "compensator.hold_ramp_time:=0.0") as proc:
        yield proc


def test_rigorous_sheave_node_tracks_good_input_and_survives_bad_input(node_process):
    h = Harness()
    try:
        connected = h.spin_until(
            lambda: (
                h.pub_disp.get_subscription_count() > 0
                and h.pub_angle.get_subscription_count() > 0
                and h.node.count_publishers("/winch/setpoint") > 0
            ),
            timeout=30.0,
        )
        assert connected, f"node did not come up: {node_process.poll()}"
        # Stamps run LEAD s ahead of the node's wall clock: the timer's hold setpoints (published
        # before any data arrives, stamped with the clock) then never come after the data's
        # stamps, which the node would not publish (the setpoint stream stays monotonic).
        t0 = time.time() + LEAD
        theta = math.radians(22.0)

        # good input: the setpoint is the projection on the measured angle, stamped like the input
        h.angle(t0 - 0.05, theta)  # the angle comes first, as in the lockstep graph
        h.spin_until(lambda: False, 0.3)
        good = []
        sent_ns: dict[float, int] = {}
        for k in range(10):
            # a clock's integer-ns stamp: +123 ns is below the float resolution of epoch seconds
            stamp_ns = round(t0 * 1e6) * 1000 + 10_000_000 * k + 123
            stamp = stamp_ns * 1e-9
            d = (0.1 * k / 10, 0.0, 0.3 - 0.02 * k)
            h.sample(stamp, d, v=(0.2, 0.0, -1.0), angle=theta, stamp_ns=stamp_ns)
            sent_ns[stamp] = stamp_ns
            good.append((stamp, d))
            h.spin_until(lambda: False, 0.01)
        assert h.spin_until(lambda: all(h.has_setpoint(s) for s, _ in good), 10.0), "missing setpoints"
        for stamp, d in good:
            msg = next(m for m in h.setpoints if abs(stamp_to_seconds(m.header.stamp) - stamp) < 1e-6)
            assert list(msg.name) == ["winch"], h.diagnostics
            got_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            assert got_ns == sent_ns[stamp]  # the input's stamp, to the nanosecond
            expected = d[0] * math.cos(theta) + d[2] * math.sin(theta)
            assert msg.position[0] == pytest.approx(expected, abs=1e-9), h.diagnostics
            assert msg.velocity[0] == pytest.approx(0.2 * math.cos(theta) - math.sin(theta), abs=1e-9)
        last_good = next(
            m
            for m in h.setpoints
            if h.has_setpoint(good[-1][0]) and abs(stamp_to_seconds(m.header.stamp) - good[-1][0]) < 1e-6
        ).position[0]

        # bad input, one kind at a time
        t = t0 + 0.2
        h.sample(t, (0.0, 0.0, math.nan), angle=theta)
        assert h.spin_until(lambda: h.diag_has("/sheave/displacement", "vector.z = nan", "not finite"), 10.0)
        t += 0.01
        h.sample(t, (0.0, 0.0, 0.1), angle=math.radians(190.0))  # (0, 180): the line goes up
        assert h.spin_until(
            lambda: h.diag_has("/tow/angle", "position[0]", "(190 deg)", "outside (0, 180)"), 10.0
        )
        t += 0.01
        h.sample(t, (0.0, 0.0, 0.1), v=(math.inf, 0.0, 0.0), angle=theta)
        assert h.spin_until(lambda: h.diag_has("/sheave/velocity", "vector.x = inf"), 10.0)
        h.vector(h.pub_disp, t, (0.0, 0.0, 0.1))  # duplicated stamp
        assert h.spin_until(lambda: h.diag_has("/sheave/displacement", "header.stamp", "duplicates"), 10.0)
        t += 0.01
        h.sample(t, (0.0, 0.0, 0.1), angle=theta)  # good again
        h.vector(h.pub_disp, t - 0.05, (0.0, 0.0, 0.1))  # out of order
        assert h.spin_until(lambda: h.diag_has("/sheave/displacement", "out of order"), 10.0)
        h.angle(t + 0.001, theta, name="elevation")  # malformed: no tow_line joint
        assert h.spin_until(lambda: h.diag_has("/tow/angle", "no position for joint 'tow_line'"), 10.0)
        h.pub_vel.publish(b"\x00\x01\x00\x00" + bytes(6))  # bytes neither reader can read
        assert h.spin_until(lambda: h.diag_has("/sheave/velocity", "cannot be decoded"), 10.0)

        nan_stamp = t0 + 0.2
        held = [m for m in h.setpoints if abs(stamp_to_seconds(m.header.stamp) - nan_stamp) < 1e-6]
        assert len(held) == 1, "one setpoint for the NaN sample"
        assert held[0].position[0] == pytest.approx(last_good, abs=1e-12)  # it holds the last payout

        # stale: nothing for longer than the timeout -> the timer publishes hold setpoints
        count, seen = len(h.setpoints), len(h.diagnostics)
        assert h.spin_until(
            lambda: h.diag_has("/sheave/displacement", "stale", "timeout", since=seen),
            LEAD + STALE_TIMEOUT + 10.0,
        )
        assert h.spin_until(lambda: len(h.setpoints) > count, 5.0)
        assert h.setpoints[-1].velocity[0] == pytest.approx(0.0, abs=1e-12) or h.spin_until(
            lambda: h.setpoints[-1].velocity[0] == 0.0, 5.0
        )

        for m in h.setpoints:
            assert all(math.isfinite(x) for x in (*m.position, *m.velocity)), m
        assert node_process.poll() is None, "the node died"

        # and it recovers (samples stamped no later than the timer's last hold are computed but
        # not published, so the setpoint stream stays monotonic: send a few)
        h.angle(time.time() + LEAD, theta)
        h.spin_until(lambda: False, 0.2)
        sent = []
        for _ in range(10):
            t = time.time() + LEAD
            sent.append(t)
            h.sample(t, (0.0, 0.0, 0.2))
            h.spin_until(lambda: False, 0.03)
        assert h.spin_until(lambda: any(h.has_setpoint(t) for t in sent), 10.0)
        resumed = [
            m for m in h.setpoints if any(abs(stamp_to_seconds(m.header.stamp) - t) < 1e-6 for t in sent)
        ]
        assert all(m.position[0] == pytest.approx(0.2 * math.sin(theta), abs=1e-9) for m in resumed)
        stamps = [stamp_to_seconds(m.header.stamp) for m in h.setpoints[-len(resumed) - 3 :]]
        assert stamps == sorted(stamps)
    finally:
        h.close()
    node_process.send_signal(signal.SIGINT)
    assert node_process.wait(timeout=15) == 0


def test_a_frozen_angle_sensor_is_refused_and_the_rigorous_law_holds(node_process):
    """Live, the tow-line angle republished to the last bit for input.frozen_timeout (2 s) while
    the sheave moves: ERROR naming /tow/angle, the angle is not taken, so it goes stale and the
    rigorous law holds; a moving angle is taken again."""
    h = Harness()
    try:
        h.wait_for_rigorous_node(node_process)
        theta = math.radians(22.0)
        start = time.time() + LEAD
        k = 0
        while time.time() + LEAD < start + 5.5:  # 5.5 s of one angle, to the bit, at ~50 Hz
            t = time.time() + LEAD
            h.sample(t, (0.0, 0.0, 0.01 * math.sin(0.3 * k)), angle=theta)
            h.spin_until(lambda: False, 0.02)
            k += 1
        assert h.spin_until(lambda: h.diag_has("/tow/angle", "repeated to the last bit"), 5.0), (
            h.diagnostics[-5:])
        assert h.spin_until(lambda: h.diag_has("/tow/angle", "stale"), 5.0), h.diagnostics[-5:]
        held_from = start + 2.0 + STALE_TIMEOUT + 0.3  # frozen at 2 s, then the angle goes stale
        late = [m for m in h.setpoints if stamp_to_seconds(m.header.stamp) > held_from]
        assert late and len({m.position[0] for m in late}) == 1, "the law did not hold on the frozen angle"
        # the angle moves again: taken, tracking
        sent = []
        for j in range(30):
            t = time.time() + LEAD
            sent.append(t)
            h.sample(t, (0.0, 0.0, 0.2), angle=theta + 1e-4 * j)
            h.spin_until(lambda: False, 0.02)
        assert h.spin_until(lambda: any(h.has_setpoint(t) for t in sent[-10:]), 10.0)
        assert node_process.poll() is None
    finally:
        h.close()


def test_a_one_sample_angle_spike_is_replaced_live_and_a_long_burst_is_warned(node_process):
    """Live, Rigorous Sheave with the sheave 0.5 m aft of its nominal point: one /tow/angle sample
    30 deg off (a potentiometer's wiper lifting off) had moved the setpoint 0.2 m for a sample
    with every status OK. Now the spike is replaced by its neighbours' line: consecutive setpoints
    stay within a millimetre and the angle's status counts it (``spikes_replaced``); a burst
    longer than the guard's reach (ANGLE_SPIKE_REACH samples) is taken, with a WARN naming it."""
    from tow_compensation.compensator import ANGLE_SPIKE_REACH

    h = Harness()
    try:
        h.wait_for_rigorous_node(node_process)
        theta = math.radians(22.0)

        def play(samples: int, burst: range) -> list[float]:
            sent = []
            for k in range(samples):
                t = time.time() + LEAD
                sent.append(t)
                angle = theta + 1e-5 * k + (math.radians(30.0) if k in burst else 0.0)
                h.sample(t, (0.5, 0.0, 0.3 + 1e-6 * k), angle=angle)
                h.spin_until(lambda: False, 0.02)
            return sent

        sent = play(150, range(100, 101))
        assert h.spin_until(lambda: h.has_setpoint(sent[-1]), 10.0)
        mine = sorted((stamp_to_seconds(m.header.stamp), m.position[0]) for m in h.setpoints
                      if sent[10] <= stamp_to_seconds(m.header.stamp) <= sent[-1] + 1e-6)
        steps = [abs(b[1] - a[1]) for a, b in itertools.pairwise(mine)]
        assert len(mine) > 100 and max(steps) < 1e-3, max(steps)
        assert h.spin_until(lambda: h.diag_has("/tow/angle", "spikes_replaced=1"), 5.0), h.diagnostics[-5:]
        n = len(h.diagnostics)
        play(60, range(20, 20 + ANGLE_SPIKE_REACH + 5))
        assert h.spin_until(lambda: h.diag_has("/tow/angle", "taken as it came", since=n), 5.0), (
            h.diagnostics[n:])
        assert node_process.poll() is None
    finally:
        h.close()


@pytest.fixture
def sim_time_node(ros_domain):
    with tow_node("simplified_sheave", "scenario:=preliminary", "use_sim_time:=true") as proc:
        yield proc


def test_sim_time_node_pairs_by_stamp_and_goes_stale_on_the_simulated_clock(sim_time_node):
    from rosgraph_msgs.msg import Clock

    h = Harness()
    try:
        pub_clock = h.node.create_publisher(Clock, "/clock", 10)
        assert h.spin_until(
            lambda: (
                h.pub_disp.get_subscription_count() > 0
                and h.pub_vel.get_subscription_count() > 0
                and pub_clock.get_subscription_count() > 0
                and h.node.count_publishers("/winch/setpoint") > 0
            ),
            timeout=30.0,
        ), f"node did not come up: {sim_time_node.poll()}"
        h.spin_until(lambda: False, 0.3)

        def clock(t: float) -> None:
            msg = Clock()
            msg.clock = seconds_to_stamp(t)
            pub_clock.publish(msg)

        theta0 = math.radians(  # the preliminary scenario's nominal angle
            load_scenario("preliminary").params("simplified_sheave")["compensator.nominal_tow_angle_deg"]
        )
        stamps = [10.0 + 0.01 * k for k in range(1, 41)]
        for k, t in enumerate(stamps, start=1):
            clock(t)
            h.vector(h.pub_disp, t, (0.0, 0.0, 0.01 * k))  # displacement before its velocity:
            h.vector(h.pub_vel, t, (0.0, 0.0, 1.0 + k))  # the node waits for the pair
            h.executor.spin_once(timeout_sec=0.005)
        assert h.spin_until(lambda: all(h.has_setpoint(t) for t in stamps), 10.0)
        got = [m for m in h.setpoints if stamp_to_seconds(m.header.stamp) <= stamps[-1] + 1e-9]
        assert [stamp_to_seconds(m.header.stamp) for m in got] == pytest.approx(stamps)
        for k, m in enumerate(got, start=1):
            assert m.position[0] == pytest.approx(0.01 * k * math.sin(theta0), abs=1e-12)
            assert m.velocity[0] == pytest.approx((1.0 + k) * math.sin(theta0), abs=1e-12)

        # the simulated clock runs on without data: stale after 0.5 s of simulated time, hold, ramp
        for k in range(1, 13):
            clock(stamps[-1] + 0.1 * k)
            h.spin_until(lambda: False, 0.1)
        assert h.spin_until(lambda: h.diag_has("/sheave/displacement", "stale", "timeout 0.5 s"), 5.0)
        held = [m for m in h.setpoints if stamp_to_seconds(m.header.stamp) > stamps[-1] + 0.5]
        assert held and all(m.position[0] == pytest.approx(got[-1].position[0], abs=1e-12) for m in held)
        assert abs(held[-1].velocity[0]) < abs(got[-1].velocity[0])
        assert sim_time_node.poll() is None
    finally:
        h.close()


def test_sim_time_node_follows_a_recording_played_again_from_its_start(sim_time_node):
    """``ros2 bag play --loop --clock`` of a recorded ship: at the loop the simulated clock and
    every stamp step back to the recording's start. The node drops the first stamps of the new
    pass as out of order, then starts a new time line (WARN on /diagnostics) and publishes the
    setpoints of the new pass: once the ramp from the dropped samples is over, the law's on the
    new samples, as on the first pass (tow_common.input_guard.StreamGuard)."""
    from rosgraph_msgs.msg import Clock

    from tow_common.input_guard import RESTART_SAMPLES

    h = Harness()
    try:
        pub_clock = h.node.create_publisher(Clock, "/clock", 10)
        assert h.spin_until(
            lambda: (h.pub_disp.get_subscription_count() > 0 and h.pub_vel.get_subscription_count() > 0
                     and pub_clock.get_subscription_count() > 0
                     and h.node.count_publishers("/winch/setpoint") > 0),
            timeout=30.0,
        ), f"node did not come up: {sim_time_node.poll()}"
        h.spin_until(lambda: False, 0.3)
        params = load_scenario("preliminary").params("simplified_sheave")
        theta0 = math.radians(params["compensator.nominal_tow_angle_deg"])
        ramp = Compensator.from_params(params, "simplified_sheave").config.hold_ramp_time

        def play(stamps: list[float]) -> None:
            for k, t in enumerate(stamps, start=1):
                msg = Clock()
                msg.clock = seconds_to_stamp(t)
                pub_clock.publish(msg)
                h.vector(h.pub_disp, t, (0.0, 0.0, 0.001 * k))
                h.vector(h.pub_vel, t, (0.0, 0.0, 0.1))
                h.executor.spin_once(timeout_sec=0.005)

        first = [100.0 + 0.01 * k for k in range(1, 41)]
        play(first)
        assert h.spin_until(lambda: all(h.has_setpoint(t) for t in first), 10.0)
        second = [20.0 + 0.01 * k for k in range(1, round(100 * (ramp + 0.5)))]  # the loop: 80 s back
        play(second)
        taken = second[RESTART_SAMPLES - 1:]
        assert h.spin_until(lambda: all(h.has_setpoint(t) for t in taken), 10.0), (
            f"{sum(h.has_setpoint(t) for t in taken)} of {len(taken)} setpoints of the second pass")
        assert h.spin_until(lambda: h.diag_has("/sheave/displacement", "stepped back", "new time line"), 5.0)
        by_stamp = {round(stamp_to_seconds(m.header.stamp), 6): m for m in h.setpoints}
        checked = 0
        for k, t in enumerate(second, start=1):
            if t > taken[0] + ramp + 0.011:
                assert by_stamp[round(t, 6)].position[0] == pytest.approx(0.001 * k * math.sin(theta0),
                                                                          abs=1e-12)
                checked += 1
        assert checked >= 40
        assert sim_time_node.poll() is None
    finally:
        h.close()


def test_sim_time_replay_fast_looped_and_with_a_fast_sensor_clock_raises_no_clock_rate_error(ros_domain):
    """A recording replayed on /clock as fast as it goes (``tow bag play --rate`` N, bursts of 10
    samples a spin: about 100 times real time), 25 s of simulated time at 20 Hz, then looped (clock
    and stamps 25 s back) for 25 s, then 25 s with stamps 2 % fast: the clock-rate check is off on
    simulated time (``node_runtime.StampCheck``). Before it was, this replay read as "68 % slow":
    the node's processing lag behind a /clock that does not wait for it. Setpoints flow throughout."""
    from rosgraph_msgs.msg import Clock

    with tow_node("simplified_sheave", "scenario:=preliminary", "use_sim_time:=true") as proc:
        h = Harness()
        try:
            pub_clock = h.node.create_publisher(Clock, "/clock", 10)
            assert h.spin_until(
                lambda: (h.pub_disp.get_subscription_count() > 0 and pub_clock.get_subscription_count() > 0
                         and h.node.count_publishers("/winch/setpoint") > 0), timeout=30.0,
            ), f"node did not come up: {proc.poll()}"
            h.spin_until(lambda: False, 0.3)

            def play(t0: float, n: int, rate_error: float = 0.0) -> float:
                for k in range(n):
                    t = t0 + 0.05 * k
                    msg = Clock()
                    msg.clock = seconds_to_stamp(t)
                    pub_clock.publish(msg)
                    stamp = t0 + 0.05 * k * (1.0 + rate_error)
                    h.vector(h.pub_vel, stamp, (0.0, 0.0, 0.1))
                    h.vector(h.pub_disp, stamp, (0.0, 0.0, 0.001 * (k % 50)))
                    if k % 10 == 9:
                        h.executor.spin_once(timeout_sec=0.005)
                return stamp

            play(100.0, 500)
            play(75.0, 500)  # the loop: 25 s back
            last = play(100.0, 500, rate_error=0.02)
            assert h.spin_until(lambda: h.has_setpoint(last), 20.0), "the replay's setpoints did not come"
            assert not h.diag_has("against the node's clock"), [
                d for d in h.diagnostics if "against the node's clock" in d][:2]
            assert proc.poll() is None
        finally:
            h.close()
