"""tow batch: the docs/design.md results object from the composed cores, deterministic and checked."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from tow_bringup.batch import main, run_batch
from tow_common.scenario import load_scenario

RUN_KEYS = {
    "method", "ellipse_area_m2", "coverage", "towfish_pp_x_m", "towfish_pp_z_m", "sheave_pp_x_m",
    "sheave_pp_z_m", "samples", "sim_s", "wall_s", "steady",
}
STEADY_KEYS = {"trail_m", "depth_m", "top_angle_deg", "top_tension_n"}


@pytest.fixture(scope="module")
def preliminary() -> dict:
    return run_batch("preliminary", ["none", "rigorous_sheave"], duration=25.0, settle_s=10.0)


def test_results_object_has_the_design_keys(preliminary: dict) -> None:
    assert preliminary["scenario"] == "preliminary"
    assert [r["method"] for r in preliminary["runs"]] == ["none", "rigorous_sheave"]
    for run in preliminary["runs"]:
        assert RUN_KEYS <= set(run)
        assert STEADY_KEYS <= set(run["steady"])
        assert run["samples"] == 1501  # 10..25 s at 100 Hz, both ends included
        assert run["sim_s"] == pytest.approx(25.0)
        assert run["coverage"] >= 0.95
        for key in RUN_KEYS - {"method", "steady"}:
            assert math.isfinite(run[key]), key


def test_sheave_path_matches_table2_geometry(preliminary: dict) -> None:
    # Paper Figure 7: about 1.5 m tall and 0.75 m wide; same ship motion in every run.
    none, rs = preliminary["runs"]
    assert none["sheave_pp_z_m"] == pytest.approx(rs["sheave_pp_z_m"])
    assert 1.2 < none["sheave_pp_z_m"] < 1.8
    assert 0.5 < none["sheave_pp_x_m"] < 1.0


def test_rigorous_sheave_reduces_body_motion(preliminary: dict) -> None:
    none, rs = preliminary["runs"]
    assert rs["ellipse_area_m2"] < 0.5 * none["ellipse_area_m2"]


def test_same_inputs_give_identical_results() -> None:
    a = run_batch("preliminary", ["rigorous_sheave"], duration=12.0, settle_s=2.0)
    b = run_batch("preliminary", ["rigorous_sheave"], duration=12.0, settle_s=2.0)
    strip = [{k: v for k, v in r.items() if k != "wall_s"} for r in a["runs"]]
    assert strip == [{k: v for k, v in r.items() if k != "wall_s"} for r in b["runs"]]


def test_cli_prints_json(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["preliminary", "--method", "none", "--duration", "5", "--settle", "1", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["runs"][0]["method"] == "none"


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["no_such_scenario"], "unknown scenario 'no_such_scenario'"),
        (["preliminary", "--method", "sideways"], "unknown method 'sideways'"),
        (["preliminary", "--duration", "-1"], "duration must be a positive"),
        (["preliminary", "--duration", "2", "--settle", "5"], "--settle: 5 s excludes the whole 2 s run"),
    ],
)
def test_cli_rejects_bad_input(argv: list[str], message: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(argv) == 2
    assert message in capsys.readouterr().err


def test_a_nominal_angle_the_tow_no_longer_has_is_said_for_the_laws_that_use_it() -> None:
    """deep_tow's theta0 (62 deg) is its 2000 m line's settled angle; on 4000 m of line (30
    links: 20 are refused as too coarse for the motion, tow_sim.mesh_dynamics) the tow settles
    at 54.1 deg. The laws resting on theta0 say so in ``problems`` (tow batch prints it);
    Rigorous Sheave on the measured angle does not rest on it."""
    from tow_bringup.batch import NOMINAL_OFF

    result = run_batch("deep_tow", ["simplified_sheave", "rigorous_sheave"], 4.0, settle_s=1.0,
                       overrides={"cable.length": 4000.0, "cable.links": 30})
    runs = {r["method"]: r for r in result["runs"]}
    said = [p for p in runs["simplified_sheave"]["problems"] if p.startswith(NOMINAL_OFF)]
    assert len(said) == 1
    assert "= 62 deg is 7.9 deg above this tow's settled top angle 54.1 deg" in said[0]
    assert "compensator.nominal_tow_angle_deg:=54.1" in said[0]
    assert not [p for p in runs["rigorous_sheave"]["problems"] if p.startswith(NOMINAL_OFF)]


@pytest.mark.parametrize("method", ["simplified_waterline", "rigorous_waterline", "simplified_sheave",
                                    "rigorous_sheave"])
def test_which_laws_rest_on_the_nominal_angle(method: str) -> None:
    from tow_bringup.batch import nominal_angle_off
    from tow_compensation.compensator import CompensatorConfig

    base = {"compensator.nominal_tow_angle_deg": 30.0, "sheave.height_above_waterline": 2.0}
    plain = CompensatorConfig.from_params(base, method)
    ref = {**base, "compensator.waterline_reference": "nominal"}
    nominal_ref = CompensatorConfig.from_params(ref, method)
    shift = CompensatorConfig.from_params({**base, "compensator.angle_estimator": "shift"}, method)
    uses = {"simplified_waterline": (True, True, True), "simplified_sheave": (True, True, True),
            "rigorous_waterline": (False, True, False), "rigorous_sheave": (False, False, True)}[method]
    assert (plain.uses_nominal_angle, nominal_ref.uses_nominal_angle, shift.uses_nominal_angle) == uses
    # within the tolerance (1 deg) nothing is said; beyond it, a line when the law uses theta0
    assert nominal_angle_off(shift, 30.9) == []
    assert bool(nominal_angle_off(shift, 31.1)) == shift.uses_nominal_angle


def test_every_shipped_scenario_s_nominal_angle_is_its_settled_tow_s() -> None:
    """No shipped scenario warns about its own theta0 (each comment says 'the settled top angle
    of this tow'): the settled angle of each, against each law's theta0 there."""
    from tow_bringup.batch import nominal_angle_off
    from tow_common.methods import node_for
    from tow_common.scenario import shipped_scenarios
    from tow_compensation.compensator import CompensatorConfig
    from tow_sim.tow_model import TowModel

    for name in shipped_scenarios():
        scenario = load_scenario(name)
        settled = TowModel.from_params(scenario.params("tow_sim")).settle().top_angle_deg
        for method in ("simplified_waterline", "simplified_sheave", "rigorous_sheave"):
            config = CompensatorConfig.from_params(scenario.params(node_for(method)), method)
            assert nominal_angle_off(config, settled) == [], name


def test_nominal_angle_auto_is_the_settled_top_angle_to_the_last_digit() -> None:
    """``compensator.nominal_tow_angle_deg: auto`` on a tow the scenario's theta0 is not for:
    the run equals the one given the settled angle as a number, bit for bit, and says nothing."""
    from tow_bringup.batch import NOMINAL_OFF
    from tow_sim.tow_model import TowModel

    tow = {"cable.length": 4000.0, "cable.links": 30}  # (20 links: too coarse for the motion)
    settled = TowModel.from_params(load_scenario("deep_tow", tow).params("tow_sim")).settle().top_angle_deg
    auto = run_batch("deep_tow", ["simplified_sheave"], 3.0, settle_s=1.0,
                     overrides={**tow, "compensator.nominal_tow_angle_deg": "auto"})["runs"][0]
    given = run_batch("deep_tow", ["simplified_sheave"], 3.0, settle_s=1.0,
                      overrides={**tow, "compensator.nominal_tow_angle_deg": settled})["runs"][0]
    assert auto["ellipse_area_m2"] == given["ellipse_area_m2"]
    assert auto["towfish_pp_z_m"] == given["towfish_pp_z_m"]
    assert not [p for p in auto["problems"] if p.startswith(NOMINAL_OFF)]


def test_launch_preflight_hands_the_nodes_the_settled_angle_for_auto() -> None:
    from tow_bringup.preflight import check_graph
    from tow_sim.tow_model import TowModel

    tow = {"cable.length": 4000.0, "cable.links": 30}  # (20 links: too coarse for the motion)
    scenario = load_scenario("deep_tow", {**tow, "compensator.nominal_tow_angle_deg": "auto"})
    settled = TowModel.from_params(scenario.params("tow_sim")).settle().top_angle_deg
    for live in (False, True):
        found = check_graph(scenario, ["simplified_sheave"], live=live)
        assert found.warnings == []
        assert found.overrides(tow) == {**tow, "compensator.nominal_tow_angle_deg": settled}
    plain = check_graph(load_scenario("deep_tow"), ["simplified_sheave"], live=True)
    assert plain.overrides({}) == {}  # nothing solved or handed on without auto


def test_a_slow_run_reports_progress_by_wall_time(monkeypatch: pytest.MonkeyPatch) -> None:
    """A run whose integrator crawls (a thin line finely meshed: flume_46cm at 400 links takes
    hours per method) reports its progress at least every ``PROGRESS_PERIOD_S`` of wall time, not
    only every 500 steps (5 simulated s, which such a run takes minutes to reach): with the period
    0 every 10 ms step reports, and the results are the same."""
    from tow_bringup import batch
    from tow_bringup.batch import simulate

    scenario = load_scenario("preliminary")
    paced: list[float] = []
    monkeypatch.setattr(batch, "PROGRESS_PERIOD_S", 0.0)
    steady, trace = simulate(scenario, "none", 2.0, progress=paced.append)
    assert len(paced) == 200  # every step but the last
    assert paced == sorted(paced) and paced[0] == 0.0 and paced[-1] == pytest.approx(0.995)
    monkeypatch.setattr(batch, "PROGRESS_PERIOD_S", 1e9)
    every_500: list[float] = []
    steady_b, trace_b = simulate(scenario, "none", 2.0, progress=every_500.append)
    assert every_500 == [0.0]
    assert steady == steady_b and np.array_equal(np.array(trace.body), np.array(trace_b.body))


@pytest.mark.parametrize(("frac", "elapsed", "said"), [
    (0.5, 4.0, ""), (0.0, 60.0, ""), (0.5, 30.0, "  (about 30 s left)"),
    (0.1, 60.0, "  (about 9.0 min left)"), (0.001, 30.0, "  (about 8.3 h left)"),
])
def test_time_left_extrapolates_the_rate_so_far(frac: float, elapsed: float, said: str) -> None:
    """elapsed (1 - frac) / frac wall s, said in s, min or h; nothing for a fast run."""
    from tow_bringup.batch import time_left

    assert time_left(frac, elapsed) == said


def test_a_run_whose_compensator_held_says_so() -> None:
    """A hold keeps the payout where it was, so the run's area is not the law's: the run's
    problems (and stderr) say how often and why. An angle sensor at 0.5 Hz lets the angle go
    stale (compensator.angle_stale_timeout 1 s) for half of every 2 s: Rigorous Sheave holds,
    Simplified Sheave (no angle) does not."""
    from tow_bringup.batch import HELD

    result = run_batch("preliminary", ["simplified_sheave", "rigorous_sheave"], 10.0, settle_s=2.0,
                       overrides={"sensor.angle.rate": 0.5})
    simplified, rigorous = result["runs"]
    assert not [p for p in simplified["problems"] if p.startswith(HELD)]
    said = [p for p in rigorous["problems"] if p.startswith(HELD)]
    assert len(said) == 1 and "\n" not in said[0]
    assert said[0].startswith(f"{HELD} the rigorous_sheave setpoint at ")
    share = float(said[0].split("(")[1].split(" %")[0])
    assert 30.0 < share < 70.0
    assert "/tow/angle" in said[0] and said[0].endswith("the area is not the law's")


def test_a_run_held_at_the_payout_envelope_says_so() -> None:
    """A +-1 cm envelope on the preliminary tow (the law asks about +-3 cm): nearly every
    setpoint is refused and held at the edge, which the run's problems say; a wide envelope
    the law never reaches says nothing."""
    from tow_bringup.batch import HELD

    tight = run_batch("preliminary", ["simplified_sheave"], 6.0, settle_s=1.0,
                      overrides={"winch.payout_min": -0.01, "winch.payout_max": 0.01})["runs"][0]
    [said] = [p for p in tight["problems"] if p.startswith(HELD)]
    assert said.startswith(f"{HELD} the simplified_sheave setpoint at the payout envelope's edge at ")
    assert float(said.split("(")[1].split(" %")[0]) > 50.0
    assert "winch.payout_min, winch.payout_max" in said and said.endswith("the area is not the law's")
    wide = run_batch("preliminary", ["simplified_sheave"], 6.0, settle_s=1.0)["runs"][0]
    assert not [p for p in wide["problems"] if p.startswith(HELD)]


#: 200 m of 6 cm hose of 1050 kg/m^3 and a 30 kg body at 2.5 m/s from the preliminary sheave
#: (2.5 m up) in a calm sea: the line runs nearly level in the water and climbs to the sheave
#: through the air as a catenary of a = H / w_air = 1216 N / 29.1 N/m = 42 m, whose tangent at
#: the sheave is asinh(sinh(x/a)) with a (cosh(x/a) - 1) = 2.5 m: 19.4 deg. The ship does not
#: move: under any motion 20 links of this hose are refused as too coarse for the line's
#: dynamics (its tension steps by 177 % into the last link; tow_sim.mesh_dynamics).
HOSE = {
    "cable.length": 200.0, "cable.diameter": 0.06, "cable.density": 1050.0, "body.mass": 30.0,
    "body.volume": 0.028, "body.diameter": 0.15, "body.length": 1.6, "flow.speed": 2.5,
    "compensator.nominal_tow_angle_deg": "auto", "sim.build_up_time": 10.0,
    "motion.surge.amplitude": 0.0, "motion.heave.amplitude": 0.0,
    "motion.roll.amplitude_deg": 0.0, "motion.pitch.amplitude_deg": 0.0,
}


def test_a_top_angle_that_is_a_chord_of_a_coarse_mesh_says_so() -> None:
    """The hose's first 10 m link spans the air catenary: top angle 13.6 deg against 3.8 deg for
    the second link, and 17.0 / 18.6 deg at 40 / 80 links (the tangent: 19.4 deg). The run's
    problems say it, naming the finer meshes' angles; the preliminary line (0.9 deg between its
    first links) says nothing."""
    from tow_bringup.batch import COARSE_TOP

    hose = run_batch("preliminary", ["none"], 14.0, settle_s=11.0, overrides=HOSE)["runs"][0]
    said = [p for p in hose["problems"] if p.startswith(COARSE_TOP)]
    assert len(said) == 1 and "\n" not in said[0]
    assert "(first 13.6 deg, second 3.8 deg)" in said[0]
    assert "40 links 17.0 deg, 80 links 18.6 deg" in said[0]
    assert said[0].endswith("raise cable.links until it settles")
    plain = run_batch("preliminary", ["none"], 4.0, settle_s=2.0)["runs"][0]
    assert not [p for p in plain["problems"] if p.startswith(COARSE_TOP)]
