"""The winch's position-loop stability check (tow_compensation.winch_stability), checked against
the winch core itself: below the critical gain it predicts, an offset decays in the simulated
loop, above it it grows, at the frequency of the predicted dominant pole. Then the refusal: an
unstable gain is one line naming the key and a gain that works, and that gain runs."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from tow_common.scenario import ScenarioError, load_scenario
from tow_compensation.winch import Winch, WinchConfig, check_position_loop
from tow_compensation.winch_stability import (
    analysis_tick,
    closed_loop_matrix,
    dc_motor_plant,
    drive_plant,
    largest_stable_kp,
    position_loop,
)

# Limits far away and a fine encoder, so that the core runs its linear loop (the check's model).
DRIVE_KEYS = {"winch.model": "drive", "winch.encoder_counts_per_rev": 10**9, "winch.drum_radius": 0.25,
              "winch.drive.accel_max": 1e9, "winch.drive.speed_max": 1e9,
              "winch.drive.line_pull_max": 1e12, "winch.drive.power_max": 1e15, "winch.rate_max": 1e9}
# 1000x the counts per turn, so the Table 3 gains are 1000x smaller for the same loop
MOTOR_KEYS = {"winch.model": "dc_motor", "winch.encoder_counts_per_rev": 720_000, "winch.current_max": 1e6,
              "winch.rate_max": 1e9, "winch.kp": 6.7e-6}


def _with_gain(config: WinchConfig, kp: float) -> WinchConfig:
    """The same winch with position gain ``kp`` (unchecked: the core is the reference here)."""
    if config.model == "drive":
        return replace(config, drive=replace(config.drive, kp=kp))
    return replace(config, kp=kp)


def _offset_response(config: WinchConfig, step_m: float, t_end: float) -> tuple[np.ndarray, np.ndarray]:
    """Times (s) and true payout error (m) after a direct step of the reference, no line load."""
    w = Winch(config)
    w.advance(0.0)
    w.command(step_m, 0.0)
    t = np.arange(1, round(t_end / 1e-3) + 1) * 1e-3
    err = np.array([w.advance(tk).true_payout - step_m for tk in t])
    return t, err


def _envelope(t: np.ndarray, err: np.ndarray, a: float, b: float) -> float:
    return float(np.max(np.abs(err[(t >= a) & (t < b)])))


def _frequency(t: np.ndarray, err: np.ndarray, a: float, b: float) -> float:
    """Hz, from the zero crossings of the error in [a, b) s."""
    e = err[(t >= a) & (t < b)] - np.mean(err[(t >= a) & (t < b)])
    crossings = np.count_nonzero(np.signbit(e[1:]) != np.signbit(e[:-1]))
    return crossings / (2.0 * (b - a))


CASES = {
    "drive, 10 ms delay": (DRIVE_KEYS, 1e-4),
    "drive, 150 ms delay, kd": ({**DRIVE_KEYS, "winch.drive.delay": 0.15, "winch.drive.kd": 0.3}, 1e-4),
    "drive, first-order loop": ({**DRIVE_KEYS, "winch.drive.velocity_loop": "first_order",
                                 "winch.drive.bandwidth": 2.0}, 1e-4),
    "dc motor, derivative filter": ({**MOTOR_KEYS, "winch.kd": 4.9e-7,
                                     "winch.derivative_filter": 0.002}, 5e-6),
}


@pytest.mark.parametrize("case", list(CASES))
def test_the_predicted_critical_gain_is_where_the_core_turns_unstable(case: str) -> None:
    keys, step = CASES[case]
    config = WinchConfig.from_params(keys)
    is_drive = config.model == "drive"
    plant = (drive_plant(config.drive, config.dt) if is_drive else dc_motor_plant(config.motor, config.dt))
    kd = config.drive.kd if is_drive else config.kd
    k_crit = largest_stable_kp(plant, 1e3 if is_drive else 1.0, kd, config.derivative_filter)
    assert k_crit > 0.0
    below, above = 0.85 * k_crit, 1.15 * k_crit
    assert position_loop(plant, below, kd, config.derivative_filter).stable
    poles = position_loop(plant, above, kd, config.derivative_filter)
    assert not poles.stable and poles.frequency > 0.0

    span = min(4.0, 12.0 / poles.frequency)  # a dozen periods
    t, err = _offset_response(_with_gain(config, below), step, 2.0 * span)
    assert _envelope(t, err, 1.5 * span, 2.0 * span) < 0.5 * _envelope(t, err, 0.5 * span, span)
    t, err = _offset_response(_with_gain(config, above), step, 2.0 * span)
    late, early = _envelope(t, err, 1.5 * span, 2.0 * span), _envelope(t, err, 0.5 * span, span)
    assert late > 1.5 * early
    # growth over one span, and the oscillation's frequency: those of the dominant pole
    assert math.log(late / early) / span == pytest.approx(poles.growth, rel=0.25)
    assert _frequency(t, err, span, 2.0 * span) == pytest.approx(poles.frequency, rel=0.05)


def test_the_closed_loop_matrix_of_a_delay_free_drive_has_the_analytic_poles() -> None:
    """First-order speed loop, no delay, kd = 0, sampled fine: the position loop is
    ``s^2 + w s + w kp = 0`` (y = v/s, v = w/(s+w) v_c, v_c = -kp y), up to the sampling."""
    config = WinchConfig.from_params({**DRIVE_KEYS, "winch.drive.delay": 0.0,
                                      "winch.drive.velocity_loop": "first_order",
                                      "winch.drive.bandwidth": 1.0, "winch.control_rate": 10000.0})
    plant = drive_plant(config.drive, config.dt)
    w, kp = config.drive.omega, 2.0
    z = np.linalg.eigvals(closed_loop_matrix(plant, kp, 0.0, 0.0))
    s = np.log(z[np.abs(z) > 1e-6].astype(complex)) / config.dt
    expected = np.roots([1.0, w, w * kp])
    for root in expected:
        assert np.min(np.abs(s - root)) < 1e-3 * abs(root)


def test_an_unstable_drive_gain_is_refused_with_a_gain_that_runs() -> None:
    params = load_scenario("preliminary_winch").params("winch_driver")
    with pytest.raises(ScenarioError) as err:
        WinchConfig.from_params({**params, "winch.drive.kp": 500.0})
    text = str(err.value)
    assert err.value.key == "winch.drive.kp"
    assert "unstable" in text and "winch.drive.delay 0.01 s" in text and "Hz" in text
    limit = float(text.split("stable for winch.drive.kp below ")[1].split()[0])
    assert 20.0 < limit < 500.0
    WinchConfig.from_params({**params, "winch.drive.kp": 0.95 * limit})  # the way out is accepted
    # the delay is what a user changes too: 0.5 s with the shipped gain is refused the same way
    with pytest.raises(ScenarioError, match=r"winch\.drive\.delay 0\.5 s"):
        WinchConfig.from_params({**params, "winch.drive.delay": 0.5})


def test_an_unstable_motor_gain_is_refused_and_every_shipped_winch_is_stable() -> None:
    params = load_scenario("flume_46cm").params("winch_driver")
    with pytest.raises(ScenarioError, match=r"winch.kd 0.00049 duty/\(count/s\)") as err:
        Winch.from_params({**params, "winch.kp": 1.0})
    assert err.value.key == "winch.kp"
    for name in ("flume_46cm", "flume_13cm", "flume_stationary", "preliminary_winch",
                 "preliminary_winch_undersized"):
        check_position_loop(WinchConfig.from_params(load_scenario(name).params("winch_driver")))
    for gain_set in ("table3", "tuned_0p12s"):
        WinchConfig.from_params({"winch.gain_set": gain_set})


def test_no_position_gain_is_a_free_drum_not_an_unstable_one() -> None:
    """kp = 0: the drum's position integrates (a pole at 1), which the check does not refuse."""
    config = WinchConfig.from_params({"winch.kp": 0.0, "winch.kd": 0.0})
    poles = position_loop(dc_motor_plant(config.motor, config.dt), 0.0, 0.0, 0.0)
    assert poles.stable and poles.radius == pytest.approx(1.0, abs=1e-12)


def test_a_long_delay_is_analysed_on_a_longer_tick_to_the_same_critical_gain() -> None:
    """0.5 s of delay: exact at 1 kHz (500 delay ticks) and on the 3 ms tick of analysis_tick
    (167 ticks) give the critical gain to 1 %."""
    config = WinchConfig.from_params({**DRIVE_KEYS, "winch.drive.delay": 0.5, "winch.drive.kp": 2.0})
    tick = analysis_tick(config.dt, 0.5)
    assert tick == pytest.approx(3e-3)
    exact = largest_stable_kp(drive_plant(config.drive, config.dt), 6.0, 0.0, 0.0)
    coarse = largest_stable_kp(drive_plant(config.drive, tick), 6.0, 0.0, 0.0)
    assert coarse == pytest.approx(exact, rel=0.01)
    assert analysis_tick(config.dt, 0.01) == config.dt  # the shipped 10 ms: exact
