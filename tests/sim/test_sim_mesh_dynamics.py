"""A mesh too coarse for the line's dynamics under a moving tow point is refused (``cable.links``).

``deep_tow`` at 5 links settled close to 160 links but gave 2.0 times the converged
uncompensated ellipse, silently. The criterion (tow_sim.mesh_dynamics): the settled tension may
step by at most ``MAX_LOAD_FRACTION`` (10 %) between adjacent links, and a joint may turn by at
most ``MAX_BEND_DEG`` (25 deg). The study cases below are
from scripts/mesh_dynamics_study.py (docs/simulator.md, "Mesh convergence of the dynamics"):
the 95 % area of ``none`` over 60 s (settle 10 s) against 160 links.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from tow_common.scenario import ScenarioError, load_scenario, shipped_scenarios
from tow_sim.mesh_dynamics import (
    MAX_BEND_DEG,
    MAX_LOAD_FRACTION,
    MAX_WAVE_LAG,
    UNLOAD_RATIO,
    MotionLoad,
    bend_deg,
    fastest_significant_hz,
    load_fraction,
    unload_ratio,
    wave_lag,
)
from tow_sim.ship_motion import ShipMotion
from tow_sim.tow_config import TowConfig
from tow_sim.tow_model import TowModel, _check_track

REPO = Path(__file__).resolve().parents[2]


def _params(name: str, **overrides: object) -> dict[str, object]:
    return load_scenario(name).with_overrides(overrides).params("tow_sim")


def test_the_tension_step_of_a_line_hanging_in_still_water_is_one_link_of_wet_weight() -> None:
    """No flow: the line hangs straight down and each node carries half of each adjacent link's
    wet weight ``w l`` (N/m x m), the body node also the body's ``W``; so the last link holds
    ``W + w l / 2``, the one above ``W + 3 w l / 2``, and the largest relative step is at the
    bottom: ``eps = w l / (W + w l / 2)``."""
    for links in (4, 10, 40):
        p = _params("preliminary", **{"flow.speed": 0.0, "cable.links": links})
        p.pop("motion.type")
        model = TowModel.from_params(p)
        cfg = model.cfg
        w, W = cfg.wet_weight_per_length, cfg.body_wet_weight
        link_w = w * cfg.link_length  # one link's wet weight, N
        tension = model.tensions
        assert tension[-1] == pytest.approx(W + link_w / 2, rel=1e-6)
        eps, link = load_fraction(tension)
        assert link == links - 2
        assert eps == pytest.approx(link_w / (W + link_w / 2), rel=1e-6)


def test_the_tension_step_falls_as_one_over_the_link_count() -> None:
    """deep_tow: 0.190 at 5 links, 0.100 at 10, 0.051 at 20 (the study's figures; the settled
    line built without the run's checks, which refuse 5 links)."""
    eps = {n: load_fraction(TowModel(TowConfig.from_params(_params(
        "deep_tow", **{"cable.links": n}))).tensions)[0] for n in (5, 10, 20)}
    assert eps[5] == pytest.approx(0.190, abs=5e-4)
    assert eps[20] == pytest.approx(0.051, abs=5e-4)
    assert eps[5] / eps[20] == pytest.approx(4.0, rel=0.1)


#: The study's polyester rope: 100 m of 12 mm, 1380 kg/m^3, a 150 kg body at 2 m/s, under a 6 s
#: heave of 0.5 m (faded in over 5 s); it bends sharply at its body (to 87 deg from 12).
ROPE = {"cable.length": 100.0, "cable.diameter": 0.012, "cable.density": 1380.0,
        "cable.cd_normal": 1.2, "body.mass": 150.0, "flow.speed": 2.0, "sim.build_up_time": 5.0,
        "motion.type": "sinusoid", "motion.heave.amplitude": 0.5, "motion.heave.frequency": 1 / 6.0,
        "motion.surge.amplitude": 0.0, "motion.roll.amplitude_deg": 0.0,
        "motion.pitch.amplitude_deg": 0.0}


def test_the_bend_of_a_right_angle_is_90_deg_at_its_joint() -> None:
    nodes = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0], [2.0, 0.0, -1.0]])
    deg, joint = bend_deg(nodes)
    assert deg == pytest.approx(90.0) and joint == 1
    assert bend_deg(nodes[:2]) == (0.0, 0)


def test_a_rope_bent_sharply_at_its_body_is_refused_by_its_bend() -> None:
    """Its tension barely steps (0.097 at 10 links) but its last joint turns 31 deg: +34 % in
    the study (12 links, 29 deg: +18 %; 17 links, 24 deg: +4 %, passed; 20 links: +2 %)."""
    with pytest.raises(ScenarioError) as err:
        TowModel.from_params(_params("preliminary", **ROPE, **{"cable.links": 10}))
    message = str(err.value)
    assert err.value.key == "cable.links" and "\n" not in message
    assert "the settled line turns 31 deg from link 9 to link 10, more than the 25 deg" in message
    assert message.endswith("; cable.links: 17 passes")
    model = TowModel.from_params(_params("preliminary", **ROPE, **{"cable.links": 17}))
    assert bend_deg(model.node_positions)[0] <= MAX_BEND_DEG
    assert load_fraction(model.tensions)[0] <= MAX_LOAD_FRACTION


# (scenario, overrides, links, the study's area against 160 links)
REFUSED = [
    ("deep_tow", {}, 5, 2.04),
    ("deep_tow", {}, 8, 1.17),
    ("deep_tow", {"motion.type": "sinusoid", "motion.heave.amplitude": 1.0,
                  "motion.heave.frequency": 1 / 16.0, "motion.surge.amplitude": 0.0,
                  "motion.roll.amplitude_deg": 0.0, "motion.pitch.amplitude_deg": 0.0}, 8, 0.53),
    ("deep_tow", {"cable.length": 3000.0}, 10, 1.18),
    ("preliminary", {}, 3, 0.81),
    ("preliminary_irregular", {}, 4, 0.82),
    ("preliminary", ROPE, 12, 1.18),
]
PASSED = [
    ("deep_tow", {}, 12, 0.93),
    ("deep_tow", {}, 20, 0.97),
    ("deep_tow", {"cable.length": 3000.0}, 24, 0.92),
    ("preliminary", {}, 10, 1.00),
    ("preliminary_irregular", {}, 20, 0.99),
    ("preliminary", ROPE, 20, 1.02),
]


@pytest.mark.parametrize(("name", "overrides", "links", "ratio"), REFUSED)
def test_a_mesh_the_study_found_off_is_refused_naming_the_count_that_passes(
        name: str, overrides: dict[str, object], links: int, ratio: float) -> None:
    """Off by 17 % to 2x in the study: refused as cable.links in one line, and the count it names
    passes while the one below it does not."""
    with pytest.raises(ScenarioError) as err:
        TowModel.from_params(_params(name, **overrides, **{"cable.links": links}))
    message = str(err.value)
    assert err.value.key == "cable.links" and "\n" not in message
    assert message.startswith(f"cable.links: {links}: links of ")
    assert "too long for the line's dynamics under the ship motion" in message
    named = int(message.rsplit("cable.links: ", 1)[1].removesuffix(" passes"))
    assert named > links
    TowModel.from_params(_params(name, **overrides, **{"cable.links": named}))
    if named - 1 > links:
        with pytest.raises(ScenarioError, match="too long for the line's dynamics"):
            TowModel.from_params(_params(name, **overrides, **{"cable.links": named - 1}))


def test_deep_tow_at_5_links_names_its_tension_step_and_10_links() -> None:
    with pytest.raises(ScenarioError) as err:
        TowModel.from_params(_params("deep_tow", **{"cable.links": 5}))
    message = str(err.value)
    assert "links of 300 m" in message
    assert "steps by 19 % from link 4 to link 5 (13834 to 11628 N)" in message
    assert message.endswith("; cable.links: 10 passes")


@pytest.mark.parametrize(("name", "overrides", "links", "ratio"), PASSED)
def test_a_mesh_the_study_found_within_8_per_cent_runs(
        name: str, overrides: dict[str, object], links: int, ratio: float) -> None:
    model = TowModel.from_params(_params(name, **overrides, **{"cable.links": links}))
    assert load_fraction(model.tensions)[0] <= MAX_LOAD_FRACTION
    assert bend_deg(model.node_positions)[0] <= MAX_BEND_DEG


@pytest.mark.parametrize("name", shipped_scenarios())
def test_every_shipped_scenario_passes_at_its_own_link_count(name: str) -> None:
    model = TowModel.from_params(_params(name))
    assert load_fraction(model.tensions)[0] < 0.06
    assert bend_deg(model.node_positions)[0] < 9.0


def test_a_tow_point_that_does_not_move_is_not_checked() -> None:
    """Stationary (or a sinusoid of zero amplitudes): no motion for the mesh to carry; the static
    shape's own check stands."""
    TowModel.from_params(_params("deep_tow", **{"cable.links": 5, "motion.type": "stationary"}))
    zero = {"motion.type": "sinusoid", **{f"motion.{d}.amplitude": 0.0 for d in ("surge", "heave")},
            **{f"motion.{d}.amplitude_deg": 0.0 for d in ("roll", "pitch")}}
    TowModel.from_params(_params("deep_tow", **{"cable.links": 5, **zero}))


def test_a_recorded_ship_motion_is_checked_too() -> None:
    """motion.type bag (a recording moves the tow point): deep_tow's line on the sample bag."""
    bag = str(REPO / "bags" / "dsto_style_ship_motion")
    with pytest.raises(ScenarioError) as err:
        TowModel.from_params(_params("deep_tow", **{"cable.links": 5, "motion.type": "bag",
                                                    "motion.bag": bag}))
    assert err.value.key == "cable.links"
    # the flume lines it was made for pass at any count (their tension steps below 1 %)
    for links in (3, 20):
        model = TowModel.from_params(_params("flume_13cm", **{"cable.links": links}))
        assert load_fraction(model.tensions)[0] < 0.01


def test_load_fraction_of_a_slack_link_is_infinite() -> None:
    assert load_fraction(np.array([10.0, 0.0]))[0] == math.inf
    assert load_fraction(np.array([5.0])) == (0.0, 0)


def test_a_line_no_mesh_within_its_limits_resolves_is_refused_saying_so() -> None:
    """200 m of 6 cm hose with a 30 kg body (1.3 kg wet) at 2.5 m/s under a small sea: its
    tension falls to 35 N at the body, so the step into the last link stays above 10 % up to the
    finest mesh the line's length takes (486 links; round-off below 0.41 m links)."""
    moving = {"motion.surge.amplitude": 0.05, "motion.heave.amplitude": 0.1,
              "motion.roll.amplitude_deg": 1.5, "motion.pitch.amplitude_deg": 0.5}
    p = _params("preliminary", **{
        "cable.length": 200.0, "cable.diameter": 0.06, "cable.density": 1050.0, "body.mass": 30.0,
        "body.volume": 0.028, "body.diameter": 0.15, "body.length": 1.6, "flow.speed": 2.5,
        "sim.build_up_time": 10.0, **moving})
    with pytest.raises(ScenarioError) as err:
        TowModel.from_params(p)
    message = str(err.value)
    assert err.value.key == "cable.links" and "\n" not in message
    assert "steps by 177 % from link 19 to link 20 (95.9 to 34.6 N)" in message
    assert "no link count up to 486, the most this line's length takes, passes" in message


# Long light lines (docs/simulator.md, "Long light lines"): the preliminary 12 mm wire and body on
# long lines under Table 2 motion. The tension-step and bend clauses passed them at counts whose
# area was 20-96 % off a fine mesh; the motion unloads these lines (unload ratio above 1) and the
# wave-lag clause refuses those counts.
LONG_WIRE_OFF = [  # (cable.length m, links the old clauses passed, the study's area over the finest)
    (250.0, 33, 1.25),
    (400.0, 51, 1.42),
    (800.0, 101, 1.77),
    (1500.0, 191, 1.96),
    (1500.0, 286, 1.43),
]


@pytest.mark.parametrize(("length", "links", "ratio"), LONG_WIRE_OFF)
def test_a_long_preliminary_wire_the_tension_step_passes_is_refused_by_its_wave_lag(
        length: float, links: int, ratio: float) -> None:
    """The old clauses pass these meshes (tension step at most 10 %, bends at most 25 deg); the
    motion unloads the line and the chain lags the 1.43 s wave by more than MAX_WAVE_LAG: refused
    in one line keyed cable.links, naming a count that passes (and the one below it does not)."""
    p = _params("preliminary", **{"cable.length": length, "cable.links": links})
    settled = TowModel(TowConfig.from_params(p))
    assert load_fraction(settled.tensions)[0] <= MAX_LOAD_FRACTION
    assert bend_deg(settled.node_positions)[0] <= MAX_BEND_DEG
    with pytest.raises(ScenarioError) as err:
        TowModel.from_params(p)
    message = str(err.value)
    assert err.value.key == "cable.links" and "\n" not in message
    assert message.startswith(f"cable.links: {links}: links of ")
    assert "the ship motion unloads this line" in message
    assert f"more than the {MAX_WAVE_LAG:g} within which" in message
    named = int(message.rsplit("cable.links: ", 1)[1].removesuffix(" passes"))
    assert named > links
    TowModel.from_params(_params("preliminary", **{"cable.length": length, "cable.links": named}))
    with pytest.raises(ScenarioError, match="unloads this line"):
        TowModel.from_params(_params("preliminary", **{"cable.length": length,
                                                       "cable.links": named - 1}))


def test_the_800_m_wire_names_its_unload_ratio_its_lag_and_209_links() -> None:
    """800 m at 101 links: area 1.77 times the 404-link one; at 209, the count it names, 1.05."""
    with pytest.raises(ScenarioError) as err:
        TowModel.from_params(_params("preliminary", **{"cable.length": 800.0, "cable.links": 101}))
    message = str(err.value)
    assert "its tow point moves 929 kg along it with 1.7 times its 4161 N settled tension" in message
    assert "lags the 1.43 s transverse wave by 0.52" in message
    assert message.endswith("; cable.links: 209 passes")


def _load(name: str, **overrides: object) -> tuple[TowModel, MotionLoad]:
    p = _params(name, **overrides)
    model = TowModel(TowConfig.from_params(p))
    motion = ShipMotion.from_params(p)
    offset = np.array(model.cfg.sheave_offset, dtype=float)
    f = fastest_significant_hz(motion.omega, motion.coeff, float(np.linalg.norm(offset)))
    assert f is not None
    return model, model.motion_load(_check_track(motion, offset, model.cfg.build_up_time), f)


def test_the_unload_ratio_separates_table_2_motion_from_the_irregular_sea_and_deep_tow() -> None:
    """Above 1 only where the motion's along-line pull exceeds the settled tension: the 800 m
    wire under Table 2 motion (1.69: its tension falls to 1 % of the settled one), not under
    the irregular sea (0.27: to 82 %) nor deep_tow (0.29: to 54 %)."""
    ratios = {}
    for key, name, overrides in (("table2", "preliminary", {"cable.length": 800.0, "cable.links": 209}),
                                 ("sea", "preliminary_irregular", {"cable.length": 800.0,
                                                                   "cable.links": 101}),
                                 ("deep", "deep_tow", {})):
        model, load = _load(name, **overrides)
        ratios[key] = unload_ratio(model.node_positions, model.tensions, load)
    assert ratios["table2"] == pytest.approx(1.69, abs=0.01)
    assert ratios["sea"] == pytest.approx(0.27, abs=0.01)
    assert ratios["deep"] == pytest.approx(0.29, abs=0.01)
    assert ratios["table2"] > UNLOAD_RATIO > ratios["sea"]


def test_the_same_long_wire_under_the_irregular_sea_is_not_refused_by_the_wave_lag() -> None:
    """800 m at 101 links under preliminary_irregular: the wave lag is 0.27 (above 0.12), but
    the sea does not unload the line and the study found it 5.8 % off: it runs."""
    model, load = _load("preliminary_irregular", **{"cable.length": 800.0, "cable.links": 101})
    assert wave_lag(model.cfg.link_length, model.tensions, load.normal_mass,
                    load.frequency)[0] > MAX_WAVE_LAG
    TowModel.from_params(_params("preliminary_irregular", **{"cable.length": 800.0,
                                                             "cable.links": 101}))


def test_the_wave_lag_of_a_uniform_tension_and_its_fall_with_the_link_count() -> None:
    """Uniform tension T: every link spans ``p = l f / sqrt(T / m_n)`` wavelengths, ``waves =
    N p`` and ``K = N p^3``; on the 800 m wire K falls as 1 / links^2."""
    k, waves, coarse, i = wave_lag(2.0, np.full(10, 400.0), 1.0, 0.5)
    assert coarse == pytest.approx(2.0 * 0.5 / 20.0) and waves == pytest.approx(10 * coarse)
    assert k == pytest.approx(10 * coarse**3) and i == 0
    assert wave_lag(2.0, np.array([400.0, 0.0]), 1.0, 0.5)[0] == math.inf
    lag = {}
    for links in (101, 202):
        model, load = _load("preliminary", **{"cable.length": 800.0, "cable.links": links})
        lag[links] = wave_lag(model.cfg.link_length, model.tensions, load.normal_mass,
                              load.frequency)[0]
    assert lag[101] == pytest.approx(0.52, abs=0.01)
    assert lag[101] / lag[202] == pytest.approx(4.0, rel=0.05)


def test_a_count_near_the_most_a_line_takes_is_found_and_beyond_it_refused_saying_so() -> None:
    """1500 m of the wire from 20 links: the first estimate (over 498, the most its length takes)
    is tried at 498 and bisected down to 487; 2000 m passes at no count up to its 498."""
    with pytest.raises(ScenarioError) as err:
        TowModel.from_params(_params("preliminary", **{"cable.length": 1500.0, "cable.links": 20}))
    assert str(err.value).endswith("; cable.links: 487 passes")
    with pytest.raises(ScenarioError) as err:
        TowModel.from_params(_params("preliminary", **{"cable.length": 2000.0, "cable.links": 20}))
    assert "no link count up to 498, the most this line's length takes, passes" in str(err.value)
