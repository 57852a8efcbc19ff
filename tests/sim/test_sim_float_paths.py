"""The plain-float fast paths of the sim's step equal the general forms they stand for, bit for bit.

Each fast path (written out for the 3-vectors and scalars of one lockstep step) claims to be the
same IEEE operations, in the same order, as a general form kept beside it; these draw random
inputs (signed zeros, tiny and huge values included) and compare the bit patterns.
"""

from __future__ import annotations

import math
import struct

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from tow_sim.lockstep import SheaveTrack
from tow_sim.tow_model import _hermite_floats, _payout_cubic, _peak_from_rows, _sheave_cubic

FLOATS = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False, allow_infinity=False)
SMALL = st.one_of(FLOATS, st.sampled_from([0.0, -0.0, 1e-300, -5e-324, 0.1, -0.3]))
SPANS = st.one_of(st.floats(min_value=1e-9, max_value=10.0), st.sampled_from([0.01, 0.001, 0.05]))
VEC = st.lists(SMALL, min_size=3, max_size=3)


def bits(values: object) -> bytes:
    """The bit patterns of a float or a (nested) sequence of floats."""
    flat = np.asarray(values, dtype=np.float64).reshape(-1).tolist()
    return struct.pack(f"={len(flat)}d", *flat)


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


@settings(max_examples=300, deadline=None)
@given(offset=VEC, d0=VEC, d1=VEC, gap=st.floats(min_value=1e-6, max_value=1.0),
       fresh=st.booleans(), poses=st.integers(min_value=0, max_value=2))
def test_sheave_track_state_floats_are_the_array_arithmetic(offset, d0, d1, gap, fresh, poses) -> None:
    track = SheaveTrack.with_offset((offset[0], offset[1], offset[2]))
    disp = [np.array(d0), np.array(d1)][:poses]
    track._disp = disp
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
