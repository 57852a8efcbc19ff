"""Side by side: our TowModel and MoorDyn on the same submerged tow case, in one process.

Prints, for the steady tow and for a moving-sheave run (tow point moved sinusoidally in surge and
heave, paper Table 2 amplitudes and frequencies), the body position, trail, depth, top tension
and angle of both codes, their differences, and the wall seconds per simulated second of each and
their ratio. Each code also runs at half its time step so the self-convergence (accuracy) of the
step used is printed beside its speed ("comparable accuracy").

Usage: ``.venv/bin/python benchmarks/bench_sim_vs_moordyn.py [--duration 60] [--links 20]``
"""

from __future__ import annotations

import argparse
import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from tow_sim.moordyn_reference import STEEL_E_PA, MoorDynReference, comparison_case
from tow_sim.tow_model import TowModel

#: Sheave motion of the moving run (paper Table 2 surge and heave): amplitude m, frequency Hz.
SURGE = (0.25, 0.5)
HEAVE = (0.50, 0.7)
COUPLING_DT = 0.01  # s, the node's sim.step_period
TRANSIENT_S = 20.0  # s excluded from the moving-run statistics


def sheave_motion(offset: np.ndarray) -> Callable[[float], tuple[np.ndarray, np.ndarray]]:
    """Sheave position (m) and velocity (m/s) at t: offset + (Ax sin wx t, 0, Az sin wz t)."""
    (ax, fx), (az, fz) = SURGE, HEAVE
    wx, wz = 2 * math.pi * fx, 2 * math.pi * fz

    def at(t: float) -> tuple[np.ndarray, np.ndarray]:
        pos = offset + np.array([ax * math.sin(wx * t), 0.0, az * math.sin(wz * t)])
        vel = np.array([ax * wx * math.cos(wx * t), 0.0, az * wz * math.cos(wz * t)])
        return pos, vel

    return at


@dataclass
class Run:
    """Time series of one moving-sheave run and its wall time."""

    t: np.ndarray
    body: np.ndarray
    tension: np.ndarray
    angle: np.ndarray
    wall_s: float
    sim_s: float

    @property
    def wall_per_sim(self) -> float:
        return self.wall_s / self.sim_s


def run_moving(model: object, duration: float, offset: np.ndarray, *, payout: bool,
               feed: int = 1) -> Run:
    """Step ``model`` (TowModel or MoorDynReference) with the sinusoidal sheave; time it.

    Samples every ``COUPLING_DT``; ``feed > 1`` feeds the tow-point path ``feed`` times per sample
    and records the tension averaged over them (a step mean, like TowModel's read-out).
    """
    motion = sheave_motion(offset)
    n = round(duration / COUPLING_DT)
    t = np.arange(n + 1) * COUPLING_DT
    body = np.empty((n + 1, 3))
    tension = np.empty(n + 1)
    angle = np.empty(n + 1)
    wall = 0.0
    t0 = float(model.t)  # type: ignore[attr-defined]  # MoorDyn's clock runs on after settling
    for k in range(n + 1):
        body[k] = model.body_position  # type: ignore[attr-defined]
        if feed == 1 or k == 0:
            tension[k] = model.top_tension  # type: ignore[attr-defined]
        angle[k] = model.top_angle  # type: ignore[attr-defined]
        if k == n:
            break
        start = time.perf_counter()
        if feed == 1:
            pos, vel = motion(t[k + 1])  # both codes take the tow point at the end of the step
            if payout:
                model.step(t0 + t[k + 1], pos, vel, 0.0, 0.0)  # type: ignore[attr-defined]
            else:
                model.step(t0 + t[k + 1], pos, vel)  # type: ignore[attr-defined]
        else:
            acc = 0.0
            for j in range(1, feed + 1):
                tj = t[k] + COUPLING_DT * j / feed
                pos, vel = motion(tj)
                model.step(t0 + tj, pos, vel)  # type: ignore[attr-defined]
                acc += model.top_tension  # type: ignore[attr-defined]
        wall += time.perf_counter() - start
        if feed > 1 and k + 1 <= n:
            tension[k + 1] = acc / feed
    return Run(t, body, tension, angle, wall, duration)


def _stats(run: Run) -> dict[str, float]:
    keep = run.t >= TRANSIENT_S
    b = run.body[keep]
    return {
        "x_mean": float(b[:, 0].mean()),
        "z_mean": float(b[:, 2].mean()),
        "x_pp": float(np.ptp(b[:, 0])),
        "z_pp": float(np.ptp(b[:, 2])),
        "T_mean": float(run.tension[keep].mean()),
        "T_pp": float(np.ptp(run.tension[keep])),
        "angle_pp_deg": float(np.degrees(np.ptp(run.angle[keep]))),
    }


def _diff(a: Run, b: Run) -> dict[str, float]:
    keep = a.t >= TRANSIENT_S
    d = a.body[keep] - b.body[keep]
    return {
        "rms_dx": float(np.sqrt(np.mean(d[:, 0] ** 2))),
        "rms_dz": float(np.sqrt(np.mean(d[:, 2] ** 2))),
        "rms_dT": float(np.sqrt(np.mean((a.tension[keep] - b.tension[keep]) ** 2))),
    }


def _moordyn_run(case: dict, duration: float, offset: np.ndarray, ea_scale: float, dt: float,
                 feed: int = 1) -> tuple[object, Run, float]:
    """Settle and run MoorDyn with EA scaled from steel and step ``dt``; steady, run, settle wall."""
    cfg_area = math.pi * float(case["cable.diameter"]) ** 2 / 4.0
    md = MoorDynReference.from_params(case, ea=ea_scale * STEEL_E_PA * cfg_area, dt=dt)
    try:
        start = time.perf_counter()
        ref = md.settle()
        settle_wall = time.perf_counter() - start
        run = run_moving(md, duration, offset, payout=False, feed=feed)
    finally:
        md.close()
    return ref, run, settle_wall


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=60.0, help="simulated s of the moving run")
    parser.add_argument("--links", type=int, default=20)
    parser.add_argument("--moordyn-dt", type=float, default=2e-4,
                        help="MoorDyn dtM with steel EA, s (2e-4 is about its RK2 stability limit)")
    args = parser.parse_args()
    case = comparison_case(args.links)
    offset = np.asarray(case["sheave.offset"], dtype=float)

    ours = TowModel.from_params(case)
    steady = ours.settle()
    ours_dt = min(ours.cfg.dt, ours.cfg.stability_safety * ours.stability_step())
    ref, run_md, md_settle_wall = _moordyn_run(case, args.duration, offset, 1.0, args.moordyn_dt)
    print(f"case: {args.links}-link 40 m steel line, 0.5 m sphere, 3 m/s, tow point 1 m below water")
    print(f"{'steady':<10} {'trail m':>10} {'depth m':>10} {'angle deg':>10} {'tension N':>10}")
    print(f"{'ours':<10} {steady.trail_m:10.3f} {steady.depth_m:10.3f} "
          f"{steady.top_angle_deg:10.2f} {steady.top_tension_n:10.1f}")
    print(f"{'MoorDyn':<10} {ref.trail_m:10.3f} {ref.depth_m:10.3f} "
          f"{ref.top_angle_deg:10.2f} {ref.top_tension_n:10.1f}")
    print(f"{'diff %':<10} {100 * (steady.trail_m / ref.trail_m - 1):10.2f} "
          f"{100 * (steady.depth_m / ref.depth_m - 1):10.2f} "
          f"{steady.top_angle_deg - ref.top_angle_deg:10.2f} "
          f"{100 * (steady.top_tension_n / ref.top_tension_n - 1):10.2f}   (angle: deg)")
    print(f"MoorDyn settled in {ref.settle_time_s:.0f} s simulated ({md_settle_wall:.1f} s wall), "
          f"residual drift {ref.residual_drift_m_s:.1e} m/s")

    print(f"\nmoving sheave: surge {SURGE[0]} m @ {SURGE[1]} Hz, heave {HEAVE[0]} m @ {HEAVE[1]} Hz, "
          f"{args.duration:.0f} s, coupling step {COUPLING_DT} s, stats after {TRANSIENT_S:.0f} s")
    run_ours = run_moving(ours, args.duration, offset, payout=True)
    s_ours, s_md = _stats(run_ours), _stats(run_md)
    print(f"{'':<10} " + " ".join(f"{k:>12}" for k in s_ours))
    for name, st in (("ours", s_ours), ("MoorDyn", s_md)):
        print(f"{name:<10} " + " ".join(f"{v:12.4f}" for v in st.values()))
    diff = _diff(run_ours, run_md)
    print("difference ours - MoorDyn: " + ", ".join(f"{k} {v:.4f}" for k, v in diff.items()))
    # MoorDyn fed the path every 1 ms (its elastic line rings after each velocity change when fed
    # only every 10 ms), tension averaged over each 10 ms step
    _, run_fine, _ = _moordyn_run(case, args.duration, offset, 1.0, args.moordyn_dt, feed=10)
    s_fine = _stats(run_fine)
    print(f"{'MoorDyn 1ms':<10} " + " ".join(f"{v:12.4f}" for v in s_fine.values()))
    diff = _diff(run_ours, run_fine)
    print("difference ours - MoorDyn fed at 1 ms: "
          + ", ".join(f"{k} {v:.4f}" for k, v in diff.items()))

    # self-convergence: each code at half its step, same motion
    half = dict(case)
    half["sim.dt"] = 0.5 * ours_dt
    ours_half = TowModel.from_params(half)
    ours_half.settle()
    run_ours_half = run_moving(ours_half, args.duration, offset, payout=True)
    _, run_md_half, _ = _moordyn_run(case, args.duration, offset, 1.0, 0.5 * args.moordyn_dt)
    fmt = lambda d: ", ".join(f"{k} {v:.2g}" for k, v in d.items())  # noqa: E731
    print(f"self-convergence, step vs half step: ours {fmt(_diff(run_ours, run_ours_half))}; "
          f"MoorDyn {fmt(_diff(run_md, run_md_half))}")

    # a softer MoorDyn line (EA / 10, still under 0.1 % strain) allows a 3x larger step
    soft_ref, run_soft, _ = _moordyn_run(case, args.duration, offset, 0.1, 3 * args.moordyn_dt)
    print(f"MoorDyn with EA/10 (dtM {3 * args.moordyn_dt:g} s): trail {soft_ref.trail_m:.3f} m, "
          f"depth {soft_ref.depth_m:.3f} m, tension {soft_ref.top_tension_n:.1f} N; "
          f"vs steel EA {fmt(_diff(run_soft, run_md))}")

    print("\nwall s per simulated s (moving run, stepping only):")
    rows = [("ours", run_ours, f"step {ours_dt:.3g} s"),
            ("MoorDyn", run_md, f"steel EA, dtM {args.moordyn_dt:g} s"),
            ("MoorDyn", run_soft, f"EA/10, dtM {3 * args.moordyn_dt:g} s")]
    for name, run, what in rows:
        print(f"  {name:<8} {run.wall_per_sim:.5f}  ({1 / run.wall_per_sim:6.0f}x real time)  {what}")
    print(f"ratio MoorDyn / ours: {run_md.wall_per_sim / run_ours.wall_per_sim:.2f} (steel EA), "
          f"{run_soft.wall_per_sim / run_ours.wall_per_sim:.2f} (EA/10)")


if __name__ == "__main__":
    main()
