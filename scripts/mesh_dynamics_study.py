"""Mesh convergence of the *dynamics*: the uncompensated area against ``cable.links`` (docs/simulator.md).

The static shape of a coarse mesh is checked at construction (``TowModel._unsettled``); this
measures whether the mesh also carries the tow point's motion to the body. Each cell is
``tow_bringup.batch.simulate`` of a case (a shipped scenario with overrides) with ``cable.links``
overridden, method ``none`` (no compensation: the simulator's physics alone), ``--duration`` s
simulated (60) with the first ``--settle`` s (10) excluded: the 95 % ellipse area of the body
(m^2), its p-p x / z (m), and the settled line's figures: the criterion's ``eps`` (the largest
relative tension step between adjacent links) and bend (the largest angle between adjacent
links, deg) of ``tow_sim.mesh_dynamics``, and the links per transverse wavelength at the motion's
fastest significant period (tried, not predictive).
The refusal of a coarse mesh is switched off in the workers: the study measures those meshes.
A refused cell keeps its one-line refusal. One JSON line per finished cell goes to ``--out``
(appended, so an interrupted study keeps what it measured), one line per cell to stderr, and a
Markdown table (area relative to the finest count that ran) to stdout.

    PYTHONPATH=src .venv/bin/python scripts/mesh_dynamics_study.py [--cases C ...]
        [--links 3 5 10 20 40 80] [--duration 60] [--jobs 2] [--out study.jsonl]
    PYTHONPATH=src .venv/bin/python scripts/mesh_dynamics_study.py --table study.jsonl
    PYTHONPATH=src .venv/bin/python scripts/mesh_dynamics_study.py --decide study.jsonl ...

The long light lines (``wire_*``, ``wire8_*``, ``rope_400m*``, ``wire10_1000m``) were run with
``--factors 0.5 0.75 1 1.5 2 3 4`` (their :data:`BASE_LINKS`, the count the tension-step check
named, times each) and at the counts the wave-lag clause names (``--links``); ``--decide`` prints,
per mesh, its area against the finest mesh of its case and whether the criterion without and with
the wave-lag clause passes it, and a summary over the cases that set the threshold and those held
out (:data:`HELD_OUT`).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

import numpy as np


#: Tow-point heave alone (m, Hz): the other sinusoid amplitudes zero.
def _heave(amplitude: float, period: float) -> dict[str, Any]:
    keys: dict[str, Any] = {"motion.type": "sinusoid", "motion.heave.amplitude": amplitude,
                            "motion.heave.frequency": 1.0 / period}
    for dof in ("surge", "sway"):
        keys[f"motion.{dof}.amplitude"] = 0.0
    for dof in ("roll", "pitch", "yaw"):
        keys[f"motion.{dof}.amplitude_deg"] = 0.0
    return keys


#: A light hose / towed array: 200 m of 7 cm hose of 1040 kg/m^3 (4 kg/m, 0.57 N/m wet) with a
#: 40 kg body at 2.5 m/s (tests/sim/test_sim_static_envelope.py), from a sheave 0.5 m up
#: (higher, its coarse meshes fold at the waterline and are refused as static).
_HOSE = {"sheave.offset": [-5.5, 0.0, 0.5], "sheave.height_above_waterline": 0.5,
         "cable.length": 200.0, "cable.diameter": 0.07, "cable.density": 1040.0,
         "cable.cd_normal": 1.5, "body.mass": 40.0, "body.volume": 0.035, "body.diameter": 0.15,
         "body.length": 2.0, "body.cd": 0.8, "body.added_mass": 0.2, "flow.speed": 2.5}
#: A short tow: 15 m of the preliminary wire and body at 3 m/s, the motion faded in over 5 s
#: (Table 2 motion on it is refused as slack).
_SHORT = {"cable.length": 15.0, "sim.build_up_time": 5.0}
#: A 3000 m deep tow: deep_tow's cable and body on twice the wire.
_DEEP3000 = {"cable.length": 3000.0}

#: Two tows added after the threshold was set, to test it on tows it was not fitted to: a
#: polyester rope (100 m of 12 mm, 1380 kg/m^3) with a 150 kg body at 2 m/s, and 400 m of
#: deep_tow's cable with a 500 kg body at 2.5 m/s (drag, not weight, grows its tension).
_ROPE = {"cable.length": 100.0, "cable.diameter": 0.012, "cable.density": 1380.0,
         "cable.cd_normal": 1.2, "body.mass": 150.0, "flow.speed": 2.0, "sim.build_up_time": 5.0}
_FAST = {"cable.length": 400.0, "body.mass": 500.0, "body.volume": 0.2, "flow.speed": 2.5,
         "motion.spectrum.ship_speed": 2.5}

#: Long light lines, added after the check passed 250-1500 m of the preliminary wire whose areas
#: were 20-76 % off (docs/simulator.md, "Necessary, not sufficient"): the preliminary 12 mm wire
#: and body at 100-1500 m under Table 2 motion, under the irregular sea and under a 3 s heave; an
#: 8 mm steel wire (600 m, a 150 kg body of 31 kg wet at 2.5 m/s) and the polyester rope on 400 m.
_WIRE8 = {"cable.diameter": 0.008, "body.mass": 150.0, "flow.speed": 2.5,
          "motion.spectrum.ship_speed": 2.5}
_ROPE400 = {**_ROPE, "cable.length": 400.0}

#: case name -> (scenario, overrides).
CASES: dict[str, tuple[str, dict[str, Any]]] = {
    "preliminary": ("preliminary", {}),
    "preliminary_heave_1s": ("preliminary", _heave(0.3, 1.0)),
    "preliminary_heave_3s": ("preliminary", _heave(0.5, 3.0)),
    "preliminary_irregular": ("preliminary_irregular", {}),
    "deep_tow": ("deep_tow", {}),
    "deep_tow_heave_4s": ("deep_tow", _heave(1.0, 4.0)),
    "deep_tow_heave_8s": ("deep_tow", _heave(1.0, 8.0)),
    "deep_tow_heave_16s": ("deep_tow", _heave(1.0, 16.0)),
    "deep_3000": ("deep_tow", _DEEP3000),
    "deep_3000_heave_8s": ("deep_tow", {**_DEEP3000, **_heave(1.0, 8.0)}),
    "hose_heave_4s": ("preliminary", {**_HOSE, **_heave(0.5, 4.0)}),
    "hose_heave_10s": ("preliminary", {**_HOSE, **_heave(0.5, 10.0)}),
    "short_heave_1.5s": ("preliminary", {**_SHORT, **_heave(0.2, 1.5)}),
    "short_heave_3s": ("preliminary", {**_SHORT, **_heave(0.3, 3.0)}),
    "flume_13cm": ("flume_13cm", {}),
    "rope_heave_2s": ("preliminary", {**_ROPE, **_heave(0.3, 2.0)}),
    "rope_heave_6s": ("preliminary", {**_ROPE, **_heave(0.5, 6.0)}),
    "fast_deep": ("deep_tow", _FAST),
    "fast_deep_heave_6s": ("deep_tow", {**_FAST, **_heave(0.5, 6.0)}),
    **{f"wire_{length:g}m": ("preliminary", {"cable.length": length})
       for length in (100.0, 150.0, 250.0, 400.0, 800.0, 1500.0)},
    **{f"wire_{length:g}m_irregular": ("preliminary_irregular", {"cable.length": length})
       for length in (250.0, 800.0)},
    **{f"wire_{length:g}m_heave_3s": ("preliminary", {"cable.length": length, **_heave(0.5, 3.0)})
       for length in (250.0, 800.0)},
    "wire8_600m": ("preliminary", {**_WIRE8, "cable.length": 600.0}),
    "wire8_600m_irregular": ("preliminary_irregular", {**_WIRE8, "cable.length": 600.0}),
    "rope_400m_heave_2s": ("preliminary", {**_ROPE400, **_heave(0.3, 2.0)}),
    "rope_400m": ("preliminary", _ROPE400),
    # held out of the wave-lag threshold until it was fixed (docs/simulator.md, "Long light lines")
    "wire10_1000m": ("preliminary", {"cable.length": 1000.0, "cable.diameter": 0.010,
                                     "body.mass": 250.0}),
    "wire_600m_heave_1.2s": ("preliminary", {"cable.length": 600.0, **_heave(0.4, 1.2)}),
}

#: Cases held out of the wave-lag threshold (tow_sim.mesh_dynamics.MAX_WAVE_LAG): set on the
#: others. (``wire10_1000m`` and ``wire_600m_heave_1.2s`` were run only after it was fixed.)
HELD_OUT = ("wire_150m", "wire_400m", "wire_1500m", "wire_800m_irregular", "wire_250m_heave_3s",
            "wire8_600m", "wire8_600m_irregular", "rope_400m", "rope_400m_heave_2s",
            "wire10_1000m", "wire_600m_heave_1.2s")

#: The link count the check of the first study (``eps <= 0.10``, bend <= 25 deg) named for a
#: long light line (``--factors`` multiplies it; the shipped 20 where that passed).
BASE_LINKS: dict[str, int] = {
    "wire_100m": 13, "wire_150m": 19, "wire_250m": 32, "wire_400m": 51, "wire_800m": 101,
    "wire_1500m": 191, "wire_250m_irregular": 32, "wire_800m_irregular": 101,
    "wire_250m_heave_3s": 32, "wire_800m_heave_3s": 101, "wire8_600m": 80,
    "wire8_600m_irregular": 80, "rope_400m_heave_2s": 65, "rope_400m": 65,
    "wire10_1000m": 54, "wire_600m_heave_1.2s": 76,
}


def cell(case: str, links: int, duration: float, settle: float) -> dict[str, Any]:
    """One run; ``error`` holds the one-line refusal or blow-up instead of the figures."""
    from tow_analysis.ellipse import metric_ellipse
    from tow_bringup.batch import simulate
    from tow_common.errors import TowError
    from tow_common.scenario import load_scenario

    _measure_refused_meshes()
    name, overrides = CASES[case]
    scenario = load_scenario(name).with_overrides({**overrides, "cable.links": links})
    out: dict[str, Any] = {"case": case, "links": links, "duration": duration, "settle": settle}
    try:
        out.update(_criterion(scenario))
    except Exception as exc:
        out["criterion_error"] = f"{type(exc).__name__}: {exc}"
    start = time.perf_counter()
    try:
        _, trace = simulate(scenario, "none", duration)
    except TowError as exc:
        out.update(error=str(exc), wall_s=time.perf_counter() - start)
        return out
    t = np.asarray(trace.t)
    body = np.asarray(trace.body)[t >= settle]
    out.update(area=float(metric_ellipse(body[:, [0, 2]]).area_m2),
               pp_x=float(np.ptp(body[:, 0])), pp_z=float(np.ptp(body[:, 2])),
               tension=float(np.mean(np.asarray(trace.tension)[t >= settle])),
               wall_s=time.perf_counter() - start)
    return out


def _measure_refused_meshes() -> None:
    """Switch off, in this worker process only, the refusal of a mesh too coarse for the
    dynamics (``TowModel.check_mesh_for_motion``): the study measures the meshes it refuses."""
    from tow_sim.tow_model import TowModel

    TowModel.check_mesh_for_motion = lambda self, **_: None  # type: ignore[method-assign]


def _criterion(scenario: Any) -> dict[str, Any]:
    """The settled line's figures for its own link count: the criterion's ``eps`` (largest
    relative tension step between adjacent links, ``tow_sim.mesh_dynamics.load_fraction``) and
    bend (deg, ``bend_deg``), and, for the record, the links per transverse wavelength
    ``n = min_i sqrt(T_i / m_n) P / l_i`` at the motion's fastest significant period ``P`` (s;
    ``m_n`` line mass plus normal added mass, kg/m), which the study found not to predict the
    error (docs/simulator.md), and, with it, the unload ratio and wave lag of the clause for long
    light lines (``tow_sim.mesh_dynamics.unload_ratio``, ``wave_lag``)."""
    from tow_sim.mesh_dynamics import (
        bend_deg,
        fastest_significant_hz,
        load_fraction,
        unload_ratio,
        wave_lag,
    )
    from tow_sim.ship_motion import ShipMotion
    from tow_sim.tow_config import TowConfig
    from tow_sim.tow_model import TowModel, _check_track

    p = scenario.params("tow_sim")
    model = TowModel(TowConfig.from_params(p))  # the settled line, without the run's checks
    cfg, tension = model.cfg, model.tensions
    out: dict[str, Any] = {"eps": load_fraction(tension)[0],
                           "bend_deg": bend_deg(model.node_positions)[0]}
    if p.get("motion.type") in ("sinusoid", "spectrum"):
        motion = ShipMotion.from_params(p)
        offset = np.array(cfg.sheave_offset, dtype=float)
        f = fastest_significant_hz(motion.omega, motion.coeff, float(np.linalg.norm(offset)))
        if f is not None:
            m_n = cfg.mass_per_length + cfg.added_mass * cfg.water_density * cfg.area
            c = np.sqrt(np.maximum(tension, 0.0) / m_n)
            out.update(per_wavelength=float(np.min(c / f / model.link_lengths)), period_s=1.0 / f)
            load = model.motion_load(_check_track(motion, offset, cfg.build_up_time), f)
            out.update(unload_ratio=unload_ratio(model.node_positions, tension, load),
                       wave_lag=wave_lag(cfg.link_length, tension, load.normal_mass, f)[0])
    return out


def decide(rows: list[dict[str, Any]]) -> str:
    """Per measured mesh: its area over the finest mesh of its case that ran, and whether the
    criterion passes it without the wave-lag clause (the study's first two clauses) and with it
    (``tow_sim.mesh_dynamics.coarse_for_motion``, on the settled line alone); then, for the cases
    that set the threshold and for those held out (:data:`HELD_OUT`), how many meshes are off by
    more than 20 %, how many of those each rule passes, and the worst it passes."""
    from tow_common.scenario import load_scenario
    from tow_sim.mesh_dynamics import coarse_for_motion, fastest_significant_hz
    from tow_sim.ship_motion import ShipMotion
    from tow_sim.tow_config import TowConfig
    from tow_sim.tow_model import TowModel, _check_track

    by: dict[str, dict[int, float]] = {}
    for r in rows:
        if "area" in r:
            by.setdefault(r["case"], {})[r["links"]] = r["area"]
    cells = []
    for case, areas in by.items():
        finest = max(areas)
        name, overrides = CASES[case]
        for n in sorted(areas):
            if n == finest:
                continue
            p = load_scenario(name).with_overrides({**overrides, "cable.links": n}).params("tow_sim")
            model = TowModel(TowConfig.from_params(p))
            cfg, load = model.cfg, None
            if p.get("motion.type") in ("sinusoid", "spectrum"):
                motion = ShipMotion.from_params(p)
                offset = np.array(cfg.sheave_offset, dtype=float)
                f = fastest_significant_hz(motion.omega, motion.coeff, float(np.linalg.norm(offset)))
                if f is not None:
                    load = model.motion_load(_check_track(motion, offset, cfg.build_up_time), f)
            args = (n, cfg.link_length, model.node_positions, model.tensions, lambda _: None, 0)
            cells.append({"case": case, "links": n, "finest": finest,
                          "error": areas[n] / areas[finest] - 1.0,
                          "old": coarse_for_motion(*args) is None,
                          "new": coarse_for_motion(*args, load) is None})
    out = ["| case | links | finest | area off | passed before | passed now |",
           "|---|---|---|---|---|---|"]
    out += [f"| {c['case']} | {c['links']} | {c['finest']} | {100 * c['error']:+.1f} % "
            f"| {'yes' if c['old'] else 'no'} | {'yes' if c['new'] else 'no'} |" for c in cells]
    for group, held in (("threshold set on", False), ("held out", True)):
        part = [c for c in cells if (c["case"] in HELD_OUT) == held]
        off = [c for c in part if abs(c["error"]) > 0.20]
        for rule in ("old", "new"):
            passed = [c for c in part if c[rule]]
            worst = max(passed, key=lambda c: abs(c["error"]), default=None)
            out.append(
                f"{group} ({rule}): {len(part)} meshes, {len(off)} off by more than 20 %, "
                f"{sum(c[rule] for c in off)} of them passed; {len(passed)} passed "
                f"({sum(abs(c['error']) <= 0.10 for c in passed)} within 10 %), "
                f"{sum(not c[rule] and abs(c['error']) <= 0.10 for c in part)} refused within "
                f"10 %; worst passed: " + ("-" if worst is None else
                                          f"{worst['case']} at {worst['links']}, "
                                          f"{100 * worst['error']:+.1f} %"))
    return "\n".join(out)


def table(rows: list[dict[str, Any]], links: list[int]) -> str:
    """Markdown: per case, the area (m^2) at each link count, (its ratio to the finest count that
    ran) and [the criterion's ``eps``]."""
    by: dict[str, dict[int, dict[str, Any]]] = {}
    for r in rows:
        by.setdefault(r["case"], {})[r["links"]] = r
    out = ["| case | " + " | ".join(str(n) for n in links) + " |", "|---|" + "---|" * len(links)]
    for case, cells in by.items():
        ran = [n for n in links if n in cells and "area" in cells[n]]
        ref = cells[max(ran)]["area"] if ran else None
        out_row = []
        for n in links:
            r = cells.get(n)
            if r is None:
                out_row.append("")
                continue
            eps = r.get("eps")
            per_s = "" if eps is None else f" [{eps:.3f}]"
            if "area" not in r:
                out_row.append("refused" + per_s)
                continue
            ratio = f" ({r['area'] / ref:.2f})" if ref else ""
            out_row.append(f"{r['area']:.4g}{ratio}{per_s}")
        out.append(f"| {case} | " + " | ".join(out_row) + " |")
    return "\n".join(out)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", nargs="+", default=list(CASES), choices=list(CASES))
    ap.add_argument("--links", nargs="+", type=int, default=[3, 5, 10, 20, 40, 80])
    ap.add_argument("--factors", nargs="+", type=float, default=None,
                    help="instead of --links: these times each case's BASE_LINKS (long light lines)")
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--settle", type=float, default=10.0)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", type=Path, default=None, help="append one JSON line per cell")
    ap.add_argument("--table", type=Path, default=None, help="only print the table of a JSONL file")
    ap.add_argument("--decide", type=Path, nargs="+", default=None,
                    help="only print each mesh's area off and the criterion's decisions")
    args = ap.parse_args()
    if args.decide is not None:
        rows = [json.loads(line) for path in args.decide for line in path.read_text().splitlines()
                if line.strip()]
        print(decide(rows))
        return 0
    if args.table is not None:
        from tow_common.scenario import load_scenario

        rows = [json.loads(line) for line in args.table.read_text().splitlines() if line.strip()]
        for r in rows:  # (cells measured before a figure was recorded: computed now, cheaply)
            if "eps" not in r and "area" in r:
                name, overrides = CASES[r["case"]]
                r.update(_criterion(load_scenario(name).with_overrides(
                    {**overrides, "cable.links": r["links"]})))
        links = sorted({r["links"] for r in rows})
        print(table(rows, links))
        return 0
    if args.factors:  # each case's own counts: its BASE_LINKS times each factor
        jobs = sorted({(c, max(2, round(f * BASE_LINKS[c]))) for c in args.cases
                       for f in args.factors}, key=lambda j: (args.cases.index(j[0]), j[1]))
    else:
        jobs = [(c, n) for c in args.cases for n in args.links]
    rows = []
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        futures = {pool.submit(cell, c, n, args.duration, args.settle): (c, n) for c, n in jobs}
        for future in as_completed(futures):
            r = future.result()
            rows.append(r)
            if args.out is not None:
                with args.out.open("a") as fh:
                    fh.write(json.dumps(r) + "\n")
            what = r.get("error") or f"area {r['area']:.4g} m^2"
            print(f"{r['case']} {r['links']} links: {what} ({r['wall_s']:.1f} s) "
                  f"eps {r.get('eps')}", file=sys.stderr, flush=True)
    print(table(rows, sorted({r["links"] for r in rows})))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
