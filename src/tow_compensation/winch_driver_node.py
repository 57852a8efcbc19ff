"""Node ``winch_driver``: the PD winch (:mod:`tow_compensation.winch`) on ROS topics.

Subscribes ``/winch/setpoint`` (JointState ``winch``: position = payout setpoint m, velocity =
rate m/s) and, optionally, ``/tow/angle`` (JointState ``tow_line``: effort = top tension N, a
DESIGN extension; 0 N if absent). Publishes ``/winch/state`` (JointState ``winch``: position =
encoder payout m, velocity = rate m/s, effort = motor torque N m) and ``/diagnostics``.

Clocking (docs/architecture.md): with ``use_sim_time`` false the plant follows wall time and a
timer publishes the state at ``winch.state_rate`` Hz; each setpoint is placed on that time line
by its stamp (``winch.SetpointClock``: the stamps' spacing, at most ``winch.setpoint_timeout / 2``
behind the clock, never ahead), not by its arrival. With ``use_sim_time`` true the node is
data-driven: a setpoint stamped ``t_k`` advances the plant to ``t_k`` under the previous setpoint,
is then taken, and the state is published stamped ``t_k``. If setpoints stop, a timer on the
simulated clock advances the (holding) winch every ``winch.setpoint_timeout`` s so the graph keeps
moving. Either way the control loop runs whole 1 kHz ticks inside ``Winch.advance``.

Inputs are guarded before the core: a setpoint or tension sample stamped more than
``input.max_stamp_offset`` s from the node's clock is dropped (ERROR on ``input`` naming topic and
offset); an unexpected exception in a callback is an ERROR naming topic and exception and the
message is dropped (``node_runtime.guarded_callback``). Live, ``/tow/angle`` is subscribed best
effort (any angle sensor matches), ``/winch/setpoint`` reliable; backlogs are cut to the newest
samples and each input's rate is reported once a second (``rate <topic>``).

Parameters (:mod:`tow_common.ros_parameters`): every key the node uses is a described ROS
parameter, read-only but for the PD gains ``winch.kp`` and ``winch.kd``: a ``set_parameters`` of
them is checked like start-up (``WinchConfig.from_params``) and used from the next control tick;
the change is reported on ``/diagnostics`` (status ``parameters``).
"""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Callable, Mapping, Sequence
from dataclasses import replace
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from sensor_msgs.msg import JointState

from tow_common.health import Health, Level
from tow_common.joint_state import joint_value
from tow_common.node_runtime import (
    STREAM_QOS,
    InputStream,
    StampCheck,
    clock_rate_limits,
    diagnostic_array,
    frozen_watch,
    guarded_callback,
    input_limits,
    input_qos,
    nanoseconds_to_stamp,
    node_options,
    node_params,
    run_node,
    stamp_to_nanoseconds,
    stamp_to_seconds,
    timer_clock,
)
from tow_common.ros_parameters import LIVE_KEYS, declare_parameters
from tow_common.scenario import ScenarioError, get_float
from tow_common.stream_sync import SampleClock
from tow_compensation.winch import SetpointClock, Winch, WinchConfig, WinchState

DIAGNOSTICS_PERIOD = 1.0  # s


#: Longest wall time a sim-time setpoint waits for its tension sample, s. tow_sim waits for the
#: state anyway, and going ahead without the due sample changes the result, so the wait is long
#: (a loaded machine was seen to deliver samples over 50 ms late, a stalled one for seconds).
PAIR_TIMEOUT_S = 10.0


def joint_field(msg: JointState, joint: str, field: str) -> float | None:
    """``msg.<field>`` of ``joint`` (the only entry if ``name`` is empty); None if absent."""
    return joint_value(msg.name, getattr(msg, field), joint)


def negative_tension(tension: float) -> Health | None:
    """ERROR (status ``input``) for a load-cell sample below 0 N, else None. A line cannot push:
    a negative top tension is a sensor fault (its sign, offset or wiring), and taken, the tension
    feed-forward would drive the drum against the load. Such a sample is not taken (the
    feed-forward's tension ages past ``winch.tension_timeout``: WARN stale, feed-forward off)."""
    if not tension < 0.0:  # (NaN: the core reports it and uses 0 N)
        return None
    return Health("input", Level.ERROR,
                  f"/tow/angle: effort (tow_line top tension) = {tension:.6g} N is negative: a line "
                  "cannot push (a load cell's sign, offset or wiring?); not taken, the tension "
                  "feed-forward goes stale",
                  {"topic": "/tow/angle", "field": "effort", "value": f"{tension:.6g}"})


class WinchDriverNode(Node):
    """Thin wrapper: parse messages, call ``Winch.command``/``advance``, publish."""

    def __init__(self) -> None:
        super().__init__("winch_driver", **node_options())
        params = node_params(self)
        self.winch = Winch.from_params(params)
        self.sim_time = bool(self.get_parameter("use_sim_time").value)
        state_rate = get_float(params, "winch.state_rate", 100.0, positive=True)
        self.tension = 0.0
        self.tension_stamp: float | None = None  # stamp of self.tension, s (None: no sample yet)
        self.tension_clock = SampleClock()  # sim time: stamps of /tow/angle (tension) samples
        self.tensions: deque[tuple[float, float]] = deque()  # (stamp s, tension N), sim time
        self.pending: deque[tuple[float, float, float, float]] = deque()  # setpoints (t, m, m/s, wall)
        self.setpoint_clock = SetpointClock(self.winch.config.setpoint_timeout)  # live setpoint times
        self.input_health = Health("input", Level.OK, "setpoint messages well formed")
        self.stamp_report_wall = -1e9
        self.last_levels: tuple[int, ...] = ()
        self.last_health: list[Health] = []
        self.pub_state = self.create_publisher(JointState, "/winch/state", STREAM_QOS)
        self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        max_stamp_offset, max_rate = input_limits(params)
        self.stamps = StampCheck(self, max_stamp_offset, clock_rate_limits(params))
        self.stamp_health: Health | None = None  # the last stamp rejection, until a good sample
        # a load cell frozen to the last bit, or reading below 0 N (live only: the simulated
        # tension is exact), is not taken: the feed-forward's tension then ages past
        # winch.tension_timeout
        self.frozen_tension = frozen_watch(self, params, "/tow/angle")
        #: The ERROR of the load cell's last refused sample (frozen, negative), until one is taken
        self.tension_problem: Health | None = None
        live = not self.sim_time
        # A sim-time setpoint waits for the tension sample due at its stamp (release_setpoints),
        # whichever of the two the executor serves first.
        self.inputs = [
            InputStream(self, JointState, topic, callback, input_qos(self.sim_time, topic), live=live,
                        max_rate=max_rate, report=self.publish_reports)
            for topic, callback in (("/tow/angle", self.on_tow_angle), ("/winch/setpoint", self.on_setpoint))
        ]
        period = self.winch.config.setpoint_timeout if self.sim_time else 1.0 / state_rate
        # live: the control loop on the steady clock, which a step of the system time does not
        # stop (the core restarts its time line when the node's clock stepped back)
        self.create_timer(period, guarded_callback(self, "state", self.on_timer, kind="timer"),
                          clock=timer_clock(self))
        self.create_timer(DIAGNOSTICS_PERIOD,
                          guarded_callback(self, "diagnostics", self.on_diagnostics_timer, kind="timer"),
                          clock=timer_clock(self))
        if self.sim_time:
            self.create_timer(0.01, guarded_callback(self, "release", self.release_setpoints, kind="timer"),
                              clock=Clock(clock_type=ClockType.STEADY_TIME))
        cfg = self.winch.config
        self.parameters = declare_parameters(
            self, params, live=LIVE_KEYS["winch_driver"], retune=self.retune, report=self.publish_reports,
            effective={"winch.kp": cfg.kp, "winch.kd": cfg.kd, "winch.payout_min": cfg.payout_min,
                       "winch.payout_max": cfg.payout_max})
        mode = "simulated time, data-driven" if self.sim_time else f"wall time, state at {state_rate} Hz"
        self.get_logger().info(f"winch_driver: model {self.winch.config.model}, {mode}")

    def retune(self, params: Mapping[str, Any]) -> Callable[[], None]:
        """A live change of the PD gains: checked as at start-up (ScenarioError naming key and
        value, or that the gains make the loop unstable); refused for a winch model they do not
        act on; the returned action makes the loop use them from its next tick."""
        new = WinchConfig.from_params(params)
        model = self.winch.config.model
        if model != "dc_motor":
            raise ScenarioError(
                f"has no effect with winch.model {model} (the PD gains of the DC-motor loop"
                + ("; the drive's position gains are winch.drive.kp and winch.drive.kd, read-only)"
                   if model == "drive" else ")"))

        def apply() -> None:
            self.winch.config = replace(self.winch.config, kp=new.kp, kd=new.kd)
        return apply

    def now_ns(self) -> int:
        """The node clock, integer ns (stamps stay integers end to end; float s only for the core)."""
        return int(self.get_clock().now().nanoseconds)

    def _stamp_ok(self, topic: str, msg: JointState) -> bool:
        """False (and an ERROR on /diagnostics, at most once a second) if the message's stamp is
        too far from the node's clock: it never reaches the winch core."""
        far = self.stamps.check(topic, stamp_to_seconds(msg.header.stamp))
        if far is None:
            return True
        for stream in self.inputs:
            if stream.topic == topic:
                stream.counter.rejected()
        now = time.monotonic()
        if self.stamp_health is None or now - self.stamp_report_wall >= 1.0:
            self.stamp_report_wall = now
            self.publish_reports([Health("input", far.level, far.message, far.values)])
        self.stamp_health = far
        return False

    def on_tow_angle(self, msg: JointState) -> None:
        if not self._stamp_ok("/tow/angle", msg):
            return
        tension = joint_field(msg, "tow_line", "effort")
        if tension is None:
            return
        stamp = stamp_to_seconds(msg.header.stamp)
        if not self.sim_time:
            frozen = self.frozen_tension.check(stamp, (tension,))
            refused = (Health("input", frozen.level, frozen.message, frozen.values) if frozen is not None
                       else negative_tension(tension))
            if refused is not None:
                first = self.tension_problem is None
                self.tension_problem = refused
                if first:
                    self.publish_reports([refused])
                return
            self.tension_problem = None
            self.tension = tension  # a non-finite value is replaced by 0 N and reported by the core
            self.tension_stamp = stamp  # the load cell's sample time, for the tension feed-forward
            return
        self.tension_clock.observe(stamp)
        self.tensions.append((stamp, tension))
        self.release_setpoints()

    def tension_at(self, t: float) -> tuple[float, float | None]:
        """The newest tension (N) stamped at or before ``t`` (simulated time) and its stamp (s;
        None before the first sample)."""
        while len(self.tensions) > 1 and self.tensions[1][0] <= t + 1e-9:
            self.tensions.popleft()
        if self.tensions and self.tensions[0][0] <= t + 1e-9:
            self.tension_stamp, self.tension = self.tensions[0]
        return self.tension, self.tension_stamp

    def release_setpoints(self) -> None:
        """Apply queued sim-time setpoints in order, each once the tension sample due at its stamp
        has arrived (or after PAIR_TIMEOUT_S of wall time): deterministic lockstep runs
        (:mod:`tow_common.stream_sync`)."""
        expected = self.count_publishers("/tow/angle") > 0  # a first tension sample can come
        now = time.monotonic()
        while self.pending:
            stamp_ns, position, rate, arrived = self.pending[0]
            t = stamp_ns * 1e-9
            due = self.tension_clock.settled(t, wait_for_first=expected)
            if not (due or now - arrived >= PAIR_TIMEOUT_S):
                return
            if not due:
                self.tension_clock.lapse()
                self.get_logger().warn(
                    f"no /tow/angle tension sample due by t = {t:.3f} s after {now - arrived:.1f} s "
                    "wall: going ahead with the previous tension")
            self.pending.popleft()
            self.winch.run_to(t, *self.tension_at(t))  # advance, without a state nobody reads
            self.winch.command(position, rate, t)
            self.publish_state(self.winch.state(), stamp_ns)  # stamped exactly as the setpoint

    def on_setpoint(self, msg: JointState) -> None:
        if not self._stamp_ok("/winch/setpoint", msg):
            return
        position = joint_field(msg, "winch", "position")
        velocity = joint_field(msg, "winch", "velocity")
        if position is None:
            self.input_health = Health(
                "input",
                Level.WARN,
                f"/winch/setpoint without a position for joint 'winch' (name={list(msg.name)!r}): holding",
            )
            position = math.nan
        else:
            self.input_health = Health("input", Level.OK, "setpoint messages well formed")
        rate = 0.0 if velocity is None else velocity
        if self.sim_time:
            self.pending.append((stamp_to_nanoseconds(msg.header.stamp), position, rate, time.monotonic()))
            self.release_setpoints()
        else:
            t = self.now_ns() * 1e-9
            self.winch.run_to(t, self.tension, self.tension_stamp)  # advance; its state unread
            # placed by its stamp, not its arrival (SetpointClock): bursts and jitter keep the
            # stamps' spacing, so the jump check and the derived acceleration see the real rate
            placed = self.setpoint_clock.place(stamp_to_seconds(msg.header.stamp), t)
            self.winch.command(position, rate, placed)

    def on_timer(self) -> None:
        if self.pending:
            return  # setpoints waiting for their tension sample: they drive the plant
        now_ns = self.now_ns()
        t = now_ns * 1e-9
        if self.sim_time and t - self.winch.t < self.winch.config.setpoint_timeout:
            return  # setpoints are driving the plant
        if t <= 0.0:
            return  # simulated clock not running yet
        self.publish_state(self.winch.advance(t, self.tension, self.tension_stamp), now_ns)

    def publish_state(self, state: WinchState, stamp_ns: int) -> None:
        """``/winch/state`` stamped ``stamp_ns`` (the time ``state.t`` came from, integer ns)."""
        msg = JointState()
        msg.header.stamp = nanoseconds_to_stamp(stamp_ns)
        msg.name = ["winch"]
        msg.position = [state.payout]
        msg.velocity = [state.rate]
        msg.effort = [state.effort]
        self.pub_state.publish(msg)
        self.last_health = [*state.health, self.input_health]
        levels = tuple(int(h.level) for h in self.last_health)
        if levels != self.last_levels:
            self.last_levels = levels
            self.publish_diagnostics()

    def publish_diagnostics(self) -> None:
        if self.last_health:
            self.pub_diag.publish(diagnostic_array(self, self.last_health))

    def publish_reports(self, items: list[Health]) -> None:
        """Publish ``items`` at once (a stamp rejection, the WARN of a burst starting)."""
        self.pub_diag.publish(diagnostic_array(self, items))

    def on_diagnostics_timer(self) -> None:
        """Every second: the winch's statuses and each input's rate over the period."""
        items = [*self.last_health, *(h for stream in self.inputs for h in stream.statuses()),
                 *self.parameters.statuses()]
        if self.tension_problem is not None:
            items = [self.tension_problem, *(h for h in items if h.name != "input")]
        self.pub_diag.publish(diagnostic_array(self, items))


def main(argv: Sequence[str] | None = None) -> int:
    """Run the node: ``tow node winch_driver [--ros-args ...]``."""
    return run_node(WinchDriverNode, argv)
