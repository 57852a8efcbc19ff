"""A stream whose stamps step back (a clock stepped back, a recording played again, a restarted
driver) starts a new time line instead of being dropped for as long as the step
(``StreamGuard``, docs/reliability.md); the cores restart what they keep in time on it.

The references are independent of the code under test: the analytic motion of a sinusoid and the
compensator run on the same samples without the step."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tow_common.health import Level
from tow_common.input_guard import RESTART_SAMPLES, StreamGuard
from tow_common.scenario import load_scenario
from tow_compensation.compensator import Compensator
from tow_compensation.heave_estimator import OK, REACQUIRING, HeaveEstimator, HeaveFilterConfig
from tow_compensation.imu_to_sheave import ImuToSheave

STEP = 30.0  # s the stamps step back
LEVEL_Q = (0.0, 0.0, 0.0, 1.0)


def _stream(guard: StreamGuard, stamps: list[float]) -> list[list]:
    return [guard.accept(t) for t in stamps]


def test_a_step_back_restarts_the_time_line_after_a_few_samples_in_order() -> None:
    guard = StreamGuard("/ship/pose", stale_timeout=0.5)
    before = [0.01 * k for k in range(1, 101)]
    assert all(v == [] for v in _stream(guard, before))
    after = [1.0 - STEP + 0.01 * k for k in range(1, 11)]
    verdicts = _stream(guard, after)
    # the first ones are dropped as out of order, the RESTART_SAMPLES-th starts the new line
    for v in verdicts[:RESTART_SAMPLES - 1]:
        assert v and v[0].level == Level.WARN and "out of order" in v[0].message
    notice = verdicts[RESTART_SAMPLES - 1]
    assert len(notice) == 1 and notice[0].level == Level.WARN
    assert "stepped back" in notice[0].message and "new time line" in notice[0].message
    assert notice[0].values["field"] == "header.stamp"
    assert guard.restarts == 1
    assert all(v == [] for v in verdicts[RESTART_SAMPLES:])  # the line goes on
    assert guard.last_valid_stamp == after[-1]


@pytest.mark.parametrize("stray", [
    [-99.5],  # one stray old sample
    [-99.5, -99.4],  # two: fewer than RESTART_SAMPLES
    [-99.3, -99.4, -99.5],  # old, but not in order
    [0.9, 0.91, 0.92, 0.93],  # late (within the stale timeout of the newest 1.0): not a step back
])
def test_stray_or_late_old_stamps_never_restart(stray: list[float]) -> None:
    guard = StreamGuard("/ship/pose", stale_timeout=0.5)
    _stream(guard, [0.01 * k for k in range(1, 101)])
    assert all(v and "out of order" in v[0].message for v in _stream(guard, stray))
    assert guard.restarts == 0
    assert guard.accept(1.01) == []  # the stream goes on where it was


def test_a_sample_on_the_time_line_ends_a_run_of_step_backs() -> None:
    guard = StreamGuard("/ship/pose", stale_timeout=0.5)
    _stream(guard, [0.01 * k for k in range(1, 101)])
    guard.accept(-50.0)
    guard.accept(-49.99)
    assert guard.accept(1.01) == []  # on the old line: the run is over
    guard.accept(-49.98)
    assert guard.restarts == 0


def _pose_core() -> ImuToSheave:
    return ImuToSheave.from_params(load_scenario("flume_46cm").params("imu_to_sheave"))


def test_imu_to_sheave_pose_input_resumes_on_the_new_line_with_the_motions_velocity() -> None:
    """A heaving MRU (4 cm, 2 s) whose stamps step back 30 s at 3 s: output again from the
    RESTART_SAMPLES-th sample on, and the velocity is the motion's (no derivative across the
    lines, which would be of order (4 cm / 30 s) off, or worse, a jump over one step)."""
    core = _pose_core()
    w = 2 * math.pi / 2.0
    outputs = []
    for k in range(600):
        t_true = 0.01 * k
        stamp = t_true if t_true < 3.0 else t_true - STEP
        z = 0.04 * math.sin(w * t_true)
        sample, bad = core.on_pose(stamp, (0.0, 0.0, z), LEVEL_Q)
        outputs.append((t_true, sample, bad))
    after = [(t, s, b) for t, s, b in outputs if t >= 3.0]
    resumed = [t for t, s, _ in after if s is not None and not s.held]
    assert resumed and resumed[0] <= 3.0 + 0.01 * RESTART_SAMPLES + 1e-9, resumed[:3]
    assert any(b and "new time line" in b[0].message for _, _, b in after)
    fresh = [(t, s) for t, s, _ in after if s is not None and not s.held]
    # the first sample of the new line starts the derivative afresh (no velocity yet, as at a
    # stream's start); the next ones are the backward differences on the new line alone
    assert fresh[0][1].velocity.tolist() == [0.0, 0.0, 0.0]
    for t, s in fresh[1:]:
        assert s.displacement[2] == pytest.approx(0.04 * math.sin(w * t), abs=1e-12)
        assert s.velocity[2] == pytest.approx(0.04 * w * math.cos(w * t), abs=3e-3)
    assert core.poll(after[-1][0] - STEP)[0].level == Level.OK


def test_the_compensator_follows_the_new_line_as_if_nothing_had_happened() -> None:
    """The setpoints after the restart are published (the stream of published stamps restarts
    with the line) and equal, once the ramp from the few dropped samples is over, those of a
    compensator that never saw the step (same samples, one time line)."""
    params = load_scenario("flume_46cm").params("simplified_sheave")
    stepped, plain = Compensator.from_params(params, "simplified_sheave"), Compensator.from_params(
        params, "simplified_sheave")
    w = 2 * math.pi / 2.0
    ramp = stepped.config.hold_ramp_time
    published_after = []
    for k in range(1, 1200):
        t_true = 0.01 * k
        stamp = t_true if t_true < 3.0 else t_true - STEP
        d = (0.02 * math.cos(w * t_true), 0.0, 0.04 * math.sin(w * t_true))
        v = (-0.02 * w * math.sin(w * t_true), 0.0, 0.04 * w * math.cos(w * t_true))
        got = stepped.update(stamp, d, v)
        want = plain.update(t_true, d, v)
        if t_true >= 3.0:
            if got.publish:
                published_after.append(t_true)
            if t_true > 3.0 + 0.01 * RESTART_SAMPLES + ramp + 0.01:
                assert got.payout == pytest.approx(want.payout, abs=1e-12)
                assert got.rate == pytest.approx(want.rate, abs=1e-12)
                assert got.publish and not got.holding
    assert published_after and published_after[0] <= 3.0 + 0.01 * RESTART_SAMPLES + 1e-9


def test_the_imu_heave_estimate_is_re_acquired_on_the_new_line() -> None:
    """From ok, a new time line is a short dropout: WARN re-acquiring, then ok again, on the
    analytic heave to the flume filter's accuracy."""
    cfg = HeaveFilterConfig(adaptive=False, cutoff_period=20.0, gravity_window=20.0,
                            max_displacement=0.2, max_rate=0.5, max_horizontal=0.2)
    est = HeaveEstimator(cfg)
    level = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
    w, A, g = 2 * math.pi / 2.0, 0.04, 9.80665
    t_step = est.settle_time + cfg.gravity_window + 20.0
    states, errors = [], []
    for k in range(int((t_step + 40.0) / 0.01)):
        t = 0.01 * k
        if t >= t_step and est.state == OK and not states:
            est.new_time_line()
            states.append(est.state)
        stamp = t if t < t_step else t - STEP
        valid = est.step(stamp, level, (0.0, 0.0, g - A * w * w * math.sin(w * t)))
        if t >= t_step:
            states.append(est.state)
            if valid and est.state == OK:
                errors.append(abs(est.displacement[2] - A * math.sin(w * t)))
    assert states[0] == REACQUIRING and states[-1] == OK
    assert errors and max(errors) < 2e-3, max(errors)
    assert np.isfinite(errors).all()
