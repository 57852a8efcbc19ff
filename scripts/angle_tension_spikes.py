"""What a spike of the tow-line angle or of the load-cell tension does to the winch (docs/reliability.md).

In-process ``tow batch`` runs (:func:`tow_bringup.batch.simulate`) with a fault put into the
sensor's reading and nothing else:

* **angle**: the measured angle (``tow_sim.angle_sensor.AngleSensor.measure``, what ``/tow/angle``
  carries) is ``--angle-spike-deg`` higher for one sample, or for three, from ``--at`` s; Rigorous
  Sheave and Rigorous Waterline, each with ``compensator.angle_estimator`` ``measured``, ``mean``
  and ``shift``. Against the same run without the fault: the largest setpoint and payout change
  (m), and whether any status the compensator returned in the faulty window was not OK.
* **tension**: the load cell's sample the tension feed-forward reads (``winch.tension_feedforward:
  true``) is ``--tension-factor`` times the true top tension for one sample, or for
  ``--burst-s`` s; the drum's plant is loaded with the true tension (a sensor glitch is not a
  load: on a ship the drive feels the real line). Against the same run without the fault: the
  largest drum payout change (m) and the ``tension`` status during the fault.

``--guards off`` runs every case with the angle and tension guards disabled (what shipped before
them); ``on`` (default) as configured. One Markdown table to stdout.

    PYTHONPATH=src .venv/bin/python scripts/angle_tension_spikes.py [--guards on|off] [--duration 15]
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from typing import Any

import numpy as np

from tow_bringup import batch
from tow_common.health import Level
from tow_common.scenario import load_scenario
from tow_compensation import compensator as compensator_module
from tow_compensation import winch as winch_module
from tow_sim.angle_sensor import AngleSensor

ANGLE_CASES = (("preliminary", "rigorous_sheave"), ("preliminary", "rigorous_waterline"),
               ("flume_46cm", "rigorous_sheave"), ("flume_46cm", "rigorous_waterline"))
ESTIMATORS = ("measured", "mean", "shift")
TENSION_CASES = ("preliminary_winch", "flume_46cm")


@contextmanager
def _angle_fault(start: float, samples: int, offset: float) -> Iterator[None]:
    """The angle sensor reads ``offset`` rad more for ``samples`` samples from ``start`` s."""
    original = AngleSensor.measure
    left = [samples]

    def measure(self: AngleSensor, t: float, true_angle: float) -> float | None:
        value = original(self, t, true_angle)
        if value is not None and t >= start - 1e-9 and left[0] > 0:
            left[0] -= 1
            return value + offset
        return value

    AngleSensor.measure = measure  # type: ignore[method-assign]
    try:
        yield
    finally:
        AngleSensor.measure = original  # type: ignore[method-assign]


@contextmanager
def _tension_fault(start: float, end: float, factor: float) -> Iterator[list[tuple[float, int]]]:
    """The tension feed-forward's load-cell samples stamped in [start, end) read ``factor`` times
    the top tension; the plant still feels the true tension. Yields the (time, tension status level)
    seen after each step."""
    original = winch_module.Winch.run_to
    levels: list[tuple[float, int]] = []

    def run_to(self: winch_module.Winch, t_end: float, line_tension_n: float = 0.0,
               tension_stamp: float | None = None) -> None:
        if tension_stamp is not None and start - 1e-9 <= tension_stamp < end - 1e-9:
            measured = factor * line_tension_n
            # the load cell's sample as the winch driver gives it, then the plant on the truth
            offer = getattr(self, "offer_tension", None)  # (before the guard: the samples as they came)
            if offer is not None:
                offer(tension_stamp, measured)
            else:
                self._tension_samples.append((tension_stamp, measured))
            original(self, t_end, line_tension_n, None)
        else:
            original(self, t_end, line_tension_n, tension_stamp)
        if self.config.tension_feedforward:
            levels.append((t_end, int(self._tension_health().level)))

    winch_module.Winch.run_to = run_to  # type: ignore[method-assign]
    try:
        yield levels
    finally:
        winch_module.Winch.run_to = original  # type: ignore[method-assign]


@contextmanager
def _guards(on: bool) -> Iterator[None]:
    """The angle and tension spike guards as configured (``on``), or disabled."""
    saved = (getattr(compensator_module, "ANGLE_GUARD", None), getattr(winch_module, "TENSION_GUARD", None))
    if not on:
        compensator_module.ANGLE_GUARD = False  # type: ignore[attr-defined]
        winch_module.TENSION_GUARD = False  # type: ignore[attr-defined]
    try:
        yield
    finally:
        compensator_module.ANGLE_GUARD, winch_module.TENSION_GUARD = saved  # type: ignore[attr-defined]


@contextmanager
def _statuses() -> Iterator[list[tuple[float, int, bool]]]:
    """(t, worst level, holding) of every setpoint the compensator returns."""
    original = compensator_module.Compensator.update
    seen: list[tuple[float, int, bool]] = []

    def update(self: Any, t: float, *args: Any, **kwargs: Any) -> Any:
        sp = original(self, t, *args, **kwargs)
        seen.append((float(t), max(int(h.level) for h in sp.health), sp.holding))
        return sp

    compensator_module.Compensator.update = update  # type: ignore[method-assign]
    try:
        yield seen
    finally:
        compensator_module.Compensator.update = original  # type: ignore[method-assign]


def _run(scenario: str, method: str, duration: float, overrides: dict[str, Any]) -> batch.RunTrace:
    return batch.simulate(load_scenario(scenario, overrides), method, duration)[1]


def _differ(a: batch.RunTrace, b: batch.RunTrace) -> tuple[float, float, float]:
    """Largest |setpoint|, |payout| and |body z| difference (m)."""
    return (float(np.max(np.abs(np.asarray(a.setpoint) - np.asarray(b.setpoint)))),
            float(np.max(np.abs(np.asarray(a.payout) - np.asarray(b.payout)))),
            float(np.max(np.abs(np.asarray(a.body)[:, 2] - np.asarray(b.body)[:, 2]))))


def angle_table(duration: float, at: float, spike_deg: float) -> list[str]:
    rows = ["| scenario | method | angle_estimator | fault | setpoint off (m) | payout off (m) | "
            "body z off (m) | compensator statuses in the fault's 0.5 s |",
            "|---|---|---|---|---|---|---|---|"]
    for scenario, method in ANGLE_CASES:
        for estimator in ESTIMATORS:
            overrides = {"compensator.angle_estimator": estimator}
            clean = _run(scenario, method, duration, overrides)
            for samples in (1, 3):
                with _angle_fault(at, samples, math.radians(spike_deg)), _statuses() as seen:
                    faulty = _run(scenario, method, duration, overrides)
                window = [(lv, hold) for t, lv, hold in seen if at - 1e-9 <= t < at + 0.5]
                worst = max(lv for lv, _ in window)
                held = sum(hold for _, hold in window)
                status = ("all OK" if worst == Level.OK else
                          f"worst {Level(worst).name}, {held} holding")
                sp, po, body = _differ(clean, faulty)
                rows.append(f"| {scenario} | {method} | {estimator} | +{spike_deg:g} deg x {samples} | "
                            f"{sp:.4g} | {po:.4g} | {body:.4g} | {status} |")
            print(rows[-1], file=sys.stderr, flush=True)
    return rows


def tension_table(duration: float, at: float, factor: float, burst_s: float) -> list[str]:
    rows = ["| scenario | fault | drum payout off (m) | body z off (m) "
            "| tension status in the fault's 0.5 s |",
            "|---|---|---|---|---|"]
    for scenario in TENSION_CASES:
        overrides = {"winch.tension_feedforward": True}
        clean = _run(scenario, "simplified_sheave", duration, overrides)
        for label, length in (("1 sample", 1e-3), (f"{burst_s:g} s burst", burst_s)):
            with _tension_fault(at, at + length, factor) as levels:
                faulty = _run(scenario, "simplified_sheave", duration, overrides)
            window = [lv for t, lv in levels if at - 1e-9 <= t < at + 0.5]
            worst = max(window)
            status = "all OK" if worst == Level.OK else f"worst {Level(worst).name}"
            _, po, body = _differ(clean, faulty)
            rows.append(f"| {scenario} | {factor:g} x tension, {label} | {po:.4g} | {body:.4g} | {status} |")
            print(rows[-1], file=sys.stderr, flush=True)
    return rows


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--guards", choices=("on", "off"), default="on")
    ap.add_argument("--duration", type=float, default=15.0)
    ap.add_argument("--at", type=float, default=10.0, help="s: time of the fault")
    ap.add_argument("--angle-spike-deg", type=float, default=20.0)
    ap.add_argument("--tension-factor", type=float, default=5.0)
    ap.add_argument("--burst-s", type=float, default=0.1)
    ap.add_argument("--only", choices=("angle", "tension"), default=None)
    args = ap.parse_args(argv)
    with _guards(args.guards == "on"):
        if args.only != "tension":
            print("\n".join(angle_table(args.duration, args.at, args.angle_spike_deg)))
        if args.only != "angle":
            print("\n".join(tension_table(args.duration, args.at, args.tension_factor, args.burst_s)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
