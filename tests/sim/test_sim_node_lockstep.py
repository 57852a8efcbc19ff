"""Pure logic of the tow_sim node: lockstep gate, sheave track, payout guard, SimLoop."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pytest

from tow_common.health import Level
from tow_common.scenario import ScenarioError, load_scenario
from tow_common.sheave_kinematics import quaternion_from_attitude, sheave_displacement
from tow_sim.angle_sensor import AngleSensor
from tow_sim.lockstep import (
    SHIP_POSE,
    WINCH_STATE,
    LockstepGate,
    PayoutGuard,
    SheaveTrack,
    SimLoop,
    SimNodeConfig,
)

OFFSET = (-5.5, 0.0, 2.5)


class FakeBlowUpError(RuntimeError):
    pass


@dataclass
class Steady:
    trail_m: float = 30.0
    depth_m: float = 12.0
    top_angle_deg: float = 20.0
    top_tension_n: float = 900.0


@dataclass
class FakeModel:
    """Records every step; blows up when asked to."""

    calls: list[tuple] = field(default_factory=list)
    blow_at: float | None = None
    t: float = 0.0
    body_position: np.ndarray = field(default_factory=lambda: np.array([-35.0, 0.0, -12.0]))
    body_velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))
    top_angle: float = math.radians(20.0)
    top_tension: float = 900.0
    node_positions: np.ndarray = field(default_factory=lambda: np.zeros((21, 3)))

    def settle(self) -> Steady:
        return Steady()

    def step(self, t_end, position, velocity, payout, rate) -> None:
        if self.blow_at is not None and t_end >= self.blow_at:
            raise FakeBlowUpError(f"cable node 3 speed 1e9 m/s at t = {t_end}")
        self.calls.append((t_end, np.array(position), np.array(velocity), payout, rate))
        self.t = t_end


def _config(**extra) -> SimNodeConfig:
    params = {"sheave.offset": list(OFFSET), "cable.length": 40.0, **extra}
    return SimNodeConfig.from_params(params)


def _loop(model: FakeModel | None = None, **extra) -> SimLoop:
    cfg = _config(**extra)
    return SimLoop(model or FakeModel(), AngleSensor.from_params({}), cfg, FakeBlowUpError)


def test_config_defaults_and_errors() -> None:
    cfg = _config()
    assert cfg.step_period == 0.01 and cfg.lockstep and not cfg.real_time
    assert cfg.lockstep_timeout == 30.0 and cfg.lockstep_warn_after == 2.0 and cfg.duration is None
    assert _config(**{"sim.duration": 5}).duration == 5.0
    with pytest.raises(ScenarioError, match=r"sim\.step_period"):
        _config(**{"sim.step_period": -0.01})
    with pytest.raises(ScenarioError, match="lockstep"):
        _config(lockstep="yes")


def test_config_reads_the_preliminary_scenario() -> None:
    cfg = SimNodeConfig.from_params(load_scenario("preliminary").params("tow_sim"))
    assert cfg.offset == OFFSET
    assert cfg.cable_length == 40.0


def test_gate_waits_for_both_inputs_then_times_out_naming_the_stale_one() -> None:
    gate = LockstepGate(timeout=2.0)
    gate.start_wait(100.0)
    assert gate.decide(0.5, 100.1) == (False, [SHIP_POSE, WINCH_STATE])
    gate.record(SHIP_POSE, 0.5)
    gate.record(WINCH_STATE, 0.49)  # older than t_k: does not count
    assert gate.decide(0.5, 101.0) == (False, [WINCH_STATE])
    assert gate.decide(0.5, 102.0) == (True, [WINCH_STATE])
    gate.record(WINCH_STATE, 0.5 - 1e-9)  # ns rounding of the stamp counts as equal
    assert gate.decide(0.5, 102.0) == (True, [])


def test_gate_reports_a_held_up_step_once_before_its_timeout() -> None:
    gate = LockstepGate(timeout=30.0, warn_after=2.0)
    gate.start_wait(100.0)
    gate.record(SHIP_POSE, 0.5)
    assert gate.held_up(0.5, 101.9) is None  # not late yet
    assert gate.held_up(0.5, 102.0) == ([WINCH_STATE], 2.0)
    assert gate.held_up(0.5, 103.0) is None  # once per wait
    assert gate.decide(0.5, 129.9) == (False, [WINCH_STATE])  # still waiting, not stepping
    gate.start_wait(200.0)  # next step: a new wait may be reported again
    assert gate.held_up(0.6, 202.5) == ([SHIP_POSE, WINCH_STATE], 2.5)
    gate.record(SHIP_POSE, 0.6)
    gate.record(WINCH_STATE, 0.6)
    gate.start_wait(300.0)
    assert gate.held_up(0.6, 310.0) is None  # nothing missing


def test_sheave_track_rigid_body_transform_and_backward_difference_velocity() -> None:
    track = SheaveTrack.with_offset(OFFSET)
    pos, vel = track.state()
    assert np.allclose(pos, OFFSET) and np.allclose(vel, 0.0)
    att0, att1 = np.array([0.1, -0.05, 0.0]), np.array([0.11, -0.04, 0.0])
    p0, p1 = np.array([0.1, 0.0, 0.3]), np.array([0.12, 0.0, 0.28])
    assert track.update(1.00, p0, quaternion_from_attitude(att0)) is None
    assert track.update(1.01, p1, quaternion_from_attitude(att1)) is None
    d0 = sheave_displacement(p0, att0, OFFSET)
    d1 = sheave_displacement(p1, att1, OFFSET)
    pos, vel = track.state()
    assert np.allclose(pos, np.array(OFFSET) + d1, atol=1e-12)
    assert np.allclose(vel, (d1 - d0) / 0.01, atol=1e-9)
    held_pos, held_vel = track.state(fresh=False)
    assert np.allclose(held_pos, pos) and np.allclose(held_vel, 0.0)


def test_sheave_track_refuses_nan_and_zero_quaternion() -> None:
    track = SheaveTrack.with_offset(OFFSET)
    bad = track.update(0.0, np.array([math.nan, 0, 0]), np.array([0, 0, 0, 1.0]))
    assert bad is not None and "position" in bad.message
    bad = track.update(0.0, np.zeros(3), np.zeros(4))
    assert bad is not None and "orientation" in bad.message
    assert track.last_stamp == -math.inf


@pytest.mark.parametrize(
    ("payout", "rate", "why"),
    [(math.nan, 0.0, "not finite"), (0.1, math.inf, "rate"), (12.0, 0.0, "max_payout"),
     (-39.5, 0.0, "min_cable_length")],
)
def test_payout_guard_refuses_and_holds_the_last_valid_value(payout, rate, why) -> None:
    guard = PayoutGuard(max_payout=40.0 if why == "min_cable_length" else 10.0,
                        cable_length=40.0, min_cable_length=1.0)
    assert guard.update(0.5, 0.1) is None
    health = guard.update(payout, rate)
    assert health is not None and why in health.message and WINCH_STATE in health.message
    assert (guard.payout, guard.rate) == (0.5, 0.1)


def test_loop_steps_with_sheave_state_and_guarded_payout() -> None:
    model = FakeModel()
    loop = _loop(model)
    first = loop.outputs()
    assert first.t == 0.0 and first.angle is not None and first.cable is not None
    assert any(h.name == "steady tow" and h.values["trail_m"].startswith("30.0") for h in first.events)
    loop.on_pose(0.0, np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0]))
    loop.on_winch(0.0, 0.25, 0.05)
    loop.clock_published(10.0)
    assert loop.ready(10.0) == (True, [])
    assert loop.step()
    t_end, pos, vel, payout, rate = model.calls[-1]
    assert t_end == pytest.approx(0.01) and np.allclose(pos, OFFSET) and np.allclose(vel, 0.0)
    assert (payout, rate) == (pytest.approx(0.25 + 0.05 * 0.01), 0.05)  # payout at t_{k+1}
    loop.on_winch(0.01, math.nan, 0.0)
    events = loop.pending_events()
    assert any(h.level == Level.WARN and "nan" in h.message for h in events)
    loop.step([SHIP_POSE], 2.0)
    assert model.calls[-1][3] == pytest.approx(0.2505)  # refused NaN: last valid payout and rate
    assert np.allclose(model.calls[-1][2], 0.0)  # stale pose: sheave held
    loop.step([WINCH_STATE], 2.0)
    assert model.calls[-1][3:] == (0.25, 0.0)  # stale winch: payout held, no rate
    assert any(h.name == "lockstep" and SHIP_POSE in h.message for h in loop.pending_events())


def test_loop_passes_the_tow_point_extrapolated_to_the_end_of_the_step() -> None:
    model = FakeModel()
    loop = _loop(model)
    q = np.array([0.0, 0.0, 0.0, 1.0])
    loop.on_pose(-0.01, np.array([0.0, 0.0, 0.0]), q)
    loop.on_pose(0.0, np.array([0.0, 0.0, 0.02]), q)  # heave rising at 2 m/s
    loop.on_winch(0.0, 0.0, 0.0)
    assert loop.step()
    _, target, vel, _, _ = model.calls[-1]
    assert np.allclose(vel, [0.0, 0.0, 2.0])
    assert np.allclose(target, np.array(OFFSET) + np.array([0.0, 0.0, 0.02 + 2.0 * 0.01]))


def test_extrapolated_payout_stays_within_the_limits() -> None:
    guard = PayoutGuard(max_payout=2.0, cable_length=40.0, min_cable_length=1.0, limits=(-39.0, 5.0))
    assert guard.update(1.999, 1.0) is None
    assert guard.extrapolate(0.01) == 2.0
    assert guard.update(-1.99, -1.0) is None
    assert guard.extrapolate(-0.05) == -2.0


def test_payout_guard_uses_the_model_limits() -> None:
    model = FakeModel()
    model.payout_limits = (-39.0, 5.0)  # type: ignore[attr-defined]
    loop = _loop(model)
    loop.on_winch(0.0, 6.0, 0.0)
    assert any("cable allows" in h.message for h in loop.pending_events())
    assert loop.guard.payout == 0.0


def test_loop_blow_up_is_reported_and_no_more_poses() -> None:
    loop = _loop(FakeModel(blow_at=0.02))
    assert loop.step()
    assert not loop.step()
    assert loop.failure is not None and loop.failure.level == Level.ERROR
    assert "0.0100" in loop.failure.message and "payout_m" in loop.failure.values
    out = loop.outputs()
    assert out.body_position is None and out.angle is None
    assert any(h.level == Level.ERROR for h in out.events)
    assert not loop.step()
    assert loop.status()[-1].level == Level.ERROR


def test_loop_finishes_at_duration() -> None:
    loop = _loop(**{"sim.duration": 0.05})
    steps = 0
    while not loop.finished:
        assert loop.step()
        steps += 1
    assert steps == 5


# --- the recorder gate: a lockstep graph does not run away from its recorder -----------------------
def test_recorder_gate_holds_nothing_without_a_recorder() -> None:
    from tow_sim.lockstep import RecorderGate

    gate = RecorderGate(lead=1.0, timeout=30.0, warn_after=2.0)
    assert gate.holds(100.0, 0.0) == (False, None)  # batch, and a graph without a recorder
    off = RecorderGate(lead=0.0, timeout=30.0)
    off.join()
    assert off.holds(100.0, 0.0) == (False, None)  # recorder_lead 0: never waits


def test_recorder_gate_keeps_the_lead_warns_gives_up_and_takes_the_recorder_back() -> None:
    from tow_sim.lockstep import RecorderGate

    gate = RecorderGate(lead=1.0, timeout=30.0, warn_after=2.0)
    gate.join()  # seen at the start, nothing written yet: counts from t = 0
    assert gate.holds(1.0, 0.0) == (False, None)
    assert gate.holds(1.01, 0.0) == (True, None)
    assert gate.report(0.5) is None
    assert gate.holds(1.5, 10.0) == (False, None) and gate.holds(1.51, 10.0)[0]
    hold, warn = gate.holds(1.51, 12.5)  # the same wait, 2.5 s later: one WARN
    assert hold and warn is not None and warn.level == Level.WARN
    assert "t = 0.500 s" in warn.message and "recorder_timeout = 30 s" in warn.message
    assert gate.holds(1.51, 13.0) == (True, None)
    gate.report(0.51)  # progress restarts the wait's clock
    assert gate.holds(1.52, 13.0)[0] and gate.holds(1.52, 42.0)[0]
    hold, error = gate.holds(1.52, 43.0)  # 30 s without progress: steps on, ERROR
    assert not hold and error is not None and error.level == Level.ERROR
    assert "recorder_timeout = 30 s" in error.message and "may lose samples" in error.message
    assert gate.holds(50.0, 44.0) == (False, None)  # given up: never waits again ...
    back = gate.report(2.0)  # ... until it reports again
    assert back is not None and back.level == Level.OK
    assert gate.holds(3.0, 45.0) == (False, None) and gate.holds(3.02, 45.0)[0]
    # the end of the run: everything written, no lead
    assert gate.holds(2.01, 46.0, lead=0.0)[0] and not gate.holds(2.0, 46.0, lead=0.0)[0]


def test_sim_loop_waits_for_the_recorder_and_the_keys_are_read() -> None:
    cfg = SimNodeConfig.from_params({"cable.length": 1.0, "sheave.offset": [0.0, 0.0, 0.0],
                                     "recorder_lead": 0.5, "recorder_timeout": 4.0})
    assert cfg.recorder_lead == 0.5 and cfg.recorder_timeout == 4.0
    default = SimNodeConfig.from_params({"cable.length": 1.0, "sheave.offset": [0.0, 0.0, 0.0]})
    assert default.recorder_lead == 1.0 and default.recorder_timeout == 30.0
    with pytest.raises(ScenarioError, match="recorder_lead"):
        SimNodeConfig.from_params({"cable.length": 1.0, "sheave.offset": [0.0, 0.0, 0.0],
                                   "recorder_lead": -1.0})
    loop = _loop(recorder_lead=0.05)
    loop.recorder.join()
    for k in range(6):  # t_0 .. t_5: within 0.05 s of t = 0, where a joined recorder starts
        loop.on_pose(loop.t, np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0]))
        loop.on_winch(loop.t, 0.0, 0.0)
        loop.clock_published(float(k))
        assert loop.ready(float(k)) == (True, [])
        assert loop.step()
    loop.on_pose(loop.t, np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0]))
    loop.on_winch(loop.t, 0.0, 0.0)
    loop.clock_published(6.0)
    assert loop.ready(6.0) == (False, [])  # inputs in, the recorder 0.06 s behind
    assert loop.ready(8.5) == (False, []) and loop.recorder_note is not None
    assert any(h.name == "recorder" and h.level == Level.WARN for h in loop.pending_events())
    loop.on_recorder_progress(0.01)
    assert loop.ready(8.6) == (True, [])
