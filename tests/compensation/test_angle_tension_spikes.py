"""Spikes and bursts of the tow-line angle and of the load-cell tension (spike_guard.BurstGuard), alone,
in the compensator's rigorous laws and in the winch's tension feed-forward.

References independent of the code under test: the straight line between a burst's neighbours,
the same compensator or winch fed the clean stream, and the same with the guard switched off
(what shipped before it).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from tow_common.health import Level
from tow_common.scenario import load_scenario
from tow_compensation import compensator as compensator_module
from tow_compensation import winch as winch_module
from tow_compensation.compensator import ANGLE_SPIKE_FLOOR, ANGLE_SPIKE_REACH, Compensator
from tow_compensation.spike_guard import KEEPS_SPIKING, BurstGuard, SpikeLog
from tow_compensation.winch import TENSION_SPIKE_REACH, Winch

DT = 0.01  #: s, the 100 Hz angle sensor and load cell


def _feed(guard: BurstGuard, t: np.ndarray, x: np.ndarray) -> list[tuple[float, float]]:
    out: list[tuple[float, float]] = []
    for tk, xk in zip(t.tolist(), x.tolist(), strict=True):
        out += guard.offer(tk, xk)
    return out


def test_a_smooth_stream_passes_untouched_and_undelayed() -> None:
    guard = BurstGuard(math.radians(10.0), 5)
    t = np.arange(0.0, 60.0, DT)
    x = 0.4 + 0.05 * np.sin(2 * math.pi * t / 7.0)
    for tk, xk in zip(t.tolist(), x.tolist(), strict=True):
        assert guard.offer(tk, xk) == [(tk, xk)]
    assert guard.replaced == guard.jumps == 0


@pytest.mark.parametrize("samples", [1, 3, 5])
def test_a_burst_within_the_reach_is_replaced_by_its_neighbours_line(samples: int) -> None:
    t = np.arange(0.0, 5.0, DT)
    x = 0.4 + 0.01 * t  # a ramp: its neighbours' line is the ramp itself
    x_bad = x.copy()
    x_bad[200:200 + samples] += math.radians(20.0)
    guard = BurstGuard(math.radians(10.0), 5)
    out = _feed(guard, t, x_bad)
    assert [ts for ts, _ in out] == t.tolist()  # every sample, in order, none lost
    assert np.allclose([v for _, v in out], x, atol=1e-12)
    assert (guard.replaced, guard.replaced_samples, guard.jumps) == (1, samples, 0)


def test_a_burst_longer_than_the_reach_is_taken_as_it_came_and_counted() -> None:
    t = np.arange(0.0, 5.0, DT)
    x = np.full(t.size, 0.4)
    x[200:208] += math.radians(20.0)  # 8 samples: beyond the reach of 5
    guard = BurstGuard(math.radians(10.0), 5)
    out = _feed(guard, t, x)
    assert np.array_equal(np.array([v for _, v in out]), x)
    assert guard.jumps >= 1 and guard.last_jump is not None
    first = guard.last_jump if guard.jumps == 1 else None
    assert first is None or (first[0] == t[200] and first[2] == pytest.approx(math.radians(20.0)))


def test_a_real_step_is_followed_after_the_reach() -> None:
    t = np.arange(0.0, 5.0, DT)
    x = np.where(t >= 2.0, 0.9, 0.4)
    guard = BurstGuard(math.radians(10.0), 5)
    out = _feed(guard, t, x)
    assert np.array_equal(np.array([v for _, v in out]), x) and guard.replaced == 0 and guard.jumps == 1


def test_the_spike_log_counts_recent_spikes_and_forgets_them() -> None:
    guard = BurstGuard(1.0, 3)
    log = SpikeLog(guard)
    t = np.arange(0.0, 40.0, DT)
    x = np.zeros(t.size)
    for k in (500, 700, 900):  # three spikes within 10 s
        x[k] = 5.0
    for tk, xk in zip(t.tolist(), x.tolist(), strict=True):
        guard.offer(tk, xk)
        log.note(tk)
        if tk == pytest.approx(9.02):
            assert log.recent_spikes() == KEEPS_SPIKING
    assert guard.replaced == 3 and log.recent_spikes() == 0  # 31 s after the last


# --- the compensator: Rigorous Waterline on the measured angle ----------------------------------

PARAMS = {"sheave.height_above_waterline": 2.5, "compensator.nominal_tow_angle_deg": 25.0,
          "winch.payout_min": -5.0, "winch.payout_max": 5.0}


def _rigorous_run(burst: int, *, at: int = 1000, n: int = 2000, size_deg: float = 20.0,
                  estimator: str = "measured") -> tuple[np.ndarray, list[list]]:
    """Setpoints (m) and statuses of Rigorous Waterline on a 0.5 m / 8 s heave with a 1 deg whip
    of the measured angle, ``burst`` samples ``size_deg`` higher from sample ``at``."""
    comp = Compensator.from_params({**PARAMS, "compensator.angle_estimator": estimator},
                                   "rigorous_waterline")
    rng = np.random.default_rng(4)
    out, health = np.zeros(n), []
    for k in range(n):
        t = k * DT
        w = 2 * math.pi / 8.0
        dz, vz = 0.5 * math.sin(w * t), 0.5 * w * math.cos(w * t)
        angle = math.radians(25.0 + math.sin(w * t + 0.4) + 0.02 * rng.standard_normal())
        if at <= k < at + burst:
            angle += math.radians(size_deg)
        sp = comp.update(t, (0.0, 0.0, dz), (0.0, 0.0, vz), angle, t)
        out[k] = sp.payout
        health.append(sp.health)
    return out, health


def _angle_status(health: list) -> tuple[int, str, dict[str, str]]:
    h = next(h for h in health if h.name.endswith("/tow/angle"))
    return int(h.level), h.message, dict(h.values)


@pytest.mark.parametrize("burst", [1, 3])
def test_an_angle_spike_leaves_the_rigorous_setpoint_as_it_was(burst: int) -> None:
    clean, _ = _rigorous_run(0)
    guarded, health = _rigorous_run(burst)
    # only the burst's own setpoints differ (they use the last angle before it), each by less than
    # the clean setpoint moves in one sample
    off = np.abs(guarded - clean)
    assert np.nonzero(off)[0].tolist() == list(range(1000, 1000 + burst))
    assert off.max() < np.abs(np.diff(clean)).max()
    assert all(max(int(h.level) for h in hs) == Level.OK for hs in health)
    assert _angle_status(health[-1])[2]["spikes_replaced"] == str(burst)
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(compensator_module, "ANGLE_GUARD", False)
        free, _ = _rigorous_run(burst)
    assert np.abs(free - clean).max() > 1.0, "the unguarded reference: metres off with status OK"


def test_an_angle_burst_beyond_the_reach_is_warned_not_silently_taken() -> None:
    burst = ANGLE_SPIKE_REACH + 3
    _, health = _rigorous_run(burst)
    after = [_angle_status(hs) for hs in health[1000:1200]]
    warned = [m for lv, m, _ in after if lv == Level.WARN]
    assert warned and "taken as it came" in warned[0] and "position[0]" in warned[0]
    assert _angle_status(health[999])[0] == Level.OK  # OK before it
    # a real change of the angle stays within the floor: a 5 deg step of a 10 deg floor is taken
    assert math.degrees(ANGLE_SPIKE_FLOOR) > 5.0
    _, health_step = _rigorous_run(10**6, size_deg=5.0)  # +5 deg for good from sample 1000
    assert all(_angle_status(hs)[0] == Level.OK for hs in health_step)
    assert _angle_status(health_step[-1])[2]["spikes_replaced"] == "0"


def test_a_sensor_that_keeps_spiking_is_warned() -> None:
    comp = Compensator.from_params(PARAMS, "rigorous_sheave")
    levels = []
    for k in range(1500):
        t = k * DT
        angle = math.radians(25.0 + 0.5 * math.sin(t) + (30.0 if k in (300, 500, 700) else 0.0))
        levels.append(_angle_status(comp.update(t, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), angle, t).health))
    assert all(lv == Level.OK for lv, _, _ in levels[:700])
    assert levels[705][0] == Level.WARN and "keeps spiking" in levels[705][1]
    assert levels[-1][0] == Level.OK  # 10 s after the first spike: two left in the window


# --- the winch: the tension feed-forward of the preliminary_winch drive ------------------------


def _winch_run(burst: int, *, factor: float = 5.0, n: int = 300,
               at: int = 150) -> tuple[np.ndarray, list[tuple[int, str]]]:
    """Drum payout (m) of preliminary_winch's drive holding 0 m with the tension feed-forward on:
    the plant under the true 950 N (0.5 N noise), the load cell reading ``factor`` x for ``burst``
    samples from ``at``."""
    params = load_scenario("preliminary_winch", {"winch.tension_feedforward": True}).params("winch_driver")
    winch = Winch.from_params(params)
    rng = np.random.default_rng(9)
    payout, statuses = np.zeros(n), []
    for k in range(n):
        t = k * DT
        truth = 950.0 + 0.5 * rng.standard_normal()
        reading = truth * (factor if at <= k < at + burst else 1.0)
        winch.offer_tension(t, reading)
        state = winch.advance(t, truth, None)  # the plant feels the line, not the reading
        winch.command(0.0, 0.0, t)
        payout[k] = state.payout
        h = next(h for h in state.health if h.name == "tension")
        statuses.append((int(h.level), h.message))
    return payout, statuses


@pytest.mark.parametrize("burst", [TENSION_SPIKE_REACH])
def test_a_tension_spike_does_not_reach_the_drum(burst: int) -> None:
    clean, _ = _winch_run(0)
    guarded, statuses = _winch_run(burst)
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(winch_module, "TENSION_GUARD", False)
        free, free_statuses = _winch_run(burst)
    unguarded = np.abs(free - clean).max()
    assert unguarded > 1e-3, "the unguarded reference: the feed-forward pulls on a load not there"
    assert all(lv == Level.OK for lv, _ in free_statuses[140:])  # ... with status OK
    assert np.abs(guarded - clean).max() < 0.05 * unguarded
    assert not any("taken as it came" in m for _, m in statuses)


def test_a_tension_burst_beyond_the_reach_is_warned() -> None:
    _, statuses = _winch_run(10)  # 0.1 s of 5 x the tension: taken, so said
    assert all(lv == Level.OK for lv, _ in statuses[20:150])
    warned = [m for lv, m in statuses[150:] if lv == Level.WARN]
    assert any("taken as it came" in m for m in warned), warned[:3]
