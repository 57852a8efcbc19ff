"""The fast paths of the sim's step equal the general forms they stand for, bit for bit.

Each fast path (written out for the 3-vectors and scalars of one lockstep step, on plain floats
or compiled) claims to be the same IEEE operations, in the same order, as a general form kept
beside it; these draw random inputs (signed zeros, tiny and huge values included) and compare
the bit patterns.
"""

from __future__ import annotations

import math
import struct

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from tow_sim import hydrodynamics as hd
from tow_sim.cable_dynamics import stability_limit
from tow_sim.lockstep import SheaveTrack
from tow_sim.tow_model import (
    _SQUARE,
    _array_sum,
    _hermite_floats,
    _input_cubics,
    _peak_from_rows,
    _square,
    _stability_under,
)

FLOATS = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False, allow_infinity=False)
SMALL = st.one_of(FLOATS, st.sampled_from([0.0, -0.0, 1e-300, -5e-324, 0.1, -0.3]))
SPANS = st.one_of(st.floats(min_value=1e-9, max_value=10.0), st.sampled_from([0.01, 0.001, 0.05]))
VEC = st.lists(SMALL, min_size=3, max_size=3)


def bits(values: object) -> bytes:
    """The bit patterns of a float or a (nested) sequence of floats."""
    flat = np.asarray(values, dtype=np.float64).reshape(-1).tolist()
    return struct.pack(f"={len(flat)}d", *flat)


def _sheave_cubic(s0: list[float], r0: list[float], p1: list[float], span: float):
    """The plain-float form TowModel.step ran before the compiled _input_cubics (verbatim)."""
    a0, a1, a2 = s0
    b0, b1, b2 = p1
    q0, q1, q2 = (b0 - a0) / span, (b1 - a1) / span, (b2 - a2) / span  # the end rate
    u0, u1, u2 = span * r0[0], span * r0[1], span * r0[2]  # m0 = start velocity x span
    w0, w1, w2 = span * q0, span * q1, span * q2  # m1 = end velocity x span
    d0, d1, d2 = b0 - a0, b1 - a1, b2 - a2
    e0, e1, e2 = 3.0 * d0 - 2.0 * u0 - w0, 3.0 * d1 - 2.0 * u1 - w1, 3.0 * d2 - 2.0 * u2 - w2
    f0, f1, f2 = -2.0 * d0 + u0 + w0, -2.0 * d1 + u1 + w1, -2.0 * d2 + u2 + w2
    start = math.sqrt(sum([e0 * e0, e1 * e1, e2 * e2]))
    end = math.sqrt(sum([(2.0 * e0 + 6.0 * f0) ** 2, (2.0 * e1 + 6.0 * f1) ** 2,
                         (2.0 * e2 + 6.0 * f2) ** 2]))
    peak = max(2.0 * start, end) / (span * span)
    return (a0, a1, a2, u0, u1, u2, e0, e1, e2, f0, f1, f2), [q0, q1, q2], peak


def _payout_cubic(delta: float, rate0: float, span: float):
    """The payout's plain-float form before _input_cubics (verbatim)."""
    u = span * rate0
    w = span * (delta / span)
    c2 = 3.0 * delta - 2.0 * u - w
    c3 = -2.0 * delta + u + w
    peak = max(2.0 * math.sqrt(sum([c2 * c2])), math.sqrt(sum([(2.0 * c2 + 6.0 * c3) ** 2]))) / (span * span)
    return u, c2, c3, peak


def _plan_reference(s0, r0, p1, span, delta, rate0, restore):
    """What TowModel.step built from the plain-float forms: S, Q, p1, rate1, accel."""
    flat, rate1, peak_s = _sheave_cubic(s0, r0, p1, span)
    u, c2, c3, peak_q = _payout_cubic(delta, rate0, span)
    return (np.array(flat).reshape(4, 3), np.array((0.0, u + restore, c2, c3)), np.array(p1),
            np.array(rate1), peak_s + peak_q)


def _assert_plan_is_reference(s0, r0, p1, span, delta, rate0, restore) -> None:
    out = [np.full((4, 3), np.nan), np.full(4, np.nan), np.full(3, np.nan), np.full(3, np.nan)]
    accel = _input_cubics(np.array(s0), np.array(r0), *p1, span, delta, rate0, restore, _SQUARE,
                          *out)
    try:
        ref = _plan_reference(s0, r0, p1, span, delta, rate0, restore)
    except OverflowError:  # Python's ** of a finite value too large: the kernel says -1.0
        assert accel == -1.0
        return
    assert not accel < 0.0
    for r, g in zip(ref, [*out, accel], strict=True):
        assert bits(g) == bits(r)


@settings(max_examples=400, deadline=None)
@given(s0=VEC, r0=VEC, p1=VEC, span=SPANS)
def test_sheave_cubic_is_hermite_floats_and_peak(s0, r0, p1, span) -> None:
    rate1 = [(b - a) / span for a, b in zip(s0, p1, strict=True)]
    rows = _hermite_floats(s0, p1, [span * r for r in r0], [span * r for r in rate1])
    flat, rate, peak = _sheave_cubic(s0, r0, p1, span)
    assert bits(flat) == bits(np.array(rows))
    assert bits(rate) == bits(rate1)
    assert bits(peak) == bits(_peak_from_rows(rows[2], rows[3], span))
    # and the (4, 3) array the step hands the kernel is the one the rows made
    assert np.array(flat).reshape(4, 3).tobytes() == np.array(rows).tobytes()


@settings(max_examples=400, deadline=None)
@given(start=SMALL, delta=SMALL, rate0=SMALL, span=SPANS)
def test_payout_cubic_is_hermite_floats_and_peak(start, delta, rate0, span) -> None:
    payout = start + delta
    d = payout - start  # what the step computes
    rows = _hermite_floats([0.0], [d], [span * rate0], [span * (d / span)])
    u, c2, c3, peak = _payout_cubic(d, rate0, span)
    assert bits([u, c2, c3]) == bits([rows[1][0], rows[2][0], rows[3][0]])
    assert rows[0] == [0.0]
    assert bits(peak) == bits(_peak_from_rows(rows[2], rows[3], span))


@settings(max_examples=600, deadline=None)
@given(s0=VEC, r0=VEC, p1=VEC, span=SPANS, delta=SMALL, rate0=SMALL,
       restore=st.one_of(st.just(0.0), st.floats(min_value=0.0, max_value=0.05)))
def test_compiled_input_cubics_are_the_plain_float_forms(s0, r0, p1, span, delta, rate0,
                                                         restore) -> None:
    _assert_plan_is_reference(s0, r0, p1, span, delta, rate0, restore)


HUGE = st.one_of(SMALL, st.sampled_from([1e150, -1e153, 3e153, 1e200, -1e300, 1.7e308]))


@settings(max_examples=600, deadline=None)
@given(s0=st.lists(HUGE, min_size=3, max_size=3), r0=st.lists(HUGE, min_size=3, max_size=3),
       p1=st.lists(HUGE, min_size=3, max_size=3), span=SPANS, delta=HUGE, rate0=HUGE)
def test_compiled_input_cubics_overflow_where_python_did(s0, r0, p1, span, delta, rate0) -> None:
    with np.errstate(all="ignore"):
        _assert_plan_is_reference(s0, r0, p1, span, delta, rate0, 0.0)


def test_compiled_square_is_pythons_pow() -> None:
    """Python's ``x ** 2`` is libm's ``pow(x, 2.0)``, not always ``x * x``; the kernel's squares
    (_square with the run-time _SQUARE) are the former, on the doubles where the two differ."""
    rng = np.random.default_rng(11)
    xs = [*rng.uniform(-30.0, 30.0, 200000).tolist(), 1e-160, -1e-160, 1e150, -0.0, 0.0, 5e-324]
    hard = [x for x in xs if x**2 != x * x]
    assert len(hard) > 20  # (such doubles are common)
    for x in hard + xs[:2000]:
        assert bits(_square(x, _SQUARE)) == bits(x**2)


@settings(max_examples=300, deadline=None)
@given(n=st.integers(min_value=0, max_value=700), seed=st.integers(min_value=0, max_value=2**32 - 1),
       zeros=st.booleans())
def test_array_sum_is_numpys(n, seed, zeros) -> None:
    rng = np.random.default_rng(seed)
    a = rng.standard_normal(n) * 10.0 ** rng.integers(-12, 12, n)
    if zeros:
        a[rng.random(n) < 0.5] = -0.0
    assert bits(_array_sum(a)) == bits(float(a.sum()))


def test_array_sum_of_large_and_signed_zero_arrays() -> None:
    rng = np.random.default_rng(3)
    for n in (1023, 1024, 1025, 4099, 9000, 20001, 100003):
        a = rng.standard_normal(n) * 10.0 ** rng.integers(-12, 12, n)
        assert bits(_array_sum(a)) == bits(float(a.sum()))
    for n in (0, 1, 7, 8, 9, 129, 300):
        a = np.full(n, -0.0)
        assert bits(_array_sum(a)) == bits(float(a.sum()))  # 0.0, as numpy's


def _stability_reference(L, tension, steady, v, par, speed, mu, accel) -> float:
    """TowModel.stability_step as it was, on numpy arrays."""
    ref = steady
    if accel > 0.0:
        mass = mu * float(L.sum()) + par.item(hd.BODY_M) + max(
            par.item(hd.BODY_CA_AX), par.item(hd.BODY_CA_CR))
        ref = np.maximum(np.abs(tension), np.abs(steady)) + mass * accel
    return stability_limit(L, tension, ref, v, par, speed)


@settings(max_examples=300, deadline=None)
@given(n=st.integers(min_value=1, max_value=160), seed=st.integers(min_value=0, max_value=2**32 - 1),
       accel=st.one_of(st.sampled_from([0.0, -0.0, -1.0, 1e-300, 5e-324, 1e300]),
                       st.floats(min_value=0.0, max_value=1e4)),
       zeros=st.booleans())
def test_compiled_stability_is_the_numpy_form(n, seed, accel, zeros) -> None:
    rng = np.random.default_rng(seed)
    L = rng.uniform(0.01, 5.0, n)
    tension = rng.standard_normal(n) * 10.0 ** rng.integers(-3, 6, n)
    steady = rng.standard_normal(n) * 10.0 ** rng.integers(-3, 6, n)
    if zeros:
        tension[rng.random(n) < 0.3] = -0.0
        steady[rng.random(n) < 0.3] = -0.0
        steady[: n // 2] = np.abs(tension[: n // 2])  # ties
    v = rng.standard_normal((n + 1, 3))
    par = np.abs(rng.standard_normal(hd.NPAR)) + 0.1
    par[hd.BODY_CA_CR] = par[hd.BODY_CA_AX] if zeros else par[hd.BODY_CA_CR]
    par[hd.PIN_BODY] = 0.0
    speed, mu = float(rng.uniform(0.0, 3.0)), float(rng.uniform(0.01, 2.0))
    ref = _stability_reference(L, tension, steady, v, par, speed, mu, accel)
    assert bits(_stability_under(L, tension, steady, v, par, speed, mu, accel)) == bits(ref)


def test_stability_step_of_a_running_model_is_the_numpy_form() -> None:
    from tow_common.scenario import load_scenario
    from tow_sim.tow_model import TowModel

    model = TowModel.from_params(load_scenario("preliminary").params("tow_sim"))
    sheave = model._sheave.copy()
    for k in range(1, 30):
        model.step(0.01 * k, sheave + np.array([0.01 * k, 0.0, 0.02 * math.sin(k)]), [0.0, 0.0, 0.0],
                   0.001 * k, 0.1)
        for accel in (0.0, 0.5, 30.0):
            ref = _stability_reference(model._L, model._tension, model._steady_tension, model._v,
                                       model._par, model._stability_speed(),
                                       model.cfg.mass_per_length, accel)
            assert bits(model.stability_step(accel)) == bits(ref)


@settings(max_examples=300, deadline=None)
@given(offset=VEC, d0=VEC, d1=VEC, gap=st.floats(min_value=1e-6, max_value=1.0),
       fresh=st.booleans(), poses=st.integers(min_value=0, max_value=2))
def test_sheave_track_state_floats_are_the_array_arithmetic(offset, d0, d1, gap, fresh, poses) -> None:
    track = SheaveTrack.with_offset((offset[0], offset[1], offset[2]))
    disp = [np.array(d0), np.array(d1)][:poses]
    track._disp = [tuple(d0), tuple(d1)][:poses]  # (the track keeps them as plain floats)
    track._stamps = [0.0, gap][:poses]
    position, velocity = track.state_floats(fresh)
    # the numpy form state() had before the float path
    ref_pos = track.offset + (disp[-1] if disp else np.zeros(3))
    ref_vel = np.zeros(3) if not fresh or poses < 2 else (disp[1] - disp[0]) / gap
    assert bits(position) == ref_pos.tobytes()
    assert bits(velocity) == ref_vel.tobytes()
    pos_a, vel_a = track.state(fresh)
    assert pos_a.tobytes() == ref_pos.tobytes() and vel_a.tobytes() == ref_vel.tobytes()
    # the step's target, position + velocity * span, elementwise
    span = 0.01
    target = [p + v * span for p, v in zip(position, velocity, strict=True)]
    assert bits(target) == (ref_pos + ref_vel * span).tobytes()


def test_signed_zero_offset_without_a_pose() -> None:
    track = SheaveTrack.with_offset((-0.0, 0.0, -0.0))
    position, _ = track.state_floats()
    assert bits(position) == (track.offset + np.zeros(3)).tobytes()
    assert all(math.copysign(1.0, p) == 1.0 for p in position)


QUATS = st.lists(st.one_of(st.floats(min_value=-1.0, max_value=1.0), st.sampled_from([0.0, -0.0])),
                 min_size=4, max_size=4).filter(lambda q: math.sqrt(sum(c * c for c in q)) > 1e-3)
POSITIONS = st.lists(st.one_of(FLOATS, st.sampled_from([0.0, -0.0, 1e-300, -5e-324, 1e300])),
                     min_size=3, max_size=3)


@settings(max_examples=400, deadline=None)
@given(offset=VEC, positions=st.lists(POSITIONS, min_size=1, max_size=3),
       quats=st.lists(QUATS, min_size=3, max_size=3))
def test_sheave_track_update_is_the_array_expression(offset, positions, quats) -> None:
    """SheaveTrack keeps ``pos + R @ offset - offset`` as plain floats: the numpy expression's
    bits (the product numpy's own), whatever the memo of the rotation held before."""
    from tow_common import sheave_kinematics as sk

    track = SheaveTrack.with_offset((offset[0], offset[1], offset[2]))
    refs = []
    for k, (pos, q) in enumerate(zip(positions, quats, strict=False)):
        if k % 2:  # the memo filled by the public function first (as ImuToSheave does in tow batch)
            sk.rotation_from_quaternion(list(q))
        assert track.update(0.01 * k, np.array(pos), np.array(q)) is None
        R = sk.rotation_rows_from_quaternion(q)
        R = np.array((*R[0], *R[1], *R[2])).reshape(3, 3)
        refs.append(np.array(pos) + R @ track.offset - track.offset)
        assert track.displacement().tobytes() == refs[-1].tobytes()
    position, velocity = track.state(True)
    assert position.tobytes() == (track.offset + refs[-1]).tobytes()
    if len(refs) >= 2:
        gap = 0.01 * (len(refs) - 1) - 0.01 * (len(refs) - 2)
        assert velocity.tobytes() == ((refs[-1] - refs[-2]) / gap).tobytes()


def test_shared_rotation_is_the_memo_read_only() -> None:
    from tow_common import sheave_kinematics as sk

    q = [0.1, -0.2, 0.3, 0.9]
    own = sk.rotation_from_quaternion(q)
    shared = sk.shared_rotation_from_quaternion(np.array(q))
    assert shared.tobytes() == own.tobytes()
    assert sk.rotation_from_quaternion(q) is not shared  # the public function still copies
    fresh = sk.shared_rotation_from_quaternion([0.3, 0.1, -0.2, 0.9])  # a miss, then memoised
    assert fresh.tobytes() == sk.rotation_from_quaternion([0.3, 0.1, -0.2, 0.9]).tobytes()


def _top_tension_before(model) -> float:
    """TowModel.top_tension as the property computed it before _top_tension (verbatim)."""
    (ax, ay, az), (bx, by, bz) = model._x[:2].tolist()
    fx, fy, fz = model._F[0].tolist()
    dx, dy, dz = bx - ax, by - ay, bz - az
    k = model._top_mean / math.sqrt(dx ** 2 + dy ** 2 + dz ** 2)
    return math.sqrt(sum([(k * dx + fx) ** 2, (k * dy + fy) ** 2, (k * dz + fz) ** 2]))


def test_readouts_are_the_properties_and_outputs_the_fallbacks() -> None:
    """TowModel.readouts gives the four properties' values (new arrays), and SimLoop.outputs
    publishes the same with it as through the properties of a model without it."""
    from tow_common.scenario import load_scenario
    from tow_sim.angle_sensor import AngleSensor
    from tow_sim.lockstep import SimLoop, SimNodeConfig
    from tow_sim.tow_model import SimulationBlowUp, TowModel

    class PropertiesOnly:  # the model through its properties alone
        def __init__(self, model: TowModel) -> None:
            self._m = model

        def __getattr__(self, name: str):
            if name == "readouts":
                raise AttributeError(name)
            return getattr(self._m, name)

    params = load_scenario("preliminary").params("tow_sim")
    loops = [SimLoop(TowModel.from_params(params), AngleSensor.from_params(params),
                     SimNodeConfig.from_params(params), SimulationBlowUp) for _ in range(2)]
    loops[1].model = PropertiesOnly(loops[1].model)
    for k in range(40):
        outs = []
        for loop in loops:
            loop.on_pose(loop.t, np.array([0.01 * k, 0.0, 0.02 * math.sin(k)]),
                         np.array([0.0, 0.01 * math.cos(k), 0.0, 1.0]))
            outs.append(loop.outputs())
            loop.on_winch(loop.t, 0.001 * k, 0.1)
        model = loops[0].model
        body, vel, angle, tension = model.readouts()
        assert body.tobytes() == model.body_position.tobytes()
        assert vel.tobytes() == model.body_velocity.tobytes()
        body[0] = vel[0] = math.inf  # new arrays: the model's state is not theirs
        assert math.isfinite(model.body_position[0]) and math.isfinite(model.body_velocity[0])
        assert bits(angle) == bits(model.top_angle)
        assert bits(tension) == bits(model.top_tension) == bits(_top_tension_before(model))
        a, b = outs
        assert a.body_position.tobytes() == b.body_position.tobytes()
        assert a.body_velocity.tobytes() == b.body_velocity.tobytes()
        assert bits([a.top_angle, a.tension, a.t]) == bits([b.top_angle, b.tension, b.t])
        assert a.angle == b.angle and a.cable == b.cable
        for loop in loops:
            assert loop.step()


ANY = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                st.sampled_from([0.0, -0.0, math.inf, -math.inf, math.nan, 1e-300]))


@settings(max_examples=1000, deadline=None)
@given(low=ANY, high=ANY, max_payout=ANY, min_length=ANY, length=ANY, payout=ANY, delta=ANY)
def test_payout_extrapolate_is_the_min_max_form(low, high, max_payout, min_length, length, payout,
                                                delta) -> None:
    from tow_sim.lockstep import PayoutGuard

    guard = PayoutGuard(max_payout, length, min_length, (low, high), payout, 0.0)
    lo = max(guard.limits[0], -guard.max_payout, guard.min_cable_length - guard.cable_length)
    hi = min(guard.limits[1], guard.max_payout)
    ref = min(max(guard.payout + delta, lo), hi)  # the expression before it was written out
    assert bits(guard.extrapolate(delta)) == bits(ref)


NODE = st.one_of(st.floats(min_value=-1e3, max_value=1e3),
                 st.sampled_from([0.0, -0.0, 1e-300, -5e-324, 1e-8, 1e150, -1e160]))


@settings(max_examples=1500, deadline=None)
@given(top=st.lists(NODE, min_size=3, max_size=3), second=st.lists(NODE, min_size=3, max_size=3),
       load=st.lists(NODE, min_size=3, max_size=3), mean=NODE)
def test_compiled_top_tension_is_the_float_form(top, second, load, mean) -> None:
    """Bit for bit where it is finite; where it is not, readouts goes to the float form, which
    gives or raises what the property did (this checks the kernel never hides one of those)."""
    from tow_sim.tow_model import _top_tension, _top_tension_compiled

    x = np.array([top, second, [0.0, 0.0, 0.0]])
    F = np.array([load, [0.0, 0.0, 0.0]])
    got = _top_tension_compiled(x, F, mean, _SQUARE)
    try:
        ref = _top_tension(top, second, load, mean)
    except (ZeroDivisionError, OverflowError):
        assert not math.isfinite(got)
        return
    if math.isfinite(got):
        assert bits(got) == bits(ref)
