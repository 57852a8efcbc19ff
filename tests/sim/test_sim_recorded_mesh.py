"""A recorded ship motion (``motion.type: bag``) gets the whole mesh check, the wave-lag clause
for lines the motion unloads included (tow_sim.mesh_dynamics): its tow-point accelerations over
the recording and its fastest significant frequency from its spectrum
(:func:`sampled_fastest_significant_hz`). Before, it got the first two clauses only, and the
800 m preliminary wire at 101 links (1.77 times a fine mesh's ellipse) ran on a recorded Table 2
motion while the generated one refused it."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tow_common.scenario import ScenarioError, load_scenario
from tow_sim.mesh_dynamics import fastest_significant_hz, sampled_fastest_significant_hz
from tow_sim.recorded_motion import RecordedMotion
from tow_sim.ship_motion import ShipMotion
from tow_sim.tow_model import TowModel

REPO = Path(__file__).resolve().parents[2]
DT = 0.01  #: s, the recording's sampling (a 100 Hz MRU)


def _params(name: str, **overrides: object) -> dict[str, object]:
    return load_scenario(name).with_overrides(overrides).params("tow_sim")


def _recorded(p: dict[str, object], seconds: float, step: float = DT) -> RecordedMotion:
    """The generated motion of ``p`` sampled every ``step`` s for ``seconds`` s, as a recording
    of it would hold it (tow_sim.recorded_motion: splines through the samples)."""
    motion = ShipMotion.from_params(p)
    t = np.arange(0.0, seconds, step)
    traj = motion.trajectory(t)
    return RecordedMotion(t, traj.position, traj.attitude, "a recording of the generated motion")


def _generated_hz(p: dict[str, object]) -> float:
    motion = ShipMotion.from_params(p)
    f = fastest_significant_hz(motion.omega, motion.coeff,
                               float(np.linalg.norm(np.asarray(p["sheave.offset"], dtype=float))))
    assert f is not None
    return f


@pytest.mark.parametrize(("seconds", "step"), [(60.0, 0.01), (60.0, 0.05), (600.0, 0.01), (37.3, 0.01)])
def test_a_recording_of_table_2_motion_has_the_generated_fastest_significant_frequency(
        seconds: float, step: float) -> None:
    p = _params("preliminary")
    generated = _generated_hz(p)  # 0.7 Hz (the heave)
    rec = _recorded(p, seconds, step)
    lever = float(np.linalg.norm(np.asarray(p["sheave.offset"], dtype=float)))
    sampled = sampled_fastest_significant_hz(rec.position, rec.attitude, step, lever)
    assert sampled == pytest.approx(generated, rel=1e-3)


@pytest.mark.parametrize(("name", "seconds", "rel"), [("preliminary_irregular", 3600.0, 0.02),
                                                      ("deep_tow", 3600.0, 0.02),
                                                      ("deep_tow", 300.0, 0.05)])
def test_a_recording_of_an_irregular_sea_reads_its_fastest_component_within_a_few_per_cent(
        name: str, seconds: float, rel: float) -> None:
    """A continuous spectrum: the recording's bins are not the generator's components, so the
    figure agrees to within the resolution of the recording (-0.7 %, +1.0 % on an hour; -2.3 %
    on 5 minutes of deep_tow; 60 s of it read -14 %)."""
    p = _params(name)
    rec = _recorded(p, seconds)
    lever = float(np.linalg.norm(np.asarray(p["sheave.offset"], dtype=float)))
    sampled = sampled_fastest_significant_hz(rec.position, rec.attitude, DT, lever)
    assert sampled == pytest.approx(_generated_hz(p), rel=rel)


def test_a_still_recording_has_no_fastest_significant_frequency() -> None:
    zeros = np.zeros((500, 3))
    assert sampled_fastest_significant_hz(zeros, zeros, DT, 5.0) is None


def test_the_800_m_wire_on_a_recorded_table_2_motion_is_refused_as_on_the_generated_one() -> None:
    """800 m of the preliminary wire at 101 links: the count the first two clauses passed
    (1.77 times a fine mesh's ellipse). A recording of its Table 2 motion unloads the line as
    the generated one does; refused with the same message, naming the same 209 links, which run."""
    p = _params("preliminary", **{"cable.length": 800.0, "cable.links": 101})
    with pytest.raises(ScenarioError) as generated:
        TowModel.from_params(p)
    bag = {**p, "motion.type": "bag"}
    rec = _recorded(p, 120.0)
    with pytest.raises(ScenarioError) as recorded:
        TowModel.from_params(bag, rec)
    assert recorded.value.key == "cable.links"
    assert "the ship motion unloads this line" in str(recorded.value)
    assert "lags the 1.43 s transverse wave by 0.52" in str(recorded.value)
    assert str(recorded.value) == str(generated.value)
    assert str(recorded.value).endswith("; cable.links: 209 passes")
    TowModel.from_params({**bag, "cable.links": 209}, rec)


def test_the_shipped_flume_recording_does_not_unload_its_lines() -> None:
    """bags/dsto_style_ship_motion on the flume lines: unload ratio 0.02, both pass at 20 links."""
    for name in ("flume_46cm", "flume_13cm"):
        p = _params(name)
        assert p["motion.type"] == "bag"
        TowModel.from_params(p)  # reads the recording named by motion.bag
        TowModel.from_params(p, RecordedMotion.from_params(p, frame_id=""))
