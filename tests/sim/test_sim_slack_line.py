"""A short heavy line under Table 2 motion goes slack: refused before the run in one line; a
blow-up reads as one line through SimLoop and tow batch."""

from __future__ import annotations

import pytest

from tow_common.scenario import ScenarioError, load_scenario
from tow_sim.tow_model import SimulationBlowUp, TowModel

SHORT_HEAVY = {"cable.length": 3.0, "body.mass": 300.0, "flow.speed": 4.0}


def _params(scenario: str = "preliminary", **overrides: object) -> dict[str, object]:
    p = load_scenario(scenario).params("tow_sim")
    p.update(overrides)
    return p


def test_short_heavy_line_under_table2_motion_is_refused_in_one_line() -> None:
    """3 m line, 300 kg body, 4 m/s: the tow point accelerates toward the body at ~11 m/s^2, the
    body can sink at 4.25 m/s^2 and the straight line has no sag to take the approach up: it
    would go slack and snap (it blew up at ~1.3 s with 1.2 MN before this check)."""
    with pytest.raises(ScenarioError) as err:
        TowModel.from_params(_params(**SHORT_HEAVY))
    text = str(err.value)
    assert err.value.key == "motion.type"
    assert "slack" in text and "4.25 m/s^2" in text and "\n" not in text


def test_a_jolt_from_rest_on_a_straight_line_is_refused() -> None:
    """Heave alone at 0.2 m (3.9 m/s^2 < 4.25) still starts at 0.9 m/s from a tow at rest."""
    p = _params(**SHORT_HEAVY, **{"motion.heave.amplitude": 0.2, "motion.roll.amplitude_deg": 0.0,
                                  "motion.pitch.amplitude_deg": 0.0})
    with pytest.raises(ScenarioError, match="at t = 0"):
        TowModel.from_params(p)


def test_a_jolt_that_fading_in_does_not_cure_says_so() -> None:
    """0.8 m of Table 2 heave (0.7 Hz) on the short heavy line: the start is the worst moment,
    but the faded-in motion still slackens the line later (it accelerates faster than the body
    sinks), so no build-up helps and the refusal says that instead of naming one."""
    p = _params(**SHORT_HEAVY, **{"motion.heave.amplitude": 0.8, "motion.roll.amplitude_deg": 0.0,
                                  "motion.pitch.amplitude_deg": 0.0})
    with pytest.raises(ScenarioError, match="at t = 0") as refused:
        TowModel.from_params(p)
    text = str(refused.value)
    assert "does not keep it taut: the motion is too violent" in text
    assert "sim.build_up_time:=" not in text and "\n" not in text


def test_a_motion_that_starts_displaced_starts_the_tow_there_and_runs() -> None:
    """A short heavy line whose slow heave starts at its crest (phase 90 deg: 0.76 m up, at rest):
    stepping from the nominal tow point to the crest blew it up in its first step (node speed
    above 500 m/s, found by tests/sim/test_sim_envelope_property.py); the settled tow now starts
    at the crest (TowModel.start_at) and the run stays finite."""
    import numpy as np

    from tow_bringup.batch import simulate

    overrides = {"cable.length": 12.59, "cable.links": 8, "cable.diameter": 0.009,
                 "cable.density": 5321.6, "body.mass": 1827.0, "body.volume": 1.6,
                 "body.diameter": 0.41, "flow.speed": 3.21, "sheave.height_above_waterline": 0.0,
                 "motion.heave.amplitude": 0.7632, "motion.surge.amplitude": 0.0,
                 "motion.roll.amplitude_deg": 0.0, "motion.pitch.amplitude_deg": 0.0,
                 **{f"motion.{a}.frequency": 0.05 for a in ("surge", "heave", "roll", "pitch")},
                 **{f"motion.{a}.phase_deg": 90.0 for a in ("surge", "heave", "roll", "pitch")}}
    _, trace = simulate(load_scenario("preliminary").with_overrides(overrides), "none", 5.0)
    body, sheave = np.array(trace.body), np.array(trace.sheave)
    assert len(trace.t) == 501 and np.all(np.isfinite(body))
    assert body[0, 2] - body[-1, 2] > 0.7  # starts with the crest, not 0.76 m below it
    # a quarter of a 20 s heave on a 12.6 m line is quasi-static: the body follows the tow point
    # down (0.763 m in 5 s) within 10 %
    assert abs(np.ptp(body[:, 2]) - np.ptp(sheave[:, 2])) < 0.1 * np.ptp(sheave[:, 2])


def test_start_at_translates_the_settled_tow_and_keeps_its_tensions() -> None:
    import numpy as np

    model = TowModel.from_params(_params())
    x0, T0 = model.node_positions.copy(), model.tensions.copy()
    shift = np.array([0.1, -0.2, 0.5])
    model.start_at(x0[0] + shift)
    np.testing.assert_allclose(model.node_positions, x0 + shift, atol=1e-12)
    assert not model.node_velocities.any()
    np.testing.assert_allclose(model.tensions, T0)
    model.step(0.01, x0[0] + shift, np.zeros(3), 0.0, 0.0)
    with pytest.raises(ValueError, match="only before the first step"):
        model.start_at(x0[0])


@pytest.mark.parametrize("scenario", ["preliminary", "preliminary_winch"])
def test_sagging_long_line_is_accepted(scenario: str) -> None:
    """The 40 m line accelerates as hard but takes the approach up in its 1.7 m of sag."""
    TowModel.from_params(_params(scenario))


def test_short_heavy_line_surge_only_is_accepted_and_runs() -> None:
    """Surge along an almost vertical line: nothing to refuse, and the run stays finite."""
    p = _params(**SHORT_HEAVY, **{"motion.heave.amplitude": 0.0, "motion.roll.amplitude_deg": 0.0,
                                  "motion.pitch.amplitude_deg": 0.0})
    from tow_bringup.batch import simulate  # the batch loop, as tow batch runs it

    scenario = load_scenario("preliminary").with_overrides(
        {k: v for k, v in p.items() if k.startswith(("cable.", "body.", "flow.", "motion."))})
    _, trace = simulate(scenario, "none", 3.0)
    assert len(trace.t) == 301


def test_blow_up_through_the_batch_loop_is_one_line_saying_it_once() -> None:
    """SimLoop keeps only the model's detail; tow batch prefixes 'simulation blew up at t'."""
    from tow_sim.angle_sensor import AngleSensor
    from tow_sim.lockstep import SimLoop, SimNodeConfig

    p = _params()
    loop = SimLoop(TowModel.from_params(p), AngleSensor.from_params(p), SimNodeConfig.from_params(p),
                   SimulationBlowUp)
    loop.on_pose(0.0, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0])
    loop.on_pose(0.01, [5000.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0])  # 500 km/s of surge
    loop.on_winch(0.01, 0.0, 0.0)
    assert not loop.step()
    message = loop.failure.message
    wrapped = str(SimulationBlowUp(0.0, message))  # what tow batch raises
    assert "(at t = " in message and "\n" not in wrapped
    assert wrapped.count("blew up") == 1 and "numerical blow-up" not in wrapped


def test_build_up_factor_is_a_smoothstep_from_rest_to_the_motion() -> None:
    import numpy as np

    from tow_sim.build_up import build_up_factor

    T = 4.0
    assert build_up_factor(0.0, T) == (0.0, 0.0)
    assert build_up_factor(T, T) == (1.0, 0.0) and build_up_factor(9.0, T) == (1.0, 0.0)
    assert build_up_factor(1.0, 0.0) == (1.0, 0.0)  # off
    t = np.linspace(0.0, T, 4001)
    r, rate = np.array([build_up_factor(float(x), T) for x in t]).T
    assert np.all(np.diff(r) >= 0.0) and r[2000] == 0.5
    # the rate is the derivative: its integral is the factor (trapezoid, exact to O(h^2))
    integral = np.concatenate([[0.0], np.cumsum(0.5 * (rate[1:] + rate[:-1]) * np.diff(t))])
    np.testing.assert_allclose(integral, r, atol=1e-6)


def test_a_jolt_the_line_cannot_take_runs_once_the_motion_is_built_up() -> None:
    """The jolt case above: refused naming the build-up that keeps the line taut; with it the
    same tow is accepted, runs finite, and the body follows the 0.2 m heave afterwards."""
    import re

    import numpy as np

    from tow_bringup.batch import simulate

    overrides = {**SHORT_HEAVY, "motion.heave.amplitude": 0.2, "motion.roll.amplitude_deg": 0.0,
                 "motion.pitch.amplitude_deg": 0.0}
    with pytest.raises(ScenarioError, match=r"sim\.build_up_time:=\d") as refused:
        TowModel.from_params(_params(**overrides))
    suggested = float(re.search(r"sim\.build_up_time:=([0-9.]+)", str(refused.value)).group(1))
    assert 0.0 < suggested <= 5.0  # the shortest trial that passes (2 or 5 s)
    overrides["sim.build_up_time"] = suggested
    TowModel.from_params(_params(**overrides))
    _, trace = simulate(load_scenario("preliminary").with_overrides(overrides), "none", 12.0)
    body, t = np.array(trace.body), np.array(trace.t)
    assert np.all(np.isfinite(body))
    after = t > 6.0
    assert 0.2 < np.ptp(body[after, 2]) < 0.6  # the 0.4 m p-p heave reaches the short line's body
