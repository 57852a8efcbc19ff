"""A scripted ship sensor for the fault-injection suite (docs/reliability.md).

The test process plays the ship: it publishes ``/ship/pose`` (an MRU) or ``/ship/imu`` (an IMU)
at a fixed rate on wall time, stamped with the wall clock like a driver, from a known motion, and
lets a :class:`Fault` change what goes out (drop, restamp, corrupt, burst). It records every
``/winch/setpoint`` and ``/diagnostics`` message with its arrival time, so a test can ask:

* what the diagnostics said (level and text, per status name), and when;
* whether the setpoint stayed within a bound of the truth while every status was OK;
* whether the nodes under test are still alive.

Truth: the sheave displacement of the scripted motion (flume_46cm: ``sheave.offset`` = 0, so the
tow point moves with the platform) through the Simplified Sheave law with the scenario's
nominal angle, ``p = dx cos(theta0) + dz sin(theta0)`` (compensation_laws), at the setpoint's
stamp.
"""

from __future__ import annotations

import math
import random
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Imu, JointState

from ros_harness import ProbeNode
from tow_common.node_runtime import nanoseconds_to_stamp, stamp_to_nanoseconds

#: Flume rig motion (paper section IV scale): heave and surge amplitudes m, period s.
HEAVE_AMPLITUDE = 0.04
SURGE_AMPLITUDE = 0.02
PERIOD = 2.0
#: flume_46cm ``compensator.nominal_tow_angle_deg``.
NOMINAL_ANGLE = math.radians(43.2)
STANDARD_GRAVITY = 9.80665

#: What ship drivers use (rclpy ``qos_profile_sensor_data``) and what a reliable driver uses.
SENSOR_QOS = QoSProfile(depth=5, reliability=ReliabilityPolicy.BEST_EFFORT,
                        history=HistoryPolicy.KEEP_LAST, durability=DurabilityPolicy.VOLATILE)
RELIABLE_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                          history=HistoryPolicy.KEEP_LAST, durability=DurabilityPolicy.VOLATILE)
RECORD_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                        history=HistoryPolicy.KEEP_LAST, durability=DurabilityPolicy.VOLATILE)

OK, WARN, ERROR, STALE = 0, 1, 2, 3

#: White noise of the scripted IMU: specific force m/s^2 (20 ug, an MRU-grade accelerometer) and
#: angular rate rad/s. A real sensor has noise in every field; without it a still IMU repeats
#: its sample to the last bit, which imu_to_sheave refuses as frozen (input.frozen_timeout).
IMU_NOISE = (2e-4, 1e-5)


def motion(t: float, still: bool = False) -> tuple[tuple[float, float, float], tuple[float, float, float],
                                                 tuple[float, float, float]]:
    """Platform position m, velocity m/s and acceleration m/s^2 (seakeeping) at ``t`` s."""
    if still:
        return (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
    w = 2.0 * math.pi / PERIOD
    s, c = math.sin(w * t), math.cos(w * t)
    pos = (SURGE_AMPLITUDE * c, 0.0, HEAVE_AMPLITUDE * s)
    vel = (-SURGE_AMPLITUDE * w * s, 0.0, HEAVE_AMPLITUDE * w * c)
    acc = (-SURGE_AMPLITUDE * w * w * c, 0.0, -HEAVE_AMPLITUDE * w * w * s)
    return pos, vel, acc


def true_setpoint(t: float, still: bool = False) -> float:
    """Simplified Sheave payout of the scripted motion at ``t`` s, m."""
    (dx, _, dz), _, _ = motion(t, still)
    return dx * math.cos(NOMINAL_ANGLE) + dz * math.sin(NOMINAL_ANGLE)


@dataclass
class Sample:
    """One message to send: its stamp (ns) and fields; ``send`` False drops it."""

    stamp_ns: int
    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    orientation: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)
    angular_velocity: tuple[float, float, float] = (0.0, 0.0, 0.0)
    linear_acceleration: tuple[float, float, float] = (0.0, 0.0, STANDARD_GRAVITY)
    frame_id: str = ""
    send: bool = True
    copies: int = 1


#: A fault: (script time s, the clean sample) -> the sample that goes out.
Fault = Callable[[float, Sample], Sample]


def no_fault(_t: float, sample: Sample) -> Sample:
    return sample


def nodes_of(status_names: Iterable[str]) -> set[str]:
    """The node names of ``/diagnostics`` status names (``"node: status"``)."""
    return {name.split(":", 1)[0] for name in status_names}


@dataclass
class Record:
    """What came back: setpoints ``(arrival s, stamp s, payout m, rate m/s)`` and statuses
    ``(arrival s, name, level, message)``, arrival on the script clock (s since start)."""

    setpoints: list[tuple[float, float, float, float]] = field(default_factory=list)
    statuses: list[tuple[float, str, int, str]] = field(default_factory=list)
    #: The latest level of each status heard before the test began (``ShipScript.wait_for_graph``):
    #: where :meth:`levels_at` starts, while :meth:`messages` shows only what the test caused.
    baseline: dict[str, int] = field(default_factory=dict)

    def levels_at(self, t: float) -> dict[str, int]:
        """The latest level of every status name received before ``t``."""
        latest: dict[str, int] = dict(self.baseline)
        for arrival, name, level, _ in self.statuses:
            if arrival > t:
                break
            latest[name] = level
        return latest

    #: The nodes of the live path: a time counts as "every status OK" only once each has been
    #: heard (a status published before this subscription matched is not an OK).
    nodes: tuple[str, ...] = ("imu_to_sheave", "winch_driver")
    #: Statuses that judge the drum, not the setpoint: ``winch_driver: drive`` says whether the
    #: Table 3 motor followed (WARN while its current or rate limit is active: seen every second
    #: or so on the flume motion, more on a busy machine), which says nothing of whether the
    #: setpoint it was given is right. Every other status of every node counts.
    drum_only: frozenset[str] = frozenset({"winch_driver: drive"})

    def all_ok(self, t: float, grace: float = 0.3) -> bool:
        """Every status of the setpoint's path OK at ``t`` and still at ``t + grace`` (a
        diagnostic may arrive just after the setpoint it explains), with every node of
        :attr:`nodes` and a compensator heard; :attr:`drum_only` statuses aside."""
        for when in (t, t + grace):
            levels = self.levels_at(when)
            heard = nodes_of(levels)
            if not set(self.nodes) <= heard or len(heard - set(self.nodes)) < 1:
                return False
            if max(level for name, level in levels.items() if name not in self.drum_only) != OK:
                return False
        return True

    def messages(self, level: int | None = None, text: str = "") -> list[str]:
        return [f"{n}: {m}" for _, n, lv, m in self.statuses
                if (level is None or lv == level) and text in f"{n}: {m}"]

    def worst_error_while_ok(self, truth: Callable[[float], float], start: float = 0.0) -> tuple[float, int]:
        """Largest |setpoint - truth(stamp)| over setpoints received after ``start`` s while every
        status was OK, and how many such setpoints there were."""
        worst, n = 0.0, 0
        for arrival, stamp, payout, _ in self.setpoints:
            if arrival >= start and self.all_ok(arrival):
                worst = max(worst, abs(payout - truth(stamp)))
                n += 1
        return worst, n


class ShipScript(ProbeNode):
    """Publishes the scripted sensor and records the graph's answers."""

    def __init__(self, topic: str = "/ship/pose", qos: QoSProfile = SENSOR_QOS, *,
                 still: bool = False, gravity: float = STANDARD_GRAVITY,
                 bias: tuple[float, float, float] = (0.0, 0.0, 0.0), rate_hz: float = 100.0,
                 covariance0: tuple[float, float, float] = (0.0, 0.0, 0.0),
                 noise: tuple[float, float] = IMU_NOISE) -> None:
        """``covariance0``: element 0 of the Imu's orientation, angular velocity and linear
        acceleration covariances (-1: that quantity not provided, REP-145). ``noise``: white
        noise on the IMU's specific force (m/s^2) and angular rate (rad/s), standard deviations."""
        super().__init__("fault_script", spin_period=0.0)
        self.topic = topic
        self.covariance0 = covariance0
        self.noise = noise
        self._rng = random.Random(7)  # (the same noise every run)
        self.still = still
        self.gravity = gravity
        self.bias = bias
        self.period = 1.0 / rate_hz
        msg_type = PoseStamped if topic == "/ship/pose" else Imu
        self.pub = self.node.create_publisher(msg_type, topic, qos)
        self.record = Record()
        self.t0 = time.monotonic()
        self.epoch_ns = time.time_ns()  # wall clock (the live nodes' clock) at script time 0
        self.node.create_subscription(JointState, "/winch/setpoint", self._on_setpoint, RECORD_QOS)
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, RECORD_QOS)

    # --- recording ---------------------------------------------------------------------------
    def now(self) -> float:
        return time.monotonic() - self.t0

    def stamp_to_script(self, stamp_ns: int) -> float:
        return (stamp_ns - self.epoch_ns) * 1e-9

    def _on_setpoint(self, msg: JointState) -> None:
        if not msg.position:
            return
        rate = msg.velocity[0] if msg.velocity else 0.0
        stamp = self.stamp_to_script(stamp_to_nanoseconds(msg.header.stamp))
        self.record.setpoints.append((self.now(), stamp, float(msg.position[0]), float(rate)))

    def _on_diag(self, msg: DiagnosticArray) -> None:
        arrival = self.now()
        for s in msg.status:
            level = s.level[0] if isinstance(s.level, bytes) else int(s.level)
            self.record.statuses.append((arrival, s.name, level, s.message))

    # --- the sensor ----------------------------------------------------------------------------
    def clean(self, t: float) -> Sample:
        """The correct sample for script time ``t``."""
        pos, _, acc = motion(t, self.still)
        stamp = self.epoch_ns + round(t * 1e9)
        b = self.bias
        f = (acc[0] + b[0], acc[1] + b[1], acc[2] + self.gravity + b[2])
        return Sample(stamp, position=pos, linear_acceleration=f,
                      frame_id="seakeeping" if self.topic == "/ship/pose" else "base_link")

    def _message(self, s: Sample) -> PoseStamped | Imu:
        if self.topic == "/ship/pose":
            msg = PoseStamped()
            msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = s.position
            o = msg.pose.orientation
        else:
            msg = Imu()
            o = msg.orientation
            w, a = msg.angular_velocity, msg.linear_acceleration
            na, nw = self.noise
            gauss = self._rng.gauss
            w.x, w.y, w.z = (v + gauss(0.0, nw) for v in s.angular_velocity)
            a.x, a.y, a.z = (v + gauss(0.0, na) for v in s.linear_acceleration)
            (msg.orientation_covariance[0], msg.angular_velocity_covariance[0],
             msg.linear_acceleration_covariance[0]) = self.covariance0
        o.x, o.y, o.z, o.w = s.orientation
        msg.header.stamp = nanoseconds_to_stamp(s.stamp_ns)
        msg.header.frame_id = s.frame_id
        return msg

    def play(
        self, duration: float, fault: Fault = no_fault, until: Callable[[], bool] | None = None
    ) -> float:
        """Publish for ``duration`` s of script time from now (samples on the ``rate_hz`` grid,
        paced on the wall clock), spinning in between; returns the script time at the end."""
        end = self.now() + duration
        k = math.ceil(self.now() / self.period)
        while self.now() < end:
            t = k * self.period
            while self.now() < t:
                self.executor.spin_once(timeout_sec=max(0.0, min(0.002, t - self.now())))
            sample = fault(t, self.clean(t))
            if sample.send:
                msg = self._message(sample)
                for _ in range(sample.copies):
                    self.pub.publish(msg)
            k += 1
            if until is not None and until():
                break
        return self.now()

    def idle(self, duration: float) -> None:
        """Spin without publishing (the sensor is silent) for ``duration`` s."""
        end = self.now() + duration
        while self.now() < end:
            self.executor.spin_once(timeout_sec=0.01)

    def wait_for_graph(self, timeout: float = 30.0) -> bool:
        """Spin until the sensor topic has a subscriber, ``/winch/setpoint`` a publisher, and every
        node of :attr:`Record.nodes` has been heard on ``/diagnostics`` (each publishes once a
        second from start-up, input or not). Without the last condition a ``winch_driver`` that
        came up seconds after the compensator (seen on a busy 2-core machine: 3.2 s) made the
        first seconds of a test count as not-OK."""

        def up() -> bool:
            heard = nodes_of(name for _, name, _, _ in self.record.statuses)
            return (self.node.count_subscribers(self.topic) >= 1
                    and self.node.count_publishers("/winch/setpoint") >= 1
                    and set(self.record.nodes) <= heard)

        if not self.spin_until(up, timeout):
            return False
        # the test starts here: what was heard so far is only where the levels start
        self.record = Record(baseline={name: level for _, name, level, _ in self.record.statuses})
        return True
