"""The shipped ``deep_tow`` scenario: 1500 m of armoured cable, a 2 t body at 1.5 knots.

References: static equilibrium at every node (a conservation check independent of the solver's
iteration), mesh convergence of the steady tow, and MoorDyn (docs/simulator.md, "Deep tow":
MoorDyn 2.7.2 settled the same tow within 0.1 % of depth, trail and tension; its 4600 s settle
takes minutes, so it is recorded there with the script that reproduces it, not run here).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from equilibrium import equilibrium_residual

from tow_bringup.batch import run_batch
from tow_common.scenario import load_scenario
from tow_sim.tow_model import TowModel


def _model(links: int) -> TowModel:
    p = load_scenario("deep_tow").all_params()
    p["cable.links"] = links
    return TowModel.from_params(p)


def test_deep_tow_settles_in_equilibrium_and_its_steady_tow_is_mesh_converged() -> None:
    steady = {}
    for links in (10, 20, 40):
        model = _model(links)
        assert equilibrium_residual(model) < 1e-8
        assert model.cable_out == pytest.approx(1500.0, rel=1e-12)
        steady[links] = model.steady
    ref = steady[40]
    for links in (10, 20):
        s = steady[links]
        assert s.depth_m == pytest.approx(ref.depth_m, rel=0.01)
        assert s.trail_m == pytest.approx(ref.trail_m, rel=0.01)
        assert s.top_tension_n == pytest.approx(ref.top_tension_n, rel=0.01)
    # the scale it claims: a line hanging steeply to about 1.4 km, some 20 kN at the sheave, and
    # the top angle the scenario's nominal tow angle states
    s = steady[20]
    assert 1300.0 < s.depth_m < 1500.0 and 15e3 < s.top_tension_n < 30e3
    nominal = load_scenario("deep_tow").all_params()["compensator.nominal_tow_angle_deg"]
    assert s.top_angle_deg == pytest.approx(nominal, abs=0.1)


def test_deep_tow_runs_and_the_sheave_law_removes_most_of_the_motion() -> None:
    # 40 simulated s (10 s settle): finite output, no problems, and the Simplified Sheave law
    # removes more than 99 % of the uncompensated area (seen: 99.9 % over 200 s)
    result = run_batch("deep_tow", ["none", "simplified_sheave"], 40.0)
    runs = {r["method"]: r for r in result["runs"]}
    for r in runs.values():
        assert r["problems"] == [] and math.isfinite(r["ellipse_area_m2"])
        assert r["samples"] > 2000
    assert runs["none"]["ellipse_area_m2"] > 0.3  # metres of heave reach the body
    assert runs["simplified_sheave"]["ellipse_area_m2"] < 0.01 * runs["none"]["ellipse_area_m2"]
    assert np.isfinite(runs["simplified_sheave"]["payout_pp_m"])
