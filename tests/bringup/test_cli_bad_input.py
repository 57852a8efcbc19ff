"""Every ``tow`` sub-command, given bad arguments or bad files, says what is wrong in one line and
exits non-zero: never a traceback, never an empty result written as if it were one."""

from __future__ import annotations

import signal
import subprocess
import sys
from pathlib import Path

import pytest

from tow_bringup.cli import main

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture
def bad_files(tmp_path: Path) -> dict[str, Path]:
    files = {
        "header_only.csv": b"x,z\n",
        "binary.csv": bytes(range(256)) * 4,
        "ragged.csv": b"x,z\n1,2\n3\n",
        "not_a_bag.mcap": b"this is not an MCAP file",
        "binary.yaml": b"\x89\xfe\x00\x01" * 50,
        "list.yaml": b"- 1\n- 2\n",
        "not_yaml.yaml": b"a: [1, 2\n",
        "truncated.mcap": b"\x89MCAP0\r\n" + b"\x00" * 40,
    }
    out = {}
    for name, data in files.items():
        (tmp_path / name).write_bytes(data)
        out[name] = tmp_path / name
    (tmp_path / "empty_dir").mkdir()
    out["empty_dir"] = tmp_path / "empty_dir"
    out["missing"] = tmp_path / "missing"
    return out


CASES = [
    ("ellipse", ["header_only.csv"]),
    ("ellipse", ["binary.csv"]),
    ("ellipse", ["ragged.csv"]),
    ("ellipse", ["not_a_bag.mcap"]),
    ("ellipse", ["truncated.mcap"]),
    ("ellipse", ["empty_dir"]),
    ("ellipse", ["missing"]),
    ("ellipse", ["header_only.csv", "--coverage", "0"]),
    ("bag", ["info", "not_a_bag.mcap"]),
    ("bag", ["info", "empty_dir"]),
    ("bag", ["info", "missing"]),
    ("bag", ["play", "missing"]),
    ("bag", ["play", "not_a_bag.mcap"]),
    ("bag", ["repair", "not_a_bag.mcap", "-o", "repaired"]),
    ("bag", ["nosuch"]),
    ("report", ["missing"]),
    ("report", ["not_a_bag.mcap"]),
    ("report", ["empty_dir"]),
    ("batch", ["binary.yaml"]),
    ("batch", ["list.yaml"]),
    ("batch", ["not_yaml.yaml"]),
    ("batch", ["header_only.csv"]),
    ("batch", ["missing"]),
    ("batch", ["preliminary", "--duration", "abc"]),
    ("batch", ["preliminary", "--duration", "nan"]),
    ("batch", ["preliminary", "--coverage", "2", "--duration", "1"]),
    ("batch", ["preliminary", "--method", "sideways"]),
    ("launch", ["binary.yaml"]),
    ("launch", ["missing"]),
    ("launch", ["preliminary", "--method", "sideways"]),
    ("node", ["nosuch"]),
    ("nosuch", []),
]


@pytest.mark.parametrize(("command", "args"), CASES, ids=[f"{c}-{'-'.join(a)}" for c, a in CASES])
def test_bad_input_is_one_clear_line(command: str, args: list[str], bad_files: dict[str, Path],
                                     tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                     monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    argv = [command, *(str(bad_files.get(a, a)) for a in args)]
    try:
        rc = main(argv)
    except SystemExit as exc:  # argparse's usage errors
        rc = exc.code if isinstance(exc.code, int) else 2
    err = capsys.readouterr().err
    assert rc not in (0, None), f"tow {' '.join(argv)} succeeded on bad input"
    assert "Traceback" not in err
    lines = [line for line in err.strip().splitlines() if line.strip()]
    assert lines, "no message"
    assert lines[0].startswith(("tow", "usage:")), lines[0]
    assert "error" in err or lines[0].startswith("tow")
    assert not (tmp_path / "report" / "report.md").exists(), "an empty report was written"


def test_a_closed_pipe_is_a_quiet_exit() -> None:
    """``tow bag info --json | head -1``: the reader goes away early."""
    proc = subprocess.run(
        f"{sys.executable} -m tow_bringup.cli bag info bags/dsto_style_ship_motion --json | head -1",
        shell=True, cwd=REPO, capture_output=True, text=True, timeout=120,
    )
    assert proc.stdout.strip() == "{"
    assert "Traceback" not in proc.stderr and "BrokenPipe" not in proc.stderr, proc.stderr


#: A key only one node of the graph reads (ship_motion, its IMU model, the compensator, the drive),
#: with the message its core gives, and whether a live graph (no simulator) starts that node.
NODE_KEYS = [
    ("motion.type:=bogus", "motion.type: must be one of", False),
    ("imu.gyro_noise:=-1", "imu.gyro_noise: must not be negative", False),
    ("compensator.angle_estimator:=nope", "compensator.angle_estimator: must be one of", True),
    ("winch.drive.kp:=-3", "winch.drive.kp: must not be negative", True),
    ("winch.drive.kp:=500", "winch.drive.kp: 500 1/s makes the winch's position loop unstable", True),
]


@pytest.mark.parametrize(("override", "message", "live"), NODE_KEYS, ids=[k for k, _, _ in NODE_KEYS])
def test_launch_refuses_a_key_a_node_would_refuse_before_any_node_starts(
        override: str, message: str, live: bool, ros_domain: int) -> None:
    """As tow batch does: one line naming the override (`-p`) and the key, no node started
    (tow_bringup.preflight)."""
    args = [sys.executable, "-m", "tow_bringup.cli", "launch", "preliminary_winch", "--method",
            "rigorous_sheave", "--duration", "2", "-p", override] + (["--live"] if live else [])
    done = subprocess.run(args, capture_output=True, text=True, timeout=120, cwd=REPO)
    assert done.returncode == 1
    lines = [line for line in done.stderr.splitlines() if line.strip()]
    assert lines == [lines[0]] and lines[0].startswith(f"tow launch: -p: {message}"), done.stderr


@pytest.mark.ros
def test_a_compensator_node_alone_refuses_nominal_angle_auto(ros_domain: int) -> None:
    """auto needs the settled tow, which only the bring-up solves: one line naming the key."""
    done = subprocess.run(
        [sys.executable, "-m", "tow_bringup.cli", "node", "simplified_sheave", "--ros-args",
         "-p", "scenario:=deep_tow", "-p", "compensator.nominal_tow_angle_deg:=auto"],
        capture_output=True, text=True, timeout=60)
    assert done.returncode == 2
    lines = [line for line in done.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "compensator.nominal_tow_angle_deg: auto is the settled top angle" in lines[0]


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_tow_batch_interrupted_says_so_in_one_line_and_exits_130(sig: signal.Signals) -> None:
    """Ctrl-C (or SIGTERM) in a long `tow batch`: `tow: interrupted`, status 130, no traceback
    (it was KeyboardInterrupt's traceback from inside the simulator, and death by SIGINT)."""
    proc = subprocess.Popen([sys.executable, "-m", "tow_bringup.cli", "batch", "preliminary",
                             "--method", "all", "--duration", "600"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert proc.stderr is not None
    line = ""
    while "%" not in line and proc.poll() is None:  # the first progress line: the run has started
        line = proc.stderr.readline()
    assert "%" in line, line
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err[-2000:]
    assert "Traceback" not in err
    assert err.strip().splitlines()[-1] == "tow: interrupted"


@pytest.mark.parametrize("command", ["batch", "launch"])
def test_a_run_longer_than_the_recorded_motion_is_refused(command: str, tmp_path: Path,
                                                          capsys: pytest.CaptureFixture[str]) -> None:
    """The 120 s recording of bags/dsto_style_ship_motion drives at most 120 s: past its end the
    ship would stand still (batch) or the player stop (launch), and the metric measure that."""
    bag = REPO / "bags" / "dsto_style_ship_motion"
    rc = main([command, "preliminary", "--method", "none", "--duration", "300",
               "-p", "motion.type:=bag", "-p", f"motion.bag:={bag}",
               *(["--record", str(tmp_path / "r")] if command == "launch" else [])])
    lines = capsys.readouterr().err.strip().splitlines()
    assert rc != 0 and len(lines) == 1, lines
    assert "--duration: 300 s is longer than the ship motion recorded" in lines[0]
    assert "run at most 120.000 s" in lines[0]
    assert not (tmp_path / "r").exists()  # nothing started
