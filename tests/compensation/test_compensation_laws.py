"""The four compensation laws against hand-worked geometry, signs, sensitivities and feed-forward."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tow_common.methods import METHODS, NEEDS_ANGLE
from tow_compensation import compensation_laws as cl
from tow_compensation.compensation_laws import (
    LawGeometry,
    exposed_length,
    no_compensation,
    rigorous_sheave,
    rigorous_waterline,
    simplified_sheave,
    simplified_waterline,
)

DEG = math.pi / 180.0
ZERO = (0.0, 0.0, 0.0)


def geo(h0: float = 2.5, theta0_deg: float = 30.0, ref_deg: float | None = None) -> LawGeometry:
    return LawGeometry(h0, theta0_deg * DEG, None if ref_deg is None else ref_deg * DEG)


# --- hand-worked cases ---------------------------------------------------------------------------


def test_simplified_waterline_hand_case():
    # h0 = 2.5 m, theta0 = 30 deg (sin = 1/2): exposed length 5 m; sheave up 0.2 m -> 2.7/0.5 - 5 = 0.4 m
    p, r = simplified_waterline((0.3, 0.1, 0.2), (0.7, 0.2, 1.0), geo(2.5, 30.0))
    assert p == pytest.approx(0.4, abs=1e-12)
    assert r == pytest.approx(2.0, abs=1e-12)


def test_rigorous_waterline_hand_case():
    # reference 30 deg: nominal exposed length 2.5/0.5 = 5 m. Now h = 3.0 m and the line is vertical:
    # exposed length 3 m -> reel in 2 m. Rate vz / sin(90) = 1 m/s; the angle-rate term has cos(90) = 0.
    p, r = rigorous_waterline((0.0, 0.0, 0.5), (0.0, 0.0, 1.0), geo(2.5, 30.0), 90 * DEG, angle_rate=0.3)
    assert p == pytest.approx(-2.0, abs=1e-12)
    assert r == pytest.approx(1.0, abs=1e-12)


def test_rigorous_waterline_angle_change_alone():
    # sheave at rest, angle steepens 30 -> 45 deg: exposed length 5 m -> 2.5*sqrt(2) m, reel in the difference
    p, r = rigorous_waterline(ZERO, ZERO, geo(2.5, 30.0), 45 * DEG, angle_rate=0.1)
    assert p == pytest.approx(2.5 * math.sqrt(2.0) - 5.0, abs=1e-12)
    # dp/dt = -h cos/sin^2 * theta_dot = -2.5 * (sqrt2/2) / (1/2) * 0.1
    assert r == pytest.approx(-2.5 * math.sqrt(2.0) * 0.1, abs=1e-12)


def test_simplified_sheave_hand_case():
    # theta0 = 60 deg: p = 0.2 * 0.5 + 0.4 * sqrt(3)/2
    p, r = simplified_sheave((0.2, 5.0, 0.4), (1.0, 9.0, -2.0), geo(2.5, 60.0))
    assert p == pytest.approx(0.1 + 0.2 * math.sqrt(3.0), abs=1e-12)
    assert r == pytest.approx(0.5 - math.sqrt(3.0), abs=1e-12)


def test_rigorous_sheave_hand_case():
    # measured 90 deg (line straight down): only heave matters; 45 deg: both equally
    p, r = rigorous_sheave((0.3, 0.0, -0.2), (0.5, 0.0, 0.25), geo(), 90 * DEG)
    assert (p, r) == (pytest.approx(-0.2, abs=1e-12), pytest.approx(0.25, abs=1e-12))
    p, r = rigorous_sheave((0.3, 0.0, -0.2), (0.5, 0.0, 0.25), geo(), 45 * DEG)
    assert p == pytest.approx(0.1 / math.sqrt(2.0), abs=1e-12)
    assert r == pytest.approx(0.75 / math.sqrt(2.0), abs=1e-12)


def test_exposed_length_is_the_straight_line_to_the_water():
    # build the line from the sheave at height h going aft and down at theta and intersect it with z = 0
    h, theta = 1.7, 23.0 * DEG
    u = np.array([-math.cos(theta), 0.0, -math.sin(theta)])
    s = h / -u[2]  # parameter where z = h + s u_z = 0
    entry = np.array([0.0, 0.0, h]) + s * u
    assert entry[2] == pytest.approx(0.0, abs=1e-12)
    assert exposed_length(h, theta) == pytest.approx(float(np.linalg.norm(entry - [0.0, 0.0, h])), rel=1e-12)


def test_sheave_law_is_the_first_order_change_of_distance_to_the_body():
    # body fixed 40 m down the line; the exact distance change differs from the projection by O(|d|^2 / L)
    theta, L = 20.0 * DEG, 40.0
    u = np.array([-math.cos(theta), 0.0, -math.sin(theta)])
    body = L * u
    rng = np.random.default_rng(7)
    for d in rng.uniform(-0.75, 0.75, size=(50, 3)):
        d[1] = 0.0
        exact = float(np.linalg.norm(body - d)) - L
        p, _ = rigorous_sheave(d, ZERO, geo(), theta)
        assert abs(p - exact) <= float(d @ d) / L


def test_no_compensation_is_zero():
    assert no_compensation((1.0, 2.0, 3.0), (4.0, 5.0, 6.0), geo(), 0.3) == (0.0, 0.0)


def test_every_method_has_a_law():
    assert set(cl.LAWS) == set(METHODS)
    assert NEEDS_ANGLE == {"rigorous_waterline", "rigorous_sheave"}
    with pytest.raises(ValueError, match="unknown method 'bogus'"):
        cl.law_for("bogus")


# --- signs ---------------------------------------------------------------------------------------

ALL = [simplified_waterline, rigorous_waterline, simplified_sheave, rigorous_sheave]
SHEAVE = [simplified_sheave, rigorous_sheave]
WATERLINE = [simplified_waterline, rigorous_waterline]


@pytest.mark.parametrize("law", ALL)
def test_sheave_up_pays_out_and_down_reels_in(law):
    g, th = geo(2.5, 25.0), 25.0 * DEG
    up, rate_up = law((0.0, 0.0, 0.3), (0.0, 0.0, 0.5), g, th)
    down, rate_down = law((0.0, 0.0, -0.3), (0.0, 0.0, -0.5), g, th)
    assert up > 0 and rate_up > 0
    assert down < 0 and rate_down < 0


@pytest.mark.parametrize("law", SHEAVE)
def test_sheave_forward_pays_out_and_aft_reels_in(law):
    g, th = geo(2.5, 25.0), 25.0 * DEG
    fwd, rate_fwd = law((0.3, 0.0, 0.0), (0.5, 0.0, 0.0), g, th)
    aft, rate_aft = law((-0.3, 0.0, 0.0), (-0.5, 0.0, 0.0), g, th)
    assert fwd > 0 and rate_fwd > 0
    assert aft < 0 and rate_aft < 0


@pytest.mark.parametrize("law", WATERLINE)
def test_waterline_laws_ignore_surge_and_sway(law):
    g, th = geo(2.5, 25.0), 25.0 * DEG
    assert law((0.4, -0.3, 0.0), (1.0, 1.0, 0.0), g, th) == (pytest.approx(0.0), pytest.approx(0.0))


@pytest.mark.parametrize("law", ALL)
def test_sway_is_ignored(law):
    g, th = geo(2.5, 25.0), 25.0 * DEG
    a = law((0.1, 0.0, 0.2), (0.3, 0.0, 0.4), g, th)
    b = law((0.1, 0.9, 0.2), (0.3, -2.0, 0.4), g, th)
    assert a == b


def test_steeper_measured_angle_pays_out_less_on_the_waterline():
    # the same sheave rise exposes less cable when the line is steeper
    g = geo(2.5, 25.0, ref_deg=25.0)
    shallow, _ = rigorous_waterline((0, 0, 0.2), ZERO, g, 25.0 * DEG)
    steep, _ = rigorous_waterline((0, 0, 0.2), ZERO, g, 35.0 * DEG)
    assert steep < shallow


# --- reduction and degenerate geometry -----------------------------------------------------------


@pytest.mark.parametrize(
    ("rigorous", "simplified"),
    [(rigorous_waterline, simplified_waterline), (rigorous_sheave, simplified_sheave)],
)
def test_rigorous_reduces_to_simplified_at_the_nominal_angle(rigorous, simplified):
    rng = np.random.default_rng(3)
    for theta0_deg in (5.0, 20.0, 47.0, 89.0):
        g = geo(2.5, theta0_deg)
        for d, v in zip(rng.uniform(-1, 1, (20, 3)), rng.uniform(-2, 2, (20, 3)), strict=True):
            r = rigorous(d, v, g, g.nominal_tow_angle)
            s = simplified(d, v, g)
            assert r[0] == pytest.approx(s[0], rel=1e-12, abs=1e-12)
            assert r[1] == pytest.approx(s[1], rel=1e-12, abs=1e-12)


@pytest.mark.parametrize("law", WATERLINE)
def test_waterline_saturates_when_the_sheave_dips_below_the_water(law):
    g = geo(0.13, 30.0)
    p, r = law((0.0, 0.0, -0.2), (0.0, 0.0, -1.0), g, 30.0 * DEG)
    assert p == pytest.approx(-0.26, abs=1e-12)  # all exposed cable reeled in: -h0/sin(theta)
    assert r == 0.0


@pytest.mark.parametrize("law", WATERLINE)
@pytest.mark.parametrize("h0", [0.0, -0.5])
def test_waterline_refuses_a_tow_point_at_or_below_the_water(law, h0):
    with pytest.raises(ValueError, match=r"sheave\.height_above_waterline"):
        law((0.0, 0.0, 0.1), ZERO, geo(h0, 30.0), 30.0 * DEG)


@pytest.mark.parametrize("law", SHEAVE)
def test_sheave_laws_do_not_need_the_waterline(law):
    p, _ = law((0.0, 0.0, 0.1), ZERO, geo(-1.0, 30.0), 30.0 * DEG)
    assert p == pytest.approx(0.05)


@pytest.mark.parametrize("law", [rigorous_waterline, rigorous_sheave])
def test_rigorous_laws_need_a_valid_measured_angle(law):
    with pytest.raises(ValueError, match="needs the measured tow-line angle"):
        law(ZERO, ZERO, geo(), None)
    for bad_deg in (0.0, -3.0, 180.0, 190.0):
        with pytest.raises(ValueError, match=r"\(0, 180\) deg"):
            law(ZERO, ZERO, geo(), bad_deg * DEG)


def test_rigorous_sheave_past_the_vertical_is_the_line_geometry():
    """At 120 deg the line leans 30 deg forward of the vertical, u = (-cos, 0, -sin) =
    (0.5, 0, -0.866): a sheave moving forward by 1 m pulls 0.5 m less cable out (p = -u . d)."""
    p, r = rigorous_sheave((1.0, 0.0, 0.0), (0.5, 0.0, 0.0), geo(), 120.0 * DEG)
    assert p == pytest.approx(-0.5) and r == pytest.approx(-0.25)
    p, _ = rigorous_sheave((0.0, 0.0, 0.2), ZERO, geo(), 120.0 * DEG)
    assert p == pytest.approx(0.2 * math.sin(120.0 * DEG))


def test_rigorous_waterline_past_the_vertical_is_the_exposed_length():
    """Exposed length h / sin(theta) holds for a line leaning forward: 2.5 m at 150 deg is 5 m."""
    p, _ = rigorous_waterline(ZERO, ZERO, geo(2.5, 30.0, ref_deg=30.0), 150.0 * DEG)
    assert p == pytest.approx(0.0, abs=1e-12)
    p, _ = rigorous_waterline((0.0, 0.0, 0.5), ZERO, geo(2.5, 30.0, ref_deg=30.0), 150.0 * DEG)
    assert p == pytest.approx(3.0 / math.sin(150.0 * DEG) - 5.0)


def test_bad_vector_shape_is_a_clear_error():
    with pytest.raises(ValueError, match="3-vector"):
        simplified_sheave((1.0, 2.0), ZERO, geo())


# --- the paper's sensitivity figures (section IV, flume: sheave 46 cm above the water) -------------
#
# Rigorous waterline: an angle error e changes the payout by (h0 + dz) (1/sin(th + e) - 1/sin(th)),
# about h0 cos(th)/sin(th)^2 * e. With h0 = 0.46 m and e = 1 deg that is 1 cm at th = 47 deg
# (47.0 deg solving the finite difference, 47.5 deg the linear form): "about 1 cm" holds for a
# line near 47 deg. Rigorous sheave: the same error changes the payout by d . (u(th) - u(th + e)),
# about (dz cos(th) - dx sin(th)) * e, proportional to the displacement. At 47 deg the flume's
# +-4 cm heave gives 0.47 mm, +-4 cm surge 0.51 mm; the paper's 0.13 mm is the error for a 7.4 mm
# displacement normal to the line.

FLUME_H0 = 0.46
FLUME_THETA = 47.0 * DEG
ONE_DEG = 1.0 * DEG


def _angle_error(law, d, theta):
    g = LawGeometry(FLUME_H0, theta)  # reference = nominal: only the measured angle is wrong
    return abs(law(d, ZERO, g, theta + ONE_DEG)[0] - law(d, ZERO, g, theta)[0])


def test_rigorous_waterline_angle_error_is_about_one_centimetre():
    err = _angle_error(rigorous_waterline, ZERO, FLUME_THETA)
    hand = FLUME_H0 * (1 / math.sin(FLUME_THETA) - 1 / math.sin(FLUME_THETA + ONE_DEG))
    assert err == pytest.approx(hand, rel=1e-12)
    assert 0.0095 < err < 0.0105
    # with the flume's +-4 cm heave it stays about 1 cm
    for dz in (-0.04, 0.04):
        assert 0.009 < _angle_error(rigorous_waterline, (0, 0, dz), FLUME_THETA) < 0.011


def test_rigorous_sheave_angle_error_is_a_fraction_of_a_millimetre():
    heave = _angle_error(rigorous_sheave, (0, 0, 0.04), FLUME_THETA)
    surge = _angle_error(rigorous_sheave, (0.04, 0, 0), FLUME_THETA)
    assert heave == pytest.approx(0.04 * (math.sin(FLUME_THETA + ONE_DEG) - math.sin(FLUME_THETA)), rel=1e-12)
    assert surge == pytest.approx(0.04 * (math.cos(FLUME_THETA) - math.cos(FLUME_THETA + ONE_DEG)), rel=1e-12)
    assert 0.4e-3 < heave < 0.5e-3
    assert 0.45e-3 < surge < 0.55e-3
    # twenty times less sensitive than the waterline law at the same geometry
    assert _angle_error(rigorous_waterline, ZERO, FLUME_THETA) > 19 * max(heave, surge)
    # the paper's 0.13 mm: a displacement of 7.45 mm normal to the line
    normal = np.array([-math.sin(FLUME_THETA), 0.0, math.cos(FLUME_THETA)])
    assert _angle_error(rigorous_sheave, 7.45e-3 * normal, FLUME_THETA) == pytest.approx(0.13e-3, rel=0.02)


def test_sheave_law_angle_error_vanishes_at_the_nominal_position():
    assert _angle_error(rigorous_sheave, ZERO, FLUME_THETA) == 0.0
    assert _angle_error(rigorous_waterline, ZERO, FLUME_THETA) > 0.0


# --- velocity feed-forward consistent with the position ------------------------------------------


def _trajectory(t: float) -> tuple[np.ndarray, np.ndarray, float, float]:
    """Sheave displacement/velocity (Table 2-like) and a wandering measured angle, with exact rates."""
    w1, w2, w3 = 2 * math.pi * 0.5, 2 * math.pi * 0.7, 2 * math.pi * 0.3
    d = np.array([0.37 * math.sin(w1 * t), 0.1 * math.sin(w2 * t), 0.75 * math.sin(w2 * t + 0.4)])
    v = np.array(
        [0.37 * w1 * math.cos(w1 * t), 0.1 * w2 * math.cos(w2 * t), 0.75 * w2 * math.cos(w2 * t + 0.4)]
    )
    theta = (25.0 + 5.0 * math.sin(w3 * t)) * DEG
    theta_dot = 5.0 * DEG * w3 * math.cos(w3 * t)
    return d, v, theta, theta_dot


@pytest.mark.parametrize("law", ALL)
@pytest.mark.parametrize("angle_moves", [False, True])
def test_rate_is_the_time_derivative_of_the_payout(law, angle_moves):
    g = geo(2.5, 25.0)
    h = 1e-5
    for t in np.linspace(0.0, 6.0, 61):
        d, v, theta, theta_dot = _trajectory(t)
        if not angle_moves:
            theta, theta_dot = 25.0 * DEG, 0.0

        def payout(s: float) -> float:
            ds, _, th, _ = _trajectory(s)
            return law(ds, ZERO, g, th if angle_moves else 25.0 * DEG)[0]

        fd = (payout(t + h) - payout(t - h)) / (2 * h)
        _, rate = law(d, v, g, theta, theta_dot)
        assert rate == pytest.approx(fd, rel=1e-6, abs=1e-7)
