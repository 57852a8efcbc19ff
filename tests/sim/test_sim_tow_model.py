"""TowModel behaviour: interface, payout re-mesh, waterline, static vs dynamic, bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tow_common.scenario import ScenarioError, load_scenario
from tow_sim.tow_model import SimulationBlowUp, SteadyTow, TowModel

#: for models built from the preliminary keys but not driven by its Table 2 motion: a straight
#: (hanging or weightless) line under that motion is refused (TowModel.slack_under_motion)
STILL_SHIP = {"motion.type": "stationary"}


def _preliminary(**overrides: object) -> dict[str, object]:
    p = load_scenario("preliminary").all_params()
    p.update(overrides)
    return p


def _sheave_motion(off: np.ndarray, t: float) -> np.ndarray:
    """Table 2-like surge and heave of the tow point, m."""
    return off + np.array(
        [0.25 * math.sin(2 * math.pi * 0.5 * t), 0.0, 0.5 * math.sin(2 * math.pi * 0.7 * t)]
    )


def test_interface_read_outs_match_the_settled_state() -> None:
    p = _preliminary()
    model = TowModel.from_params(p)
    steady = model.settle()
    assert isinstance(steady, SteadyTow)
    off = np.array(p["sheave.offset"])
    x = model.node_positions
    assert x.shape == (21, 3)
    assert np.allclose(x[0], off)
    assert np.allclose(model.body_position, x[-1])
    assert np.allclose(model.body_velocity, 0.0)
    assert steady.trail_m == pytest.approx(off[0] - x[-1, 0])
    assert steady.depth_m == pytest.approx(model.waterline_z - x[-1, 2])
    assert steady.top_angle_deg == pytest.approx(math.degrees(model.top_angle))
    assert steady.top_tension_n == pytest.approx(model.top_tension)
    assert 0.0 < steady.top_angle_deg < 90.0
    assert set(steady.as_dict()) == {"trail_m", "depth_m", "top_angle_deg", "top_tension_n"}
    # every link keeps its length
    assert np.allclose(np.linalg.norm(np.diff(x, axis=0), axis=1), 2.0)


def test_waterline_no_buoyancy_and_no_drag_above_water() -> None:
    """A cable hanging from 3 m above still water: top tension = weight in air of the dry
    part + wet weight of the rest + the body's wet weight (analytic), statically and after
    5 s of dynamics."""
    p = _preliminary(**{"sheave.height_above_waterline": 3.3, "flow.speed": 0.0, **STILL_SHIP})
    model = TowModel.from_params(p)
    cfg = model.cfg
    expected = (
        cfg.mass_per_length * cfg.gravity * 3.3
        + cfg.wet_weight_per_length * (cfg.length - 3.3)
        + cfg.body_wet_weight
    )
    assert model.top_tension == pytest.approx(expected, rel=1e-9)
    off = np.array(p["sheave.offset"])
    for k in range(1, 51):
        model.step(0.1 * k, off, [0, 0, 0], 0.0, 0.0)
    assert model.top_tension == pytest.approx(expected, rel=1e-6)
    # with flow, the dry part carries no drag: only weight acts between the dry links, so the
    # horizontal component of the tension is the same in each of them
    q = _preliminary(**{"sheave.height_above_waterline": 6.0})
    towed = TowModel.from_params(q)
    x = towed.node_positions
    d = np.diff(x, axis=0)
    d /= np.linalg.norm(d, axis=1)[:, None]
    horizontal = towed.tensions * d[:, 0]
    dry_links = np.where((x[:-1, 2] > towed.waterline_z) & (x[1:, 2] > towed.waterline_z))[0]
    assert dry_links.size >= 3
    assert np.allclose(horizontal[dry_links], horizontal[dry_links[0]], rtol=1e-9)
    # ... while under water the drag changes it
    wet_links = np.where(x[:-1, 2] < towed.waterline_z)[0]
    assert abs(horizontal[wet_links[-1]] - horizontal[wet_links[0]]) > 1.0


def test_dynamic_settling_reaches_the_static_solution() -> None:
    p = _preliminary()
    model = TowModel.from_params(p)
    static_body = model.body_position
    off = np.array(p["sheave.offset"])
    s = np.arange(21) * 2.0
    c = math.cos(math.radians(45.0))
    model.set_node_positions(off + np.stack([-s * c, 0 * s, -s * c], axis=1))
    for k in range(1, 31):
        model.step(5.0 * k, off, [0, 0, 0], 0.0, 0.0)
    scale = np.linalg.norm(static_body - off)
    assert np.linalg.norm(model.body_position - static_body) / scale < 1e-4
    assert model.top_tension == pytest.approx(model.steady.top_tension_n, rel=1e-3)


def test_settled_state_stays_put() -> None:
    p = _preliminary()
    model = TowModel.from_params(p)
    body = model.body_position
    off = np.array(p["sheave.offset"])
    model.step(10.0, off, [0, 0, 0], 0.0, 0.0)
    assert np.linalg.norm(model.body_position - body) < 1e-6


@pytest.mark.parametrize("amplitude", [2.2, -2.2])
def test_payout_of_two_metres_runs_with_remeshing(amplitude: float) -> None:
    """+-2.2 m payout at 0.2 Hz with the sheave moving: links are split/merged, the cable out
    follows the payout, the rigid links keep their lengths."""
    p = _preliminary()
    model = TowModel.from_params(p)
    off = np.array(p["sheave.offset"])
    counts = set()
    for k in range(1, 1001):
        t = 0.01 * k
        payout = amplitude * math.sin(2 * math.pi * 0.2 * t)
        model.step(t, _sheave_motion(off, t), [0, 0, 0], payout, 0.0)
        counts.add(model.link_lengths.size)
        assert model.cable_out == pytest.approx(40.0 + payout, abs=0.02)
        x = model.node_positions
        assert np.allclose(np.linalg.norm(np.diff(x, axis=0), axis=1), model.link_lengths)
    assert len(counts) >= 2  # the mesh changed
    assert np.all(np.isfinite(model.node_positions))
    assert min(model.tensions) > 0.0


def test_slow_payout_ends_at_the_static_shape_of_the_longer_cable() -> None:
    p = _preliminary()
    model = TowModel.from_params(p)
    off = np.array(p["sheave.offset"])
    for k in range(1, 201):  # 2 m out in 20 s, then hold 40 s
        model.step(0.1 * k, off, [0, 0, 0], min(2.0, 0.1 * 0.1 * k), 0.1)
    for k in range(1, 41):
        model.step(20.0 + k, off, [0, 0, 0], 2.0, 0.0)
    longer = TowModel.from_params(_preliminary(**{"cable.length": 42.0, "cable.links": 21}))
    scale = np.linalg.norm(longer.body_position - off)
    assert np.linalg.norm(model.body_position - longer.body_position) / scale < 0.01


def test_sphere_with_buffeting_and_depth_profile_runs_and_is_periodic() -> None:
    p = _preliminary(**{
        "body.shape": "sphere", "body.diameter": 0.5, "body.mass": 200.0, "body.cd": 0.47,
        "body.buffeting.enabled": True, "body.buffeting.amplitude_coefficient": 0.2,
        "flow.profile.depth": [0.0, 30.0], "flow.profile.factor": [1.0, 0.8],
    })
    del p["body.length"]
    del p["body.volume"]
    del p["body.added_mass"]
    model = TowModel.from_params(p)
    off = np.array(p["sheave.offset"])
    z = []
    for k in range(1, 1001):
        model.step(0.01 * k, off, [0, 0, 0], 0.0, 0.0)
        z.append(model.body_position[2])
    z = np.array(z) - np.mean(z)
    assert np.ptp(z) > 1e-4  # buffeting moves the body
    f_shed = 0.2 * 3.0 / 0.5  # Strouhal frequency, Hz
    spectrum = np.abs(np.fft.rfft(z * np.hanning(z.size)))
    freqs = np.fft.rfftfreq(z.size, 0.01)
    peak = freqs[1:][np.argmax(spectrum[1:])]
    assert peak == pytest.approx(f_shed, abs=0.15)


def test_blow_up_is_reported_not_returned_as_nan() -> None:
    p = _preliminary()
    model = TowModel.from_params(p)
    off = np.array(p["sheave.offset"])
    with pytest.raises(SimulationBlowUp) as err:
        model.step(0.001, off + np.array([5000.0, 0.0, 0.0]), [0, 0, 0], 0.0, 0.0)
    assert 0.0 <= err.value.t <= 0.001
    assert "node" in err.value.detail or "m/s^2" in err.value.detail
    assert "\n" not in str(err.value)


def test_bad_step_inputs_raise_value_error() -> None:
    p = _preliminary()
    model = TowModel.from_params(p)
    off = np.array(p["sheave.offset"])
    with pytest.raises(ValueError, match="non-finite"):
        model.step(0.01, off, [0, 0, 0], float("nan"), 0.0)
    with pytest.raises(ValueError, match="payout"):
        model.step(0.01, off, [0, 0, 0], -45.0, 0.0)
    model.step(0.01, off, [0, 0, 0], 0.0, 0.0)
    with pytest.raises(ValueError, match="before"):
        model.step(0.005, off, [0, 0, 0], 0.0, 0.0)
    assert np.all(np.isfinite(model.node_positions))


@pytest.mark.parametrize(
    ("key", "value"),
    [
        ("cable.length", 0.0),
        ("cable.length", -5.0),
        ("cable.diameter", 0.0),
        ("cable.density", -1.0),
        ("cable.links", 0),
        ("body.mass", 0.0),
        ("body.diameter", -0.1),
        ("body.length", 0.0),
        ("body.volume", 2.0),  # buoyant body and cable: floats, cannot be towed
        ("sheave.height_above_waterline", 45.0),  # cable cannot reach the water
        ("cable.drag_model", "bogus"),
    ],
)
def test_non_physical_parameters_are_rejected_naming_key_and_value(key: str, value: object) -> None:
    with pytest.raises(ScenarioError) as err:
        TowModel.from_params(_preliminary(**{key: value}))
    assert key in str(err.value)
    assert str(value) in str(err.value)


def test_health_warns_when_a_link_would_be_slack() -> None:
    p = _preliminary(**{"flow.speed": 0.0, **STILL_SHIP})
    model = TowModel.from_params(p)
    assert model.health().ok
    off = np.array(p["sheave.offset"])
    # lower the tow point of the hanging line at 10 m/s: the body's inertia and drag resist
    # more than its wet weight pulls, so the rigid links push (a real cable would go slack)
    for k in range(1, 6):
        model.step(0.01 * k, off - np.array([0.0, 0.0, 0.1 * k]), [0, 0, -10.0], 0.0, 0.0)
    h = model.health()
    assert not h.ok
    assert "compression" in h.message
    assert float(h.values["min_tension_n"]) < 0.0


def test_depth_profile_scales_the_flow() -> None:
    """A profile with factor 0 everywhere is still water (the line hangs straight down); a
    profile that weakens with depth trails the body less far than uniform flow."""
    still = TowModel.from_params(_preliminary(**{
        "flow.profile.depth": [0.0, 100.0], "flow.profile.factor": [0.0, 0.0], **STILL_SHIP}))
    assert still.steady.trail_m == pytest.approx(0.0, abs=1e-9)
    assert math.degrees(still.top_angle) == pytest.approx(90.0)
    uniform = TowModel.from_params(_preliminary())
    weaker = TowModel.from_params(_preliminary(**{
        "flow.profile.depth": [0.0, 30.0], "flow.profile.factor": [1.0, 0.5]}))
    assert weaker.steady.trail_m < uniform.steady.trail_m
    assert weaker.steady.depth_m > uniform.steady.depth_m


@pytest.mark.parametrize("shape", ["cylinder", "sphere"])
def test_body_drag_sets_the_line_angle_of_a_weightless_line(shape: str) -> None:
    """With a neutrally buoyant, drag-free line the line is straight along the body's load:
    tan(angle) = wet weight / (1/2 rho Cd A U^2), tension = |load| (analytic)."""
    p = _preliminary(**{
        "cable.density": 1025.0, "cable.cd_normal": 0.0, "cable.cd_tangential": 0.0,
        "sheave.height_above_waterline": -1.0, "body.shape": shape, "body.cd": 0.3, **STILL_SHIP,
    })
    model = TowModel.from_params(p)
    cfg = model.cfg
    area = math.pi * cfg.body_diameter**2 / 4.0
    drag = 0.5 * cfg.water_density * 0.3 * area * cfg.flow_speed**2
    wet = cfg.body_wet_weight
    d = np.diff(model.node_positions, axis=0)
    angles = np.degrees(np.arctan2(-d[:, 2], -d[:, 0]))
    assert np.allclose(angles, math.degrees(math.atan2(wet, drag)), atol=1e-9)
    assert model.top_tension == pytest.approx(math.hypot(wet, drag), rel=1e-9)


def test_blow_up_restores_the_state_before_the_step() -> None:
    p = _preliminary()
    model = TowModel.from_params(p)
    off = np.array(p["sheave.offset"])
    model.step(0.01, off, [0, 0, 0], 0.0, 0.0)
    before = model.node_positions
    with pytest.raises(SimulationBlowUp):
        model.step(0.011, off + np.array([5000.0, 0.0, 0.0]), [0, 0, 0], 0.0, 0.0)
    assert model.t == pytest.approx(0.01)
    assert np.array_equal(model.node_positions, before)
    model.step(0.02, off, [0, 0, 0], 0.0, 0.0)  # and it carries on
    assert np.all(np.isfinite(model.node_positions))


def test_deploy_and_recover_far_beyond_two_metres() -> None:
    """+10 m at 1 m/s, then recover to -20 m: the mesh grows to 25 and shrinks to 10 links."""
    p = _preliminary()
    model = TowModel.from_params(p)
    off = np.array(p["sheave.offset"])
    t, payout = 0.0, 0.0
    for rate, seconds in ((1.0, 10.0), (-1.0, 30.0)):
        for _ in range(round(seconds / 0.02)):
            t += 0.02
            payout += rate * 0.02
            model.step(t, off, [0, 0, 0], payout, rate)
        assert model.cable_out == pytest.approx(40.0 + payout, abs=1e-3)
        assert model.link_lengths.size == round((40.0 + payout) / 2.0)
    assert model.health().ok
