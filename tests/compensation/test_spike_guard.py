"""One-sample spikes of the IMU's acceleration (spike_guard), alone and in the heave estimator.

References independent of the code under test: the straight line between a spike's neighbours,
the true heave of the simulated motion, and the same estimator with the guard off (what the
ship had before).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_heave_reacquisition import _jonswap

from tow_compensation.heave_estimator import OK, HeaveEstimator, HeaveFilterConfig
from tow_compensation.spike_guard import SPIKE_FLOOR, SpikeGuard

G = 9.80665
LEVEL = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))


def _feed(guard: SpikeGuard, t: np.ndarray, a: np.ndarray) -> list[tuple[float, float]]:
    """(t, a_z) of every sample the guard passes on, in order."""
    out = []
    for k, tk in enumerate(t):
        dt = float(tk - t[k - 1]) if k else 0.0
        out += [(ts, acc[2]) for ts, _, acc in guard.offer(float(tk), dt, (0.0, 0.0, float(a[k])))]
    return out


def test_a_smooth_wave_passes_untouched_and_undelayed() -> None:
    guard = SpikeGuard()
    t = np.arange(0.0, 60.0, 0.01)
    a = 0.39 * np.sin(math.pi * t)
    out = []
    for k, tk in enumerate(t):
        passed = guard.offer(float(tk), 0.01, (0.0, 0.0, float(a[k])))
        assert len(passed) == 1 and passed[0][0] == tk  # never held
        out.append(passed[0][2][2])
    assert np.array_equal(np.array(out), a) and guard.replaced == 0


@pytest.mark.parametrize("size", [0.5 * G, 5.0 * G, -2.0 * G])
def test_a_spike_is_replaced_by_its_neighbours_line(size: float) -> None:
    # a ramp with one corrupted sample: the sample comes out on the ramp, one sample late
    t = np.arange(0.0, 5.0, 0.02)
    a = 0.1 * t
    a[100] += size
    out = _feed(SpikeGuard(), t, a)
    assert [ts for ts, _ in out] == t.tolist()
    assert np.allclose([v for _, v in out], 0.1 * t, atol=1e-12)


def test_a_real_step_is_taken_as_it_came() -> None:
    t = np.arange(0.0, 5.0, 0.01)
    a = np.where(t >= 2.0, 3.0, 0.0)  # the motion changes: every sample after it is off the line
    guard = SpikeGuard()
    out = _feed(guard, t, a)
    assert np.array_equal(np.array([v for _, v in out]), a) and guard.replaced == 0


def test_a_two_sample_glitch_is_not_a_spike() -> None:
    t = np.arange(0.0, 5.0, 0.01)
    a = np.zeros_like(t)
    a[200:202] = 2.0
    guard = SpikeGuard()
    out = _feed(guard, t, a)
    assert np.array_equal(np.array([v for _, v in out]), a) and guard.replaced == 0


def test_the_threshold_follows_a_vibrating_mount() -> None:
    # engine vibration 0.5 m/s^2 at 23 Hz sampled at 100 Hz: residuals of metres per second
    # squared; after the scale has learnt them (a few time constants), nothing is replaced
    t = np.arange(0.0, 60.0, 0.01)
    a = 0.5 * np.sin(2 * math.pi * 23.0 * t) + 0.25 * np.sin(2 * math.pi * 48.3 * t + 1.0)
    guard = SpikeGuard()
    _feed(guard, t[t < 40.0], a[t < 40.0])
    early = guard.replaced
    _feed(guard, t[t >= 40.0], a[t >= 40.0])
    assert guard.replaced == early
    assert max(guard._thresholds()) > 3 * SPIKE_FLOOR


def _estimate(cfg: HeaveFilterConfig, w: np.ndarray, amp: np.ndarray, phase: np.ndarray, rate: float,
              t_end: float, *, spike_at: float | None = None, spike: float = 0.0,
              guard: SpikeGuard | None = None, vibration: float = 0.0) -> tuple[np.ndarray, np.ndarray,
                                                                                 np.ndarray, HeaveEstimator]:
    est = HeaveEstimator(cfg)
    if guard is not None:
        est.spikes = guard
    t = np.arange(0.0, t_end, 1.0 / rate)
    phases = np.outer(t, w) + phase
    z = np.sin(phases) @ amp
    a = -np.sin(phases) @ (amp * w * w) + vibration * np.sin(2 * math.pi * 23.0 * t)
    k_spike = -1 if spike_at is None else round(spike_at * rate)
    out = np.full(t.size, np.nan)
    for k, tk in enumerate(t):
        f = (0.0, 0.0, G + float(a[k]) + (spike if k == k_spike else 0.0))
        if est.step(float(tk), LEVEL, f):
            out[k] = est.displacement[2]
    return t, out, z, est


FLUME = HeaveFilterConfig(adaptive=False, cutoff_period=10.0, gravity_window=10.0,
                          max_displacement=0.2, max_rate=0.5, max_horizontal=0.2, max_drift=0.005)
FLUME_WAVE = (np.array([math.pi]), np.array([0.04]), np.array([0.3]))


def test_flume_spike_leaves_the_estimate_as_it_was() -> None:
    # one 0.5 g sample at 100 Hz, 100 s in (OK since 37 s): unguarded 63 mm of error on the 40 mm
    # motion; guarded the estimate stays within its own error, never withheld
    t, out, z, est = _estimate(FLUME, *FLUME_WAVE, 100.0, 140.0, spike_at=100.0, spike=0.5 * G)
    _, free, _, _ = _estimate(FLUME, *FLUME_WAVE, 100.0, 140.0, spike_at=100.0,
                                     spike=0.5 * G, guard=SpikeGuard(floor=math.inf))
    after = t >= 100.0
    before = np.nanmax(np.abs(out - z)[(t > 50.0) & (t < 100.0)])
    assert np.isfinite(out[after]).all() and est.state == OK and est.spikes.replaced == 1
    assert np.nanmax(np.abs(out - z)[after]) < before + 1e-4
    assert np.nanmax(np.abs(free - z)[after]) > 0.03, "the unguarded reference"


def test_ship_spike_leaves_the_estimate_as_it_was() -> None:
    # the default bank in a 2 m sea at 50 Hz: one 5 g sample (within the 16 g full scale) had put
    # the heave 3.6 m off with status OK
    w, amp, ph = _jonswap(2.0, 8.0, 13)
    t, out, z, est = _estimate(HeaveFilterConfig(), w, amp, ph, 50.0, 1000.0, spike_at=800.0,
                               spike=5.0 * G)
    after = t >= 800.0
    before = np.nanmax(np.abs(out - z)[(t > 650.0) & (t < 800.0)])
    assert np.isfinite(out[after]).all() and est.spikes.replaced == 1
    assert np.nanmax(np.abs(out - z)[after]) < 1.2 * before


def test_under_vibration_the_guard_changes_the_estimate_by_less_than_a_millimetre() -> None:
    w, amp, ph = _jonswap(2.0, 8.0, 14)
    _, out, _, _ = _estimate(HeaveFilterConfig(), w, amp, ph, 100.0, 900.0, vibration=0.5)
    _, free, _, _ = _estimate(HeaveFilterConfig(), w, amp, ph, 100.0, 900.0, vibration=0.5,
                              guard=SpikeGuard(floor=math.inf))
    both = np.isfinite(out) & np.isfinite(free)
    assert both.sum() > 20000
    assert np.abs(out - free)[both].max() < 1e-3


def _pose_run(rate: float, amplitude: float, period: float, t_end: float,
              jump: tuple[int, float, bool] | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                                     object]:
    """Pose input heaving ``amplitude sin(2 pi t / period)`` at ``rate`` Hz through ImuToSheave;
    ``jump`` = (sample, metres, persists): one sample off by that much, or a step from it on.
    Returns stamps, output heave, true heave and the core."""
    from test_imu_to_sheave import _core

    core = _core()
    t = np.arange(0.0, t_end, 1.0 / rate)
    z = amplitude * np.sin(2 * math.pi * t / period)
    if jump is not None:
        k, size, persists = jump
        z[k:] += size
        if not persists:
            z[k + 1:] -= size
    out = np.full(t.size, np.nan)
    for k, tk in enumerate(t):
        sample, _ = core.on_pose(float(tk), [0.0, 0.0, float(z[k])], [0.0, 0.0, 0.0, 1.0])
        if sample is not None:
            out[k] = sample.displacement[2]
    return t, out, z, core


def test_a_pose_spike_does_not_reach_the_sheave() -> None:
    # an MRU's heave 1 m off for one sample at 100 Hz: it had gone out as 1 m and 150 m/s
    _, out, z, core = _pose_run(100.0, 0.04, 2.0, 4.0, jump=(200, 1.0, False))
    clean = z.copy()
    clean[200] -= 1.0
    assert np.nanmax(np.abs(out - clean)) < 1e-3
    assert core._pose_spikes.replaced == 1


def test_a_real_pose_step_is_followed_at_once() -> None:
    # a step that stays (an MRU re-zeroing its heave): taken one sample late, then followed
    _, out, z, core = _pose_run(100.0, 0.04, 2.0, 4.0, jump=(200, 0.5, True))
    assert core._pose_spikes.replaced == 0
    assert np.abs(out[201:] - z[201:]).max() < 1e-12


@pytest.mark.parametrize("rate", [2.0, 5.0, 10.0])
def test_a_slow_pose_stream_is_never_called_spiky(rate: float) -> None:
    # a 2 m / 8 s heave at 2-10 Hz leaves the straight line by up to 1.2 m per sample at 2 Hz:
    # no sample is replaced, and once the guard's scale has learnt that (its first seconds; one
    # sample held at 2 Hz) every output is the input
    t, out, z, core = _pose_run(rate, 2.0, 8.0, 600.0)
    assert core._pose_spikes.replaced == 0
    assert np.abs(out - z)[t > 10.0].max() < 1e-12
