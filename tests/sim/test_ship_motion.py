"""Ship-motion generators and the IMU model (pure cores, no ROS)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tow_common import sheave_kinematics as sk
from tow_common.scenario import ScenarioError, load_scenario
from tow_sim.imu_model import ImuModel
from tow_sim.ship_motion import PublishSchedule, ShipMotion
from tow_sim.wave_spectrum import SeaState, Vessel, jonswap, response_operators, wave_components

DEG = math.pi / 180.0


def _spectrum_params(**extra: object) -> dict[str, object]:
    p: dict[str, object] = {
        "motion.type": "spectrum",
        "motion.spectrum.significant_height": 2.0,
        "motion.spectrum.peak_period": 8.0,
        "motion.spectrum.heading_deg": 150.0,
        "motion.seed": 7,
    }
    p.update(extra)
    return p


def test_sinusoid_reads_paper_table2() -> None:
    motion = ShipMotion.from_params(load_scenario("preliminary").all_params())
    t = 0.37
    s = motion.state(t)
    assert s.position[0] == pytest.approx(0.25 * math.sin(2 * math.pi * 0.5 * t))
    assert s.position[2] == pytest.approx(0.50 * math.sin(2 * math.pi * 0.7 * t))
    assert s.attitude[0] == pytest.approx(7.5 * DEG * math.sin(2 * math.pi * 0.6 * t))
    assert s.attitude[1] == pytest.approx(2.5 * DEG * math.sin(2 * math.pi * 0.5 * t))
    assert s.velocity[2] == pytest.approx(0.5 * 2 * math.pi * 0.7 * math.cos(2 * math.pi * 0.7 * t))
    w = 2 * math.pi * 0.7
    assert s.acceleration[2] == pytest.approx(-0.5 * w**2 * math.sin(w * t))
    assert s.position[1] == 0.0 and s.attitude[2] == 0.0


def test_sinusoid_phase_deg() -> None:
    motion = ShipMotion.from_params(
        {"motion.type": "sinusoid", "motion.heave.amplitude": 1.0, "motion.heave.frequency": 0.1,
         "motion.heave.phase_deg": 90.0}
    )
    assert motion.state(0.0).position[2] == pytest.approx(1.0)


@pytest.mark.parametrize("kind", ["sinusoid", "spectrum"])
def test_derivatives_match_finite_differences(kind: str) -> None:
    p = load_scenario("preliminary").all_params() if kind == "sinusoid" else _spectrum_params()
    motion = ShipMotion.from_params(p)
    h = 1e-4
    for t in (3.0, 41.7):
        s, sp, sm = motion.state(t), motion.state(t + h), motion.state(t - h)
        np.testing.assert_allclose(s.velocity, (sp.position - sm.position) / (2 * h), atol=1e-6)
        np.testing.assert_allclose(s.acceleration, (sp.velocity - sm.velocity) / (2 * h), atol=1e-5)
        np.testing.assert_allclose(s.attitude_rate, (sp.attitude - sm.attitude) / (2 * h), atol=1e-7)
        np.testing.assert_allclose(s.angular_velocity, sk.body_angular_velocity(s.attitude, s.attitude_rate))


def test_stationary_and_bag() -> None:
    s = ShipMotion.from_params({"motion.type": "stationary"}).state(12.0)
    assert not np.any(s.position) and not np.any(s.attitude) and not np.any(s.acceleration)
    with pytest.raises(ScenarioError, match="tow bag play"):
        ShipMotion.from_params({"motion.type": "bag"})
    with pytest.raises(ScenarioError, match=r"motion\.type"):
        ShipMotion.from_params({"motion.type": "waves"})
    with pytest.raises(ScenarioError, match=r"motion.heave.amplitude.*-1"):
        ShipMotion.from_params({"motion.type": "sinusoid", "motion.heave.amplitude": -1})


def test_jonswap_integrates_to_significant_height() -> None:
    w = np.linspace(0.05, 20.0, 200_000)
    s = jonswap(w, 3.0, 9.0, 3.3)
    m0 = float(np.trapezoid(s, w))
    # DNV's normalisation A_gamma is approximate: Hs within 2 %
    assert 4 * math.sqrt(m0) == pytest.approx(3.0, rel=0.02)
    assert w[np.argmax(s)] == pytest.approx(2 * math.pi / 9.0, rel=0.01)


def test_spectrum_is_seeded_and_has_the_right_sea() -> None:
    a = ShipMotion.from_params(_spectrum_params())
    b = ShipMotion.from_params(_spectrum_params())
    c = ShipMotion.from_params(_spectrum_params(**{"motion.seed": 8}))
    np.testing.assert_array_equal(a.state(17.0).position, b.state(17.0).position)
    assert not np.allclose(a.state(17.0).position, c.state(17.0).position)
    sea = SeaState.from_params(_spectrum_params())
    eta = wave_components(sea).elevation(np.arange(0.0, 3600.0, 0.25))
    assert 4 * float(np.std(eta)) == pytest.approx(2.0, rel=0.05)


def test_response_operators_limits() -> None:
    vessel = Vessel()
    # very long waves: heave follows the surface, pitch = -d eta/dx (bow down positive), surge = orbit
    w = np.array([0.002])
    k = w**2 / 9.81
    head = response_operators(w, math.pi, vessel)
    assert abs(head[2, 0] - 1.0) < 1e-3
    assert head[4, 0] == pytest.approx(-1j * k[0], rel=1e-2)  # cos(180) = -1
    assert head[0, 0] == pytest.approx(1j, rel=1e-2)
    beam = response_operators(w, math.pi / 2, vessel)
    assert beam[3, 0] == pytest.approx(-1j * k[0], rel=1e-2)
    assert abs(beam[4, 0]) < 1e-9 and abs(head[3, 0]) < 1e-9
    # short waves (well under the ship length) hardly move the hull
    short = response_operators(np.array([4.0]), math.pi, vessel)
    assert abs(short[2, 0]) < 0.05


def test_imu_at_rest_reads_gravity_up() -> None:
    imu = ImuModel.from_params({})
    r = imu.measure(ShipMotion.stationary().state(0.0))
    np.testing.assert_allclose(r.linear_acceleration, [0.0, 0.0, 9.81])
    np.testing.assert_allclose(r.orientation, [0, 0, 0, 1])


def test_imu_specific_force_and_lever_arm() -> None:
    # pitched 90 deg bow down at rest: gravity reaction +9.81 up is along body -x... body x points down
    motion = ShipMotion.sinusoid([0, 0, 0, 0, math.pi / 2, 0], [0] * 6, [0, 0, 0, 0, math.pi / 2, 0])
    f = ImuModel.from_params({}).measure(motion.state(0.0)).linear_acceleration
    np.testing.assert_allclose(f, [-9.81, 0.0, 0.0], atol=1e-12)
    # lever arm: IMU at r, compare the specific force with differentiating the mount position twice
    rolling = ShipMotion.sinusoid(
        [0.2, 0.1, 0.5, 20 * DEG, 10 * DEG, 5 * DEG], [0.1, 0.12, 0.15, 0.17, 0.2, 0.05], [0, 1, 2, 3, 4, 5]
    )
    r = np.array([3.0, -1.0, 4.0])
    imu = ImuModel.from_params({"imu.offset": r.tolist()})
    h = 1e-4

    def mount(t: float) -> np.ndarray:
        s = rolling.state(t)
        return s.position + sk.rotation(s.attitude) @ r

    t = 2.3
    acc = (mount(t + h) - 2 * mount(t) + mount(t - h)) / h**2
    s = rolling.state(t)
    expected = sk.rotation(s.attitude).T @ (acc - np.array([0, 0, -9.81]))
    np.testing.assert_allclose(imu.measure(s).linear_acceleration, expected, atol=1e-4)


def test_imu_noise_bias_seeded() -> None:
    p = {"imu.accel_noise": 0.05, "imu.gyro_noise": 0.01, "imu.accel_bias": [0.1, 0.0, -0.2],
         "imu.gyro_bias": 0.001, "imu.orientation_noise_deg": 0.5, "imu.seed": 3}
    s = ShipMotion.stationary().state(0.0)
    a, b = ImuModel.from_params(p), ImuModel.from_params(p)
    ra = [a.measure(s) for _ in range(2000)]
    rb = [b.measure(s) for _ in range(3)]
    np.testing.assert_array_equal(ra[2].linear_acceleration, rb[2].linear_acceleration)
    f = np.array([r.linear_acceleration for r in ra])
    np.testing.assert_allclose(f.mean(axis=0), [0.1, 0.0, 9.61], atol=0.01)
    np.testing.assert_allclose(f.std(axis=0), 0.05, rtol=0.1)
    g = np.array([r.angular_velocity for r in ra])
    np.testing.assert_allclose(g.mean(axis=0), 0.001, atol=0.001)
    tilt = np.array([sk.attitude_from_quaternion(r.orientation) for r in ra])
    np.testing.assert_allclose(tilt.std(axis=0), 0.5 * DEG, rtol=0.1)
    with pytest.raises(ScenarioError, match=r"imu\.accel_bias"):
        ImuModel.from_params({"imu.accel_bias": "big"})


def test_publish_schedule_one_sample_per_tick() -> None:
    sched = PublishSchedule(100.0)
    ticks = [0.01 * k for k in range(1, 201)]
    out = [sched.on_clock(t) for t in ticks]
    assert out == ticks  # rates match: one sample per 10 ms tick, at the tick's own time
    assert sched.on_clock(ticks[-1]) is None  # same tick again: nothing
    fine = PublishSchedule(100.0)
    got = [fine.on_clock(0.001 * k) for k in range(0, 50)]  # 1 kHz clock: every 10th tick
    assert [g for g in got if g is not None] == pytest.approx([0.0, 0.01, 0.02, 0.03, 0.04])
    coarse = PublishSchedule(100.0)
    assert [coarse.on_clock(t) for t in (0.05, 0.1, 0.1)] == [0.05, 0.1, None]
    assert coarse.on_clock(0.02) == 0.02  # clock went back (sim restarted): schedule restarts
    with pytest.raises(ValueError, match=r"motion\.rate"):
        PublishSchedule(0.0)


@pytest.mark.parametrize("scenario", ["preliminary", "preliminary_irregular", "flume_stationary"])
def test_pose_is_the_position_and_attitude_of_state_bit_for_bit(scenario):
    motion = ShipMotion.from_params(load_scenario(scenario).params("ship_motion"))
    for t in (0.0, 0.01, 1.37, 12.345, 59.99):
        state = motion.state(t)
        position, attitude = motion.pose(t)
        assert position.tobytes() == state.position.tobytes()
        assert attitude.tobytes() == state.attitude.tobytes()
