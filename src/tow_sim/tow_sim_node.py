"""``tow node tow_sim``: the lumped-mass cable and towed body as a ROS 2 node; owns ``/clock``.

Thin wrapper: :class:`tow_sim.lockstep.SimLoop` (pure) does the clocking, input guards and
stepping of :class:`tow_sim.tow_model.TowModel` and :class:`tow_sim.angle_sensor.AngleSensor`;
this file only turns messages into numbers and back (topics and frames in docs/design.md).

Subscribes ``/winch/state`` (JointState ``winch``: payout m, rate m/s) and ``/ship/pose``
(PoseStamped, frame ``seakeeping``). Publishes ``/towfish/pose``, ``/tow/angle`` (JointState
``tow_line``, measured angle rad, effort = top tension N), ``/tow/cable`` (Marker LINE_STRIP),
``/diagnostics`` and
``/clock``. Parameters (besides every key TowModel and AngleSensor read, from
``-p scenario:=NAME`` or ``--params-file``):

| parameter | default | meaning |
|---|---|---|
| ``sim.step_period`` | 0.01 | simulated s per step (the /clock tick) |
| ``sim.duration`` | none | stop after this simulated time and exit with status 0 |
| ``lockstep`` | true | wait for /ship/pose and /winch/state stamped >= t_k before stepping |
| ``lockstep_warn_after`` | 2.0 | wall s of waiting for the inputs of a step before a WARN |
| ``lockstep_timeout`` | 30.0 | wall s to wait, then step anyway and WARN naming the stale input |
| ``recorder_lead`` | 1.0 | simulated s a step may be ahead of a recorder's ``/recorder/progress`` (0 = off) |
| ``recorder_timeout`` | 30.0 | wall s without progress from the recorder, then step on without it (ERROR) |
| ``real_time`` | false | pace steps on wall time on the latest inputs (live demos) |
| ``sim.max_payout`` | none | refuse ``|payout|`` above this, m (the model's limits always apply) |
| ``sim.min_cable_length`` | 0 | refuse payouts leaving no more than this much cable, m |
| ``sim.cable_marker_period`` | 0.1 | simulated s between /tow/cable markers |
| ``sim.diagnostics_period`` | 1.0 | wall s between periodic /diagnostics |
| ``sim.blowup_exit_after`` | 5.0 | with ``sim.duration``: wall s after a blow-up before exit status 1 |

It never uses ``use_sim_time`` itself: it owns the clock and its timers run on wall time. The
lockstep step is taken in the input callbacks as soon as both inputs are in, so the executor is
never blocked waiting. Poses are never NaN: after a blow-up no pose is published any more.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from typing import Any

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Point, PoseStamped
from rclpy.clock import Clock as RosClock
from rclpy.clock import ClockType
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from visualization_msgs.msg import Marker

from tow_common.health import Health, Level
from tow_common.joint_state import joint_index
from tow_common.node_runtime import (
    RECORDER_PROGRESS_QOS,
    RECORDER_PROGRESS_TOPIC,
    STREAM_QOS,
    diagnostic_array,
    input_qos,
    node_options,
    node_params,
    run_node,
    seconds_to_stamp,
    stamp_to_seconds,
)
from tow_common.scenario import get_float
from tow_sim.angle_sensor import AngleSensor
from tow_sim.lockstep import SHIP_POSE, WINCH_STATE, SimLoop, SimNodeConfig
from tow_sim.tow_model import SimulationBlowUp, TowModel

FRAME = "seakeeping"
#: Wall seconds the node waits at start for a settled graph before it publishes t_0 anyway (and
#: WARNs), in free run / real time ...
STARTUP_WAIT_S = 3.0
#: ... and in lockstep, where a first message lost to a subscriber not yet matched changes the result.
LOCKSTEP_STARTUP_WAIT_S = 20.0
#: Wall seconds tow_sim stays up after its last step so the last messages are delivered.
FINISH_LINGER_S = 0.5
#: Seconds the graph's endpoint counts must stay unchanged before the first step, s.
GRAPH_SETTLE_S = 0.5
#: Wall seconds between watchdog checks of the lockstep timeout.
WATCHDOG_S = 0.02
#: After a blow-up in a run with ``sim.duration`` (a ``tow launch`` graph), wall seconds the node
#: keeps reporting on /diagnostics before it exits with status 1 so the launcher sees the failure
#: (parameter ``sim.blowup_exit_after``). Without ``sim.duration`` it stays alive (no poses,
#: diagnostics only) until stopped.
BLOWUP_GRACE_S = 5.0


class TowSimNode(Node):
    """rclpy node around :class:`SimLoop`; see the module docstring."""

    def __init__(self) -> None:
        super().__init__("tow_sim", **node_options())
        params = node_params(self)
        self.config = SimNodeConfig.from_params(params)
        model = TowModel.from_params(params)
        self.loop = SimLoop(model, AngleSensor.from_params(params), self.config, SimulationBlowUp)
        self.cable_width = max(0.01, float(params.get("cable.diameter", 0.01)))
        self.blowup_grace = get_float(params, "sim.blowup_exit_after", BLOWUP_GRACE_S,
                                      non_negative=True)
        self.pub_pose = self.create_publisher(PoseStamped, "/towfish/pose", STREAM_QOS)
        self.pub_angle = self.create_publisher(JointState, "/tow/angle", STREAM_QOS)
        self.pub_cable = self.create_publisher(Marker, "/tow/cable", STREAM_QOS)
        self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", STREAM_QOS)
        self.pub_clock = self.create_publisher(Clock, "/clock", STREAM_QOS)
        inputs = input_qos(self.config.waits_for_inputs)  # lockstep: only our nodes publish these
        self.create_subscription(PoseStamped, SHIP_POSE, self._on_pose, inputs)
        self.create_subscription(JointState, WINCH_STATE, self._on_winch, inputs)
        if self.config.waits_for_inputs:  # a recorder in the graph: do not run away from it
            self.create_subscription(Clock, RECORDER_PROGRESS_TOPIC, self._on_recorder,
                                     RECORDER_PROGRESS_QOS)
        self._started = False
        self._start_wall = time.monotonic()
        self._subscriber_seen: float | None = None  # wall time the endpoint counts last changed
        self._graph_counts: tuple[int, ...] = ()
        self._finishing = False
        self._lingering = False
        self._clock_wall = 0.0
        self._run_wall0 = 0.0
        self._failed_wall: float | None = None
        self.exit_code = 0
        self._timer = self.create_timer(WATCHDOG_S, self._on_timer)
        self.create_timer(self.config.diagnostics_period, self._on_diagnostics_timer)
        mode = "real time" if self.config.real_time else ("lockstep" if self.config.lockstep else "free run")
        self.get_logger().info(f"tow_sim: {mode}, step {self.config.step_period} s; "
                               f"{self.loop.steady_status.message}")

    # --- inputs --------------------------------------------------------------------------------
    def _on_pose(self, msg: PoseStamped) -> None:
        if msg.header.frame_id not in ("", FRAME):
            self.loop.on_bad_input(Health(
                "ship pose", Level.WARN,
                f"{SHIP_POSE}: refused header.frame_id {msg.header.frame_id!r}; expected {FRAME!r}"))
        else:
            p, q = msg.pose.position, msg.pose.orientation
            self.loop.on_pose(stamp_to_seconds(msg.header.stamp), (p.x, p.y, p.z), (q.x, q.y, q.z, q.w))
        self._flush_events()
        self._maybe_step()

    def _on_winch(self, msg: JointState) -> None:
        names = list(msg.name)
        index = joint_index(names, "winch")
        if index is None or index >= len(msg.position):
            self.loop.on_bad_input(Health(
                "winch payout", Level.WARN,
                f"{WINCH_STATE}: no position for joint 'winch' (name={names}, "
                f"{len(msg.position)} positions); message ignored"))
            self._flush_events()
            return
        rate = float(msg.velocity[index]) if index < len(msg.velocity) else 0.0
        self.loop.on_winch(stamp_to_seconds(msg.header.stamp), float(msg.position[index]), rate)
        self._flush_events()
        self._maybe_step()

    def _on_recorder(self, msg: Clock) -> None:
        self.loop.on_recorder_progress(stamp_to_seconds(msg.clock))
        self._log_recorder_note()
        if self._finishing:
            self._maybe_finish()
        else:
            self._maybe_step()

    def _log_recorder_note(self) -> None:
        note, self.loop.recorder_note = self.loop.recorder_note, None
        if note is None:
            return
        text = f"lockstep: {note.message}"
        # (one call site per severity: rclpy refuses a call site whose severity changes)
        if note.level == Level.OK:
            self.get_logger().info(text)
        elif note.level == Level.WARN:
            self.get_logger().warn(text)
        else:
            self.get_logger().error(text)
        self._flush_events()

    # --- clocking ------------------------------------------------------------------------------
    def _on_timer(self) -> None:
        now = time.monotonic()
        if not self._started:
            matched = self._graph_settled(now)
            patience = LOCKSTEP_STARTUP_WAIT_S if self.config.waits_for_inputs else STARTUP_WAIT_S
            if matched or now - self._start_wall > patience:
                self._started = True
                self._log_start(matched, now)
                self._run_wall0 = now
                self._publish_step()
                if self.config.real_time:
                    self._timer.cancel()
                    self._timer = self.create_timer(self.config.step_period, self._on_timer)
                elif not self.config.lockstep:
                    self._timer.cancel()
                    self._timer = self.create_timer(1e-4, self._on_timer)
            return
        if self.loop.failure is not None:
            self._after_failure(now)
            return
        if self._finishing:
            self._maybe_finish()
            return
        if self.config.real_time:
            due = int((now - self._run_wall0) / self.config.step_period + 1e-9)
            for _ in range(min(10, due - self.loop.k)):
                self._advance([], 0.0)
        elif not self.config.lockstep:
            self._advance([], 0.0)
        else:
            self._maybe_step()

    def _log_start(self, matched: bool, now: float) -> None:
        sub, angle, pose, ship, winch, recorder = self._graph_counts or (0, 0, 0, 0, 0, 0)
        counts = (f"/clock {sub}, /tow/angle {angle}, /towfish/pose {pose} subscribers; "
                  f"{SHIP_POSE} {ship}, {WINCH_STATE} {winch}, {RECORDER_PROGRESS_TOPIC} "
                  f"{recorder} publishers")
        waited = now - self._start_wall
        if matched:
            self.get_logger().info(f"graph settled after {waited:.2f} s ({counts}); first step")
        else:
            self.get_logger().warn(f"graph not settled after {waited:.2f} s ({counts}); "
                                   "stepping anyway: early messages may be lost")

    def _graph_settled(self, now: float) -> bool:
        """True once /clock has a subscriber, the lockstep inputs have publishers, and none of
        these endpoint counts changed for GRAPH_SETTLE_S: the first /clock, /tow/angle and
        /towfish/pose then reach every node of the graph (a message sent before discovery of
        a subscriber completes is lost, which made step 0 differ from run to run)."""
        counts = (
            self.count_subscribers("/clock"),
            self.count_subscribers("/tow/angle"),
            self.count_subscribers("/towfish/pose"),
            self.count_publishers(SHIP_POSE),
            self.count_publishers(WINCH_STATE),
            self.count_publishers(RECORDER_PROGRESS_TOPIC),
        )
        if counts[5] > 0 and self.config.waits_for_inputs:
            self.loop.recorder.join()  # a recorder is in the graph: the lockstep waits for it
        inputs_ok = counts[0] > 0 and (not self.config.lockstep or (counts[3] > 0 and counts[4] > 0))
        if counts != self._graph_counts or not inputs_ok:
            self._graph_counts = counts
            self._subscriber_seen = now if inputs_ok else None
            return False
        return self._subscriber_seen is not None and now - self._subscriber_seen > GRAPH_SETTLE_S

    def _maybe_step(self) -> None:
        if not self._started or not self.config.waits_for_inputs:
            return
        if self.loop.failure is not None:
            return
        now = time.monotonic()
        go, stale = self.loop.ready(now)
        self._log_recorder_note()
        if go:
            self._advance(stale, now - self._clock_wall)
        elif (late := self.loop.held_up(now)) is not None:
            self.get_logger().warn(late.message)
            self._flush_events()

    def _advance(self, stale: list[str], waited: float) -> None:
        if self.loop.finished:
            self._finish()
            return
        if stale:
            self.get_logger().warn(f"lockstep: stepped past t = {self.loop.t:.3f} s without "
                                   f"{', '.join(stale)} after {waited:.1f} s wall")
        if self.loop.step(stale, waited):
            self._publish_step()
        else:
            self._flush_events()

    def _after_failure(self, now: float) -> None:
        if self._failed_wall is None:
            self._failed_wall = now
            message = self.loop.failure.message if self.loop.failure else ""
            self.get_logger().error(f"tow_sim: simulation stopped: {message}")
            self.pub_diag.publish(diagnostic_array(self, self.loop.status()))
            self._timer.cancel()  # no more stepping: check back at 10 Hz
            self._timer = self.create_timer(0.1, self._on_timer)
        elif self.config.duration is not None and now - self._failed_wall > self.blowup_grace:
            self.exit_code = 1
            self.pub_diag.publish(diagnostic_array(self, self.loop.status()))
            self._timer.cancel()
            rclpy.shutdown(context=self.context)

    def _finish(self) -> None:
        if self._finishing:
            return
        self._finishing = True
        self.get_logger().info(f"tow_sim: reached sim.duration = {self.config.duration} s; stopping")
        self.pub_diag.publish(diagnostic_array(self, self.loop.status()))
        self._maybe_finish()

    def _maybe_finish(self) -> None:
        """Stop once a recorder in the graph has written the last step (or the gate gave up)."""
        if self._lingering:
            return
        if self.config.waits_for_inputs:
            held = self.loop.recorder_holds(time.monotonic(), final=True)
            self._log_recorder_note()
            if held:
                return  # the watchdog timer and the recorder's next report check again
        self._lingering = True
        self._timer.cancel()
        # Linger so the last step's messages reach every subscriber (the recorder) before this
        # participant goes away; a reliable writer destroyed at once may drop what is in flight.
        self._timer = self.create_timer(FINISH_LINGER_S, lambda: rclpy.shutdown(context=self.context),
                                        clock=RosClock(clock_type=ClockType.STEADY_TIME))

    # --- outputs -------------------------------------------------------------------------------
    def _publish_step(self) -> None:
        out = self.loop.outputs()
        stamp = seconds_to_stamp(out.t)
        if out.body_position is not None:
            pose = PoseStamped()
            pose.header.stamp = stamp
            pose.header.frame_id = FRAME
            pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = (
                float(v) for v in out.body_position)
            pose.pose.orientation.w = 1.0
            self.pub_pose.publish(pose)
        if out.angle is not None and math.isfinite(out.angle):
            angle = JointState()
            angle.header.stamp = stamp
            angle.name = ["tow_line"]
            angle.position = [float(out.angle)]
            if out.tension is not None and math.isfinite(out.tension):
                angle.effort = [out.tension]  # DESIGN extension: top tension N (winch_driver's load)
            self.pub_angle.publish(angle)
        if out.cable is not None:
            self.pub_cable.publish(self._marker(stamp, out.cable))
        if out.events:
            self.pub_diag.publish(diagnostic_array(self, out.events))
        self.pub_clock.publish(Clock(clock=stamp))
        self._clock_wall = time.monotonic()
        self.loop.clock_published(self._clock_wall)
        if self.loop.finished:
            self._finish()

    def _marker(self, stamp: Any, points: Sequence[tuple[float, float, float]]) -> Marker:
        marker = Marker()
        marker.header.stamp = stamp
        marker.header.frame_id = FRAME
        marker.ns = "tow_cable"
        marker.id = 0
        marker.type = Marker.LINE_STRIP
        marker.action = Marker.ADD
        marker.pose.orientation.w = 1.0
        marker.scale.x = self.cable_width
        marker.color.r, marker.color.g, marker.color.b, marker.color.a = 1.0, 0.6, 0.1, 1.0
        marker.points = [Point(x=x, y=y, z=z) for x, y, z in points]
        return marker

    def _flush_events(self) -> None:
        events = self.loop.pending_events()
        if events:
            self.pub_diag.publish(diagnostic_array(self, events))

    def _on_diagnostics_timer(self) -> None:
        self._flush_events()
        self.pub_diag.publish(diagnostic_array(self, self.loop.status()))


def main(argv: Sequence[str] | None = None) -> int:
    """Run the tow_sim node with ``--ros-args ...``; exit status (1 after a blow-up, see above)."""
    made: list[TowSimNode] = []

    def make() -> TowSimNode:
        made.append(TowSimNode())
        return made[-1]

    code = run_node(make, argv)
    if code == 0 and made and made[-1].exit_code:
        return made[-1].exit_code
    return code
