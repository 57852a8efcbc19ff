"""tow launch: the node graph in simulated time, closed through DDS, independent of machine load.

Each graph run leases its own ROS_DOMAIN_ID (tow_common.middleware.DomainLease), so these
tests do not need the ros_domain fixture.
"""

from __future__ import annotations

import json
import multiprocessing
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from tow_bringup.batch import run_batch

DURATION = "20"
SETTLE = "5"
METHOD = "rigorous_sheave"


def _launch(record: Path, *extra: str) -> subprocess.CompletedProcess[str]:
    cmd = [sys.executable, "-m", "tow_bringup.cli", "launch", "preliminary", "--method", METHOD,
           "--duration", DURATION, "--record", str(record), *extra]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=dict(os.environ))


def _area(record: Path) -> float:
    """The run's 95 % area; fails if tow_sim had to step past late inputs (a stalled machine)."""
    out = subprocess.run(
        [sys.executable, "-m", "tow_bringup.cli", "report", str(record), "--json", "--settle", SETTLE],
        capture_output=True, text=True, timeout=120,
    )
    assert out.returncode == 0, out.stderr
    runs = json.loads(out.stdout)["runs"]
    assert len(runs) == 1
    broken = [p for p in runs[0]["problems"] if "stepped past" in p]
    assert not broken, f"{broken}\n{_warnings(record)}"
    return float(runs[0]["ellipse_area_m2"])


def _warnings(record: Path) -> str:
    """The WARN and ERROR lines of a run's node logs, to explain a result that differs."""
    logs = record.parent / f"{record.name}_logs"
    lines = [f"{log.name}: {line}" for log in sorted(logs.glob("*.log"))
             for line in log.read_text(errors="replace").splitlines() if "WARN" in line or "ERROR" in line]
    return "node log warnings:\n" + ("\n".join(lines[:40]) or "(none)")


def _burn() -> None:
    x = 0
    while True:
        x += 1


@pytest.fixture
def loaded_machine() -> Iterator[None]:
    """Two processes spinning flat out: every core of a 2-core machine busy."""
    hogs = [multiprocessing.Process(target=_burn, daemon=True) for _ in range(max(2, os.cpu_count() or 2))]
    for h in hogs:
        h.start()
    yield
    for h in hogs:
        h.terminate()
        h.join()


@pytest.fixture(scope="module")
def idle_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[subprocess.CompletedProcess[str], Path]:
    record = tmp_path_factory.mktemp("idle") / "run"
    return _launch(record), record


def test_graph_runs_and_records_every_topic(idle_run: tuple[subprocess.CompletedProcess[str], Path]) -> None:
    proc, record = idle_run
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "graph up" in proc.stderr
    from rosbags.highlevel import AnyReader

    with AnyReader([record]) as reader:
        topics = {c.topic: c.msgcount for c in reader.connections}
    for topic in ("/ship/pose", "/sheave/displacement", "/winch/setpoint", "/winch/state",
                  "/towfish/pose", "/tow/angle", "/clock"):
        assert topics.get(topic, 0) > 100, f"{topic} missing or sparse in the recording: {topics}"
    # lockstep at 100 Hz from t = 0 to DURATION inclusive, and nothing lost on the way to the bag
    steps = round(float(DURATION) * 100) + 1
    assert topics["/towfish/pose"] == steps
    assert topics["/winch/setpoint"] >= steps


def test_graph_matches_batch_and_ignores_load(
    idle_run: tuple[subprocess.CompletedProcess[str], Path], tmp_path: Path, loaded_machine: None
) -> None:
    proc, record = idle_run
    assert proc.returncode == 0, proc.stderr[-3000:]
    idle = _area(record)
    loaded_proc = _launch(tmp_path / "loaded")
    assert loaded_proc.returncode == 0, loaded_proc.stderr[-3000:]
    loaded = _area(tmp_path / "loaded")
    batch = run_batch("preliminary", [METHOD], duration=float(DURATION), settle_s=float(SETTLE))
    reference = batch["runs"][0]["ellipse_area_m2"]
    why = f"idle run {_warnings(record)}\nloaded run {_warnings(tmp_path / 'loaded')}"
    assert loaded == pytest.approx(idle, rel=0.02), f"idle {idle:.5g} m^2, loaded {loaded:.5g} m^2\n{why}"
    # batch drives the tow_sim node's own SimLoop: the lockstep graph gives its result to
    # round-off (seen: 7e-12 relative), so anything beyond 1e-9 is a real difference
    assert idle == pytest.approx(reference, rel=1e-9), (
        f"graph {idle:.5g} m^2, batch {reference:.5g} m^2\n{why}")


def test_composed_graph_gives_the_same_result(
    idle_run: tuple[subprocess.CompletedProcess[str], Path], tmp_path: Path
) -> None:
    """--compose (imu_to_sheave and the compensator in one process) changes the transport of the
    sheave samples, not the answer: the same area to the last digit."""
    _proc, record = idle_run
    composed = _launch(tmp_path / "composed", "--compose")
    assert composed.returncode == 0, composed.stderr[-3000:]
    assert f"imu_to_sheave+{METHOD}" in composed.stderr
    assert _area(tmp_path / "composed") == pytest.approx(_area(record), rel=1e-12)


def _jumping_ship(path: Path, jump_m: float = 3.0, at_s: float = 2.7) -> Path:
    """A 10 s /ship/pose recording at 100 Hz of a ship at rest that heaves ``jump_m`` m between
    two samples at ``at_s`` s (a glitch of the recording): the tow point jumps with it."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_JAZZY)
    t = ts.types
    pose_type = t["geometry_msgs/msg/PoseStamped"]
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conn = writer.add_connection("/ship/pose", pose_type.__msgtype__, typestore=ts)
        for k in range(1001):
            ns = k * 10_000_000
            msg = pose_type(
                header=t["std_msgs/msg/Header"](
                    stamp=t["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9),
                    frame_id="seakeeping"),
                pose=t["geometry_msgs/msg/Pose"](
                    position=t["geometry_msgs/msg/Point"](x=0.0, y=0.0, z=jump_m if k >= at_s * 100 else 0.0),
                    orientation=t["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0)))
            writer.write(conn, ns, ts.serialize_cdr(msg, pose_type.__msgtype__))
    return path


def test_a_failing_node_stops_the_graph_and_is_named(tmp_path: Path) -> None:
    """A node that fails while the graph runs (a key a node refuses is refused before any node
    starts: tow_bringup.preflight, test_cli_bad_input). Here tow_sim's simulation blows up at
    2.7 s, where the recorded ship motion jumps 3 m (a glitch the preflight cannot see: it does
    not read the recording's poses). (It was an 800 m line on a 1200 kg drive, whose blow-up came
    from its 40 m links: the preflight now refuses that mesh as too coarse for the motion.)"""
    bag = _jumping_ship(tmp_path / "jump")
    cmd = [sys.executable, "-m", "tow_bringup.cli", "launch", "preliminary_winch", "--method", "none",
           "--duration", "5", "-p", "motion.type:=bag", "-p", f"motion.bag:={bag}"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=180, cwd=tmp_path)
    assert proc.returncode != 0
    assert "node tow_sim exited" in proc.stderr, proc.stderr[-2000:]
    assert "simulation stopped: node speed above 500 m/s" in proc.stderr, proc.stderr[-2000:]


def test_live_graph_follows_a_bag_played_as_the_ship(ros_domain: int, tmp_path: Path) -> None:
    """README's rehearsal: the bag stands in for the ship; the live graph (wall time, the
    environment's domain) turns it into setpoints at the ship's rate."""
    bag = Path(__file__).resolve().parents[2] / "bags" / "dsto_style_ship_motion"
    player = subprocess.Popen(
        [sys.executable, "-m", "tow_bringup.cli", "bag", "play", str(bag), "--restamp-now"],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=dict(os.environ),
    )
    try:
        record = tmp_path / "live"
        cmd = [sys.executable, "-m", "tow_bringup.cli", "launch", "flume_46cm", "--method",
               "simplified_sheave", "--live", "--duration", "6", "--record", str(record)]
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=180, env=dict(os.environ))
        assert proc.returncode == 0, proc.stderr[-3000:]
        assert f"on ROS_DOMAIN_ID {ros_domain}" in proc.stderr
        assert "ship data flowing through the graph after" in proc.stderr, proc.stderr[-3000:]
    finally:
        player.terminate()
        player.wait(timeout=10)
    from rosbags.highlevel import AnyReader

    stamps: dict[str, list[float]] = {}
    with AnyReader([record]) as reader:
        wanted = [c for c in reader.connections
                  if c.topic in ("/ship/pose", "/sheave/displacement", "/winch/setpoint")]
        for conn, _t, raw in reader.messages(connections=wanted):
            h = reader.deserialize(raw, conn.msgtype).header.stamp
            stamps.setdefault(conn.topic, []).append(h.sec + 1e-9 * h.nanosec)
    assert stamps.get("/sheave/displacement"), f"no displacement recorded: {list(stamps)}"
    # While the graph ran, every ship sample gave a displacement and a setpoint, at the ship's
    # 100 Hz (stale holds would come at 10 Hz). "Ran": from the first setpoint computed from a
    # displacement (it carries the displacement's stamp; DDS matches each pair of nodes in its own
    # time, seen 2 s apart on a loaded machine, and holds come before) to the last displacement.
    displaced = set(stamps["/sheave/displacement"])
    computed = [t for t in stamps.get("/winch/setpoint", []) if t in displaced]
    assert computed, "no setpoint computed from a displacement"
    first, last = min(computed), max(stamps["/sheave/displacement"])
    ship = [t for t in stamps["/ship/pose"] if first <= t <= last]
    assert len(ship) > 150, f"only {len(ship)} ship samples while the graph ran"
    for topic in ("/sheave/displacement", "/winch/setpoint"):
        got = [t for t in stamps[topic] if first <= t <= last]
        assert len(got) >= 0.95 * len(ship), f"{topic}: {len(got)} for {len(ship)} ship samples"
        assert float(np.median(np.diff(sorted(got)))) == pytest.approx(0.01, rel=0.05), topic


def test_live_graph_without_a_ship_says_what_it_waits_for(ros_domain: int, tmp_path: Path) -> None:
    """No ship publishes: the live graph comes up, says which streams are still empty and that
    the ship topic has no publisher, does not start its duration, and stops cleanly on Ctrl-C."""
    cmd = [sys.executable, "-m", "tow_bringup.cli", "launch", "flume_46cm", "--method",
           "simplified_sheave", "--live", "--duration", "1", "--record", str(tmp_path / "none")]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            env=dict(os.environ))
    lines: list[str] = []
    assert proc.stderr is not None
    reader = threading.Thread(target=lambda: lines.extend(iter(proc.stderr.readline, "")), daemon=True)
    reader.start()
    try:
        deadline = time.monotonic() + 90
        while time.monotonic() < deadline and proc.poll() is None:
            if any("waiting for ship data: nothing yet on" in line for line in lines):
                break
            time.sleep(0.2)
        assert proc.poll() is None, "".join(lines)  # --duration 1 has not started counting
        proc.send_signal(signal.SIGINT)
        try:  # each of the 4 nodes gets up to 5 s for SIGINT, 2 s for SIGTERM, 2 s for SIGKILL
            proc.wait(timeout=60)
        except subprocess.TimeoutExpired:
            pytest.fail("tow launch did not stop within 60 s of SIGINT:\n" + "".join(lines))
        reader.join(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
    text = "".join(lines)
    waited_for = "waiting for ship data: nothing yet on /winch/setpoint from a displacement, /ship/pose, "
    assert waited_for in text, text
    assert "(/ship/pose: no publisher on it yet" in text, text
    assert "flowing" not in text
    assert proc.returncode == 130, text[-2000:]
