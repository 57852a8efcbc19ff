"""Winch: the paper's PD position loop at 1 kHz on a drum encoder, over a pluggable plant.

Paper section IV: "a fast-responding PD controller ... at a sampling rate of 1 kHz ... The
controller output is provided as a PWM signal ranging from 0 to 1, while the winch system output
was measured in encoder counts with a resolution of 720 counts per revolution" (gains: Table 3).

Control law, evaluated once per tick ``k`` (``dt = 1 / winch.control_rate``)::

    c_k   = encoder count of the drum (integer, + = payout)
    e_k   = round(r_k / q) - c_k                           position error, whole counts (q = m/count)
    v_k   = lowpass((c_k - c_{k-1}) / dt)                  measured speed, counts/s
    duty  = kp e_k + kd (vr_k / q - v_k) + kff V_ss(vr_k) / V_supply
    duty  = clip(duty, -1, 1);  V = duty V_supply          sign-magnitude PWM: |duty| is the
                                                           paper's 0..1 signal, sign the direction

Interpretation of Table 3's unitless gains (ASSUMPTION, docs/winch.md): ``kp`` is duty per count
of error, ``kd`` duty per count/s of error rate. The derivative acts on the error rate
``vr - v`` where the reference rate ``vr`` is the setpoint's velocity field (not a differentiated
setpoint), so a step causes no derivative kick. ``kff`` (``winch.velocity_feedforward``, 0 by
default: the paper's loop is PD only) adds the voltage ``V_ss`` that holds the reference speed
against back-EMF and friction. The duty is then limited so that the quasi-static armature current
``|V - Ke w| / R`` stays within ``winch.current_max`` and the drive stops pushing beyond
``winch.rate_max``. ``r_k`` is the guarded reference (see :class:`Winch`). The plant is a
:class:`~tow_compensation.winch_backend.WinchBackend`; the default
:class:`~tow_compensation.dc_motor.DcMotorBackend` integrates the motor exactly between ticks.

``winch.model: ideal`` skips controller and plant: the payout *is* the guarded reference (the
paper's section III, "does not account for any delays or dynamics associated with the winch").

``winch.model: drive`` is a ship-scale AHC winch (:mod:`tow_compensation.drive`): the same
reference generator and position PD, in SI units, command a velocity-controlled drive::

    v_c  = kp_d (r - y) + kd_d (vr - v) + kv vr                  speed reference, m/s
    F_ff = ka M clip(a_r, +-a_max) - kt F_meas                    torque feed-forward, N (line)

with ``kp_d`` 1/s, ``kd_d`` - (``winch.drive.kp``, ``.kd``), ``y`` and ``v`` the encoder payout
(m) and speed (m/s), ``M`` the drive's reflected inertia (kg), ``a_r`` the reference acceleration
(m/s^2) and ``F_meas`` the measured line tension (N, + pulls cable out).

Feed-forward (``winch.feedforward``: ``none`` = the paper's PD, ``velocity``,
``velocity_acceleration``; ``winch.tension_feedforward``), both models:

- ``kv`` = ``winch.velocity_feedforward`` (default 1 with ``velocity*``, else 0). DC motor: the
  voltage ``V_ss(vr)`` above; drive: ``vr`` added to the speed reference. With feed-forward on, the
  reference also moves along the setpoint's rate between setpoints,
  ``r(t) = r_k + vr_k (t - t_k)`` (the compensator's setpoint carries its rate), instead of holding
  ``r_k`` for the whole setpoint period.
- ``ka`` = 1 with ``velocity_acceleration``. ``a_r`` is derived here from the rates of consecutive
  accepted setpoints, ``(vr_k - vr_{k-1}) / (t_k - t_{k-1})`` (the acceleration half a setpoint
  period ago), optionally low-passed (``winch.acceleration_filter``, s); in a hold or catch-up it
  is the reference generator's own. DC motor: ``+ R J a_r / (per_rad Kt V_supply)`` duty (the
  voltage of the current that accelerates the rotor); drive: ``M a_r``.
- ``kt`` = 1 with ``winch.tension_feedforward``: the newest tension sample stamped at or before the
  tick (a load cell at the sheave; the simulator's ``/tow/angle`` effort), if it is at most
  ``winch.tension_timeout`` s old; otherwise no tension feed-forward and ``tension`` WARN. DC
  motor: ``- R F r / (G Kt V_supply)`` duty (the stall current that holds ``F``); drive: ``-F``.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from enum import Enum

from tow_common.health import Health, Level
from tow_common.scenario import Params, ScenarioError, get_bool, get_float, get_str
from tow_compensation.dc_motor import DcMotorBackend, MotorParams
from tow_compensation.drive import LIMITS, DriveBackend, DriveParams
from tow_compensation.spike_guard import KEEPS_SPIKING, BurstGuard, SpikeLog
from tow_compensation.winch_backend import WinchBackend
from tow_compensation.winch_stability import (
    analysis_tick,
    dc_motor_plant,
    drive_plant,
    largest_stable_kp,
    position_loop,
)

MODELS = ("dc_motor", "ideal", "drive")
#: Smallest jump of the load cell's tension off the straight line through its last two samples
#: called a spike, as a share of the tension's own level (its exponential mean over
#: ``spike_guard.SCALE_TIME``; 8 sigma of the stream's residual above it): a change of the whole
#: tension in one sample (``tow_compensation.spike_guard.BurstGuard``). Only the tension
#: feed-forward's samples pass the guard (``winch.tension_feedforward``); the plant is not touched.
TENSION_SPIKE_RATIO = 1.0
#: Samples in a row the tension guard holds before it takes an excursion as real: one. Every held
#: sample delays the feed-forward of a real change beyond the floor (a snap load, a line taking its
#: load: what the feed-forward is for) by a sample; a 20 kN step on a drive holding 0 m
#: (test_winch_drive.py) gave 2.57 mm with the feed-forward off, 0.74 mm on, 0.77 mm on with this
#: guard, and 2.57 mm again with a reach of 10 samples (0.1 s). A longer burst is taken as it came
#: and reported (``tension`` WARN).
TENSION_SPIKE_REACH = 1
#: Off switch of the tension guard for studies (scripts/angle_tension_spikes.py --guards off).
TENSION_GUARD = True
#: ``winch.feedforward``: the paper's PD only, + setpoint rate, + setpoint rate and acceleration.
FEEDFORWARDS = ("none", "velocity", "velocity_acceleration")
#: A drive limit active within this many seconds keeps ``drive`` at WARN, s.
SATURATION_WINDOW = 1.0

#: Named PD gain sets, (kp duty/count, kd duty/(count/s)); see docs/winch.md.
GAIN_SETS: dict[str, tuple[float, float]] = {
    # Paper Table 3.
    "table3": (0.0067, 0.00049),
    # Tuned here (not from the paper) for the paper's stated 90% rise time of 0.12 s on 2-5 mm
    # steps with the 12 V default supply and the simulated loop (bench_winch_response.py).
    "tuned_0p12s": (0.022, 0.0011),
}

#: Ticks over which the reported payout rate is differenced (10 ms at 1 kHz).
RATE_WINDOW_TICKS = 10

#: The payout envelope by default (docs/winch.md, "Payout envelope"): +-min(DEFAULT_PAYOUT_LIMIT,
#: PAYOUT_STROKE_FRACTION * cable.length) m. An AHC winch strokes a fraction of the deployed line;
#: a fixed +-5 m let a 1.2 m flume line be commanded 5 m out.
DEFAULT_PAYOUT_LIMIT = 5.0
PAYOUT_STROKE_FRACTION = 0.25
#: The keys (and default) that bound the envelope, for messages.
ENVELOPE_KEYS = "winch.payout_min, winch.payout_max; default +-min(5 m, 0.25 cable.length)"


def payout_limits(p: Params) -> tuple[float, float]:
    """The payout envelope ``(winch.payout_min, winch.payout_max)`` m, checked (min < max, 0
    inside). Each defaults to ``-+min(5, 0.25 * cable.length)`` (``+-5`` without ``cable.length``).
    The winch and the compensator both enforce it (the compensator first, the winch as a second
    line of defence)."""
    limit = DEFAULT_PAYOUT_LIMIT
    if "cable.length" in p:
        cable = get_float(p, "cable.length", positive=True)
        limit = min(DEFAULT_PAYOUT_LIMIT, PAYOUT_STROKE_FRACTION * cable)
    lo = get_float(p, "winch.payout_min", -limit)
    hi = get_float(p, "winch.payout_max", limit)
    if lo >= hi:
        raise ScenarioError(f"must be below winch.payout_max ({hi}), got {lo}", key="winch.payout_min")
    if not lo <= 0.0 <= hi:
        raise ScenarioError(f"payout limits [{lo}, {hi}] must contain the start-up payout 0",
                            key="winch.payout_min")
    return lo, hi


class Mode(Enum):
    """What the reference generator does."""

    TRACK = "track"  # reference = (clamped) setpoint
    CATCH_UP = "catch_up"  # ramping from a hold to the setpoint, |rate| <= rate_max
    HOLD = "hold"  # braking at hold_deceleration, then holding position


#: The members as module names: the control tick reads them several times per step, and an
#: attribute of the enum class costs a few times a global (the same objects).
_TRACK, _CATCH_UP, _HOLD = Mode.TRACK, Mode.CATCH_UP, Mode.HOLD


@dataclass(frozen=True)
class WinchConfig:
    """All ``winch.*`` keys. Units: m, m/s, m/s^2, A, s, Hz; gains as in the module docstring."""

    model: str = "dc_motor"
    motor: MotorParams = field(default_factory=MotorParams)
    gain_set: str = "table3"
    kp: float = GAIN_SETS["table3"][0]
    kd: float = GAIN_SETS["table3"][1]
    control_rate: float = 1000.0
    velocity_feedforward: float = 0.0
    derivative_filter: float = 0.0
    feedforward: str = "none"
    tension_feedforward: bool = False
    tension_timeout: float = 0.1
    acceleration_filter: float = 0.0
    drive: DriveParams = field(default_factory=DriveParams)
    payout_min: float = -5.0
    payout_max: float = 5.0
    rate_max: float = 5.0
    current_max: float = 2.0
    setpoint_timeout: float = 0.5
    hold_deceleration: float = 2.0
    jump_margin: float = 0.002

    @staticmethod
    def from_params(p: Params) -> WinchConfig:
        """Read the ``winch.*`` keys; unknown values, and gains that make the position loop
        unstable (:func:`check_position_loop`), raise ScenarioError naming the key."""
        d = WinchConfig()
        gain_set = get_str(p, "winch.gain_set", d.gain_set, choices=tuple(GAIN_SETS))
        kp0, kd0 = GAIN_SETS[gain_set]
        feedforward = get_str(p, "winch.feedforward", d.feedforward, choices=FEEDFORWARDS)
        ff_default = 0.0 if feedforward == "none" else 1.0
        ff_raw = p.get("winch.velocity_feedforward", ff_default)
        if isinstance(ff_raw, bool):
            ff = 1.0 if ff_raw else 0.0
        else:
            ff = get_float(p, "winch.velocity_feedforward", ff_default, non_negative=True)
        payout_min, payout_max = payout_limits(p)
        config = WinchConfig(
            model=get_str(p, "winch.model", d.model, choices=MODELS),
            motor=MotorParams.from_params(p),
            gain_set=gain_set,
            kp=get_float(p, "winch.kp", kp0, non_negative=True),
            kd=get_float(p, "winch.kd", kd0, non_negative=True),
            control_rate=get_float(p, "winch.control_rate", d.control_rate, positive=True),
            velocity_feedforward=ff,
            derivative_filter=get_float(p, "winch.derivative_filter", d.derivative_filter, non_negative=True),
            payout_min=payout_min,
            payout_max=payout_max,
            rate_max=get_float(p, "winch.rate_max", d.rate_max, positive=True),
            current_max=get_float(p, "winch.current_max", d.current_max, positive=True),
            setpoint_timeout=get_float(p, "winch.setpoint_timeout", d.setpoint_timeout, positive=True),
            hold_deceleration=get_float(p, "winch.hold_deceleration", d.hold_deceleration, positive=True),
            jump_margin=get_float(p, "winch.jump_margin", d.jump_margin, non_negative=True),
            feedforward=feedforward,
            tension_feedforward=get_bool(p, "winch.tension_feedforward", d.tension_feedforward),
            tension_timeout=get_float(p, "winch.tension_timeout", d.tension_timeout, positive=True),
            acceleration_filter=get_float(p, "winch.acceleration_filter", d.acceleration_filter,
                                          non_negative=True),
            drive=DriveParams.from_params(p),
        )
        check_position_loop(config)
        return config

    @property
    def dt(self) -> float:
        """Control period, s."""
        return 1.0 / self.control_rate


def check_position_loop(config: WinchConfig) -> None:
    """ScenarioError (one line, key ``winch.kp`` or ``winch.drive.kp``) if the PD position loop of
    ``config`` is unstable (:mod:`tow_compensation.winch_stability`): the drum would oscillate by
    itself. The message gives the oscillation and the gain below which the loop is stable."""
    if config.model == "ideal":
        return
    tau = config.derivative_filter
    if config.model == "drive":
        d = config.drive
        plant = drive_plant(d, analysis_tick(config.dt, d.delay))
        kp, kd, kp_key, kd_key, unit = d.kp, d.kd, "winch.drive.kp", "winch.drive.kd", "1/s"
        context = (f"winch.drive.kd {d.kd:g}, winch.drive.delay {d.delay:g} s, winch.drive.bandwidth "
                   f"{d.bandwidth:g} Hz ({d.velocity_loop}), winch.control_rate {config.control_rate:g} Hz")
    else:
        plant = dc_motor_plant(config.motor, config.dt)
        kp, kd, kp_key, kd_key, unit = config.kp, config.kd, "winch.kp", "winch.kd", "duty/count"
        context = (f"winch.kd {config.kd:g} duty/(count/s), winch.derivative_filter {tau:g} s, "
                   f"winch.control_rate {config.control_rate:g} Hz and the motor's winch.* keys")
    poles = position_loop(plant, kp, kd, tau)
    if poles.stable:
        return
    limit = largest_stable_kp(plant, kp, kd, tau)
    way_out = (f"it is stable for {kp_key} below {limit:.3g} {unit}" if limit > 0.0
               else f"no {kp_key} makes it stable with {kd_key} {kd:g}: lower {kd_key}")
    raise ScenarioError(
        f"{kp:g} {unit} makes the winch's position loop unstable: the drum would oscillate by itself "
        f"at {poles.frequency:.3g} Hz, doubling every {math.log(2.0) / poles.growth:.3g} s (with "
        f"{context}); {way_out}", key=kp_key)


@dataclass(frozen=True)
class WinchState:
    """Winch read-out at time ``t`` (s).

    ``payout`` m (from the encoder; exact for ``ideal``), ``rate`` m/s (encoder counts differenced
    over 10 ms), ``effort`` N m (motor torque ``Kt i``), ``current`` A, ``health``. Extras:
    ``reference`` m (what the PD tracks), ``duty`` (signed, -1..1), ``mode``, and the plant's true
    ``true_payout`` m / ``true_rate`` m/s (NaN for a real drive).
    """

    t: float
    payout: float
    rate: float
    effort: float
    current: float
    health: list[Health]
    reference: float = 0.0
    duty: float = 0.0
    mode: str = Mode.TRACK.value
    true_payout: float = math.nan
    true_rate: float = math.nan


class SetpointClock:
    """Where a live setpoint goes on the winch's time line (node clock, s): by its stamp.

    On wall time the setpoints reach the winch with the latency and jitter of the middleware and
    the executor, and sometimes in bursts (a stalled executor upstream serves its backlog at
    once). Timed by arrival, ten setpoints 10 ms apart in their stamps arrive within a
    millisecond: the jump check (``winch.rate_max`` times the time between setpoints) then
    refuses a normal 1 m/s motion, and the derived acceleration divides by the jitter. So a
    setpoint is placed by its stamp: ``t_k = min(now, max(t_{k-1} + (s_k - s_{k-1}), now - lag))``,
    ``s`` the stamps, ``lag`` = half of ``winch.setpoint_timeout`` (a setpoint never placed further
    behind the clock, so a sensor clock slower than the node's cannot make a stream stale), never
    after ``now`` (so a fast one cannot place setpoints in the future). The stamps' spacing is
    kept, the stamps' clock need not be the node's (within ``input.max_stamp_offset``).
    A stamp before the previous one (out of order) is placed before it, so the winch refuses
    it (``stamp_backwards``: WARN, hold), and does not move the anchor. A stream whose stamps
    stepped back by more than ``lag`` (a restarted compensator, a clock stepped back upstream),
    or a node clock stepped back that far, starts again at ``now``. The first setpoint goes at
    ``now``: a burst that is the very first thing the winch receives is squeezed against the clock
    (the winch refuses its rest as a jump, then catches up). With a rate feed-forward, a setpoint
    placed behind the clock is extrapolated along its rate to the clock, as between any two
    setpoints.
    """

    def __init__(self, setpoint_timeout: float) -> None:
        self.lag = 0.5 * float(setpoint_timeout)  #: s, the furthest behind ``now`` a setpoint goes
        self._anchor: tuple[float, float] | None = None  # (stamp s, time s) of the last placed

    def place(self, stamp: float, now: float) -> float:
        """The time (s, node clock) for a setpoint stamped ``stamp`` (s) that arrived at ``now``."""
        anchor = self._anchor
        if anchor is None or not math.isfinite(stamp):
            t = now
        else:
            prev_stamp, prev_t = anchor
            ds = stamp - prev_stamp
            if ds < -self.lag or now < prev_t - self.lag:  # a new time line: start again at now
                t = now
            elif ds < 0.0:  # out of order: before the previous one, refused by the winch
                return prev_t + ds
            else:
                t = min(now, max(prev_t + ds, now - self.lag))
        if math.isfinite(stamp):
            self._anchor = (stamp, t)
        return t


class Winch:
    """PD winch at ``winch.control_rate`` over a backend; ``command`` then ``advance``.

    Setpoint guard (``command(..., t=stamp)``): a setpoint that is NaN/inf, or that moved from the
    last accepted one faster than ``winch.rate_max`` (plus ``winch.jump_margin``), is rejected;
    so is a stamp that goes backwards. If no valid setpoint arrives for ``winch.setpoint_timeout``
    s the setpoint is stale. In each case the reference brakes from the measured payout and rate
    at ``winch.hold_deceleration`` to a stop and holds there. When valid setpoints return, the
    reference catches up at most at ``rate_max`` and ``hold_deceleration`` (no jump), then tracks.
    A setpoint outside the payout envelope ``[payout_min, payout_max]`` (:func:`payout_limits`) is
    refused: the target is held at the edge, rate 0, and ``limits`` reports ERROR naming the keys
    (a second line of defence behind the compensator's own envelope). The rate is clamped to
    ``+-rate_max`` (WARN).
    ``command(..., t=None)`` is a direct command (no jump or stale check; used for
    characterisation): it steps the reference, except after a hold for a fault, where it catches up.
    """

    def __init__(self, config: WinchConfig, backend: WinchBackend | None = None) -> None:
        self.config = config
        self.motor = config.motor
        self.ideal = config.model == "ideal"
        self.is_drive = config.model == "drive"
        self.backend: WinchBackend | None = None
        self._q = self.motor.metres_per_count
        if self.is_drive:
            self.backend = backend if backend is not None else DriveBackend(config.drive, self._q)
        elif not self.ideal:
            self.backend = backend if backend is not None else DcMotorBackend(config.motor)
        # feed-forward (module docstring)
        self._extrapolate = config.feedforward != "none"
        self._accel_ff = config.feedforward == "velocity_acceleration"
        self._target_t = 0.0  # stamp of the target, s (the reference moves along its rate from it)
        self._target_accel = 0.0  # setpoint acceleration derived from the setpoint rates, m/s^2
        self._target_gap = 0.0  # the setpoint period it was derived over, s
        self._prev_setpoint: tuple[float, float] | None = None  # (stamp s, rate m/s) last accepted
        self._ref_accel = 0.0  # reference acceleration of this tick, m/s^2
        self._tension_samples: deque[tuple[float, float]] = deque(maxlen=8)  # (stamp s, N)
        self._tension_meas = math.nan  # the tension sample the last tick used, N (NaN: none)
        self._tension_age = math.inf  # its age at the last tick, s
        #: spikes and short bursts of the feed-forward's load-cell samples (TENSION_SPIKE_*)
        self._tension_guard = BurstGuard(0.0, TENSION_SPIKE_REACH)
        self._tension_log = SpikeLog(self._tension_guard)
        self._tension_level: float | None = None  # exponential mean of |accepted tension|, N
        self._tension_taken = 0  # samples in that mean
        self._tension_offered = -math.inf  # stamp of the newest sample offered, s
        self._dt = config.dt
        self._t0: float | None = None
        self._t = 0.0
        self._ticks = 0
        # reference generator
        self._mode = _HOLD
        self._hold_reason = "waiting"
        self._ref = 0.0
        self._ref_rate = 0.0
        self._target = 0.0
        self._target_rate = 0.0
        self._catch_up_gap: float | None = None  # target - reference at the last catch-up tick, m
        self._accepted: tuple[float, float] | None = None  # (setpoint, stamp) last accepted
        self._last_valid_t: float | None = None
        # controller
        self._count = 0
        self._count_prev = 0
        self._speed = 0.0  # filtered encoder speed, counts/s
        self._counts: deque[int] = deque([0], maxlen=RATE_WINDOW_TICKS + 1)
        self._duty = 0.0
        # events since the last advance() (for health)
        self._events: dict[str, int] = {}
        self._event_totals: dict[str, int] = {}  # the same, over the whole run
        self._refused = math.nan  # the last setpoint refused for the envelope, m
        self._tension = 0.0

    @property
    def max_line_pull(self) -> float:
        """Largest steady line tension the drum holds, N (``inf`` for the ``ideal`` model): the
        DC motor's stall pull at ``winch.current_max`` (:meth:`MotorParams.stall_line_pull`)."""
        if self.config.model == "ideal":
            return math.inf
        if self.is_drive:
            return self.config.drive.line_pull_max
        return self.motor.stall_line_pull(self.config.current_max)

    @property
    def reflected_mass(self) -> float:
        """The drum's inertia reflected to the line, kg (``inf`` for ``ideal``, which the line
        cannot move): ``winch.drive.mass``, or the DC motor's ``J / (r / G)^2``."""
        if self.ideal:
            return math.inf
        if self.is_drive:
            return self.config.drive.mass
        return self.motor.inertia / self.motor.metres_per_motor_rad ** 2

    @property
    def speed_limit(self) -> float:
        """Fastest payout the drum is built for, m/s (``inf`` for ``ideal``):
        ``winch.drive.speed_max``, or the DC motor's no-load speed at the supply,
        ``V / Ke`` through the gear."""
        if self.ideal:
            return math.inf
        if self.is_drive:
            return self.config.drive.speed_max
        m = self.motor
        return m.supply_voltage / m.back_emf_constant * m.metres_per_motor_rad

    def check_holds(self, tension: float) -> None:
        """ScenarioError (one line, key ``winch.model``) if the drum cannot hold ``tension`` N, the
        settled tow's top tension: the line would drag the drum out at once."""
        pull = self.max_line_pull
        if tension > pull and self.is_drive:
            raise ScenarioError(
                f"line pull {pull:.3g} N < settled tension {tension:.4g} N: the drive cannot hold the "
                "line (winch.drive.line_pull_max); give the scenario a winch that can", key="winch.model")
        if tension > pull:
            m = self.motor
            stall = m.supply_voltage / m.resistance
            current = (f"winch.current_max {self.config.current_max:g} A" if self.config.current_max <= stall
                       else f"the stall current winch.supply_voltage / winch.resistance = "
                            f"{m.supply_voltage:g} V / {m.resistance:g} ohm = {stall:.3g} A")
            raise ScenarioError(
                f"stall pull {pull:.3g} N < settled tension {tension:.4g} N: the drum cannot hold the "
                f"line (motor model with winch.drum_radius {m.drum_radius:g} m, "
                f"winch.gear_ratio {m.gear_ratio:g}, {current}); give the scenario a winch that can",
                key="winch.model",
            )

    @staticmethod
    def from_params(p: Params, backend: WinchBackend | None = None) -> Winch:
        """A winch configured from flat ``winch.*`` keys (default backend: the DC-motor model)."""
        return Winch(WinchConfig.from_params(p), backend)

    # --- inputs ----------------------------------------------------------------------------

    @property
    def t(self) -> float:
        """Time of the plant state, s (0 before the first call with a time)."""
        return self._t

    @property
    def mode(self) -> Mode:
        return self._mode

    @property
    def reference_acceleration(self) -> float:
        """The reference acceleration of the last tick, m/s^2 (derived from the setpoint rates
        while tracking; the reference generator's own in a hold or catch-up)."""
        return self._ref_accel

    def command(self, setpoint_m: float, rate_m_s: float = 0.0, t: float | None = None) -> bool:
        """Take a new payout setpoint (m) and rate (m/s) stamped ``t`` (s); True if accepted."""
        cfg = self.config
        if t is not None and self._t0 is None:
            self._start(t)
        sp, rate = float(setpoint_m), float(rate_m_s)
        if not (math.isfinite(sp) and math.isfinite(rate)):
            self._event("invalid")
            self._enter_hold("invalid")
            return False
        if t is not None and not math.isfinite(t):
            self._event("invalid")
            self._enter_hold("invalid")
            return False
        clamped = min(max(sp, cfg.payout_min), cfg.payout_max)
        rate_c = min(max(rate, -cfg.rate_max), cfg.rate_max)
        if clamped != sp:  # refused: held at the edge, not moving
            self._event("setpoint_refused")
            self._refused = sp
            rate_c = 0.0
        elif rate_c != rate:
            self._event("rate_clamped")
        if t is not None and self._accepted is not None:
            sp_acc, t_acc = self._accepted
            if t < t_acc:
                self._event("stamp_backwards")
                self._enter_hold("stamp")
                return False
            if abs(clamped - sp_acc) > cfg.rate_max * (t - t_acc) + cfg.jump_margin:
                self._event("jump")
                self._enter_hold("jump")
                return False
        self._target, self._target_rate = clamped, rate_c
        self._target_t = t if t is not None else self._t
        self._take_acceleration(rate_c, t, refused=clamped != sp)
        if t is None:  # direct command: a step, unless it ends a hold for a fault (then catch up)
            fault_hold = self._mode == _HOLD and self._hold_reason != "waiting"
            self._mode = _CATCH_UP if fault_hold else _TRACK
        if self._mode == _TRACK:
            self._ref, self._ref_rate = clamped, rate_c
        if t is not None:
            self._accepted = (clamped, t)
            self._last_valid_t = t
            if self._mode == _HOLD:
                self._mode = _CATCH_UP
                self._catch_up_gap = None
        return True

    def _take_acceleration(self, rate: float, t: float | None, *, refused: bool) -> None:
        """Setpoint acceleration (m/s^2) from this accepted setpoint's rate and the previous one's:
        ``(v_k - v_{k-1}) / (t_k - t_{k-1})``, low-passed by ``winch.acceleration_filter`` s; 0
        after a gap longer than ``winch.setpoint_timeout``, a direct command or a refused one."""
        prev = self._prev_setpoint
        self._prev_setpoint = None if (t is None or refused) else (t, rate)
        if t is None or refused or prev is None or not 0.0 < t - prev[0] <= self.config.setpoint_timeout:
            self._target_accel = 0.0
            return
        gap = t - prev[0]
        self._target_gap = gap
        raw = (rate - prev[1]) / gap
        tau = self.config.acceleration_filter
        self._target_accel = raw if tau <= 0.0 else self._target_accel + gap / (tau + gap) * (
            raw - self._target_accel)

    def advance(self, t_end: float, line_tension_n: float = 0.0,
                tension_stamp: float | None = None) -> WinchState:
        """Run every control tick up to ``t_end`` (s) with the line tension (N); the state there.

        Ticks fall on ``t0 + k dt`` (``t0`` = the first time given); the plant is integrated
        exactly between ticks and on to ``t_end`` itself. A ``t_end`` before the current time
        changes nothing, nor does a non-finite one (reported). A non-finite tension is replaced by
        0 N and reported. ``tension_stamp`` (s) is when the tension was measured (the load cell's
        sample, for the tension feed-forward; None: no measurement): each tick uses the newest
        sample stamped at or before it, if at most ``winch.tension_timeout`` s old.
        """
        self._run(t_end, line_tension_n, tension_stamp)
        state = self.state()
        self._events = {}
        return state

    def run_to(self, t_end: float, line_tension_n: float = 0.0,
               tension_stamp: float | None = None) -> None:
        """:meth:`advance` for a caller that does not use the state there: the same ticks and the
        same start of a new health period, without building the :class:`WinchState` (s, N, s)."""
        self._run(t_end, line_tension_n, tension_stamp)
        self._events = {}

    def _run(self, t_end: float, line_tension_n: float, tension_stamp: float | None) -> None:
        """The ticks of :meth:`advance`."""
        if not math.isfinite(line_tension_n):
            self._event("tension_invalid")
            line_tension_n = 0.0
        elif tension_stamp is not None and math.isfinite(tension_stamp) and (
                tension_stamp > self._tension_offered):
            self.offer_tension(tension_stamp, line_tension_n)
        self._tension = line_tension_n
        if not math.isfinite(t_end):
            self._event("time_invalid")
        elif self._t0 is None:
            self._start(t_end)
        elif t_end < self._t - self.config.setpoint_timeout:
            self._new_time_line(t_end)
        elif t_end > self._t:
            t0, dt = self._t0, self._dt
            next_tick = t0 + (self._ticks + 1) * dt
            if self._ticks_repeat():
                # ideal winch tracking without extrapolation or tension feed-forward: every tick
                # sets the reference to the (already clamped) target, the same values each time,
                # and there is no plant to integrate; only the stale check depends on the tick's
                # time, and it is monotonic in it. So when the last tick due is not stale, the
                # ticks before it change nothing that it does not set again: run only that one.
                # the n ticks due, t0 + (ticks + k) dt <= t_end + 1e-9 for k = 1..n, as the loop
                # below steps them (_ticks_due), the last of them and the one after
                n = _ticks_due(t0, dt, self._ticks, t_end + 1e-9)
                last = t0 + (self._ticks + n) * dt if n else None
                upcoming = t0 + (self._ticks + n + 1) * dt
                if last is not None and (self._last_valid_t is None or
                                         last - self._last_valid_t <= self.config.setpoint_timeout + 1e-9):
                    self._ticks += n
                    self._t = last
                    self._tick(last)
                    next_tick = upcoming
            while next_tick <= t_end + 1e-9:
                self._plant(next_tick - self._t, line_tension_n)
                self._t = next_tick
                self._ticks += 1
                self._tick(next_tick)
                next_tick = t0 + (self._ticks + 1) * dt
            if t_end > self._t:
                self._plant(t_end - self._t, line_tension_n)
                self._t = t_end

    def offer_tension(self, stamp: float, tension: float) -> None:
        """One load-cell sample (``stamp`` s, newer than the last; ``tension`` N, finite) for the
        tension feed-forward. With ``winch.tension_feedforward`` it passes the spike guard first
        (:data:`TENSION_SPIKE_RATIO`, :data:`TENSION_SPIKE_REACH`): a spike or a burst of up to the
        reach is replaced by the line between its neighbours, held meanwhile (the feed-forward
        uses the last accepted sample, stale past ``winch.tension_timeout``)."""
        self._tension_offered = stamp
        guard = self._tension_guard
        if not (self.config.tension_feedforward and TENSION_GUARD):
            self._tension_samples.append((stamp, tension))
            return
        level = self._tension_level
        guard.floor = TENSION_SPIKE_RATIO * (abs(tension) if level is None else level)
        if guard.pending == 0 and self._tension_samples and (
                stamp - self._tension_samples[-1][0] > self.config.tension_timeout):
            guard.reset()  # after a gap the line through the last two says nothing
        passed = guard.offer(stamp, tension)
        self._tension_log.note(stamp)
        for ts, value in passed:
            self._tension_samples.append((ts, value))
            self._tension_taken += 1
            if level is None:
                level = abs(value)
            else:
                gain = max(min(1.0, (ts - self._tension_samples[-2][0]) / guard.time_constant)
                           if len(self._tension_samples) > 1 else 1.0, 1.0 / self._tension_taken)
                level += gain * (abs(value) - level)
        self._tension_level = level

    def _ticks_repeat(self) -> bool:
        """True when a control tick's effect does not depend on the ticks before it (all but the
        stale check): an ``ideal`` winch (no plant, no encoder) in TRACK mode whose reference does
        not move along the setpoint's rate (no feed-forward) and reads no tension samples."""
        return (self.ideal and self._mode == _TRACK and not self._extrapolate
                and not self.config.tension_feedforward)

    # --- read-out --------------------------------------------------------------------------

    def reading(self) -> tuple[float, float]:
        """``(payout, rate)`` of :meth:`state` now (m, m/s: the encoder's, or the reference for
        ``ideal``), without building its health and the plant's truth."""
        if self.ideal:
            return self._ref, self._ref_rate
        assert self.backend is not None
        return self.backend.read_encoder() * self._q, self._window_rate()

    def state(self) -> WinchState:
        """The state now, with health covering the events since the last ``advance``."""
        if self.ideal:
            payout, rate, effort, current = self._ref, self._ref_rate, 0.0, 0.0
            true_payout, true_rate = self._ref, self._ref_rate
        else:
            assert self.backend is not None
            count = self.backend.read_encoder()
            payout = count * self._q
            rate = self._window_rate()
            truth = self.backend.truth()
            current = self.backend.read_current()
            if self.is_drive:  # drum torque of the drive's line pull, N m
                effort = truth.torque * self.motor.drum_radius
            else:
                effort = self.motor.torque_constant * current
            true_payout, true_rate = truth.payout, truth.rate
        return WinchState(
            t=self._t,
            payout=payout,
            rate=rate,
            effort=effort,
            current=current,
            health=self._health(payout),
            reference=self._ref,
            duty=self._duty,
            mode=self._mode.value,
            true_payout=true_payout,
            true_rate=true_rate,
        )

    # --- internals -------------------------------------------------------------------------

    def _start(self, t: float) -> None:
        self._t0 = t
        self._t = t
        self._ticks = 0
        self._tick(t)

    def _new_time_line(self, t: float) -> None:
        """The clock stepped back to ``t`` s, more than ``winch.setpoint_timeout`` before the
        plant's time (an NTP step of the node's clock, a recording played again on simulated
        time). The loop would otherwise tick no more until the clock caught up, leaving the drive
        on its last command for as long as the step. So: a hold from the measured payout (as for
        a stale setpoint), the tick grid restarted at ``t``, and nothing timed on the old line
        kept (the last accepted setpoint and its stamp, the setpoint acceleration, the tension
        samples); the next valid setpoint ends the hold with a catch-up, as after any hold."""
        self._event("clock_back")
        self._enter_hold("clock")
        self._accepted = self._last_valid_t = self._prev_setpoint = None
        self._target_accel = 0.0
        self._target_t = t
        self._tension_samples.clear()
        self._tension_guard.reset()
        self._tension_offered = -math.inf
        self._start(t)

    def _event(self, name: str) -> None:
        self._events[name] = self._events.get(name, 0) + 1
        self._event_totals[name] = self._event_totals.get(name, 0) + 1

    def limited_seconds(self) -> dict[str, float]:
        """Seconds of the run (control ticks times ``dt``) the DC-motor loop spent at each of its
        limits: ``duty`` saturated, ``current`` limited, ``rate`` limited (only those reached)."""
        names = {"duty_saturated": "duty", "current_limited": "current", "rate_limited": "rate"}
        return {label: self._event_totals[event] * self._dt
                for event, label in names.items() if self._event_totals.get(event)}

    def _measured(self) -> tuple[float, float]:
        """Measured payout (m) and rate (m/s) the controller sees."""
        if self.ideal:
            return self._ref, self._ref_rate
        return self._count * self._q, self._window_rate()

    def _window_rate(self) -> float:
        """Payout rate from the encoder counts over the last RATE_WINDOW_TICKS ticks, m/s."""
        window = len(self._counts) - 1
        return (self._counts[-1] - self._counts[0]) * self._q / (window * self._dt) if window else 0.0

    def _enter_hold(self, reason: str) -> None:
        if self._mode != _HOLD:
            payout, rate = self._measured()
            rmax = self.config.rate_max
            self._ref = payout
            self._ref_rate = min(max(rate, -rmax), rmax)
            self._mode = _HOLD
        self._hold_reason = reason

    def _plant(self, dt: float, tension: float) -> None:
        if self.backend is not None:
            self.backend.advance(dt, tension)

    def _tick(self, t: float) -> None:
        """One control tick at time ``t``: read encoder, update reference, write duty."""
        cfg = self.config
        dt = self._dt
        if self.backend is not None:
            self._count_prev = self._count
            self._count = self.backend.read_encoder()
            self._counts.append(self._count)
            raw = (self._count - self._count_prev) / dt
            tau = cfg.derivative_filter
            self._speed = raw if tau <= 0.0 else self._speed + dt / (tau + dt) * (raw - self._speed)
        if (
            self._mode != _HOLD
            and self._last_valid_t is not None
            and t - self._last_valid_t > cfg.setpoint_timeout + 1e-9
        ):
            self._event("stale")
            self._enter_hold("stale")
        rate_before = self._ref_rate
        self._update_reference(t, dt)
        self._ref_accel = (self._target_accel if self._mode == _TRACK
                           else (self._ref_rate - rate_before) / dt)
        if self.config.tension_feedforward:
            self._measure_tension(t)
        if self.backend is None:
            return
        if self.is_drive:
            self._control_drive()
        else:
            self._duty = self._control()
            self.backend.write_duty(self._duty)

    def _measure_tension(self, t: float) -> None:
        """The load-cell sample this tick's tension feed-forward uses (newest stamped <= t)."""
        sample = None
        for stamp, value in self._tension_samples:
            if stamp <= t + 1e-9:
                sample = (stamp, value)
        if sample is None:
            self._tension_meas, self._tension_age = math.nan, math.inf
        else:
            self._tension_age = t - sample[0]
            self._tension_meas = sample[1]
        if self._tension_age > self.config.tension_timeout + 1e-9:
            self._event("tension_stale")

    def _tension_ff(self) -> float:
        """The tension (N) the feed-forward cancels this tick: 0 when off or stale."""
        cfg = self.config
        if not cfg.tension_feedforward or self._tension_age > cfg.tension_timeout + 1e-9:
            return 0.0
        return self._tension_meas

    def _update_reference(self, t: float, dt: float) -> None:
        cfg = self.config
        a, rmax = cfg.hold_deceleration, cfg.rate_max
        if self._mode == _TRACK:
            self._ref, self._ref_rate = self._target, self._target_rate
            if self._extrapolate:  # along the setpoint's rate since its stamp (one period at most)
                tau = min(max(t - self._target_t, 0.0), cfg.setpoint_timeout)
                self._ref += self._target_rate * tau
                if self._accel_ff:  # and the rate along the derived acceleration, for one setpoint
                    # period at most: the speed reference is then continuous (piecewise linear),
                    # not a staircase whose steps the drive's ramp limit would clip every period
                    tau_a = min(tau, self._target_gap)
                    self._ref += 0.5 * self._target_accel * tau_a * tau_a + self._target_accel * tau_a * (
                        tau - tau_a)
                    self._ref_rate += self._target_accel * tau_a
        elif self._mode == _HOLD:
            v = self._ref_rate
            v -= math.copysign(min(abs(v), a * dt), v)
            self._ref_rate = v
            self._ref += v * dt
        else:  # CATCH_UP: time-optimal-like approach with |v| <= rate_max, |dv/dt| <= a
            d = self._target - self._ref
            # Caught up once the reference is within the jump margin of the target, or crossed it
            # since the last tick. A target that accelerates faster than ``a`` (waves do) could
            # otherwise never be matched in both position and rate; the switch then costs a
            # position step of at most the jump margin (or one tick of relative motion).
            tol = max(1e-9 if self.ideal else self._q, cfg.jump_margin)
            crossed = self._catch_up_gap is not None and d * self._catch_up_gap < 0.0
            self._catch_up_gap = d
            if abs(d) <= tol or crossed:
                self._mode = _TRACK
                self._catch_up_gap = None
                self._ref, self._ref_rate = self._target, self._target_rate
                return
            v_des = self._target_rate + math.copysign(min(rmax, math.sqrt(2.0 * a * abs(d))), d)
            v = self._ref_rate + min(max(v_des - self._ref_rate, -a * dt), a * dt)
            v = min(max(v, -rmax), rmax)
            self._ref_rate = v
            self._ref += v * dt
        if not cfg.payout_min <= self._ref <= cfg.payout_max:  # a hold never brakes past a limit
            self._ref = min(max(self._ref, cfg.payout_min), cfg.payout_max)
            self._ref_rate = 0.0

    def _control(self) -> float:
        """PD (+ optional feed-forward) duty with saturation, current and speed limits."""
        cfg, m = self.config, self.motor
        q = self._q
        err = round(self._ref / q) - self._count  # whole counts: the loop rests inside +-0.5 count
        derr = self._ref_rate / q - self._speed  # counts/s
        per_rad = m.metres_per_motor_rad
        duty = cfg.kp * err + cfg.kd * derr
        if cfg.velocity_feedforward:
            duty += (
                cfg.velocity_feedforward * m.steady_speed_voltage(self._ref_rate / per_rad) / m.supply_voltage
            )
        # R/(Kt Vs): duty per N m of motor torque at standstill (the current that makes it)
        duty_per_torque = m.resistance / (m.torque_constant * m.supply_voltage)
        if self._accel_ff:  # J alpha, alpha = a_ref / per_rad
            duty += duty_per_torque * m.inertia * self._ref_accel / per_rad
        tension = self._tension_ff()
        if tension:  # hold the line: Kt i = -F r / G
            duty -= duty_per_torque * tension * per_rad
        if abs(duty) > 1.0:
            self._event("duty_saturated")
            duty = math.copysign(1.0, duty)
        vs = m.supply_voltage
        rate = self._window_rate()  # the 1-tick difference is too coarse (1 count/ms) for limits
        omega = rate / per_rad
        if abs(rate) > cfg.rate_max and duty * rate > 0.0:
            self._event("rate_limited")
            v_cap = m.steady_speed_voltage(cfg.rate_max / per_rad) / vs
            duty = math.copysign(min(abs(duty), v_cap), duty)
        volts = duty * vs
        emf = m.back_emf_constant * omega
        lo, hi = emf - m.resistance * cfg.current_max, emf + m.resistance * cfg.current_max
        if volts < lo or volts > hi:
            self._event("current_limited")
            volts = min(max(volts, lo), hi)
            duty = max(-1.0, min(1.0, volts / vs))
        return duty

    def _control_drive(self) -> None:
        """Position PD in SI plus feed-forward -> (speed reference, force feed-forward) of the
        drive (module docstring); the duty read-out is the speed reference over ``speed_max``."""
        cfg, d = self.config, self.config.drive
        q = self._q
        err = self._ref - self._count * q  # m
        derr = self._ref_rate - self._speed * q  # m/s
        speed = d.kp * err + d.kd * derr + cfg.velocity_feedforward * self._ref_rate
        # the inertia feed-forward asks for no more than the drive's ramp allows (else the speed
        # loop would fight a force that accelerates the drum past its ramped reference)
        accel = min(max(self._ref_accel, -d.accel_max), d.accel_max) if self._accel_ff else 0.0
        force = d.mass * accel - self._tension_ff()
        assert self.backend is not None
        if isinstance(self.backend, DriveBackend):
            self.backend.write_command(speed, force)
        else:  # a drive behind the generic seam: speed reference only
            self.backend.write_duty(speed / d.speed_max)
        self._duty = speed / d.speed_max

    def _drive_health(self, counts: dict[str, str]) -> Health:
        """``drive`` of the drive model: WARN naming each limit active within the last
        SATURATION_WINDOW s, with how long it was active in total and its share of the run."""
        assert isinstance(self.backend, DriveBackend)
        d = self.config.drive
        run = max(self.backend.time, 1e-12)
        sat = self.backend.saturation()
        setting = {"speed": f"{d.speed_max:g} m/s", "acceleration": f"{d.accel_max:g} m/s^2",
                   "line_pull": f"{d.line_pull_max:g} N", "power": f"{d.power_max:g} W"}
        values = {
            "speed_reference_m_s": f"{self.backend.speed_reference:.4f}",
            "line_pull_n": f"{self.backend.force:.1f}",
            "power_w": f"{self.backend.power:.1f}",
            "line_tension_n": f"{self._tension:.4f}",
            **{f"{k}_limited_s": f"{total:.3f}" for k, (total, _) in sat.items()},
            **counts,
        }
        active = [k for k, (_, since) in sat.items() if since <= SATURATION_WINDOW]
        if active:
            parts = [f"{k.replace('_', ' ')} limit ({LIMITS[k]} = {setting[k]}) {sat[k][0]:.3f} s in "
                     f"total, {100.0 * sat[k][0] / run:.2g}% of {run:.1f} s" for k in active]
            return Health("drive", Level.WARN, f"drive saturated within the last {SATURATION_WINDOW:g} s: "
                          + "; ".join(parts) + " (anti-windup: the speed integrator is held)", values)
        if "tension_invalid" in self._events:
            return Health("drive", Level.WARN, "line tension not finite: using 0 N", values)
        return Health("drive", Level.OK, "ok", values)

    def _tension_health(self) -> Health:
        """``tension``: the tension feed-forward's input (only with winch.tension_feedforward)."""
        cfg = self.config
        values = {"tension_n": f"{self._tension_meas:.3f}", "age_s": f"{self._tension_age:.4f}",
                  "timeout_s": f"{cfg.tension_timeout:g}",
                  "stale_ticks": str(self._events.get("tension_stale", 0))}
        if math.isinf(self._tension_age):
            return Health("tension", Level.WARN, "no line tension sample yet: tension feed-forward off",
                          values)
        if self._tension_age > cfg.tension_timeout + 1e-9:
            return Health("tension", Level.WARN,
                          f"line tension stale ({self._tension_age:.3f} s old > winch.tension_timeout = "
                          f"{cfg.tension_timeout:g} s): tension feed-forward off", values)
        if "tension_stale" in self._events:
            return Health("tension", Level.WARN, "line tension was stale since the last report: "
                          "tension feed-forward was off meanwhile", values)
        spikes = self._tension_health_spikes(values)
        if spikes is not None:
            return spikes
        return Health("tension", Level.OK, "tension feed-forward on", values)

    def _tension_health_spikes(self, values: dict[str, str]) -> Health | None:
        """WARN ``tension`` when the guard took a load-cell excursion longer than its reach as it
        came within the last 2 s, or keeps replacing spikes; else None (``values`` gain the
        counts)."""
        guard, log = self._tension_guard, self._tension_log
        values |= {"spikes_replaced": str(guard.replaced_samples), "jumps": str(guard.jumps)}
        now = self._tension_offered
        jump = log.recent_jump(now)
        if jump is not None:
            t, _, size = jump
            return Health("tension", Level.WARN,
                          f"load cell (/tow/angle effort) left the line of its last two samples by "
                          f"{size:+.4g} N at t = {t:.3f} s and stayed off for more than {guard.reach} "
                          f"samples (shorter bursts are replaced; the floor is {TENSION_SPIKE_RATIO:g} "
                          f"x its level, {guard.floor:.4g} N): taken as it came, a real change or a "
                          "load cell's burst longer than the guard's reach?",
                          {**values, "jump_t_s": f"{t:.9g}"})
        if log.recent_spikes() >= KEEPS_SPIKING:
            return Health("tension", Level.WARN,
                          f"{log.recent_spikes()} spikes of the load cell (/tow/angle effort) replaced "
                          f"within {log.window:g} s: a load cell that keeps spiking", values)
        return None

    def _health(self, payout: float) -> list[Health]:
        cfg, ev = self.config, self._events
        counts = {k: str(v) for k, v in sorted(ev.items())}
        values = {
            "mode": self._mode.value,
            "reference_m": f"{self._ref:.5f}",
            "payout_m": f"{payout:.5f}",
            **counts,
        }
        if self._mode == _TRACK:
            sp = Health("setpoint", Level.OK, "tracking the setpoint", values)
        elif self._mode == _CATCH_UP:
            sp = Health(
                "setpoint",
                Level.WARN,
                f"valid setpoints again: catching up at <= {cfg.rate_max} m/s before tracking",
                values,
            )
        else:
            reason = self._hold_reason
            if reason == "waiting":
                sp = Health("setpoint", Level.OK, "no setpoint yet: holding position", values)
            elif reason == "stale":
                sp = Health(
                    "setpoint",
                    Level.STALE,
                    f"setpoint stale (none for > {cfg.setpoint_timeout} s): holding position, "
                    f"decelerating at <= {cfg.hold_deceleration} m/s^2",
                    values,
                )
            else:
                what = {
                    "invalid": "setpoint is NaN or infinite",
                    "jump": f"setpoint jumped faster than winch.rate_max={cfg.rate_max} m/s",
                    "stamp": "setpoint stamp went backwards",
                    "clock": f"the clock stepped back more than winch.setpoint_timeout = "
                             f"{cfg.setpoint_timeout:g} s; the control loop restarted on it",
                }[reason]
                sp = Health(
                    "setpoint",
                    Level.WARN,
                    f"{what}: not followed; holding position, "
                    f"decelerating at <= {cfg.hold_deceleration} m/s^2",
                    values,
                )
        if sp.level == Level.OK and any(k in ev for k in ("invalid", "jump", "stamp_backwards", "stale")):
            sp = Health("setpoint", Level.WARN, "rejected setpoints since the last report", values)
        elif sp.level == Level.OK and "clock_back" in ev:
            sp = Health("setpoint", Level.WARN, "the clock stepped back since the last report: the "
                        "control loop restarted on it (held, then caught up)", values)
        out = [sp]
        lim_values = {
            "payout_min_m": str(cfg.payout_min),
            "payout_max_m": str(cfg.payout_max),
            "rate_max_m_s": str(cfg.rate_max),
            **counts,
        }
        if not cfg.payout_min <= payout <= cfg.payout_max:
            out.append(Health("limits", Level.ERROR, f"payout {payout:.4f} m outside its limits", lim_values))
        elif "setpoint_refused" in ev:
            edge = cfg.payout_max if self._refused > cfg.payout_max else cfg.payout_min
            out.append(Health(
                "limits", Level.ERROR,
                f"setpoint {self._refused:.4g} m is outside the payout envelope [{cfg.payout_min:g}, "
                f"{cfg.payout_max:g}] m ({ENVELOPE_KEYS}): refused, holding at the edge {edge:g} m",
                {**lim_values, "refused_setpoint_m": f"{self._refused:.6g}", "edge_m": f"{edge:g}"}))
        elif "rate_clamped" in ev:
            out.append(Health("limits", Level.WARN, "setpoint rate clamped to winch.rate_max", lim_values))
        else:
            out.append(Health("limits", Level.OK, "within limits", lim_values))
        if self.config.tension_feedforward and not self.ideal:
            out.append(self._tension_health())
        if self.is_drive:
            out.append(self._drive_health(counts))
        elif not self.ideal:
            drive_values = {
                "duty": f"{self._duty:.4f}",
                "current_a": f"{self.backend.read_current() if self.backend else math.nan:.4f}",
                "line_tension_n": f"{self._tension:.4f}",
                **counts,
            }
            if "current_limited" in ev or "rate_limited" in ev:
                out.append(Health("drive", Level.WARN, "current or rate limit active", drive_values))
            elif "tension_invalid" in ev:
                out.append(Health("drive", Level.WARN, "line tension not finite: using 0 N", drive_values))
            else:
                out.append(Health("drive", Level.OK, "ok", drive_values))
        return out


def _ticks_due(t0: float, dt: float, ticks: int, limit: float) -> int:
    """How many ticks ``k = 1, 2, ...`` have ``t0 + (ticks + k) * dt <= limit``: the count of
    ``Winch._run``'s stepping loop (``dt > 0``, all finite), without stepping through them.

    That time is non-decreasing in ``k`` (an exact integer, times ``dt > 0`` and plus ``t0``, each
    rounded monotonically), so the ticks due are a prefix ``1..n``: an estimate from the division
    is moved down while its tick is past ``limit`` and up while the next one is not, each time
    by the loop's own expression, so ``n`` is the loop's count exactly."""
    n = max(0, int((limit - t0) / dt) - ticks)
    while n > 0 and t0 + (ticks + n) * dt > limit:
        n -= 1
    while t0 + (ticks + n + 1) * dt <= limit:
        n += 1
    return n
