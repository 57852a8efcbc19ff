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

    TowModel.check_mesh_for_motion = lambda self: None  # type: ignore[method-assign]


def _criterion(scenario: Any) -> dict[str, Any]:
    """The settled line's figures for its own link count: the criterion's ``eps`` (largest
    relative tension step between adjacent links, ``tow_sim.mesh_dynamics.load_fraction``) and
    bend (deg, ``bend_deg``), and, for the record, the links per transverse wavelength
    ``n = min_i sqrt(T_i / m_n) P / l_i`` at the motion's fastest significant period ``P`` (s;
    ``m_n`` line mass plus normal added mass, kg/m), which the study found not to predict the
    error (docs/simulator.md)."""
    from tow_sim.mesh_dynamics import bend_deg, fastest_significant_hz, load_fraction
    from tow_sim.ship_motion import ShipMotion
    from tow_sim.tow_config import TowConfig
    from tow_sim.tow_model import TowModel

    p = scenario.params("tow_sim")
    model = TowModel(TowConfig.from_params(p))  # the settled line, without the run's checks
    cfg, tension = model.cfg, model.tensions
    out: dict[str, Any] = {"eps": load_fraction(tension)[0],
                           "bend_deg": bend_deg(model.node_positions)[0]}
    if p.get("motion.type") in ("sinusoid", "spectrum"):
        motion = ShipMotion.from_params(p)
        f = fastest_significant_hz(motion.omega, motion.coeff,
                                   float(np.linalg.norm(cfg.sheave_offset)))
        if f is not None:
            m_n = cfg.mass_per_length + cfg.added_mass * cfg.water_density * cfg.area
            c = np.sqrt(np.maximum(tension, 0.0) / m_n)
            out.update(per_wavelength=float(np.min(c / f / model.link_lengths)), period_s=1.0 / f)
    return out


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
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--settle", type=float, default=10.0)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", type=Path, default=None, help="append one JSON line per cell")
    ap.add_argument("--table", type=Path, default=None, help="only print the table of a JSONL file")
    args = ap.parse_args()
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
    print(table(rows, args.links))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
