"""What every rclpy node of the project shares: start-up, parameters, diagnostics, shutdown.

``run_node`` applies the host-only DDS configuration before ``rclpy.init``, builds the node,
spins it, and shuts down cleanly on Ctrl-C or SIGTERM (exit status 0), so a node never leaves a
traceback for a normal stop. Parameters come from ``--ros-args --params-file SCENARIO.yaml`` or
``-p scenario:=NAME`` (a shipped scenario or a path), then individual ``-p key:=value`` overrides.
"""

from __future__ import annotations

import atexit
import faulthandler
import gc
import importlib
import math
import os
import signal
import sys
import threading
import time
import weakref
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any, ClassVar

from tow_common.health import Health, Level
from tow_common.input_guard import (
    DEFAULT_CLOCK_RATE_WINDOW,
    DEFAULT_MAX_CLOCK_RATE_ERROR,
    ClockRateCheck,
    FrozenWatch,
    InputCounter,
    check_stamp_offset,
    health_name,
    problem,
    publishers_health,
)
from tow_common.middleware import apply_host_only
from tow_common.ros_cdr import header_stamp
from tow_common.scenario import ScenarioError, get_float, load_scenario
from tow_common.stop_signal import StopSignal

apply_host_only()

import rclpy  # noqa: E402  (must follow apply_host_only)
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue  # noqa: E402
from rclpy.clock import Clock, ClockType  # noqa: E402
from rclpy.context import Context  # noqa: E402
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor  # noqa: E402
from rclpy.experimental import EventsExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from rclpy.serialization import deserialize_message  # noqa: E402
from rclpy.time import Time  # noqa: E402

from tow_common.ros_parameters import TrackedParams, ensure_declared, track  # noqa: E402

#: Environment variable choosing the nodes' executor: ``events`` (default) or ``single``.
EXECUTOR_ENV = "TOW_EXECUTOR"

#: QoS for the streams between our nodes: reliable, keep last 1000. A reliable writer only
#: re-sends what is still in its history, so a depth of 10 let a recorder that fell 100 ms behind
#: on a busy machine lose samples for good (seen: 4911 of 5001 towfish poses recorded).
#: Transient local: a subscription that DDS matches only after the first samples were sent (each
#: pair of nodes is matched in its own time, seconds apart on a loaded machine) still receives
#: them. In lockstep that is the difference between a run and a deadlock: a winch_driver matched
#: late missed the t = 0 setpoint, so tow_sim waited for its t = 0 state until lockstep_timeout.
STREAM_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: The same for a live node's subscriptions to the project's own streams (``/sheave/*``,
#: ``/winch/setpoint``): volatile, so that it also matches the volatile
#: publishers of other software (a ship's IMU driver, an angle sensor); a transient-local
#: subscription matches transient-local publishers only.
LIVE_INPUT_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                            history=HistoryPolicy.KEEP_LAST, durability=DurabilityPolicy.VOLATILE)
#: Live subscriptions to the external sensor streams (:data:`SENSOR_TOPICS`): best effort and
#: volatile, so they match every publisher: most IMU/MRU drivers publish with the sensor-data QoS
#: (best effort), which a reliable subscription never matches; a best-effort subscription
#: matches reliable publishers too. Deep (keep last 1000) so that the middleware itself never
#: throws samples away unseen: a backlog is cut by :class:`InputStream`, which counts what it drops.
LIVE_SENSOR_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT,
                             history=HistoryPolicy.KEEP_LAST, durability=DurabilityPolicy.VOLATILE)
#: What the recorder of a simulated-time graph publishes and tow_sim's lockstep waits for
#: (``rosgraph_msgs/Clock``: the newest ``/towfish/pose`` stamp it has written): latched, so a
#: late match still gets the latest value, and reliable.
RECORDER_PROGRESS_TOPIC = "/recorder/progress"
RECORDER_PROGRESS_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                                   history=HistoryPolicy.KEEP_LAST,
                                   durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: The streams that come from sensors (other software on a ship), not from the project's nodes.
SENSOR_TOPICS = ("/ship/imu", "/ship/pose", "/tow/angle")
#: Defaults of ``input.max_stamp_offset`` (s) and ``input.max_rate`` (Hz).
DEFAULT_MAX_STAMP_OFFSET = 1.0
DEFAULT_MAX_RATE = 1000.0
#: Default of ``input.frozen_timeout`` (s).
DEFAULT_FROZEN_TIMEOUT = 2.0
#: A live input processes a backlog of up to this many samples whole (their duplicated or
#: out-of-order stamps reach the core's guard and are reported as such); a longer one is thinned.
BACKLOG_WHOLE = 10
#: Most samples of a backlog a live input processes in one callback (more are thinned evenly).
BACKLOG_MAX = 100
#: An input stream's unexpected exceptions and rejections are reported at most this often, s.
REPORT_INTERVAL_S = 1.0


def message_class(msgtype: str) -> Any:
    """The rclpy message class of ``pkg/msg/Name`` (or ``pkg/Name``); ValueError naming the type
    if this ROS install does not have it."""
    parts = msgtype.strip().split("/")
    if len(parts) == 2:
        parts.insert(1, "msg")
    if len(parts) != 3 or parts[1] != "msg":
        raise ValueError(f"message type {msgtype!r} is not of the form pkg/msg/Name")
    package, _, name = parts
    try:
        return getattr(importlib.import_module(f"{package}.msg"), name)
    except (ImportError, AttributeError) as exc:
        raise ValueError(f"message type {msgtype} is not available in this ROS install") from exc


def input_qos(sim_time: bool, topic: str | None = None) -> QoSProfile:
    """QoS of a node's stream subscription to ``topic``: :data:`STREAM_QOS` in a simulated-time
    graph (all publishers are ours: reliable, transient local, which lockstep depends on); on wall
    time :data:`LIVE_SENSOR_QOS` (best effort) for the sensor streams of :data:`SENSOR_TOPICS` and
    :data:`LIVE_INPUT_QOS` (reliable, volatile) for the project's own streams."""
    if sim_time:
        return STREAM_QOS
    return LIVE_SENSOR_QOS if topic in SENSOR_TOPICS else LIVE_INPUT_QOS


def input_limits(params: Mapping[str, Any]) -> tuple[float, float]:
    """``(input.max_stamp_offset s, input.max_rate Hz)`` of a node's input streams."""
    return (get_float(params, "input.max_stamp_offset", DEFAULT_MAX_STAMP_OFFSET, positive=True),
            get_float(params, "input.max_rate", DEFAULT_MAX_RATE, positive=True))


def frozen_watch(node: Node, params: Mapping[str, Any], topic: str) -> FrozenWatch:
    """The node's :class:`FrozenWatch` for a sensor stream on ``topic``: ``input.frozen_timeout``
    live, off on simulated time (the simulated ship and sensors are exact: a still one repeats its
    sample to the bit)."""
    timeout = get_float(params, "input.frozen_timeout", DEFAULT_FROZEN_TIMEOUT, non_negative=True)
    return FrozenWatch(topic, 0.0 if node.get_parameter("use_sim_time").value else timeout)


def clock_rate_limits(params: Mapping[str, Any]) -> tuple[float, float]:
    """``(input.max_clock_rate_error, input.clock_rate_window s)`` of a node's input streams
    (:class:`tow_common.input_guard.ClockRateCheck`; an error of 0 turns the check off)."""
    return (get_float(params, "input.max_clock_rate_error", DEFAULT_MAX_CLOCK_RATE_ERROR,
                      non_negative=True),
            get_float(params, "input.clock_rate_window", DEFAULT_CLOCK_RATE_WINDOW, positive=True))


class StampCheck:
    """:func:`tow_common.input_guard.check_stamp_offset` and, per topic, a
    :class:`tow_common.input_guard.ClockRateCheck` against the node's clock.

    On wall time the clock is the system clock (what ``get_clock()`` reads without
    ``use_sim_time``, read here without the rclpy call). In simulated time it is the node's
    ``/clock``; there the check is skipped until that clock has started (it reads 0 before the
    first ``/clock``). In a lockstep graph a node's inputs are stamped with the current step or the
    next one (``/tow/angle(t_k)`` precedes ``/clock t_k``), so the offset stays within one
    ``sim.step_period``, far inside any tolerance; and both run at the rate of ``/clock``.

    The rate check (live only) sees every sample, the far ones too (so it knows when the stamps
    agree again); a sample is refused for its offset first, else for its stream's rate while that
    is wrong: the same ERROR path, so the node's consumer holds on a stale input the same way.
    ``rate`` ``(input.max_clock_rate_error, input.clock_rate_window s)``; None: the defaults.
    On simulated time the rate check is off. In lockstep the stamps come from the clock's own
    source, so there is nothing to measure; and a free-running replay (``tow bag play`` publishing
    ``/clock``) advances the clock at its own pace whatever the node does, so the node's
    processing lag reads as rate: at ``--rate`` 10 and above a node a few tens of ms of wall time
    behind is seconds of ``/clock`` behind, and a backlog that grows for a while read as "68 %
    slow" (seen in a test that replayed 100 times faster than real time). So a recorded sensor
    clock's rate is not checked on replay (``--restamp-now`` replaces its stamps with wall time).
    """

    def __init__(self, node: Node, tolerance: float, rate: tuple[float, float] | None = None) -> None:
        self.node = node
        self.tolerance = float(tolerance)
        self.sim_time = bool(node.get_parameter("use_sim_time").value)
        max_error, window = rate or (DEFAULT_MAX_CLOCK_RATE_ERROR, DEFAULT_CLOCK_RATE_WINDOW)
        self.rate_limits = (0.0 if self.sim_time else max_error, window)
        #: The rate check of each topic seen.
        self.rates: dict[str, ClockRateCheck] = {}

    def now(self) -> float | None:
        """The node clock, s (None: a simulated clock that has not started)."""
        if not self.sim_time:
            return time.time()
        ns = self.node.get_clock().now().nanoseconds
        return ns * 1e-9 if ns > 0 else None

    def check(self, topic: str, stamp: float) -> Health | None:
        """ERROR naming topic and offset if ``stamp`` (s) is too far from the clock, or naming
        topic and rate error while the topic's stamps run at the wrong rate; else None."""
        now = self.now()
        rate = self.rates.get(topic)
        if rate is None:
            rate = self.rates[topic] = ClockRateCheck(topic, *self.rate_limits)
        wrong_rate = rate.observe(stamp, now)
        far = check_stamp_offset(topic, stamp, now, self.tolerance)
        return far if far is not None else wrong_rate


def guarded_callback(node: Node, what: str, callback: Callable[..., Any], *,
                     kind: str = "message") -> Callable[..., Any]:
    """``callback`` that never raises into the executor.

    An unexpected exception becomes an ERROR on ``/diagnostics`` (the node's ``pub_diag``)
    naming ``what`` (the topic, or the timer) and the exception, and in the log, at most once per
    :data:`REPORT_INTERVAL_S` with the count; the message (or timer tick) is dropped and the node
    goes on. During shutdown (the context is no longer valid: SIGINT/SIGTERM arrived while the
    callback ran, its publishers are gone) the exception is expected and dropped quietly. A
    Ctrl-C is not caught (nor numba's SystemError wrapping one): the node stops.
    """
    state = {"count": 0, "last": -math.inf}
    name = health_name(what) if kind == "message" else f"callback {what}"

    def guarded(*args: Any) -> Any:
        try:
            return callback(*args)
        except Exception as exc:
            if isinstance(exc, SystemError) and isinstance(exc.__cause__, KeyboardInterrupt):
                raise
            if stopping(node.context):
                return None  # shutting down: publishing into a shut-down context fails
            state["count"] += 1
            now = time.monotonic()
            if now - state["last"] >= REPORT_INTERVAL_S:
                state["last"] = now
                report = Health(
                    name, Level.ERROR,
                    f"{what}: unexpected {type(exc).__name__} in the {kind} callback: {exc}; "
                    f"{kind} dropped, the node goes on ({state['count']} so far)",
                    {"topic": what, "field": "callback", "value": type(exc).__name__,
                     "exception": str(exc), "count": str(state["count"])})
                try:
                    node.get_logger().error(report.message)
                    pub = getattr(node, "pub_diag", None)
                    if pub is not None:
                        pub.publish(diagnostic_array(node, [report]))
                except Exception:  # the report must not raise either
                    pass
            return None

    return guarded


class InputStream:
    """One input subscription of a node: guarded callback, counts, and the backlog cut.

    Every sample is counted (:class:`tow_common.input_guard.InputCounter`, reported by the node
    every diagnostics period and at once when a burst starts, through ``report``). In simulated
    time every sample is processed, in order (lockstep). On wall time (``live``):

    - The callback takes every sample already waiting on the subscription (a backlog: the node
      fell behind, or the stream came in a burst). Up to :data:`BACKLOG_WHOLE` samples are all
      processed; a longer backlog is thinned by the samples' own header stamps to at most
      ``max_rate``: walking from the newest (always kept) back, a sample is kept if it
      is at least ``1 / max_rate`` s older than the last one kept (a sample whose stamp cannot be
      read is kept; the callback reports it), then to at most :data:`BACKLOG_MAX`, evenly. The
      others are dropped and counted. A 5 kHz burst is thus cut to 1 kHz worth of samples, a
      few per callback, while the backlog of a stall at a normal rate (seen: 0.3 s at 100 Hz on a
      loaded machine) is processed whole: thinning it by arrival time dropped samples of a
      normal stream and left stamp gaps (one over ``heave.max_gap``, 0.1 s, restarts the IMU
      warm-up). What is lost is on ``/diagnostics``, not thrown away unseen by the middleware.
      Nothing is remembered between callbacks, so a wild stamp cannot hold back later samples.
    - Before that it polls every other live input of the process the same way. The executor
      serves one event per message in arrival order, so the events of a burst queue up in front
      of every other input's (``/tow/angle`` behind thousands of ``/ship/imu`` events, stale after
      1 s); polled from the burst's own callbacks, the other inputs are served within one callback.

    One source per input, live and simulated: with every callback the stream asks the graph how
    many publishers its topic has (``count_publishers``, about 4 us; a check every 0.1 s let a
    second compensator's setpoints 5 ms after the first's move a live winch). With more than one
    (two IMUs or MRUs on ``/ship/*``, two angle sensors, two compensators on ``/winch/setpoint``) no sample
    is taken, counted as rejected, and :meth:`statuses` carries an ERROR naming the topic, the
    count and the publishing nodes (``publishers <topic>``, reported at once through ``report``)
    until one publisher is left: interleaved samples of two sources cannot be told apart (rclpy's
    EventsExecutor gives no publisher id per sample), and taking both makes a stream that is
    neither (a winch following two compensators by turns moved to a payout between the two while
    its status said OK). The consumer sees a stale input and holds. A publisher of a process
    that died without closing (SIGKILL, a crash) stays in the graph until its DDS lease ends
    (20 s on this middleware), so a driver restarted at once is refused that long.
    """

    MAX_TAKE = 10_000  #: most samples taken in one callback
    #: The live inputs of this process (one or two nodes), polled by each other's callbacks.
    _live: ClassVar[list[weakref.ref[InputStream]]] = []
    _polling: ClassVar[bool] = False

    def __init__(self, node: Node, msg_type: Any, topic: str, callback: Callable[[Any], None],
                 qos: QoSProfile, *, live: bool, max_rate: float, raw: bool = False,
                 report: Callable[[list[Health]], None] | None = None,
                 backlog_max: int = BACKLOG_MAX) -> None:
        self.topic = topic
        self.live = live
        self.raw = raw
        self.max_rate = float(max_rate)
        # s of header stamp between processed samples (less 1 us: float seconds of an epoch time)
        self.min_spacing = 1.0 / self.max_rate - 1e-6
        self.backlog_max = max(1, int(backlog_max))
        self.counter = InputCounter(topic, max_rate)
        self.report = report
        self.callback = guarded_callback(node, topic, callback)
        self.subscription = node.create_subscription(msg_type, topic, self._on_message, qos, raw=raw)
        self.context = node.context
        self._node = weakref.ref(node)
        #: Publishers of the topic at the last check (-1: not checked yet), and the ERROR while
        #: more than one: no sample is taken meanwhile (class docstring).
        self.publishers = -1
        self.publishers_problem: Health | None = None
        if live:
            InputStream._live.append(weakref.ref(self))

    @property
    def topic_name(self) -> str:
        return self.subscription.topic_name

    def _on_message(self, msg: Any) -> None:
        if not self.live:
            now = time.monotonic()
            if self.counter.received(now) and self.report is not None:
                self.report([self.counter.status(now)])
            if self.single_source():
                self.callback(msg)
            else:
                self.counter.rejected()
            return
        if InputStream._polling:  # (a callback of a poll cannot get here; be safe anyway)
            self._serve([msg])
            return
        InputStream._polling = True
        try:
            for ref in list(InputStream._live):
                other = ref()
                if other is None:
                    InputStream._live.remove(ref)
                elif other is not self and other.context is self.context:
                    other._serve([])
            self._serve([msg])
        finally:
            InputStream._polling = False

    def _serve(self, batch: list[Any]) -> None:
        """Take what waits on the subscription after ``batch``, process the newest allowed."""
        sub = self.subscription
        try:
            with sub.handle:
                while len(batch) < self.MAX_TAKE:
                    got = sub.handle.take_message(sub.msg_type, sub.raw)
                    if got is None:
                        break
                    batch.append(got[0])
        except Exception:  # shutting down (or destroyed): process what was taken
            pass
        if not batch:
            return
        now = time.monotonic()
        burst = self.counter.received(now, len(batch))
        if not self.single_source():
            self.counter.rejected(len(batch))
            return
        if len(batch) > BACKLOG_WHOLE:
            kept = self.thin(batch)
            if len(kept) < len(batch):
                self.counter.dropped(len(batch) - len(kept))
            batch = kept
        if burst and self.report is not None:
            self.report([self.counter.status(now)])
        for item in batch:
            self.callback(item)

    def _stamp(self, item: Any) -> float | None:
        try:
            if self.raw:
                sec, nanosec = header_stamp(item)
            else:
                sec, nanosec = item.header.stamp.sec, item.header.stamp.nanosec
        except Exception:  # unreadable: the callback reports it
            return None
        return sec + 1e-9 * nanosec

    def thin(self, batch: list[Any]) -> list[Any]:
        """The samples of a backlog (oldest first) to process: by header stamp at most
        ``max_rate`` (the newest always), then at most ``backlog_max``, evenly; in order."""
        kept = [batch[-1]]
        last = self._stamp(batch[-1])
        for item in reversed(batch[:-1]):
            stamp = self._stamp(item)
            if stamp is None or last is None or stamp <= last - self.min_spacing:
                kept.append(item)
                if stamp is not None:
                    last = stamp
        kept.reverse()
        n, k = len(kept), self.backlog_max
        if n > k:  # indices n/k - 1, 2n/k - 1, ..., n - 1
            kept = [kept[(i + 1) * n // k - 1] for i in range(k)]
        return kept

    def single_source(self) -> bool:
        """False while the topic has more than one publisher (class docstring); asks the graph
        now (about 4 us)."""
        self._check_publishers()
        return self.publishers_problem is None

    def _check_publishers(self) -> None:
        node = self._node()
        if node is None:
            return
        try:
            topic = self.subscription.topic_name
            count = node.count_publishers(topic)
            names = ([f"{i.node_namespace.rstrip('/')}/{i.node_name}"
                      for i in node.get_publishers_info_by_topic(topic)] if count > 1 else [])
        except Exception:  # shutting down (or destroyed): keep the last verdict
            return
        self.publishers = count
        if count <= 1:
            self.publishers_problem = None
            return
        first = self.publishers_problem is None
        self.publishers_problem = publishers_health(self.topic, count, sorted(names))
        if first and self.report is not None:
            self.report([self.publishers_problem])

    def status(self) -> Health:
        """Close the counter's period: its status (rate, counts, WARN over-rate/burst/dropped)."""
        return self.counter.report(time.monotonic())

    def statuses(self) -> list[Health]:
        """:meth:`status`, then the publishers' status once the graph was asked (``publishers
        <topic>``: OK with the count, or the ERROR of more than one publisher)."""
        items = [self.status()]
        if self.publishers_problem is not None:
            items.append(self.publishers_problem)
        elif self.publishers >= 0:
            items.append(publishers_health(self.topic, self.publishers, []))
        return items


def timer_clock(node: Node) -> Clock | None:
    """The clock a node's periodic timers run on: None (the node's own, ROS time) on simulated
    time, so they follow ``/clock``; else the steady clock. A timer on the system clock stops
    firing for as long as the system time is set back (an NTP step: ros2/ros2#1081, and the
    events executor's timers manager, rclpy#1490), and the winch's 1 kHz loop and the
    compensator's staleness check with it. The callbacks still read the node's clock for stamps;
    the cores take a clock that stepped back as a new time line (``Winch``, ``StreamGuard``)."""
    if node.get_parameter("use_sim_time").value:
        return None
    return Clock(clock_type=ClockType.STEADY_TIME)


def node_options() -> dict[str, Any]:
    """Keyword arguments for ``Node`` so every key of a params file becomes a parameter."""
    return {
        "allow_undeclared_parameters": True,
        "automatically_declare_parameters_from_overrides": True,
    }


def node_params(node: Node) -> dict[str, Any]:
    """The node's configuration as a flat dotted mapping, ready for a core's ``from_params``.

    If the node has a ``scenario`` parameter (shipped name or path), that scenario's keys for this
    node are the base and the node's own parameters override them. An unknown key in either (see
    ``tow_common.scenario_keys``) raises ScenarioError naming key, file and the closest known key.
    The mapping remembers the keys the node looks up: :func:`run_node` declares them as the node's
    ROS parameters with descriptors (:mod:`tow_common.ros_parameters`), unless the node did.
    """
    from tow_common.scenario import check_node_params

    own = {name: param.value for name, param in node.get_parameters_by_prefix("").items()}
    check_node_params(own, node.get_name(), sys.argv)
    own.pop("use_sim_time", None)
    merged = TrackedParams()
    scenario = own.pop("scenario", None)
    if scenario:
        merged.update(load_scenario(str(scenario)).params(node.get_name()))
    merged.update(own)
    merged.used.clear()
    track(node, merged)
    return merged


def stamp_to_seconds(stamp: Any) -> float:
    """builtin_interfaces/Time -> float seconds."""
    return float(stamp.sec) + 1e-9 * float(stamp.nanosec)


def seconds_to_stamp(seconds: float) -> Any:
    """Float seconds -> builtin_interfaces/Time (for simulated times; a wall-clock time in float
    seconds has only ~0.2 us resolution: keep such stamps as integer ns)."""
    return Time(nanoseconds=round(seconds * 1e9)).to_msg()


def stamp_to_nanoseconds(stamp: Any) -> int:
    """builtin_interfaces/Time -> integer ns (exact)."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def nanoseconds_to_stamp(nanoseconds: int) -> Any:
    """Integer ns -> builtin_interfaces/Time (exact)."""
    return Time(nanoseconds=int(nanoseconds)).to_msg()


def diagnostic_array(node: Node, items: Iterable[Health]) -> DiagnosticArray:
    """Turn core health reports into one DiagnosticArray stamped with the node's clock."""
    msg = DiagnosticArray()
    msg.header.stamp = node.get_clock().now().to_msg()
    for item in items:
        status = DiagnosticStatus()
        status.level = bytes([int(item.level)])
        status.name = f"{node.get_name()}: {item.name}"
        status.message = item.message
        status.hardware_id = node.get_fully_qualified_name()
        status.values = [KeyValue(key=k, value=str(v)) for k, v in item.values.items()]
        msg.status.append(status)
    return msg


def deserialize_fallback(
    data: bytes, msg_type: type, why: Exception, topic: str
) -> tuple[Any, Health | None]:
    """rclpy's reading of bytes that :mod:`tow_common.ros_cdr` could not read (``why``):
    ``(message, None)``, or ``(None, an ERROR naming topic, size and both reasons)`` when rclpy
    cannot read them either, so that the node reports the sample and carries on."""
    try:
        return deserialize_message(data, msg_type), None
    except Exception as exc:  # an unreadable sample must not stop the node
        return None, problem(topic, "message", f"{len(data)} bytes",
                             f"cannot be decoded ({why}; rclpy: {exc}); ignored")


def make_executor(context: Context | None = None) -> Executor:
    """The executor every node runs on: rclpy's EventsExecutor, unless ``TOW_EXECUTOR=single``.

    Measured with ``benchmarks/bench_graph_latency.py`` on a 2-core machine, against the
    SingleThreadedExecutor: the ``/ship/imu -> /winch/setpoint`` latency fell from a median of
    3.5 ms to 2.6 ms, and the 20 s lockstep graph run from 16 s to 9 s of wall time, with the same
    ellipse areas to the last digit. Lockstep determinism does not rest on the order in which an
    executor serves ready callbacks: the compensator and the winch_driver pair their inputs by
    stamp (:mod:`tow_common.stream_sync`). ``TOW_EXECUTOR=single`` falls back to the
    SingleThreadedExecutor (the EventsExecutor is marked experimental in rclpy 7.1).
    """
    choice = os.environ.get(EXECUTOR_ENV, "events").strip().lower()
    if choice == "single":
        return SingleThreadedExecutor(context=context)
    if choice != "events":
        raise ScenarioError(f"{EXECUTOR_ENV}={choice!r}: expected 'events' or 'single'")
    return EventsExecutor(context=context)


#: Set by the SIGINT/SIGTERM handler that :func:`run_node` installs: the node is stopping.
STOP_REQUESTED = threading.Event()

#: How long a node may take to stop, from the stop signal (or the start of its clean-up) to the
#: end of :func:`run_node`, s.
STOP_GRACE_S = 10.0


class StopWatchdog:
    """Bounds a stop: a node still stopping ``grace_s`` s after it began exits anyway.

    :func:`run_node` moves :attr:`phase` through ``starting``, ``spinning``, ``spun``,
    ``executor``, ``node NAME`` (the recorder closes its bag there) and ``rclpy`` (rclpy and DDS
    tear-down). Stuck in ``rclpy``,
    everything of ours is closed and only the middleware's tear-down hangs (a known class of
    rclpy/Fast DDS hangs, e.g. ros2/rclpy#944, ros2/launch#89): one line on stderr, exit 0. Stuck
    before, a callback, the executor or a node's clean-up did not finish: one line, every
    thread's Python stack (faulthandler), exit 1. Either way the process ends, so a ship PC's
    supervisor or ``tow launch`` never waits on it forever. The countdown is a daemon thread,
    armed once per process (by the stop signal or the start of the clean-up) and cancelled
    when the clean-up is done; the interpreter's exit after it has a watchdog of its own
    (:func:`_close`).
    """

    def __init__(self, grace_s: float = STOP_GRACE_S) -> None:
        self.grace_s = grace_s
        self.phase = "starting"
        self._timer: threading.Timer | None = None
        self._finished = False
        self._lock = threading.Lock()

    def arm(self) -> None:
        """Start the countdown (the first call only)."""
        with self._lock:
            if self._timer is None and not self._finished:
                self._timer = threading.Timer(self.grace_s, self._expire)
                self._timer.daemon = True
                self._timer.start()

    def finish(self) -> None:
        """The clean-up is done: cancel the countdown; no later one in this process."""
        with self._lock:
            self._finished = True
            if self._timer is not None:
                self._timer.cancel()

    def _expire(self) -> None:
        done = self.phase == "rclpy"
        what = "rclpy/DDS tear-down (every node already closed)" if done else self.phase
        print(f"tow: still stopping {self.grace_s:g} s after the stop began, in {what}; exiting "
              f"with status {0 if done else 1}", file=sys.stderr)
        if not done:
            faulthandler.dump_traceback(all_threads=True)
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(0 if done else 1)


STOP_WATCHDOG = StopWatchdog()


def _on_stop_signal(signum: int, frame: object) -> None:
    """Python-level SIGINT/SIGTERM handler, installed before ``rclpy.init`` so that rclpy's own
    handler (which shuts the context down from another thread) chains to it.

    It records the stop. While the node spins it raises nothing: a KeyboardInterrupt raised in the
    main thread while the EventsExecutor hands a message to a Python callback surfaces as
    pybind11's ``RuntimeError: Unable to convert call argument '0' to Python object`` (seen in CI
    on SIGINT), before rclpy's thread has shut the context down. While the node is still being made
    (a long settle), a Ctrl-C or SIGTERM raises :class:`~tow_common.stop_signal.StopSignal` (a
    KeyboardInterrupt, but not the type itself: see that module for why), so it stops at once; once
    it has spun, only a Ctrl-C outside the spin does (a second Ctrl-C while closing, as before).
    Either way the stop is bounded by :data:`STOP_WATCHDOG`.
    """
    STOP_REQUESTED.set()
    STOP_WATCHDOG.arm()
    phase = STOP_WATCHDOG.phase
    if phase == "starting" or (signum == signal.SIGINT and phase != "spinning"):
        raise StopSignal(signal.Signals(signum).name)


def _install_stop_handlers() -> None:
    """Route SIGINT and SIGTERM through :func:`_on_stop_signal` (main thread only), and let
    SIGUSR1 print every thread's Python stack to stderr (``kill -USR1 PID``: where a node that
    does not stop is stuck; the shutdown tests send it before they kill)."""
    if threading.current_thread() is not threading.main_thread():
        return
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, _on_stop_signal)
    faulthandler.register(signal.SIGUSR1, all_threads=True)


def stopping(context: Context | None = None) -> bool:
    """True once a stop signal arrived or the context (default: rclpy's) is shut down: an
    exception raised then is part of a normal stop, not a bug."""
    ok = context.ok() if context is not None else rclpy.ok()
    return STOP_REQUESTED.is_set() or not ok


def spin(executor: Executor, node: Node) -> None:
    """Spin until a stop signal arrives or the context shuts down (``EventsExecutor.spin`` of
    rclpy 7.1.6 never serves events from other processes, its ``spin_once`` does, so both
    executors run this loop).

    rclpy's SIGINT/SIGTERM handler shuts the context down from another thread, so a callback that
    is running then may fail in a publish ("publisher's context is invalid", seen on Ctrl-C), and
    the executor itself may fail handing a message over: an exception raised once a stop was
    requested ends the spin quietly. One raised otherwise is a bug and propagates.
    """
    STOP_WATCHDOG.phase = "spinning"
    try:
        while not stopping(node.context):
            try:
                executor.spin_once(timeout_sec=0.1)
            except ExternalShutdownException:
                return
            except Exception:
                if not stopping(node.context):
                    raise
                return
    finally:
        STOP_WATCHDOG.phase = "spun"  # the clean-up's steps follow (_close)


def run_node(make_node: Callable[[], Node | Sequence[Node]], argv: Sequence[str] | None = None) -> int:
    """Init rclpy with ``argv`` (``--ros-args ...``), spin the node (or the nodes composed into
    this process, on one executor), stop cleanly; exit status."""
    args = ["tow", *(sys.argv[1:] if argv is None else argv)]
    _install_stop_handlers()
    rclpy.init(args=args)
    nodes: list[Node] = []
    executor: Executor | None = None
    try:
        made = make_node()
        nodes = [made] if isinstance(made, Node) else list(made)
        for node in nodes:  # the scenario keys as described, read-only ROS parameters
            ensure_declared(node)
        executor = make_executor()
        for node in nodes:
            executor.add_node(node)
        # Everything made so far (modules, numba, scipy, the nodes) lives for the whole run: move
        # it out of the collector's sight, so the garbage collections that the message traffic
        # triggers scan only what the callbacks allocate and do not stall a callback.
        gc.collect()
        gc.freeze()
        spin(executor, nodes[0])
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except SystemError as exc:  # a Ctrl-C inside numba code arrives wrapped in SystemError
        if not isinstance(exc.__cause__, KeyboardInterrupt):
            raise
    except ScenarioError as exc:  # configuration errors name the key and value
        print(f"tow: {exc}", file=sys.stderr)
        return 2
    except Exception:
        if not stopping():
            raise
        # a signal shut the context down while the nodes were being made: a normal stop
    finally:
        _close(executor, nodes)
    return 0


def _close(executor: Executor | None, nodes: Sequence[Node]) -> None:
    """Shut down the executor (before destroying the nodes: the EventsExecutor segfaults
    otherwise), destroy the nodes (the recorder closes its bag there), shut rclpy down. Every step
    runs even if one fails or a second Ctrl-C arrives; a failure is one line on stderr, never a
    traceback, since the node is stopping anyway."""
    steps: list[tuple[str, Callable[[], Any]]] = []
    if executor is not None:
        steps.append(("executor", executor.shutdown))
    steps += [(f"node {node.get_name()}", node.destroy_node) for node in nodes]
    steps.append(("rclpy", lambda: rclpy.ok() and rclpy.shutdown()))
    STOP_WATCHDOG.arm()
    for what, step in steps:
        STOP_WATCHDOG.phase = what
        try:
            step()
        except KeyboardInterrupt:  # a second Ctrl-C: go on closing (the bag, above all)
            pass
        except Exception as exc:
            if what == "rclpy" and not rclpy.ok():
                continue  # the signal handler's own shutdown came first
            print(f"tow: stopping {what}: {type(exc).__name__}: {exc}", file=sys.stderr)
    STOP_WATCHDOG.finish()
    # The interpreter's exit follows (rclpy's atexit tear-down, DDS objects freed). A daemon thread
    # cannot run then, faulthandler's C watchdog can: armed by an atexit handler (registered after
    # rclpy's, so it runs first), it prints the stacks and ends the process with status 1 if the
    # exit hangs for STOP_GRACE_S.
    atexit.register(faulthandler.dump_traceback_later, STOP_WATCHDOG.grace_s, exit=True)
