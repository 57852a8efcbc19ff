"""A tow the simulated winch cannot hold is refused before the run, in one line, by tow batch and
tow launch: a scenario without winch keys on a 40 m steel line gets the flume's Table 3 motor,
whose stall pull (0.14 N) is far below the settled tension (956 N)."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from tow_bringup.batch import check_drum_line_coupling
from tow_common.scenario import ScenarioError, load_scenario
from tow_compensation.winch import Winch
from tow_sim.tow_model import TowModel

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture
def no_winch(tmp_path: Path) -> Path:
    tree = yaml.safe_load((REPO / "src/tow_common/scenarios/preliminary.yaml").read_text())
    for section in tree.values():
        section.get("ros__parameters", {}).pop("winch", None)
    path = tmp_path / "preliminary_no_winch.yaml"
    path.write_text(yaml.safe_dump(tree))
    return path


def test_stall_pull_is_the_motor_torque_at_the_current_limit_through_the_drum():
    winch = Winch.from_params(load_scenario("flume_46cm").params("winch_driver"))
    m, cfg = winch.motor, winch.config
    current = min(m.supply_voltage / m.resistance, cfg.current_max)
    assert winch.max_line_pull == pytest.approx(m.torque_constant * current * m.gear_ratio / m.drum_radius)
    assert Winch.from_params({"winch.model": "ideal"}).max_line_pull == math.inf
    with pytest.raises(ScenarioError, match=r"stall pull 0\.28 N < settled tension 955\.9 N"):
        winch.check_holds(955.9)
    winch.check_holds(0.12)  # the flume tow's own tension
    # a supply too low for the current limit: the stall current is the supply's, and named so
    weak = Winch.from_params({**load_scenario("flume_46cm").params("winch_driver"),
                              "winch.supply_voltage": 3.0})
    with pytest.raises(ScenarioError,
                       match=r"winch\.supply_voltage / winch\.resistance = 3 V / 5 ohm = 0\.6 A"):
        weak.check_holds(0.12)


@pytest.mark.parametrize("command", ["batch", "launch"])
def test_a_winch_that_cannot_hold_the_line_is_refused_in_one_line(command: str, no_winch: Path,
                                                                  ros_domain: int) -> None:
    run = subprocess.run([sys.executable, "-m", "tow_bringup.cli", command, str(no_winch),
                          "--method", "none", "--duration", "30"],
                         capture_output=True, text=True, timeout=120)
    assert run.returncode != 0
    assert "Traceback" not in run.stderr
    last = run.stderr.strip().splitlines()[-1]
    assert "winch.model" in last and "stall pull" in last and "settled tension 955.9 N" in last, last
    assert "graph up" not in run.stderr  # no node was started


def test_reflected_mass_and_speed_limit_of_each_winch_model():
    drive = Winch.from_params(load_scenario("preliminary_winch").params("winch_driver"))
    assert (drive.reflected_mass, drive.speed_limit) == (600.0, 3.7)  # the scenario's drive keys
    motor = Winch.from_params(load_scenario("flume_46cm").params("winch_driver"))
    m = motor.motor
    # J (motor side) over (r / G)^2; the no-load speed V / Ke at the motor, r / G at the drum
    assert motor.reflected_mass == pytest.approx(m.inertia * (m.gear_ratio / m.drum_radius) ** 2)
    assert motor.speed_limit == pytest.approx(m.supply_voltage / m.back_emf_constant
                                              * m.drum_radius / m.gear_ratio)
    ideal = Winch.from_params({"winch.model": "ideal"})
    assert ideal.reflected_mass == math.inf and ideal.speed_limit == math.inf


def _batch(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "tow_bringup.cli", "batch", "preliminary_winch",
                           "--method", "none", "--duration", "4", "--settle", "1", *args],
                          capture_output=True, text=True, timeout=120)


def _one_line(done: subprocess.CompletedProcess) -> str:
    assert done.returncode == 2
    assert "Traceback" not in done.stderr
    lines = [line for line in done.stderr.splitlines() if line.startswith("tow")]  # (not progress)
    assert len(lines) == 1, done.stderr
    return lines[0]


def test_a_drive_too_light_for_its_line_is_refused_before_the_run():
    """A 1500 m line on the 600 kg drive of preliminary_winch: the line's inertia is 2.6x the
    drum's, where the one-step drum-line coupling of the simulator oscillates (docs/simulator.md,
    "Known limits"). Refused before the run, naming the key and a mass that is accepted. (487
    links: fewer are refused first, as too coarse for the motion: 20 links of 75 m by their
    tension step, the 191 that step passes by their wave lag, tow_sim.mesh_dynamics.)"""
    line = _one_line(_batch("-p", "cable.length:=1500", "-p", "cable.links:=487"))
    assert "preliminary_winch.yaml: winch.drive.mass: the line's inertia along the payout" in line, line
    assert "2.58x the drive's reflected 600 kg" in line and "winch.model: ideal" in line, line
    assert "simulation blew up" not in line
    mass = float(line.split("winch.drive.mass >= ")[1].split()[0])
    scale = mass / 600.0
    scenario = load_scenario("preliminary_winch", {
        "cable.length": 1500.0, "cable.links": 487, "winch.drive.mass": mass,
        "winch.drive.line_pull_max": 9200.0 * 3 * scale,
        "winch.drive.power_max": 12700.0 * 3 * scale})
    model = TowModel.from_params(scenario.params("tow_sim"))
    model.settle()
    check_drum_line_coupling(Winch.from_params(scenario.params("winch_driver")), model.line_inertia)
    # the same line on the ideal winch (the drum holds whatever the line does) runs
    ok = _batch("-p", "cable.length:=1500", "-p", "cable.links:=487", "-p", "winch.model:=ideal")
    assert ok.returncode == 0, ok.stderr[-500:]


#: The blow-up below needs the 40 m links of 800 m on 20 links, which the run now refuses as too
#: coarse for the motion (tow_sim.mesh_dynamics: the tension steps by 52 % into the last link); at
#: the 209 links that check asks (101 before its wave-lag clause), the same line on the same drive
#: runs. The blow-up line's wording
#: is what these two tests hold, so they run that mesh with the check switched off
#: (``sim.mesh_check: false``, whose warning line they leave aside).
COARSE_800 = ["-p", "cable.length:=800", "-p", "winch.drive.mass:=1200"]
UNCHECKED_800 = [*COARSE_800, "-p", "sim.mesh_check:=false"]


def _batch_here(capsys: pytest.CaptureFixture[str], *args: str) -> list[str]:
    """``tow batch preliminary_winch`` in this process: exit 2 and its ``tow`` lines on stderr."""
    from tow_bringup.batch import main

    assert main(["preliminary_winch", "--duration", "4", "--settle", "1", *args]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    lines = [line.lstrip("\r") for line in err.splitlines()]
    return [line for line in lines if line.startswith("tow") and not line.startswith("tow batch: warning:")]


def test_a_line_that_drives_the_drum_past_its_speed_says_so_in_the_blow_up_line(
        capsys: pytest.CaptureFixture[str]) -> None:
    """800 m on a 1200 kg drive (inertia ratio 0.77, accepted) on 20 links: the start's jolt
    drives the one-step coupling into oscillation. The run fails in one line that names the cause
    and the ways out."""
    lines = _batch_here(capsys, "--method", "none", *UNCHECKED_800)
    assert len(lines) == 1, lines
    line = lines[0]
    assert "simulation blew up" in line
    assert "the line drove the drum out at" in line
    assert "past the winch's 3.7 m/s" in line
    assert "winch.model: ideal" in line and "sim.build_up_time" in line


def test_a_blow_up_in_a_batch_of_methods_names_the_method_and_those_not_run(
        capsys: pytest.CaptureFixture[str]) -> None:
    """With several methods, the one-line blow-up says which method blew up, which finished
    before it and which were not run (the table is not printed): the 800 m line on the 1200 kg
    drive above, ``none`` first."""
    lines = _batch_here(capsys, "--method", "none,rigorous_sheave", *UNCHECKED_800)
    assert len(lines) == 1, lines
    assert lines[0].startswith("tow batch: none: simulation blew up at t=")
    assert lines[0].endswith("(methods finished before it: -; not run: rigorous_sheave)")


def test_the_800_m_line_on_the_links_the_mesh_check_asks_is_refused_then_runs() -> None:
    """What the two tests above bypass: 20 links refused naming 209, and 209 run to the end
    (the drum stays within its speed: an undersized-drive warning, no blow-up)."""
    line = _one_line(_batch(*COARSE_800))
    assert "cable.links: 20: links of 40 m are too long for the line's dynamics" in line, line
    assert line.endswith("cable.links: 209 passes"), line
    done = _batch(*COARSE_800, "-p", "cable.links:=209")
    assert done.returncode == 0 and "simulation blew up" not in done.stderr, done.stderr[-500:]


#: Line pull and power far above any demand, as in scripts/drum_line_study.py (which measured the
#: cases below): the drum-line threshold is about the coupling, not the drive's limits.
NO_LIMIT = ["-p", "winch.drive.line_pull_max:=1.0e7", "-p", "winch.drive.power_max:=1.0e9"]


def _ratio(**keys: float | bool) -> float:
    """The inertia ratio (line over drum) of preliminary_winch with ``keys`` overridden."""
    scenario = load_scenario("preliminary_winch", keys)
    model = TowModel.from_params(scenario.params("tow_sim"))
    return model.line_inertia / Winch.from_params(scenario.params("winch_driver")).reflected_mass


def test_the_drum_line_threshold_refuses_a_measured_wrong_case_above_it() -> None:
    """1500 m on a 1200 kg drive: inertia ratio 1.29, just above DRUM_LINE_RATIO_MAX = 1.2.
    Measured at 382 links (docs/simulator.md, "Known limits"), its top tension chatters at 50 Hz
    by 61 % of the mean tension (11 % at ratio 0.52 on the same line) and the mean rises 4 %:
    refused before the run. (Here on 487 links, the count the mesh check asks since its wave-lag
    clause refuses 382; the ratio does not depend on the mesh.)"""
    assert _ratio(**{"cable.length": 1500.0, "winch.drive.mass": 1200.0,
                     "cable.links": 487}) == pytest.approx(1.29, abs=0.005)
    line = _one_line(_batch("-p", "cable.length:=1500", "-p", "winch.drive.mass:=1200",
                            "-p", "cable.links:=487", *NO_LIMIT))
    assert "winch.drive.mass: the line's inertia along the payout" in line, line
    assert "1.29x the drive's reflected 1200 kg" in line and "from 1.2x" in line, line


@pytest.mark.parametrize(("length", "mass", "links", "ratio"), [
    (300.0, 600.0, 76, 0.81),   # the shipped drive: refused by the 0.8 set on 20-link meshes
    (800.0, 800.0, 202, 1.16),  # the largest measured ratio below 1.2
])
def test_the_drum_line_threshold_runs_a_measured_right_case_below_it(
        length: float, mass: float, links: int, ratio: float) -> None:
    """Measured right (docs/simulator.md, "Known limits"): 300 m on the shipped 600 kg drive
    (ratio 0.81; Simplified Sheave 0.83x the ideal winch's area, as 0.92-0.97x at 0.3-1.0 on
    250 m) and 800 m on 800 kg (1.16; chatter 22 % of the tension, areas on the trend of that
    line from 0.31), at twice the links the tension-step check asked. They run, unrefused by the
    drum-line check, to the end (the 800 m on its measured 202 links with ``sim.mesh_check:
    false``: the mesh check's wave-lag clause asks 209 there)."""
    unchecked = ["-p", "sim.mesh_check:=false"] if length == 800.0 else []
    assert _ratio(**{"cable.length": length, "winch.drive.mass": mass, "cable.links": links,
                     "sim.mesh_check": not unchecked}) == pytest.approx(ratio, abs=0.005)
    done = _batch("-p", f"cable.length:={length:g}", "-p", f"winch.drive.mass:={mass:g}",
                  "-p", f"cable.links:={links}", *NO_LIMIT, *unchecked)
    assert done.returncode == 0, done.stderr[-500:]
    assert "simulation blew up" not in done.stderr and "winch.drive.mass" not in done.stderr


def test_at_another_lockstep_step_the_drum_line_threshold_is_lower() -> None:
    """The drum-line exchange's edge depends on sim.step_period: 800 m on a 1200 kg drive (ratio
    0.77, measured on 202 links) is right at the measured 0.01 s (runs; test above for 1.16) but
    wrong at 0.005 s (chatter 62 % of the tension, the mean +4 %): refused there, naming the
    step; 800 m on 2000 kg (0.46, measured right at 0.005 s) runs. (On 209 links, the count the
    mesh check asks; the ratio does not depend on the mesh.)"""
    step = ["-p", "sim.step_period:=0.005", "-p", "cable.links:=209", *NO_LIMIT]
    line = _one_line(_batch("-p", "cable.length:=800", "-p", "winch.drive.mass:=1200", *step))
    assert "0.77x the drive's reflected 1200 kg" in line, line
    assert "from 0.5x at sim.step_period 0.005 s" in line, line
    assert "sim.step_period: 0.01 (where 1.2x is accepted)" in line, line
    for mass in ("1200", "2000"):  # the first at the measured step, the second at 0.005 s
        args = [*step[2:]] if mass == "1200" else step
        done = _batch("-p", "cable.length:=800", "-p", f"winch.drive.mass:={mass}", *args)
        assert done.returncode == 0, done.stderr[-500:]
        assert "winch.drive.mass" not in done.stderr


def test_the_launch_preflight_refuses_the_drive_at_the_step_the_graph_runs() -> None:
    """``tow launch``'s preflight reads sim.step_period as ``tow batch`` does: the 0.77 case above
    passes at 0.01 s and is refused at 0.005 s, before any node starts."""
    from tow_bringup.preflight import check_graph

    keys = {"cable.length": 800.0, "winch.drive.mass": 1200.0, "cable.links": 209,
            "winch.drive.line_pull_max": 1.0e7, "winch.drive.power_max": 1.0e9}
    check_graph(load_scenario("preliminary_winch", keys), ["none"], live=False, duration=4.0)
    with pytest.raises(ScenarioError) as err:
        check_graph(load_scenario("preliminary_winch", {**keys, "sim.step_period": 0.005}),
                    ["none"], live=False, duration=4.0)
    assert err.value.key == "winch.drive.mass"
    assert "from 0.5x at sim.step_period 0.005 s" in str(err.value)
