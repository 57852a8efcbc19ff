"""``tow launch``: start the node graph as processes, watch it, stop it cleanly.

``launch`` is not available with ROS 2 from pip, so this is the Python entrypoint that does its
job. For each method it leases a ROS_DOMAIN_ID of its own, starts the recorder, winch_driver,
the compensator, imu_to_sheave and the motion source (ship_motion, or the bag player for a
``motion.type: bag`` scenario), waits until every node is up and its inputs are connected, then
starts tow_sim, which owns ``/clock`` and runs the graph in lockstep (docs/architecture.md) until
``--duration`` simulated seconds. Progress is printed on stderr. Ctrl-C, SIGTERM or a node that
dies stops everything, and the failing node's log tail is shown. Children die with the supervisor
(``PR_SET_PDEATHSIG``), so no process is ever orphaned.

``--live`` runs imu_to_sheave, the compensator, winch_driver and the recorder on wall time beside
existing ship topics (a real IMU/MRU, or ``tow bag play``), with no ship_motion and no sim, on the
environment's ROS_DOMAIN_ID (default 0) so that it sees them. Once the nodes are up it waits
until a setpoint computed from ship data has come out and ship data have reached every
recorded stream, names what is still empty every 10 s, and counts ``--duration`` from then.

``--compose`` runs imu_to_sheave and the compensator in one process, the sheave samples handed
over by a function call (:mod:`tow_compensation.composed_node`): one DDS hop fewer between the
ship's IMU and the setpoint, same topics and results.

``--foxglove [PORT]`` (default 8765) also runs the Foxglove bridge in the graph
(:mod:`tow_bringup.foxglove_bridge`, ``tow foxglove``): the graph's topics on a WebSocket bound to
127.0.0.1 (``--foxglove-host`` to change), for the Foxglove app's live view.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from tow_bringup.preflight import check_graph
from tow_bringup.process_group import Child, ProcessGroup
from tow_common.bag_replay import SHIP_TOPICS
from tow_common.errors import TowError
from tow_common.methods import METHODS, expand_methods, node_for
from tow_common.middleware import DomainLease, apply_host_only, domain_id
from tow_common.ros_cdr import header_stamp
from tow_common.scenario import Params, Scenario, ScenarioError, load_scenario, parse_overrides
from tow_common.stop_signal import install_stop_signal_handlers
from tow_compensation.imu_to_sheave import ImuToSheaveConfig

#: ``--foxglove`` without a port, and the address the server binds by default (this machine only).
DEFAULT_FOXGLOVE_PORT = 8765
DEFAULT_FOXGLOVE_HOST = "127.0.0.1"
#: Seconds to wait for the graph to come up before giving up.
STARTUP_TIMEOUT_S = 60.0
#: Live graph: the streams that must reach the recorder (besides the ship's) before the run counts.
LIVE_RECORDED = ("/sheave/displacement", "/sheave/velocity", "/winch/setpoint", "/winch/state")
#: Live graph: say what is missing after this many seconds without ship data, then this often.
LIVE_REPORT_AFTER_S = 5.0
LIVE_REPORT_EVERY_S = 10.0


class LaunchError(TowError, RuntimeError):
    """The graph could not be brought up or a node failed; the message says which and why."""


@dataclass(frozen=True)
class NodeSpec:
    """A node to start: its ``tow node`` name and its extra ``-p`` parameters."""

    name: str
    params: tuple[tuple[str, str], ...] = ()
    sim_time: bool = True


def _node_argv(spec: NodeSpec, scenario: Scenario, overrides: Params | None = None) -> list[str]:
    argv = [sys.executable, "-m", "tow_bringup.cli", "node", spec.name, "--ros-args"]
    argv += ["-p", f"scenario:={scenario.source}"]
    if spec.sim_time:
        argv += ["-p", "use_sim_time:=true"]
    for key, value in (overrides or {}).items():  # `tow launch -p`: over the file's keys in every node
        argv += ["-p", f"{key}:={json.dumps(value)}"]
    for key, value in spec.params:
        argv += ["-p", f"{key}:={value}"]
    return argv


def graph_specs(
    scenario: Scenario, method: str, duration: float, record: Path | None, live: bool,
    compose: bool = False, settle: float | None = None,
) -> tuple[list[NodeSpec], NodeSpec | None]:
    """The nodes of one run, in start order, and the clock owner (tow_sim) started last.

    ``compose``: imu_to_sheave and the compensator run in one process
    (``tow node imu_to_sheave+<compensator>``, :mod:`tow_compensation.composed_node`).
    """
    sim_time = not live
    specs: list[NodeSpec] = []
    if record is not None:
        labels = (("output", str(record)), ("method", method), ("scenario_name", scenario.name))
        if settle is not None:  # the report of this recording then excludes the same interval
            labels = (*labels, ("settle_s", repr(float(settle))))
        build_up = float(scenario.params("tow_sim").get("sim.build_up_time", 0.0))  # (typed at load)
        if build_up > 0.0:  # and at least the motion's fade-in (ellipse.resolve_settle)
            labels = (*labels, ("build_up_s", repr(build_up)))
        specs.append(NodeSpec("recorder", labels, sim_time))
    specs.append(NodeSpec("winch_driver", (), sim_time))
    if compose:
        specs.append(NodeSpec(f"imu_to_sheave+{node_for(method)}", (), sim_time))
    else:
        specs.append(NodeSpec(node_for(method), (), sim_time))
        specs.append(NodeSpec("imu_to_sheave", (), sim_time))
    if live:
        return specs, None
    if scenario.params("ship_motion").get("motion.type") == "bag":
        specs.append(NodeSpec("bag_player", (), True))
    else:
        specs.append(NodeSpec("ship_motion", (), True))
    sim = NodeSpec("tow_sim", (("sim.duration", f"{duration:.6g}"),), sim_time=False)
    return specs, sim


#: Name of the Foxglove bridge's node in the graph (``tow launch --foxglove``).
FOXGLOVE_NODE = "foxglove_bridge"


@dataclass(frozen=True)
class Foxglove:
    """Where ``tow launch --foxglove`` serves the graph: WebSocket host and port."""

    host: str
    port: int


def _child_argv(spec: NodeSpec, scenario: Scenario, overrides: Params | None = None) -> list[str]:
    if spec.name == FOXGLOVE_NODE:
        options = [arg for pair in spec.params for arg in pair]  # --port P --host H
        return [sys.executable, "-m", "tow_bringup.cli", "foxglove", *options]
    if spec.name == "bag_player":
        from tow_sim.recorded_motion import bag_path

        path = bag_path(scenario.params("ship_motion"), base=scenario.source)
        # only the ship's topics: a recording of a run also holds /towfish/pose, /winch/*, ...,
        # which the graph makes itself (replayed, they mixed a recorded body into the new run)
        return [sys.executable, "-m", "tow_bringup.cli", "bag", "play", str(path), "--follow-clock",
                "--topics", *SHIP_TOPICS]
    return _node_argv(spec, scenario, overrides)


class GraphWatcher:
    """An rclpy node in the supervisor that sees the graph: which nodes are up, sim time."""

    def __init__(self, domain: int):
        import rclpy
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from rosgraph_msgs.msg import Clock

        self._rclpy = rclpy
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = rclpy.create_node("tow_launch", context=self.context)
        self.sim_time = 0.0
        qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
        self.node.create_subscription(Clock, "/clock", self._on_clock, qos)
        self.recorded: dict[str, int] = {}  # messages per topic, from the recorder's /diagnostics
        self._displacement_stamps: set[tuple[int, int]] = set()  # recent /sheave/displacement stamps
        #: True once a /winch/setpoint carried a displacement's stamp: computed from ship data,
        #: not a hold of the compensator's timer
        self.computed_setpoint = False
        self._live_qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        self.executor = rclpy.executors.SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def _on_clock(self, msg: object) -> None:
        self.sim_time = msg.clock.sec + 1e-9 * msg.clock.nanosec  # type: ignore[attr-defined]

    def watch_data(self) -> None:
        """Follow the data a live graph makes: the recorder's counts, displacements, setpoints."""
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import Vector3Stamped
        from sensor_msgs.msg import JointState

        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diagnostics, 50)
        self.node.create_subscription(Vector3Stamped, "/sheave/displacement", self._on_displacement,
                                      self._live_qos, raw=True)
        self.node.create_subscription(JointState, "/winch/setpoint", self._on_setpoint, self._live_qos,
                                      raw=True)

    def watch_tow_sim(self) -> None:
        """Keep tow_sim's statuses (name, level, message) for :class:`HeldNotes`."""
        from diagnostic_msgs.msg import DiagnosticArray

        self.statuses: list[tuple[str, int, str]] = []
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on_sim_diagnostics,
                                      self._live_qos)

    def _on_sim_diagnostics(self, msg: object) -> None:
        for status in msg.status:  # type: ignore[attr-defined]
            if status.name.startswith("tow_sim: "):
                level = status.level
                level = int.from_bytes(level, "little") if isinstance(level, bytes) else int(level)
                self.statuses.append((status.name, level, status.message))

    def take_statuses(self) -> list[tuple[str, int, str]]:
        """The tow_sim statuses received since the last call."""
        taken, self.statuses = getattr(self, "statuses", []), []
        return taken

    def _on_diagnostics(self, msg: object) -> None:
        for status in msg.status:  # type: ignore[attr-defined]
            if status.name == "recorder: recording":
                self.recorded = {kv.key: int(kv.value) for kv in status.values if kv.value.isdigit()}

    def _on_displacement(self, data: bytes) -> None:
        if len(self._displacement_stamps) > 1000:
            self._displacement_stamps.clear()
        self._displacement_stamps.add(header_stamp(data))

    def _on_setpoint(self, data: bytes) -> None:
        if header_stamp(data) in self._displacement_stamps:
            self.computed_setpoint = True

    def spin(self, seconds: float) -> None:
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=max(0.0, min(0.05, deadline - time.monotonic())))

    def nodes(self) -> set[str]:
        return {name for name, _ns in self.node.get_node_names_and_namespaces()}

    def subscribers(self, topic: str) -> int:
        return self.node.count_subscribers(topic)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self._rclpy.shutdown(context=self.context)


#: The input each node must have subscribed before the sim may start (one subscriber per node).
_READY_TOPICS = {
    "winch_driver": "/winch/setpoint",
    "ship_motion": "/clock",
    "bag_player": "/clock",
    "recorder": "/towfish/pose",
}


def _check_alive(group: ProcessGroup, allowed_done: frozenset[str] = frozenset()) -> None:
    for child in group.failed():
        if child.name in allowed_done:
            continue
        code = child.popen.returncode
        raise LaunchError(
            f"node {child.name} exited with code {code}; its log ({child.log_path}) ends:\n{child.tail()}"
        )


def _wait_ready(watcher: GraphWatcher, group: ProcessGroup, specs: list[NodeSpec], input_topic: str) -> None:
    deadline = time.monotonic() + STARTUP_TIMEOUT_S
    missing: list[str] = [s.name for s in specs]
    while time.monotonic() < deadline:
        _check_alive(group)
        watcher.spin(0.2)
        up = watcher.nodes()
        names = [name for s in specs for name in s.name.split("+")]  # composed: both nodes
        missing = [name for name in names if name not in up and name != "bag_player"]
        wanted: dict[str, int] = {}
        for name in names:
            topic = input_topic if name == "imu_to_sheave" else _READY_TOPICS.get(name)
            if topic:
                wanted[topic] = wanted.get(topic, 0) + 1
        unconnected = [t for t, n in wanted.items() if watcher.subscribers(t) < n]
        if not missing and not unconnected:
            return
    raise LaunchError(f"graph not up after {STARTUP_TIMEOUT_S:.0f} s; missing nodes: {missing}")


def _flowing(watcher: GraphWatcher, input_topic: str, recording: bool) -> list[str]:
    """What of a live graph has not carried ship data yet (empty: all flows): a setpoint computed
    from a displacement (the compensator's timer sends holds without one) and, when recording,
    every recorded stream."""
    missing = [] if watcher.computed_setpoint else ["/winch/setpoint from a displacement"]
    if recording:
        missing += [t for t in (input_topic, *LIVE_RECORDED) if watcher.recorded.get(t, 0) <= 0]
    return missing


def _wait_flowing(watcher: GraphWatcher, group: ProcessGroup, input_topic: str, recording: bool,
                  label: str) -> float:
    """Wait until ship data go through the live graph (into the recording, if any); seconds waited.

    Every node has its subscriptions once the graph is up, but DDS matches each of them with the
    ship's publisher on its own time (seen: the recorder 2 s after imu_to_sheave), so the
    recording and the ``--duration`` start from the moment the data flow, not from "graph up".
    """
    start = time.monotonic()
    report_at = start + LIVE_REPORT_AFTER_S
    while empty := _flowing(watcher, input_topic, recording):
        _check_alive(group)
        watcher.spin(0.2)
        if time.monotonic() >= report_at:
            publishers = watcher.node.count_publishers(input_topic)
            where = "no publisher on it yet" if publishers == 0 else f"{publishers} publisher(s)"
            print(f"{label} waiting for ship data: nothing yet on {', '.join(empty)} "
                  f"({input_topic}: {where}; ROS_DOMAIN_ID {domain_id()})", file=sys.stderr)
            report_at += LIVE_REPORT_EVERY_S
    return time.monotonic() - start


def run_graph(
    scenario: Scenario,
    method: str,
    duration: float,
    *,
    record: Path | None,
    live: bool,
    log_dir: Path,
    compose: bool = False,
    settle: float | None = None,
    overrides: Params | None = None,
    foxglove: Foxglove | None = None,
) -> float:
    """Bring up one graph, run it to completion, stop it; the wall time it ran, s. ``overrides``
    (``-p``; ``scenario`` already has them applied) go to every node as ``-p KEY:=VALUE``.
    ``foxglove``: also run the Foxglove bridge, first, so it sees the run from its start."""
    # A simulated graph is private: it leases a domain of its own. A live graph joins the ship's
    # topics, so it runs on the environment's ROS_DOMAIN_ID.
    lease = None if live else DomainLease()
    domain = domain_id() if lease is None else lease.domain
    env = dict(os.environ)
    apply_host_only(env)
    env["ROS_DOMAIN_ID"] = str(domain)
    env["ROS_LOG_DIR"] = str(log_dir / "ros_log")
    group = ProcessGroup(log_dir, env)
    watcher = GraphWatcher(domain)
    specs, sim = graph_specs(scenario, method, duration, record, live, compose, settle)
    if foxglove is not None:
        specs.insert(0, NodeSpec(FOXGLOVE_NODE, (("--port", str(foxglove.port)), ("--host", foxglove.host)),
                                 sim_time=False))
    label = f"[{scenario.name} / {method}]"
    try:
        print(f"{label} starting {', '.join(s.name for s in specs)} on ROS_DOMAIN_ID {domain}",
              file=sys.stderr)
        for spec in specs:
            group.start(spec.name, _child_argv(spec, scenario, overrides))
        input_topic = ImuToSheaveConfig.from_params(scenario.params("imu_to_sheave")).topic
        if sim is None:
            watcher.watch_data()
        _wait_ready(watcher, group, specs, input_topic)
        if foxglove is not None:
            print(f"{label} Foxglove: ws://{foxglove.host}:{foxglove.port} (foxglove.sdk.v1)",
                  file=sys.stderr)
        if sim is None:
            print(f"{label} live graph up; waiting for ship data on {input_topic}", file=sys.stderr)
            waited = _wait_flowing(watcher, group, input_topic, record is not None, label)
            start = time.monotonic()
            span = "until Ctrl-C" if duration <= 0 else f"for {duration:g} s"
            print(f"{label} ship data flowing through the graph after {waited:.1f} s; "
                  f"running {span}", file=sys.stderr)
            while duration <= 0 or time.monotonic() - start < duration:
                _check_alive(group)
                watcher.spin(0.5)
            return time.monotonic() - start
        start = time.monotonic()
        watcher.watch_tow_sim()
        sim_child: Child = group.start(sim.name, _node_argv(sim, scenario, overrides))
        print(f"{label} graph up; tow_sim started (settling the tow)", file=sys.stderr)
        progress = Progress(label, duration)
        held = HeldNotes()
        while sim_child.popen.poll() is None:
            _check_alive(group, frozenset({"tow_sim"}))
            watcher.spin(0.25)
            for line in held.update(watcher.take_statuses(), time.monotonic()):
                print(f"{label} {line}", file=sys.stderr, flush=True)
            progress.show(watcher.sim_time)
        progress.close()
        if sim_child.popen.returncode != 0:
            raise LaunchError(f"node tow_sim exited with code {sim_child.popen.returncode}; "
                              f"its log ({sim_child.log_path}) ends:\n{sim_child.tail()}")
        return time.monotonic() - start
    finally:
        group.stop_all()
        watcher.close()
        if lease is not None:
            lease.close()


class HeldNotes:
    """What holds a simulated graph up, for the launcher's stderr: tow_sim's WARN and ERROR
    statuses ``lockstep`` (held, stepped past on stale inputs), ``recorder`` (held up by the
    recorder, stepping on without it), ``ship pose`` and ``winch payout`` (refused inputs), each
    at most once per :attr:`PERIOD_S` wall seconds and level (a WARN "held up" followed by the
    ERROR "stepping on without it" a second later shows both). Without them a graph
    whose inputs tow_sim refuses sat 30 s per step with no word from ``tow launch``."""

    #: The statuses relayed.
    WATCHED = ("tow_sim: lockstep", "tow_sim: recorder", "tow_sim: ship pose",
               "tow_sim: winch payout")
    #: Wall seconds between two lines of one status.
    PERIOD_S = 10.0

    def __init__(self) -> None:
        self._last: dict[tuple[str, int], float] = {}  # (status, level) -> when printed

    def update(self, statuses: Sequence[tuple[str, int, str]], now: float) -> list[str]:
        """Lines to print for ``statuses`` (name, level 0-3, message) received by wall time
        ``now`` (s, monotonic)."""
        lines = []
        for name, level, message in statuses:
            if name not in self.WATCHED or level < 1:
                continue
            if now - self._last.get((name, level), -math.inf) < self.PERIOD_S:
                continue
            self._last[(name, level)] = now
            lines.append(f"{'WARN' if level == 1 else 'ERROR'} {name}: {message}")
        return lines


class Progress:
    """Sim-time progress on stderr: a live line on a terminal, a line per 10% otherwise."""

    def __init__(self, label: str, duration: float):
        self.label, self.duration = label, duration
        self.tty = sys.stderr.isatty()
        self.first: tuple[float, float] | None = None  # (wall, sim) when sim time started moving
        self.next_decile = 1

    def show(self, sim_time: float) -> None:
        now = time.monotonic()
        if self.first is None:
            if sim_time <= 0.0:
                return
            self.first = (now, sim_time)
        wall = now - self.first[0]
        factor = (sim_time - self.first[1]) / wall if wall > 0.5 else 0.0
        text = f"{self.label} t = {sim_time:6.1f} / {self.duration:.0f} s  ({factor:4.1f}x real time)"
        if self.tty:
            print(f"\r{text}", end="", file=sys.stderr, flush=True)
        elif sim_time >= self.next_decile * 0.1 * self.duration:
            self.next_decile = int(10 * sim_time / self.duration) + 1
            print(text, file=sys.stderr, flush=True)

    def close(self) -> None:
        if self.tty:
            print(file=sys.stderr)


def _log_dir(record: Path | None, scenario: str, method: str, *, several: bool) -> Path:
    """Where the nodes' logs of one run go: beside the recording, never inside it."""
    if record is None:
        return Path("runs") / "logs" / f"{scenario}-{method}-{time.strftime('%Y%m%d-%H%M%S')}"
    if several:
        return record / "logs" / method
    return record.with_name(f"{record.name}_logs")


def main(argv: Sequence[str] | None = None) -> int:
    """``tow launch SCENARIO [--method M|all] [--duration S] [--record PATH] [--live] [--report DIR]
    [-p KEY:=VALUE ...] [--foxglove [PORT]] [--foxglove-host HOST]``."""
    parser = argparse.ArgumentParser(prog="tow launch", description=__doc__.splitlines()[0])
    parser.add_argument("scenario", help="shipped scenario name or path to a scenario YAML")
    parser.add_argument("--method", default="rigorous_sheave",
                        help=f"one of {', '.join(METHODS)}, a comma list, or all (default rigorous_sheave)")
    parser.add_argument("--duration", type=float, default=60.0,
                        help="simulated seconds (live: wall seconds, 0 = until Ctrl-C); default 60")
    parser.add_argument("--record", type=Path, help="record each run to PATH (PATH/<method> for several)")
    parser.add_argument("--live", action="store_true", help="wall time beside existing ship topics; no sim")
    parser.add_argument("--compose", action="store_true",
                        help="run imu_to_sheave and the compensator in one process (lower latency)")
    parser.add_argument("--report", type=Path, help="after the runs, write a report of the recordings here")
    parser.add_argument("--settle", type=float, default=None,
                        help="seconds excluded from the report (default: the metric's default, "
                             "10 s, half the run if shorter than twice it); stored in the recording")
    parser.add_argument("-p", "--param", action="append", default=[], metavar="KEY:=VALUE",
                        help="override a scenario key (ROS syntax, the value typed as YAML); repeatable")
    parser.add_argument("--foxglove", nargs="?", type=int, const=DEFAULT_FOXGLOVE_PORT, default=None,
                        metavar="PORT", help="serve the graph's topics to Foxglove on a WebSocket "
                                             f"(default port {DEFAULT_FOXGLOVE_PORT}; tow foxglove)")
    parser.add_argument("--foxglove-host", default=None, metavar="HOST",
                        help=f"address the Foxglove server binds (default {DEFAULT_FOXGLOVE_HOST}: "
                             "this machine only)")
    args = parser.parse_args(argv)
    install_stop_signal_handlers()  # Ctrl-C and SIGTERM: StopSignal (tow_common.stop_signal)
    try:
        overrides = parse_overrides(args.param)
        scenario = load_scenario(args.scenario, overrides)
        methods = expand_methods(args.method)
        if args.report and not args.record:
            raise ScenarioError("--report needs --record PATH")
        foxglove = None
        if args.foxglove_host is not None and args.foxglove is None:
            raise ScenarioError("--foxglove-host needs --foxglove [PORT]")
        if args.foxglove is not None:  # a port in use or a missing SDK: one line, before any node starts
            from tow_bringup.foxglove_bridge import FoxgloveError, check_port, require_sdk

            foxglove = Foxglove(args.foxglove_host or DEFAULT_FOXGLOVE_HOST, args.foxglove)
            if not 1 <= foxglove.port <= 65535:
                raise ScenarioError(f"--foxglove {foxglove.port}: the port must be in 1-65535")
            try:
                require_sdk()
                check_port(foxglove.host, foxglove.port)
            except FoxgloveError as exc:
                raise ScenarioError(str(exc)) from exc
        # every node's configuration (and a tow the simulated winch cannot hold) is refused
        # here, in one line, before a node starts
        try:
            preflight = check_graph(scenario, methods, live=args.live, duration=args.duration)
        except ScenarioError as exc:
            raise exc.with_source(scenario, overrides) from exc
        for warning in preflight.warnings:
            print(f"tow launch: warning: {warning}", file=sys.stderr)
        overrides = preflight.overrides(overrides)  # compensator.nominal_tow_angle_deg: auto
        recordings: list[Path] = []
        for method in methods:
            record = None
            if args.record is not None:
                record = args.record / method if len(methods) > 1 else args.record
                if record.exists():
                    raise ScenarioError(
                        f"recording {record} already exists; remove it or choose another --record"
                    )
                record.parent.mkdir(parents=True, exist_ok=True)
            log_dir = _log_dir(args.record, scenario.name, method, several=len(methods) > 1)
            wall = run_graph(scenario, method, args.duration, record=record, live=args.live,
                             log_dir=log_dir, compose=args.compose, settle=args.settle,
                             overrides=overrides, foxglove=foxglove)
            what = "live" if args.live else f"{args.duration:.0f} s simulated in"
            print(f"[{scenario.name} / {method}] done: {what} {wall:.1f} s wall", file=sys.stderr)
            if record is not None:
                recordings.append(record)
        if args.report:
            from tow_analysis.report_cli import main as report_main

            report_args = [*map(str, recordings), "-o", str(args.report)]
            if args.settle is not None:
                report_args += ["--settle", str(args.settle)]
            return int(report_main(report_args) or 0)
    except KeyboardInterrupt:
        print("\ntow launch: interrupted; all nodes stopped", file=sys.stderr)
        return 130
    except (LaunchError, ScenarioError, ValueError, RuntimeError) as exc:
        print(f"\ntow launch: {exc}", file=sys.stderr)
        return 1
    return 0
