"""A mesh too coarse for the motion is refused before the run, in one line, on every path a user
runs a tow by: ``tow batch`` (from ``-p`` or from the scenario file), ``tow launch``'s preflight
and a ``tow sweep`` cell (tow_sim.mesh_dynamics; docs/simulator.md, "Mesh convergence of the
dynamics")."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from tow_bringup.batch import main as batch_main
from tow_bringup.preflight import check_graph
from tow_bringup.sweep import run_cell
from tow_common.scenario import ScenarioError, load_scenario, shipped_scenarios

REPO = Path(__file__).resolve().parents[2]
SRC = REPO / "src"
#: What deep_tow at 5 links is refused with after the key (tow_sim.mesh_dynamics.coarse_for_motion).
DEEP_TOW_5 = ("cable.links: 5: links of 300 m are too long for the line's dynamics under the ship "
              "motion: its settled tension steps by 19 % from link 4 to link 5 (13834 to 11628 N)")


def test_tow_batch_refuses_deep_tow_at_5_links_from_p_in_one_line() -> None:
    """As a user runs it: no warning before it, no traceback, exit 2, nothing run."""
    done = subprocess.run(
        [sys.executable, "-m", "tow_bringup.cli", "batch", "deep_tow", "--duration", "60",
         "-p", "cable.links:=5"],
        capture_output=True, text=True, timeout=300, cwd=REPO, env={**os.environ, "PYTHONPATH": str(SRC)})
    assert done.returncode == 2, done.stderr
    assert done.stdout == ""
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1, done.stderr
    assert lines[0].startswith(f"tow batch: -p: {DEEP_TOW_5}")
    assert lines[0].endswith("; cable.links: 10 passes")


def test_tow_batch_names_the_scenario_file_the_coarse_mesh_came_from(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    text = (SRC / "tow_common" / "scenarios" / "deep_tow.yaml").read_text()
    assert "      links: 20\n" in text
    path = tmp_path / "my_deep_tow.yaml"
    path.write_text(text.replace("      links: 20\n", "      links: 5\n"))
    rc = batch_main([str(path), "--method", "none", "--duration", "60"])
    lines = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(lines) == 1, lines
    assert lines[0].startswith(f"tow batch: {path}: {DEEP_TOW_5}")


def test_tow_launch_refuses_it_in_one_line_before_any_node_starts(ros_domain: int,
                                                                  tmp_path: Path) -> None:
    done = subprocess.run(
        [sys.executable, "-m", "tow_bringup.cli", "launch", "deep_tow", "--method", "none",
         "--duration", "2", "-p", "cable.links:=5", "--record", str(tmp_path / "r")],
        capture_output=True, text=True, timeout=120, cwd=REPO,
        env={**os.environ, "PYTHONPATH": str(SRC)})
    assert done.returncode == 1, done.stderr
    lines = [line for line in done.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith(f"tow launch: -p: {DEEP_TOW_5}"), done.stderr
    assert not (tmp_path / "r").exists()  # nothing started, nothing recorded


def test_the_launch_preflight_refuses_it_before_any_node_starts() -> None:
    scenario = load_scenario("deep_tow", {"cable.links": 5})
    with pytest.raises(ScenarioError) as err:
        check_graph(scenario, ["none", "rigorous_sheave"], live=False, duration=60.0)
    assert err.value.key == "cable.links"
    assert str(err.value).startswith(DEEP_TOW_5)


def test_a_sweep_cell_records_it_as_its_one_line_error() -> None:
    cell = run_cell("deep_tow", {"cable.links": 5}, "none", 60.0, None, 0.95)
    assert cell["status"] == "failed" and cell["run"] is None
    assert cell["error"].startswith(DEEP_TOW_5) and "\n" not in cell["error"]


@pytest.mark.parametrize("name", shipped_scenarios())
def test_every_shipped_scenario_passes_the_launch_preflight(name: str) -> None:
    check_graph(load_scenario(name), ["none"], live=False, duration=60.0)


def test_mesh_check_false_runs_the_coarse_tow_with_the_refusal_as_a_warning() -> None:
    from tow_bringup.batch import run_batch
    from tow_bringup.preflight import check_graph
    from tow_common.scenario import ScenarioError, load_scenario

    coarse = {"cable.links": 5}
    with pytest.raises(ScenarioError, match=r"sim\.mesh_check: false"):
        run_batch("deep_tow", ["none"], 10.0, overrides=coarse)
    result = run_batch("deep_tow", ["none"], 10.0, overrides={**coarse, "sim.mesh_check": False})
    problems = result["runs"][0]["problems"]
    assert any(p.startswith("cable.links: 5: links of 300 m") and "run anyway" in p for p in problems)
    scenario = load_scenario("deep_tow").with_overrides({**coarse, "sim.mesh_check": False})
    warnings = check_graph(scenario, ["none"], live=False).warnings
    assert any(w.startswith("tow_sim: cable.links: 5") for w in warnings)
