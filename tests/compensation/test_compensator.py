"""Compensator core: configuration, the law behind the guard, and the safe hold on bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tow_common.health import Level
from tow_common.methods import METHODS
from tow_common.scenario import ScenarioError, load_scenario
from tow_compensation import compensation_laws as cl
from tow_compensation.compensator import Compensator, Setpoint

DEG = math.pi / 180.0
NAN = math.nan
PARAMS = {
    "sheave.height_above_waterline": 2.5,
    "compensator.nominal_tow_angle_deg": 25.0,
    "compensator.stale_timeout": 0.5,
    "compensator.angle_stale_timeout": 1.0,
    "compensator.hold_ramp_time": 0.4,
}
D = np.array([0.2, 0.0, 0.3])
V = np.array([0.5, 0.0, 1.0])
TH = 27.0 * DEG


def make(method: str, **extra) -> Compensator:
    return Compensator.from_params({**PARAMS, **extra}, method)


def by_name(sp: Setpoint) -> dict[str, object]:
    return {h.name: h for h in sp.health}


def messages(sp: Setpoint) -> str:
    return "\n".join(h.message for h in sp.health)


def run_good(c: Compensator, steps: int = 10, dt: float = 0.01) -> Setpoint:
    sp = None
    for k in range(steps):
        t = k * dt
        sp = c.update(t, D * (1 + k * 0.01), V, TH, t)
    assert sp is not None
    return sp


# --- configuration ---------------------------------------------------------------------------


@pytest.mark.parametrize("method", METHODS)
def test_every_method_builds_from_the_shipped_scenario(method):
    p = load_scenario("preliminary").params("no_compensation" if method == "none" else method)
    c = Compensator.from_params(p, method)
    sp = c.update(0.0, (0.0, 0.0, 0.1), (0.0, 0.0, 0.0), 20 * DEG, 0.0)
    assert math.isfinite(sp.payout) and math.isfinite(sp.rate) and not sp.holding


def test_unknown_method_and_missing_keys_are_named():
    with pytest.raises(ScenarioError, match="unknown method 'bogus'"):
        Compensator.from_params(PARAMS, "bogus")
    with pytest.raises(ScenarioError, match=r"compensator\.nominal_tow_angle_deg: required"):
        Compensator.from_params({"sheave.height_above_waterline": 2.0}, "simplified_sheave")
    with pytest.raises(ScenarioError, match=r"sheave\.height_above_waterline: required"):
        Compensator.from_params({"compensator.nominal_tow_angle_deg": 20.0}, "rigorous_waterline")
    with pytest.raises(ScenarioError, match=r"nominal_tow_angle_deg: must be in \(0, 90\]"):
        make("simplified_sheave", **{"compensator.nominal_tow_angle_deg": 0.0})
    with pytest.raises(ScenarioError, match=r"compensator\.waterline_reference: must be one of"):
        make("rigorous_waterline", **{"compensator.waterline_reference": "median"})


@pytest.mark.parametrize("method", ["simplified_waterline", "rigorous_waterline"])
@pytest.mark.parametrize("h0", [0.0, -0.3])
def test_waterline_methods_refuse_a_tow_point_not_above_the_water(method, h0):
    """One line naming the key, the value and the methods that run with it (a tow from a sheave
    at or under the water: --method all refuses the whole batch on the waterline laws)."""
    with pytest.raises(ScenarioError, match=r"sheave\.height_above_waterline: must be > 0") as err:
        make(method, **{"sheave.height_above_waterline": h0})
    assert f"got {h0}" in str(err.value)
    assert str(err.value).endswith("--method none,simplified_sheave,rigorous_sheave")


def test_sheave_methods_accept_a_tow_point_below_the_water():
    c = make("rigorous_sheave", **{"sheave.height_above_waterline": -0.3})
    assert c.update(0.0, D, V, TH, 0.0).payout == pytest.approx(0.2 * math.cos(TH) + 0.3 * math.sin(TH))


# --- the law behind the guard ----------------------------------------------------------------


@pytest.mark.parametrize("method", METHODS)
def test_good_input_gives_the_law(method):
    c = make(method, **{"compensator.waterline_reference": "nominal"})
    sp = c.update(1.0, D, V, TH, 1.0)
    geometry = cl.LawGeometry(2.5, 25.0 * DEG)
    assert (sp.payout, sp.rate) == pytest.approx(cl.LAWS[method](D, V, geometry, TH))
    assert not sp.holding and sp.publish and sp.t == 1.0
    assert all(h.level == Level.OK for h in sp.health)


def test_rigorous_waterline_reference_is_the_first_angle_by_default():
    c = make("rigorous_waterline")
    first = c.update(0.0, (0, 0, 0), (0, 0, 0), 31.0 * DEG, 0.0)
    assert first.payout == pytest.approx(0.0, abs=1e-12)  # the tow as found: no start-up step
    assert c.reference_angle == pytest.approx(31.0 * DEG)
    nominal = make("rigorous_waterline", **{"compensator.waterline_reference": "nominal"})
    sp = nominal.update(0.0, (0, 0, 0), (0, 0, 0), 31.0 * DEG, 0.0)
    assert sp.payout == pytest.approx(2.5 / math.sin(31 * DEG) - 2.5 / math.sin(25 * DEG))


def test_max_payout_narrows_the_envelope_refused_setpoints_are_held_at_the_edge_with_an_error():
    c = make("simplified_waterline", **{"compensator.max_payout": 0.5})
    sp = c.update(0.0, (0, 0, 1.0), (0, 0, 1.0), None, None)
    assert sp.payout == 0.5 and sp.rate == 0.0
    status = by_name(sp)["setpoint"]
    assert status.level == Level.ERROR and "compensator.max_payout" in status.message
    assert "outside the payout envelope [-0.5, 0.5] m" in status.message and "edge 0.5 m" in status.message
    sp = c.update(0.01, (0, 0, -1.0), (0, 0, 1.0), None, None)
    assert sp.payout == -0.5 and sp.rate == 0.0


def test_angle_filter_is_a_first_order_low_pass():
    tau = 0.2
    c = make("rigorous_sheave", **{"compensator.angle_filter": tau})
    c.update(0.0, D, V, 20.0 * DEG, 0.0)
    c.update(0.2, D, V, 30.0 * DEG, 0.2)
    assert c.measured_angle == pytest.approx((20.0 + 10.0 * (1 - math.exp(-1.0))) * DEG)
    unfiltered = make("rigorous_sheave")
    unfiltered.update(0.0, D, V, 20.0 * DEG, 0.0)
    unfiltered.update(0.2, D, V, 30.0 * DEG, 0.2)
    assert unfiltered.measured_angle == pytest.approx(30.0 * DEG)


def test_angle_rate_feedforward_uses_the_angle_difference():
    c = make("rigorous_sheave", **{"compensator.angle_rate_feedforward": True})
    c.update(0.0, D, V, 20.0 * DEG, 0.0)
    sp = c.update(0.1, D, V, 21.0 * DEG, 0.1)
    theta_dot = 1.0 * DEG / 0.1
    th = 21.0 * DEG
    expected = (
        V[0] * math.cos(th) + V[2] * math.sin(th) + theta_dot * (-D[0] * math.sin(th) + D[2] * math.cos(th))
    )
    assert sp.rate == pytest.approx(expected)


def test_velocity_pairing_by_stamp_then_newest():
    c = make("simplified_sheave")
    assert c.observe_velocity(1.0, (1.0, 0.0, 0.0)) == []
    assert c.observe_velocity(1.01, (2.0, 0.0, 0.0)) == []
    assert c.update(1.0, D, None).rate == pytest.approx(math.cos(25 * DEG))  # same stamp
    assert c.update(1.02, D, None).rate == pytest.approx(2 * math.cos(25 * DEG))  # newest


def test_passing_the_same_angle_sample_again_is_not_a_duplicate():
    c = make("rigorous_sheave")
    for k in range(5):
        sp = c.update(0.01 * k, D, V, TH, 0.0)  # batch style: the held sample until the next one
    assert not sp.holding and all(h.level == Level.OK for h in sp.health)


# --- bad input: safe hold --------------------------------------------------------------------


@pytest.mark.parametrize("method", METHODS)
def test_nan_displacement_holds_the_last_payout_and_ramps_the_rate(method):
    c = make(method)
    last = run_good(c)
    t0 = 0.1
    sp = c.update(t0, (0.0, NAN, 0.0), V, TH, t0)
    assert sp.holding and sp.publish and sp.payout == last.payout and sp.rate == pytest.approx(last.rate)
    h = by_name(sp)["input /sheave/displacement"]
    assert h.level == Level.ERROR and h.values == {
        "topic": "/sheave/displacement",
        "field": "vector.y",
        "value": "nan",
    }
    assert "holding payout" in by_name(sp)["setpoint"].message
    half = c.update(t0 + 0.2, (math.inf, 0.0, 0.0), V, TH, t0 + 0.2)
    assert half.payout == last.payout and half.rate == pytest.approx(0.5 * last.rate)
    done = c.update(t0 + 0.5, (NAN, NAN, NAN), V, TH, t0 + 0.5)
    assert done.payout == last.payout and done.rate == 0.0
    assert "vector.x = inf" in messages(half)


def test_nan_velocity_holds():
    c = make("simplified_sheave")
    last = run_good(c)
    sp = c.update(0.1, D, (0.0, 0.0, -math.inf), None, None)
    assert sp.holding and sp.payout == last.payout
    assert by_name(sp)["input /sheave/velocity"].message == "/sheave/velocity: vector.z = -inf is not finite"


def test_recovery_ramps_from_the_held_payout_to_the_law_over_hold_ramp_time():
    c = make("simplified_sheave")  # hold_ramp_time 0.4 s
    run_good(c)
    held = c.update(0.1, (NAN, 0, 0), V, None, None)
    law = D[0] * math.cos(25 * DEG) + D[2] * math.sin(25 * DEG)
    law_rate = V[0] * math.cos(25 * DEG) + V[2] * math.sin(25 * DEG)
    e0 = held.payout - law
    assert abs(e0) > 1e-3
    first = c.update(0.11, D, V, None, None)  # no step: it starts at the held payout
    assert not first.holding and first.payout == pytest.approx(held.payout, abs=1e-12)
    assert first.rate == pytest.approx(law_rate - e0 / 0.4)
    mid = c.update(0.31, D, V, None, None)
    assert mid.payout == pytest.approx(law + 0.5 * e0, abs=1e-12)
    # while the ramp lasts the setpoint is not the law's: WARN "resuming", never OK
    for sp in (first, mid):
        status = by_name(sp)["setpoint"]
        assert status.level == Level.WARN and "resuming" in status.message
    end = c.update(0.51, D, V, None, None)  # ramp over: the law itself
    assert end.payout == pytest.approx(law, abs=1e-12) and end.rate == pytest.approx(law_rate)
    assert by_name(end)["setpoint"].level == Level.OK
    at_once = make("simplified_sheave", **{"compensator.hold_ramp_time": 0.0})
    run_good(at_once)
    at_once.update(0.1, (NAN, 0, 0), V, None, None)
    assert at_once.update(0.11, D, V, None, None).payout == pytest.approx(law, abs=1e-12)


@pytest.mark.parametrize(("stamp", "word"), [(0.09, "duplicates"), (0.05, "out of order")])
def test_bad_displacement_stamp_is_dropped_and_not_published(stamp, word):
    c = make("simplified_sheave")
    last = run_good(c)
    sp = c.update(stamp, D * 5, V, None, None)
    assert not sp.publish and sp.holding and sp.payout == last.payout
    assert sp.t == pytest.approx(0.09)  # the stream never goes back in time
    h = by_name(sp)["input /sheave/displacement"]
    assert h.level == Level.WARN and word in h.message and h.values["field"] == "header.stamp"
    assert c.update(0.1, D, V, None, None).publish


@pytest.mark.parametrize("deg", [180.0, 200.0, 0.0, -5.0, NAN])
def test_bad_tow_angle_holds_until_a_good_one(deg):
    c = make("rigorous_sheave")
    last = run_good(c)
    sp = c.update(0.1, D, V, deg * DEG, 0.1)
    assert sp.holding and sp.payout == last.payout and math.isfinite(sp.rate)
    h = by_name(sp)["input /tow/angle"]
    assert h.level == Level.ERROR and h.values["topic"] == "/tow/angle" and h.values["field"] == "position[0]"
    assert ("nan" in h.values["value"]) if math.isnan(deg) else (f"({deg:.6g} deg)" in h.values["value"])
    still = c.update(0.11, D, V, None, None)
    assert still.holding
    back = c.update(0.12, D, V, TH, 0.12)
    assert not back.holding


@pytest.mark.parametrize("method", ["rigorous_sheave", "rigorous_waterline"])
@pytest.mark.parametrize("deg", [90.5, 100.0, 120.0])
def test_a_line_leaning_forward_of_the_vertical_is_compensated_not_held(method, deg):
    """A measured angle past 90 deg (a slow or stopped tow swinging forward of the vertical under
    surge and roll) is a valid line direction ``u = (-cos theta, 0, -sin theta)``: the rigorous
    laws use it (the law's payout, OK), where they held on it before (the preliminary line at
    0 m/s: held 51 % of a 60 s run, ellipse -645 % instead of 99.9 %)."""
    c = make(method)
    run_good(c)
    # the line swings there as a line does, 0.5 deg a sample (a jump of tens of degrees in one
    # sample is a faulty sensor: the angle guard holds it, tow_compensation.spike_guard.BurstGuard)
    steps = math.ceil((deg * DEG - TH) / (0.5 * DEG))
    for k in range(1, steps + 1):
        t = 0.09 + 0.01 * k
        sp = c.update(t, D, V, TH + (deg * DEG - TH) * k / steps, t)
    assert not sp.holding
    assert by_name(sp)["input /tow/angle"].level == Level.OK
    geometry = c.config.geometry
    if method == "rigorous_waterline":
        geometry = cl.LawGeometry(geometry.height_above_waterline, geometry.nominal_tow_angle, TH)
    want, _ = cl.law_for(method)(D, V, geometry, deg * DEG, 0.0)
    assert sp.payout == pytest.approx(want)


def test_simplified_methods_ignore_the_angle_entirely():
    c = make("simplified_sheave")
    run_good(c)
    assert not c.update(0.1, D, V, 200 * DEG, 0.1).holding


def test_duplicate_angle_is_dropped_but_the_previous_angle_stays_in_use():
    c = make("rigorous_sheave")
    run_good(c)
    bad = c.observe_angle(0.09, 40.0 * DEG)  # same stamp as the last angle, other value
    assert bad[0].level == Level.WARN and "duplicates" in bad[0].message
    sp = c.update(0.1, D, V, None, None)
    assert not sp.holding and c.measured_angle == pytest.approx(TH)


def test_stale_angle_holds():
    c = make("rigorous_sheave")
    run_good(c)
    fresh = c.update(1.05, D, V, None, None)
    assert not fresh.holding
    sp = c.update(1.2, D, V, None, None)  # newest angle stamped 0.09: 1.11 s old > 1.0 s
    assert sp.holding
    h = by_name(sp)["input /tow/angle"]
    assert h.level == Level.STALE and "stale" in h.message and h.values["value"] == "0.09"


def test_rigorous_law_waits_for_the_first_angle():
    c = make("rigorous_waterline")
    sp = c.update(0.0, D, V, None, None)
    assert sp.holding and sp.payout == 0.0 and sp.rate == 0.0
    assert "/tow/angle: no valid message yet" in messages(sp)


def test_tick_is_silent_while_fresh_and_holds_when_stale():
    c = make("rigorous_sheave")
    last = run_good(c)
    assert c.tick(0.3) is None
    sp = c.tick(0.7)  # last displacement 0.09: 0.61 s old
    assert sp is not None and sp.holding and sp.publish and sp.t == 0.7
    assert sp.payout == last.payout and sp.rate == pytest.approx(last.rate)
    h = by_name(sp)["input /sheave/displacement"]
    assert h.level == Level.STALE and "timeout 0.5 s" in h.message
    later = c.tick(1.2)
    assert later is not None and later.rate == 0.0 and later.payout == last.payout
    assert "input /tow/angle" in {h.name for h in later.health if h.level == Level.STALE}


def test_published_stamps_never_go_back_after_a_stale_period():
    c = make("simplified_sheave")
    run_good(c)
    assert c.tick(0.7).publish  # stale: hold stamped with the clock
    late = c.update(0.65, D, V, None, None)  # data lagging the clock: computed, not published
    assert not late.publish and not late.holding
    assert c.update(0.75, D, V, None, None).publish


def test_tick_publishes_only_for_a_stale_displacement():
    c = make("rigorous_sheave")
    run_good(c)
    c.update(1.0, D, V, None, None)
    sp = c.tick(1.2)  # displacement fresh, angle (0.09) stale
    assert sp is not None and sp.holding and not sp.publish
    assert by_name(sp)["input /tow/angle"].level == Level.STALE


def test_a_dropped_angle_sample_does_not_clear_a_bad_value():
    c = make("rigorous_sheave")
    run_good(c)
    c.observe_angle(0.1, NAN)
    c.observe_angle(0.1, TH)  # same stamp: dropped
    sp = c.update(0.1, D, V, None, None)
    assert sp.holding and by_name(sp)["input /tow/angle"].level == Level.ERROR


def test_tick_reports_a_stream_that_never_started():
    c = make("simplified_sheave")
    assert c.tick(5.0) is None
    sp = c.tick(5.6)
    assert sp is not None and sp.payout == 0.0 and "no valid message for 0.6 s" in messages(sp)


def test_stale_paired_velocity_holds():
    c = make("simplified_sheave")
    c.observe_velocity(0.0, V)
    assert not c.update(0.0, D, None).holding
    sp = c.update(0.8, D, None)
    assert sp.holding and by_name(sp)["input /sheave/velocity"].level == Level.STALE


def test_setpoints_stay_finite_under_random_abuse():
    rng = np.random.default_rng(11)
    specials = [NAN, math.inf, -math.inf, 1e300, 3.0, -2.0]
    for method in METHODS:
        c = make(method, **{"compensator.max_payout": 5.0})
        t = 0.0
        for _ in range(300):
            t += rng.choice([0.01, 0.0, -0.02, 0.7])
            d = rng.normal(0, 0.3, 3)
            v = rng.normal(0, 1.0, 3)
            if rng.random() < 0.2:
                d[rng.integers(3)] = rng.choice(specials)
            if rng.random() < 0.1:
                v[rng.integers(3)] = rng.choice(specials)
            angle = rng.choice([TH, NAN, 2.0, -0.1, rng.uniform(0.05, 1.5)])
            sp = c.update(t, d, v, float(angle), t + rng.choice([0.0, -0.5]))
            assert math.isfinite(sp.payout) and math.isfinite(sp.rate) and abs(sp.payout) <= 5.0
            tick = c.tick(t + rng.uniform(0, 2))
            assert tick is None or (math.isfinite(tick.payout) and math.isfinite(tick.rate))


# --- live change of the nominal tow angle (ROS parameter) ------------------------------------


def test_a_new_nominal_tow_angle_ramps_in_over_the_hold_ramp_time():
    c = make("simplified_sheave")  # hold_ramp_time 0.4 s
    d = np.array([0.3, 0.0, 0.05])
    old = c.update(0.0, d, np.zeros(3))
    assert old.payout == pytest.approx(cl.simplified_sheave(d, np.zeros(3), c.config.geometry)[0])
    c.set_nominal_tow_angle(60.0 * DEG)
    new_law = d[0] * math.cos(60.0 * DEG) + d[2] * math.sin(60.0 * DEG)
    assert abs(new_law - old.payout) > 0.05
    start = c.update(0.01, d, np.zeros(3))
    assert start.payout == pytest.approx(old.payout)  # no step: from the last payout
    half = c.update(0.21, d, np.zeros(3))
    assert half.payout == pytest.approx(0.5 * (old.payout + new_law))
    assert half.rate == pytest.approx((new_law - old.payout) / 0.4)
    done = c.update(0.42, d, np.zeros(3))
    assert done.payout == pytest.approx(new_law) and done.rate == 0.0
    assert c.config.geometry.nominal_tow_angle == pytest.approx(60.0 * DEG)


def test_a_new_nominal_angle_moves_the_nominal_reference_of_rigorous_waterline():
    c = make("rigorous_waterline", **{"compensator.waterline_reference": "nominal",
                                      "compensator.hold_ramp_time": 0.0})
    c.set_nominal_tow_angle(40.0 * DEG)
    sp = c.update(0.0, np.zeros(3), np.zeros(3), 40.0 * DEG, 0.0)
    assert sp.payout == pytest.approx(0.0, abs=1e-12)  # measured = reference: no exposed change
    assert c.reference_angle == pytest.approx(40.0 * DEG)
