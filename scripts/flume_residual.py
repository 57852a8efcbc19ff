"""What a payout-only law leaves in the flume: the numbers of docs/results.md, "What the flume's
compensated runs keep above the floor".

For each turbulence seed it runs, on the ``tow batch`` cores with the ideal winch (so that no drum
dynamics enter), the stationary-tow-point floor (``flume_stationary``) and Simplified Sheave on
``flume_46cm``. The same seed gives the same turbulence realisation, so the difference of the two
body tracks, ``r = x_comp - x_floor`` (m, x-z), is what the sheave's motion left after the law.
With ``e`` the unit chord from the sheave to the settled body (x-z) and ``n`` its normal it prints

1. the floor's and the compensated body's standard deviations along ``e`` and ``n`` (mm): the
   95% ellipse area goes as their product, so the thin one decides the ratio;
2. the residual's along-chord part ``r . e`` (mm RMS) and the share of its variance that a
   causal linear fit on the sheave displacement along the line (``d . e``), across it (``d . n``),
   or both, explains, over lags 0 to ``--max-lag`` s: what a linear filter of the sheave's motion
   into the payout could remove at best (in-sample; the payout's own path to the body is left out);
3. the area ratio (Simplified Sheave / floor) when the law's nominal angle is tilted by
   ``--tilts`` deg: whether the along-chord residual is the law's geometry.

Usage: ``.venv/bin/python scripts/flume_residual.py [--seeds 5] [--duration 100]``.
"""

from __future__ import annotations

import argparse

import numpy as np

from tow_bringup.batch import run_batch, simulate
from tow_common.scenario import load_scenario, parse_overrides

SETTLE_S = 10.0


def tracks(name: str, method: str, overrides: list[str], duration: float) -> tuple[dict, dict]:
    """The steady dict and the trace arrays (after the settle) of one run."""
    steady, trace = simulate(load_scenario(name, parse_overrides(overrides)), method, duration)
    a = trace.arrays()
    keep = a["t"] >= SETTLE_S
    return steady, {k: v[keep] for k, v in a.items()}


def explained(y: np.ndarray, columns: list[np.ndarray], lags: range) -> float:
    """Share of ``var(y)`` a least-squares fit on the lagged (past) ``columns`` explains."""
    skip = lags[-1]
    x = np.array([np.roll(c, lag) for c in columns for lag in lags]).T[skip:]
    coef, *_ = np.linalg.lstsq(x, y[skip:], rcond=None)
    return float(1.0 - np.var(y[skip:] - x @ coef) / np.var(y[skip:]))


def area(name: str, method: str, overrides: list[str], duration: float) -> float:
    run = run_batch(name, [method], duration, settle_s=SETTLE_S, coverage=0.95,
                    overrides=parse_overrides(overrides))["runs"][0]
    return float(run["ellipse_area_m2"])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--duration", type=float, default=100.0)
    parser.add_argument("--max-lag", type=float, default=0.6, help="s")
    parser.add_argument("--tilts", type=float, nargs="*", default=[-1.6, 1.6, 3.2])
    args = parser.parse_args()
    print("seed | floor sd along, across mm | comp sd along, across mm | residual along mm RMS | "
          "explained by d.e, d.n, both | area ratio | ratio at tilts " + ", ".join(map(str, args.tilts)))
    for seed in range(args.seeds):
        base = ["winch.model:=ideal", f"sim.seed:={seed}"]
        steady, floor = tracks("flume_stationary", "none", base, args.duration)
        _, comp = tracks("flume_46cm", "simplified_sheave", base, args.duration)
        height = float(load_scenario("flume_46cm").params("tow_sim")["sheave.height_above_waterline"])
        chord = np.array([-steady["trail_m"], -(steady["depth_m"] + height)])
        e = chord / np.linalg.norm(chord)
        n = np.array([-e[1], e[0]])
        xf, xc = floor["body"][:, [0, 2]], comp["body"][:, [0, 2]]
        sd = [1e3 * float(np.std(x @ u)) for x in (xf, xc) for u in (e, n)]
        along = (xc - xf) @ e
        along = along - along.mean()
        d = comp["sheave"][:, [0, 2]]
        d = d - d.mean(axis=0)
        step = float(np.median(np.diff(comp["t"])))
        lags = range(0, round(args.max_lag / step) + 1, max(1, round(0.05 / step)))
        shares = [explained(along, cols, lags) for cols in ([d @ e], [d @ n], [d @ e, d @ n])]
        floor_area = area("flume_stationary", "none", base, args.duration)
        key = "compensator.nominal_tow_angle_deg"
        theta0 = float(load_scenario("flume_46cm").params("simplified_sheave")[key])
        ratios = [area("flume_46cm", "simplified_sheave", [*base, f"{key}:={theta0 + tilt}"],
                       args.duration) / floor_area
                  for tilt in [0.0, *args.tilts]]
        print(f"{seed} | {sd[0]:.2f}, {sd[1]:.1f} | {sd[2]:.2f}, {sd[3]:.1f} | {1e3 * along.std():.2f} | "
              f"{shares[0]:.2f}, {shares[1]:.2f}, {shares[2]:.2f} | {ratios[0]:.3f} | "
              + ", ".join(f"{r:.3f}" for r in ratios[1:]), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
