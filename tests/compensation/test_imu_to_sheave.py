"""imu_to_sheave pure core: pose and IMU inputs, frames, headings and every kind of bad input;
the IMU input's warm-up (no output until the heave estimate has settled), its fault checks
(frame, gravity, plausibility), dropouts and numeric guards."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tow_common import sheave_kinematics as sk
from tow_common.health import Level
from tow_common.scenario import ScenarioError, load_scenario
from tow_compensation.heave_estimator import SETTLE_FRACTION
from tow_compensation.imu_to_sheave import ImuToSheave
from tow_sim.imu_model import ImuModel
from tow_sim.ship_motion import ShipMotion

OFFSET = [-5.5, 0.0, 2.5]
DEG = math.pi / 180.0
G = 9.80665  # m/s^2, what a real IMU reports (ImuModel's 9.81 is the assumption of old)
#: The heave filter without a warm-up, for the tests of the IMU path's arithmetic (frames, lever
#: arms, holds): the gravity of tow_sim's ImuModel given, no settling hold.
#: Output from the first sample: no gravity window, no settling, and no drift check (the start-up
#: transient it would see, metres with settle_time 0, is the warm-up's job)
NO_WARM_UP = {"imu.gravity": 9.81, "heave.settle_time": 0.0, "heave.max_drift": 1e9}
#: A flume-scale heave filter (docs/ship-motion.md): fixed 20 s cut-off (10 x a 2 s wave period),
#: settle time 2.66 x 20 = 53.2 s, bounds for a rig with a few centimetres of stroke.
FLUME = {"heave.adaptive": False, "heave.cutoff_period": 20.0, "heave.gravity_window": 20.0,
         "heave.max_displacement": 0.2, "heave.max_rate": 0.5, "heave.max_horizontal": 0.2}


def _core(**extra: object) -> ImuToSheave:
    p: dict[str, object] = {"sheave.offset": OFFSET}
    p.update(extra)
    return ImuToSheave.from_params(p)


def _pose(core: ImuToSheave, state, stamp=None, heading: float = 0.0):
    R = sk.rot_z(heading) @ sk.rotation(state.attitude)
    return core.on_pose(state.t if stamp is None else stamp, sk.rot_z(heading) @ state.position,
                        sk.quaternion_from_rotation(R))


def test_pose_input_matches_kinematics_and_stamps() -> None:
    motion = ShipMotion.from_params(load_scenario("preliminary").all_params())
    core = _core()
    for k in range(400):
        s = motion.state(k * 0.01)
        out, bad = _pose(core, s)
        assert not bad and out is not None
        assert out.stamp == s.t
        np.testing.assert_allclose(out.displacement, sk.sheave_displacement(s.position, s.attitude, OFFSET),
                                   atol=1e-12)
        if k >= 2:  # 3-point backward difference: O(h^2) error, about 1e-3 m/s here
            v = sk.sheave_velocity(s.velocity, s.attitude, s.angular_velocity, OFFSET)
            np.testing.assert_allclose(out.velocity, v, atol=5e-3)


def test_pose_velocity_with_uneven_stamps() -> None:
    motion = ShipMotion.sinusoid([0, 0, 1.0, 0, 0, 0], [0, 0, 0.1, 0, 0, 0])
    core = _core()
    for t in (0.0, 0.013, 0.021, 0.040):
        out, _ = _pose(core, motion.state(t))
    expected = motion.state(0.040).velocity[2]
    assert out is not None and out.velocity[2] == pytest.approx(expected, rel=1e-4)


def test_heading_fixed_and_track_remove_the_mean_heading() -> None:
    motion = ShipMotion.from_params(load_scenario("preliminary").all_params())
    plain, fixed, track = _core(), _core(**{"heading.mode": "fixed", "heading.mean_deg": 123.0}), _core(
        **{"heading.mode": "track"})
    for k in range(50):
        s = motion.state(0.02 * k)
        a, _ = _pose(plain, s)
        b, _ = _pose(fixed, s, heading=123 * DEG)
        c, _ = _pose(track, s, heading=123 * DEG)
    assert a is not None and b is not None and c is not None
    np.testing.assert_allclose(b.displacement, a.displacement, atol=1e-12)
    # the tracked reference starts at the first heading (yaw 0 at t = 0) and hardly moves in 1 s
    np.testing.assert_allclose(c.displacement, a.displacement, atol=1e-3)


def test_nan_inf_fields_hold_last_valid_displacement() -> None:
    motion = ShipMotion.from_params(load_scenario("preliminary").all_params())
    core = _core()
    out, _ = core.on_pose(0.0, [math.nan, 0, 0], [0, 0, 0, 1])
    assert out is None  # nothing valid to hold yet
    good, _ = _pose(core, motion.state(0.3))
    assert good is not None
    cases = [([0.0, math.nan, 0.0], [0, 0, 0, 1]), ([0.0, 0.0, 0.0], [0, math.inf, 0, 1])]
    for k, (pos, q) in enumerate(cases):
        out, bad = core.on_pose(0.31 + 0.01 * k, pos, q)
        assert out is not None and out.held
        np.testing.assert_array_equal(out.displacement, good.displacement)
        np.testing.assert_array_equal(out.velocity, np.zeros(3))
        assert bad[0].level == Level.ERROR
        assert "/ship/pose" in bad[0].message and "not finite" in bad[0].message
    assert "pose.position.y" in core.on_pose(0.5, [0, math.nan, 0], [0, 0, 0, 1])[1][0].message


def test_quaternion_norm_checked_and_small_errors_normalised() -> None:
    core = _core()
    out, bad = core.on_pose(0.0, [0, 0, 0], [0, 0, 0, 1.004])  # inside the 0.01 tolerance
    assert not bad and out is not None
    np.testing.assert_allclose(out.displacement, 0.0, atol=1e-12)
    out, bad = core.on_pose(0.01, [0, 0, 0.2], [0, 0, 0, 2.0])
    assert out is not None and out.held and bad[0].level == Level.ERROR
    assert "unit quaternion" in bad[0].message and "pose.orientation" in bad[0].message
    out, bad = core.on_pose(0.02, [0, 0, 0.2], [0, 0, 0, 0])
    assert out is not None and out.held and "(0, 0, 0, 0) is all zeros" in bad[0].message


def test_duplicated_and_out_of_order_stamps_are_dropped() -> None:
    core = _core()
    assert core.on_pose(1.0, [0, 0, 0.1], [0, 0, 0, 1])[0] is not None
    out, bad = core.on_pose(1.0, [0, 0, 0.2], [0, 0, 0, 1])
    assert out is None and bad[0].level == Level.WARN and "duplicates" in bad[0].message
    out, bad = core.on_pose(0.5, [0, 0, 0.2], [0, 0, 0, 1])
    assert out is None and "out of order" in bad[0].message
    out, bad = core.on_pose(math.nan, [0, 0, 0.2], [0, 0, 0, 1])
    assert out is None and "header.stamp" in bad[0].message
    out, bad = core.on_pose(1.01, [0, 0, 0.3], [0, 0, 0, 1])
    assert not bad and out is not None and out.displacement[2] == pytest.approx(0.3)


def test_stale_input_is_reported() -> None:
    core = _core(**{"input.timeout": 0.2})
    assert core.poll(0.1)[0].level == Level.OK
    assert core.poll(0.5)[0].level == Level.STALE  # never any message
    core.on_pose(1.0, [0, 0, 0.1], [0, 0, 0, 1])
    assert core.poll(1.1)[0].level == Level.OK
    stale = core.poll(1.5)[0]
    assert stale.level == Level.STALE and "/ship/pose" in stale.message and "timeout 0.2" in stale.message
    # after the gap the velocity restarts from a single sample: zero, not (d - d_old) / 1 s
    out, _ = core.on_pose(2.0, [0, 0, 5.0], [0, 0, 0, 1])
    assert out is not None and np.all(out.velocity == 0.0)


def test_bad_config_is_clear() -> None:
    with pytest.raises(ScenarioError, match=r"sheave\.offset"):
        ImuToSheave.from_params({})
    with pytest.raises(ScenarioError, match=r"imu\.frame"):
        _core(**{"imu.frame": "nwu"})


def _imu_run(core: ImuToSheave, motion: ShipMotion, imu: ImuModel, dt: float, n: int, ned: bool = False):
    """(state, output) per sample; the output is None while warming up (and only then)."""
    out = []
    for k in range(n):
        s = motion.state(k * dt)
        r = imu.measure(s)
        q, w, f = r.orientation, r.angular_velocity, r.linear_acceleration
        if ned:  # what the same IMU would report in NED/FRD: R_ned_frd = ENU->NED R FLU->FRD
            q = sk.quaternion_from_rotation(sk.NED_TO_ENU.T @ sk.rotation_from_quaternion(q) @ sk.FRD_TO_FLU)
            w, f = sk.FRD_TO_FLU @ w, sk.FRD_TO_FLU @ f
        res, bad = core.on_imu(s.t, q, w, f)
        if res is None:
            assert len(bad) == 1 and bad[0].level == Level.WARN and "warming up" in bad[0].message
        else:
            assert not bad
        out.append((s, res))
    return out


def test_imu_input_follows_the_documented_transfer_function() -> None:
    # heave 1 m at 8 s and 10 deg pitch at 10 s, IMU 3 m forward of the CG; short filter for speed
    motion = ShipMotion.sinusoid([0, 0, 1.0, 0, 10 * DEG, 0], [0, 0, 1 / 8, 0, 1 / 10, 0])
    params = {"input": "imu", "imu.offset": [3.0, 0.0, 1.0], "heave.cutoff_period": 40.0,
              "heave.adaptive": False}
    core = _core(**params)
    dt, n = 0.05, 8000
    run = _imu_run(core, motion, ImuModel.from_params(params), dt, n)
    # warm-up: 60 s of gravity and bias estimate, then 2.66 x 40 s of settling; output from then on
    t_ok = 60.0 + core.heave.settle_time
    assert all((res is None) == (s.t < t_ok - 1e-9) for s, res in run)
    run = [(s, res) for s, res in run if res is not None]
    # prediction: each harmonic of the true sheave displacement multiplied by T(j w), after settling
    t = np.array([s.t for s, _ in run])
    est = np.array([r.displacement for _, r in run])
    true = np.array([sk.sheave_displacement(s.position, s.attitude, OFFSET) for s, _ in run])
    late = t >= 200.0  # 200 s window: whole cycles of 0.1, 0.125 and 0.2 Hz
    T8 = core.config.heave.transfer([2 * math.pi / 8])[0]
    err = est[late, 2] - true[late, 2]
    assert np.sqrt(np.mean(err**2)) < 0.2 * np.sqrt(np.mean(true[late, 2] ** 2))
    # the heave-only part: fit the 1/8 Hz component of the estimate and compare with T(j w8)
    ph = np.exp(-2j * math.pi / 8 * t[late])
    ratio = (est[late, 2] @ ph) / (true[late, 2] @ ph)
    assert abs(ratio - T8) < 0.01
    # velocity: the rigid-body part uses the gyro directly
    v_true = np.array(
        [sk.sheave_velocity(s.velocity, s.attitude, s.angular_velocity, OFFSET) for s, _ in run]
    )
    v_est = np.array([r.velocity for _, r in run])
    assert np.sqrt(np.mean((v_est[late] - v_true[late]) ** 2)) < 0.1 * np.sqrt(np.mean(v_true[late] ** 2))


def test_ned_frd_imu_gives_the_same_answer() -> None:
    motion = ShipMotion.from_params(load_scenario("preliminary").all_params())
    base = {"input": "imu", "heave.cutoff_period": 30.0, **NO_WARM_UP}
    imu = ImuModel.from_params({})
    a = _imu_run(_core(**base), motion, imu, 0.02, 300)
    b = _imu_run(_core(**base, **{"imu.frame": "ned_frd"}), motion, imu, 0.02, 300, ned=True)
    for (_, ra), (_, rb) in zip(a, b, strict=True):
        np.testing.assert_allclose(rb.displacement, ra.displacement, atol=1e-9)
        np.testing.assert_allclose(rb.velocity, ra.velocity, atol=1e-9)


def test_imu_bad_input_holds() -> None:
    core = _core(input="imu", **NO_WARM_UP)
    out, _ = core.on_imu(0.0, [0, 0, 0, 1], [0, 0, 0], [0, 0, 9.81])
    assert out is not None
    out, bad = core.on_imu(0.01, [0, 0, 0, 1], [0, 0, 0], [0, 0, math.nan])
    assert out is not None and out.held and "linear_acceleration.z" in bad[0].message
    assert np.all(np.isfinite(out.displacement))
    out, bad = core.on_imu(0.02, [0, 0, 0, 1], [math.inf, 0, 0], [0, 0, 9.81])
    assert out is not None and out.held and "angular_velocity.x" in bad[0].message
    out, bad = core.on_imu(0.03, [0, 0, 0, 1], [0, 0, 0], [0, 0, 1e6])  # beyond a 16 g full scale
    assert out is not None and out.held and bad[0].level == Level.ERROR
    assert "linear_acceleration.z = 1000000 m/s^2 is beyond the full scale" in bad[0].message
    out, bad = core.on_imu(0.04, [0, 0, 0, 1], [0, 50.0, 0], [0, 0, 9.81])  # beyond 2000 deg/s
    assert out is not None and out.held and "angular_velocity.y = 50 rad/s" in bad[0].message
    # beyond heave.max_gap (0.1 s) of bad samples the estimate is not trustworthy: nothing held
    out, bad = core.on_imu(0.111, [0, 0, 0, 1], [0, 0, 0], [0, 0, math.nan])
    assert out is None and bad[0].level == Level.ERROR


def test_imu_bad_input_during_warm_up_holds_nothing() -> None:
    core = _core(input="imu")
    for k in range(100):
        out, bad = core.on_imu(0.01 * k, [0, 0, 0, 1], [0, 0, 0], [0, 0, G])
        assert out is None and bad[0].level == Level.WARN
    out, bad = core.on_imu(1.0, [0, 0, 0, 1], [0, 0, 0], [0, 0, math.nan])
    assert out is None and "linear_acceleration.z" in bad[0].message
    assert core.poll(1.0)[0].level == Level.ERROR  # the bad sample, until the next good one
    core.on_imu(1.01, [0, 0, 0, 1], [0, 0, 0], [0, 0, G])
    assert core.poll(1.01)[0].level == Level.WARN


def _still_imu_run(core: ImuToSheave, f: tuple[float, float, float], rate: float, seconds: float):
    """A still, level IMU (omega 0, specific force ``f``) at ``rate`` Hz; return the first time
    with an output, the largest |sheave displacement| (m) output and the warm-up states seen."""
    stamps = (np.arange(int(rate * seconds)) / rate).tolist()  # generated time, not wall time
    q, w = (0.0, 0.0, 0.0, 1.0), (0.0, 0.0, 0.0)
    first_ok, worst, warm = None, 0.0, set()
    for t in stamps:
        out, bad = core.on_imu(t, q, w, f)
        if out is None:
            assert first_ok is None and len(bad) == 1, (t, bad)  # no output once OK is lost
            warm.add((bad[0].level, bad[0].values["state"], "warming up" in bad[0].message))
        else:
            assert not bad
            first_ok = t if first_ok is None else first_ok
            d = out.displacement.tolist()
            worst = max(worst, abs(d[0]), abs(d[1]), abs(d[2]))
    return first_ok, worst, warm


@pytest.mark.parametrize("gravity, rate", [(G, 100.0), (9.78, 50.0), (9.81, 50.0)])
def test_still_imu_gives_no_false_heave_for_an_hour(gravity: float, rate: float) -> None:
    # The issue: g = 9.80665 against an assumed 9.81 gave 6.6 m of false heave, a 0.5 mg bias 9.7 m,
    # g = 9.78 59 m, all with status OK. Now gravity and bias are measured, the filter starts on
    # the corrected acceleration and nothing is output until it has settled. One hour of
    # generated samples: at 100 Hz for g = 9.80665; at 50 Hz for 9.78 and 9.81 (the per-sample
    # path costs ~40 us, and three hours at 100 Hz would take ~45 s of wall time).
    bias = 0.5e-3 * G  # 0.5 mg on every axis
    core = _core(input="imu")
    first_ok, worst, warm = _still_imu_run(core, (bias, bias, gravity + bias), rate, 3600.0)
    assert warm == {(Level.WARN, "measuring", True), (Level.WARN, "settling", True)}
    assert first_ok == pytest.approx(60.0 + core.heave.settle_time, abs=2.0 / rate)
    assert worst < 0.01  # m, every sample output once OK
    health = core.poll(3600.0)[0]
    assert health.level == Level.OK and health.values["state"] == "ok"
    assert core.heave.gravity == pytest.approx(gravity + bias, abs=1e-12)  # g with the z bias
    assert float(health.values["gravity_m_s2"]) == pytest.approx(gravity + bias, rel=1e-8)


def test_still_imu_check_is_sensitive_to_an_assumed_gravity() -> None:
    # the same still IMU with the old behaviour (g assumed 9.81, no bias estimate, no hold, no
    # drift check) gives metres within minutes: what the test above would catch
    bias = 0.5e-3 * G
    core = _core(input="imu", **{"imu.gravity": 9.81, "heave.settle_time": 0.0, "heave.max_drift": 1e9,
                                 "heave.max_displacement": 1e4, "heave.max_horizontal": 1e4})
    _, worst, _ = _still_imu_run(core, (bias, bias, G + bias), 50.0, 600.0)
    assert worst > 1.0


def test_ned_imu_on_the_enu_frame_is_an_error_naming_imu_frame() -> None:
    core = _core(input="imu")  # imu.frame: enu_flu (default)
    # NED/FRD data: level, heading 17 deg (within heading.max_offset_deg of the seakeeping x axis)
    q = sk.quaternion_from_attitude([0.0, 0.0, 0.3])
    first_error = None
    for k in range(120 * 100):  # two gravity windows at 100 Hz
        out, bad = core.on_imu(0.01 * k, q, [0.0, 0.0, 0.0], [0.0, 0.0, -G])  # FRD: z down
        assert out is None
        if bad[0].level == Level.ERROR and first_error is None:
            first_error = 0.01 * k
    assert first_error is not None and first_error < 1.1  # the 1 s plain mean already says so
    health = core.poll(120.0)[0]
    assert health.level == Level.ERROR and health.values["fault"] == "frame"
    assert "imu.frame enu_flu" in health.message and "set imu.frame: ned_frd" in health.message
    # and the other way round: ENU data with imu.frame ned_frd (heading 90 deg: 0 after the
    # NED-to-ENU swap, within heading.max_offset_deg of the seakeeping x axis)
    core = _core(input="imu", **{"imu.frame": "ned_frd"})
    q90 = sk.quaternion_from_attitude([0.0, 0.0, 90.0 * DEG])
    for k in range(200):
        out, bad = core.on_imu(0.01 * k, q90, [0.0, 0.0, 0.0], [0.0, 0.0, G])
        assert out is None
    assert bad[0].level == Level.ERROR and "set imu.frame: enu_flu" in bad[0].message


def _heave_run(core: ImuToSheave, amplitude: float, period: float, rate: float, t_end: float,
               gap: tuple[float, float] | None = None, step: tuple[float, float] | None = None):
    """A pure heave sinusoid through a noiseless IMU; ``gap`` (start, length) s without samples,
    ``step`` (time s, m/s^2) an accelerometer step on z. Returns stamps, outputs (NaN while
    withheld), true heave, and the problems per sample."""
    motion = ShipMotion.sinusoid([0, 0, amplitude, 0, 0, 0], [0, 0, 1 / period, 0, 0, 0])
    t = np.arange(0.0, t_end, 1.0 / rate)
    if gap is not None:
        t = t[(t < gap[0]) | (t >= gap[0] + gap[1])]
    traj = motion.trajectory(t)
    imu = ImuModel.from_params({})
    est, true, problems = np.full(t.size, np.nan), np.empty(t.size), []
    for i in range(t.size):
        s = traj.state(i)
        r = imu.measure(s)
        f = r.linear_acceleration
        if step is not None and s.t >= step[0]:
            f = f + np.array([0.0, 0.0, step[1]])
        out, bad = core.on_imu(s.t, r.orientation, r.angular_velocity, f)
        if out is not None:
            est[i] = out.displacement[2]
        true[i] = s.position[2]
        problems.append(bad)
    return t, est, true, problems


def test_dropout_re_enters_the_warm_up_and_recovers_the_stated_accuracy() -> None:
    # flume scale: 4 cm heave at 2 s. A 2 s dropout (no samples, stamps jump) longer than
    # heave.max_dropout (1 s here) restarts the filter
    # and holds the output for heave.settle_time; then the error is the filter's in-band error
    # |1 - T(j w)| A plus at most 0.1 % of the start-up responses to the unknown initial state
    # (velocity V: 0.93 V / wc; displacement A: 1.0 A), the accuracy docs/ship-motion.md states
    amp, period = 0.04, 2.0
    core = _core(input="imu", **FLUME, **{"heave.max_dropout": 1.0})
    settle = core.heave.settle_time
    assert settle == pytest.approx(53.2, abs=0.1)
    t_ok = 20.0 + settle
    gap = (t_ok + 50.0, 2.0)
    t, est, true, problems = _heave_run(core, amp, period, 100.0, gap[0] + gap[1] + settle + 60.0, gap=gap)
    out = ~np.isnan(est)
    assert not out[t < t_ok - 1e-9].any() and out[(t >= t_ok) & (t < gap[0])].all()
    after_gap = t >= gap[0] + gap[1]
    held = after_gap & (t < gap[0] + gap[1] + settle - 1e-9)
    assert held.any() and not out[held].any()  # the hold: nothing while re-settling
    first = problems[int(np.argmax(after_gap))][0]
    assert first.level == Level.WARN and "warming up" in first.message
    # (the stamps decide: 2.01 s from the last sample before the gap to the first after it)
    assert "2.01 s dropout" in first.message and "heave.max_gap 0.1 s" in first.message
    resumed = after_gap & ~held
    assert out[resumed].all()
    hc = core.config.heave
    w, wc = 2 * math.pi / period, hc.wc
    in_band = abs(1 - hc.transfer([w])[0]) * amp
    bound = in_band + SETTLE_FRACTION * (0.93 * amp * w / wc + 1.0 * amp)  # 0.39 + 0.41 mm
    err = np.abs(est - true)
    assert np.max(err[resumed]) < bound
    assert np.max(err[(t >= t_ok) & (t < gap[0])]) < bound  # the same as after the first warm-up
    assert core.heave.restarts == 1 and core.poll(t[-1])[0].level == Level.OK


def test_a_dropout_from_ok_is_reacquired_in_five_wave_periods_not_the_settling_time() -> None:
    # flume scale: 4 cm heave at 2 s, a 3 s dropout: WARN re-acquiring, nothing for 5 periods of
    # the design wave (10 s), then within the same bound as after the warm-up
    amp, period = 0.04, 2.0
    core = _core(input="imu", **FLUME)
    t_ok = 20.0 + core.heave.settle_time
    gap = (t_ok + 20.0, 3.0)
    t, est, true, problems = _heave_run(core, amp, period, 100.0, gap[0] + gap[1] + 30.0, gap=gap)
    out = ~np.isnan(est)
    after = t >= gap[0] + gap[1]
    first = int(np.argmax(after))
    held = after & (t < t[first] + 10.0 - 1e-9)
    assert not out[held].any() and out[after & ~held].all()
    status = problems[first][0]
    assert status.level == Level.WARN and "re-acquiring, 10 s left" in status.message
    assert "3.01 s dropout" in status.message
    hc = core.config.heave
    w = 2 * math.pi / period
    bound = abs(1 - hc.transfer([w])[0]) * amp + SETTLE_FRACTION * (0.93 * amp * w / hc.wc + amp)
    assert np.max(np.abs(est - true)[after & ~held]) < bound
    assert core.heave.reacquisitions == 1 and core.heave.restarts == 0
    assert core.poll(t[-1])[0].level == Level.OK


def test_gaps_within_heave_max_gap_are_bridged_longer_ones_restart() -> None:
    core = _core(input="imu", **NO_WARM_UP, **{"heave.max_dropout": 0.0})
    core.on_imu(0.0, [0, 0, 0, 1], [0, 0, 0], [0, 0, 9.81])
    assert core.on_imu(0.09, [0, 0, 0, 1], [0, 0, 0], [0, 0, 9.81])[0] is not None  # 0.09 s: bridged
    assert core.heave.restarts == 0
    out, _ = core.on_imu(0.20000001, [0, 0, 0, 1], [0, 0, 0], [0, 0, 9.81])  # 0.11 s: restart
    assert core.heave.restarts == 1 and out is not None  # (no settle time configured)


def test_accelerometer_step_trips_the_plausibility_bound_and_the_warm_up_starts_over() -> None:
    # flume bounds (heave.max_displacement 0.2 m): a 0.05 m/s^2 (5 mg) accelerometer step on a
    # settled estimate drives the filter's start-up-like transient (1.97 b / wc^2 = 1 m at its
    # peak) past the bound: ERROR naming it, no output, gravity and bias measured again (which
    # absorbs the step), settling, then OK with the heave estimate back within its accuracy
    amp, period = 0.04, 2.0
    core = _core(input="imu", **FLUME)
    settle = core.heave.settle_time
    t_step = 20.0 + settle + 20.0
    t, est, true, problems = _heave_run(core, amp, period, 100.0, t_step + 20.0 + 20.0 + settle + 30.0,
                                        step=(t_step, 0.05))
    errors = [i for i, p in enumerate(problems) if p and p[0].level == Level.ERROR]
    assert errors, "the step was not caught"
    trip = errors[0]
    assert 0.0 < t[trip] - t_step < 10.0
    msg = problems[trip][0].message
    assert "heave estimate implausible" in msg and "heave.max_displacement 0.2 m" in msg
    out = ~np.isnan(est)
    assert out[trip - 1] and not out[trip]
    # re-measured over heave.gravity_window, settled, and ok again: the step is in the new bias
    again = np.nonzero(out & (t > t[trip]))[0]
    assert again.size and t[again[0]] - t[trip] == pytest.approx(20.0 + settle, abs=0.05)
    # until then ERROR (the fault stays visible while warming up again), never an output
    assert all(p and p[0].level == Level.ERROR for p in problems[trip:again[0]])
    health = core.poll(t[-1])[0]
    assert health.level == Level.OK and health.values["faults"] == "1"
    assert core.heave.gravity == pytest.approx(9.81 + 0.05, abs=1e-6)
    hc = core.config.heave
    w = 2 * math.pi / period
    bound = abs(1 - hc.transfer([w])[0]) * amp + SETTLE_FRACTION * (0.93 * amp * w / hc.wc + amp)
    assert np.max(np.abs(est - true)[again]) < bound


def test_no_imu_input_raises_and_no_output_is_non_finite() -> None:
    # gaps of 120 s (the old "math domain error" in blend_weights), 1e6 s and 1e300 s, steps of
    # 1e-9 s, NaN/inf and huge values in every field, stamps NaN/inf/backwards
    huge = 1e300
    for extra in ({}, NO_WARM_UP, {**NO_WARM_UP, "heave.adaptive": False},
                  {**NO_WARM_UP, "heading.mode": "track"}):
        core = _core(input="imu", **{"heave.period_time_constant": 1.0, **extra})
        outputs = 0

        def feed(t, q=(0, 0, 0, 1), w=(0, 0, 0), f=(0, 0, 9.81), core=core) -> None:
            nonlocal outputs
            out, bad = core.on_imu(t, q, w, f)
            if out is not None:
                outputs += 1
                assert np.all(np.isfinite(out.displacement)) and np.all(np.isfinite(out.velocity))
            assert all(isinstance(h.message, str) for h in (*bad, *core.poll(t)))

        for k in range(300):
            feed(0.01 * k, f=(0, 0, 9.81 + 0.3 * math.sin(0.1 * k)))
        t = 3.0
        for dt in (120.0, 1e6, 1e-9, 1e-9, 0.01, 1e300, 0.01, 1e-300):
            t += dt
            feed(t)
        for f in ((huge, 0, 0), (0, 0, -huge), (math.nan, 0, 0), (math.inf, 0, 0), (10**400, 0, 0),
                  ("x", 0, 0), (1e5, 0, 0), (1e-300, 0, 9.81)):
            t += 0.01
            feed(t, f=f)
        for q in ((huge, 0, 0, 1), (0, 0, 0, huge), (math.nan,) * 4, (0, 0, 0, 0), (1e-300, 0, 0, 0)):
            t += 0.01
            feed(t, q=q)
        for w in ((huge, 0, 0), (math.inf,) * 3, (1e3, 0, 0), (10**400, 0, 0)):
            t += 0.01
            feed(t, w=w)
        for stamp in (math.nan, math.inf, -math.inf, t - 1.0, 1e308, 1e308):
            feed(stamp)
        assert outputs > 0 or not extra
    # the pose input too
    core = _core()
    for stamp, pos, q in ((0.0, (0, 0, 0), (0, 0, 0, 1)), (1e-300, (huge, 0, 0), (0, 0, 0, 1)),
                          (2e-300, (-huge, 0, 0), (0, 0, 0, 1)), (1.0, (huge,) * 3, (huge, 0, 0, 1)),
                          (2.0, (10**400, 0, 0), (0, 0, 0, 1)), (3.0, (0, 0, 0), (0, 0, 0, 1))):
        out, _ = core.on_pose(stamp, pos, q)
        if out is not None:
            assert np.all(np.isfinite(out.displacement)) and np.all(np.isfinite(out.velocity))


@pytest.mark.parametrize("frame, heading", [("enu_flu", "input"), ("ned_frd", "input"), ("enu_flu", "fixed"),
                                            ("enu_flu", "track")])
def test_imu_path_equals_the_documented_formulas(frame: str, heading: str) -> None:
    # on_imu computes on plain floats for speed; this recomputes the module docstring's formulas
    # with numpy and sheave_kinematics: a = R (f - b) - g e_z, d_i, v_i from the heave estimator,
    # p = d_i - (R r - r), d = p + R s - s, v = v_i + R (omega x (s - r))
    from tow_compensation.heave_estimator import HeaveEstimator

    params = {"input": "imu", "imu.frame": frame, "imu.offset": [2.0, -0.5, 1.5],
              "heading.mode": heading, "heading.mean_deg": 30.0, "heave.cutoff_period": 40.0,
              "heading.max_offset_deg": 180.0,  # (any orientation: this is the arithmetic)
              **NO_WARM_UP}
    core = _core(**params)
    cfg = core.config
    ref = HeaveEstimator(cfg.heave)  # (a = R (f - b) - g e_z with g = imu.gravity, b = 0)
    s, r = np.asarray(cfg.offset), np.asarray(cfg.imu_offset)
    rng = np.random.default_rng(5)
    psi_ref: float | None = None
    t_prev = 0.0
    for k in range(400):
        t = 0.01 * k + rng.normal(0.0, 2e-5)
        q = sk.quaternion_from_attitude(rng.normal(0.0, 0.1, 3) + np.array([0, 0, 0.4]))
        w, f = rng.normal(0.0, 0.05, 3), rng.normal(0.0, 0.3, 3) + np.array([0, 0, 9.81])
        if frame == "ned_frd":  # what an FRD accelerometer reads (z down: -g at rest)
            f = sk.FRD_TO_FLU @ f
        out, bad = core.on_imu(t, q, w, f)
        assert not bad and out is not None
        R_in = sk.rotation_from_quaternion(q)
        if frame == "ned_frd":
            R_in, w, f = sk.NED_TO_ENU @ R_in @ sk.FRD_TO_FLU, sk.FRD_TO_FLU @ w, sk.FRD_TO_FLU @ f
        if heading == "input":
            psi = 0.0
        elif heading == "fixed":
            psi = math.radians(30.0)
        else:  # first-order low-pass of the measured heading, time constant 300 s
            measured = sk.heading_of(R_in)
            psi_ref = measured if psi_ref is None else psi_ref + min(1.0, (t - t_prev) / 300.0) * (
                (measured - psi_ref + math.pi) % (2 * math.pi) - math.pi)
            psi = psi_ref
        t_prev = t
        R = sk.rot_z(-psi) @ R_in
        est = ref.update(t, R, f)
        assert est.valid
        p = est.displacement - (R @ r - r)
        np.testing.assert_allclose(out.displacement, p + R @ s - s, rtol=0, atol=1e-12)
        np.testing.assert_allclose(out.velocity, est.velocity + R @ np.cross(w, s - r), rtol=0, atol=1e-12)


# --- the fast paths of the pose sample ----------------------------------------------------------

def _old_admit(its: ImuToSheave, stamp: float, fields, q: list[float], qname: str) -> list:
    """``ImuToSheave._admit`` as it was before its fast path (no extra problems)."""
    from tow_common.health import Health
    from tow_common.input_guard import check_unit_quaternion, problem
    from tow_compensation.imu_to_sheave import _MAX_QUATERNION_COMPONENT

    extra: list = []
    if all(map(math.isfinite, q)):
        tol = its.config.quaternion_tolerance
        if max(map(abs, q)) > _MAX_QUATERNION_COMPONENT:
            bad_q = [problem(its.config.topic, qname, f"norm {math.hypot(*q):.9g}",
                             f"is not a unit quaternion (tolerance {tol:g})")]
        else:
            bad_q = check_unit_quaternion(its.config.topic, qname, q, tolerance=tol)
        extra += bad_q
    if extra:
        extra = [Health(h.name, h.level, h.message + "; holding the last valid displacement", h.values)
                 for h in extra]
    return its.guard.accept(float(stamp), fields, extra)


QUATERNION_PARTS = st.one_of(
    st.floats(min_value=-1.0, max_value=1.0), st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, 1e-160, 1e151, 1e155, 1e200, 0.5, 0.70710678]))


@settings(max_examples=400, deadline=None)
@given(q=st.lists(QUATERNION_PARTS, min_size=4, max_size=4), scale=st.floats(min_value=0.98, max_value=1.02),
       stamp=st.sampled_from([1.0, 1.0, 0.5, math.nan]))
def test_pose_admit_fast_path_gives_the_full_verdict(q, scale, stamp) -> None:
    params = {"sheave.offset": [1.0, 0.0, 2.0]}
    q = [float(v) for v in q]
    n = math.sqrt(sum(v * v for v in q)) if all(map(math.isfinite, q)) else 0.0
    if 0.0 < n < 1e100 and scale != 1.0:  # near-unit quaternions, around the tolerance too
        q = [v / n * scale for v in q]
    fast, slow = ImuToSheave.from_params(params), ImuToSheave.from_params(params)
    for its in (fast, slow):
        its.guard.accept(1.0)  # a previous sample stamped 1.0: a duplicate or an older stamp is refused
    got = fast._admit(stamp, None, q, "pose.orientation")
    want = _old_admit(slow, stamp, None, q, "pose.orientation")
    assert [(h.name, h.level, h.message, h.values) for h in got] == \
        [(h.name, h.level, h.message, h.values) for h in want]
    assert (fast.guard.last_stamp, fast.guard.last_valid_stamp) == (slow.guard.last_stamp,
                                                                    slow.guard.last_valid_stamp)


def test_fast_sample_is_the_dataclass_instance() -> None:
    from tow_compensation.imu_to_sheave import SheaveSample, _sample

    d, v, p = np.array([1.0, 2.0, 3.0]), np.zeros(3), np.ones(3)
    fast, plain = _sample(0.5, d, v, False, p), SheaveSample(0.5, d, v, position=p)
    assert type(fast) is SheaveSample and repr(fast) == repr(plain)
    assert list(vars(fast).items()) == list(vars(plain).items())


@settings(max_examples=400, deadline=None)
@given(d=st.lists(st.lists(st.floats(min_value=-1e3, max_value=1e3), min_size=3, max_size=3), min_size=3,
                  max_size=3),
       h=st.lists(st.one_of(st.floats(min_value=1e-6, max_value=1.0), st.sampled_from([0.01, 0.02])),
                  min_size=2, max_size=2), n=st.sampled_from([2, 3]))
def test_derivative_floats_are_the_numpy_expression(d, h, n) -> None:
    from collections import deque

    from tow_compensation.imu_to_sheave import _derivative_floats

    stamps = [0.0, h[0], h[0] + h[1]]
    history = deque([(stamps[k], np.array(d[k])) for k in range(3)][3 - n:], maxlen=3)
    if n == 2:
        (t0, d0), (t1, d1) = history
        want = (d1 - d0) / (t1 - t0)
    else:
        (t0, d0), (t1, d1), (t2, d2) = history
        h0, h1 = t1 - t0, t2 - t1
        want = (d2 * (2 * h1 + h0) / (h1 * (h1 + h0)) - d1 * (h1 + h0) / (h1 * h0)
                + d0 * h1 / (h0 * (h1 + h0)))
    assert np.array(_derivative_floats(history)).tobytes() == want.tobytes()


@pytest.mark.parametrize("mode", ["input", "fixed"])
def test_a_heading_far_from_the_seakeeping_axis_is_refused(mode: str) -> None:
    """heading.mode input (or fixed) on a sensor whose heading is not the seakeeping x axis: an
    MRU reporting a geographic heading (237 deg), or a magnetometer-less AHRS whose yaw drifts
    (1 deg/s from 0). Before: taken, the lever arm rotated with the heading (10 m of false sheave
    displacement at 237 deg, 2.8 m at 30 deg) with status OK. Now: ERROR naming the orientation,
    the heading and heading.max_offset_deg beyond 30 deg; the last valid displacement held."""
    extra = {"heading.mode": "fixed", "heading.mean_deg": 10.0} if mode == "fixed" else {}
    mean = 10.0 * DEG if mode == "fixed" else 0.0
    still = ShipMotion.sinusoid([0, 0, 0.0, 0, 0, 0], [0, 0, 0.0, 0, 0, 0]).state(0.0)
    core = _core(**extra)
    # a drifting yaw: OK within 30 deg of the axis, refused beyond
    first_error = None
    for k in range(500):  # 1 deg/s from the mean heading, at 10 Hz
        out, bad = _pose(core, still, stamp=0.1 * k, heading=mean + 0.1 * k * DEG)
        if bad:
            first_error = first_error if first_error is not None else 0.1 * k
            assert bad[0].level == Level.ERROR and bad[0].values["field"] == "pose.orientation"
            assert "heading.max_offset_deg = 30 deg" in bad[0].message
            assert out is not None and out.held and not out.velocity.any()
        else:
            # the false displacement the heading makes: |d| = 2 |s_xy| sin(psi / 2)
            assert out is not None and np.linalg.norm(out.displacement) < 2 * 5.5 * math.sin(15 * DEG) + 1e-9
    assert first_error == pytest.approx(30.0, abs=0.15)
    # a geographic heading from the start: nothing but ERRORs, nothing published
    core = _core(**extra)
    for k in range(10):
        out, bad = _pose(core, still, stamp=0.1 * k, heading=237.0 * DEG)
        wrapped = "-123" if mode == "input" else "-133"  # 237 deg (less the fixed mean), in (-180, 180]
        assert out is None and bad and f"heading {wrapped} deg" in bad[0].message
    assert core.poll(1.0)[0].level == Level.ERROR
    # 180 switches the check off (the old behaviour)
    off = _core(**extra, **{"heading.max_offset_deg": 180.0})
    out, bad = _pose(off, still, stamp=0.0, heading=237.0 * DEG)
    assert not bad and out is not None


def test_an_imu_heading_far_from_the_seakeeping_axis_is_refused() -> None:
    """The IMU path: an AHRS mounted rotated 90 deg about z (or reporting a geographic yaw) on
    heading.mode input: ERROR naming `orientation` and heading.max_offset_deg, no output."""
    core = _core(input="imu", **NO_WARM_UP)
    q = sk.quaternion_from_attitude([0.0, 0.0, 90.0 * DEG])
    for k in range(50):
        out, bad = core.on_imu(0.01 * k, q, [0.0, 0.0, 0.0], [0.0, 0.0, 9.81])
        assert out is None and bad[0].level == Level.ERROR and bad[0].values["field"] == "orientation"
        assert "heading 90 deg" in bad[0].message and "heading.max_offset_deg" in bad[0].message
    # an NED sensor pointing north (its x the ship's mean heading) on imu.frame ned_frd and
    # heading.mode input is 90 deg off here: the message says how to set the mean heading
    core = _core(input="imu", **{"imu.frame": "ned_frd"}, **NO_WARM_UP)
    out, bad = core.on_imu(0.0, [0, 0, 0, 1], [0.0, 0.0, 0.0], [0.0, 0.0, -9.81])
    assert out is None and "heading.mode: fixed, heading.mean_deg: 90" in bad[0].message
    core = _core(input="imu", **{"imu.frame": "ned_frd", "heading.mode": "fixed", "heading.mean_deg": 90.0},
                 **NO_WARM_UP)
    out, bad = core.on_imu(0.0, [0, 0, 0, 1], [0.0, 0.0, 0.0], [0.0, 0.0, -9.81])
    assert not bad


def _largest_error(rate: float, period: float, **extra: object) -> tuple[ImuToSheave, float, list]:
    """A flume-scale 4 cm heave of ``period`` s at ``rate`` Hz, 20 s of OK estimate after the
    warm-up, then a 0.4 s gap and 30 s more: the core, its largest error while OK before the gap
    (m), and the per-sample answers after it."""
    core = _core(input="imu", **{**FLUME, **extra})
    t_ok = 20.0 + core.heave.settle_time
    gap = (t_ok + 20.0, 0.4)
    t, est, true, problems = _heave_run(core, 0.04, period, rate, gap[0] + gap[1] + 30.0, gap=gap)
    ok = ~np.isnan(est) & (t < gap[0])
    assert ok.sum() > 10 * rate, f"{rate} Hz: no estimate after the warm-up"
    after = [p for ti, p in zip(t, problems, strict=True) if ti >= gap[0] + gap[1]]
    return core, float(np.max(np.abs(est - true)[ok])), after


def test_a_ten_hertz_imu_is_taken_within_its_stated_accuracy_and_its_dropouts_are_seen() -> None:
    # heave.max_gap is 0.1 s: a 10 Hz IMU whose steps jitter past it restarted at every one. The
    # limit is 2.5 of the stream's own steps (0.25 s): the flume's 2 s wave, 20 samples a period,
    # within 1 % of the heave of the 100 Hz run (seen: 0.96 mm against 0.64 mm of 40); a real
    # dropout (0.5 s step) is still re-acquired as one
    _, err_100, _ = _largest_error(100.0, 2.0)
    core, err_10, after = _largest_error(10.0, 2.0)
    assert core.heave.gap_limit == pytest.approx(0.25)
    assert err_10 < err_100 + 0.01 * 0.04, (err_10, err_100)
    assert ("0.5 s dropout (heave.max_gap 0.1 s, raised to 2.5 steps of the IMU: 0.25 s)"
            in after[0][0].message)
    assert core.heave.reacquisitions == 1 and core.heave.restarts == 0


def test_a_five_hertz_imu_is_refused_in_one_line_naming_heave_max_gap_then_taken_once_set() -> None:
    # 5 Hz: 10 samples per 2 s wave, 6 % of the heave off; refused at its third step, with the
    # line that says what to set; with heave.max_gap 0.5 (the user's waves are 5 s: 25 samples a
    # period) it warms up within 0.5 % of the heave of a 100 Hz IMU, and still sees a dropout
    core = _core(input="imu", **FLUME)
    q, w0, f = [0, 0, 0, 1], [0, 0, 0], [0, 0, G]
    answers = [core.on_imu(0.2 * k, q, w0, f) for k in range(4)]
    assert all(out is None for out, _ in answers)
    status = core.poll(0.6)[0]
    assert status.level == Level.ERROR and status.values["fault"] == "rate"
    assert status.message.startswith(
        "/ship/imu: steps of 0.2 s (5 Hz) exceed heave.max_gap 0.1 s, so every step is a dropout; "
        "the heave filter needs 20 samples per wave period (its error: 1.5 % of the heave at 20, 6 % "
        "at 10): for waves of 4 s or longer set heave.max_gap: 0.5;"), status.message
    assert answers[2][1][0].level == Level.WARN and answers[3][1][0].level == Level.ERROR  # (3rd step)
    cutoff = {"heave.cutoff_period": 50.0}
    _, err_100, _ = _largest_error(100.0, 5.0, **cutoff)
    core, err_5, after = _largest_error(5.0, 5.0, **cutoff, **{"heave.max_gap": 0.5})
    assert err_5 < err_100 + 0.005 * 0.04, (err_5, err_100)
    assert "0.6 s dropout (heave.max_gap 0.5 s)" in after[0][0].message
    assert core.heave.reacquisitions == 1 and core.heave.restarts == 0 and core.heave.faults == 0


def test_at_100_hz_the_gap_limit_is_heave_max_gap() -> None:
    core = _core(input="imu", **NO_WARM_UP, **{"heave.max_dropout": 0.0})
    for k in range(10):
        core.on_imu(0.01 * k, [0, 0, 0, 1], [0, 0, 0], [0, 0, 9.81])
    assert core.heave.gap_limit == 0.1
    core.on_imu(0.09 + 0.15, [0, 0, 0, 1], [0, 0, 0], [0, 0, 9.81])
    assert core.heave.restarts == 1 and core.heave.gap_limit == 0.1


@pytest.mark.parametrize("period, coarse", [(1.2, True), (2.0, False)])
def test_too_few_samples_a_measured_wave_period_warn_naming_the_rate(period: float, coarse: bool
                                                                     ) -> None:
    # a 10 Hz IMU on 1.2 s waves: 12 samples a period, 4 % of the heave off (1 % at 100 Hz); it is
    # used, but its status WARNs naming the rate and the measured period. On the flume's 2 s
    # waves (20 a period) it stays OK
    core, err, _ = _largest_error(10.0, period)
    last = 20.0 + core.heave.settle_time + 20.0 + 0.4 + 30.0 - 0.1
    status = core.poll(last)[0]
    assert float(status.values["samples_per_period"]) == pytest.approx(10.0 * period, rel=0.05)
    if coarse:
        assert err > 0.03 * 0.04, err
        assert status.level == Level.WARN, status.message
        assert status.message.startswith("/ship/imu: heave estimate ok but coarse: the IMU's 10 Hz "
                                         "samples the 1.19 s mean wave period 11.9 times, fewer "
                                         "than the 15"), status.message
        assert status.message.endswith("a faster IMU output rate")
    else:
        assert status.level == Level.OK, status.message
