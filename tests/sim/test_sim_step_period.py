"""A lockstep step too coarse for the ship motion is refused (``sim.step_period``).

The model gets the tow point once per ``sim.step_period`` and follows a C1 cubic between steps,
so a step that is a sizeable part of the motion's period distorts the tow point's acceleration
and the body's motion with it: ``tow batch preliminary --method none -p sim.step_period:=0.1``
gave an ellipse 36 % too large (0.94 against 0.69 m^2) with status OK, 0.5 s 760 %, and at 1 s
the 0.7 Hz heave was aliased. The step must take at least ``STEPS_PER_PERIOD`` (35) samples a
period of the fastest significant component (tow_sim.tow_model._check_step_period).
"""

from __future__ import annotations

import pytest

from tow_common.scenario import ScenarioError, load_scenario
from tow_sim.tow_model import TowModel

STEPS_PER_PERIOD = 35  # tow_sim.tow_model.STEPS_PER_PERIOD


def _params(name: str, step: float) -> dict[str, object]:
    p = load_scenario(name).all_params()
    p["sim.step_period"] = step
    return p


@pytest.mark.parametrize("step", [0.05, 0.1, 0.5, 1.0])
def test_a_step_too_coarse_for_the_motion_is_refused_naming_one_that_works(step: float) -> None:
    """preliminary's fastest component is the 0.7 Hz heave: at most 1 / (35 x 0.7) = 0.0408 s."""
    with pytest.raises(ScenarioError) as err:
        TowModel.from_params(_params("preliminary", step))
    message = str(err.value)
    assert err.value.key == "sim.step_period" and "\n" not in message
    assert message.startswith(f"sim.step_period: {step:g} s samples the tow point's 0.7 Hz motion")
    assert f"at most {1.0 / (STEPS_PER_PERIOD * 0.7):.3g} s" in message


@pytest.mark.parametrize(("name", "step"), [("preliminary", 0.01), ("preliminary", 0.04),
                                            ("deep_tow", 0.1), ("preliminary_irregular", 0.04),
                                            ("flume_13cm", 0.5)])
def test_a_step_that_samples_the_motion_finely_enough_is_accepted(name: str, step: float) -> None:
    """The shipped 0.01 s, and coarser steps that still take 35 samples a period: deep_tow's
    fastest significant component is 0.25 Hz (0.1 s moved its area by 0.6 %); a recorded motion
    (flume_13cm: motion.type bag) is not generated here and not checked."""
    TowModel.from_params(_params(name, step))
