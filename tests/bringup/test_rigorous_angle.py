"""Rigorous laws that earn their sensor (tow batch, no ROS).

On ``preliminary_speed_change`` the tow slows from 3.0 to 2.5 m/s: the nominal angle of the
simplified laws (30.7 deg) is then 7 deg off the line's (38.2 deg static), and Rigorous Sheave,
which measures it, must leave the body moving less than Simplified Sheave. On ``preliminary`` the
conditions do not change and Rigorous Sheave must be no worse than Simplified Sheave, with the
paper's measured angle, with the slow-mean estimate and with the shift estimate. In an irregular
sea (``preliminary_irregular``, which ships the shift estimate) Rigorous Sheave is Simplified
Sheave while the conditions hold, and clearly better once the tow slows. The speed change is
moved earlier here (at 2 s, over 10 s) so that a 120 s run has 60 s of the new steady tow to
measure; the shipped scenario's own figures (300 s, the last 150 s) are in docs/results.md.
"""

from __future__ import annotations

import pytest

from tow_bringup.batch import run_batch

SHEAVE = ["simplified_sheave", "rigorous_sheave"]
EARLY_CHANGE = {"flow.speed_change.time": 2.0, "flow.speed_change.ramp": 10.0}


def _areas(result: dict) -> dict[str, float]:
    return {r["method"]: r["ellipse_area_m2"] for r in result["runs"]}


@pytest.mark.parametrize("estimator", ["shift", "mean", "measured"])
def test_rigorous_sheave_beats_simplified_after_a_speed_change(estimator: str) -> None:
    result = run_batch("preliminary_speed_change", SHEAVE, 120.0, settle_s=60.0,
                       overrides={**EARLY_CHANGE, "compensator.angle_estimator": estimator})
    area = _areas(result)
    # measured (tow batch): simplified 3.8e-4, rigorous 2.5e-5 m^2 on the shipped timing
    assert area["rigorous_sheave"] < 0.5 * area["simplified_sheave"]
    assert all(not r["problems"] for r in result["runs"])


@pytest.mark.parametrize("estimator", ["shift", "mean", "measured"])
def test_rigorous_sheave_no_worse_than_simplified_on_preliminary(estimator: str) -> None:
    result = run_batch("preliminary", SHEAVE, 40.0, settle_s=10.0,
                       overrides={"compensator.angle_estimator": estimator})
    area = _areas(result)
    assert area["rigorous_sheave"] <= area["simplified_sheave"]


def test_rigorous_sheave_in_an_irregular_sea_is_simplified_until_the_tow_slows() -> None:
    """Seed 5 (no setting was chosen on it), 40 s steady: the shift estimate stays theta0, so the
    two laws leave the same area to the bit; with the speed change, Rigorous is clearly better
    (300 s shipped timing, seeds 0 and 7: 0.0123 and 0.0132 against 0.0264 and 0.0276 m^2)."""
    steady = _areas(run_batch("preliminary_irregular", SHEAVE, 40.0, settle_s=10.0,
                              overrides={"motion.seed": 5}))
    assert steady["rigorous_sheave"] == steady["simplified_sheave"]
    change = {"motion.seed": 5, "flow.speed_change.time": 2.0, "flow.speed_change.ramp": 10.0,
              "flow.speed_change.speed": 2.5}
    slowed = _areas(run_batch("preliminary_irregular", SHEAVE, 120.0, settle_s=60.0, overrides=change))
    assert slowed["rigorous_sheave"] < 0.7 * slowed["simplified_sheave"]


#: The preliminary tow stopped (0 m/s) in a gentle 0.2 Hz sea: the 40 m line hangs straight
#: down (top angle 90.0 deg) and swings 86-96 deg under surge and roll.
STOPPED = {
    "flow.speed": 0.0, "compensator.nominal_tow_angle_deg": "auto", "sim.build_up_time": 10.0,
    "motion.surge.amplitude": 0.1, "motion.surge.frequency": 0.2,
    "motion.heave.amplitude": 0.3, "motion.heave.frequency": 0.2,
    "motion.roll.amplitude_deg": 2.0, "motion.roll.frequency": 0.2,
    "motion.pitch.amplitude_deg": 1.0, "motion.pitch.frequency": 0.2,
}


def test_rigorous_laws_compensate_a_line_swinging_past_the_vertical() -> None:
    """A stopped tow's line leans forward of the vertical half the time (measured angle > 90
    deg). The rigorous laws held on every such angle (the compensator refused angles outside
    (0, 90] deg): 51 % of the run, ellipse 0.21 m^2 against 0.029 uncompensated (-645 %), with
    nothing said. With the line's direction taken as it is, both take out as much as the
    simplified laws at the settled 90 deg (99.9 %)."""
    result = run_batch("preliminary", ["none", "rigorous_waterline", "rigorous_sheave"], 40.0,
                       settle_s=15.0, overrides=STOPPED)
    areas = _areas(result)
    assert result["runs"][0]["steady"]["top_angle_deg"] == pytest.approx(90.0, abs=1e-6)
    for method in ("rigorous_waterline", "rigorous_sheave"):
        assert areas[method] < 0.01 * areas["none"], (method, areas)
