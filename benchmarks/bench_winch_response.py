"""Characterise the winch PD loop (paper section IV, Table 3): step and frequency response.

Run: ``.venv/bin/python benchmarks/bench_winch_response.py [-p key=value ...]``

Prints, for the Table 3 gains and the tuned set ``tuned_0p12s`` (docs/winch.md):
- the analytic second-order figures (L = 0, continuous time, no quantisation): wn, zeta;
- small (linear) and large (saturating) step responses from the simulated loop: 0-90% rise time,
  10-90% rise time, overshoot, settling time (band 2% or one encoder count, whichever is wider),
  final error, peak current;
- the frequency response of payout against a sinusoidal setpoint (with its velocity field),
  0.05 to 5 Hz: gain in dB and phase lag in degrees;
- the Table 3 small-step rise time against the supply voltage (the one assumption that sets it);
- the wall time per simulated second (the 1 kHz loop in Python);
- the position-loop stability check (``winch_stability``): the critical gain of the Table 3 motor
  and of ``preliminary_winch``'s drive at several delays, and the time the check and the search
  for the stable gain take.
Setpoints are direct commands every 1 ms (no setpoint guard), no line tension.
"""

from __future__ import annotations

import argparse
import math
import time
from dataclasses import replace
from typing import Any

import numpy as np
import yaml

from tow_common.scenario import load_scenario
from tow_compensation.winch import GAIN_SETS, Winch, WinchConfig
from tow_compensation.winch_stability import (
    analysis_tick,
    dc_motor_plant,
    drive_plant,
    largest_stable_kp,
    position_loop,
)

SMALL_STEP = 0.005  # m (29 counts: linear range for both gain sets)
MEDIUM_STEP = 0.02  # m (115 counts: tuned set saturates, Table 3 just does not)
LARGE_STEP = 0.10  # m (573 counts: saturates the duty)
FREQUENCIES = (0.05, 0.1, 0.2, 0.5, 1.0, 2.0, 3.0, 5.0)  # Hz
SINE_AMPLITUDE = 0.005  # m (29 counts; the duty stays below 1 up to 5 Hz)


def second_order(params: dict[str, Any]) -> tuple[float, float, float]:
    """(wn rad/s, zeta, t90 s) of ``R J th'' + (R b + Kt Ke + Kt Kd) th' + Kt Kp th = Kt Kp ref``."""
    w = Winch.from_params(params)
    m, cfg = w.motor, w.config
    n = m.encoder_counts_per_rev / (2.0 * math.pi) / m.gear_ratio
    Kp, Kd = cfg.kp * m.supply_voltage * n, cfg.kd * m.supply_voltage * n
    a2 = m.resistance * m.inertia
    a1 = m.resistance * m.friction + m.torque_constant * (m.back_emf_constant + Kd)
    a0 = m.torque_constant * Kp
    wn = math.sqrt(a0 / a2)
    zeta = a1 / (2.0 * math.sqrt(a0 * a2))
    t = np.linspace(0.0, 3.0, 300001)
    s1, s2 = np.roots([a2, a1, a0])
    y = np.real(1.0 + (s2 * np.exp(s1 * t) - s1 * np.exp(s2 * t)) / (s1 - s2))
    return wn, zeta, float(t[np.argmax(y >= 0.9)])


def step_response(params: dict[str, Any], size: float, duration: float = 2.0) -> dict[str, float]:
    w = Winch.from_params(params)
    w.advance(0.0)
    w.command(size, 0.0)
    n = round(duration * w.config.control_rate)
    dt = w.config.dt
    t = np.empty(n)
    y = np.empty(n)
    i_peak = duty_peak = 0.0
    for k in range(n):
        s = w.advance((k + 1) * dt)
        t[k], y[k] = s.t, s.true_payout
        i_peak = max(i_peak, abs(s.current))
        duty_peak = max(duty_peak, abs(s.duty))
    r = y / size
    t90 = t[np.argmax(r >= 0.9)] if np.any(r >= 0.9) else math.nan
    t10 = t[np.argmax(r >= 0.1)] if np.any(r >= 0.1) else math.nan
    band = max(0.02, w.motor.metres_per_count / size)  # 2%, but at least one encoder count
    outside = np.nonzero(np.abs(r - 1.0) > band)[0]
    settle = (
        t[outside[-1] + 1]
        if outside.size and outside[-1] + 1 < n
        else (t[0] if not outside.size else math.nan)
    )
    return {
        "t90": t90,
        "t10_90": t90 - t10,
        "overshoot_pct": max(0.0, (float(np.max(r)) - 1.0) * 100.0),
        "settle_2pct": settle,
        "final_err_mm": (y[-1] - size) * 1e3,
        "i_peak": i_peak,
        "duty_peak": duty_peak,
    }


def frequency_response(
    params: dict[str, Any], f: float, amplitude: float = SINE_AMPLITUDE
) -> tuple[float, float]:
    """(gain dB, phase lag deg) of true payout vs setpoint at ``f`` Hz, from whole cycles."""
    w = Winch.from_params(params)
    dt = w.config.dt
    w.advance(0.0)
    omega = 2.0 * math.pi * f
    periods_settle = 1 if f < 0.5 else 3
    periods_measure = 2 if f < 0.5 else 5
    n0 = round(periods_settle / f / dt)
    n1 = round(periods_measure / f / dt)
    ys = np.empty(n1)
    ts = np.empty(n1)
    for k in range(n0 + n1):
        tk = k * dt
        w.command(amplitude * math.sin(omega * tk), amplitude * omega * math.cos(omega * tk))
        s = w.advance(tk + dt)
        if k >= n0:
            ys[k - n0], ts[k - n0] = s.true_payout, s.t
    # the sample at ts[j] responds to the setpoint held from ts[j]-dt: project on sin/cos at ts
    c = 2.0 / n1 * np.sum(ys * np.cos(omega * ts))
    s_ = 2.0 / n1 * np.sum(ys * np.sin(omega * ts))
    gain = math.hypot(c, s_) / amplitude
    # y = A g sin(wt - lag) = A g (sin wt cos lag - cos wt sin lag)
    lag = math.degrees(math.atan2(-c, s_))
    return 20.0 * math.log10(gain), lag


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("-p", action="append", default=[], help="winch.key=value override (YAML value)")
    args = ap.parse_args()
    base: dict[str, Any] = {}
    for item in args.p:
        key, _, value = item.partition("=")
        base[key] = yaml.safe_load(value)
    w0 = Winch.from_params(base)
    m = w0.motor
    print(
        f"motor: Table 3, supply {m.supply_voltage} V, drum radius {m.drum_radius} m, gear {m.gear_ratio}, "
        f"{m.encoder_counts_per_rev} counts/rev = {m.metres_per_count * 1e3:.4f} mm/count, "
        f"control {w0.config.control_rate:.0f} Hz, current_max {w0.config.current_max} A"
    )
    wnl = (
        m.torque_constant
        * m.supply_voltage
        / (m.resistance * m.friction + m.torque_constant * m.back_emf_constant)
    )
    print(
        f"no-load speed at full duty {wnl:.2f} rad/s = {wnl * m.metres_per_motor_rad:.3f} m/s; "
        f"stall torque {m.torque_constant * m.supply_voltage / m.resistance * 1e3:.2f} mN m "
        f"(holds {m.torque_constant * m.supply_voltage / m.resistance / m.metres_per_motor_rad:.3f} N "
        "of line tension)"
    )
    sets = {name: {**base, "winch.gain_set": name} for name in GAIN_SETS}
    print("\nstep response (simulated loop; 90% rise from the step instant; settling band 2% or 1 count)")
    print(
        f"{'gains':12s} {'kp':>7s} {'kd':>8s} {'step':>7s} {'t90 s':>7s} {'t10-90':>7s} {'ovs %':>6s} "
        f"{'settle':>7s} {'err mm':>7s} {'i_pk A':>6s} {'duty':>5s} | analytic wn, zeta, t90"
    )
    print("  (duty = peak |duty|; below 1 in a large step: the current limit capped the voltage)")
    for name, p in sets.items():
        cfg = Winch.from_params(p).config
        wn, zeta, t90a = second_order(p)
        for size in (SMALL_STEP, MEDIUM_STEP, LARGE_STEP):
            r = step_response(p, size)
            print(
                f"{name:12s} {cfg.kp:7.4f} {cfg.kd:8.5f} {size * 1e3:5.0f}mm {r['t90']:7.3f} "
                f"{r['t10_90']:7.3f} {r['overshoot_pct']:6.2f} {r['settle_2pct']:7.3f} "
                f"{r['final_err_mm']:7.3f} {r['i_peak']:6.2f} {r['duty_peak']:5.2f}"
                + (f" | {wn:.2f} rad/s, {zeta:.3f}, {t90a:.3f} s" if size == SMALL_STEP else "")
            )
    print(f"\nfrequency response, setpoint {SINE_AMPLITUDE * 1e3:.0f} mm sine with its velocity field")
    variants = {
        "table3": sets["table3"],
        "table3+ff": {**sets["table3"], "winch.velocity_feedforward": 1.0},
        "tuned_0p12s": sets["tuned_0p12s"],
    }
    print(f"{'f Hz':>6s} " + " ".join(f"{n + ' dB':>16s} {'lag deg':>8s}" for n in variants))
    for f in FREQUENCIES:
        cells = []
        for p in variants.values():
            g, lag = frequency_response(p, f)
            cells.append(f"{g:16.2f} {lag:8.1f}")
        print(f"{f:6.2f} " + " ".join(cells))
    print("\nTable 3 gains, small-step t90 against the supply voltage (information only)")
    for v in (6.0, 12.0, 24.0, 48.0):
        r = step_response({**sets["table3"], "winch.supply_voltage": v}, SMALL_STEP)
        print(f"  {v:5.1f} V: t90 {r['t90']:.3f} s, overshoot {r['overshoot_pct']:.1f} %")
    w = Winch.from_params(base)
    w.advance(0.0)
    w.command(0.01, 0.0)
    t0 = time.perf_counter()
    for k in range(1, 101):
        w.advance(k * 0.01)
    wall = time.perf_counter() - t0
    print(
        f"\nspeed: {wall * 1e3:.1f} ms wall per simulated second ({wall * 1e6 / 1000:.1f} us per 1 ms tick)"
    )
    stability()
    return 0


def stability() -> None:
    """The critical position gain of each loop and what the check costs (fresh caches each)."""
    print("\nposition-loop stability (winch_stability): critical gain, check time, search time")
    motor = WinchConfig.from_params({})
    drive = WinchConfig.from_params(load_scenario("preliminary_winch").params("winch_driver"))
    loops = [("Table 3 motor", "duty/count", lambda: dc_motor_plant(motor.motor, motor.dt),
              motor.kp, motor.kd, 10.0)]
    loops += [(f"drive, delay {d:g} s", "1/s",
               lambda d=d: drive_plant(replace(drive.drive, delay=d), analysis_tick(drive.dt, d)),
               drive.drive.kp, 0.0, 1e4)
              for d in (0.01, 0.1, 0.3, 1.0)]
    for name, unit, plant_of, kp, kd, above in loops:
        position_loop.cache_clear()
        t0 = time.perf_counter()
        plant = plant_of()
        poles = position_loop(plant, kp, kd, 0.0)
        check = time.perf_counter() - t0
        t0 = time.perf_counter()
        limit = largest_stable_kp(plant, above, kd, 0.0)
        search = time.perf_counter() - t0
        print(f"  {name:20s} kp {kp:g} {unit}: {'stable' if poles.stable else 'UNSTABLE'} "
              f"(|z| {poles.radius:.6f}); critical kp {limit:.4g} {unit}; check {check * 1e3:.2f} ms, "
              f"search {search * 1e3:.0f} ms")


if __name__ == "__main__":
    raise SystemExit(main())
