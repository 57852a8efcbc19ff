"""The compensator's lazily formatted OK statuses carry the text the eager ones did.

``setpoint`` (tracking) and ``input /tow/angle`` (the angle in use and what the estimator says)
are :class:`tow_common.health.LazyHealth`: formatted when a node reads them for /diagnostics. Here
each is compared with the eager construction it replaced, on random figures, and read only after
the compensator has gone on (so a render that looked at live state instead of the figures of
its sample would show).
"""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from tow_common.health import Health, Level
from tow_common.input_guard import ok
from tow_compensation.angle_estimator import AngleEstimator, AngleEstimatorConfig
from tow_compensation.compensator import ANGLE_TOPIC, SETPOINT_NAME, Compensator, _tracking_text

DEG = math.pi / 180.0
PARAMS = {
    "sheave.height_above_waterline": 2.5,
    "compensator.nominal_tow_angle_deg": 25.0,
    "compensator.hold_ramp_time": 0.0,
    "winch.payout_min": -1e9,
    "winch.payout_max": 1e9,
}
FIGURES = st.one_of(st.floats(allow_nan=False, allow_infinity=False, min_value=-1e6, max_value=1e6),
                    st.sampled_from([0.0, -0.0, 1e-300, 123456.789, -0.00012345]))


def eager_tracking(method: str, payout: float, rate: float) -> Health:
    """The status as ``Compensator._update`` built it before it was lazy."""
    return Health(SETPOINT_NAME, Level.OK, f"tracking ({method}): payout {payout:.4g} m, rate {rate:.4g} m/s",
                  {"payout_m": f"{payout:.6g}", "rate_m_s": f"{rate:.6g}"})


def eager_angle(theta: float, estimator: AngleEstimator) -> Health:
    """The angle status as ``Compensator.observe_angle`` built it before it was lazy (the
    estimator's ``describe`` formatted at once)."""
    phrase, values = estimator.describe()
    return ok(ANGLE_TOPIC, f"{math.degrees(theta):.3f} deg{phrase}",
              {"angle_rad": f"{theta:.9g}", **values, "spikes_replaced": "0"})  # (the angle guard's count)


@settings(max_examples=300, deadline=None)
@given(payout=FIGURES, rate=FIGURES, method=st.sampled_from(["none", "simplified_sheave", "rigorous_sheave"]))
def test_tracking_text_is_the_eager_text(payout: float, rate: float, method: str) -> None:
    message, values = _tracking_text(method, payout, rate)
    eager = eager_tracking(method, payout, rate)
    assert (message, values) == (eager.message, eager.values)


@settings(max_examples=60, deadline=None)
@given(dz=st.lists(st.floats(min_value=-0.5, max_value=0.5), min_size=20, max_size=20),
       mode=st.sampled_from(["measured", "mean", "shift"]), wobble=st.floats(min_value=0.0, max_value=5.0))
def test_statuses_read_late_are_the_eager_ones_of_their_sample(dz, mode, wobble) -> None:
    method = "rigorous_sheave"
    extra = {"compensator.angle_estimator": mode, "compensator.angle_shift_deg": 0.5}
    if mode != "measured":
        extra["compensator.wave_period"] = 0.05
    c = Compensator.from_params({**PARAMS, **extra}, method)
    twin = AngleEstimator(AngleEstimatorConfig.from_params({**PARAMS, **extra}), 25.0 * DEG)
    kept = []
    for k, z in enumerate(dz):
        t = 0.01 * k
        theta = (25.0 + wobble * math.sin(7.0 * t) + (3.0 if k > 10 else 0.0)) * DEG
        sp = c.update(t, np.array([0.1 * z, 0.0, z]), np.array([z, 0.0, -z]), theta, t)
        estimate = twin.update(t, theta)
        kept.append((sp, eager_tracking(method, sp.payout, sp.rate), eager_angle(estimate, twin)))
    for sp, tracking, angle in kept:  # read after the whole run
        health = {h.name: h for h in sp.health}
        assert health[SETPOINT_NAME] == tracking and repr(health[SETPOINT_NAME]) == repr(tracking)
        assert health[angle.name] == angle and repr(health[angle.name]) == repr(angle)


def test_fast_setpoint_is_the_dataclass_instance() -> None:
    from tow_compensation.compensator import Setpoint, _setpoint

    health = [eager_tracking("none", 0.0, 0.0)]
    fast, plain = _setpoint(0.25, -0.5, health, 3.0), Setpoint(0.25, -0.5, health, 3.0)
    assert type(fast) is Setpoint and fast == plain and repr(fast) == repr(plain)
    assert list(vars(fast).items()) == list(vars(plain).items())
