"""Benchmark: the sheave laws on the sized drive against the ideal winch, over irregular seas that
were not tuned on (issue 11: "within 1.3x of the ideal-winch area of the same law, and Rigorous
<= Simplified").

Every sea is ``preliminary_irregular`` (the preliminary tow, JONSWAP through the 25 m vessel's
response operators) with ``motion.seed`` and the spectrum changed by ``-p``. Two winches: ``ideal``
(``winch.model: ideal``) and ``drive``: ``preliminary_winch``'s sized drive (the scenario's
``winch.*`` keys) with ``preliminary_winch``'s own controller settings as shipped. Four laws:
``simplified_sheave``, ``rigorous_sheave`` on the measured angle (the paper) and
``rigorous_sheave`` with ``compensator.angle_estimator: mean`` (the slow mean of the measured
angle) and with ``shift`` (theta0 until that mean leaves it by more than 1 deg; the scenario's
own, docs/compensation-laws.md). Cells are the batch cores (``bench_compensation.run_cell``).

Printed per sea: the uncompensated area, each law's area on both winches, the ratio drive/ideal,
and whether each Rigorous variant is <= Simplified on the drive; then a summary line per criterion.

Run: ``.venv/bin/python benchmarks/bench_irregular_seas.py [--duration 60] [--workers 2]``.
"""

from __future__ import annotations

import argparse
import multiprocessing
import sys
import time
from collections.abc import Sequence
from typing import Any

from bench_compensation import DRIVE_KEYS, run_cell

from tow_common.scenario import load_scenario

SCENARIO = "preliminary_irregular"
#: (label, -p items): the shipped sea and four others, seeds never used for any setting.
SEAS: list[tuple[str, list[str]]] = [
    ("shipped (Hs 2 m, Tp 7 s, 150 deg, seed 0)", []),
    ("seed 7", ["motion.seed:=7"]),
    ("Hs 1.5 m, Tp 6 s, seed 11", ["motion.spectrum.significant_height:=1.5",
                                   "motion.spectrum.peak_period:=6.0", "motion.seed:=11"]),
    ("Hs 2.5 m, Tp 8 s, seed 23", ["motion.spectrum.significant_height:=2.5",
                                   "motion.spectrum.peak_period:=8.0", "motion.seed:=23"]),
    ("head seas 180 deg, seed 31", ["motion.spectrum.heading_deg:=180.0", "motion.seed:=31"]),
]
LAWS: list[tuple[str, str, list[str]]] = [
    ("simplified", "simplified_sheave", []),
    ("rigorous (measured)", "rigorous_sheave", ["compensator.angle_estimator:=measured"]),
    ("rigorous (mean)", "rigorous_sheave", ["compensator.angle_estimator:=mean"]),
    ("rigorous (shift)", "rigorous_sheave", ["compensator.angle_estimator:=shift"]),
]


def drive_items() -> list[str]:
    """``preliminary_winch``'s winch, drive and controller settings as ``-p`` items."""
    p = load_scenario("preliminary_winch").params("winch_driver")
    keep = (*DRIVE_KEYS, "winch.feedforward", "winch.tension_feedforward", "winch.velocity_feedforward",
            "winch.acceleration_filter")
    return [f"{k}:={v}" for k, v in p.items() if k in keep or k.startswith("winch.drive.")]


def cells() -> list[tuple[str, str, str, list[str]]]:
    drive = drive_items()
    out = []
    for label, sea in SEAS:
        out.append((SCENARIO, f"{label}|ideal|none", "none", [*sea, "winch.model:=ideal"]))
        for name, method, extra in LAWS:
            out.append((SCENARIO, f"{label}|ideal|{name}", method, [*sea, *extra, "winch.model:=ideal"]))
            out.append((SCENARIO, f"{label}|drive|{name}", method, [*sea, *extra, *drive]))
    return out


def report(results: Sequence[dict[str, Any]]) -> str:
    area = {r["variant"]: (None if r["run"] is None else float(r["run"]["ellipse_area_m2"])) for r in results}
    errors = {r["variant"]: r["error"] for r in results if r["error"]}
    lines = ["| sea | none m^2 | law | ideal m^2 | drive m^2 | drive / ideal | <= simplified (drive) |",
             "|---|---|---|---|---|---|---|"]
    ratio_ok, order_ok = [], {name: [] for name, _, _ in LAWS[1:]}
    for label, _ in SEAS:
        none = area.get(f"{label}|ideal|none")
        simp = area.get(f"{label}|drive|simplified")
        done: list[tuple[float, float]] = []  # (drive, ideal) of each law that ran
        for name, _, _ in LAWS:
            i, d = area.get(f"{label}|ideal|{name}"), area.get(f"{label}|drive|{name}")
            err = errors.get(f"{label}|drive|{name}") or errors.get(f"{label}|ideal|{name}")
            if err or i is None or d is None or none is None:
                lines.append(f"| {label} | - | {name} | failed: {(err or '')[:70]} | | | |")
                continue
            done.append((d, i))
            order = "-"
            if name != "simplified" and simp is not None:
                order_ok[name].append(d <= simp)
                order = "yes" if d <= simp else "**no**"
            lines.append(f"| {label} | {none:.4g} | {name} | {i:.4g} | {d:.4g} | {d / i:.3f} | {order} |")
        if done:
            d, i = min(done)  # the best law on the drive
            ratio_ok.append(d / i <= 1.3)
    lines += ["", f"best sheave law on the drive within 1.3x of its ideal-winch area: "
                  f"{sum(ratio_ok)} of {len(ratio_ok)} seas"]
    for name, oks in order_ok.items():
        lines.append(f"{name} <= simplified on the drive: {sum(oks)} of {len(oks)} seas")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=60.0, help="simulated s per cell (60)")
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args(argv)
    todo = cells()
    print(f"bench_irregular_seas: {len(todo)} cells of {args.duration:g} s on {args.workers} workers",
          file=sys.stderr)
    start = time.perf_counter()
    results = []
    with multiprocessing.get_context("spawn").Pool(args.workers) as pool:
        jobs = [pool.apply_async(run_cell, (cell, args.duration)) for cell in todo]
        for n, job in enumerate(jobs, 1):
            r = job.get()
            results.append(r)
            what = r["error"] or f"{float(r['run']['ellipse_area_m2']):.4g} m^2"
            print(f"  [{n:>2}/{len(todo)}] {r['variant']:<60} {what} ({r['wall_s']:.1f} s)",
                  file=sys.stderr, flush=True)
    print(f"bench_irregular_seas: done in {time.perf_counter() - start:.0f} s wall", file=sys.stderr)
    print(f"## bench_irregular_seas ({args.duration:g} s per cell, {SCENARIO})\n")
    print(report(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
