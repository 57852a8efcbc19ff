"""tow_compensation.angle_estimator against analytic references.

The ``mean`` estimate is a critically damped second-order low-pass (two stages of time constant
tau): for an input ``theta_m + A sin(w t)`` its steady output is ``theta_m`` plus a ripple of
amplitude ``A / (1 + (w tau)^2)``; a step of the mean is followed as ``1 - (1 + t/tau) e^(-t/tau)``;
a ramp lags by ``2 tau``. The discretisation is exact for an input held over each sample, so a
step on the sample grid is matched to round-off.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tow_common.health import Health, Level
from tow_common.scenario import ScenarioError
from tow_compensation.angle_estimator import AngleEstimator, AngleEstimatorConfig, WavePeriod
from tow_compensation.compensation_laws import LawGeometry, rigorous_sheave
from tow_compensation.compensator import Compensator

RATE = 100.0  # Hz, the angle sensor's
MEAN = math.radians(30.0)
WHIP = math.radians(2.0)  # amplitude of the transverse whip, the size of the preliminary tow's


def _mean_estimator(wave_period: float | None = 8.0, periods: float = 1.0) -> AngleEstimator:
    return AngleEstimator(AngleEstimatorConfig(mode="mean", periods=periods, wave_period=wave_period))


def test_mean_of_a_whipping_angle_within_the_analytic_ripple() -> None:
    period = 8.0
    est = _mean_estimator(period)
    tau = est.time_constant
    assert tau == pytest.approx(period)
    w = 2 * math.pi / period
    bound = WHIP / (1 + (w * tau) ** 2)  # 2.5% of the whip: 0.049 deg
    t = np.arange(0.0, 30 * tau, 1 / RATE)
    out = np.array([est.update(tk, MEAN + WHIP * math.sin(w * tk)) for tk in t])
    late = t > 12 * tau  # start-up transient e^-12 gone
    err = out[late] - MEAN
    assert np.max(np.abs(err)) <= 1.01 * bound
    assert np.max(np.abs(err)) >= 0.95 * bound  # it is the filter's ripple, not luck
    assert math.degrees(np.max(np.abs(err))) < 0.05
    # its mean over whole periods is the mean angle (no bias from the whip)
    assert abs(float(np.mean(err[-int(4 * period * RATE):]))) < 1e-3 * bound


def test_step_of_the_mean_is_followed_as_the_analytic_step_response() -> None:
    est = _mean_estimator(6.0)
    tau = 6.0
    step = math.radians(5.0)  # a tow-speed change moves the mean angle by degrees
    t = np.arange(0.0, 12 * tau, 1 / RATE)
    t0 = 100 / RATE  # on the sample grid
    out = np.array([est.update(tk, MEAN + (step if tk >= t0 else 0.0)) for tk in t])
    after = t >= t0
    s = (t[after] - t0) / tau
    expected = MEAN + step * (1 - (1 + s) * np.exp(-s))
    # each sample drives the interval since the previous one: the step enters over (t0 - dt, t0]
    s_held = s + 1 / (RATE * tau)
    expected_held = MEAN + step * (1 - (1 + s_held) * np.exp(-s_held))
    assert np.max(np.abs(out[after] - expected_held)) < 1e-9 * step
    assert np.max(np.abs(out[after] - expected)) < 0.01 * step
    # stated times: 95% after 4.74 tau (+ one sample), 99% after 6.64 tau
    frac = (out - MEAN) / step
    assert frac[t >= t0 + 4.74 * tau + 1 / RATE][0] >= 0.95
    assert frac[t >= t0 + 4.70 * tau][0] < 0.95
    assert frac[t >= t0 + 6.64 * tau + 1 / RATE][0] >= 0.99


def test_ramp_of_the_mean_lags_by_two_time_constants() -> None:
    est = _mean_estimator(5.0)
    slope = math.radians(0.1)  # rad/s
    t = np.arange(0.0, 200.0, 1 / RATE)
    out = np.array([est.update(tk, MEAN + slope * tk) for tk in t])
    lag = (MEAN + slope * t[-1] - out[-1]) / slope
    assert lag == pytest.approx(2 * 5.0 - 0.5 / RATE, rel=1e-5)  # (sample-and-hold: -dt/2)
    assert est.rate == pytest.approx(slope, rel=1e-6)  # (x1 - x2) / tau is the estimate's rate


def test_wave_period_measured_from_the_heave_up_crossings() -> None:
    rng = np.random.default_rng(3)
    waves = WavePeriod()
    period = 6.5
    for tk in np.arange(0.0, 120.0, 0.01):
        waves.observe(tk, 0.5 * math.sin(2 * math.pi * tk / period) + 0.02 * rng.standard_normal())
    assert waves.period == pytest.approx(period, rel=0.01)


def test_mean_estimate_holds_the_first_angle_until_the_wave_period_is_known() -> None:
    est = _mean_estimator(None)
    assert est.update(0.0, MEAN) == MEAN
    for k in range(1, 300):  # 3 s of whip, no displacement seen: no period
        tk = k / RATE
        assert est.update(tk, MEAN + WHIP * math.sin(tk)) == MEAN
    assert est.wave_period is None and est.rate == 0.0
    for k in range(300, 3000):
        tk = k / RATE
        est.observe_displacement(tk, 0.3 * math.sin(2 * math.pi * tk / 4.0))
        est.update(tk, MEAN + WHIP * math.sin(2 * math.pi * tk / 4.0))
    assert est.wave_period == pytest.approx(4.0, rel=0.01)
    assert est.time_constant == pytest.approx(4.0, rel=0.01)
    assert abs(est.estimate - MEAN) < 0.2 * WHIP


def test_measured_mode_is_the_first_order_filter_or_the_raw_angle() -> None:
    raw = AngleEstimator(AngleEstimatorConfig())
    filt = AngleEstimator(AngleEstimatorConfig(angle_filter=0.5))
    prev = MEAN
    for k, m in enumerate([MEAN, MEAN + 0.01, MEAN - 0.02, MEAN + 0.03]):
        tk = k / RATE
        assert raw.update(tk, m) == m
        got = filt.update(tk, m)
        expected = m if k == 0 else prev + (1 - math.exp(-1 / (RATE * 0.5))) * (m - prev)
        assert got == pytest.approx(expected, abs=1e-15)
        if k:
            assert filt.rate == pytest.approx((got - prev) * RATE)
        prev = got


def test_keys_and_refusal() -> None:
    cfg = AngleEstimatorConfig.from_params({"compensator.angle_estimator": "mean",
                                            "compensator.angle_estimator_periods": 2.0,
                                            "compensator.wave_period": 7.0})
    assert (cfg.mode, cfg.periods, cfg.wave_period) == ("mean", 2.0, 7.0)
    assert AngleEstimator(cfg).time_constant == 14.0
    with pytest.raises(ScenarioError, match=r"compensator\.angle_filter"):
        AngleEstimatorConfig.from_params({"compensator.angle_estimator": "mean",
                                          "compensator.angle_filter": 1.0})
    with pytest.raises(ScenarioError, match=r"compensator\.angle_estimator"):
        AngleEstimatorConfig.from_params({"compensator.angle_estimator": "median"})


def test_compensator_rigorous_sheave_with_the_mean_estimate_rejects_the_whip() -> None:
    """The whip is driven by the sheave motion (in phase with the normal displacement here); with
    the raw angle it becomes a second-order payout term, with the mean estimate it does not."""
    params = {"compensator.nominal_tow_angle_deg": 30.0, "compensator.angle_estimator": "mean"}
    mean = Compensator.from_params(params, "rigorous_sheave")
    raw = Compensator.from_params({"compensator.nominal_tow_angle_deg": 30.0}, "rigorous_sheave")
    geometry = LawGeometry(2.5, MEAN)
    period, w = 5.0, 2 * math.pi / 5.0
    err_mean, err_raw = [], []
    for k in range(int(200 * RATE)):
        tk = k / RATE
        d = np.array([0.0, 0.0, 0.5 * math.sin(w * tk)])
        v = np.array([0.0, 0.0, 0.5 * w * math.cos(w * tk)])
        angle = MEAN + WHIP * math.sin(w * tk)
        ideal, _ = rigorous_sheave(d, v, geometry, MEAN)  # the law at the true mean angle
        a = mean.update(tk, d, v, angle, tk)
        b = raw.update(tk, d, v, angle, tk)
        if tk > 100.0:
            err_mean.append(a.payout - ideal)
            err_raw.append(b.payout - ideal)
    assert mean.config.angle_estimator.mode == "mean"
    assert mean._estimator.wave_period == pytest.approx(period, rel=0.01)
    # raw: dz cos(theta) * whip = 0.5 * 0.866 * 0.035 = 15 mm at the peak; mean: ~2.5% of it
    assert np.max(np.abs(err_raw)) > 0.014
    assert np.max(np.abs(err_mean)) < 0.03 * np.max(np.abs(err_raw))


# --- shift: theta0 until the slow mean leaves it by more than the dead band ------------------------

def _shift_estimator(nominal: float, dead_band_deg: float = 1.0, wave_period: float = 6.0) -> AngleEstimator:
    config = AngleEstimatorConfig(mode="shift", wave_period=wave_period,
                                  dead_band=math.radians(dead_band_deg))
    return AngleEstimator(config, nominal)


def _garrote(d: float, delta: float) -> float:
    return 0.0 if abs(d) <= delta else d * (1.0 - (delta / d) ** 2)


def test_shift_is_exactly_the_nominal_angle_while_the_slow_mean_stays_in_the_dead_band() -> None:
    """A whip of 2 deg and a mean 0.6 deg off theta0: the estimate is theta0 to the bit, its rate 0."""
    est = _shift_estimator(MEAN)
    w = 2 * math.pi / 6.0
    for k in range(int(120 * RATE)):
        tk = k / RATE
        assert est.update(tk, MEAN + math.radians(0.6) + WHIP * math.sin(w * tk)) == MEAN
        assert est.rate == 0.0


def test_shift_follows_a_step_of_the_mean_as_the_garrote_of_the_mean_estimate() -> None:
    """Against the ``mean`` estimate of the same samples: g(x2 - theta0) exactly, at every sample;
    after a 7 deg step the bias is delta^2 / 7 deg (0.14 deg), after a 0.9 deg one it is 0.9 deg."""
    for step_deg, bias_deg in ((7.0, 1.0 / 7.0), (-7.0, -1.0 / 7.0), (0.9, 0.9)):
        shift, mean = _shift_estimator(MEAN), _mean_estimator(6.0)
        delta = math.radians(1.0)
        step = math.radians(step_deg)
        t = np.arange(0.0, 120.0, 1 / RATE)
        for tk in t:
            m = MEAN + (step if tk >= 10.0 else 0.0)
            got, x2 = shift.update(tk, m), mean.update(tk, m)
            assert got == pytest.approx(MEAN + _garrote(x2 - MEAN, delta), abs=1e-15)
            d = x2 - MEAN
            rate = 0.0 if abs(d) <= delta else (1 + (delta / d) ** 2) * mean.rate
            assert shift.rate == pytest.approx(rate, abs=1e-15)
        assert math.degrees(MEAN + step - got) == pytest.approx(bias_deg, rel=1e-4)  # (mean: 1 - 2e-7)


def test_shift_is_continuous_at_the_edge_of_the_dead_band() -> None:
    """A slow ramp of the mean through theta0 + delta: no step of the estimate (a payout step)."""
    est = _shift_estimator(MEAN, wave_period=2.0)
    t = np.arange(0.0, 100.0, 1 / RATE)
    out = np.array([est.update(tk, MEAN + math.radians(0.03) * tk) for tk in t])
    jumps = np.abs(np.diff(out))
    assert np.max(jumps) < 3 * math.radians(0.03) / RATE  # at most 2x the ramp's own step (g' <= 2)
    assert out[-1] - MEAN > math.radians(1.5)  # it did leave the band


def test_shift_with_a_zero_dead_band_is_the_mean_estimate() -> None:
    shift, mean = _shift_estimator(MEAN, dead_band_deg=0.0), _mean_estimator(6.0)
    for k in range(3000):
        tk = k / RATE
        m = MEAN + WHIP * math.sin(tk) + (math.radians(3.0) if tk > 5.0 else 0.0)
        assert shift.update(tk, m) == mean.update(tk, m)
        assert shift.rate == mean.rate


def test_shift_keys_and_refusal() -> None:
    cfg = AngleEstimatorConfig.from_params({"compensator.angle_estimator": "shift",
                                            "compensator.angle_shift_deg": 2.5})
    assert (cfg.mode, cfg.dead_band) == ("shift", pytest.approx(math.radians(2.5)))
    assert AngleEstimatorConfig.from_params({}).dead_band == pytest.approx(math.radians(1.0))
    with pytest.raises(ScenarioError, match=r"compensator\.angle_shift_deg"):
        AngleEstimatorConfig.from_params({"compensator.angle_shift_deg": -1.0})
    with pytest.raises(ScenarioError, match=r"compensator\.angle_filter"):
        AngleEstimatorConfig.from_params({"compensator.angle_estimator": "shift",
                                          "compensator.angle_filter": 1.0})
    with pytest.raises(ValueError, match="nominal tow angle"):
        AngleEstimator(cfg)


def test_compensator_rigorous_sheave_with_shift_is_simplified_sheave_in_a_steady_tow() -> None:
    """Rigorous Sheave on the shift estimate gives Simplified Sheave's setpoints to the bit while
    the mean stays within the band; a live change of theta0 moves the band with it."""
    base = {"compensator.nominal_tow_angle_deg": 30.0}
    shift = Compensator.from_params({**base, "compensator.angle_estimator": "shift"}, "rigorous_sheave")
    simple = Compensator.from_params(base, "simplified_sheave")
    w = 2 * math.pi / 5.0
    for k in range(int(60 * RATE)):
        tk = k / RATE
        d = np.array([0.3 * math.sin(0.7 * w * tk), 0.0, 0.5 * math.sin(w * tk)])
        v = np.array([0.21 * w * math.cos(0.7 * w * tk), 0.0, 0.5 * w * math.cos(w * tk)])
        angle = MEAN + math.radians(0.5) + WHIP * math.sin(w * tk)
        a, b = shift.update(tk, d, v, angle, tk), simple.update(tk, d, v)
        assert (a.payout, a.rate) == (b.payout, b.rate)
    shift.set_nominal_tow_angle(math.radians(28.0))  # the mean is now 2.5 deg off: it shifts
    assert shift._estimator.nominal == math.radians(28.0)
    for k in range(int(60 * RATE), int(61 * RATE)):
        shift.update(k / RATE, np.zeros(3), np.zeros(3), MEAN, k / RATE)
    d = shift._estimator._x2 - math.radians(28.0)  # about 2.5 deg
    assert math.degrees(d) > 2.0
    expected = math.radians(28.0) + _garrote(d, math.radians(1.0))
    assert shift.measured_angle == pytest.approx(expected, abs=1e-15)


def test_the_angle_status_says_whether_the_shift_estimate_is_on_the_nominal_angle() -> None:
    """/diagnostics: an operator sees the slow mean's offset, and is told when theta0 is out of date."""
    comp = Compensator.from_params({"compensator.nominal_tow_angle_deg": 30.0,
                                    "compensator.angle_estimator": "shift",
                                    "compensator.wave_period": 5.0}, "rigorous_sheave")

    def angle_status(t: float, angle: float) -> Health:
        setpoint = comp.update(t, np.zeros(3), np.zeros(3), angle, t)
        return next(h for h in setpoint.health if h.name.endswith("tow/angle"))

    status = angle_status(0.0, math.radians(30.4))
    assert status.level == Level.OK and "nominal; the line's slow mean is +0.40 deg off it" in status.message
    assert status.values["shift_deg"] == "0.400" and status.values["angle_estimator"] == "shift"
    for k in range(1, int(60 * RATE)):
        status = angle_status(k / RATE, math.radians(36.0))
    assert status.level == Level.OK
    assert "shifted: the line's slow mean is +6.00 deg off the nominal 30.00 deg" in status.message
    assert "compensator.nominal_tow_angle_deg" in status.message


@settings(max_examples=60, deadline=None, derandomize=True)
@given(
    nominal_deg=st.floats(10.0, 70.0),
    band_deg=st.floats(0.0, 3.0),
    offset_deg=st.floats(-10.0, 10.0),
    whip_deg=st.floats(0.0, 5.0),
    period=st.floats(2.0, 15.0),
)
def test_shift_lies_between_theta0_and_the_slow_mean_within_the_band(
    nominal_deg: float, band_deg: float, offset_deg: float, whip_deg: float, period: float
) -> None:
    """Whatever the tow: the estimate is never farther than delta from the slow mean, never on the
    far side of it from theta0, and never beyond the slow mean's own excursion."""
    nominal, band = math.radians(nominal_deg), math.radians(band_deg)
    est = AngleEstimator(AngleEstimatorConfig(mode="shift", wave_period=period, dead_band=band), nominal)
    w = 2 * math.pi / period
    for k in range(0, int(40 * RATE), 7):
        tk = k / RATE
        ramp = math.radians(offset_deg) * min(tk / 10.0, 1.0)  # the mean moves over 10 s
        m = nominal + ramp + math.radians(whip_deg) * math.sin(w * tk)
        theta = est.update(tk, m)
        mean = est.slow_mean
        assert mean is not None
        assert abs(theta - mean) <= band + 1e-12
        assert min(nominal, mean) - 1e-12 <= theta <= max(nominal, mean) + 1e-12


@pytest.mark.parametrize("mode", ["mean", "shift"])
def test_a_dropout_is_no_data_the_slow_mean_holds_across_it(mode: str) -> None:
    """30 s without an angle, then a sample 3 deg off with the whip: integrating across the gap
    would take that one sample as the angle of the whole gap (the estimate jumps 3 deg, beyond
    the shift band); the estimate holds instead, and a real change during the gap is then
    followed at the filter's own pace."""
    config = AngleEstimatorConfig(mode=mode, wave_period=5.0, max_gap=1.0)
    est = AngleEstimator(config, MEAN)
    for k in range(int(60 * RATE)):
        est.update(k / RATE, MEAN)
    before = est.estimate
    assert before == pytest.approx(MEAN, abs=1e-12)
    after_gap = est.update(90.0, MEAN + math.radians(3.0))
    assert after_gap == before and est.rate == 0.0
    # without the gap limit the same sample moves the estimate by nearly all of the 3 deg
    naive = AngleEstimator(replace(config, max_gap=math.inf), MEAN)
    for k in range(int(60 * RATE)):
        naive.update(k / RATE, MEAN)
    jumped = naive.update(90.0, MEAN + math.radians(3.0))
    assert math.degrees(naive.slow_mean - MEAN) > 2.9 and math.degrees(jumped - MEAN) > 2.6
    # a mean that really moved by 3 deg during the gap is followed afterwards (tau = 5 s)
    for k in range(1, int(40 * RATE)):
        est.update(90.0 + k / RATE, MEAN + math.radians(3.0))
    s = 40.0 / 5.0  # the step response 1 - (1 + s) e^-s of the mean, 8 time constants on
    mean_deg = 3.0 * (1.0 - (1.0 + s) * math.exp(-s))
    assert math.degrees(est.slow_mean - MEAN) == pytest.approx(mean_deg, abs=0.005)
    expected = mean_deg if mode == "mean" else mean_deg - 1.0 / mean_deg  # shift: bias delta^2 / d
    assert math.degrees(est.estimate - MEAN) == pytest.approx(expected, abs=0.005)


def test_the_compensator_gives_its_estimator_the_angle_stale_timeout_as_the_gap_limit() -> None:
    comp = Compensator.from_params({"compensator.nominal_tow_angle_deg": 30.0,
                                    "compensator.angle_estimator": "shift",
                                    "compensator.angle_stale_timeout": 0.4}, "rigorous_sheave")
    assert comp._estimator.config.max_gap == 0.4
