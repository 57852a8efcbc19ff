"""Payout demand against the drive's limits (tow_compensation.drive.payout_demand, shortfalls) and
the DC motor's (tow_compensation.dc_motor.motor_demand, motor_shortfalls), the batch's
undersized-winch line, and the sizing of preliminary_winch (scripts/size_winch.py)."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

from tow_bringup.batch import UNDERSIZED, simulate
from tow_common.scenario import load_scenario
from tow_compensation.dc_motor import MotorParams, motor_demand, motor_shortfalls
from tow_compensation.drive import DriveParams, payout_demand, shortfalls

ROOT = Path(__file__).resolve().parents[2]


def test_demand_of_a_sinusoid_is_the_analytic_peaks() -> None:
    """p = A sin(w t) against a constant tension F0 on mass M: speed A w, acceleration A w^2, line
    pull M A w^2 + F0 (at the crest, where a = -A w^2), power max |(M a - F0) v|."""
    amp, w, mass, f0 = 0.5, 2 * math.pi * 0.7, 600.0, 950.0
    t = np.arange(0.0, 20.0, 0.01)
    p = amp * np.sin(w * t)
    d = payout_demand(t, p, np.full_like(t, f0), mass)
    h = 0.05  # DEMAND_STEP_S: central differences under-read by (w h)^2 / 6 and / 12
    assert d.speed == pytest.approx(amp * w, rel=(w * h) ** 2 / 6 + 1e-4)
    assert d.accel == pytest.approx(amp * w * w, rel=(w * h) ** 2 / 12 + 1e-4)
    assert d.force == pytest.approx(mass * amp * w * w + f0, rel=(w * h) ** 2 / 12 + 1e-4)
    phase = np.linspace(0.0, 2 * math.pi, 200001)
    power = np.max(np.abs((-mass * amp * w * w * np.sin(phase) - f0) * amp * w * np.cos(phase)))
    assert d.power == pytest.approx(power, rel=(w * h) ** 2 / 4 + 1e-4)
    assert d.tension == f0


def test_a_sensor_quantum_in_the_setpoint_is_not_read_as_an_acceleration() -> None:
    """A 0.8 mm step (a rigorous law's angle quantum) over 10 ms samples would read 8 m/s^2 as a
    plain second difference; over the +-50 ms step it is under 0.4 m/s^2."""
    t = np.arange(0.0, 2.0, 0.01)
    p = np.where(t >= 1.0, 0.8e-3, 0.0)
    assert payout_demand(t, p, np.zeros_like(t), 600.0).accel < 0.4


def test_shortfalls_name_each_exceeded_limit_and_its_key() -> None:
    t = np.arange(0.0, 10.0, 0.01)
    p = 0.5 * np.sin(2 * math.pi * 0.7 * t)  # 2.2 m/s, 9.7 m/s^2
    big = DriveParams(speed_max=3.7, accel_max=13.7, line_pull_max=9200.0, power_max=12700.0, mass=600.0)
    small = DriveParams()  # the 9400 kg research-vessel class: 2 m/s, 5 m/s^2, 50 kN, 80 kW
    assert shortfalls(payout_demand(t, p, np.full_like(t, 950.0), big.mass), big) == []
    short = shortfalls(payout_demand(t, p, np.full_like(t, 950.0), small.mass), small)
    assert [s.split(" ")[0] for s in short] == ["speed", "acceleration", "line", "power"]
    assert "winch.drive.speed_max = 2 m/s" in short[0]
    assert "winch.drive.accel_max = 5 m/s^2" in short[1]


def test_batch_says_when_the_winch_is_undersized_and_not_when_it_is_sized() -> None:
    _, trace = simulate(load_scenario("preliminary_winch_undersized"), "simplified_sheave", 6.0)
    line = [p for p in trace.problems if p.startswith(UNDERSIZED)]
    assert len(line) == 1
    assert "winch.drive.accel_max = 5 m/s^2" in line[0] and "the drive was at its limits" in line[0]
    _, trace = simulate(load_scenario("preliminary_winch"), "simplified_sheave", 6.0)
    assert not [p for p in trace.problems if p.startswith(UNDERSIZED)]


def test_motor_demand_of_a_sinusoid_is_the_analytic_armature_peaks() -> None:
    """p = A sin(w t) against a constant tension F0 on the Table 3 motor: shaft speed
    ``W = A w cos / (r/G)``, ``i = (J alpha + b W - F0 r/G) / Kt``, ``V = R i + Ke W``; their peaks
    evaluated on a fine phase grid, against the central differences over +-50 ms."""
    m = MotorParams()
    amp, w, f0 = 0.01, 2 * math.pi * 0.7, 0.12
    t = np.arange(0.0, 20.0, 0.01)
    d = motor_demand(t, amp * np.sin(w * t), np.full_like(t, f0), m)
    per_rad = m.metres_per_motor_rad
    phase = np.linspace(0.0, 2 * math.pi, 200001)
    speed = amp * w * np.cos(phase) / per_rad
    current = (m.inertia * -amp * w * w * np.sin(phase) / per_rad + m.friction * speed
               - f0 * per_rad) / m.torque_constant
    volts = m.resistance * current + m.back_emf_constant * speed
    tol = (w * 0.05) ** 2 / 6 + 1e-4
    assert d.speed == pytest.approx(amp * w, rel=tol)
    assert d.current == pytest.approx(np.max(np.abs(current)), rel=tol)
    assert d.voltage == pytest.approx(np.max(np.abs(volts)), rel=tol)
    short = motor_shortfalls(d, m, current_max=0.5 * d.current, rate_max=10.0)
    assert short == [f"current {d.current:.3g} A > winch.current_max = {0.5 * d.current:g} A"]
    assert motor_shortfalls(d, m, current_max=2.0 * d.current, rate_max=10.0) == []


def test_batch_says_when_the_dc_motor_is_undersized() -> None:
    """flume_46cm with a 0.95 A current limit: the motor still holds the settled 0.12 N, but
    not the law's motion with the turbulent tension; the line names the current and its key."""
    _, trace = simulate(load_scenario("flume_46cm", {"winch.current_max": 0.95}),
                        "simplified_sheave", 10.0)
    [line] = [p for p in trace.problems if p.startswith(UNDERSIZED)]
    assert "> winch.current_max = 0.95 A" in line and "the motor was at its limits" in line, line
    _, trace = simulate(load_scenario("flume_46cm", {"winch.model": "ideal"}),
                        "simplified_sheave", 10.0)
    assert not [p for p in trace.problems if p.startswith(UNDERSIZED)]


def test_preliminary_winch_is_the_sizing_rule_rounded_up() -> None:
    """scripts/size_winch.py on preliminary_winch's own motion (30 s here) gives limits that the
    shipped drive meets or exceeds by at most 5 % (the values are rounded up, not tuned)."""
    sys.path.insert(0, str(ROOT / "scripts"))
    try:
        import size_winch
    finally:
        sys.path.pop(0)
    arrays, tension_none = size_winch.demand_run("preliminary_winch", "simplified_sheave", 30.0)
    values, _ = size_winch.size(arrays, tension_none)
    shipped = DriveParams.from_params(load_scenario("preliminary_winch").params("winch_driver"))
    for key in ("mass", "speed_max", "accel_max", "line_pull_max", "power_max"):
        assert values[key] <= getattr(shipped, key) <= 1.05 * values[key], key
