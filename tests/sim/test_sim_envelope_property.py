"""Property over the envelope users tow in (issue 12, item 5): every drawn tow runs or is refused.

Drawn with hypothesis around the preliminary scenario (Simplified Sheave on an ideal winch): a
ship motion (heave up to 1.5 m, surge 0.5 m, roll 10 deg, pitch 5 deg at one period of 4-20 s,
started at its turning points), body volume and wet weight (from slightly buoyant through near
neutral to 1000 kg wet), cable length 1-3000 m, 5-160 links, diameter 1-40 mm, density 1100-8000 kg/m^3,
tangential drag 0 or not, tow speed 0.1-6 m/s, sheave height -2 to 10 m above the waterline.

Each drawn tow, 20 simulated seconds through ``tow batch``'s own ``run_batch``, either

* runs: every number of the run object is finite (area, peak-to-peak, steady tow), or
* is refused (before the run, or a blow-up during it) with a :class:`~tow_common.errors.TowError`
  whose message is one line: what ``tow batch`` prints.

Anything else (another exception, a NaN, a multi-line error) fails. ``derandomize`` makes CI
draw the same examples every time; a failure prints the drawn keys to reproduce with
``tow batch preliminary -p KEY:=VALUE ...``.
"""

from __future__ import annotations

import math
from typing import Any

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tow_bringup.batch import run_batch
from tow_common.errors import TowError

WATER = 1025.0  #: kg/m^3, the preliminary scenario's water
#: The model starts the tow settled at rest, so a motion that starts moving is a jolt, which the
#: taut-line check refuses for light or straight lines (``TowModel.slack_under_motion``):
#: every axis starts at its turning point (phase 90 deg: velocity 0 at t = 0), so the check judges
#: the motion itself.
PHASES = {f"motion.{axis}.phase_deg": 90.0 for axis in ("surge", "heave", "roll", "pitch")}

@st.composite
def tows(draw: st.DrawFn) -> dict[str, Any]:
    volume = draw(st.floats(0.01, 2.0))
    # wet weight (kg): in one draw of ten within 5 % of neutral either way (buoyant: refused),
    # else log-uniform from near neutral (0.1 kg) to 1000 kg
    if draw(st.integers(0, 9)) == 0:
        wet = draw(st.floats(-0.05, 0.05)) * WATER * volume
    else:
        wet = 10.0 ** draw(st.floats(-1.0, 3.0))
    length = 10.0 ** draw(st.floats(0.0, math.log10(3000.0)))
    # a ship's motion: one period for all axes, 4-20 s (Table 2's 1.4-2 s periods are a violent
    # small-vessel case that only heavy, sagging tows can follow: most light ones are refused)
    frequency = 1.0 / draw(st.floats(4.0, 20.0))
    motion = {
        "motion.heave.amplitude": draw(st.floats(0.0, 1.5)),
        "motion.surge.amplitude": draw(st.floats(0.0, 0.5)),
        "motion.roll.amplitude_deg": draw(st.floats(0.0, 10.0)),
        "motion.pitch.amplitude_deg": draw(st.floats(0.0, 5.0)),
        **{f"motion.{axis}.frequency": frequency for axis in ("surge", "heave", "roll", "pitch")},
    }
    return {
        **PHASES,
        **motion,
        "body.volume": volume,
        "body.mass": WATER * volume + wet,
        "body.diameter": draw(st.floats(0.1, 1.0)),
        "cable.length": length,
        "cable.links": draw(st.integers(5, 160)),
        "cable.diameter": draw(st.floats(0.001, 0.04)),
        "cable.density": draw(st.floats(1100.0, 8000.0)),
        "cable.cd_tangential": draw(st.sampled_from([0.0, 0.01])),
        "flow.speed": draw(st.floats(0.1, 6.0)),
        "sheave.height_above_waterline": draw(st.floats(-2.0, 10.0)),
    }


def _finite(value: Any) -> bool:
    if isinstance(value, dict):
        return all(_finite(v) for v in value.values())
    if isinstance(value, list | tuple):
        return all(_finite(v) for v in value)
    if isinstance(value, float):
        return math.isfinite(value)
    return True


@settings(max_examples=25, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(tows())
def test_every_tow_in_the_envelope_runs_or_is_refused_in_one_line(overrides: dict[str, Any]) -> None:
    try:
        result = run_batch("preliminary", ["simplified_sheave"], 20.0, settle_s=5.0,
                           overrides=overrides)
    except TowError as exc:
        message = str(exc)
        assert message and "\n" not in message, f"not one line: {message!r}"
        return
    (run,) = result["runs"]
    assert _finite(run), f"non-finite output: {run}"
    assert run["ellipse_area_m2"] >= 0.0 and run["samples"] > 0
