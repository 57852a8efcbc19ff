"""Sheave kinematics against hand-derived geometry, large angles included, and the paper's Figure 7."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tow_common import sheave_kinematics as sk
from tow_common.scenario import load_scenario
from tow_sim.ship_motion import ShipMotion

OFFSET = np.array([-5.5, 0.0, 2.5])  # paper Table 1: 5.5 m behind, 2.5 m above the CG
DEG = math.pi / 180.0


@pytest.mark.parametrize(
    ("attitude_deg", "expected"),
    [
        # pitch +90 deg = bow straight down: the stern (x=-5.5) rises 5.5 m, the top (z=+2.5) points forward
        ((0.0, 90.0, 0.0), (2.5 + 5.5, 0.0, 5.5 - 2.5)),
        # yaw 180 deg: the tow point swings to 5.5 m ahead of the CG
        ((0.0, 0.0, 180.0), (5.5 + 5.5, 0.0, 0.0)),
        # roll +90 deg = port side up: the tow point's height 2.5 m goes to starboard (-y)
        ((90.0, 0.0, 0.0), (0.0, -2.5, -2.5)),
        # roll 180 deg: upside down
        ((180.0, 0.0, 0.0), (0.0, 0.0, -5.0)),
        # yaw 90 deg (bow to port): tow point goes from x=-5.5 to y=-5.5
        ((0.0, 0.0, 90.0), (5.5, -5.5, 0.0)),
    ],
)
def test_displacement_large_angles(attitude_deg, expected) -> None:
    d = sk.sheave_displacement(np.zeros(3), np.radians(attitude_deg), OFFSET)
    np.testing.assert_allclose(d, expected, atol=1e-12)


def test_displacement_small_pitch_is_bow_down() -> None:
    # 2.5 deg bow down lifts a stern tow point by 5.5 sin(2.5 deg) and moves it aft-to-fore by 2.5 sin
    th = 2.5 * DEG
    d = sk.sheave_displacement([0.1, 0.0, 0.2], [0.0, th, 0.0], OFFSET)
    expected = [
        0.1 - 5.5 * (math.cos(th) - 1.0) + 2.5 * math.sin(th),
        0.0,
        0.2 + 5.5 * math.sin(th) + 2.5 * (math.cos(th) - 1.0),
    ]
    np.testing.assert_allclose(d, expected, atol=1e-12)


def test_combined_rotation_order_is_zyx() -> None:
    att = np.array([30.0, 20.0, 40.0]) * DEG
    R = sk.rotation(att)
    np.testing.assert_allclose(R, sk.rot_z(att[2]) @ sk.rot_y(att[1]) @ sk.rot_x(att[0]), atol=1e-15)
    # roll first about the body x axis: the body y axis stays perpendicular to the body x axis image
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0)


def test_velocity_hand_case_and_finite_difference() -> None:
    # pitching bow down at 1 rad/s: omega x offset = (0,1,0) x (-5.5,0,2.5) = (2.5, 0, 5.5)
    v = sk.sheave_velocity(np.zeros(3), np.zeros(3), [0.0, 1.0, 0.0], OFFSET)
    np.testing.assert_allclose(v, [2.5, 0.0, 5.5], atol=1e-12)
    # against differentiation of the displacement along a large-angle motion
    motion = ShipMotion.sinusoid(
        amplitude=[0.3, 0.2, 0.5, 40 * DEG, 60 * DEG, 120 * DEG],
        frequency_hz=[0.11, 0.13, 0.17, 0.19, 0.23, 0.07],
        phase=[0.1, 0.2, 0.3, 0.4, 0.5, 0.6],
    )
    h = 1e-5
    for t in (0.0, 1.3, 7.7):
        s = motion.state(t)
        v = sk.sheave_velocity(s.velocity, s.attitude, s.angular_velocity, OFFSET)
        sp, sm = motion.state(t + h), motion.state(t - h)
        fd = (sk.sheave_displacement(sp.position, sp.attitude, OFFSET)
              - sk.sheave_displacement(sm.position, sm.attitude, OFFSET)) / (2 * h)
        np.testing.assert_allclose(v, fd, atol=1e-6)


@pytest.mark.parametrize(
    "att_deg", [(0, 0, 0), (10, -20, 30), (0, 90, 0), (0, -90, 45), (170, 10, -179), (0, 0, 180)]
)
def test_quaternion_round_trip(att_deg) -> None:
    att = np.radians(att_deg)
    q = sk.quaternion_from_attitude(att)
    assert np.linalg.norm(q) == pytest.approx(1.0)
    np.testing.assert_allclose(sk.rotation_from_quaternion(q), sk.rotation(att), atol=1e-12)
    np.testing.assert_allclose(sk.quaternion_from_rotation(sk.rotation(att)), q, atol=1e-12)
    back = sk.attitude_from_quaternion(q)
    np.testing.assert_allclose(sk.rotation(back), sk.rotation(att), atol=1e-9)


def test_quaternion_errors_are_clear() -> None:
    with pytest.raises(ValueError, match="zero norm"):
        sk.rotation_from_quaternion([0, 0, 0, 0])
    with pytest.raises(ValueError, match="non-finite"):
        sk.rotation_from_quaternion([0, 0, math.nan, 1])
    with pytest.raises(ValueError, match="3 components"):
        sk.sheave_displacement([0, 0], [0, 0, 0], OFFSET)


def test_ned_frd_conversion() -> None:
    # a level NED/FRD IMU heading north is an FLU body yawed +90 deg in ENU
    q = sk.quaternion_ned_frd_to_enu_flu([0, 0, 0, 1])
    np.testing.assert_allclose(sk.attitude_from_quaternion(q), [0, 0, math.pi / 2], atol=1e-12)
    # heading east (NED yaw +90) with 10 deg bow-up pitch (FRD pitch +10 = nose up)
    q_ned = sk.quaternion_from_attitude([0.0, 10 * DEG, 90 * DEG])  # same Z-Y-X formula in NED/FRD
    att = sk.attitude_from_quaternion(sk.quaternion_ned_frd_to_enu_flu(q_ned))
    # ENU yaw 0 (east), FLU pitch -10 deg (bow up is negative with z up)
    np.testing.assert_allclose(att, [0.0, -10 * DEG, 0.0], atol=1e-12)


def test_body_angular_velocity_matches_rotation_derivative() -> None:
    motion = ShipMotion.sinusoid(
        amplitude=[0, 0, 0, 0.7, 0.5, 2.0], frequency_hz=[0, 0, 0, 0.3, 0.2, 0.1], phase=[0, 0, 0, 1, 2, 3]
    )
    h = 1e-6
    for t in (0.4, 3.1):
        s = motion.state(t)
        R = sk.rotation(s.attitude)
        Rp, Rm = sk.rotation(motion.state(t + h).attitude), sk.rotation(motion.state(t - h).attitude)
        Rdot = (Rp - Rm) / (2 * h)
        W = R.T @ Rdot  # skew(omega_body)
        np.testing.assert_allclose([W[2, 1], W[0, 2], W[1, 0]], s.angular_velocity, atol=1e-6)
        wp = motion.state(t + h).angular_velocity
        wm = motion.state(t - h).angular_velocity
        np.testing.assert_allclose((wp - wm) / (2 * h), s.angular_acceleration, atol=1e-5)


def _figure7_hand(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Paper Table 2 + Table 1 offset, yaw = sway = 0, R = Ry(pitch) Rx(roll), derived by hand:

    x = surge - 5.5 (cos p - 1) + 2.5 sin p cos r
    z = heave + 5.5 sin p + 2.5 (cos p cos r - 1)
    """
    surge = 0.25 * np.sin(2 * np.pi * 0.5 * t)
    heave = 0.50 * np.sin(2 * np.pi * 0.7 * t)
    r = 7.5 * DEG * np.sin(2 * np.pi * 0.6 * t)
    p = 2.5 * DEG * np.sin(2 * np.pi * 0.5 * t)
    x = surge - 5.5 * (np.cos(p) - 1) + 2.5 * np.sin(p) * np.cos(r)
    z = heave + 5.5 * np.sin(p) + 2.5 * (np.cos(p) * np.cos(r) - 1)
    return x, z


def test_paper_figure7_sheave_path() -> None:
    params = load_scenario("preliminary").all_params()
    motion = ShipMotion.from_params(params)
    offset = np.array(params["sheave.offset"])
    t = np.arange(0.0, 60.0, 0.002)  # 6 common periods (all frequencies are multiples of 0.1 Hz)
    traj = motion.trajectory(t)
    d = np.array([sk.sheave_displacement(traj.position[i], traj.attitude[i], offset) for i in range(t.size)])
    x_hand, z_hand = _figure7_hand(t)
    np.testing.assert_allclose(d[:, 0], x_hand, atol=1e-12)
    np.testing.assert_allclose(d[:, 2], z_hand, atol=1e-12)
    pp_x, pp_z = float(np.ptp(d[:, 0])), float(np.ptp(d[:, 2]))
    # amplitude bounds: z <= 2 (0.5 + 5.5 sin 2.5) + 2.5 (1 - cos 2.5 cos 7.5) = 1.504 m,
    # x <= 2 (0.25 + 2.5 sin 2.5) + 5.5 (1 - cos 2.5) = 0.723 m
    bound_z = 2 * (0.5 + 5.5 * math.sin(2.5 * DEG)) + 2.5 * (1 - math.cos(2.5 * DEG) * math.cos(7.5 * DEG))
    bound_x = 2 * (0.25 + 2.5 * math.sin(2.5 * DEG)) + 5.5 * (1 - math.cos(2.5 * DEG))
    assert pp_z <= bound_z + 1e-9
    assert pp_x <= bound_x + 1e-9
    # surge and pitch share 0.5 Hz and phase, so x nearly reaches its bound; heave (0.7 Hz) and the
    # pitch lever arm (0.5 Hz) never peak together, so z stays a few cm under its bound
    assert pp_x == pytest.approx(float(np.ptp(x_hand)), abs=1e-9)
    assert pp_z == pytest.approx(float(np.ptp(z_hand)), abs=1e-9)
    assert bound_x - pp_x < 0.01
    assert bound_z - pp_z > 0.03
    # the paper's Figure 7 quotes about 1.5 m tall and 0.75 m wide
    assert pp_z == pytest.approx(1.5, rel=0.05)
    assert pp_x == pytest.approx(0.75, rel=0.05)


def test_sheave_displacements_are_the_one_sample_function_bit_for_bit():
    rng = np.random.default_rng(7)
    positions = rng.standard_normal((500, 3))
    attitudes = rng.uniform(-1.5, 1.5, (500, 3))
    attitudes[::7] = 0.0  # signed zeros in the matrices too
    offset = np.array([-5.5, 0.3, 2.5])
    one = np.array([sk.sheave_displacement(p, a, offset) for p, a in zip(positions, attitudes, strict=True)])
    assert sk.sheave_displacements(positions, attitudes, offset).tobytes() == one.tobytes()


def _fresh_rotation(q: list[float]) -> np.ndarray:
    """The matrix of ``q`` computed without the memo of :func:`sk.rotation_from_quaternion`."""
    r0, r1, r2 = sk.rotation_rows_from_quaternion(q)
    return np.array((*r0, *r1, *r2)).reshape(3, 3)


def test_rotation_memo_is_exact_and_returns_own_matrices() -> None:
    """The last-quaternion memo gives the bits of a recomputation for every input form, keeps
    0.0 and -0.0 apart, hands out independent matrices and never memoises a refused quaternion."""
    q = sk.quaternion_from_attitude([0.1, -0.2, 0.3])
    first = sk.rotation_from_quaternion(q)
    again = sk.rotation_from_quaternion(q)  # a hit
    as_list = sk.rotation_from_quaternion(q.tolist())  # the same bits as Python floats: a hit
    for R in (first, again, as_list):
        assert np.array_equal(R, _fresh_rotation(q.tolist()))
    again[0, 0] = 99.0  # a caller's change does not reach the memo or other callers
    assert sk.rotation_from_quaternion(q)[0, 0] == first[0, 0]
    plus, minus = [0.0, 0.0, 0.6, 0.8], [-0.0, 0.0, 0.6, 0.8]
    for quat in (plus, minus, plus):
        R = sk.rotation_from_quaternion(quat)
        ref = _fresh_rotation(quat)
        assert np.array_equal(np.signbit(R), np.signbit(ref)) and np.array_equal(R, ref)
    for bad in ([math.nan, 0.0, 0.0, 1.0], [0.0, 0.0, 0.0, 0.0]):
        for _ in range(2):
            with pytest.raises(ValueError):
                sk.rotation_from_quaternion(bad)


def _quat_before(q: list[float]) -> tuple[float, float, float, float]:
    """sk._quat as it was (list comprehension of float(), sum() of the squares), for a list."""
    comps = [float(c) for c in q]
    if not all(map(math.isfinite, comps)):
        raise ValueError(f"quaternion has non-finite components: {comps}")
    norm = math.sqrt(sum([c * c for c in comps]))
    if norm < 1e-9:
        raise ValueError("quaternion has zero norm")
    x, y, z, w = comps
    return x / norm, y / norm, z / norm, w / norm


def test_quat_is_the_summed_form_bit_for_bit() -> None:
    """_quat's norm written as three additions is sum()'s (which starts from the int 0), and the
    float() it skips for floats is the identity: the same unit quaternion, bit for bit."""
    rng = np.random.default_rng(5)
    awkward = [0.0, -0.0, 5e-324, -1e-310, 1e-160, 1e150, -1e154, 1.0, -1.0]
    quats = rng.standard_normal((20000, 4)) * 10.0 ** rng.integers(-5, 5, (20000, 1))
    cases = [q.tolist() for q in quats] + [list(rng.choice(awkward, 4)) for _ in range(2000)]
    cases += [[1, 0, 0, 0], [np.float64(0.1), 0.2, 0.3, 0.9], (0.0, -0.0, 0.6, 0.8)]
    for q in cases:
        try:
            ref = _quat_before(list(q))
        except (ValueError, OverflowError) as exc:
            with pytest.raises(type(exc)):
                sk._quat(q)
            continue
        got = sk._quat(q)
        assert np.array(got).tobytes() == np.array(ref).tobytes()
        assert all(type(c) is float for c in got)
        assert np.array(sk._quat(np.array(q, dtype=float))).tobytes() == np.array(ref).tobytes()
