"""Input validation: stamps, finiteness, tow-line angle range, quaternions, staleness."""

from __future__ import annotations

import math

import pytest

from tow_common.health import Level
from tow_common.input_guard import (
    StreamGuard,
    check_finite,
    check_range,
    check_tow_angle,
    check_unit_quaternion,
    health_name,
)

TOPIC = "/sheave/displacement"


def test_check_finite_names_topic_field_and_value():
    bad = check_finite(TOPIC, {"vector.x": 0.1, "vector.y": math.nan, "vector.z": -math.inf})
    assert [h.values["field"] for h in bad] == ["vector.y", "vector.z"]
    assert all(h.level == Level.ERROR and h.name == health_name(TOPIC) for h in bad)
    assert bad[0].message == "/sheave/displacement: vector.y = nan is not finite"
    assert bad[1].values == {"topic": TOPIC, "field": "vector.z", "value": "-inf"}
    assert check_finite(TOPIC, {"vector.x": 1.0}) == []
    assert "is not a number" in check_finite(TOPIC, {"vector.x": "abc"})[0].message  # type: ignore[dict-item]


@pytest.mark.parametrize(
    ("deg", "ok"), [(0.0, False), (1e-6, True), (20.0, True), (90.0, True), (90.001, False), (-5.0, False)]
)
def test_tow_angle_range_is_open_at_zero_closed_at_ninety(deg, ok):
    bad = check_tow_angle("/tow/angle", "position[0]", math.radians(deg))
    assert (bad == []) is ok
    if not ok:
        assert "/tow/angle: position[0] =" in bad[0].message
        assert f"({deg:.6g} deg)" in bad[0].message
        assert "outside (0, 90] deg" in bad[0].message


def test_tow_angle_nan_is_reported_as_not_finite():
    bad = check_tow_angle("/tow/angle", "position[0]", math.nan)
    assert bad[0].message == "/tow/angle: position[0] = nan is not finite"


def test_check_range_bounds():
    assert check_range("/x", "f", 1.0, 0.0, 1.0) == []
    assert check_range("/x", "f", 1.0, 0.0, 1.0, high_inclusive=False)[0].values["value"] == "1"
    assert "outside [0, 1] m" in check_range("/x", "f", 2.0, 0.0, 1.0, unit="m")[0].message


def test_unit_quaternion():
    assert check_unit_quaternion("/ship/imu", "orientation", (0.0, 0.0, 0.0, 1.0)) == []
    bad = check_unit_quaternion("/ship/imu", "orientation", (0.0, 0.0, 0.0, 2.0))
    assert "norm 2" in bad[0].message and "not a unit quaternion" in bad[0].message
    nan = check_unit_quaternion("/ship/imu", "orientation", (0.0, math.nan, 0.0, 1.0))
    assert nan[0].values["field"] == "orientation[1]"


def test_stream_guard_accepts_increasing_stamps():
    g = StreamGuard(TOPIC, 0.5)
    assert g.accept(1.0, {"vector.x": 0.0}) == []
    assert g.accept(1.01, {"vector.x": 0.0}) == []
    assert g.last_valid_stamp == 1.01


def test_stream_guard_rejects_duplicate_and_out_of_order_without_changing_state():
    g = StreamGuard(TOPIC, 0.5)
    g.accept(2.0, {})
    dup = g.accept(2.0, {})
    assert dup[0].level == Level.WARN and "duplicates the previous stamp" in dup[0].message
    assert dup[0].values["field"] == "header.stamp" and dup[0].values["value"] == "2"
    old = g.accept(1.5, {})
    assert "out of order" in old[0].message and "1.5" in old[0].message
    assert g.last_stamp == 2.0 and g.last_valid_stamp == 2.0
    assert "not finite" in g.accept(math.nan, {})[0].message
    assert g.accept(2.1, {}) == []


def test_stream_guard_bad_fields_advance_the_stamp_but_not_the_valid_stamp():
    g = StreamGuard(TOPIC, 0.5)
    g.accept(1.0, {"vector.z": 0.0})
    assert g.accept(1.1, {"vector.z": math.inf})[0].values["field"] == "vector.z"
    assert g.last_stamp == 1.1 and g.last_valid_stamp == 1.0
    assert g.accept(1.1, {"vector.z": 0.0})[0].level == Level.WARN  # a copy with the same stamp
    extra = check_tow_angle("/tow/angle", "position[0]", 2.0)
    assert g.accept(1.2, {"vector.z": 0.0}, extra) == extra
    assert g.last_valid_stamp == 1.0


def test_stream_guard_staleness():
    g = StreamGuard(TOPIC, 0.5)
    assert g.stale(10.0) is None  # the timeout runs from the first clock reading
    stale = g.stale(10.6)
    assert stale is not None and stale.level == Level.STALE and "no valid message for 0.6 s" in stale.message
    g.accept(10.7, {})
    assert g.stale(11.1) is None
    late = g.stale(11.3)
    assert late is not None and "stale" in late.message and late.values["value"] == "10.7"
    assert g.age(11.3) == pytest.approx(0.6)


def test_stream_guard_timeout_must_be_positive():
    with pytest.raises(ValueError, match="stale_timeout"):
        StreamGuard(TOPIC, 0.0)


def test_an_all_zero_quaternion_is_named_as_a_sensor_without_orientation() -> None:
    """REP-145: an IMU without an orientation estimate sends zeros (covariance[0] = -1); the
    error says so, instead of only "norm 0 is not a unit quaternion"."""
    from tow_common.input_guard import check_unit_quaternion

    (health,) = check_unit_quaternion("/ship/imu", "orientation", (0.0, 0.0, 0.0, 0.0))
    assert health.level == Level.ERROR
    assert "/ship/imu: orientation = (0, 0, 0, 0) is all zeros" in health.message
    assert "orientation_covariance[0] = -1" in health.message
    (short,) = check_unit_quaternion("/ship/imu", "orientation", (0.0, 0.0, 0.0, 0.5))
    assert "norm 0.5 is not a unit quaternion" in short.message


def test_an_imu_quantity_not_provided_is_an_error_naming_its_covariance() -> None:
    """REP-145: element 0 of a covariance = -1 says the quantity is not provided."""
    from tow_common.input_guard import check_imu_provided

    assert check_imu_provided("/ship/imu", (0.0, 0.01, 1e-4)) == []
    bad = check_imu_provided("/ship/imu", (-1.0, 0.0, -1.0))
    assert [h.values["field"] for h in bad] == ["orientation_covariance[0]",
                                                 "linear_acceleration_covariance[0]"]
    assert all(h.level == Level.ERROR and "REP-145" in h.message for h in bad)
    assert "does not provide orientation" in bad[0].message and "AHRS" in bad[0].message


def test_a_stream_repeated_to_the_last_bit_is_frozen_after_the_timeout() -> None:
    """input_guard.FrozenWatch: the same floats in every field for timeout s (stamps going on)."""
    from tow_common.input_guard import FrozenWatch

    watch = FrozenWatch("/ship/pose", timeout=2.0)
    values = (0.1, 0.0, -0.02, 0.0, 0.0, 0.0, 1.0)
    verdicts = [watch.check(0.01 * k, values) for k in range(0, 301)]  # 3 s of the same sample
    first = next(k for k, v in enumerate(verdicts) if v is not None)
    assert first == 200  # 2 s after the first of the run
    assert all(v is not None for v in verdicts[first:]) and watch.frozen == 101
    health = verdicts[-1]
    assert health.level == Level.ERROR and "repeated to the last bit for 3 s" in health.message
    assert "input.frozen_timeout" in health.message and health.values["since"] == "0"
    moved = (0.1, 0.0, -0.02 + 1e-12, 0.0, 0.0, 0.0, 1.0)  # one field, one ulp-ish: a live sensor
    assert watch.check(3.01, moved) is None and watch.check(3.02, values) is None
    # silent for longer than timeout / 4, then the same value: a dropout, not a republishing driver
    gap = FrozenWatch("/ship/pose", timeout=2.0)
    assert gap.check(0.0, values) is None and gap.check(0.6, values) is None
    assert gap.check(2.5, values) is None and gap.check(2.7, values) is None  # runs restart at each gap
    off = FrozenWatch("/ship/pose", timeout=0.0)
    assert all(off.check(0.01 * k, values) is None for k in range(1000))
    with pytest.raises(ValueError, match=r"input\.frozen_timeout"):
        FrozenWatch("/ship/pose", timeout=-1.0)
