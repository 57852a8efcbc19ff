"""Benchmark: what the recorder's callbacks and timer cost (what can stall it).

The recorder runs on one executor thread: its subscriptions (write the CDR bytes, read x, z of
``/towfish/pose``) and its 1 s timer (flush the MCAP chunk, the rolling 95 % ellipse, the
diagnostics) take turns, so a slow timer call holds every subscription up for as long as it lasts.
This prints, on the messages of a recording (``--bag``, default a 120 s synthetic run of the
docs/design.md topics at 100 Hz):

* the first :meth:`RollingEllipse.health` call after the node's ``warm_up`` in a process with an
  empty numba cache (``NUMBA_CACHE_DIR`` a new folder: a fresh checkout, as ``make demo`` makes
  it), and the kernels that call had to compile;
* :meth:`RollingEllipse.health` (the 95 % ellipse of the window) for windows of 5-300 s at 100 Hz;
* :meth:`BagWriter.write` per message and :meth:`BagWriter.flush` (one second's chunk: zstd,
  fsync, ``metadata.yaml``);
* the garbage collector's pauses while a minute of traffic is written.

Run: ``.venv/bin/python benchmarks/bench_recorder.py [--bag PATH]``.
"""

from __future__ import annotations

import argparse
import gc
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

COLD_SNIPPET = r"""
import time, numba
from tow_analysis import ellipse
from tow_analysis.recorder_node import warm_up
from tow_analysis.rolling_ellipse import RollingEllipse
import numpy as np
def kernels():
    return {n: len(f.signatures) for n, f in vars(ellipse).items()
            if isinstance(f, numba.core.registry.CPUDispatcher)}
t0 = time.perf_counter(); warm_up(); t1 = time.perf_counter()
before = kernels()
r = RollingEllipse(window_s=60.0)
for t, x, z in np.load(POINTS):
    r.add(t, x, z)
t2 = time.perf_counter(); h = r.health(); t3 = time.perf_counter(); r.health(); t4 = time.perf_counter()
after = kernels()
print(f"warm_up {t1 - t0:.2f} s; first health() {t3 - t2:.2f} s, second {1e3 * (t4 - t3):.1f} ms; "
      f"compiled in the first health(): {sorted(k for k in after if after[k] > before[k]) or 'none'}")
"""


def _messages(bag: Path) -> list[tuple[str, int, bytes]]:
    from rosbags.rosbag2 import Reader

    with Reader(bag) as reader:
        return [(c.topic, t, bytes(raw)) for c, t, raw in reader.messages()]


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--bag", type=Path, help="recording whose messages are written again")
    args = parser.parse_args()
    from tow_analysis.bag_conventions import RUN_INFO_TOPIC
    from tow_analysis.bag_writer import BagWriter
    from tow_analysis.recorder_node import warm_up
    from tow_analysis.rolling_ellipse import RollingEllipse, pose_xz_from_cdr

    with tempfile.TemporaryDirectory() as tmp:
        base = Path(tmp)
        bag = args.bag
        if bag is None:
            from tow_analysis.synthetic_recording import synthetic_run

            bag = base / "source"
            synthetic_run(bag, duration_s=120.0, rate_hz=100.0, method="none")
        msgs = [m for m in _messages(bag) if m[0] != RUN_INFO_TOPIC]
        poses = np.array([pose_xz_from_cdr(d) for topic, _, d in msgs if topic == "/towfish/pose"])
        span = poses[-1, 0] - poses[0, 0]
        print(f"source: {bag} ({len(msgs)} messages, {len(poses)} /towfish/pose over {span:.0f} s)")

        np.save(base / "points.npy", poses[:6000])
        env = dict(os.environ, NUMBA_CACHE_DIR=str(base / "numba_cache"))
        code = COLD_SNIPPET.replace("POINTS", repr(str(base / "points.npy")))
        out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
        print("empty numba cache:", out.stdout.strip() or out.stderr.strip()[-2000:])

        warm_up()
        print("RollingEllipse.health() (the 1 s timer's metric), 100 Hz poses:")
        for window in (5.0, 10.0, 30.0, 60.0, 120.0, 300.0):
            r = RollingEllipse(window_s=window)
            reps = np.concatenate([poses] * int(np.ceil(window / span + 1)))
            dt = np.median(np.diff(poses[:, 0]))
            for i, (_, x, z) in enumerate(reps[: int(window / dt) + 1]):
                r.add(i * dt, x, z)
            r.health()
            times = []
            for _ in range(5):
                t0 = time.perf_counter()
                r.health()
                times.append(time.perf_counter() - t0)
            print(f"  window {window:5.0f} s ({len(r):6d} points): median {1e3 * np.median(times):6.1f} ms, "
                  f"max {1e3 * max(times):6.1f} ms")

        topics = sorted({m[0] for m in msgs})
        writer = BagWriter(base / "copy", labels={"method": "none"})
        for topic in topics:
            writer.add_topic(topic, dict(_types(bag))[topic])
        pauses: list[float] = []
        started: list[float] = []

        def on_gc(phase: str, info: dict) -> None:
            if phase == "start":
                started.append(time.perf_counter())
            elif started:
                pauses.append(time.perf_counter() - started.pop())

        gc.callbacks.append(on_gc)
        write_s, flushes = 0.0, []
        first_ns = msgs[0][1]
        next_flush = first_ns + 1_000_000_000
        minute = [m for m in msgs if m[1] - first_ns < 60e9]
        for topic, t, data in minute:
            if t >= next_flush:
                t0 = time.perf_counter()
                writer.flush()
                flushes.append(time.perf_counter() - t0)
                next_flush += 1_000_000_000
            t0 = time.perf_counter()
            writer.write(topic, t, data)
            write_s += time.perf_counter() - t0
        writer.close()
        gc.callbacks.remove(on_gc)
        print(f"BagWriter.write: {1e6 * write_s / len(minute):.1f} us a message ({len(minute)} messages, "
              f"{len(minute) / 60:.0f} a second)")
        print(f"BagWriter.flush (one second's chunk, zstd, fsync, metadata.yaml): median "
              f"{1e3 * np.median(flushes):.1f} ms, max {1e3 * max(flushes):.1f} ms ({len(flushes)} flushes)")
        print(f"garbage collector during that minute: {len(pauses)} collections, "
              f"max {1e3 * max(pauses, default=0):.2f} ms, total {1e3 * sum(pauses):.1f} ms")
    return 0


def _types(bag: Path) -> list[tuple[str, str]]:
    from rosbags.rosbag2 import Reader

    with Reader(bag) as reader:
        return [(c.topic, c.msgtype) for c in reader.connections]


if __name__ == "__main__":
    sys.exit(main())
