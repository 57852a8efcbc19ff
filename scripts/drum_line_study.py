"""The drum-line coupling of the simulated ``drive`` winch against the inertia ratio (docs/simulator.md).

The ``drive`` winch moves its drum on the line tension of the last lockstep step while the
rigid-link line answers a payout acceleration at once with ``-m_line a``; when the line's inertia
along the payout (``TowModel.line_inertia``, kg) is large against the drive's reflected inertia
(``Winch.reflected_mass``, ``winch.drive.mass``, kg) the two oscillate against each other. This
measures how wrong a run gets against the inertia ratio ``line_inertia / reflected_mass``, to set
``tow_bringup.batch.DRUM_LINE_RATIO_MAX``.

Each case is ``preliminary_winch`` with ``cable.length`` and ``winch.drive.mass`` overridden (and
optionally ``sim.step_period``), ``winch.drive.line_pull_max`` and ``.power_max`` raised so far
that neither acts (:data:`NO_LIMIT`; speed and acceleration stay the shipped drive's), meshed at
the link count the mesh-dynamics refusal names (``tow_sim.mesh_dynamics``; the shipped 20 when it
passes) times ``--links-factor``. Four runs per case on the same line and mesh: Simplified Sheave
and ``none``, each on the ``drive`` and on ``winch.model: ideal``, ``--duration`` s (60) with the
first ``--settle`` s (10) excluded. The drum-line refusal itself is switched off in this process
(the study measures what it refuses); the mesh refusal is not (every mesh measured passes it).

Per case: the ratio, the links, the 95 % ellipse area of each run (m^2), drive over ideal, the
chatter of the top tension (N: the standard deviation of its content above :data:`CHATTER_HZ`,
and the RMS of ``(F_k - 2 F_{k+1} + F_{k+2}) / 4`` as docs/simulator.md quotes it) and whether
the drive's speed or acceleration limit acted. A blow-up keeps its time. One JSON line per case
to ``--out`` (appended), a Markdown table to stdout.

    PYTHONPATH=src .venv/bin/python scripts/drum_line_study.py [--cases C ...] [--duration 60]
        [--links-factor 1] [--step-period S] [--out drum_line.jsonl]
    PYTHONPATH=src .venv/bin/python scripts/drum_line_study.py --table drum_line.jsonl

The table of docs/simulator.md ("Known limits") is the 40 m cases at ``--links-factor 1`` (20
links, converged there) and the longer lines at ``--links-factor 2``, measured when the mesh check
had its tension-step and bend clauses only: at that check's count these lines are not converged
(the ideal winch's ``none`` area at 800 m: 1.246 m^2 at 101 links, 0.731 at 202, 0.706 at 404).
Its wave-lag clause now names more (800 m: 209, 1500 m: 487), so a re-run meshes them finer.
The step's effect: ``--links-factor 2 --step-period 0.005``
and ``0.02``. Some 2-10 s of wall time per run on two shared cores (one process, sequential).
"""

from __future__ import annotations

import argparse
import json
import re
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

#: ``winch.drive.line_pull_max`` (N) and ``.power_max`` (W) of every run: far above any demand.
NO_LIMIT = {"winch.drive.line_pull_max": 1.0e7, "winch.drive.power_max": 1.0e9}
#: The tension chatter is the top tension's content above this frequency, Hz (the motion's
#: harmonics are below 3 Hz; the exchange's Nyquist rate is 50 Hz at ``sim.step_period`` 0.01 s).
CHATTER_HZ = 20.0

#: case name -> (cable.length m, winch.drive.mass kg, extra overrides). The shipped line is 40 m
#: on 600 kg; lengths on the shipped drive, and the drum mass on fixed lines, each sweep the ratio.
CASES: dict[str, tuple[float, float, dict[str, Any]]] = {
    **{f"L{length:g}_M600": (length, 600.0, {})
       for length in (40.0, 100.0, 150.0, 200.0, 250.0, 300.0, 350.0, 400.0, 500.0, 600.0, 800.0)},
    **{f"L40_M{mass:g}": (40.0, mass, {})
       for mass in (900.0, 450.0, 350.0, 300.0, 250.0, 200.0, 150.0, 125.0, 100.0, 50.0)},
    **{f"L250_M{mass:g}": (250.0, mass, {})
       for mass in (1500.0, 900.0, 750.0, 450.0, 350.0, 250.0, 200.0, 150.0)},
    **{f"L800_M{mass:g}": (800.0, mass, {})
       for mass in (3000.0, 2000.0, 1500.0, 1200.0, 1000.0, 800.0, 700.0, 600.0, 500.0, 400.0)},
    **{f"L300_M{mass:g}": (300.0, mass, {}) for mass in (450.0, 300.0, 250.0, 225.0, 200.0)},
    **{f"L1500_M{mass:g}": (1500.0, mass, {})
       for mass in (3000.0, 1500.0, 1200.0, 1000.0, 800.0, 600.0)},
}

RUNS = (("drive", "simplified_sheave"), ("ideal", "simplified_sheave"),
        ("drive", "none"), ("ideal", "none"))


def _passing_links(overrides: dict[str, Any]) -> int:
    """The shipped 20 links if the mesh check passes them, else the count its refusal names."""
    from tow_common.scenario import ScenarioError, load_scenario
    from tow_sim.tow_model import TowModel

    try:
        TowModel.from_params(load_scenario("preliminary_winch", overrides).params("tow_sim"))
    except ScenarioError as exc:
        found = re.search(r"cable\.links: (\d+) passes", str(exc))
        if found is None:
            raise
        return int(found.group(1))
    return int(overrides.get("cable.links", 20))


def chatter(tension: np.ndarray, dt: float) -> tuple[float, float]:
    """``(std_hf, rms_d2)`` of the top tension ``tension`` (N) sampled every ``dt`` s: the
    standard deviation (N) of its content above :data:`CHATTER_HZ` (FFT, the rest zeroed) and
    the RMS (N) of ``(F_k - 2 F_{k+1} + F_{k+2}) / 4``."""
    f = np.asarray(tension, dtype=float)
    spec = np.fft.rfft(f - f.mean())
    spec[np.fft.rfftfreq(f.size, dt) < CHATTER_HZ] = 0.0
    high = np.fft.irfft(spec, f.size)
    d2 = (f[:-2] - 2.0 * f[1:-1] + f[2:]) / 4.0
    return float(np.std(high)), float(np.sqrt(np.mean(d2 * d2)))


def case(name: str, duration: float, settle: float, links_factor: float,
         step_period: float | None = None) -> dict[str, Any]:
    """The four runs of one case on ``links_factor`` times the links the mesh check passes
    (``step_period`` s: ``sim.step_period``, None the case's); a blow-up keeps ``error`` and its
    ``t`` instead of figures."""
    import tow_bringup.batch as batch
    from tow_analysis.ellipse import metric_ellipse
    from tow_common.errors import TowError
    from tow_common.scenario import load_scenario
    from tow_compensation.winch import Winch
    from tow_sim.tow_model import SimulationBlowUp, TowModel

    batch.check_drum_line_coupling = lambda winch, line_inertia: None  # measured, not refused
    length, mass, extra = CASES[name]
    base = {"cable.length": length, "winch.drive.mass": mass, **NO_LIMIT, **extra}
    if step_period is not None:
        base["sim.step_period"] = step_period
    links = max(20, round(_passing_links(base) * links_factor))
    base["cable.links"] = links
    scenario = load_scenario("preliminary_winch", base)
    model = TowModel.from_params(scenario.params("tow_sim"))
    drum = Winch.from_params(scenario.params("winch_driver")).reflected_mass
    dt = float(scenario.params("tow_sim").get("sim.step_period", 0.01))
    out: dict[str, Any] = {"case": name, "length": length, "mass": mass, "links": links,
                           "step_period": dt, "line_inertia": model.line_inertia,
                           "ratio": model.line_inertia / drum, "duration": duration, "runs": {}}
    for model_name, method in RUNS:
        run = load_scenario("preliminary_winch", {**base, "winch.model": model_name})
        start = time.perf_counter()
        r: dict[str, Any] = {}
        try:
            _, trace = batch.simulate(run, method, duration)
        except SimulationBlowUp as exc:
            r.update(error=str(exc)[:300], blow_up_t=exc.t)
        except TowError as exc:
            r.update(error=str(exc)[:300])
        else:
            t = np.asarray(trace.t)
            keep = t >= settle
            body = np.asarray(trace.body)[keep]
            tension = np.asarray(trace.tension)[keep]
            std_hf, rms_d2 = chatter(tension, dt)
            r.update(area=float(metric_ellipse(body[:, [0, 2]]).area_m2),
                     tension_mean=float(tension.mean()), tension_pp=float(np.ptp(tension)),
                     chatter_std=std_hf, chatter_d2=rms_d2,
                     limits=[p for p in trace.problems if "undersized" in p])
        r["wall_s"] = time.perf_counter() - start
        out["runs"][f"{model_name}/{method}"] = r
    return out


def _cell(r: dict[str, Any]) -> str:
    if "area" in r:
        return f"{r['area']:.4g}"
    if "blow_up_t" in r:
        return f"blows up at {r['blow_up_t']:.2f} s"
    return "refused"


def _over(a: dict[str, Any], b: dict[str, Any]) -> str:
    if "area" in a and "area" in b and b["area"] > 0:
        return f"{a['area'] / b['area']:.2f}"
    return "-"


def table(rows: list[dict[str, Any]]) -> str:
    """Markdown, by inertia ratio: per case the two methods' drive / ideal areas (m^2) and their
    ratio, and the top-tension chatter (N, std above :data:`CHATTER_HZ`) of drive and ideal."""
    out = ["| case | links | dt s | ratio | SS drive / ideal m^2 | SS drive/ideal | none drive / ideal m^2 "
           "| none drive/ideal | chatter SS drive / ideal N | chatter none drive N | limits acted |",
           "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in sorted(rows, key=lambda r: (r["ratio"], r["step_period"], r["links"])):
        runs = r["runs"]
        sd, si = runs["drive/simplified_sheave"], runs["ideal/simplified_sheave"]
        nd, ni = runs["drive/none"], runs["ideal/none"]
        ch = (f"{sd.get('chatter_std', float('nan')):.3g} / {si.get('chatter_std', float('nan')):.3g}")
        limits = "yes" if sd.get("limits") or nd.get("limits") else ""
        out.append(f"| {r['case']} | {r['links']} | {r['step_period']:g} | {r['ratio']:.2f} "
                   f"| {_cell(sd)} / {_cell(si)} | {_over(sd, si)} | {_cell(nd)} / {_cell(ni)} "
                   f"| {_over(nd, ni)} | {ch} | {nd.get('chatter_std', float('nan')):.3g} | {limits} |")
    return "\n".join(out)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", nargs="+", default=list(CASES), choices=list(CASES))
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--settle", type=float, default=10.0)
    ap.add_argument("--links-factor", type=float, default=1.0,
                    help="links: this times the count the mesh check passes (at least 20)")
    ap.add_argument("--step-period", type=float, default=None,
                    help="sim.step_period of every case, s (default: the case's, 0.01)")
    ap.add_argument("--out", type=Path, default=None, help="append one JSON line per case")
    ap.add_argument("--table", type=Path, default=None, help="only print the table of a JSONL file")
    args = ap.parse_args()
    if args.table is not None:
        rows = [json.loads(line) for line in args.table.read_text().splitlines() if line.strip()]
        print(table(rows))
        return 0
    rows = []
    for name in args.cases:  # one process: the runs are sequential
        r = case(name, args.duration, args.settle, args.links_factor, args.step_period)
        rows.append(r)
        if args.out is not None:
            with args.out.open("a") as fh:
                fh.write(json.dumps(r) + "\n")
        print(f"{name}: ratio {r['ratio']:.2f}, {r['links']} links, "
              + ", ".join(f"{k} {_cell(v)} ({v['wall_s']:.0f} s)" for k, v in r["runs"].items()),
              file=sys.stderr, flush=True)
    print(table(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
