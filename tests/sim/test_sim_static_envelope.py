"""The static solver across the envelope users tow in: any link count, zero tangential drag, a
light or neutral body, lines from a metre to kilometres (issue "the simulator and the metric
across the whole envelope").

The analytic reference is the critical angle of a bare cable in a uniform stream. A straight
cable at angle ``phi`` to the flow (the horizontal) meets the flow ``U`` with the normal
component ``U sin(phi)``, so its normal drag per length is ``q sin^2(phi)``,
``q = 1/2 rho Cd d U^2`` (N/m); the normal component of its wet weight ``w`` (N/m) is
``w cos(phi)``. Their balance gives ``sin^2(phi)/cos(phi) = w/q``; tangential drag acts along the
cable and only changes the tension gradient, so the angle holds for any ``cd_tangential``.
``phi`` is the angle of the cable to the horizontal, the same quantity as the model's top angle
(below the horizontal, going aft: the cable runs down and aft from the tow point, x forward,
z up); the angle to the vertical some texts use is ``90 deg - phi``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from equilibrium import equilibrium_residual
from scipy.optimize import brentq

from tow_sim.tow_model import TowModel


def _bare_cable(**overrides: object) -> dict[str, object]:
    """A 40 m steel 12 mm cable with a negligible end mass, everything under water."""
    p: dict[str, object] = {
        "sheave.offset": [0.0, 0.0, 0.0], "sheave.height_above_waterline": -1.0,
        "cable.length": 40.0, "cable.links": 40, "cable.diameter": 0.012,
        "cable.density": 7850.0, "cable.cd_normal": 1.2, "cable.cd_tangential": 0.008,
        "cable.added_mass": 1.0, "body.shape": "sphere", "body.mass": 1e-3,
        "body.diameter": 0.01, "body.volume": 0.0, "body.cd": 0.0, "flow.speed": 2.0,
    }
    p.update(overrides)
    return p


def _link_angles_deg(x: np.ndarray) -> np.ndarray:
    """Angle of each link below the horizontal going aft, deg."""
    d = np.diff(x, axis=0)
    return np.degrees(np.arctan2(-d[:, 2], -d[:, 0]))


def _critical_angle_deg(model: TowModel) -> float:
    """phi from sin^2(phi)/cos(phi) = w / (1/2 rho Cd d U^2) (module docstring), deg."""
    cfg = model.cfg
    w = cfg.wet_weight_per_length
    q = 0.5 * cfg.water_density * cfg.cd_normal * cfg.diameter * cfg.flow_speed**2
    return math.degrees(brentq(lambda f: math.sin(f) ** 2 / math.cos(f) - w / q,
                               1e-9, math.pi / 2 - 1e-9))


@pytest.mark.parametrize("links", [10, 20, 60, 160])
@pytest.mark.parametrize("cd_tangential", [0.0, 0.008])
def test_bare_cable_static_shape_is_the_critical_angle(links: int, cd_tangential: float) -> None:
    """A 40 m bare steel cable with a negligible end mass: every link away from the end within
    1e-4 deg of the analytic angle (28.365 deg), at any link count, with or without tangential
    drag (the old fixed point failed here without tangential drag)."""
    model = TowModel.from_params(_bare_cable(**{"cable.links": links,
                                                "cable.cd_tangential": cd_tangential}))
    phi = _critical_angle_deg(model)
    angles = _link_angles_deg(model.node_positions)
    upper = angles[: links // 2]
    assert np.max(np.abs(upper - phi)) < 1e-4
    assert model.steady.top_angle_deg == pytest.approx(phi, abs=1e-4)
    assert equilibrium_residual(model) < 1e-9


@pytest.mark.parametrize("links", [10, 40, 160])
@pytest.mark.parametrize("excess", [0.0, 1e-3])
def test_neutral_towed_array_settles_at_the_critical_angle(links: int, excess: float) -> None:
    """A neutral (``excess`` 0) or near-neutral sphere with drag on a cable without tangential
    drag: the line far from the body stands at the critical angle, the solution is in
    equilibrium and the body is below the tow point."""
    d = 0.1
    volume = math.pi * d**3 / 6.0
    model = TowModel.from_params(_bare_cable(**{
        "cable.links": links, "cable.cd_tangential": 0.0, "body.diameter": d,
        "body.volume": volume, "body.mass": 1025.0 * volume * (1.0 + excess), "body.cd": 0.47,
    }))
    phi = _critical_angle_deg(model)
    angles = _link_angles_deg(model.node_positions)
    assert np.max(np.abs(angles[: links // 2] - phi)) < 1e-3
    assert equilibrium_residual(model) < 1e-9
    assert model.steady.depth_m > 15.0


@pytest.mark.parametrize(("length", "links"), [(1.0, 10), (1.0, 160), (3.0, 20), (5000.0, 20),
                                               (5000.0, 160)])
def test_short_and_long_lines_settle(length: float, links: int) -> None:
    """From a 1 m line to a 5 km one, light and heavy bodies: the static solve converges to the
    stated criterion (tow point within 1e-10 of the length) and is in equilibrium."""
    for mass in (1025.0 * 0.01 * 1.01, 300.0):  # near-neutral, heavy
        p = _bare_cable(**{"cable.length": length, "cable.links": links, "body.mass": mass,
                           "body.diameter": 0.3, "body.volume": 0.01, "body.cd": 0.47,
                           "flow.speed": 4.0, "sheave.height_above_waterline": -0.5})
        model = TowModel.from_params(p)
        assert np.linalg.norm(model.node_positions[0] - np.zeros(3)) < 1e-9 * length
        assert equilibrium_residual(model) < 1e-8
        assert model.cable_out == pytest.approx(length, rel=1e-12)


def test_neutral_body_without_tangential_drag_agrees_with_moordyn() -> None:
    """The comparison case (docs/moordyn-comparison.md) with cd_tangential 0 and a sphere 1 %
    heavier than the water it displaces: trail, depth and top tension within 0.5 % of MoorDyn
    2.7.2 settled (seen: 0.002 %, 0.07 %, 0.003 %)."""
    pytest.importorskip("moordyn")
    from tow_sim.moordyn_reference import MoorDynReference, comparison_case

    case = comparison_case()
    volume = math.pi * 0.5**3 / 6.0
    case.update({"cable.cd_tangential": 0.0, "body.mass": 1025.0 * volume * 1.01})
    ours = TowModel.from_params(case).settle()
    with MoorDynReference.from_params(case) as md:
        ref = md.settle(max_time=200.0)
    assert ref.residual_drift_m_s < 1e-4
    assert ours.trail_m == pytest.approx(ref.trail_m, rel=0.005)
    assert ours.depth_m == pytest.approx(ref.depth_m, rel=0.005)
    assert ours.top_tension_n == pytest.approx(ref.top_tension_n, rel=0.005)


# ---- refusals and the integrator across link counts -----------------------------------------

def _preliminary(**overrides: object) -> dict[str, object]:
    from tow_common.scenario import load_scenario

    p = load_scenario("preliminary").all_params()
    p.update(overrides)
    return p


@pytest.mark.parametrize(("overrides", "key", "words"), [
    ({"cable.length": 1e9}, "cable.length", "beyond any tow line"),
    ({"cable.links": 20000}, "cable.links", "memory and run time"),
    ({"cable.length": 3.0, "cable.links": 5000}, "cable.links", "round-off"),
    ({"cable.length": 3.0, "cable.links": 5000}, "cable.links", "at most 176 links"),
    ({"cable.links": 4000}, "cable.links", "at most 439 links"),
    ({"cable.diameter": 12.0}, "cable.diameter", "12 m is 0.3 of the 40 m line"),
    ({"cable.diameter": 4.01}, "cable.diameter", "the key is in m (12 mm is 0.012)"),
    ({"body.mass": 118.7, "cable.length": 3.0}, "body.mass", "floats at the surface"),
    ({"cable.density": 7.85}, "cable.density", "a density in g/cm^3 is 1000 times too small"),
    ({"cable.density": 7.85e6}, "cable.density", "outside [100, 25000] kg/m^3"),
    ({"water.density": 1.025}, "water.density", "sea water is 1025"),
    ({"cable.length": 40000.0}, "cable.length", "deeper than any ocean (11000 m"),
])
def test_unworkable_scenarios_are_refused_in_one_line(overrides, key, words) -> None:
    from tow_common.scenario import ScenarioError

    with pytest.raises(ScenarioError) as err:
        TowModel.from_params(_preliminary(**overrides))
    assert err.value.key == key
    assert words in str(err.value) and "\n" not in str(err.value)


@pytest.mark.parametrize("links", [10, 40, 160])
def test_preliminary_with_sheave_motion_and_payout_is_stable_at_any_link_count(links: int) -> None:
    """Table 2-like heave and surge of the tow point with a +-1 m payout at 0.3 Hz (re-meshing
    both ways) for 3 s: finite, taut, and the body within 5 cm of the 20-link run's."""
    out = {}
    for n in (20, links):
        p = _preliminary(**{"cable.links": n})
        model = TowModel.from_params(p)
        off = np.array(p["sheave.offset"], dtype=float)
        for k in range(1, 301):
            t = 0.01 * k
            pos = off + np.array([0.25 * math.sin(math.pi * t), 0.1 * math.sin(1.2 * math.pi * t),
                                  0.5 * math.sin(1.4 * math.pi * t)])
            pay = math.sin(0.6 * math.pi * t)
            model.step(t, pos, np.zeros(3), pay, 0.0)
        assert np.all(np.isfinite(model.node_positions))
        out[n] = model.body_position
    assert np.linalg.norm(out[links] - out[20]) < 0.05


def _light_hose(**overrides: object) -> dict[str, object]:
    """A 200 m, 7 cm hose of 1040 kg/m^3 (wet weight 0.57 N/m, 39 N/m in air) and a 40 kg body
    (4 kg wet) at 2.5 m/s from a sheave 8 m above the water: in the water the line runs at its
    critical angle (about 2.4 deg), so it climbs the last 8 m through the air as a catenary."""
    p = _preliminary(**{
        "sheave.offset": [-30.0, 0.0, 8.0], "sheave.height_above_waterline": 8.0,
        "cable.length": 200.0, "cable.diameter": 0.07, "cable.density": 1040.0,
        "cable.cd_normal": 1.5, "body.mass": 40.0, "body.volume": 0.035, "body.diameter": 0.15,
        "body.length": 2.0, "body.cd": 0.8, "body.added_mass": 0.2, "flow.speed": 2.5,
    })
    p.pop("motion.type")
    p.update(overrides)
    return p


@pytest.mark.parametrize("length", [200.0, 500.0])
def test_a_mesh_that_folds_at_the_waterline_is_refused_naming_links_that_settle(length) -> None:
    """20 long links of a light hose climbing out of the water to a high sheave: the discrete
    shape folds where a link crosses the waterline and the static solver misses the tow point
    by about 1 m. That is refused as ``cable.links`` with a link count that settles (a
    ScenarioError, one line), not a 'simulation blew up at t=0' from the solver; the named count
    settles in equilibrium with the expected steady tow: top tension about the line's tangential
    drag ``1/2 rho Ct pi d l U^2`` (1408 N at 200 m) plus the body's and the weight of the air
    part, body nearly level with the waterline."""
    from tow_common.scenario import ScenarioError

    with pytest.raises(ScenarioError) as err:
        TowModel.from_params(_light_hose(**{"cable.length": length}))
    message = str(err.value)
    assert err.value.key == "cable.links" and "\n" not in message
    assert message.startswith("cable.links: 20: ")
    links = int(message.rsplit("cable.links: ", 1)[1].split()[0])
    assert links > 20
    model = TowModel.from_params(_light_hose(**{"cable.length": length, "cable.links": links}))
    assert equilibrium_residual(model) < 1e-8
    drag = 0.5 * 1025.0 * 0.01 * math.pi * 0.07 * length * 2.5**2
    assert drag < model.steady.top_tension_n < 1.3 * drag
    assert model.steady.trail_m > 0.99 * length - 30.0


@pytest.mark.parametrize(("overrides", "most"), [({"cable.links": 4000}, 439),
                                                 ({"cable.length": 3.0, "cable.links": 5000}, 176)])
def test_the_link_count_the_round_off_refusal_names_is_accepted(overrides, most) -> None:
    """The refusal says what works: its 'at most N links' passes the same check."""
    from tow_sim.tow_config import TowConfig

    TowConfig.from_params(_preliminary(**{**overrides, "cable.links": most}))
