"""Descriptors from the key schema, value conversion, key tracking and the set callback, in process.

The services of real nodes are tested in ``tests/compensation/test_node_parameters.py``; here an
rclpy node in a context of its own (no messages exchanged) checks the module's pieces.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Mapping
from typing import Any

import pytest

from tow_common.middleware import apply_host_only

apply_host_only()

import rclpy  # noqa: E402
from rclpy.context import Context  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402

from tow_common import scenario_keys  # noqa: E402
from tow_common.health import Health  # noqa: E402
from tow_common.ros_parameters import (  # noqa: E402
    LIVE_KEYS,
    STATUS_NAME,
    TrackedParams,
    declare_parameters,
    descriptor,
    ros_value,
)
from tow_common.scenario import get_float  # noqa: E402

KEYS = scenario_keys.KEYS


def test_live_keys_are_scenario_keys_with_a_meaning() -> None:
    for node, keys in LIVE_KEYS.items():
        for key, what in keys.items():
            assert key in KEYS and not KEYS[key].is_pattern, (node, key)
            assert what, key


def test_descriptor_carries_unit_default_bounds_and_read_only() -> None:
    kp = descriptor(KEYS["winch.kp"], live="applied at the next tick")
    assert "[duty/count]" in kp.description and "table3: 0.0067" in kp.description
    assert "live-tunable: applied at the next tick" in kp.description and not kp.read_only
    assert (kp.floating_point_range[0].from_value, kp.floating_point_range[0].step) == (0.0, 0.0)
    assert kp.floating_point_range[0].to_value > 1e300  # no upper bound
    angle = descriptor(KEYS["compensator.nominal_tow_angle_deg"])
    assert angle.read_only and "read-only" in angle.description
    assert (angle.floating_point_range[0].from_value, angle.floating_point_range[0].to_value) == (0.0, 90.0)
    assert angle.additional_constraints == "float or 'auto', > 0, <= 90"  # the open bound in words
    order = descriptor(KEYS["heave.order"])
    assert (order.integer_range[0].from_value, order.integer_range[0].to_value) == (2, 8)
    assert not order.floating_point_range
    model = descriptor(KEYS["winch.model"], used=False)
    assert "one of: dc_motor, ideal" in model.additional_constraints
    assert not model.integer_range and not model.floating_point_range
    assert "does not read" in model.description
    assert descriptor(KEYS["sheave.offset"]).additional_constraints == "3 floats"


@pytest.mark.parametrize(("key", "value", "expected"), [
    ("winch.kp", 1, 1.0),  # a float key given as an integer
    ("cable.links", 20.0, 20),  # an int key given as an integral float
    ("sheave.offset", (-5.5, 0, 2.5), [-5.5, 0.0, 2.5]),
    ("imu.gravity", "auto", "auto"),
    ("imu.accel_bias", 0, 0.0),
    ("winch.velocity_feedforward", True, True),
    ("topics", ["/a", "/b"], ["/a", "/b"]),
    ("winch.payout_max", None, None),
])
def test_ros_value_types_a_scenario_value(key: str, value: Any, expected: Any) -> None:
    got = ros_value(KEYS[key], value)
    assert got == expected and type(got) is type(expected)


def test_ros_value_keeps_what_ros_cannot_hold_as_text() -> None:
    assert ros_value(KEYS["topics"], ["/a", 1]) == "['/a', 1]"


def test_tracked_params_remember_every_lookup() -> None:
    p = TrackedParams({"winch.kp": 0.01})
    assert get_float(p, "winch.kp") == 0.01
    assert get_float(p, "winch.kd", 0.5) == 0.5  # absent, read with its default
    p.get("winch.rate_max")
    assert p.used == {"winch.kp", "winch.kd", "winch.rate_max"}


@pytest.fixture
def node() -> Iterator[Node]:
    context = Context()
    rclpy.init(context=context)
    n = Node("param_unit", context=context, allow_undeclared_parameters=True,
             automatically_declare_parameters_from_overrides=True)
    try:
        yield n
    finally:
        n.destroy_node()
        rclpy.shutdown(context=context)


def _retune(applied: list[float]) -> Callable[[Mapping[str, Any]], Callable[[], None]]:
    def retune(params: Mapping[str, Any]) -> Callable[[], None]:
        kp = get_float(params, "winch.kp", non_negative=True)  # the start-up check
        return lambda: applied.append(kp)
    return retune


def test_declared_keys_and_the_set_callback(node: Node) -> None:
    params = TrackedParams({"winch.kp": 0.01, "body.mass": 192.0})
    get_float(params, "winch.kp")
    get_float(params, "winch.rate_max", 5.0)
    applied: list[float] = []
    reports: list[list[Health]] = []
    decl = declare_parameters(node, params, live={"winch.kp": "at once"}, retune=_retune(applied),
                              report=reports.append)
    assert decl.declared == {"winch.kp", "winch.rate_max", "body.mass"}
    assert node.get_parameter("winch.rate_max").value == 5.0  # the schema default of a key read
    assert "does not read" in node.describe_parameter("body.mass").description
    assert node.describe_parameter("winch.rate_max").read_only

    [bad] = node.set_parameters([Parameter("winch.kp", value="banana")])
    assert not bad.successful and bad.reason == "winch.kp:='banana' refused: expected a number, got 'banana'"
    import array

    [arr] = node.set_parameters([Parameter("winch.kp", value=array.array("d", [1.0]))])
    assert not arr.successful  # a double array from a ROS client, named as a scenario would
    assert arr.reason == "winch.kp:=[1.0] refused: expected a number, got [1.0]", arr.reason
    [neg] = node.set_parameters([Parameter("winch.kp", value=-2)])
    assert not neg.successful and "-2" in neg.reason and "negative" in neg.reason
    [ro] = node.set_parameters([Parameter("winch.rate_max", value=4.0)])
    assert not ro.successful and "winch.rate_max" in ro.reason
    [other] = node.set_parameters([Parameter("cable.length", value=40.0)])
    assert not other.successful and "does not read" in other.reason
    assert applied == [] and reports == [] and node.get_parameter("winch.kp").value == 0.01

    [good] = node.set_parameters([Parameter("winch.kp", value=0.02)])
    assert good.successful
    assert applied == [0.02] and node.get_parameter("winch.kp").value == 0.02
    [[status]] = reports
    assert status.name == STATUS_NAME
    assert status.values == {"key": "winch.kp", "value": "0.02", "previous": "0.01"}
    assert decl.statuses() == [status]
    assert math.isclose(decl.values["winch.kp"], 0.02)
