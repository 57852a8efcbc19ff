"""Throughput of ``tow sweep`` on the embedded Dask cluster, and what a cell costs beyond the model.

In one run:

1. **Cells per minute with 1 and 2 workers.** The same cells (the shipped ``preliminary``
   scenario, 60 s simulated each, every method at ``--speeds`` tow speeds) on an embedded
   LocalCluster (127.0.0.1) of 1, then 2 worker processes. The clock runs from the submission of
   the cells to the last result, after the workers have joined and warmed up (imports, numba
   kernels: the :class:`tow_bringup.sweep.WarmUp` plugin), so it is the steady throughput of warm
   workers; the cluster's own start is printed beside it.
   Each cell's CPU time on its worker is also taken, so the script prints the share of a core
   each worker got and the throughput it would have with a free core per worker.
2. **Per-cell overhead** against a bare loop: the wall time of a warm cell (``run_cell``, end to
   end: scenario load with overrides, static solve, ship motion, imu_to_sheave, compensator, winch,
   SimLoop, metric) against ``TowModel.step`` alone over a precomputed sheave track of the same
   60 s, both in this process, fastest of ``--repeat``; and the real-time factor of the cells as
   the workers timed them (median).

Other jobs share this 2-core machine, so the figures are noisy: the load average is printed before
and after each measurement, and only what was measured is claimed.

    .venv/bin/python benchmarks/bench_sweep.py [--speeds 4] [--repeat 3]
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from tow_bringup.sweep import WarmUp, connect, run_cell, run_cell_on_worker, warm_up
from tow_common.methods import METHODS
from tow_common.scenario import load_scenario
from tow_common.sheave_kinematics import sheave_displacement, sheave_velocity
from tow_sim.ship_motion import ShipMotion
from tow_sim.tow_model import TowModel

DURATION = 60.0
SETTLE = 10.0


def _load() -> str:
    one, five, _ = os.getloadavg()
    return f"load average {one:.2f} (1 min), {five:.2f} (5 min) on {os.cpu_count()} cores"


def cells(speeds: int) -> list[tuple[dict, str]]:
    values = np.round(np.linspace(2.7, 3.3, speeds), 3).tolist() if speeds > 1 else [3.0]
    return [({"flow.speed": v}, m) for v in values for m in METHODS]


def cpu_timed_cell(cell: Callable[..., dict], *args: object) -> dict:
    """``cell(*args)`` (``run_cell_on_worker`` on a worker, as ``tow sweep`` submits it;
    ``run_cell`` in this process) with the CPU seconds of the thread that ran it (``cpu_s``):
    what the cell cost whatever share of a core the worker got."""
    cpu = time.thread_time()
    out = cell(*args)
    return {**out, "cpu_s": time.thread_time() - cpu}


def cluster_run(workers: int, todo: list[tuple[dict, str]]) -> dict[str, Any]:
    """Start a cluster, warm it, time the cells; figures of that run."""
    t0 = time.perf_counter()
    with connect(workers) as client:
        client.register_plugin(WarmUp())
        client.wait_for_workers(workers)
        started = time.perf_counter() - t0
        load_before = os.getloadavg()[0]
        t1 = time.perf_counter()
        futures = [client.submit(cpu_timed_cell, run_cell_on_worker, "preliminary", params, method,
                                 DURATION, SETTLE, 0.95,
                                 pure=False) for params, method in todo]
        outcomes = client.gather(futures)
        span = time.perf_counter() - t1
    bad = [o["error"] for o in outcomes if o["status"] != "ok"]
    if bad:
        raise SystemExit(f"a cell failed: {bad[0]}")
    walls = [o["wall_s"] for o in outcomes]
    by_method: dict[str, list[float]] = {}
    for (_, method), o in zip(todo, outcomes, strict=True):
        by_method.setdefault(method, []).append(o["wall_s"])
    return {"workers": workers, "start_s": started, "span_s": span, "cells": len(todo),
            "by_method": by_method,
            "per_min": 60.0 * len(todo) / span, "median_cell_s": statistics.median(walls),
            "dask_s": span * workers / len(todo) - statistics.mean(walls),
            "cpu_share": sum(o["cpu_s"] for o in outcomes) / (span * workers),
            "cpu_per_min": 60.0 * workers / statistics.mean(o["cpu_s"] for o in outcomes),
            "load_before": load_before, "load_after": os.getloadavg()[0]}


def bare_loop(repeat: int) -> tuple[float, float]:
    """Fastest wall and CPU time of TowModel.step alone over the 60 s preliminary sheave track."""
    p = load_scenario("preliminary").all_params()
    period = 0.01
    times = period * np.arange(0, round(DURATION / period) + 1)
    off = np.array(p["sheave.offset"], dtype=float)
    traj = ShipMotion.from_params(p).trajectory(times)
    pos = np.empty((times.size, 3))
    vel = np.empty((times.size, 3))
    for i in range(times.size):
        s = traj.state(i)
        pos[i] = off + sheave_displacement(s.position, s.attitude, off)
        vel[i] = sheave_velocity(s.velocity, s.attitude, s.angular_velocity, off)
    best, best_cpu = float("inf"), float("inf")
    for _ in range(repeat):
        model = TowModel.from_params(p)
        start, cpu = time.perf_counter(), time.thread_time()
        for i in range(1, times.size):
            model.step(times[i], pos[i], vel[i], 0.0, 0.0)
        best = min(best, time.perf_counter() - start)
        best_cpu = min(best_cpu, time.thread_time() - cpu)
    return best, best_cpu


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--speeds", type=int, default=4, help="tow speeds; cells = speeds x 5 methods")
    ap.add_argument("--repeat", type=int, default=3, help="repeats of the in-process timings")
    args = ap.parse_args()
    todo = cells(args.speeds)
    print(f"bench_sweep: {len(todo)} cells of preliminary, {DURATION:.0f} s simulated each, "
          f"every method; {_load()}")
    print("  (other jobs share this machine: throughput figures are noisy, read them with the load)")
    runs = []
    for workers in (1, 2):
        r = cluster_run(workers, todo)
        runs.append(r)
        print(f"  {workers} worker(s): {r['per_min']:6.1f} cells/min ({r['cells']} cells in "
              f"{r['span_s']:.2f} s; median cell {r['median_cell_s']:.3f} s on the worker = "
              f"{DURATION / r['median_cell_s']:.0f}x real time); cluster start + warm-up "
              f"{r['start_s']:.1f} s; load {r['load_before']:.2f} -> {r['load_after']:.2f}")
        print("    a cell on a warm worker, by method (fastest / median of the tow speeds): " + "; ".join(
            f"{m} {min(w):.3f} / {statistics.median(w):.3f} s = {DURATION / min(w):.0f}x / "
            f"{DURATION / statistics.median(w):.0f}x" for m, w in r["by_method"].items()))
        print(f"    Dask's own cost per cell (worker-seconds per cell minus the cells' mean wall): "
              f"{1e3 * r['dask_s']:.0f} ms; each worker got {100 * r['cpu_share']:.0f}% of a core "
              f"(CPU / wall); at a full core each: {r['cpu_per_min']:.1f} cells/min")
    speedup = runs[1]["per_min"] / runs[0]["per_min"]
    print(f"  2 workers / 1 worker throughput: {speedup:.2f}x (target >= 1.7x: "
          f"{'met' if speedup >= 1.7 else 'NOT met'} in this run; by CPU time per cell, i.e. with "
          f"a free core per worker: {runs[1]['cpu_per_min'] / runs[0]['cpu_per_min']:.2f}x)")

    warm_up()
    cell_walls, cell_cpus = [], []
    for _ in range(args.repeat):
        out = cpu_timed_cell(run_cell, "preliminary", {}, "none", DURATION, SETTLE, 0.95)
        cell_walls.append(out["wall_s"])
        cell_cpus.append(out["cpu_s"])
    cell = min(cell_walls)
    bare, bare_cpu = bare_loop(args.repeat)
    print(f"in this process (warm), fastest of {args.repeat}; {_load()}")
    print(f"  bare TowModel stepping loop, 60 s: {bare:.3f} s ({DURATION / bare:.0f}x real time; "
          f"CPU {bare_cpu:.3f} s)")
    print(f"  one cell end to end (method none), 60 s: {cell:.3f} s ({DURATION / cell:.0f}x real time; "
          f"target >= 100x: {'met' if DURATION / cell >= 100 else 'NOT met'}; CPU {min(cell_cpus):.3f} s "
          f"= {DURATION / min(cell_cpus):.0f}x)")
    print(f"  per-cell overhead over the bare loop: {cell - bare:.3f} s ({100 * (cell / bare - 1):.0f}%: "
          "scenario load, static solve, ship motion, imu_to_sheave, compensator, winch, SimLoop, metric)")
    for method in ("rigorous_sheave",):
        walls = [run_cell("preliminary", {}, method, DURATION, SETTLE, 0.95)["wall_s"]
                 for _ in range(args.repeat)]
        print(f"  one cell end to end ({method}), 60 s: {min(walls):.3f} s "
              f"({DURATION / min(walls):.0f}x real time)")
    print(f"done; {_load()}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
