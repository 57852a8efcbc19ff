"""The angle sensor's arm (``sensor.angle.length``): a follower of a fixed length, not the first link.

References independent of the code under test: the chord of a line whose nodes are placed by hand,
and mesh convergence (the same tow at 20 and 80 links).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from tow_bringup.batch import SHORT_FOLLOWER, run_batch, short_follower
from tow_common.scenario import ScenarioError, load_scenario
from tow_sim.angle_sensor import AngleSensorConfig
from tow_sim.tow_model import TowModel


def _with_nodes(nodes: list[list[float]]) -> TowModel:
    model = TowModel.from_params(load_scenario("preliminary").params("tow_sim"))
    model._x = np.array(nodes, dtype=float)
    return model


def test_line_angle_is_the_chord_to_the_point_that_far_along_the_line() -> None:
    # tow point at the origin, a 3 m link going aft and down at 30 deg, then a 4 m link straight
    # down: 1.5 m along is on the first link (30 deg), 5 m along is 2 m down the second
    c, s = math.cos(math.radians(30)), math.sin(math.radians(30))
    p1 = [-3 * c, 0.0, -3 * s]
    model = _with_nodes([[0.0, 0.0, 0.0], p1, [p1[0], 0.0, p1[2] - 4.0]])
    assert math.degrees(model.line_angle(1.5)) == pytest.approx(30.0, abs=1e-12)
    assert math.degrees(model.line_angle(3.0)) == pytest.approx(30.0, abs=1e-12)
    expected = math.degrees(math.atan2(3 * s + 2.0, 3 * c))
    assert math.degrees(model.line_angle(5.0)) == pytest.approx(expected, abs=1e-12)
    body = math.degrees(math.atan2(3 * s + 4.0, 3 * c))
    assert math.degrees(model.line_angle(50.0)) == pytest.approx(body, abs=1e-12)
    assert model.line_angle(3.0) == pytest.approx(model.top_angle, abs=1e-15)


def test_the_arm_key_is_read_and_checked() -> None:
    assert AngleSensorConfig.from_params({}).length is None
    assert AngleSensorConfig.from_params({"sensor.angle.length": 2.0}).length == 2.0
    with pytest.raises(ScenarioError, match=r"sensor\.angle\.length"):
        AngleSensorConfig.from_params({"sensor.angle.length": 0.0})


def _rigorous_area(links: int, **extra: float) -> float:
    result = run_batch("preliminary", ["rigorous_sheave"], 30.0,
                       overrides={"cable.links": links, **extra})
    return float(result["runs"][0]["ellipse_area_m2"])


def test_with_a_fixed_arm_rigorous_sheave_converges_with_the_mesh() -> None:
    # the first link's angle: 20 links 2.4e-4 m^2, 80 links 6.5e-2 (compensation lost); a 2 m
    # arm (the 20-link first link) gives 2.5e-4 and 2.7e-4
    arm = {"sensor.angle.length": 2.0}
    fixed_20, fixed_80 = _rigorous_area(20, **arm), _rigorous_area(80, **arm)
    assert fixed_80 == pytest.approx(fixed_20, rel=0.2)
    assert _rigorous_area(80) > 20 * fixed_80, "the first link's angle is the reference"


def test_a_fine_mesh_on_the_measured_angle_is_warned_naming_the_key() -> None:
    base = load_scenario("preliminary")
    fine = base.with_overrides({"cable.links": 80})
    line = short_follower(fine, "rigorous_sheave")
    assert line is not None and line.startswith(SHORT_FOLLOWER)
    assert "sensor.angle.length" in line and "0.5 m (80 links)" in line
    assert short_follower(base, "rigorous_sheave") is None
    assert short_follower(fine, "simplified_sheave") is None
    assert short_follower(base.with_overrides({"cable.links": 80, "sensor.angle.length": 2.0}),
                          "rigorous_sheave") is None
    assert short_follower(base.with_overrides({"cable.links": 80,
                                               "compensator.angle_estimator": "mean"}),
                          "rigorous_sheave") is None


def test_tow_launch_preflight_warns_as_tow_batch_does() -> None:
    from tow_bringup.preflight import check_graph

    fine = load_scenario("preliminary").with_overrides({"cable.links": 80})
    warnings = check_graph(fine, ["rigorous_sheave", "simplified_sheave"], live=False).warnings
    assert [w.split(":", 1)[0] for w in warnings] == ["rigorous_sheave"]
    assert SHORT_FOLLOWER in warnings[0]
    assert check_graph(load_scenario("preliminary"), ["rigorous_sheave"], live=False).warnings == []
