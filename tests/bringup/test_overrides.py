"""``-p KEY:=VALUE`` scenario overrides of tow batch and tow launch: typed as YAML, checked like a file."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from tow_bringup import batch, launch
from tow_common.scenario import ScenarioError, load_scenario, parse_overrides, resolve_scenario


def test_values_are_typed_as_yaml() -> None:
    got = parse_overrides([
        "sim.seed:=3", "cable.length:=41.5", "body.buffeting.enabled:=true",
        "sheave.offset:=[-5.0, 0, 2.0]", "winch.model:=ideal", "winch:={kp: 0.01}", "sim.seed:=4",
    ])
    assert got == {"sim.seed": 4, "cable.length": 41.5, "body.buffeting.enabled": True,
                   "sheave.offset": [-5.0, 0, 2.0], "winch.model": "ideal", "winch.kp": 0.01}


@pytest.mark.parametrize(("item", "message"), [
    ("winch.payout_maxx:=1", "-p: winch.payout_maxx: unknown scenario key; did you mean winch.payout_max?"),
    ("cable.length", "-p: expected KEY:=VALUE, got 'cable.length'"),
    (":=3", "-p: expected KEY:=VALUE"),
    ("cable.length:=", "-p: cable.length: empty value"),
    ("cable.length:=[1, 2", "-p: cable.length: value '[1, 2' is not valid YAML"),
])
def test_bad_overrides_are_refused_with_one_line(item: str, message: str) -> None:
    with pytest.raises(ScenarioError) as err:
        parse_overrides([item])
    assert str(err.value).startswith(message)


def test_load_scenario_checks_and_applies_overrides_in_every_section() -> None:
    with pytest.raises(ScenarioError, match=r"did you mean cable\.length"):
        load_scenario("preliminary", {"cable.lenght": 30.0})
    s = load_scenario("preliminary", {"cable.length": 30.0, "compensator.nominal_tow_angle_deg": 25})
    assert s.params("tow_sim")["cable.length"] == 30.0
    assert s.params("rigorous_sheave")["compensator.nominal_tow_angle_deg"] == 25


def test_batch_override_equals_the_edited_file(tmp_path: Path) -> None:
    tree = yaml.safe_load(resolve_scenario("preliminary").read_text())
    tree["/**"]["ros__parameters"]["sheave"]["height_above_waterline"] = 1.5
    tree["/**"]["ros__parameters"]["cable"]["length"] = 35.0
    edited = tmp_path / "preliminary.yaml"
    edited.write_text(yaml.safe_dump(tree))
    by_file = batch.run_batch(str(edited), ["simplified_waterline"], 6.0, settle_s=2.0)
    by_p = batch.run_batch("preliminary", ["simplified_waterline"], 6.0, settle_s=2.0,
                           overrides=parse_overrides(["sheave.height_above_waterline:=1.5",
                                                      "cable.length:=35"]))
    plain = batch.run_batch("preliminary", ["simplified_waterline"], 6.0, settle_s=2.0)
    strip = [{k: v for k, v in r.items() if k != "wall_s"} for r in by_p["runs"]]
    assert strip == [{k: v for k, v in r.items() if k != "wall_s"} for r in by_file["runs"]]
    assert by_p["runs"][0]["ellipse_area_m2"] != plain["runs"][0]["ellipse_area_m2"]


def test_batch_cli_refuses_an_unknown_key(capsys: pytest.CaptureFixture[str]) -> None:
    assert batch.main(["preliminary", "--duration", "2", "-p", "winch.payout_maxx:=1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["tow batch: -p: winch.payout_maxx: unknown scenario key; did you mean winch.payout_max?"]


def test_a_refused_value_names_the_file_or_the_override_it_came_from(
        capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    """A bad value reads ``SOURCE: KEY: what`` as an unknown key does: the scenario file that holds
    it (a user with several files sees which to edit), or ``-p`` when an override set it."""
    tree = yaml.safe_load(resolve_scenario("preliminary").read_text())
    tree["/**"]["ros__parameters"]["cable"]["links"] = 0
    bad = tmp_path / "my_tow.yaml"
    bad.write_text(yaml.safe_dump(tree))
    assert batch.main([str(bad), "--method", "none", "--duration", "2", "--settle", "1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"tow batch: {bad}: cable.links: must be a positive link count, got 0"]
    assert batch.main(["preliminary", "--method", "none", "--duration", "2", "--settle", "1",
                       "-p", "cable.diameter:=0"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["tow batch: -p: cable.diameter: must be positive, got 0.0"]


def test_launch_refuses_an_unknown_key_before_starting_anything(capsys: pytest.CaptureFixture[str],
                                                                tmp_path: Path) -> None:
    code = launch.main(["preliminary", "--duration", "2", "--record", str(tmp_path / "r"),
                        "-p", "flow.sped:=2"])
    assert code == 1
    assert "-p: flow.sped: unknown scenario key; did you mean flow.speed?" in capsys.readouterr().err
    assert not (tmp_path / "r").exists() and not (tmp_path / "r_logs").exists()


def test_launch_passes_overrides_to_every_node() -> None:
    overrides = parse_overrides(["cable.length:=35", "winch.model:=ideal", "sheave.offset:=[-5, 0, 2.5]"])
    scenario = load_scenario("preliminary", overrides)
    specs, sim = launch.graph_specs(scenario, "rigorous_sheave", 5.0, None, live=False)
    assert sim is not None
    for spec in [*specs, sim]:
        argv = launch._child_argv(spec, scenario, overrides)
        assert argv[:3] == [sys.executable, "-m", "tow_bringup.cli"]
        pairs = [argv[i + 1] for i, a in enumerate(argv) if a == "-p"]
        assert {"cable.length:=35", 'winch.model:="ideal"', "sheave.offset:=[-5, 0, 2.5]"} <= set(pairs)
    # the duration of --duration wins over a -p sim.duration (it comes last)
    sim_argv = launch._node_argv(sim, scenario, {"sim.duration": 99})
    assert sim_argv[-1] == "sim.duration:=5"


@pytest.mark.ros
def test_launch_override_reaches_the_graph(tmp_path: Path) -> None:
    """The steady tow tow_sim reports under `tow launch -p` is the `tow batch -p` one."""
    record = tmp_path / "r"
    cli = [sys.executable, "-m", "tow_bringup.cli"]
    subprocess.run([*cli, "launch", "preliminary", "--method", "none", "--duration", "2", "--record",
                    str(record), "-p", "cable.length:=35", "-p", "winch.model:=ideal"],
                   check=True, capture_output=True, text=True, timeout=240)
    report = subprocess.run([*cli, "report", str(record), "--json", "--settle", "1"], check=True,
                            capture_output=True, text=True, timeout=120)
    steady = json.loads(report.stdout)["runs"][0]["steady"]
    by_batch = batch.run_batch("preliminary", ["none"], 2.0, settle_s=1.0,
                               overrides={"cable.length": 35})["runs"][0]["steady"]
    assert steady["trail_m"] == pytest.approx(by_batch["trail_m"], abs=1e-5)
    assert steady["trail_m"] < 25.0  # the shipped 40 m line trails 27.2 m


def test_launch_labels_the_recording_with_the_build_up(tmp_path: Path) -> None:
    """The report of a `tow launch --record` run excludes the faded-in start as `tow batch` does:
    the recorder labels the recording with sim.build_up_time (tests/analysis/test_metric_total)."""
    faded = load_scenario("preliminary", {"sim.build_up_time": 12.0})
    specs, _ = launch.graph_specs(faded, "none", 30.0, tmp_path / "r", live=False)
    recorder = next(s for s in specs if s.name == "recorder")
    assert ("build_up_s", "12.0") in recorder.params
    plain, _ = launch.graph_specs(load_scenario("preliminary"), "none", 30.0, tmp_path / "r", live=False)
    assert not any(k == "build_up_s" for k, _ in next(s for s in plain if s.name == "recorder").params)
