"""Benchmark: peak resident memory of ``tow bag play`` (and ``tow bag info``) against bag length.

Writes a synthetic ship-motion recording like the project's own (``scripts/make_sample_bags.py``):
``/ship/pose`` (``geometry_msgs/PoseStamped``, frame ``seakeeping``, stamps in simulated time from
0) and ``/ship/imu`` (``sensor_msgs/Imu``, frame ``base_link``) at 100 Hz, a 1.5 m, 9 s heave with
a little pitch and roll, log times on a wall-clock epoch; once as MCAP (this project's writer,
zstd chunks of one second, as ``tow bag record`` writes) and once as SQLite3 (``ros2 bag record``'s default
storage, written with rosbags). Generation is not timed.

Each measurement is one fresh process, ``tow bag play BAG --rate R`` (R high, so an hour plays
in seconds) in a ROS_DOMAIN_ID leased for it (:class:`tow_common.middleware.DomainLease`,
host-only DDS), and its peak resident memory is the child's ``ru_maxrss`` from ``os.wait4``.
``--compare SRC`` also runs the same commands with ``PYTHONPATH=SRC`` (e.g. the ``src`` of a
checkout before the streaming player) and prints both side by side. ``--info`` adds
``tow bag info`` on the same bags, ``--report`` ``tow report -o DIR --json --settle 10`` on a
synthetic run of the docs/design.md topics (``synthetic_run``: 7 topics at 100 Hz, ``/diagnostics``
at 1 Hz) of each length, ``--no-play`` leaves ``tow bag play`` out (and the ship bags unwritten).
With ``--compare`` the report's ``results.json`` and ``report.md`` of before and after are also
compared byte for byte (``same output`` in the table).

Run: ``.venv/bin/python benchmarks/bench_bag_play.py [--minutes 10 60] [--rate 2000]
[--compare /path/to/old/src] [--info] [--report] [--no-play] [--keep DIR]``.
"""

from __future__ import annotations

import argparse
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

RATE_HZ = 100.0
#: Log time of the first message, ns (a wall-clock epoch, as a recorder on wall time writes).
EPOCH_NS = 1_797_000_000_000_000_000
HERE_SRC = Path(__file__).resolve().parents[1] / "src"


def _messages(minutes: float):
    """(log ns, topic, type, CDR bytes) of the ship-motion recording, in time order."""
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_JAZZY)
    T = ts.types
    Time, Header = T["builtin_interfaces/msg/Time"], T["std_msgs/msg/Header"]
    Point, Quat, Vec3 = T["geometry_msgs/msg/Point"], T["geometry_msgs/msg/Quaternion"], \
        T["geometry_msgs/msg/Vector3"]
    Pose, PoseStamped, Imu = T["geometry_msgs/msg/Pose"], T["geometry_msgs/msg/PoseStamped"], \
        T["sensor_msgs/msg/Imu"]
    n = round(minutes * 60.0 * RATE_HZ)
    w = 2.0 * math.pi / 9.0
    zeros = np.zeros(9)
    for k in range(n):
        t = k / RATE_HZ
        ns = round(t * 1e9)
        stamp = Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)
        roll, pitch = 0.05 * math.sin(0.8 * w * t), 0.03 * math.sin(w * t + 0.4)
        q = Quat(x=math.sin(roll / 2) * math.cos(pitch / 2), y=math.cos(roll / 2) * math.sin(pitch / 2),
                 z=-math.sin(roll / 2) * math.sin(pitch / 2), w=math.cos(roll / 2) * math.cos(pitch / 2))
        pose = PoseStamped(header=Header(stamp=stamp, frame_id="seakeeping"),
                           pose=Pose(position=Point(x=3.0 * t, y=0.0, z=0.75 * math.sin(w * t)),
                                     orientation=q))
        imu = Imu(header=Header(stamp=stamp, frame_id="base_link"), orientation=q,
                  orientation_covariance=zeros, angular_velocity=Vec3(x=0.0, y=0.0, z=0.0),
                  angular_velocity_covariance=zeros,
                  linear_acceleration=Vec3(x=0.0, y=0.0, z=9.81 - 0.75 * w * w * math.sin(w * t)),
                  linear_acceleration_covariance=zeros)
        log = EPOCH_NS + ns
        pose_type, imu_type = PoseStamped.__msgtype__, Imu.__msgtype__
        yield log, "/ship/pose", pose_type, bytes(ts.serialize_cdr(pose, pose_type))
        yield log, "/ship/imu", imu_type, bytes(ts.serialize_cdr(imu, imu_type))


def write_mcap(path: Path, minutes: float) -> Path:
    """The recording as this project's recorder writes it (MCAP, zstd chunks, one chunk a second
    of recording: the recorder closes its chunk every ``flush_period_s``, 1 s)."""
    from tow_analysis.bag_writer import BagWriter

    with BagWriter(path) as bag:
        bag.add_topic("/ship/pose", "geometry_msgs/msg/PoseStamped")
        bag.add_topic("/ship/imu", "sensor_msgs/msg/Imu")
        for k, (log, topic, _type, data) in enumerate(_messages(minutes)):
            bag.write(topic, log, data)
            if k % round(2 * RATE_HZ) == 2 * RATE_HZ - 1:
                bag.flush()
    return path


def write_sqlite(path: Path, minutes: float) -> Path:
    """The recording as ``ros2 bag record`` writes it by default (SQLite3)."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_JAZZY)
    with Writer(path, version=9, storage_plugin=StoragePlugin.SQLITE3) as writer:
        conns = {"/ship/pose": writer.add_connection("/ship/pose", "geometry_msgs/msg/PoseStamped",
                                                     typestore=ts),
                 "/ship/imu": writer.add_connection("/ship/imu", "sensor_msgs/msg/Imu", typestore=ts)}
        for log, topic, _type, data in _messages(minutes):
            writer.write(conns[topic], log, data)
    return path


def measure(cmd: list[str], src: Path, domain: int) -> tuple[float, float, int, str]:
    """(peak RSS MB, wall s, exit status, last stderr line) of ``cmd`` run with ``src`` first on
    PYTHONPATH, in ``domain``."""
    from tow_common.middleware import apply_host_only

    env = apply_host_only(dict(os.environ))
    env["ROS_DOMAIN_ID"] = str(domain)
    env["PYTHONPATH"] = str(src)
    with tempfile.TemporaryFile("w+") as err:
        t0 = time.perf_counter()
        proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=err)
        _pid, status, usage = os.wait4(proc.pid, 0)
        wall = time.perf_counter() - t0
        proc.returncode = os.waitstatus_to_exitcode(status)
        err.seek(0)
        lines = [line.strip() for line in err.read().splitlines() if line.strip()]
    return usage.ru_maxrss / 1024.0, wall, proc.returncode, lines[-1] if lines else ""


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, nargs="+", default=[10.0, 60.0],
                        help="bag lengths, min (default 10 60)")
    parser.add_argument("--rate", type=float, default=2000.0, help="tow bag play --rate (default 2000)")
    parser.add_argument("--compare", type=Path, metavar="SRC",
                        help="also run with PYTHONPATH=SRC (the code before), side by side")
    parser.add_argument("--info", action="store_true", help="also measure tow bag info")
    parser.add_argument("--report", action="store_true",
                        help="also measure tow report on a synthetic run of the longest length")
    parser.add_argument("--no-play", action="store_true", help="do not measure tow bag play")
    parser.add_argument("--keep", type=Path, help="keep (and reuse) the bags in this folder")
    args = parser.parse_args()
    from tow_common.middleware import DomainLease

    srcs = {"after": HERE_SRC}
    if args.compare is not None:
        srcs = {"before": args.compare.resolve(), "after": HERE_SRC}
    tow = [sys.executable, "-m", "tow_bringup.cli"]
    rows: list[tuple[str, str, float, str, dict[str, tuple[float, float, int, str]]]] = []
    with tempfile.TemporaryDirectory() as tmp, DomainLease() as lease:
        base = args.keep or Path(tmp)
        base.mkdir(parents=True, exist_ok=True)
        for minutes in args.minutes if not args.no_play or args.info else []:
            for storage, write in (("mcap", write_mcap), ("sqlite3", write_sqlite)):
                bag = base / f"ship_{minutes:g}min_{storage}"
                if not bag.exists():
                    t0 = time.perf_counter()
                    write(bag, minutes)
                    size = sum(f.stat().st_size for f in bag.iterdir()) / 1e6
                    print(f"wrote {bag} ({size:.1f} MB) in {time.perf_counter() - t0:.0f} s", flush=True)
                cmds = [] if args.no_play else [
                    ("bag play", [*tow, "bag", "play", str(bag), "--rate", f"{args.rate:g}"])]
                if args.info:
                    cmds.append(("bag info", [*tow, "bag", "info", str(bag)]))
                for what, cmd in cmds:
                    got = {label: measure(cmd, src, lease.domain) for label, src in srcs.items()}
                    rows.append((what, storage, minutes, str(bag), got))
                    print("  " + what, storage, f"{minutes:g} min:",
                          ", ".join(f"{k} {v[0]:.0f} MB in {v[1]:.1f} s (exit {v[2]})"
                                    for k, v in got.items()), flush=True)
        same_output: dict[float, bool] = {}
        for minutes in args.minutes if args.report else []:
            from tow_analysis.synthetic_recording import synthetic_run

            run = base / f"run_{minutes:g}min"
            if not run.exists():
                t0 = time.perf_counter()
                synthetic_run(run, duration_s=60.0 * minutes, rate_hz=RATE_HZ, method="none")
                print(f"wrote {run} in {time.perf_counter() - t0:.0f} s", flush=True)
            got = {}
            for label, src in srcs.items():
                out = base / f"report_{minutes:g}min_{label}"
                cmd = [*tow, "report", str(run), "-o", str(out), "--json", "--settle", "10"]
                got[label] = measure(cmd, src, lease.domain)
            if len(srcs) > 1:
                same_output[minutes] = all(
                    len({(base / f"report_{minutes:g}min_{label}" / name).read_bytes()
                         for label in srcs}) == 1 for name in ("results.json", "report.md"))
            rows.append(("report", "mcap", minutes, str(run), got))
            print("  report mcap", f"{minutes:g} min:",
                  ", ".join(f"{k} {v[0]:.0f} MB in {v[1]:.1f} s (exit {v[2]})"
                            for k, v in got.items()), flush=True)
    labels = list(srcs)
    print()
    print(f"{'command':<10} {'storage':<8} {'min':>5} " + " ".join(
        f"{label + ' MB':>10} {label + ' s':>9}" for label in labels) + "  exit")
    for what, storage, minutes, _bag, got in rows:
        same = ""
        if what == "report" and minutes in same_output:
            same = "  same output" if same_output[minutes] else "  OUTPUT DIFFERS"
        print(f"{what:<10} {storage:<8} {minutes:5g} " + " ".join(
            f"{got[label][0]:10.0f} {got[label][1]:9.1f}" for label in labels)
            + "  " + "/".join(str(got[label][2]) for label in labels) + same)
    failed = [(r[0], r[1], r[2], label, r[4][label][3]) for r in rows for label in labels
              if r[4][label][2] != 0]
    for what, storage, minutes, label, last in failed:
        print(f"{label}: {what} {storage} {minutes:g} min failed: {last}")
    return 1 if failed or not all(same_output.values()) else 0


if __name__ == "__main__":
    raise SystemExit(main())
