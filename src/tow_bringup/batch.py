"""``tow batch``: the deterministic in-process run of the same cores the node graph runs.

One run steps, every ``sim.step_period`` (default 0.01 s) of simulated time ``t_k``, exactly what
the lockstep graph does (docs/architecture.md, "Clocking"):

1. ship state at ``t_k`` -> ``/ship/pose`` -> sheave displacement and velocity, through the same
   cores as the graph (``ImuToSheave`` for the compensator, ``SheaveTrack`` for the sim);
2. the tow-line angle sensor samples the model's top angle;
3. the compensator turns displacement, velocity and angle into a payout setpoint;
4. the winch advances its 1 kHz loop to ``t_k`` with the previous setpoint, then takes the new one
   (its state then is what ``winch_driver`` publishes as ``/winch/state(t_k)``);
5. the tow model steps to ``t_{k+1}`` with the sheave and the payout moving linearly from their
   values at ``t_k`` along their rates, as ``tow_sim`` does (``tow_sim.lockstep``).

The towed body's x-z positions after the settling interval feed the 95% ellipse metric.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from tow_analysis.ellipse import DEFAULT_SETTLE_S, metric_ellipse, resolve_settle
from tow_common.errors import TowError
from tow_common.health import Level
from tow_common.methods import METHODS, NEEDS_ANGLE, expand_methods, node_for
from tow_common.scenario import Params, Scenario, ScenarioError, load_scenario, parse_overrides
from tow_common.sheave_kinematics import quaternion_from_attitude
from tow_compensation.compensator import (
    AUTO_ANGLE,
    NOMINAL_KEY,
    SETPOINT_NAME,
    Compensator,
    CompensatorConfig,
)
from tow_compensation.dc_motor import DcMotorBackend, motor_demand, motor_shortfalls
from tow_compensation.drive import DriveBackend, payout_demand, shortfalls
from tow_compensation.imu_to_sheave import ImuToSheave
from tow_compensation.winch import Winch
from tow_sim.angle_sensor import AngleSensor
from tow_sim.errors import SimError
from tow_sim.lockstep import SimLoop, SimNodeConfig
from tow_sim.recorded_motion import RecordedMotion, pose_frame_id
from tow_sim.ship_motion import ShipMotion
from tow_sim.slack import SLACK_LINE, SlackEpisode, slack_problem
from tow_sim.tow_config import TowConfig
from tow_sim.tow_model import SimulationBlowUp, TowModel


@dataclass
class RunTrace:
    """Time series of one run, sampled at every step (seakeeping frame, SI)."""

    t: list[float] = field(default_factory=list)
    body: list[np.ndarray] = field(default_factory=list)
    sheave: list[np.ndarray] = field(default_factory=list)
    payout: list[float] = field(default_factory=list)
    setpoint: list[float] = field(default_factory=list)
    angle: list[float] = field(default_factory=list)
    tension: list[float] = field(default_factory=list)
    #: WARN/ERROR messages of the sim loop (refused payouts), each once, in order.
    problems: list[str] = field(default_factory=list)
    #: The run's slack episodes (tow_sim.slack; the problem line is :func:`summarise`'s, which
    #: knows the settling interval). A tuple of records: not a trace array.
    slack: tuple[SlackEpisode, ...] = ()

    def note(self, events: Sequence[Any]) -> None:
        """Keep the messages of WARN and ERROR healths (``tow_common.health.Health``)."""
        for health in events:
            if health.level >= Level.WARN and health.message not in self.problems:
                self.problems.append(health.message)

    def arrays(self) -> dict[str, np.ndarray]:
        return {
            "t": np.asarray(self.t),
            "body": np.asarray(self.body).reshape(-1, 3),
            "sheave": np.asarray(self.sheave).reshape(-1, 3),
            "payout": np.asarray(self.payout),
            "setpoint": np.asarray(self.setpoint),
            "angle": np.asarray(self.angle),
            "tension": np.asarray(self.tension),
        }


def _motion_for(scenario: Scenario) -> Any:
    params = scenario.params("ship_motion")
    if params.get("motion.type") == "bag":
        return RecordedMotion.from_params(params, base=scenario.source,
                                          frame_id=pose_frame_id(scenario.params("imu_to_sheave")))
    return ShipMotion.from_params(params)


def simulate(
    scenario: Scenario,
    method: str,
    duration: float,
    *,
    progress: Callable[[float], None] | None = None,
) -> tuple[dict[str, Any], RunTrace]:
    """Run one method on ``scenario`` for ``duration`` s; the steady-tow values and the trace.

    The sim side is :class:`tow_sim.lockstep.SimLoop`, the very loop the ``tow_sim`` node runs: the
    same angle sensor sampling, payout guard (``sim.max_payout``, ``sim.min_cable_length``, the
    cable's limits) and extrapolation of sheave and payout over each step. A refused winch payout
    is kept in ``problems`` (the node says it on ``/diagnostics``); a blow-up raises
    :class:`tow_sim.tow_model.SimulationBlowUp` with the loop's diagnostic.
    """

    if not (duration > 0 and math.isfinite(duration)):
        raise ScenarioError(f"duration must be a positive number of seconds, got {duration}")
    sim_params = scenario.params("tow_sim")
    config = SimNodeConfig.from_params(sim_params)
    motion = _motion_for(scenario)
    if isinstance(motion, RecordedMotion):
        motion.check_covers(duration)
    loop = SimLoop(TowModel.from_params(sim_params), AngleSensor.from_params(sim_params), config,
                   SimulationBlowUp)
    steady = loop.steady
    compensator = Compensator.from_params(
        with_settled_angle(scenario.params(node_for(method)), steady.top_angle_deg), method)
    to_sheave = ImuToSheave.from_params(scenario.params("imu_to_sheave"))  # what the compensator sees
    winch = Winch.from_params(scenario.params("winch_driver"))
    # refused before the run:
    check_winch_on_tow(winch, loop.model, steady.top_tension_n, config.step_period)

    trace = RunTrace()
    steps = round(duration / config.step_period)
    angle: float | None = None
    angle_stamp: float | None = None
    tension = 0.0  # line tension the winch knows, N: none until the first /tow/angle
    # (the trace's appends bound once: the loop runs every step)
    add_t, add_body, add_sheave = trace.t.append, trace.body.append, trace.sheave.append
    add_payout, add_setpoint = trace.payout.append, trace.setpoint.append
    add_angle, add_tension = trace.angle.append, trace.tension.append
    next_report = time.perf_counter() + PROGRESS_PERIOD_S  # wall time of the next progress call
    held = Holds()  # the compensator's safe holds (tow_compensation.compensator)
    edges = (compensator.config.payout_min, compensator.config.payout_max)  # its envelope, m
    for k in range(steps + 1):
        t = loop.t
        position, attitude = motion.pose(t)  # /ship/pose(t_k): state(t)'s, without derivatives
        quaternion = quaternion_from_attitude(attitude)
        sample, problems = to_sheave.on_pose(t, position, quaternion)
        if sample is None:
            raise ScenarioError(f"ship motion at t = {t:.3f} s refused: {problems[0].message}")
        disp, vel = sample.displacement, sample.velocity
        loop.on_pose(t, position, quaternion)
        out = loop.outputs()  # /towfish/pose(t_k), /tow/angle(t_k) (angle, top tension as effort)
        if out.events:  # (nearly always none)
            trace.note(out.events)
        if out.angle is not None:
            angle, angle_stamp, tension = out.angle, t, float(out.tension or 0.0)
        setpoint = compensator.update(t, disp, vel, angle, angle_stamp)
        if setpoint.holding:
            held.add(setpoint)
        elif setpoint.payout in edges:  # (a law's setpoint refused there: the edge exactly)
            held.at_edge(setpoint)
        winch.run_to(t, tension, angle_stamp)  # to t_k under the previous setpoint (winch_driver's
        # advance); the tension's stamp is the load cell's for the tension feed-forward
        winch.command(setpoint.payout, setpoint.rate, t)
        payout, rate = winch.reading()  # what winch_driver publishes as /winch/state(t_k)
        loop.on_winch(t, payout, rate)
        add_t(t)
        add_body(np.asarray(out.body_position, dtype=float))
        add_sheave(disp)
        add_payout(payout)
        add_setpoint(setpoint.payout)
        # set while the model runs (a failed step raised above)
        assert out.tension is not None and out.top_angle is not None
        add_angle(out.top_angle)  # the model's, as outputs() read it (not stepped since)
        add_tension(out.tension)  # the model's top tension at t_k, as outputs() read it
        if k == steps:
            break
        if not loop.step():
            failure = loop.failure
            text = failure.message if failure is not None else "step failed"
            raise SimulationBlowUp(t, text + yielding_drum(winch, loop.model, rate))
        if progress is not None and (k % 500 == 0 or time.perf_counter() >= next_report):
            progress(t / duration)
            next_report = time.perf_counter() + PROGRESS_PERIOD_S
    trace.slack = tuple(loop.slack.so_far())
    trace.problems += held.problems(method, steps + 1)
    trace.problems += nominal_angle_off(compensator.config, steady.top_angle_deg)
    trace.problems += undersized(winch, trace)
    steady_keys = {
        "trail_m": steady.trail_m,
        "depth_m": steady.depth_m,
        "top_angle_deg": steady.top_angle_deg,
        "top_tension_n": steady.top_tension_n,
    }
    return steady_keys, trace


#: Largest ratio of the line's inertia along the payout to the simulated drive's reflected inertia
#: that the lockstep coupling of drum and line represents at ``sim.step_period`` =
#: :data:`DRUM_LINE_STEP_S` (docs/simulator.md, "Known limits"; scripts/drum_line_study.py).
#: Measured on preliminary_winch lines of 250-1500 m (line pull and power unlimited, 60 s) at twice
#: the links the mesh-dynamics check passes: up to 1.16 the areas follow those of ratio 0.3 on the
#: same line (Simplified Sheave drive/ideal 0.66-0.97, `none` 0.98-1.17, rising smoothly as the
#: lighter drive gives) and the top tension's 50 Hz chatter stays within 23 % of the mean tension
#: (6-11 % at 0.3-0.5); from 1.29 (1500 m) and 1.33 (800 m) it is 49-61 % and the mean tension
#: rises, from 2.4 the areas go wrong (1.8-3x). (The 0.8 set before was measured on 20-link
#: meshes the mesh check now refuses.)
DRUM_LINE_RATIO_MAX = 1.2
#: The lockstep step (s) at which :data:`DRUM_LINE_RATIO_MAX` was measured (the default).
DRUM_LINE_STEP_S = 0.01
#: The largest ratio at any other ``sim.step_period``: the exchange's edge moves down both ways.
#: 800 m, the 50 Hz chatter over the mean tension at ratio 0.77 / 1.16: 11 / 21 % at 0.01 s; at
#: 0.005 s 62 / 63 % with the mean +4 / +24 % (right up to 0.46-0.49: 13-19 %, the mean
#: unchanged; 0.62 29 %); at 0.02 s 1.16 has the mean +8 % and Simplified Sheave 1.6x its area at
#: 0.77, which is right. Only these two other steps were measured.
DRUM_LINE_RATIO_MAX_OTHER_STEP = 0.5


def check_winch_on_tow(winch: Winch, model: TowModel, tension: float,
                       step_period: float = DRUM_LINE_STEP_S) -> None:
    """ScenarioError (one line) if the simulated winch cannot run the settled tow of ``model``
    (top tension ``tension`` N, lockstep step ``step_period`` s): it cannot hold the line
    (:meth:`Winch.check_holds`: dragged out at once), or it is a drive too light for the line
    (:func:`check_drum_line_coupling`). The checks ``tow batch`` and ``tow launch``'s preflight
    both make before a run."""
    winch.check_holds(tension)
    check_drum_line_coupling(winch, model.line_inertia, step_period)


def drum_line_ratio_max(step_period: float) -> float:
    """The largest line-over-drum inertia ratio accepted at the lockstep step ``step_period`` s:
    :data:`DRUM_LINE_RATIO_MAX` at the measured :data:`DRUM_LINE_STEP_S`, else
    :data:`DRUM_LINE_RATIO_MAX_OTHER_STEP`."""
    if math.isclose(step_period, DRUM_LINE_STEP_S, rel_tol=1e-9):
        return DRUM_LINE_RATIO_MAX
    return DRUM_LINE_RATIO_MAX_OTHER_STEP


def check_drum_line_coupling(winch: Winch, line_inertia: float,
                             step_period: float = DRUM_LINE_STEP_S) -> None:
    """ScenarioError (one line, key ``winch.drive.mass``) if the line's inertia along the payout
    (``line_inertia`` kg, :attr:`TowModel.line_inertia` of the settled tow) is
    :func:`drum_line_ratio_max` (of the lockstep step ``step_period`` s) or more of the ``drive``
    model's reflected inertia: the simulated drum moves on the tension of the last lockstep step,
    and against a line that heavy the two oscillate against each other (a 50 Hz chatter of the
    top tension of half the tension and more, its mean drifting up, then wrong areas), which a
    real drum and line, moving as one, do not. The DC motor is not refused: its back-EMF damps
    the exchange (the flume's motor ran at 4x the ratio to within 0.8x of the ideal winch's
    area)."""
    if not winch.is_drive:
        return
    drum = winch.reflected_mass
    ratio = line_inertia / drum
    most = drum_line_ratio_max(step_period)
    if ratio < most:
        return
    other = ("" if most == DRUM_LINE_RATIO_MAX else
             f", sim.step_period: {DRUM_LINE_STEP_S:g} (where {DRUM_LINE_RATIO_MAX:g}x is accepted)")
    raise ScenarioError(
        f"the line's inertia along the payout ({line_inertia:.4g} kg, cable and body) is {ratio:.2f}x "
        f"the drive's reflected {drum:.4g} kg: the simulator couples drum and line one step apart, "
        f"and from {most:g}x at sim.step_period {step_period:g} s they oscillate against each "
        "other, which a real winch does not (docs/simulator.md, \"Known limits\"); give the drive "
        f"winch.drive.mass >= {_round_up(line_inertia / most):g} kg (with winch.drive.line_pull_max "
        f"and .power_max to match){other}, or use winch.model: ideal", key="winch.drive.mass")


def _round_up(x: float, digits: int = 3) -> float:
    """``x`` > 0 rounded up to ``digits`` significant digits (a suggested value that passes)."""
    unit = 10.0 ** (math.floor(math.log10(x)) - digits + 1)
    return math.ceil(x / unit * (1.0 + 1e-12)) * unit


def yielding_drum(winch: Winch, model: TowModel, rate: float) -> str:
    """The cause to add to a blow-up (``"; ..."``) when the line had driven the drum out past the
    winch's speed limit (``rate`` m/s, the last ``/winch/state``), else ``""``.

    The simulated drum moves on the tension of the last lockstep step (``M a = F_m + F_t``), and
    the rigid-link line answers a payout acceleration ``a`` at once with ``-m_line a``
    (:attr:`TowModel.line_inertia`). One step apart, the pair overshoots step against step when
    ``m_line`` is large against the drum's reflected ``M``, or when a tension spike (the jolt of a
    motion that starts moving, long lines) drives the drum far past its line pull: seen with the
    600 kg ``preliminary_winch`` drive on lines of 300 m and more (docs/simulator.md, "Known
    limits"). A real drum and line move as one; this coupling does not represent it."""
    limit = winch.speed_limit
    if not (abs(rate) > limit and math.isfinite(rate)):
        return ""
    line, drum = model.line_inertia, winch.reflected_mass
    return (f"; the line drove the drum out at {rate:.3g} m/s, past the winch's {limit:.3g} m/s: "
            f"the line's inertia ({line:.4g} kg, cable and body) is {line / drum:.2g}x the drum's "
            f"reflected {drum:.4g} kg, and the simulated drum and line, coupled one step apart, "
            "cannot hold that; use winch.model: ideal, a drive sized for this line "
            "(winch.drive.mass, .line_pull_max) or fade the motion in (sim.build_up_time)")


def with_settled_angle(params: Params, settled_deg: float) -> Params:
    """``params`` with ``compensator.nominal_tow_angle_deg: auto`` replaced by ``settled_deg``,
    the settled top angle of the scenario's tow (deg, ``TowModel.settle``); unchanged otherwise.
    The same float goes to the nodes of ``tow launch`` (as ``-p``), so graph and batch agree."""
    if params.get(NOMINAL_KEY) != AUTO_ANGLE:
        return params
    return {**params, NOMINAL_KEY: float(settled_deg)}


#: How far (deg) ``compensator.nominal_tow_angle_deg`` may sit from the settled top angle before
#: a run says so: the default band of the ``shift`` estimate, inside which the slow mean angle of
#: a steady tow wanders (docs/compensation-laws.md).
NOMINAL_ANGLE_TOLERANCE_DEG = 1.0

#: Start of the problem line :func:`nominal_angle_off` adds (``tow batch`` prints it as a warning).
NOMINAL_OFF = "the law's nominal tow angle"
HELD = "the compensator held"


class Holds:
    """The compensator's safe holds over a run (a setpoint with ``holding``: an input it could
    not use, tow_compensation.compensator "Safe behaviour"): how many, and the first message of
    the ERROR or STALE that caused each kind. A hold keeps the payout where it was, so the run's
    area is not the law's; without this a run that held for half its steps read as the law's
    result with no word (the rigorous laws on a stopped tow's line past the vertical)."""

    def __init__(self) -> None:
        self.count = 0
        self.first_t: float | None = None
        self.causes: dict[str, str] = {}  # input -> its first message
        self.edge_count = 0  # setpoints refused at the payout envelope's edge
        self.edge_first: tuple[float, str] | None = None  # (t s, message) of the first

    def add(self, setpoint: Any) -> None:
        self.count += 1
        if self.first_t is None:
            self.first_t = float(setpoint.t)
        for h in setpoint.health:
            if h.level >= Level.ERROR and h.name.startswith("input ") and h.name not in self.causes:
                self.causes[h.name] = h.message

    def at_edge(self, setpoint: Any) -> None:
        """A setpoint at an edge of the payout envelope: counted if the law's was refused there
        (the compensator's ``setpoint`` ERROR with ``refused_payout_m``), not if the law asked
        for the edge itself."""
        for h in setpoint.health:
            if h.name == SETPOINT_NAME and h.level >= Level.ERROR and "refused_payout_m" in h.values:
                self.edge_count += 1
                if self.edge_first is None:
                    self.edge_first = (float(setpoint.t), h.message)
                return

    def problems(self, method: str, steps: int) -> list[str]:
        """A problem line (``HELD ...``) when any setpoint held, and one when the law's setpoint
        was refused at the payout envelope's edge; else none."""
        lines = []
        if self.count:
            why = "; ".join(self.causes.values()) or "stale input"
            lines.append(f"{HELD} the {method} setpoint at {self.count} of {steps} steps "
                         f"({100.0 * self.count / steps:.1f} %, from t = {self.first_t:.2f} s): "
                         f"{why}; the area is not the law's")
        if self.edge_first is not None:
            t, first = self.edge_first
            lines.append(f"{HELD} the {method} setpoint at the payout envelope's edge at "
                         f"{self.edge_count} of {steps} steps ({100.0 * self.edge_count / steps:.1f} %, "
                         f"from t = {t:.2f} s; first: {first}); the area is not the law's")
        return lines


def nominal_angle_off(config: CompensatorConfig, settled_deg: float) -> list[str]:
    """``[line]`` when the law rests on theta0 (:attr:`CompensatorConfig.uses_nominal_angle`) and
    ``compensator.nominal_tow_angle_deg`` is more than :data:`NOMINAL_ANGLE_TOLERANCE_DEG` from
    this tow's settled top angle ``settled_deg``; ``[]`` otherwise. A scenario's theta0 is the
    settled angle of *its* tow: an override of the tow (``cable.length``, ``flow.speed``, the body)
    moves the settled angle, and the law then pays out for a line that is not there. Said, not
    corrected: a wrong theta0 is also what a study of it sets on purpose
    (``preliminary_speed_change``)."""
    if not config.uses_nominal_angle:
        return []
    theta0 = math.degrees(config.geometry.nominal_tow_angle)
    off = theta0 - settled_deg
    if abs(off) <= NOMINAL_ANGLE_TOLERANCE_DEG:
        return []
    return [f"{NOMINAL_OFF} {NOMINAL_KEY} = {theta0:.4g} deg is {abs(off):.1f} deg "
            f"{'above' if off > 0 else 'below'} this tow's settled top angle {settled_deg:.1f} deg"
            f"; the law compensates for a line at the wrong angle: set "
            f"-p {NOMINAL_KEY}:={settled_deg:.1f} if the tow is meant to be steady"]


#: Start of the problem line :func:`undersized` adds (``tow batch`` also prints it as a warning).
UNDERSIZED = "payout demand exceeds the drive"


def undersized(winch: Winch, trace: RunTrace) -> list[str]:
    """``[line]`` when the run's payout setpoints asked the winch for more than its limits
    (docs/winch.md, "Sizing"), naming each and how long the winch was at a limit; ``[]``
    otherwise or for the ``ideal`` model. The ``drive`` model: speed, acceleration, line pull,
    power (``tow_compensation.drive.payout_demand``); the DC motor: speed, armature current and
    voltage (``tow_compensation.dc_motor.motor_demand``). The demand is the setpoint history's,
    with the run's top tension, so it says what the law asked, whatever the winch then managed."""
    backend = winch.backend
    if backend is None or len(trace.t) < 3:
        return []
    t, setpoint, tension = np.asarray(trace.t), np.asarray(trace.setpoint), np.asarray(trace.tension)
    if isinstance(backend, DriveBackend):
        params = winch.config.drive
        short = shortfalls(payout_demand(t, setpoint, tension, params.mass), params)
        limited = {k: total for k, (total, _) in backend.saturation().items() if total > 0.0}
        run, what = backend.time, "the drive was"
    elif isinstance(backend, DcMotorBackend):
        cfg = winch.config
        short = motor_shortfalls(motor_demand(t, setpoint, tension, cfg.motor), cfg.motor,
                                 cfg.current_max, cfg.rate_max)
        limited, run, what = winch.limited_seconds(), winch.t, "the motor was"
    else:
        return []
    if not short:
        return []
    run = max(run, 1e-12)
    at_limit = ", ".join(f"{k.replace('_', ' ')} {100 * v / run:.0f}%" for k, v in limited.items())
    tail = f"; {what} at its limits: {at_limit} of the run" if at_limit else ""
    return [f"{UNDERSIZED} (the winch is undersized for this motion; docs/winch.md, \"Sizing\"): "
            f"{'; '.join(short)}{tail}"]


def summarise(
    method: str,
    trace: RunTrace,
    steady: dict[str, Any],
    *,
    settle_s: float,
    coverage: float,
    wall_s: float,
) -> dict[str, Any]:
    """One ``runs[]`` entry of the docs/design.md results object from a trace. Its problems
    are the trace's plus a ``slack line: ...`` line when the first link was in compression for
    ``tow_sim.slack.SLACK_MIN_S`` or longer in an episode ending after ``settle_s``
    (:func:`tow_sim.slack.slack_problem`)."""
    a = trace.arrays()
    keep = a["t"] >= settle_s
    if keep.sum() < 10:
        raise ScenarioError(
            f"only {int(keep.sum())} samples after the {settle_s} s settling interval; "
            "run longer or settle less"
        )
    body = a["body"][keep]
    sheave = a["sheave"][keep]
    ell = metric_ellipse(body[:, [0, 2]], coverage=coverage)
    slack = slack_problem(list(trace.slack), settle_s, float(steady.get("top_tension_n", 0.0)))
    return {
        "method": method,
        "ellipse_area_m2": float(ell.area_m2),
        "coverage": float(ell.coverage),
        "towfish_pp_x_m": float(np.ptp(body[:, 0])),
        "towfish_pp_z_m": float(np.ptp(body[:, 2])),
        "sheave_pp_x_m": float(np.ptp(sheave[:, 0])),
        "sheave_pp_z_m": float(np.ptp(sheave[:, 2])),
        "payout_pp_m": float(np.ptp(a["payout"][keep])),
        "samples": int(keep.sum()),
        "sim_s": float(a["t"][-1]),
        "settle_s": float(settle_s),
        "wall_s": float(wall_s),
        "steady": steady,
        "problems": list(trace.problems) + ([slack] if slack else []),
        **({"ellipse_note": ell.note} if ell.note else {}),
    }


def run_batch(
    scenario_name: str,
    methods: Sequence[str],
    duration: float,
    *,
    settle_s: float | None = None,
    coverage: float = 0.95,
    progress: bool = False,
    overrides: Params | None = None,
    name_source: bool = True,
) -> dict[str, Any]:
    """The docs/design.md results object for ``methods`` on one scenario. ``settle_s`` None: the
    default settling interval (``tow_analysis.ellipse.resolve_settle``: at least the motion's
    build-up, ``sim.build_up_time``; a shrunk one, or a requested one that ends inside the
    build-up, is noted in each run's ``problems`` and on stderr). ``overrides``: scenario keys
    replacing the file's (``-p KEY:=VALUE``, :func:`tow_common.scenario.parse_overrides`).
    ``name_source``: a refused value names the file or ``-p`` it came from
    (:meth:`~tow_common.scenario.ScenarioError.with_source`); ``tow sweep``'s cells, whose
    overrides are the spec's key sets, not ``-p``, keep the bare ``KEY: what``."""
    scenario = load_scenario(scenario_name, overrides)
    try:
        return _run_methods(scenario, methods, duration, settle_s=settle_s, coverage=coverage,
                            progress=progress)
    except ScenarioError as exc:
        if not name_source:
            raise
        raise exc.with_source(scenario, overrides) from exc


def _run_methods(
    scenario: Scenario,
    methods: Sequence[str],
    duration: float,
    *,
    settle_s: float | None,
    coverage: float,
    progress: bool,
) -> dict[str, Any]:
    """:func:`run_batch` on a loaded scenario."""
    build_up = SimNodeConfig.from_params(scenario.params("tow_sim")).build_up_time
    settle, shrunk = resolve_settle(settle_s, duration, build_up)
    # the tow's own refusals (a mesh too coarse for the motion, a line that would go slack, ...)
    # before any warning: a refused tow is one line (the static solve is kept: simulate reuses it)
    mesh = TowModel.from_params(scenario.params("tow_sim")).mesh_warning
    if shrunk and progress:
        print(f"tow batch: warning: {shrunk}", file=sys.stderr)
    if mesh and progress:
        print(f"tow batch: warning: {mesh}", file=sys.stderr)
    coarse = coarse_top(scenario.params("tow_sim"))
    if coarse and progress:
        print(f"tow batch: warning: {coarse}", file=sys.stderr)
    runs = []
    for method in methods:
        start = time.perf_counter()

        def report(frac: float, method: str = method, start: float = start) -> None:
            end = "" if sys.stderr.isatty() else "\n"
            left = time_left(frac, time.perf_counter() - start)
            print(f"\r  {method:<22} {100 * frac:5.1f}%{left}", end=end, file=sys.stderr,
                  flush=True)

        try:
            steady, trace = simulate(scenario, method, duration,
                                     progress=report if progress else None)
        except SimulationBlowUp as exc:
            raise _method_failed(exc, method, methods) from exc
        wall = time.perf_counter() - start
        runs.append(summarise(method, trace, steady, settle_s=settle, coverage=coverage, wall_s=wall))
        if coarse:
            runs[-1]["problems"].insert(0, coarse)
        if mesh:
            runs[-1]["problems"].insert(0, mesh)
        follower = short_follower(scenario, method)
        if follower:
            runs[-1]["problems"].insert(0, follower)
        if shrunk:
            runs[-1]["problems"].insert(0, shrunk)
        if progress:
            for line in runs[-1]["problems"]:
                if line.startswith((UNDERSIZED, NOMINAL_OFF, HELD, SHORT_FOLLOWER, SLACK_LINE)):
                    print(f"\rtow batch: warning: {method}: {line}", file=sys.stderr)
            area = runs[-1]["ellipse_area_m2"]
            print(f"\r  {method:<22} done in {wall:6.1f} s, ellipse {area:.4g} m^2", file=sys.stderr)
    return {"scenario": scenario.name, "runs": runs}


COARSE_TOP = "the settled line bends"
#: Largest bend (deg) between the first two links of the settled line before the top angle is
#: called a chord of a coarse mesh (the shipped scenarios bend 0.04-0.9 deg there).
TOP_BEND_DEG = 2.0


def _link_angles_deg(x: np.ndarray) -> np.ndarray:
    """Angle of each link below the horizontal going aft (deg), as TowModel.top_angle."""
    d = np.diff(x, axis=0)
    return np.degrees(np.arctan2(-d[:, 2], -d[:, 0]))


def coarse_top(p: Params) -> str | None:
    """A problem line when the settled line's first link is a chord of a sharp bend, else None.

    The top angle (what the angle sensor reads, what ``compensator.nominal_tow_angle_deg: auto``
    takes and what the rigorous laws use) is the first link's angle. Where the line bends
    sharply near the tow point, a light line climbing out of the water as a catenary of
    ``a = H / w_air`` (200 m of 6 cm hose at 2.5 m/s to a sheave 2.5 m up: ``a`` = 42 m, tangent
    19.4 deg at the sheave), a long first link is a chord of that bend: 10 m links give
    13.6 deg, 40 links 17.0, 80 links 18.6, 160 links 19.4. So when the first two links differ
    by more than ``TOP_BEND_DEG``, the line names the bend and the top angle at 2 and 4 times
    ``cable.links`` (two static solves, only then)."""
    cfg = TowConfig.from_params(p)
    model = TowModel(cfg)
    angles = _link_angles_deg(model.node_positions)
    if angles.size < 2 or abs(angles[0] - angles[1]) <= TOP_BEND_DEG:
        return None
    finer = []
    for n in (2 * cfg.links, 4 * cfg.links):
        try:
            finer.append(f"{n} links {math.degrees(TowModel(replace(cfg, links=n)).top_angle):.1f} deg")
        except TowError:
            finer.append(f"{n} links not settled")
    return (f"{COARSE_TOP} {abs(angles[0] - angles[1]):.1f} deg between its first two links "
            f"(first {angles[0]:.1f} deg, second {angles[1]:.1f} deg): the top angle the sensor, "
            f"the rigorous laws and nominal angle auto take is a chord of {cfg.link_length:.3g} m "
            f"there ({', '.join(finer)}); raise cable.links until it settles")


#: Start of the problem line :func:`short_follower` adds (``tow batch`` prints it as a warning).
SHORT_FOLLOWER = "the angle sensor reads a first link"
#: The paper's mesh: its first link is the angle sensor's arm the laws were designed on.
PAPER_LINKS = 20


def short_follower(scenario: Scenario, method: str) -> str | None:
    """A problem line when ``method`` feeds the measured angle back unfiltered
    (``compensator.angle_estimator: measured``, a Rigorous law) from a first link shorter than
    the paper's 20-link mesh gives, and ``sensor.angle.length`` is not set; else None.

    The default sensor reads the first link's angle (tow_sim.angle_sensor, "Which angle is
    true"), and a shorter first link whips more with every transverse wave: Rigorous Sheave on
    ``preliminary`` is 2.4e-4 m^2 at 20 links and 6.5e-2 at 80 (its compensation lost), while with
    a 2 m arm it is 2.5 / 2.7e-4 at 20 / 80 links. The ``mean`` and ``shift`` estimates low-pass
    the angle (``mean``: +21 % from 20 to 80 links; ``shift`` follows Simplified Sheave)."""
    if method not in NEEDS_ANGLE:
        return None
    sim = scenario.params("tow_sim")
    law = scenario.params(node_for(method))
    if "sensor.angle.length" in sim or law.get("compensator.angle_estimator", "measured") != "measured":
        return None
    cfg = TowConfig.from_params(sim)
    if cfg.links <= PAPER_LINKS:
        return None
    paper_arm = cfg.length / PAPER_LINKS
    return (f"{SHORT_FOLLOWER} of {cfg.link_length:.3g} m ({cfg.links} links), shorter than the "
            f"paper's 20-link {paper_arm:.3g} m: it whips more the shorter it is, and a law fed back "
            "that angle does not converge with cable.links (preliminary's Rigorous Sheave: "
            "2.4e-4 m^2 at 20 links, 6.5e-2 at 80); set sensor.angle.length "
            f"(e.g. {paper_arm:.3g}, a follower of a fixed arm) or compensator.angle_estimator: mean")


#: Wall seconds between progress reports of a slow run at most (a fast one reports every 500
#: steps of ``sim.step_period``, 5 simulated s by default, as before).
PROGRESS_PERIOD_S = 2.0


def time_left(frac: float, elapsed: float) -> str:
    """``"  (about 3.2 min left)"``: the wall time left of a run ``frac`` done after ``elapsed``
    wall s, extrapolated at the rate so far, ``elapsed (1 - frac) / frac``; ``""`` before 5 s of
    wall time (a fast run: nothing to wait for) or before any progress. In s below 2 min, min
    below 2 h, else h: a fine mesh of a thin line (flume_46cm at 400 links: a stable step of
    ~0.3 us) runs for hours, and its percentage alone moves too slowly to show that."""
    if elapsed < 5.0 or not frac > 0.0:
        return ""
    left = elapsed * (1.0 - frac) / frac
    if left < 120.0:
        return f"  (about {left:.0f} s left)"
    if left < 7200.0:
        return f"  (about {left / 60.0:.1f} min left)"
    return f"  (about {left / 3600.0:.1f} h left)"


def _method_failed(exc: SimulationBlowUp, method: str, methods: Sequence[str]) -> SimError:
    """A blow-up of one method of a batch as one line naming that method, those that finished
    before it (their results are not printed: the table needs every run) and those not run
    (``-`` for none), so a user of ``--method all`` knows which law failed and what to run alone."""
    done = list(methods[: methods.index(method)])
    rest = list(methods[methods.index(method) + 1:])
    tail = ""
    if done or rest:
        tail = (f" (methods finished before it: {', '.join(done) or '-'}; not run: "
                f"{', '.join(rest) or '-'})")
    return SimError(f"{method}: {exc}{tail}")


def format_table(result: dict[str, Any]) -> str:
    """A plain-text table of a results object, with reductions against ``none``."""
    runs = result["runs"]
    ref = next((r["ellipse_area_m2"] for r in runs if r["method"] == "none"), None)
    lines = [
        f"scenario {result['scenario']}",
        f"{'method':<22}{'ellipse m^2':>13}{'reduction':>11}{'pp x m':>9}{'pp z m':>9}{'wall s':>8}",
    ]
    for r in runs:
        red = "" if ref in (None, 0) else f"{100 * (1 - r['ellipse_area_m2'] / ref):10.1f}%"
        lines.append(
            f"{r['method']:<22}{r['ellipse_area_m2']:>13.4g}{red:>11}"
            f"{r['towfish_pp_x_m']:>9.3f}{r['towfish_pp_z_m']:>9.3f}{r['wall_s']:>8.1f}"
        )
    if runs:
        s = runs[0]["steady"]
        lines.append(
            f"steady tow: trail {s['trail_m']:.2f} m, depth {s['depth_m']:.2f} m, "
            f"top angle {s['top_angle_deg']:.1f} deg, top tension {s['top_tension_n']:.1f} N"
        )
    return "\n".join(lines)


def add_override_option(parser: argparse.ArgumentParser) -> None:
    """``-p KEY:=VALUE`` (repeatable) into ``args.param``: the one ``-p`` option of ``tow batch``,
    ``tow launch`` and ``tow sweep`` (parsed by :func:`tow_common.scenario.parse_overrides`)."""
    parser.add_argument("-p", "--param", action="append", default=[], metavar="KEY:=VALUE",
                        help="override a scenario key (ROS syntax, the value typed as YAML); repeatable")


def main(argv: Sequence[str] | None = None) -> int:
    """``tow batch SCENARIO [--method M|all] [--duration S] [-p KEY:=VALUE ...] [--json]``."""
    parser = argparse.ArgumentParser(prog="tow batch", description=__doc__.splitlines()[0])
    parser.add_argument("scenario", help="shipped scenario name or path to a scenario YAML")
    parser.add_argument(
        "--method", default="all", help=f"one of {', '.join(METHODS)}, a comma list, or all"
    )
    parser.add_argument("--duration", type=float, default=60.0, help="simulated seconds (default 60)")
    parser.add_argument("--settle", type=float, default=None,
                        help=f"seconds excluded at start (default {DEFAULT_SETTLE_S:g}, half the run if "
                             "that is shorter than twice it)")
    parser.add_argument("--coverage", type=float, default=0.95, help="ellipse coverage (default 0.95)")
    parser.add_argument("--json", action="store_true", help="print the docs/design.md results object")
    add_override_option(parser)
    args = parser.parse_args(argv)
    try:
        methods = expand_methods(args.method)
        result = run_batch(
            args.scenario, methods, args.duration, settle_s=args.settle,
            coverage=args.coverage, progress=True, overrides=parse_overrides(args.param),
        )
    except (TowError, ValueError) as exc:
        print(f"tow batch: {exc}", file=sys.stderr)
        return 2
    print(json.dumps(result, indent=2) if args.json else format_table(result))
    return 0
