"""Benchmark: per-sample cost of the input guards (spike guard, heave drift check) beside the
2 ms live budget of the /ship/imu -> /winch/setpoint path (bench_graph_latency.py).

Times, on a 4 cm / 2 s heave at 100 Hz after warm-up, microseconds per sample (median of
``--rounds`` rounds):

* :meth:`HeaveEstimator.step` (the IMU path's estimator, flume-scale filter) as shipped, with the
  spike guard off (``SpikeGuard(floor=inf)``: every sample still offered), and with the drift
  check off too (``max_drift`` huge: the low-pass still runs; its cost is its three stages);
* :meth:`ImuToSheave.on_pose` (the pose path) as shipped and with its spike guard off;
* :meth:`Compensator.observe_angle` (Rigorous Waterline, a 100 Hz tow-line angle) as shipped and
  with its angle guard off (``compensator.ANGLE_GUARD``);
* :meth:`Winch.offer_tension` (the tension feed-forward's load-cell sample, preliminary_winch's
  drive) as shipped and with its tension guard off (``winch.TENSION_GUARD``).

Run: ``.venv/bin/python benchmarks/bench_input_guards.py [--samples 20000] [--rounds 5]``.
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
from collections.abc import Callable, Sequence

from bench_predictor import _time

from tow_common.scenario import load_scenario
from tow_compensation import compensator as compensator_module
from tow_compensation import winch as winch_module
from tow_compensation.compensator import Compensator
from tow_compensation.heave_estimator import HeaveEstimator, HeaveFilterConfig
from tow_compensation.imu_to_sheave import ImuToSheave
from tow_compensation.spike_guard import SpikeGuard

BUDGET_US = 2000.0  #: the live path's p99 target, us
DT = 0.01  #: s, 100 Hz
G = 9.80665
LEVEL = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
FLUME = HeaveFilterConfig(adaptive=False, cutoff_period=10.0, gravity_window=10.0,
                          max_displacement=0.2, max_rate=0.5, max_horizontal=0.2, max_drift=0.005)
WARM = 4000  #: samples before timing (40 s: past the flume filter's 37 s warm-up)


def _accel(k: int) -> tuple[float, float, float]:
    return (0.0, 0.0, G - 0.04 * math.pi**2 * math.sin(math.pi * k * DT))


def _heave(spikes: bool, drift: bool) -> Callable[[int], object]:
    est = HeaveEstimator(FLUME if drift else HeaveFilterConfig(**{**FLUME.__dict__, "max_drift": 1e9}))
    if not spikes:
        est.spikes = SpikeGuard(floor=math.inf)
    for k in range(WARM):
        est.step(k * DT, LEVEL, _accel(k))
    assert est.ready, est.status().message
    return lambda k: est.step(k * DT, LEVEL, _accel(k))


def _pose(spikes: bool) -> Callable[[int], object]:
    core = ImuToSheave.from_params({"sheave.offset": [-5.5, 0.0, 2.5]})
    if not spikes:
        core._pose_spikes = SpikeGuard(floor=math.inf)
    q = [0.0, 0.0, 0.0, 1.0]
    return lambda k: core.on_pose(k * DT, [0.0, 0.0, 0.04 * math.sin(math.pi * k * DT)], q)


def _guarded(module: object, name: str, on: bool, step: Callable[[int], object]) -> Callable[[int], object]:
    """``step`` run with ``module.name`` (a guard's off switch) set to ``on``."""
    def run(k: int) -> object:
        saved = getattr(module, name)
        setattr(module, name, on)
        try:
            return step(k)
        finally:
            setattr(module, name, saved)
    return run if not on else step


def _angle(on: bool) -> Callable[[int], object]:
    comp = Compensator.from_params({"sheave.height_above_waterline": 2.5,
                                    "compensator.nominal_tow_angle_deg": 25.0}, "rigorous_waterline")
    return _guarded(compensator_module, "ANGLE_GUARD", on, lambda k: comp.observe_angle(
        k * DT, math.radians(25.0 + math.sin(0.785 * k * DT))))


def _tension(on: bool) -> Callable[[int], object]:
    params = load_scenario("preliminary_winch", {"winch.tension_feedforward": True}).params("winch_driver")
    winch = winch_module.Winch.from_params(params)
    return _guarded(winch_module, "TENSION_GUARD", on,
                    lambda k: winch.offer_tension(k * DT, 950.0 + 50.0 * math.sin(4.4 * k * DT)))


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=20000)
    ap.add_argument("--rounds", type=int, default=5)
    args = ap.parse_args(argv)
    cases: list[tuple[str, Callable[[], Callable[[int], object]], int]] = [
        ("HeaveEstimator.step, as shipped", lambda: _heave(True, True), WARM),
        ("HeaveEstimator.step, spike guard off", lambda: _heave(False, True), WARM),
        ("HeaveEstimator.step, spike guard and drift check off", lambda: _heave(False, False), WARM),
        ("ImuToSheave.on_pose, as shipped", lambda: _pose(True), 0),
        ("ImuToSheave.on_pose, spike guard off", lambda: _pose(False), 0),
        ("Compensator.observe_angle, as shipped", lambda: _angle(True), 0),
        ("Compensator.observe_angle, angle guard off", lambda: _angle(False), 0),
        ("Winch.offer_tension, as shipped", lambda: _tension(True), 0),
        ("Winch.offer_tension, tension guard off", lambda: _tension(False), 0),
    ]
    print(f"bench_input_guards: {args.samples} samples at 100 Hz, median of {args.rounds} rounds; "
          f"live budget {BUDGET_US:.0f} us")
    print(f"{'case':<56} {'us/sample':>10}")
    for name, make, start in cases:
        runs = []
        for _ in range(args.rounds):
            step = make()
            runs.append(_time(step, start, args.samples))
        print(f"{name:<56} {statistics.median(runs):>10.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
