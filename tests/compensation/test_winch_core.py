"""Pure-core tests of the winch: motor model, PD loop, quantisation, limits and the setpoint guard."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tow_common.health import Level
from tow_common.scenario import ScenarioError
from tow_compensation.dc_motor import DcMotorBackend, MotorParams
from tow_compensation.winch import GAIN_SETS, Mode, Winch, WinchConfig


def second_order_step(t: np.ndarray, size: float, kp: float, kd: float, m: MotorParams) -> np.ndarray:
    """Analytic step response of the PD loop with L = 0, no sampling, no quantisation.

    With ``Kp = kp Vs N``, ``Kd = kd Vs N`` (V per motor rad, N = counts per motor rad):
    ``R J th'' + (R b + Kt Ke + Kt Kd) th' + Kt Kp th = Kt Kp th_ref``.
    """
    n = m.encoder_counts_per_rev / (2.0 * math.pi) / m.gear_ratio
    Kp, Kd = kp * m.supply_voltage * n, kd * m.supply_voltage * n
    a2 = m.resistance * m.inertia
    a1 = m.resistance * m.friction + m.torque_constant * (m.back_emf_constant + Kd)
    a0 = m.torque_constant * Kp
    roots = np.roots([a2, a1, a0])
    s1, s2 = roots[0], roots[1]
    y = 1.0 + (s2 * np.exp(s1 * t) - s1 * np.exp(s2 * t)) / (s1 - s2)
    return size * np.real(y)


def run(w: Winch, t_end: float, step: float = 1e-3, tension: float = 0.0) -> list:
    out = []
    t = w.t
    n = round((t_end - t) / step)
    for k in range(1, n + 1):
        out.append(w.advance(t + k * step, tension))
    return out


def test_defaults_are_table3_and_bad_keys_are_named() -> None:
    cfg = WinchConfig.from_params({})
    assert (cfg.kp, cfg.kd) == GAIN_SETS["table3"] == (0.0067, 0.00049)
    m = cfg.motor
    assert (m.back_emf_constant, m.resistance, m.inductance, m.inertia, m.friction) == (
        1.4e-3,
        5.0,
        5e-3,
        1e-5,
        1.4e-4,
    )
    assert m.encoder_counts_per_rev == 720 and cfg.control_rate == 1000.0 and cfg.model == "dc_motor"
    assert WinchConfig.from_params({"winch.gain_set": "tuned_0p12s"}).kp == GAIN_SETS["tuned_0p12s"][0]
    assert WinchConfig.from_params({"winch.gain_set": "tuned_0p12s", "winch.kp": 0.01}).kp == 0.01
    with pytest.raises(ScenarioError, match=r"winch\.resistance"):
        WinchConfig.from_params({"winch.resistance": -1.0})
    with pytest.raises(ScenarioError, match=r"winch\.model"):
        WinchConfig.from_params({"winch.model": "hydraulic"})
    with pytest.raises(ScenarioError, match=r"winch\.payout_min"):
        WinchConfig.from_params({"winch.payout_min": 1.0, "winch.payout_max": 0.5})


def test_motor_integration_is_exact_and_reaches_the_steady_speed() -> None:
    m = MotorParams()
    coarse, fine = DcMotorBackend(m), DcMotorBackend(m)
    coarse.write_duty(0.5)
    fine.write_duty(0.5)
    for _ in range(100):
        coarse.advance(1e-3, 0.0)
        for _ in range(10):
            fine.advance(1e-4, 0.0)
    a, b = coarse.truth(), fine.truth()
    assert a.motor_speed == pytest.approx(b.motor_speed, rel=1e-9)
    assert a.current == pytest.approx(b.current, rel=1e-9)
    for _ in range(20):  # 2 s more: many mechanical time constants (J/b = 71 ms)
        coarse.advance(0.1, 0.0)
    kt, ke, R, bf = m.torque_constant, m.back_emf_constant, m.resistance, m.friction
    v = 0.5 * m.supply_voltage
    w_ss = kt * v / (R * bf + kt * ke)
    s = coarse.truth()
    assert s.motor_speed == pytest.approx(w_ss, rel=1e-6)
    assert s.current == pytest.approx((v - ke * w_ss) / R, rel=1e-6)
    assert s.rate == pytest.approx(w_ss * m.drum_radius / m.gear_ratio, rel=1e-6)


def test_electrical_time_constant_of_a_locked_rotor_current_rise() -> None:
    m = MotorParams(inertia=1e3)  # effectively locked rotor: i(t) = V/R (1 - exp(-t R / L))
    motor = DcMotorBackend(m)
    motor.write_duty(1.0)
    motor.advance(m.inductance / m.resistance, 0.0)
    assert motor.read_current() == pytest.approx(
        m.supply_voltage / m.resistance * (1 - math.exp(-1)), rel=1e-3
    )


@pytest.mark.parametrize("size", [0.005, 0.01])
def test_small_step_matches_the_analytic_second_order_response(size: float) -> None:
    w = Winch.from_params({})
    w.advance(0.0)
    w.command(size, 0.0)
    states = run(w, 1.0)
    t = np.array([s.t for s in states])
    y = np.array([s.true_payout for s in states])
    cfg = w.config
    ya = second_order_step(t, size, cfg.kp, cfg.kd, cfg.motor)
    assert max(abs(s.duty) for s in states) < 1.0  # linear range: never saturated
    assert np.max(np.abs(y - ya)) < 0.02 * size
    t90_sim = t[np.argmax(y >= 0.9 * size)]
    t90_ana = t[np.argmax(ya >= 0.9 * size)]
    assert abs(t90_sim - t90_ana) < 0.01


def test_large_step_saturates_the_duty_and_runs_near_no_load_speed() -> None:
    w = Winch.from_params({"winch.current_max": 100.0})
    w.advance(0.0)
    w.command(0.2, 0.0)
    states = run(w, 0.4)
    m = w.motor
    w_nl = (
        m.torque_constant
        * m.supply_voltage
        / (m.resistance * m.friction + m.torque_constant * m.back_emf_constant)
    )
    v_nl = w_nl * m.metres_per_motor_rad
    assert max(abs(s.duty) for s in states) == 1.0
    assert "duty_saturated" in states[0].health[0].values
    peak = max(s.true_rate for s in states)
    assert 0.9 * v_nl < peak <= v_nl * 1.0001


def test_encoder_quantisation() -> None:
    w = Winch.from_params({})
    q = w.motor.metres_per_count
    w.advance(0.0)
    w.command(0.3 * q, 0.0)  # less than half a count: the encoder sees no error
    states = run(w, 0.2)
    assert all(s.duty == 0.0 and s.true_payout == 0.0 for s in states)
    w.command(37.4 * q, 0.0)
    states = run(w, 1.5)
    final = states[-1]
    assert final.payout / q == pytest.approx(round(final.payout / q), abs=1e-9)  # whole counts
    assert abs(final.payout / q - 37.4) <= 1.0
    assert abs(final.true_payout / q - 37.4) <= 1.0


def test_static_deflection_under_line_tension() -> None:
    tension = 0.05  # N, well inside the stall torque
    w = Winch.from_params({})
    w.advance(0.0)
    w.command(0.0, 0.0)
    states = run(w, 2.0, tension=tension)
    m, cfg = w.motor, w.config
    # static balance: Kt i = F r / G and R i = V = kp Vs (-e counts): e = -F r / (G Kt) R / (kp Vs)
    counts = tension * m.metres_per_motor_rad / m.torque_constant * m.resistance / (cfg.kp * m.supply_voltage)
    assert states[-1].payout / m.metres_per_count == pytest.approx(counts, abs=1.0)
    # the unfiltered D term chatters at the count boundary; the mean torque balances the load
    mean_effort = float(np.mean([s.effort for s in states[-1000:]]))
    assert mean_effort == pytest.approx(-tension * m.metres_per_motor_rad, rel=0.1)


def test_a_setpoint_outside_the_payout_limits_is_refused_with_an_error_and_held_at_the_edge() -> None:
    w = Winch.from_params({"winch.payout_max": 0.01, "winch.payout_min": -0.01})
    w.advance(0.0)
    w.command(0.05, 0.3)
    first = w.advance(0.001)
    limits = {h.name: h for h in first.health}["limits"]
    assert limits.level == Level.ERROR and "refused" in limits.message and "edge 0.01 m" in limits.message
    assert "winch.payout_max" in limits.message and limits.values["refused_setpoint_m"] == "0.05"
    final = run(w, 1.5)[-1]
    assert final.payout == pytest.approx(0.01, abs=2 * w.motor.metres_per_count)
    # a tension the motor cannot hold drags the line out beyond the limit: ERROR
    w2 = Winch.from_params({"winch.payout_max": 0.01})
    w2.advance(0.0)
    w2.command(0.0, 0.0)
    final = run(w2, 1.0, tension=2.0)[-1]
    assert final.payout > 0.01
    assert {h.name: h for h in final.health}["limits"].level == Level.ERROR


def test_current_and_rate_limits() -> None:
    w = Winch.from_params({"winch.current_max": 0.5})
    w.advance(0.0)
    w.command(0.1, 0.0)
    states = run(w, 0.5)
    assert max(abs(s.current) for s in states) < 0.5 * 1.1
    assert any({h.name: h for h in s.health}["drive"].level == Level.WARN for s in states)
    w = Winch.from_params({"winch.rate_max": 0.1, "winch.current_max": 100.0})
    w.advance(0.0)
    w.command(0.1, 0.0)
    states = run(w, 1.5)
    # the drive caps the duty once the encoder rate (10 ms window, 0.017 m/s resolution) exceeds
    # rate_max; after the detection lag of the first ~50 ms the line runs at about rate_max
    assert max(s.true_rate for s in states[200:]) < 0.1 * 1.1
    assert any({h.name: h for h in s.health}["drive"].level == Level.WARN for s in states)
    assert states[-1].payout == pytest.approx(0.1, abs=2 * w.motor.metres_per_count)


def _tracking_winch(**params: float) -> tuple[Winch, float]:
    """A winch tracking a 0.2 m/s ramp for 1 s with setpoints at 100 Hz; returns it and t."""
    w = Winch.from_params({"winch.hold_deceleration": 1.0, **params})
    t = 0.0
    w.advance(t)
    w.command(0.0, 0.2, t)
    for _ in range(100):
        t += 0.01
        w.advance(t)
        assert w.command(0.2 * t, 0.2, t)
    return w, t


def test_stale_setpoint_holds_with_bounded_deceleration_and_resumes_cleanly() -> None:
    w, t = _tracking_winch()
    assert w.mode == Mode.TRACK
    states = run(w, t + 1.0)
    stale = [s for s in states if s.mode == Mode.HOLD.value]
    assert stale, "never went to hold"
    assert {h.name: h for h in stale[0].health}["setpoint"].level == Level.STALE
    entry = states.index(stale[0])
    refs = np.array([s.reference for s in states[entry:]])  # starts at the measured payout
    acc = np.diff(refs, 2) / 1e-6
    assert np.max(np.abs(acc)) <= 1.0 * 1.001 + 1e-6
    held = states[-1].payout
    assert abs(states[-1].true_rate) < 0.01
    # braking distance is bounded: at most v^2 / (2 a) beyond the ramp position + tracking lag
    assert held < 0.2 * (t + 0.5) + 0.2**2 / 2.0 + 0.02
    # valid setpoints again: catch up without jumps in the reference, then track
    t = states[-1].t
    target = held + 0.05
    refs = []
    for _ in range(100):
        t += 0.01
        refs.extend(s.reference for s in run(w, t))
        assert w.command(target, 0.0, t)
    assert w.mode == Mode.TRACK
    assert np.max(np.abs(np.diff(refs))) <= w.config.rate_max * 1e-3 + 1e-9
    assert {h.name: h for h in w.advance(t + 0.001).health}["setpoint"].level == Level.OK


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_setpoint_is_rejected_and_tracking_resumes(bad: float) -> None:
    w, t = _tracking_winch()
    assert not w.command(bad, 0.2, t + 0.01)
    s = w.advance(t + 0.01)
    assert s.mode == Mode.HOLD.value
    sp = {h.name: h for h in s.health}["setpoint"]
    assert sp.level == Level.WARN and "NaN" in sp.message
    assert not w.command(0.0, math.nan, t + 0.02)
    assert w.command(0.2 * (t + 0.03), 0.2, t + 0.03)
    assert w.mode == Mode.CATCH_UP
    for k in range(4, 80):
        w.advance(t + 0.01 * k)
        w.command(0.2 * (t + 0.01 * k), 0.2, t + 0.01 * k)
    assert w.mode == Mode.TRACK
    assert all(math.isfinite(v) for v in (s.payout, s.rate, s.effort, s.current))


def test_setpoint_jump_beyond_rate_limit_is_rejected() -> None:
    w, t = _tracking_winch(**{"winch.rate_max": 1.0})
    assert not w.command(0.2 * t + 0.5, 0.2, t + 0.01)  # 0.5 m in 10 ms = 50 m/s
    s = w.advance(t + 0.01)
    sp = {h.name: h for h in s.health}["setpoint"]
    assert s.mode == Mode.HOLD.value and sp.level == Level.WARN and "rate_max" in sp.message
    assert w.command(0.2 * (t + 0.02), 0.2, t + 0.02)  # consistent with the last accepted one
    assert not w.command(1.0, 0.0, t + 0.01)  # stamp going backwards
    assert w.mode == Mode.HOLD


def test_ideal_model_follows_the_setpoint_exactly() -> None:
    w = Winch.from_params({"winch.model": "ideal"})
    w.advance(0.0)
    assert w.command(0.0, 0.0, 0.0)
    for k in range(1, 200):
        t = 0.01 * k
        w.advance(t)
        sp = 0.5 * math.sin(2 * math.pi * 0.7 * t)
        assert w.command(sp, 0.0, t)
        s = w.state()
        assert s.payout == sp and s.t == pytest.approx(t)


def test_advance_in_chunks_equals_advance_per_tick_and_ends_at_t_end() -> None:
    a, b = Winch.from_params({}), Winch.from_params({})
    for w in (a, b):
        w.advance(0.0)
        w.command(0.02, 0.0)
    run(a, 0.3, step=1e-3)
    run(b, 0.3, step=1e-2)
    assert a.state().true_payout == pytest.approx(b.state().true_payout, rel=1e-9)
    s = b.advance(0.3125)  # not on the tick grid: the plant is integrated to t_end itself
    assert s.t == 0.3125


def _t90(params: dict, size: float) -> float:
    w = Winch.from_params(params)
    w.advance(0.0)
    w.command(size, 0.0)
    for s in run(w, 1.0):
        if s.true_payout >= 0.9 * size:
            return s.t
    return math.inf


def test_table3_is_slower_than_the_papers_rise_time_and_the_tuned_set_meets_it() -> None:
    # Table 3 at the 12 V default supply: about 0.24 s, twice the paper's stated 0.12 s
    assert _t90({}, 0.005) > 0.2
    # the tuned set meets 0.12 s on small steps (the claim in docs/winch.md)
    tuned = {"winch.gain_set": "tuned_0p12s"}
    for size in (0.002, 0.005):
        assert 0.11 <= _t90(tuned, size) <= 0.13


def test_direct_command_after_a_nan_hold_catches_up_instead_of_stepping() -> None:
    w = Winch.from_params({})
    w.advance(0.0)
    w.command(0.0, 0.0)
    run(w, 0.1)
    assert not w.command(math.nan, 0.0)
    run(w, 0.2)
    assert w.command(0.05, 0.0)
    assert w.mode == Mode.CATCH_UP
    refs = [s.reference for s in run(w, 0.6)]
    assert np.max(np.abs(np.diff(refs))) <= w.config.rate_max * 1e-3 + 1e-12


def test_hold_never_brakes_past_a_payout_limit() -> None:
    w, t = _tracking_winch(**{"winch.payout_max": 0.21, "winch.hold_deceleration": 0.1})
    # ramp at 0.2 m/s is at 0.2 m; stale now, braking at 0.1 m/s^2 would need 0.2 m more
    states = run(w, t + 2.0)
    assert any(s.mode == Mode.HOLD.value for s in states)
    assert max(s.reference for s in states) <= 0.21
    assert states[-1].payout <= 0.21 + 2 * w.motor.metres_per_count


@pytest.mark.parametrize("model", ["ideal", "dc_motor"])
def test_catches_up_with_a_wave_accelerating_faster_than_the_hold_limit(model: str) -> None:
    # 0.5 m at 0.7 Hz accelerates at 9.7 m/s^2, far above hold_deceleration (2 m/s^2): the
    # catch-up after start-up must still end and hand over to tracking within a second.
    w = Winch.from_params({"winch.model": model, "winch.payout_max": 5.0})
    omega = 2 * math.pi * 0.7
    tracked_at = None
    for k in range(300):
        t = k * 0.01
        w.advance(t, 0.0)
        w.command(0.05 * math.sin(omega * t) if model == "dc_motor" else 0.5 * math.sin(omega * t),
                  (0.05 if model == "dc_motor" else 0.5) * omega * math.cos(omega * t), t)
        if tracked_at is None and w.mode == Mode.TRACK:
            tracked_at = t
    assert tracked_at is not None and tracked_at < 1.0, f"still catching up after 3 s ({tracked_at})"


@pytest.mark.parametrize("feedforward", ["none", "velocity"])
def test_ideal_winch_that_runs_only_the_last_tick_matches_every_tick(feedforward):
    """The ideal winch's shortcut (Winch._ticks_repeat: only the last 1 kHz tick due) gives the
    states, health included, of running every tick: through setpoint gaps shorter and longer
    than winch.setpoint_timeout (stale hold), a jump (hold and catch-up) and partial steps."""

    shortcuts: list[bool] = []

    def run(every_tick: bool) -> list[object]:
        w = Winch.from_params({"winch.model": "ideal", "cable.length": 40.0,
                               "winch.feedforward": feedforward})
        if every_tick:
            w._ticks_repeat = lambda: False  # type: ignore[method-assign]
        else:
            repeats = w._ticks_repeat
            w._ticks_repeat = lambda: shortcuts.append(repeats()) or shortcuts[-1]  # type: ignore[method-assign]
        out: list[object] = []
        for k in range(2500):
            if 800 < k < 820 or 1200 < k < 1290:
                continue
            t = k * 0.01
            out.append(w.advance(t, 100.0, t))
            jump = 0.3 if k == 2000 else 0.0
            w.command(0.5 * math.sin(0.7 * t) + jump, 0.35 * math.cos(0.7 * t), t)
            out += [w.state(), w.reading(), w.t]
            if k % 97 == 0:
                w.run_to(t + 0.0043)
                out.append(w.state())
        return out

    assert run(every_tick=False) == run(every_tick=True)
    # the shortcut ran (tracking) unless the reference moves along the setpoint's rate
    assert (sum(shortcuts) > 2000) == (feedforward == "none")


# --- the count of the ticks due (Winch._run's shortcut) -----------------------------------------

@settings(max_examples=500, deadline=None)
@given(t0=st.one_of(st.floats(min_value=-1e4, max_value=1e4), st.sampled_from([0.0, 0.1, 1e-3])),
       dt=st.one_of(st.sampled_from([1e-3, 1e-4, 0.01, 1.0 / 3.0]), st.floats(min_value=1e-6, max_value=1.0)),
       ticks=st.integers(min_value=0, max_value=10**6),
       ahead=st.one_of(st.floats(min_value=-1.0, max_value=50.0), st.sampled_from([0.0, 1.0, 10.0, 9.9999])))
def test_ticks_due_counts_as_the_stepping_loop(t0, dt, ticks, ahead) -> None:
    from tow_compensation.winch import _ticks_due

    limit = t0 + ticks * dt + ahead * dt + 1e-9
    n, upcoming = 0, t0 + (ticks + 1) * dt  # the loop _ticks_due stands for
    while upcoming <= limit:
        n += 1
        upcoming = t0 + (ticks + n + 1) * dt
    assert _ticks_due(t0, dt, ticks, limit) == n


def test_a_clock_stepped_back_restarts_the_control_loop_with_a_hold_then_tracks() -> None:
    """The node's clock steps back 30 s (an NTP correction; a recording played again on
    simulated time). Before, no tick ran until the clock caught up: the drive kept its last
    command for 30 s. Now the loop restarts on the new clock: it holds from the measured payout
    (WARN naming the clock), the plant keeps being controlled, and the setpoints stamped on the
    new clock are followed again after a catch-up."""
    w, t = _tracking_winch()
    assert w.mode == Mode.TRACK
    back = t - 30.0
    state = w.advance(back)
    assert w.t == back and w.mode == Mode.HOLD
    setpoint = {h.name: h for h in state.health}["setpoint"]
    assert setpoint.level == Level.WARN and "clock stepped back" in setpoint.message
    # the loop ticks on the new clock: the hold brakes the drum to rest within a second
    states = run(w, back + 1.0)
    assert len(states) == 1000 and states[-1].t == pytest.approx(back + 1.0)
    assert abs(states[-1].true_rate) < 0.01
    held = states[-1].payout
    # setpoints on the new clock: accepted (no 'stamp went backwards'), caught up, tracked
    tn = states[-1].t
    refs = []
    for _ in range(150):
        tn += 0.01
        refs.extend(s.reference for s in run(w, tn))
        assert w.command(held + 0.05, 0.0, tn)
    assert w.mode == Mode.TRACK
    assert np.max(np.abs(np.diff(refs))) <= w.config.rate_max * 1e-3 + 1e-9  # no jump
    assert w.advance(tn + 0.001).payout == pytest.approx(held + 0.05, abs=2e-3)


def test_a_small_step_back_of_the_clock_is_not_a_new_time_line() -> None:
    """Within winch.setpoint_timeout the winch waits for the clock (jitter, a late tick)."""
    w, t = _tracking_winch()
    w.advance(t - 0.5 * w.config.setpoint_timeout)
    assert w.t == t and w.mode == Mode.TRACK


def test_setpoint_clock_keeps_the_stamps_spacing_of_a_burst_and_never_runs_ahead() -> None:
    """Live setpoints are placed by their stamps (SetpointClock), not by their arrival: ten
    setpoints 10 ms apart arriving together keep their spacing (the winch's jump check sees 1
    m/s, not 10 m/s in a microsecond), never after the clock, at most setpoint_timeout / 2 behind
    it; out of order: before the previous one (refused); a stream stepped back: again at now."""
    from tow_compensation.winch import SetpointClock

    clock = SetpointClock(0.5)
    assert clock.place(100.0, 5000.0) == 5000.0  # the first: at now, whatever the stamp's clock
    placed = [clock.place(100.0 + 0.01 * k, 5000.1 + 1e-6 * k) for k in range(1, 11)]  # a burst
    assert all(b - a == pytest.approx(0.01, abs=1e-9) for a, b in itertools.pairwise(placed))
    assert all(t <= 5000.1 + 1e-5 for t in placed)
    # a stamp clock 10 % slow: placed at most 0.25 s behind the node clock (never stale)
    t_last = placed[-1]
    for k in range(1, 400):
        now = 5000.1 + 0.01 * k
        t_last = clock.place(100.1 + 0.009 * k, now)
        assert now - 0.25 - 1e-9 <= t_last <= now
    # out of order: placed before the previous one, the anchor kept
    assert clock.place(100.1 + 0.009 * 399 - 0.005, 5004.1) < t_last
    assert clock.place(100.1 + 0.009 * 400, 5004.11) > t_last
    # stepped back for good (a restarted compensator): again at now
    assert clock.place(10.0, 5004.12) == 5004.12
    # and the winch takes a fast burst it refused when timed by arrival
    winch = Winch.from_params({"winch.model": "ideal", "cable.length": 1000.0})
    clock = SetpointClock(winch.config.setpoint_timeout)
    winch.run_to(0.0)
    assert winch.command(0.0, 1.0, clock.place(0.0, 0.0))
    for k in range(1, 31):
        now = 0.1 * ((k - 1) // 10 + 1) + 1e-6 * k  # then bursts of 10, every 100 ms
        winch.run_to(now)
        assert winch.command(0.01 * k, 1.0, clock.place(0.01 * k, now)), k  # 1 m/s
        # timed by arrival (before): the second of each burst is a jump
    winch = Winch.from_params({"winch.model": "ideal", "cable.length": 1000.0})
    winch.run_to(0.0)
    assert winch.command(0.0, 1.0, 0.0)
    assert winch.command(0.01, 1.0, 0.1) and not winch.command(0.02, 1.0, 0.1 + 2e-6)
