"""Drift of the IMU heave estimate: an accelerometer bias that changes while the estimate is ok.

References independent of the code under test: the analytic gain of the drift low-pass, the rms
of a sinusoid, the true heave of the simulated motion, and the same estimator with the drift check
turned off (what the ship had before).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_heave_reacquisition import _jonswap

from tow_common.health import Level
from tow_common.scenario import ScenarioError
from tow_compensation.heave_drift import DRIFT_ORDER, DRIFT_PERIODS, HeaveDriftMonitor
from tow_compensation.heave_estimator import (
    OK,
    REACQUIRING,
    HeaveEstimator,
    HeaveFilterConfig,
    baseline_motion_and_offset,
    hann_weights,
)

G = 9.80665
MG = 1e-3 * G  # m/s^2
LEVEL = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
#: The flume-scale filter of the fault matrix: fixed 10 s cut-off for a 4 cm / 2 s motion, and a
#: drift tolerance of 5 mm + 0.1 Hs for it (the 0.1 m default is ship scale).
FLUME = HeaveFilterConfig(adaptive=False, cutoff_period=10.0, gravity_window=10.0,
                          max_displacement=0.2, max_rate=0.5, max_horizontal=0.2, max_drift=0.005)


def test_drift_low_pass_passes_a_wave_by_its_analytic_gain() -> None:
    # z = A sin(w t), its rate A w cos(w t): T_z = T, and the slow part is the wave through
    # (1 + (w / w_d)^2)^(-order / 2), w / w_d = DRIFT_PERIODS
    A, T, dt = 1.0, 8.0, 0.05
    mon = HeaveDriftMonitor(max_drift=1e9, max_drift_fraction=0.0, time_constant=120.0)
    t = np.arange(0.0, 400.0, dt)
    d = []
    for ti in t[1:]:
        w = 2 * math.pi / T
        mon.update(dt, A * math.sin(w * ti), A * w * math.cos(w * ti), 1.0)  # 1 s: T_z rules
        d.append(mon.offset)
    steady = np.abs(np.array(d)[t[1:] > 200.0]).max()
    expected = A * (1.0 + DRIFT_PERIODS**2) ** (-DRIFT_ORDER / 2)
    assert steady == pytest.approx(expected, rel=0.03)


def test_significant_heave_of_a_sinusoid_is_four_rms() -> None:
    A, T, dt = 0.5, 6.0, 0.02
    mon = HeaveDriftMonitor(max_drift=1e9, max_drift_fraction=0.0, time_constant=60.0)
    w = 2 * math.pi / T
    for ti in np.arange(dt, 600.0, dt):
        mon.update(dt, A * math.sin(w * ti), A * w * math.cos(w * ti), T)
    assert mon.hs == pytest.approx(4 * A / math.sqrt(2), rel=0.02)
    assert mon.period == pytest.approx(T, rel=0.02)


def test_a_steady_offset_is_a_drift_once_beyond_the_tolerance() -> None:
    mon = HeaveDriftMonitor(max_drift=0.1, max_drift_fraction=0.0, time_constant=60.0)
    assert all(mon.update(0.1, 0.09, 0.0, 5.0) is None for _ in range(1000))
    assert mon.offset == pytest.approx(0.09)
    mon.reset()
    found = [mon.update(0.1, 0.2, 0.0, 5.0) for _ in range(1000)]
    first = next(d for d in found if d is not None)
    assert first.offset > 0.1 and first.tolerance == pytest.approx(0.1)


@pytest.mark.parametrize("periods, bound_ug", [(5.3, 25.0), (10.2, 1.5)])
def test_baseline_fit_with_offset_recovers_the_offset_and_the_wave(periods: float, bound_ug: float
                                                                   ) -> None:
    # a 4 cm / 2 s wave plus a 1 mg offset and nonzero integration constants: the fitted offset
    # within bound_ug micro-g, better than the plain Hann mean of the accelerations, and the
    # motion in the window's middle within a millimetre
    A, w, b = 0.04, math.pi, 1.0 * MG
    t = np.arange(0.0, 2.0 * periods + 1e-9, 0.01)
    accel = np.column_stack([np.zeros_like(t), np.zeros_like(t), -A * w * w * np.sin(w * t + 0.3) + b])
    disp, vel, offset = baseline_motion_and_offset(t, accel)
    assert abs(offset[2] - b) < bound_ug * 1e-6 * G
    weights = hann_weights(t)
    assert abs(offset[2] - b) < abs(weights @ accel[:, 2] / weights.sum() - b)
    mid = t.size // 2
    assert disp[mid, 2] == pytest.approx(A * math.sin(w * t[mid] + 0.3), abs=1e-3)
    assert vel[mid, 2] == pytest.approx(A * w * math.cos(w * t[mid] + 0.3), abs=3e-3)


def _run(cfg: HeaveFilterConfig, w: np.ndarray, amp: np.ndarray, phase: np.ndarray, rate: float,
         t_end: float, t_step: float, bias: float) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                             list[str], list[str], HeaveEstimator]:
    """A level IMU heaving ``sum amp sin(w t + phase)``; ``bias`` (m/s^2) added to its z reading
    from ``t_step``. Returns stamps, the estimate (NaN while not valid), the truth, the states,
    the status messages and the estimator."""
    est = HeaveEstimator(cfg)
    t = np.arange(0.0, t_end, 1.0 / rate)
    phases = np.outer(t, w) + phase
    z = np.sin(phases) @ amp
    a = -np.sin(phases) @ (amp * w * w)
    out, states, messages = np.full(t.size, np.nan), [], []
    for i, ti in enumerate(t):
        f = (0.0, 0.0, G + float(a[i]) + (bias if ti >= t_step else 0.0))
        if est.step(float(ti), LEVEL, f):
            out[i] = est.displacement[2]
        states.append(est.state)
        if ti >= t_step and est.state != OK and not messages:
            messages.append(est.status().message)
    return t, out, z, states, messages, est


FLUME_WAVE = (np.array([math.pi]), np.array([0.04]), np.array([0.3]))


def test_flume_bias_step_is_an_error_then_refitted() -> None:
    # 1 mg on z 100 s in (ok since 37 s): unchecked it is 50 mm of heave error on a 40 mm motion
    # at ok for the whole transient; checked, the estimate is withheld (ERROR naming the key)
    # within 3 wave periods of the step (5.3 s: the low-pass at 4 T_z lags the 4.8 s peak) and
    # ok again 2 x 5 design periods later within the estimator's own error
    t, out, z, states, messages, est = _run(FLUME, *FLUME_WAVE, 100.0, 160.0, 100.0, 1.0 * MG)
    _, free, _, free_states, _, _ = _run(
        HeaveFilterConfig(**{**FLUME.__dict__, "max_drift": 1e9}), *FLUME_WAVE, 100.0, 160.0, 100.0,
        1.0 * MG)
    after = t >= 100.0
    assert all(s == OK for s, a in zip(free_states, after, strict=True) if a)
    assert np.nanmax(np.abs(free - z)[after]) > 0.045, "the unchecked transient is the reference"
    assert est.drifts == 1
    held = t[after & np.isnan(out)]
    assert held.size and held[0] - 100.0 < 6.0, "not withheld within 3 wave periods of the step"
    assert "heave estimate drifting" in messages[0] and "heave.max_drift" in messages[0]
    assert REACQUIRING in states
    before = np.nanmax(np.abs(out - z)[(t > 50.0) & (t < 100.0)])
    back = after & (t > held[-1] + 1.0)
    assert np.isfinite(out[back]).all(), "not ok again after the re-fit"
    assert np.nanmax(np.abs(out - z)[back]) < 1.5 * before + 1e-3


def test_flume_without_a_step_has_no_drift() -> None:
    _, _, _, states, _, est = _run(FLUME, *FLUME_WAVE, 100.0, 400.0, math.inf, 0.0)
    assert est.drifts == 0 and states[-1] == OK
    assert est.status().level == Level.OK


@pytest.mark.parametrize("hs, tp, seed", [(2.0, 8.0, 11), (3.0, 11.0, 12)])
def test_ship_sea_bias_step_is_caught_and_the_estimate_recovers(hs: float, tp: float, seed: int
                                                                ) -> None:
    # the default bank in a JONSWAP sea: 1 mg on z after the warm-up; held within 4 mean periods
    # of the displacement (T_z, the drift low-pass's), ok again with the estimator's own accuracy
    # (at most 1.5 x its error before the step)
    w, amp, ph = _jonswap(hs, tp, seed)
    t, out, z, _, messages, est = _run(HeaveFilterConfig(), w, amp, ph, 20.0, 1300.0, 800.0,
                                       1.0 * MG)
    period = est.drift.period
    after = t >= 800.0
    held = t[after & np.isnan(out)]
    assert est.drifts == 1 and held.size, messages
    assert held[0] - 800.0 < 4.0 * period
    before = np.nanmax(np.abs(out - z)[(t > 650.0) & (t < 800.0)])
    back = after & (t > held[-1] + 1.0)
    assert np.isfinite(out[back]).all()
    assert np.nanmax(np.abs(out - z)[back]) < 1.5 * before


@pytest.mark.parametrize("seas, heading", [([(1.5, 7.0, 21)], 45.0), ([(0.5, 14.0, 22)], 90.0),
                                           ([(1.5, 6.0, 23), (1.5, 16.0, 24)], 0.0)])
def test_ship_seas_with_noise_raise_no_drift_in_an_hour(seas: list[tuple[float, float, int]],
                                                        heading: float) -> None:
    # a wind sea, a low swell, and a swell under a wind sea (where the acceleration's mean period,
    # 3.8 s, had let the low-pass pass the 16 s swell: 35 drifts an hour), with a MEMS
    # accelerometer's 60 ug/sqrt(Hz) white noise at 20 Hz on every axis; surge and sway are the
    # heave's spectrum times |cos|, |sin| of the wave heading with phases of their own (a beam sea:
    # a quiet surge, noise only; head seas: a quiet sway; on the heave's T_z the surge of the
    # third sea had called 31 drifts an hour)
    parts = [_jonswap(hs, tp, seed) for hs, tp, seed in seas]
    w, amp, ph = (np.concatenate([p[k] for p in parts]) for k in range(3))
    rng = np.random.default_rng(seas[0][2])
    scale = (abs(math.cos(math.radians(heading))), abs(math.sin(math.radians(heading))), 1.0)
    phases = (rng.uniform(0, 2 * math.pi, w.size), rng.uniform(0, 2 * math.pi, w.size), ph)
    est = HeaveEstimator(HeaveFilterConfig())
    sigma = 60e-6 * G * math.sqrt(20.0 / 2.0)
    t = np.arange(0.0, 4200.0, 0.05)
    a = [-np.sin(np.outer(t, w) + phases[k]) @ (scale[k] * amp * w * w)
         + sigma * rng.standard_normal(t.size) for k in range(3)]
    for i, ti in enumerate(t):
        est.step(float(ti), LEVEL, (float(a[0][i]), float(a[1][i]), G + float(a[2][i])))
    assert est.state == OK and est.drifts == 0, est.status().message


def _run_surge(cfg: HeaveFilterConfig, surge_hs: float, fault: str, size: float
               ) -> tuple[np.ndarray, np.ndarray, list[str], HeaveEstimator]:
    """A level IMU in a 2 m / 8 s sea with a surge of significant height ``surge_hs`` m (0: a beam
    sea, the surge axis quiet); from 800 s ``fault``: ``"bias"`` adds ``size`` m/s^2 to the x
    reading, ``"speed"`` the ship's speed changes by ``size`` m/s over 60 s (a constant surge
    acceleration). Returns stamps, the surge estimate's error (NaN while not valid), the first
    fault message after 800 s and the estimator."""
    w, amp, ph = _jonswap(2.0, 8.0, 11)
    _, amp_x, ph_x = _jonswap(max(surge_hs, 1e-9), 8.0, 111)
    est = HeaveEstimator(cfg)
    t = np.arange(0.0, 1300.0, 0.05)
    phases = np.outer(t, w)
    a_z = -np.sin(phases + ph) @ (amp * w * w)
    x = np.sin(phases + ph_x) @ amp_x
    a_x = -np.sin(phases + ph_x) @ (amp_x * w * w)
    extra = np.zeros(t.size)
    if fault == "bias":
        extra[t >= 800.0] = size
    else:
        extra[(t >= 800.0) & (t < 860.0)] = size / 60.0
    err, messages = np.full(t.size, np.nan), []
    for i, ti in enumerate(t):
        if est.step(float(ti), LEVEL, (float(a_x[i] + extra[i]), 0.0, G + float(a_z[i]))):
            err[i] = est.displacement[0] - x[i]
        elif ti >= 800.0 and est.fault and not messages:
            messages.append(est.status().message)
    return t, err, messages, est


@pytest.mark.parametrize("surge_hs", [1.0, 0.0])
@pytest.mark.parametrize("fault, size", [("bias", 1.0 * MG), ("speed", 1.0)])
def test_a_surge_drift_is_an_error_on_a_moving_and_a_quiet_axis(surge_hs: float, fault: str,
                                                                size: float) -> None:
    # the sheave laws pay out dx cos(theta): a surge error is a payout error. Unchecked, 1 mg on x
    # is 1.2 m of surge error (0.9 m of payout at 43 deg) and a speed change of 1 m/s in a minute
    # 2 m, at OK for 55 and 119 s; checked, held within 25 s (18-24 s measured), then right
    t, err, messages, est = _run_surge(HeaveFilterConfig(), surge_hs, fault, size)
    _, err_free, _, free = _run_surge(HeaveFilterConfig(max_drift=1e9), surge_hs, fault, size)
    after = t >= 800.0
    wrong_free = (after & (np.abs(err_free) > 0.25)).sum() * 0.05
    wrong = (after & (np.abs(err) > 0.25)).sum() * 0.05
    assert free.drifts == 0 and wrong_free > 50.0, "the unchecked transient is the reference"
    assert est.drifts >= 1 and "surge estimate drifting" in messages[0], messages
    assert "changing speed" in messages[0] and "heave.max_drift" in messages[0]
    held = t[after & np.isnan(err)]
    assert held[0] - 800.0 < 25.0
    assert wrong < 0.5 * wrong_free
    back = t > held[-1] + 1.0
    assert np.isfinite(err[back]).all() and np.abs(err[back]).max() < 0.1


def test_drift_keys_are_read_and_checked() -> None:
    cfg = HeaveFilterConfig.from_params({"heave.max_drift": 0.02, "heave.max_drift_fraction": 0.0})
    assert (cfg.max_drift, cfg.max_drift_fraction) == (0.02, 0.0)
    with pytest.raises(ScenarioError, match=r"heave\.max_drift"):
        HeaveFilterConfig.from_params({"heave.max_drift": 0.0})
    with pytest.raises(ScenarioError, match=r"heave\.max_drift_fraction"):
        HeaveFilterConfig.from_params({"heave.max_drift_fraction": -0.1})
