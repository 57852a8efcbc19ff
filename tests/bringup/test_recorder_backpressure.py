"""A lockstep graph cannot outrun its recorder: a recorder held up holds tow_sim up (the bag has
every step, the area is batch's), and one that never comes back does not hang the graph.

The stall is injected in the recorder's write path (``TOW_RECORDER_STALL=AT_S,STALL_S``). Before
``/recorder/progress`` the simulation ran on while the recorder slept, its 1000-sample queues
overflowed and the bag lost 2 s of every topic (``-p recorder_lead:=0`` still shows it: 1201 of
the 1401 poses). Each graph leases its own ROS_DOMAIN_ID (tow_common.middleware.DomainLease).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tow_analysis.report import stamp_gaps
from tow_bringup.batch import run_batch
from tow_common.ros_cdr import header_stamp

DURATION = "14"  # 12 s of the run fall in the stall: more than the 1000-sample queues hold
SETTLE = "5"
METHOD = "rigorous_sheave"


def _launch(record: Path, stall: str, *extra: str) -> subprocess.CompletedProcess[str]:
    cmd = [sys.executable, "-m", "tow_bringup.cli", "launch", "preliminary", "--method", METHOD,
           "--duration", DURATION, "--record", str(record), *extra]
    env = dict(os.environ, TOW_RECORDER_STALL=stall)
    return subprocess.run(cmd, capture_output=True, text=True, timeout=400, env=env)


def _stamps(record: Path, topic: str) -> np.ndarray:
    from rosbags.rosbag2 import Reader

    with Reader(record) as reader:
        conns = [c for c in reader.connections if c.topic == topic]
        stamps = [header_stamp(raw) for _, _, raw in reader.messages(connections=conns)]
    return np.array([s + 1e-9 * ns for s, ns in stamps])


def test_a_stalled_recorder_holds_the_graph_and_loses_nothing(tmp_path: Path) -> None:
    record = tmp_path / "stalled"
    proc = _launch(record, "2,12")  # the recorder sleeps 12 s wall at t = 2 s
    assert proc.returncode == 0, proc.stderr[-3000:]
    steps = np.arange(round(float(DURATION) * 100) + 1) * 0.01
    for topic in ("/towfish/pose", "/ship/pose"):
        t = np.sort(_stamps(record, topic))
        assert stamp_gaps(t, 0.0) is None, f"{topic}: {stamp_gaps(t, 0.0)}"
        assert len(t) == len(steps) and np.allclose(t, steps, atol=1e-6), (
            f"{topic}: {len(t)} samples of {len(steps)} steps")
    assert "WARN tow_sim: recorder: waiting" in proc.stderr  # the launcher says what holds it up
    out = subprocess.run(
        [sys.executable, "-m", "tow_bringup.cli", "report", str(record), "--json", "--settle", SETTLE],
        capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    [run] = json.loads(out.stdout)["runs"]
    assert not run["problems"], run["problems"]
    batch = run_batch("preliminary", [METHOD], duration=float(DURATION), settle_s=float(SETTLE))
    # the lockstep graph gives batch's result to round-off (test_launch.py): waiting for the
    # recorder changes when a step is taken, never what it computes
    assert run["ellipse_area_m2"] == pytest.approx(batch["runs"][0]["ellipse_area_m2"], rel=1e-9)


def test_a_recorder_that_never_comes_back_does_not_hang_the_graph(tmp_path: Path) -> None:
    record = tmp_path / "hung"
    proc = _launch(record, "1,600", "-p", "recorder_timeout:=3")  # hung for good at t = 1 s
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "ERROR tow_sim: recorder: no progress from the recorder" in proc.stderr
    assert "stepping on without it" in proc.stderr
    log = (tmp_path / "hung_logs" / "tow_sim.log").read_text()
    assert "reached sim.duration" in log and "the recording may lose samples" in log
