"""The compensator nodes: one law of :mod:`tow_compensation.compensator` on ROS topics.

Nodes ``simplified_waterline``, ``rigorous_waterline``, ``simplified_sheave``,
``rigorous_sheave`` and ``no_compensation`` (method ``none``) are the same node with a different
law. Inputs: ``/sheave/displacement`` and ``/sheave/velocity`` (geometry_msgs/Vector3Stamped,
seakeeping frame, m and m/s) and, for the rigorous laws, ``/tow/angle`` (sensor_msgs/JointState,
joint ``tow_line``, position = angle below horizontal, rad). Output ``/winch/setpoint``
(JointState ``winch``: position = payout m, + = out; velocity = rate m/s) and ``/diagnostics``.

Clocking (docs/architecture.md): data-driven. Each displacement message yields one setpoint
stamped with the displacement's stamp, computed with the velocity of the same stamp (see
``release_ready``: else the newest) and the newest tow-line angle. A timer on the node clock
(simulated time with ``use_sim_time``) calls ``Compensator.tick`` every
``compensator.tick_period`` s, so stale inputs produce a diagnostic and the safe hold setpoint
even when no message arrives. Bad messages never raise: they are reported on ``/diagnostics``
(topic, field, value) and the setpoint holds; an unexpected exception in a callback is an ERROR
naming topic and exception (``node_runtime.guarded_callback``) and the message is dropped.

Live (wall time) ``/tow/angle`` is subscribed best effort (it matches any angle sensor's QoS),
``/sheave/*`` reliable and volatile; each input's backlog is cut to its newest samples and its
rate reported (``rate <topic>``, WARN above ``input.max_rate``, in a burst or with drops). A sample
stamped more than ``input.max_stamp_offset`` s from the node's clock is dropped before the core sees
it, with an ERROR naming topic and offset (``tow_common.input_guard.check_stamp_offset``).

Parameters (:mod:`tow_common.ros_parameters`): every key the node uses is a described ROS
parameter, read-only but for ``compensator.nominal_tow_angle_deg``: a ``set_parameters`` of it is
checked like start-up (``CompensatorConfig.from_params``) and used from the next sample, ramped in
over ``compensator.hold_ramp_time`` (:meth:`Compensator.set_nominal_tow_angle`); the change is
reported on ``/diagnostics`` (status ``parameters``).
"""

from __future__ import annotations

import math
import re
import time
from collections import deque
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Vector3Stamped
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from sensor_msgs.msg import JointState

from tow_common.health import Health, Level
from tow_common.input_guard import health_name
from tow_common.joint_state import joint_index
from tow_common.node_runtime import (
    STREAM_QOS,
    InputStream,
    StampCheck,
    clock_rate_limits,
    deserialize_fallback,
    diagnostic_array,
    frozen_watch,
    guarded_callback,
    input_limits,
    input_qos,
    node_options,
    node_params,
    run_node,
    seconds_to_stamp,
    stamp_to_seconds,
    timer_clock,
)
from tow_common.ros_cdr import CdrError, decode_vector3_stamped, encode_joint_state
from tow_common.ros_parameters import LIVE_KEYS, declare_parameters
from tow_common.scenario import get_float
from tow_common.stream_sync import SampleClock
from tow_compensation.compensator import (
    ANGLE_TOPIC,
    DISPLACEMENT_TOPIC,
    VELOCITY_TOPIC,
    Compensator,
    CompensatorConfig,
    Setpoint,
)

SETPOINT_TOPIC = "/winch/setpoint"
DIAGNOSTICS_PERIOD = 1.0  # s, repeat of the last status when nothing changes
MAX_PENDING = 32  # displacements waiting for their velocity


def _vector(msg: Vector3Stamped) -> np.ndarray:
    return np.array([msg.vector.x, msg.vector.y, msg.vector.z], dtype=float)


#: Wall seconds a simulated-time displacement waits for its angle sample (``compensator.pair_timeout``).
SIM_PAIR_TIMEOUT_S = 10.0
#: A problem that repeats on every message is reported again at most this often, s.
REPEAT_REPORT_S = 1.0
_NUMBER = re.compile(r"[-+]?\d[\d.e+-]*")


class CompensatorNode(Node):
    """Thin wrapper: parse, call the core, publish the setpoint and diagnostics."""

    def __init__(self, node_name: str, method: str, *, sheave_topics: bool = True) -> None:
        """``sheave_topics`` False: the sheave samples come from :meth:`take_sheave_sample` (an
        imu_to_sheave node composed into the same process) instead of the two topics."""
        super().__init__(node_name, **node_options())
        params = node_params(self)
        self.core = Compensator.from_params(params, method)
        tick_period = get_float(params, "compensator.tick_period", 0.1, positive=True)
        # In simulated time nothing is lost by waiting (tow_sim waits for our setpoint) while
        # going ahead without the due angle changes the result, so the wait is long: a start-up
        # on a loaded machine was seen to deliver the first angle over 50 ms late, and a stalled
        # CI machine can hold a process for seconds.
        self.sim_time = bool(self.get_parameter("use_sim_time").value)
        self.pair_timeout = get_float(params, "compensator.pair_timeout",
                                      SIM_PAIR_TIMEOUT_S if self.sim_time else 0.05, positive=True)
        self.pending: deque[tuple[float, np.ndarray, float]] = deque()  # (stamp, displacement, wall time)
        # header stamps of recent displacements by their float time, so a setpoint carries its
        # input's stamp to the nanosecond (float seconds of an epoch time round off ~0.1 us)
        self.input_stamps: dict[float, Any] = {}
        self.angle_clock = SampleClock()  # the /tow/angle stream's stamps
        self.extra: dict[str, Health] = {}  # malformed-message reports, per topic
        # an angle sensor stuck to the last bit (live only: the simulated one is exact) is not
        # taken, so the angle goes stale and a law that needs it holds
        self.frozen_angle = frozen_watch(self, params, ANGLE_TOPIC)
        self.core_health: list[Health] = []
        self.last_key: tuple[tuple[str, int], ...] = ()
        self.last_report_wall = -1e9  # wall time (monotonic s) of the last input-problem report
        self.last_report_kind: tuple[str, ...] = ()
        self.pub_setpoint = self.create_publisher(JointState, SETPOINT_TOPIC, STREAM_QOS)
        self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        max_stamp_offset, max_rate = input_limits(params)
        self.stamps = StampCheck(self, max_stamp_offset, clock_rate_limits(params))
        live = not self.sim_time
        self.inputs: list[InputStream] = []
        # Whichever of the angle and the displacement of step t_k is served first, the
        # displacement waits for the angle sample due at its stamp (angle_settled): without that
        # wait a busy machine made lockstep runs pair t_k with the angle of t_{k-1}.
        if self.core.needs_angle:
            self.inputs.append(InputStream(self, JointState, ANGLE_TOPIC, self.on_angle,
                                           input_qos(self.sim_time, ANGLE_TOPIC), live=live,
                                           max_rate=max_rate, report=self.publish_diagnostics))
        if sheave_topics:  # CDR bytes in (tow_common.ros_cdr): no message objects on this path
            for topic, callback in ((DISPLACEMENT_TOPIC, self.on_displacement_bytes),
                                    (VELOCITY_TOPIC, self.on_velocity_bytes)):
                self.inputs.append(InputStream(self, Vector3Stamped, topic, callback,
                                               input_qos(self.sim_time, topic), live=live, raw=True,
                                               max_rate=max_rate, report=self.publish_diagnostics))
        # (live: on the steady clock, which a step of the system time does not stop)
        self.create_timer(tick_period, guarded_callback(self, "tick", self.on_tick, kind="timer"),
                          clock=timer_clock(self))
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(min(self.pair_timeout, 0.1),
                          guarded_callback(self, "pair timeout", self.on_pair_timeout, kind="timer"),
                          clock=steady)
        self.create_timer(DIAGNOSTICS_PERIOD,
                          guarded_callback(self, "diagnostics", self.on_diagnostics_timer, kind="timer"),
                          clock=steady)
        self.parameters = declare_parameters(
            self, params, live=LIVE_KEYS["compensator"], retune=self.retune,
            report=lambda items: self.pub_diag.publish(diagnostic_array(self, items)),
            effective={"compensator.nominal_tow_angle_deg":
                       math.degrees(self.core.config.geometry.nominal_tow_angle)})
        self.get_logger().info(f"{node_name}: method {method}, setpoints on {SETPOINT_TOPIC}")

    def retune(self, params: Mapping[str, Any]) -> Callable[[], None]:
        """A live change of the nominal tow angle: checked as at start-up (ScenarioError naming key
        and value); the returned action hands it to the core."""
        theta0 = CompensatorConfig.from_params(params, self.core.method).geometry.nominal_tow_angle
        return lambda: self.core.set_nominal_tow_angle(theta0)

    # --- inputs ---------------------------------------------------------------------------------

    def _stamp_ok(self, topic: str, stamp: float) -> bool:
        """False (and an ERROR on /diagnostics) if ``stamp`` s is too far from the node's clock:
        the sample never reaches the core, whose stream guard must not adopt its stamp."""
        far = self.stamps.check(topic, stamp)
        if far is None:
            return True
        for stream in self.inputs:
            if stream.topic == topic:
                stream.counter.rejected()
        self.publish_diagnostics([far])
        return False

    def on_displacement_bytes(self, data: bytes) -> None:
        sample = self._sheave_vector(data, DISPLACEMENT_TOPIC)
        if sample is not None:
            self._queue_displacement(*sample)
            self.release_ready()

    def on_velocity_bytes(self, data: bytes) -> None:
        sample = self._sheave_vector(data, VELOCITY_TOPIC)
        if sample is not None:
            self._observe_velocity(*sample)
            self.release_ready()

    def _sheave_vector(self, data: bytes, topic: str) -> tuple[Time, np.ndarray] | None:
        """(header stamp, vector) of a Vector3Stamped's CDR bytes, by rclpy if not XCDR1; None
        (and an ERROR on /diagnostics) for bytes nobody can read."""
        try:
            sec, nanosec, vector = decode_vector3_stamped(data)
        except CdrError as why:
            msg, bad = deserialize_fallback(data, Vector3Stamped, why, topic)
            if bad is not None:
                self.publish_diagnostics([bad])
                return None
            stamp, vec = msg.header.stamp, _vector(msg)
        else:
            stamp, vec = Time(sec=sec, nanosec=nanosec), np.array(vector)
        return (stamp, vec) if self._stamp_ok(topic, stamp_to_seconds(stamp)) else None

    def take_sheave_sample(self, stamp: Any, displacement: np.ndarray, velocity: np.ndarray) -> None:
        """A sheave sample handed over in-process (header stamp, displacement m, velocity m/s):
        the same as its two messages arriving, velocity first."""
        self._observe_velocity(stamp, np.asarray(velocity, dtype=float))
        self._queue_displacement(stamp, np.asarray(displacement, dtype=float))
        self.release_ready()

    def _observe_velocity(self, stamp: Any, velocity: np.ndarray) -> None:
        problems = self.core.observe_velocity(stamp_to_seconds(stamp), velocity)
        if problems:
            self.publish_diagnostics(problems)

    def _queue_displacement(self, stamp_msg: Any, displacement: np.ndarray) -> None:
        stamp = stamp_to_seconds(stamp_msg)
        if len(self.input_stamps) > 4 * MAX_PENDING:
            self.input_stamps.clear()
        self.input_stamps[stamp] = stamp_msg
        self.pending.append((stamp, displacement, time.monotonic()))

    def on_angle(self, msg: JointState) -> None:
        stamp = stamp_to_seconds(msg.header.stamp)
        if not self._stamp_ok(ANGLE_TOPIC, stamp):
            return
        names = list(msg.name)
        index = joint_index(names, "tow_line")
        if index is None or index >= len(msg.position):
            self.extra[ANGLE_TOPIC] = Health(
                health_name(ANGLE_TOPIC),
                Level.ERROR,
                f"{ANGLE_TOPIC}: no position for joint 'tow_line' (name = {names!r}, "
                f"{len(msg.position)} positions); message ignored",
                {"topic": ANGLE_TOPIC, "field": "name", "value": repr(names)},
            )
            self.publish_diagnostics([self.extra[ANGLE_TOPIC]])
            return
        frozen = self.frozen_angle.check(stamp, (msg.position[index], *msg.effort))
        if frozen is not None:  # an angle sensor stuck to the last bit: not taken, so it goes stale
            if ANGLE_TOPIC not in self.extra:
                self.publish_diagnostics([frozen])
            self.extra[ANGLE_TOPIC] = frozen
            return
        self.extra.pop(ANGLE_TOPIC, None)
        problems = self.core.observe_angle(stamp, float(msg.position[index]), field_name=f"position[{index}]")
        if problems:
            self.publish_diagnostics(problems)
        self.angle_clock.observe(stamp)
        self.release_ready()

    def angle_settled(self, stamp: float) -> bool:
        """True unless an angle sample due at or before ``stamp`` has not arrived yet, so a
        lockstep run pairs step t_k with the angle of t_k however messages race
        (:mod:`tow_common.stream_sync`)."""
        return not self.core.needs_angle or self.angle_clock.settled(stamp, wait_for_first=True)

    def on_pair_timeout(self) -> None:
        self.release_ready()

    def release_ready(self) -> None:
        """Compute, in stamp order, every pending displacement whose velocity is settled.

        A displacement waits for the velocity of its own stamp (and, for the rigorous laws, for an
        angle sample that is due, see :meth:`angle_settled`); it goes ahead with the newest
        velocity once a newer velocity has arrived (its own will not come), once it has waited
        ``compensator.pair_timeout`` s of wall time, or when too many are queued.
        """
        now = time.monotonic()
        while self.pending:
            stamp, displacement, arrived = self.pending[0]
            newest = self.core.velocity_stamp
            paired = self.core.has_velocity(stamp) or (newest is not None and newest > stamp)
            settled = self.angle_settled(stamp)
            timed_out = now - arrived >= self.pair_timeout or len(self.pending) > MAX_PENDING
            ready = (paired and settled) or timed_out
            if not ready:
                return
            if not settled:
                self.angle_clock.lapse()
                if self.sim_time:
                    self.get_logger().warn(
                        f"no {ANGLE_TOPIC} sample due by t = {stamp:.3f} s after {now - arrived:.1f} s "
                        "wall: going ahead with the previous angle")
            self.pending.popleft()
            self.publish(self.core.update(stamp, displacement, None))

    def on_tick(self) -> None:
        now = self.get_clock().now().nanoseconds * 1e-9
        if now <= 0.0:
            return  # simulated clock not running yet
        setpoint = self.core.tick(now)
        if setpoint is not None:
            self.publish(setpoint)

    # --- outputs --------------------------------------------------------------------------------

    def publish(self, setpoint: Setpoint) -> None:
        if setpoint.publish:
            exact = self.input_stamps.pop(setpoint.t, None)
            stamp = exact if exact is not None else seconds_to_stamp(setpoint.t)
            self.pub_setpoint.publish(encode_joint_state(
                stamp.sec, stamp.nanosec, "", ["winch"], [float(setpoint.payout)], [float(setpoint.rate)]))
        self.core_health = setpoint.health
        key = tuple((h.name, int(h.level)) for h in self.health())
        if key != self.last_key:
            self.publish_diagnostics()

    def health(self) -> list[Health]:
        """The core's statuses of the last setpoint and the node's malformed-message reports."""
        return [*self.core_health, *self.extra.values()]

    def on_diagnostics_timer(self) -> None:
        """Every second: the current statuses and each input's rate over the period."""
        items = self.health()
        self.last_key = tuple((h.name, int(h.level)) for h in items)
        items += [h for stream in self.inputs for h in stream.statuses()] + self.parameters.statuses()
        if items:
            self.pub_diag.publish(diagnostic_array(self, items))

    def publish_diagnostics(self, reports: Sequence[Health] = ()) -> None:
        """Publish the current statuses, ``reports`` (fresh input problems) replacing their stream's."""
        names = {h.name for h in reports}
        items = [h for h in self.health() if h.name not in names] + list(reports)
        if not items:
            return
        key = tuple((h.name, int(h.level)) for h in items)
        kind = tuple(_NUMBER.sub("#", h.message) for h in reports)  # the problem, not its value
        now = time.monotonic()
        if kind and kind == self.last_report_kind and now - self.last_report_wall < REPEAT_REPORT_S:
            return  # the same problem again, e.g. every sample of a bad stream: once a second
        self.last_key, self.last_report_kind, self.last_report_wall = key, kind, now
        self.pub_diag.publish(diagnostic_array(self, items))


def _main(node_name: str, method: str, argv: Sequence[str] | None) -> int:
    return run_node(lambda: CompensatorNode(node_name, method), argv)


def main_simplified_waterline(argv: Sequence[str] | None = None) -> int:
    """``tow node simplified_waterline [--ros-args ...]``."""
    return _main("simplified_waterline", "simplified_waterline", argv)


def main_rigorous_waterline(argv: Sequence[str] | None = None) -> int:
    """``tow node rigorous_waterline [--ros-args ...]``."""
    return _main("rigorous_waterline", "rigorous_waterline", argv)


def main_simplified_sheave(argv: Sequence[str] | None = None) -> int:
    """``tow node simplified_sheave [--ros-args ...]``."""
    return _main("simplified_sheave", "simplified_sheave", argv)


def main_rigorous_sheave(argv: Sequence[str] | None = None) -> int:
    """``tow node rigorous_sheave [--ros-args ...]``."""
    return _main("rigorous_sheave", "rigorous_sheave", argv)


def main_no_compensation(argv: Sequence[str] | None = None) -> int:
    """``tow node no_compensation [--ros-args ...]`` (method ``none``: zero payout, same guard)."""
    return _main("no_compensation", "none", argv)
