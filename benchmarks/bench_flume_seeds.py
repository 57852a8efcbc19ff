"""Benchmark: the flume sheave laws against the stationary-tow-point floor over turbulence seeds
(issue 11: "flume_46cm: Rigorous Sheave within 1.15x of flume_stationary").

``flume_46cm`` is turbulent: one seed's ellipse area scatters by 12-18% of the mean, more than
the differences between controllers (docs/results.md, "Seed spread"). So every cell is run for
``sim.seed`` 0 .. N-1 and the figure of merit is the **pooled ratio** sum(area) / sum(floor) over
the seeds, each seed's area against the floor of the same seed (``flume_stationary``: the same
tow and turbulence, the tow point still), printed with the per-seed ratios' mean, standard
deviation and range. ``flume_13cm`` (no turbulence, deterministic) is run once, against its own
still tow point (``-p motion.type:=stationary``).

Controllers, all on the scenario's Table 3 DC motor with winch dynamics on (``-p`` overrides):

* ``paper``: the paper's PD (``winch.feedforward: none``) and the measured angle, as shipped;
* ``FF``: + velocity and acceleration feed-forward (``winch.feedforward: velocity_acceleration``);
* ``FF+T``: + the line-tension torque feed-forward (``winch.tension_feedforward: true``);
* ``ideal``: ``winch.model: ideal`` (the payout is the setpoint), for reference.

Two floors per seed: the shipped one (``flume_stationary`` as it is, the paper's PD holding the
drum at payout 0) and the floor held by the same controller as the row (``flume_stationary`` with
the row's ``-p`` keys): the drum's give under the turbulent tension moves the floor too.

Laws: Simplified Sheave, Rigorous Sheave on the measured angle and on the ``shift`` estimate
(``compensator.angle_estimator: shift``, docs/compensation-laws.md). Also printed: the RMS of
payout minus setpoint after the settle (how far the drum gives), per controller.

Run: ``.venv/bin/python benchmarks/bench_flume_seeds.py [--seeds 10] [--duration 100] [--workers 2]``.
"""

from __future__ import annotations

import argparse
import multiprocessing
import statistics
import sys
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from tow_bringup.batch import simulate, summarise
from tow_common.scenario import load_scenario, parse_overrides

SETTLE = 10.0  # s excluded from the metric
CONTROLLERS: dict[str, list[str]] = {
    "paper": ["winch.feedforward:=none"],
    "FF": ["winch.feedforward:=velocity_acceleration"],
    "FF+T": ["winch.feedforward:=velocity_acceleration", "winch.tension_feedforward:=true"],
    "ideal": ["winch.model:=ideal"],
}
LAWS: dict[str, tuple[str, list[str]]] = {
    "simplified": ("simplified_sheave", []),
    "rigorous (measured)": ("rigorous_sheave", ["compensator.angle_estimator:=measured"]),
    "rigorous (shift)": ("rigorous_sheave", ["compensator.angle_estimator:=shift"]),
}
Cell = tuple[str, str, str, list[str]]  # (scenario, label, method, -p items)


def cells(seeds: int) -> list[Cell]:
    out: list[Cell] = []
    for seed in range(seeds):
        sd = [f"sim.seed:={seed}"]
        out.append(("flume_stationary", f"46|{seed}|floor", "none", sd))
        for ctrl, c_items in CONTROLLERS.items():
            if ctrl != "paper":  # (the paper's floor is the shipped one)
                out.append(("flume_stationary", f"46|{seed}|{ctrl}|floor", "none", sd + c_items))
            for law, (method, l_items) in LAWS.items():
                out.append(("flume_46cm", f"46|{seed}|{ctrl}|{law}", method, sd + c_items + l_items))
    out.append(("flume_13cm", "13|0|floor", "none", ["motion.type:=stationary"]))
    for ctrl, c_items in CONTROLLERS.items():
        for law, (method, l_items) in LAWS.items():
            out.append(("flume_13cm", f"13|0|{ctrl}|{law}", method, c_items + l_items))
    return out


def run_cell(cell: Cell, duration: float) -> dict[str, Any]:
    scenario, label, method, items = cell
    start = time.perf_counter()
    steady, trace = simulate(load_scenario(scenario, parse_overrides(items)), method, duration)
    run = summarise(method, trace, steady, settle_s=SETTLE, coverage=0.95, wall_s=0.0)
    a = trace.arrays()
    late = a["t"] >= SETTLE
    track = float(np.sqrt(np.mean((a["payout"][late] - a["setpoint"][late]) ** 2)))
    return {"label": label, "area_cm2": 1e4 * float(run["ellipse_area_m2"]), "track_mm": 1e3 * track,
            "wall_s": time.perf_counter() - start}


def _worker(args: tuple[Cell, float]) -> dict[str, Any]:
    return run_cell(*args)


def report(results: Sequence[dict[str, Any]], seeds: int) -> str:
    by = {r["label"]: r for r in results}
    lines = [f"### flume_46cm over sim.seed 0-{seeds - 1} ({seeds} seeds), area / flume_stationary", "",
             "| controller | law | pooled ratio | per-seed ratio mean +- std (range) | <= simplified "
             "(seeds) | drum - setpoint RMS mm | pooled ratio, floor of the same controller |",
             "|---|---|---|---|---|---|---|"]
    floor = [by[f"46|{s}|floor"]["area_cm2"] for s in range(seeds)]
    own_floor = {ctrl: sum(by[f"46|{s}|floor" if ctrl == "paper" else f"46|{s}|{ctrl}|floor"]["area_cm2"]
                           for s in range(seeds)) for ctrl in CONTROLLERS}
    for ctrl in CONTROLLERS:
        simp = [by[f"46|{s}|{ctrl}|simplified"]["area_cm2"] for s in range(seeds)]
        for law in LAWS:
            area = [by[f"46|{s}|{ctrl}|{law}"]["area_cm2"] for s in range(seeds)]
            ratio = [a / f for a, f in zip(area, floor, strict=True)]
            spread = statistics.stdev(ratio) if seeds > 1 else 0.0
            won = sum(a <= b for a, b in zip(area, simp, strict=True))
            wins = "-" if law == "simplified" else f"{won}/{seeds}"
            track = statistics.mean(by[f"46|{s}|{ctrl}|{law}"]["track_mm"] for s in range(seeds))
            lines.append(f"| {ctrl} | {law} | {sum(area) / sum(floor):.3f} | {statistics.mean(ratio):.3f} +- "
                         f"{spread:.3f} ({min(ratio):.3f}-{max(ratio):.3f}) | {wins} | {track:.3f} | "
                         f"{sum(area) / own_floor[ctrl]:.3f} |")
    lines += ["", "Floor summed over the seeds, by the controller holding the drum: "
              + ", ".join(f"{ctrl} {total:.4g} cm^2" for ctrl, total in own_floor.items())]
    f13 = by["13|0|floor"]["area_cm2"]
    lines += ["", f"### flume_13cm (no turbulence), floor {f13:.4g} cm^2", "",
              "| controller | law | area cm^2 | / floor | <= simplified | drum - setpoint RMS mm |",
              "|---|---|---|---|---|---|"]
    for ctrl in CONTROLLERS:
        simp = by[f"13|0|{ctrl}|simplified"]["area_cm2"]
        for law in LAWS:
            r = by[f"13|0|{ctrl}|{law}"]
            ok = "-" if law == "simplified" else ("yes" if r["area_cm2"] <= simp else "**no**")
            lines.append(f"| {ctrl} | {law} | {r['area_cm2']:.4g} | {r['area_cm2'] / f13:.4g} | {ok} | "
                         f"{r['track_mm']:.3f} |")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10, help="turbulence seeds of flume_46cm (default 10)")
    parser.add_argument("--duration", type=float, default=100.0, help="simulated s per cell (default 100)")
    parser.add_argument("--workers", type=int, default=2, help="processes (default 2)")
    args = parser.parse_args(argv)
    todo = cells(args.seeds)
    start = time.perf_counter()
    results = []
    with multiprocessing.Pool(args.workers) as pool:
        for k, r in enumerate(pool.imap_unordered(_worker, [(c, args.duration) for c in todo]), 1):
            results.append(r)
            print(f"[{k}/{len(todo)}] {r['label']}: {r['area_cm2']:.4g} cm^2 ({r['wall_s']:.1f} s)",
                  file=sys.stderr, flush=True)
    print(report(results, args.seeds))
    print(f"\n{len(todo)} cells of {args.duration:g} s in {time.perf_counter() - start:.0f} s wall, "
          f"{args.workers} workers")
    return 0


if __name__ == "__main__":
    sys.exit(main())
