"""ROS tests of the winch_driver node in a subprocess: bad setpoints, staleness, sim-time lockstep."""

from __future__ import annotations

import math
import random
import subprocess
import time
from collections.abc import Callable, Iterator
from contextlib import AbstractContextManager

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from ros_harness import ProbeNode, tow_node
from tow_common.node_runtime import STREAM_QOS, seconds_to_stamp, stamp_to_seconds

pytestmark = pytest.mark.ros


def driver(*params: str) -> AbstractContextManager[subprocess.Popen]:
    """Start ``tow node winch_driver`` with ``-p`` parameters; stop it with SIGINT at the end."""
    return tow_node("winch_driver", *params)


class Probe(ProbeNode):
    """A test node in its own context: publishes setpoints/clock, records state and diagnostics."""

    def __init__(self) -> None:
        super().__init__("winch_probe")
        self.states: list[JointState] = []
        self.diags: list[DiagnosticArray] = []
        self.pub_sp = self.node.create_publisher(JointState, "/winch/setpoint", STREAM_QOS)
        self.pub_clock = self.node.create_publisher(Clock, "/clock", 10)
        self.pub_angle = self.node.create_publisher(JointState, "/tow/angle", STREAM_QOS)
        self.node.create_subscription(JointState, "/winch/state", self.states.append, STREAM_QOS)
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self.diags.append, 10)


    def setpoint(
        self, position: float, velocity: float = 0.0, stamp: float = 0.0, name: str = "winch"
    ) -> None:
        msg = JointState()
        msg.header.stamp = seconds_to_stamp(stamp)
        msg.name = [name]
        msg.position = [position]
        msg.velocity = [velocity]
        self.pub_sp.publish(msg)

    def stream(
        self, position: float, until: Callable[[], bool], timeout: float = 15.0, name: str = "winch"
    ) -> bool:
        """Publish the same setpoint at about 50 Hz until ``until()`` holds (or ``timeout`` s),
        stamped with the wall clock (a live driver drops setpoints stamped far from its clock)."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            self.setpoint(position, name=name, stamp=time.time())
            if self.spin_until(until, 0.02):
                return True
        return until()

    def setpoint_status(self, since: int) -> list[tuple[int, str]]:
        """(level, message) of every winch_driver 'setpoint'/'input' status after index ``since``."""
        out = []
        for arr in self.diags[since:]:
            for s in arr.status:
                if s.name.startswith("winch_driver: ") and s.name.split(": ", 1)[1] in ("setpoint", "input"):
                    out.append((s.level[0] if isinstance(s.level, bytes) else int(s.level), s.message))
        return out


@pytest.fixture
def probe(ros_domain: int) -> Iterator[Probe]:
    p = Probe()
    try:
        yield p
    finally:
        p.close()


def test_node_survives_bad_setpoints_and_reports_them(probe: Probe) -> None:
    with driver("winch.setpoint_timeout:=0.3", "winch.rate_max:=1.0") as proc:
        assert probe.spin_until(lambda: len(probe.states) > 5, 20.0), "no /winch/state from the node"
        # valid setpoints: the winch goes to 10 mm
        assert probe.stream(0.01, lambda: abs(probe.states[-1].position[0] - 0.01) < 0.001)
        assert probe.states[-1].name == ["winch"]

        def seen(since: int, level: int, words: str) -> bool:
            return any(lv == level and words in msg for lv, msg in probe.setpoint_status(since))

        def phase(position: float, level: int, words: str, name: str = "winch") -> None:
            """Publish until the driver reports (level, words); the state must keep coming."""
            n_diag, n_state = len(probe.diags), len(probe.states)
            ok = probe.stream(
                position, lambda: seen(n_diag, level, words) and len(probe.states) - n_state >= 3, name=name
            )
            assert ok, (level, words, probe.setpoint_status(n_diag), len(probe.states) - n_state)
            assert proc.poll() is None, "node died"

        phase(math.nan, 1, "NaN")
        phase(0.01, 0, "tracking")
        phase(3.0, 1, "rate_max")  # 3 m in 20 ms
        phase(0.01, 0, "tracking")
        phase(0.01, 1, "without a position", name="other_joint")
        phase(0.01, 0, "tracking")
        # no setpoints at all: stale after 0.3 s, the state keeps coming, position held
        n_diag, n_state = len(probe.diags), len(probe.states)
        assert probe.spin_until(lambda: seen(n_diag, 3, "stale"), 15.0), probe.setpoint_status(n_diag)
        assert probe.spin_until(lambda: len(probe.states) - n_state >= 3, 15.0)
        assert probe.states[-1].position[0] == pytest.approx(0.01, abs=0.002)
        phase(0.02, 0, "tracking")
        assert probe.stream(0.02, lambda: abs(probe.states[-1].position[0] - 0.02) < 0.001)
        assert all(math.isfinite(s.position[0]) and math.isfinite(s.effort[0]) for s in probe.states)
        assert proc.poll() is None
    assert proc.returncode == 0, proc.stdout.read().decode() if proc.stdout else ""


def test_sim_time_lockstep_one_state_per_setpoint(probe: Probe) -> None:
    with driver("use_sim_time:=true") as proc:
        clock = Clock()
        clock.clock = seconds_to_stamp(0.0)
        for _ in range(200):  # until the driver is up and answers a setpoint stamped 0
            probe.pub_clock.publish(clock)
            probe.setpoint(0.0, stamp=0.0)
            if probe.spin_until(lambda: len(probe.states) > 0, 0.1):
                break
        assert probe.states, "driver never answered"
        probe.spin_until(lambda: False, 0.2)
        probe.states.clear()
        n = 100
        for k in range(1, n + 1):
            t = 0.01 * k
            clock.clock = seconds_to_stamp(t)
            probe.pub_clock.publish(clock)
            probe.setpoint(math.nan if k == 50 else 0.005, stamp=t)
            assert probe.spin_until(
                lambda t=t: any(abs(stamp_to_seconds(s.header.stamp) - t) < 1e-9 for s in probe.states), 5.0
            ), f"no state stamped {t}"
        probe.spin_until(lambda: False, 0.1)
        stamps = [round(stamp_to_seconds(s.header.stamp), 6) for s in probe.states]
        assert stamps == [round(0.01 * k, 6) for k in range(1, n + 1)]  # exactly one per setpoint
        assert probe.states[-1].position[0] == pytest.approx(0.005, abs=0.0005)
        # line tension in /tow/angle effort (DESIGN extension) loads the drum: static deflection.
        # As from tow_sim, one sample per step, stamped t_k and sent before /clock t_k.
        angle = JointState(name=["tow_line"], position=[0.3], effort=[0.05])
        for k in range(n + 1, n + 151):
            t = 0.01 * k
            angle.header.stamp = seconds_to_stamp(t)
            probe.pub_angle.publish(angle)
            clock.clock = seconds_to_stamp(t)
            probe.pub_clock.publish(clock)
            probe.setpoint(0.005, stamp=t)
            assert probe.spin_until(
                lambda t=t: any(abs(stamp_to_seconds(s.header.stamp) - t) < 1e-9 for s in probe.states), 5.0
            )
        # F r R / (Kt kp V) = 0.05 * 0.02 * 5 / (1.4e-3 * 0.0067 * 12) = 44.4 counts of 0.1745 mm
        shift = probe.states[-1].position[0] - 0.005
        assert shift == pytest.approx(44.4 * 2 * math.pi * 0.02 / 720, abs=2e-4)
        assert proc.poll() is None
    assert proc.returncode == 0, proc.stdout.read().decode() if proc.stdout else ""


def _feed_until(probe: Probe, until: Callable[[], bool], position: float,
                load: Callable[[int], float | None], timeout: float) -> bool:
    """Every 20 ms for up to ``timeout`` s: a ``/tow/angle`` whose effort (top tension, N) is
    ``load(k)`` for the k-th round (none when it gives None), then a setpoint of ``position`` m;
    True once ``until()`` holds."""
    end, k = time.monotonic() + timeout, 0
    msg = JointState(name=["tow_line"], position=[0.5], effort=[950.0])
    while time.monotonic() < end:
        tension = load(k)
        if tension is not None:
            msg.header.stamp = seconds_to_stamp(time.time())
            msg.effort = [tension]
            probe.pub_angle.publish(msg)
        probe.setpoint(position, stamp=time.time())
        k += 1
        if probe.spin_until(until, 0.02):
            return True
    return until()


def test_drive_reports_saturation_and_a_stale_tension_on_diagnostics(probe: Probe) -> None:
    """preliminary_winch_undersized's drive on wall time with the tension feed-forward: the load cell
    (/tow/angle effort) feeds it (``tension`` OK); a 4 m catch-up saturates the 2 m/s drive
    (``drive`` WARN naming the speed limit and its time); the load cell stops: ``tension`` WARN
    stale; the load cell freezes to the last bit: ``input`` ERROR naming it, ``tension`` stale; the
    node keeps running."""

    def statuses(since: int, name: str) -> list[tuple[int, str]]:
        return [(s.level[0] if isinstance(s.level, bytes) else int(s.level), s.message)
                for arr in probe.diags[since:] for s in arr.status if s.name == f"winch_driver: {name}"]

    noise = random.Random(3)

    def run(position: float, until: Callable[[], bool], angle: bool, timeout: float = 20.0,
            frozen: bool = False, tension: float = 950.0) -> bool:
        # a load cell has noise (0.5 N here); a frozen one repeats its value to the bit
        def load(_: int) -> float | None:
            return None if not angle else tension if frozen else tension + noise.gauss(0.0, 0.5)
        return _feed_until(probe, until, position, load, timeout)

    with driver("scenario:=preliminary_winch_undersized", "winch.tension_feedforward:=true") as proc:
        assert probe.spin_until(lambda: len(probe.states) > 5, 20.0), "no /winch/state from the node"
        n = len(probe.diags)
        assert run(0.0, lambda: any(lv == 0 and "feed-forward on" in m for lv, m in statuses(n, "tension")),
                   angle=True), statuses(n, "tension")
        n = len(probe.diags)
        assert run(4.0, lambda: any(lv == 1 and "speed limit (winch.drive.speed_max = 2 m/s)" in m
                                    for lv, m in statuses(n, "drive")), angle=True), statuses(n, "drive")
        n = len(probe.diags)
        assert run(4.0, lambda: any(lv == 1 and "stale" in m and "winch.tension_timeout" in m
                                    for lv, m in statuses(n, "tension")), angle=False), statuses(n, "tension")
        # a load cell frozen to the last bit (live: input.frozen_timeout, 2 s): ERROR naming it,
        # and its value is not taken, so the feed-forward's tension goes stale
        n = len(probe.diags)
        assert run(4.0, lambda: any(lv == 2 and "repeated to the last bit" in m
                                    for lv, m in statuses(n, "input")), angle=True, frozen=True), (
            statuses(n, "input"))
        assert run(4.0, lambda: any(lv == 1 and "stale" in m for lv, m in statuses(n, "tension")),
                   angle=True, frozen=True), statuses(n, "tension")
        # a load cell reading below 0 N (its sign or offset wrong): ERROR naming it, not taken, so
        # the feed-forward never pushes the drum against the load. Before: taken, `tension` OK
        # "feed-forward on" with -950 N
        n = len(probe.diags)
        assert run(4.0, lambda: any(lv == 2 and "is negative" in m and "effort" in m
                                    for lv, m in statuses(n, "input")), angle=True, tension=-950.0), (
            statuses(n, "input"))
        n = len(probe.diags)
        assert run(4.0, lambda: any(lv == 1 and "stale" in m for lv, m in statuses(n, "tension")),
                   angle=True, tension=-950.0), statuses(n, "tension")
        n = len(probe.diags)
        run(4.0, lambda: False, angle=True, tension=-950.0, timeout=1.5)
        assert not any(lv == 0 for lv, _ in statuses(n, "tension")), statuses(n, "tension")
        assert proc.poll() is None, "node died"
        assert all(math.isfinite(s.position[0]) and math.isfinite(s.effort[0]) for s in probe.states)
    assert proc.returncode == 0, proc.stdout.read().decode() if proc.stdout else ""


def test_a_load_cell_spike_is_replaced_and_a_burst_is_warned(probe: Probe) -> None:
    """Live, preliminary_winch_undersized's drive with the tension feed-forward: one load-cell
    sample at 5 x the tension (an amplifier glitch) had gone into the feed-forward's force as it
    came, `tension` OK. Now it is replaced by its neighbours' line (`spikes_replaced` 1 in the
    `tension` values, still OK); 0.2 s at 5 x is longer than the guard's one sample: taken, and
    `tension` WARNs it (`taken as it came`)."""

    def tension_statuses(since: int) -> list[tuple[int, str, dict[str, str]]]:
        return [(s.level[0] if isinstance(s.level, bytes) else int(s.level), s.message,
                 {kv.key: kv.value for kv in s.values})
                for arr in probe.diags[since:] for s in arr.status if s.name == "winch_driver: tension"]

    noise = random.Random(5)

    def run(until: Callable[[], bool], burst: int = 0, at: int = 30, timeout: float = 20.0) -> bool:
        def load(k: int) -> float:
            return (950.0 + noise.gauss(0.0, 0.5)) * (5.0 if at <= k < at + burst else 1.0)
        return _feed_until(probe, until, 0.0, load, timeout)

    with driver("scenario:=preliminary_winch_undersized", "winch.tension_feedforward:=true") as proc:
        assert probe.spin_until(lambda: len(probe.states) > 5, 20.0), "no /winch/state from the node"
        n = len(probe.diags)
        assert run(lambda: any(lv == 0 and "feed-forward on" in m for lv, m, _ in tension_statuses(n))), (
            tension_statuses(n))
        n = len(probe.diags)
        assert run(lambda: any(v.get("spikes_replaced") == "1" for _, _, v in tension_statuses(n)),
                   burst=1), tension_statuses(n)[-3:]
        assert not any(lv != 0 for lv, _, _ in tension_statuses(n)), tension_statuses(n)
        n = len(probe.diags)
        assert run(lambda: any(lv == 1 and "taken as it came" in m for lv, m, _ in tension_statuses(n)),
                   burst=10), tension_statuses(n)[-3:]
        assert proc.poll() is None, "node died"
    assert proc.returncode == 0, proc.stdout.read().decode() if proc.stdout else ""


def test_two_setpoint_publishers_are_refused_and_the_winch_holds(probe: Probe) -> None:
    """Two compensators on /winch/setpoint (here a second publisher sending 0 m beside the first
    one's 20 mm): before, the live winch took both by turns and settled between them (17 mm)
    with `setpoint` OK half of the time. Now: ERROR `publishers /winch/setpoint` naming the
    count, no setpoint taken (STALE, holding where it was); one publisher again: tracking."""
    with driver("winch.setpoint_timeout:=0.3") as proc:
        assert probe.spin_until(lambda: len(probe.states) > 5, 20.0), "no /winch/state from the node"
        assert probe.stream(0.02, lambda: abs(probe.states[-1].position[0] - 0.02) < 0.001)
        second = probe.node.create_publisher(JointState, "/winch/setpoint", STREAM_QOS)

        def statuses(since: int, name: str) -> list[tuple[int, str]]:
            return [(s.level[0] if isinstance(s.level, bytes) else int(s.level), s.message)
                    for arr in probe.diags[since:] for s in arr.status if s.name == f"winch_driver: {name}"]

        def both(until: Callable[[], bool], timeout: float = 10.0) -> bool:
            end = time.monotonic() + timeout
            while time.monotonic() < end:
                probe.setpoint(0.02, stamp=time.time())
                other = JointState(name=["winch"], position=[0.0], velocity=[0.0])
                other.header.stamp = seconds_to_stamp(time.time() + 0.005)
                second.publish(other)
                if probe.spin_until(until, 0.01):
                    return True
            return until()

        n = len(probe.diags)
        assert both(lambda: any(lv == 2 and "2 publishers" in m
                                for lv, m in statuses(n, "publishers /winch/setpoint"))), (
            statuses(n, "publishers /winch/setpoint"))
        n_state = len(probe.states)
        assert both(lambda: len(probe.states) - n_state > 250)  # 2.5 s of both at 100 Hz
        # from 0.5 s after the ERROR (the stale timeout and the brake) the winch holds still: it
        # follows neither. (Where it holds: at 20 mm, unless a sample of the second publisher
        # arrived before the graph listed it, a discovery race seen once under load.)
        held = [s.position[0] for s in probe.states[n_state + 50:]]
        assert max(held) - min(held) < 1e-3, (min(held), max(held))
        assert -0.001 < held[-1] < 0.021
        assert any(lv == 3 for lv, _ in statuses(n, "setpoint"))  # none taken: stale, holding
        probe.node.destroy_publisher(second)
        n = len(probe.diags)
        assert probe.stream(0.03, lambda: abs(probe.states[-1].position[0] - 0.03) < 0.001
                            and any(lv == 0 for lv, _ in statuses(n, "publishers /winch/setpoint")))
        assert proc.poll() is None, "node died"
    assert proc.returncode == 0, proc.stdout.read().decode() if proc.stdout else ""


def test_setpoints_in_bursts_are_placed_by_their_stamps_and_tracked(probe: Probe) -> None:
    """A compensator whose setpoints reach the live winch in bursts (10 every 100 ms, stamps 10 ms
    apart) on a 1 m/s motion (0.16 m, 1 s). Before, timed by arrival, the setpoints of a burst
    were a jump (1 cm in microseconds: `setpoint jumped faster than winch.rate_max`, holding,
    0.4 m off); even one at a time, the arrival jitter made jumps. Now placed by their stamps
    (SetpointClock): `tracking the setpoint`, no jump, within one burst of the motion."""
    with driver("scenario:=preliminary") as proc:
        assert probe.spin_until(lambda: len(probe.states) > 5, 20.0), "no /winch/state from the node"
        probe.setpoint(0.0, 1.0, stamp=time.time())
        probe.spin_until(lambda: False, 0.2)
        n, t0, k = len(probe.diags), time.time(), 1
        while time.time() - t0 < 4.0:
            now = time.time()
            while t0 + 0.01 * k <= now:
                t = 0.01 * k
                w = 2 * math.pi
                probe.setpoint(0.16 * math.sin(w * t), 0.16 * w * math.cos(w * t), stamp=t0 + t)
                k += 1
            probe.spin_until(lambda: False, 0.1)
        levels = probe.setpoint_status(n)
        assert not [m for _, m in levels if "jumped" in m], levels[:5]
        assert any(lv == 0 and "tracking" in m for lv, m in levels)
        late = [s for s in probe.states if stamp_to_seconds(s.header.stamp) > t0 + 1.0]
        truth = [0.16 * math.sin(2 * math.pi * (stamp_to_seconds(s.header.stamp) - t0)) for s in late]
        worst = max(abs(s.position[0] - x) for s, x in zip(late, truth, strict=True))
        assert worst < 0.16 * 2 * math.pi * 0.15, worst  # within 150 ms of the 1 m/s motion
        assert proc.poll() is None, "node died"
    assert proc.returncode == 0, proc.stdout.read().decode() if proc.stdout else ""
