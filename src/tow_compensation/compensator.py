"""The compensator core: one law of :mod:`tow_compensation.compensation_laws` behind an input guard.

``Compensator.from_params(p, method)`` reads the scenario keys; ``update`` turns one sheave
displacement sample (with its velocity and, for the rigorous laws, the newest tow-line angle)
into a :class:`Setpoint`; ``tick(t)`` checks staleness when no input arrives. Pure: no rclpy.

Safe behaviour (issue 2, "Bad input")
-------------------------------------
Whenever an input is unusable (NaN/inf field, tow-line angle outside (0, 180) deg, stale stream,
no angle yet for a rigorous law) the compensator *holds*: the payout stays at the last valid
payout (0 before any) and the rate feed-forward ramps linearly from its last valid value to 0
over ``compensator.hold_ramp_time`` s (0 = drop at once), so the winch sees no step in either.
When good inputs return the setpoint ramps from the held payout to the law's over the same
``compensator.hold_ramp_time`` (instead of stepping), reported as WARN "resuming" until the ramp
ends (OK promises the law's setpoint): with ``e0`` = held payout - law payout at
the first good sample ``t0``, the setpoint is ``law(t) + e0 (1 - (t - t0) / T)`` and its rate
``law_rate(t) - e0 / T`` until ``t0 + T``, then the law's own (``T`` = 0: at once). The outputs are
always finite.

Payout envelope
---------------
Every setpoint stays inside the payout envelope ``[winch.payout_min, winch.payout_max]`` (by
default ``+-min(5 m, 0.25 cable.length)``, :func:`tow_compensation.winch.payout_limits`,
narrowed to ``+-compensator.max_payout`` if that is set): a law setpoint outside it is refused
and held at the edge (rate 0) with an ERROR ``setpoint`` status naming the limit keys. The winch
driver enforces the same envelope as a second line of defence.

Stamp problems (a duplicated or out-of-order ``header.stamp``) drop the sample: for the
displacement the returned setpoint has ``publish = False`` (the setpoint stream stays strictly
monotonic; the last published setpoint stands and the stale timer takes over if the stream does
not recover); for velocity or angle the previous valid sample stays in use until it goes stale.

Parameters (flat scenario keys; SI units)
-----------------------------------------
| key | default | meaning |
|---|---|---|
| ``sheave.height_above_waterline`` | required for waterline laws | h0, m, must be > 0 for them |
| ``compensator.nominal_tow_angle_deg`` | required (not for ``none``) | theta0, in (0, 90] deg |
| ``compensator.stale_timeout`` | 0.5 | s without a valid displacement/velocity before holding |
| ``compensator.angle_stale_timeout`` | 1.0 | s without a valid tow-line angle (rigorous laws) |
| ``compensator.hold_ramp_time`` | 0.5 | s: rate ramp to 0 in a hold; held payout to law after it |
| ``compensator.max_payout`` | off | optional narrower envelope, \\|payout\\| <= value, m |
| ``winch.payout_min``, ``winch.payout_max`` | -+min(5, 0.25 ``cable.length``) | the payout envelope, m |
| ``compensator.angle_filter`` | 0 (off) | first-order low-pass time constant on the measured angle, s |
| ``compensator.angle_rate_feedforward`` | false | add ``dp/dtheta * dtheta/dt`` to the rate |
| ``compensator.angle_estimator`` | ``measured`` | rigorous laws' angle: ``measured``, ``mean``, ``shift`` |
| ``compensator.angle_estimator_periods`` | 1.0 | ``mean``/``shift``: low-pass time constant, wave periods |
| ``compensator.angle_shift_deg`` | 1.0 | ``shift``: dead band of the slow mean around theta0, deg |
| ``compensator.wave_period`` | measured | ``mean``/``shift``: wave period, s (absent: from the heave) |
| ``compensator.waterline_reference`` | ``first_angle`` | theta_ref of the rigorous waterline law |

``compensator.angle_estimator: mean`` feeds the rigorous laws the slow mean of the measured angle
instead of the angle itself (:mod:`tow_compensation.angle_estimator`: the line's transverse whip
with every wave removed by a low-pass whose time constant follows the wave period);
``shift`` feeds them theta0 until that slow mean leaves theta0 by more than
``compensator.angle_shift_deg`` (a change of tow speed or current), then the slow mean.

``compensator.waterline_reference``: ``first_angle`` takes the first valid measured angle (the
exposed length of the tow as the node found it, normally the settled tow), ``nominal`` takes
theta0. With ``nominal`` a settled angle that differs from theta0 becomes a constant payout
offset ``h0 (1/sin(theta) - 1/sin(theta0))`` commanded as a step at start-up.

The rigorous waterline law is sensitive to angle noise (``dp/dtheta = -h cos/sin^2``; the paper
saw it go unstable in the flume): ``compensator.angle_filter`` trades that noise for lag.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from tow_common.health import Health, LazyHealth, Level
from tow_common.input_guard import (
    StreamGuard,
    check_finite,
    check_tow_angle,
    fields_to_check,
    health_name,
    ok,
)
from tow_common.methods import METHODS, NEEDS_ANGLE, NEEDS_WATERLINE
from tow_common.scenario import ScenarioError, get_bool, get_float, get_str
from tow_compensation.angle_estimator import AngleEstimator, AngleEstimatorConfig, describe_estimate
from tow_compensation.compensation_laws import LawGeometry, law_for
from tow_compensation.motion_predictor import MotionPredictor, PredictorConfig
from tow_compensation.spike_guard import KEEPS_SPIKING, BurstGuard, SpikeLog
from tow_compensation.winch import ENVELOPE_KEYS, payout_limits

DISPLACEMENT_TOPIC = "/sheave/displacement"
VELOCITY_TOPIC = "/sheave/velocity"
ANGLE_TOPIC = "/tow/angle"
SETPOINT_NAME = "setpoint"
VECTOR_FIELDS = ("vector.x", "vector.y", "vector.z")

#: Velocities kept by stamp for pairing with displacements.
_VELOCITY_BUFFER = 64

#: Smallest jump of the measured tow-line angle (rad) off the straight line through its last two
#: samples called a spike (``tow_compensation.spike_guard.BurstGuard``; 8 sigma of the stream's
#: own residual above it): 10 deg. The largest such residual of a real sample over every shipped
#: scenario and law (15 s, the simulated 100 Hz sensor) is 6.6 deg (flume_46cm's turbulence on its
#: 6 cm first link), 5.7 deg in preliminary's diverging Rigorous Waterline run: none is held.
ANGLE_SPIKE_FLOOR = math.radians(10.0)
#: Samples in a row the angle guard holds before it takes an excursion as real (50 ms at 100 Hz).
ANGLE_SPIKE_REACH = 5
#: Off switch of the angle guard for studies (scripts/angle_tension_spikes.py --guards off).
ANGLE_GUARD = True


@dataclass(frozen=True)
class Setpoint:
    """One winch setpoint: payout relative to nominal (m, + = out) and its rate (m/s).

    ``health``: the status of every input and of the output for this call.
    ``t``: the stamp to publish it with (s). ``holding``: the safe hold is active.
    ``publish``: False when the triggering sample was dropped for its stamp (see module doc).
    """

    payout: float
    rate: float
    health: list[Health] = field(default_factory=list)
    t: float = 0.0
    holding: bool = False
    publish: bool = True


#: The scenario key of theta0, the nominal tow angle (deg).
NOMINAL_KEY = "compensator.nominal_tow_angle_deg"
#: ``compensator.nominal_tow_angle_deg: auto``: the settled top angle of the scenario's tow,
#: put in by the bring-up (:func:`tow_bringup.batch.with_settled_angle`) before a core is built.
AUTO_ANGLE = "auto"


@dataclass(frozen=True)
class CompensatorConfig:
    """Configuration of :class:`Compensator` (see the module docstring for the keys)."""

    method: str
    geometry: LawGeometry
    stale_timeout: float = 0.5
    angle_stale_timeout: float = 1.0
    hold_ramp_time: float = 0.5
    max_payout: float | None = None
    payout_min: float = -5.0
    payout_max: float = 5.0
    angle_filter: float = 0.0
    angle_rate_feedforward: bool = False
    waterline_reference: str = "first_angle"
    #: the angle estimate (its ``angle_filter`` is replaced by the field above)
    angle_estimator: AngleEstimatorConfig = field(default_factory=AngleEstimatorConfig)
    #: the payout predictor (``compensator.predictor``; none = the paper)
    predictor: PredictorConfig = field(default_factory=PredictorConfig)

    @classmethod
    def from_params(cls, p: Mapping[str, Any], method: str) -> CompensatorConfig:
        if method not in METHODS:
            raise ScenarioError(f"unknown method {method!r}; methods: {', '.join(METHODS)}", key="method")
        waterline = method in NEEDS_WATERLINE
        h0 = get_float(p, "sheave.height_above_waterline", None if waterline else 0.0)
        if waterline and not h0 > 0.0:
            raise ScenarioError(
                f"must be > 0 for the {method} law (the tow point must be above the water so that "
                f"cable is exposed), got {h0}; the sheave laws need no exposed cable: "
                "--method none,simplified_sheave,rigorous_sheave",
                key="sheave.height_above_waterline",
            )
        key = NOMINAL_KEY
        if p.get(key) == AUTO_ANGLE and method != "none":
            raise ScenarioError(
                "auto is the settled top angle of the scenario's tow, which tow batch, tow launch and "
                "tow sweep solve and pass on; a compensator started on its own needs the angle in deg "
                "(tow batch SCENARIO prints it as the steady tow's top angle)", key=key)
        theta0_deg = (20.0 if p.get(key) == AUTO_ANGLE
                      else get_float(p, key, 20.0 if method == "none" else None, high=90.0))
        if not theta0_deg > 0.0:
            raise ScenarioError(f"must be in (0, 90] deg, got {theta0_deg}", key=key)
        max_payout: float | None = None
        if "compensator.max_payout" in p:
            max_payout = get_float(p, "compensator.max_payout", positive=True)
        payout_min, payout_max = payout_limits(p)
        if max_payout is not None:
            payout_min, payout_max = max(payout_min, -max_payout), min(payout_max, max_payout)
        return cls(
            method=method,
            geometry=LawGeometry(h0, math.radians(theta0_deg)),
            stale_timeout=get_float(p, "compensator.stale_timeout", 0.5, positive=True),
            angle_stale_timeout=get_float(p, "compensator.angle_stale_timeout", 1.0, positive=True),
            hold_ramp_time=get_float(p, "compensator.hold_ramp_time", 0.5, non_negative=True),
            max_payout=max_payout,
            payout_min=payout_min,
            payout_max=payout_max,
            angle_filter=get_float(p, "compensator.angle_filter", 0.0, non_negative=True),
            angle_rate_feedforward=get_bool(p, "compensator.angle_rate_feedforward", False),
            waterline_reference=get_str(
                p, "compensator.waterline_reference", "first_angle", choices=("first_angle", "nominal")
            ),
            angle_estimator=AngleEstimatorConfig.from_params(p),
            predictor=PredictorConfig.from_params(p),
        )

    @property
    def uses_nominal_angle(self) -> bool:
        """True when the law's payout in a steady tow rests on ``nominal_tow_angle`` (theta0):
        the simplified laws; Rigorous Waterline with ``waterline_reference: nominal`` (theta_ref);
        Rigorous Sheave on the ``shift`` estimate (theta0 until the slow mean leaves its band)."""
        if self.method in ("simplified_waterline", "simplified_sheave"):
            return True
        if self.method == "rigorous_waterline":
            return self.waterline_reference == "nominal"
        return self.method == "rigorous_sheave" and self.angle_estimator.mode == "shift"


def _vec(value: Sequence[float] | np.ndarray | None) -> np.ndarray | None:
    if value is None:
        return None
    if type(value) is np.ndarray and value.dtype == np.float64 and value.shape == (3,):
        return value  # (the usual argument: what the reshape below would view, itself)
    try:
        arr = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        return np.full(3, np.nan)
    return arr if arr.shape == (3,) else np.full(3, np.nan)


def _fields(vec: np.ndarray) -> dict[str, float]:
    return dict(zip(VECTOR_FIELDS, np.asarray(vec, dtype=float).tolist(), strict=True))


class Compensator:
    """A compensation law with input guarding and the safe hold (see the module docstring)."""

    def __init__(self, config: CompensatorConfig):
        self.config = config
        self.method = config.method
        self._law = law_for(config.method)
        self.needs_angle = config.method in NEEDS_ANGLE
        self._disp = StreamGuard(DISPLACEMENT_TOPIC, config.stale_timeout)
        self._vel = StreamGuard(VELOCITY_TOPIC, config.stale_timeout)
        self._angle = StreamGuard(ANGLE_TOPIC, config.angle_stale_timeout)
        self._velocities: dict[float, np.ndarray] = {}
        self._velocity_observed = False
        self._vel_status: Health | None = None
        self._angle_status: Health | None = None
        self._angle_input: tuple[float, float] | None = None  # last (stamp, value) passed to update
        self._theta: float | None = None  # filtered measured angle, rad
        self._theta_rate = 0.0
        #: spikes and short bursts of the measured angle (ANGLE_SPIKE_FLOOR, ANGLE_SPIKE_REACH)
        self._angle_spikes = BurstGuard(ANGLE_SPIKE_FLOOR, ANGLE_SPIKE_REACH)
        self._angle_log = SpikeLog(self._angle_spikes)
        self._estimator = AngleEstimator(replace(config.angle_estimator, angle_filter=config.angle_filter,
                                                 max_gap=config.angle_stale_timeout),
                                         config.geometry.nominal_tow_angle)
        self._reference: float | None = (
            None if config.waterline_reference == "first_angle" else config.geometry.nominal_tow_angle
        )
        self._geometry = replace(config.geometry, reference_angle=self._reference)
        self._payout = 0.0  # last valid payout, m
        self._rate = 0.0  # last valid rate, m/s
        self._hold_start: float | None = None
        self._hold_rate = 0.0
        self._ramp: tuple[float, float] | None = None  # (t0, e0) of the ramp after a hold
        self._last_t: float | None = None  # newest accepted displacement stamp or tick time
        self._last_published: float | None = None  # stamp of the last setpoint with publish=True
        self._predictor = MotionPredictor(config.predictor)  # compensator.predictor (none: paper)
        #: the restarts of the displacement, velocity and angle guards seen (a new time line)
        self._time_lines = (0, 0, 0)

    @classmethod
    def from_params(cls, p: Mapping[str, Any], method: str) -> Compensator:
        """A compensator for ``method`` (``none`` or one of the four laws) from flat scenario keys."""
        return cls(CompensatorConfig.from_params(p, method))

    def set_nominal_tow_angle(self, theta0: float) -> None:
        """Use the nominal tow angle ``theta0`` (rad, in (0, pi/2], checked by the caller with
        :meth:`CompensatorConfig.from_params`) from the next sample on: a live parameter change.

        It is theta0 of the simplified laws and, with ``compensator.waterline_reference: nominal``,
        theta_ref of the rigorous waterline law. After a published setpoint the change is blended in
        as the end of a hold is: the next good sample ramps from the last payout to the new law's
        over ``compensator.hold_ramp_time`` (no step for the winch)."""
        geometry = replace(self.config.geometry, nominal_tow_angle=float(theta0))
        self.config = replace(self.config, geometry=geometry)
        if self.config.waterline_reference == "nominal":
            self._reference = float(theta0)
        self._estimator.nominal = float(theta0)  # angle_estimator 'shift' moves from theta0
        self._geometry = replace(geometry, reference_angle=self._reference)
        if self._hold_start is None and self._last_published is not None:
            self._hold_start = self._last_t  # (as if a hold had begun at the last sample)
            self._hold_rate = self._rate

    # --- inputs -----------------------------------------------------------------------------

    @property
    def measured_angle(self) -> float | None:
        """The (filtered) tow-line angle in use, rad, or None before the first valid one."""
        return self._theta

    @property
    def reference_angle(self) -> float | None:
        """theta_ref of the rigorous waterline law, rad (None until latched)."""
        return self._reference

    def observe_angle(self, stamp: float, angle: float, *, field_name: str = "position[0]") -> list[Health]:
        """Take one tow-line angle sample (rad, stamp s); its problems (empty = accepted)."""
        value = float(angle)
        finite = math.isfinite(value)
        # (0, 180) deg: past 90 the line leans forward of the vertical (compensation_laws)
        extra = (check_tow_angle(ANGLE_TOPIC, field_name, value, max_deg=180.0, max_inclusive=False)
                 if finite else [])
        # (a finite value has nothing for check_finite to name: no fields to check)
        bad = self._angle.accept(stamp, None if finite else {field_name: value}, extra)
        if self._angle.restarts != self._time_lines[2]:
            self._on_time_line()
        if bad:
            # A dropped sample (stamp: WARN) keeps the previous angle in use; a bad value (ERROR)
            # makes the angle unusable until the next valid sample, so the compensator holds.
            self._angle_status = _worse(self._angle_status, bad[0])
            return bad
        stamp = float(stamp)
        guard = self._angle_spikes
        if not ANGLE_GUARD:
            passed = [(stamp, value)]
        else:
            last = guard.last_stamp
            if last is not None and guard.pending == 0 and stamp - last > self.config.angle_stale_timeout:
                guard.reset()  # after a dropout the line through the last two says nothing
            passed = guard.offer(stamp, value)
            self._angle_log.note(stamp)
            if not passed:  # held (a spike, a burst, or the start of a real jump): the angle in
                return []  # use stays the last one for up to ANGLE_SPIKE_REACH samples
        for ts, angle in passed:  # a held spike comes back on its neighbours' line
            theta = self._estimator.update(ts, angle)  # measured, filtered, slow mean or shift
        self._theta_rate = self._estimator.rate if self.config.angle_rate_feedforward else 0.0
        self._theta = theta
        if self._reference is None:
            self._reference = theta
        jump = self._angle_log.recent_jump(stamp)
        if jump is not None or self._angle_log.recent_spikes() >= KEEPS_SPIKING:
            self._angle_status = _angle_spike_warning(theta, field_name, jump, self._angle_log)
            return []
        # formatted when read (/diagnostics), from the figures of now (_angle_text)
        self._angle_status = LazyHealth.of(_HEALTH_NAME[ANGLE_TOPIC], Level.OK, _angle_text, theta,
                                           self._estimator.description(), guard.replaced_samples)
        return []

    def observe_velocity(self, stamp: float, velocity: Sequence[float] | np.ndarray) -> list[Health]:
        """Take one sheave velocity sample (m/s, stamp s) for pairing; its problems (empty = accepted)."""
        self._velocity_observed = True
        vec = _vec(velocity)
        assert vec is not None
        bad = self._vel.accept(stamp, _fields(vec))
        if self._vel.restarts != self._time_lines[1]:
            self._on_time_line()
        if bad:
            self._vel_status = _worse(self._vel_status, bad[0])
            return bad
        self._vel_status = None
        self._velocities[float(stamp)] = vec
        while len(self._velocities) > _VELOCITY_BUFFER:
            del self._velocities[min(self._velocities)]
        return []

    @property
    def velocity_stamp(self) -> float | None:
        """Newest stamp seen on the velocity stream (valid or not), s; None before any."""
        return self._vel.last_stamp

    def has_velocity(self, stamp: float) -> bool:
        """True if a valid velocity with exactly this stamp has been observed."""
        return float(stamp) in self._velocities

    # --- outputs ----------------------------------------------------------------------------

    def update(
        self,
        t: float,
        displacement: Sequence[float] | np.ndarray,
        velocity: Sequence[float] | np.ndarray | None,
        measured_angle: float | None = None,
        angle_stamp: float | None = None,
    ) -> Setpoint:
        """The setpoint for the displacement sample stamped ``t`` (s).

        ``velocity``: the sheave velocity (m/s) of the same instant, or ``None`` to use the one
        observed with :meth:`observe_velocity` at stamp ``t`` (else the newest one).
        ``measured_angle``/``angle_stamp``: the newest tow-line angle (rad) and its stamp; passing
        the same pair again is not a new sample. ``None`` = no new angle (use the held one).
        ``publish`` is False unless ``t`` is newer than the last published setpoint.
        """
        return self._monotonic(self._update(t, displacement, velocity, measured_angle, angle_stamp))

    def _update(
        self,
        t: float,
        displacement: Sequence[float] | np.ndarray,
        velocity: Sequence[float] | np.ndarray | None,
        measured_angle: float | None,
        angle_stamp: float | None,
    ) -> Setpoint:
        t = float(t)
        if measured_angle is not None:
            stamp = t if angle_stamp is None else float(angle_stamp)
            pair = (stamp, float(measured_angle))
            if self.needs_angle and pair != self._angle_input:
                self._angle_input = pair
                self.observe_angle(stamp, pair[1])
        disp = _vec(displacement)
        assert disp is not None
        stamp_bad = self._disp.check_stamp(t)
        if stamp_bad:
            return self._hold(self._last_t if self._last_t is not None else t, stamp_bad, publish=False)
        if self._disp.restarts != self._time_lines[0]:
            self._on_time_line(t)
        self._last_t = t if self._last_t is None else max(self._last_t, t)

        problems = self._disp.accept(t, fields_to_check(VECTOR_FIELDS, disp.tolist()), stamp_checked=True)
        if self.needs_angle and not problems:
            self._estimator.observe_displacement(t, float(disp[2]))  # wave period of the angle estimate
        vel, vel_problems = self._velocity_for(t, velocity)
        problems += vel_problems
        problems += self._angle_problems(t)
        if problems and any(h.level >= Level.ERROR for h in problems):
            return self._hold(t, problems)
        assert vel is not None
        angle = self._theta if self.needs_angle else None
        if self._geometry.reference_angle != self._reference:  # rebuilt only when it changes
            self._geometry = replace(self.config.geometry, reference_angle=self._reference)
        geometry = self._geometry
        try:
            payout, rate = self._law(disp, vel, geometry, angle, self._theta_rate)
        except ValueError as exc:
            return self._hold(t, [*problems, Health(SETPOINT_NAME, Level.ERROR, f"law {self.method}: {exc}")])
        if not (math.isfinite(payout) and math.isfinite(rate)):
            detail = f"law {self.method} gave payout {payout}, rate {rate}"
            return self._hold(t, [*problems, Health(SETPOINT_NAME, Level.ERROR, detail)])
        # the rate feed-forward ahead by the loop delay; the payout stays the law's (motion_predictor)
        rate = self._predictor.update(t, payout, rate)[1]
        if self._hold_start is not None or self._ramp is not None:  # (else _after_hold: as they are)
            payout, rate = self._after_hold(t, payout, rate)
        notes: list[Health] = []
        lo, hi = self.config.payout_min, self.config.payout_max
        if not lo <= payout <= hi:
            edge = hi if payout > hi else lo
            keys = ENVELOPE_KEYS + ("" if self.config.max_payout is None else "; compensator.max_payout")
            notes.append(
                Health(
                    SETPOINT_NAME,
                    Level.ERROR,
                    f"law {self.method} setpoint {payout:.4g} m is outside the payout envelope "
                    f"[{lo:g}, {hi:g}] m ({keys}): refused, holding at the edge {edge:g} m",
                    {"payout_m": f"{edge:g}", "refused_payout_m": f"{payout:.6g}",
                     "payout_min_m": f"{lo:g}", "payout_max_m": f"{hi:g}"},
                )
            )
            payout, rate = edge, 0.0
        self._payout, self._rate = payout, rate
        if not notes and self._ramp is not None:
            # OK promises the law's setpoint; while the ramp from a hold lasts it is not that yet
            t0, e0 = self._ramp
            left = max(0.0, t0 + self.config.hold_ramp_time - t)
            notes.append(
                Health(
                    SETPOINT_NAME,
                    Level.WARN,
                    f"resuming ({self.method}) after a hold: ramping to the law's setpoint, "
                    f"{abs(e0) * left / self.config.hold_ramp_time:.3g} m off, {left:.3g} s left",
                    {"payout_m": f"{payout:.6g}", "rate_m_s": f"{rate:.6g}", "ramp_left_s": f"{left:.3g}"},
                )
            )
        # OK: formatted when read (/diagnostics), not for every sample (_tracking_text)
        status = notes or [LazyHealth.of(SETPOINT_NAME, Level.OK, _tracking_text, self.method, payout, rate)]
        return _setpoint(payout, rate, self._statuses(problems) + status, t)

    def tick(self, t: float) -> Setpoint | None:
        """Staleness check at clock time ``t`` (s) without new input.

        ``None`` while every input is fresh (the data-driven updates publish); otherwise the safe
        hold setpoint stamped ``t`` with the stale inputs' diagnostics. ``publish`` is True only
        when the displacement itself is stale and ``t`` is newer than the last output.
        """
        t = float(t)
        problems: list[Health] = []
        if (h := self._disp.stale(t)) is not None:
            problems.append(h)
        if self._velocity_observed and (h := self._vel.stale(t)) is not None:
            problems.append(h)
        if self.needs_angle and (h := self._angle.stale(t)) is not None:
            problems.append(h)
        if not problems:
            return None
        # Only a stale displacement makes the timer publish: otherwise each displacement sample
        # already yields a (holding) setpoint and the timer's would interleave with them.
        displacement_stale = problems[0].name == health_name(DISPLACEMENT_TOPIC)
        if displacement_stale and (self._last_t is None or t > self._last_t):
            self._last_t = t
        return self._monotonic(self._hold(t, problems, publish=displacement_stale))

    def _monotonic(self, setpoint: Setpoint) -> Setpoint:
        """Keep the published setpoint stream strictly increasing in time.

        After a stale period the timer's hold setpoints carry the clock time, which can be newer
        than the next displacement stamps (latency); those are then computed but not published.
        """
        if not setpoint.publish:
            return setpoint
        if self._last_published is not None and setpoint.t <= self._last_published:
            return replace(setpoint, publish=False)
        self._last_published = setpoint.t
        return setpoint

    # --- internals --------------------------------------------------------------------------

    def _velocity_for(
        self, t: float, velocity: Sequence[float] | np.ndarray | None
    ) -> tuple[np.ndarray | None, list[Health]]:
        if velocity is not None:
            vec = _vec(velocity)
            assert vec is not None
            fields = fields_to_check(VECTOR_FIELDS, vec.tolist())
            return vec, [] if fields is None else check_finite(VELOCITY_TOPIC, fields)
        problems: list[Health] = []
        if self._vel_status is not None and self._vel_status.level >= Level.ERROR:
            problems.append(self._vel_status)
        if t in self._velocities:
            return self._velocities[t], problems
        if not self._velocities:
            return None, [*problems, self._vel.stale(t) or _waiting(VELOCITY_TOPIC)]
        newest = max(self._velocities)
        age = t - newest
        if age > self.config.stale_timeout:
            stale = self._vel.stale(t) or Health(
                health_name(VELOCITY_TOPIC),
                Level.STALE,
                f"{VELOCITY_TOPIC}: newest header.stamp = {newest:.9g} is {age:.3g} s older than the "
                f"displacement (timeout {self.config.stale_timeout:g} s)",
                {"topic": VELOCITY_TOPIC, "field": "header.stamp", "value": f"{newest:.9g}"},
            )
            problems.append(stale)
        return self._velocities[newest], problems

    def _angle_problems(self, t: float) -> list[Health]:
        if not self.needs_angle:
            return []
        if self._angle_status is not None and self._angle_status.level >= Level.ERROR:
            return [self._angle_status]
        stale = self._angle.stale(t)
        if stale is not None:
            return [stale]
        if self._theta is None:
            return [_waiting(ANGLE_TOPIC)]
        return []

    def _statuses(self, problems: list[Health]) -> list[Health]:
        """One Health per input stream: its problem in this call or OK."""
        if not problems and self._vel_status is None and not self._predictor.enabled:
            # every sample of a good run: the loop below would pop nothing but the angle's status
            # (or find none: OK), and there is no predictor status to add
            if not self.needs_angle:
                return [_OK[DISPLACEMENT_TOPIC], _OK[VELOCITY_TOPIC]]
            return [_OK[DISPLACEMENT_TOPIC], _OK[VELOCITY_TOPIC], self._angle_status or _OK[ANGLE_TOPIC]]
        topics = _INPUTS_WITH_ANGLE if self.needs_angle else _INPUTS
        by_name: dict[str, Health] = {}
        for h in problems:
            by_name.setdefault(h.name, h)
        if self.needs_angle and self._angle_status is not None:
            by_name.setdefault(_HEALTH_NAME[ANGLE_TOPIC], self._angle_status)
        if self._vel_status is not None:
            by_name.setdefault(_HEALTH_NAME[VELOCITY_TOPIC], self._vel_status)
        out = [by_name.pop(_HEALTH_NAME[topic], None) or _OK[topic] for topic in topics]
        predictor = self._predictor.status(self._last_t if self._last_t is not None else 0.0)
        return out + list(by_name.values()) + ([predictor] if predictor is not None else [])

    def _on_time_line(self, t: float | None = None) -> None:
        """A guard started a new time line (its stamps stepped back: ``StreamGuard``'s restart).
        For the angle: its estimate goes on as after a dropout. For the velocity: the buffered
        samples of the old line go. For the displacement, stamped ``t`` on the new line: what is
        kept in time moves to it (the newest stamp, the published one, the wave period's timing,
        the predictor's history, a hold or ramp in progress restarting at ``t``)."""
        seen_disp, seen_vel, seen_angle = self._time_lines
        disp, vel, angle = self._disp.restarts, self._vel.restarts, self._angle.restarts
        if angle != seen_angle:
            self._estimator.new_time_line()
            self._angle_spikes.reset()
            self._angle_input = None
        if vel != seen_vel:
            self._velocities.clear()
        if t is None:  # (a displacement restart is taken with its sample, in _update)
            disp = seen_disp
        self._time_lines = (disp, vel, angle)
        if disp == seen_disp:
            return
        self._last_t = self._last_published = None
        self._estimator.new_time_line(displacement=True)
        if self._predictor.enabled:
            self._predictor.reset(f"reset at t = {t:.3f} s: the displacement's stamps stepped back")
        if self._hold_start is not None:
            self._hold_start = t
        if self._ramp is not None:
            self._ramp = (t, self._ramp[1])

    def _after_hold(self, t: float, payout: float, rate: float) -> tuple[float, float]:
        """The law's ``payout`` and ``rate`` at ``t``, blended from the held payout if a hold ended
        less than ``compensator.hold_ramp_time`` ago (module docstring)."""
        ramp = self.config.hold_ramp_time
        if self._hold_start is not None:  # the first good sample after a hold
            self._hold_start = None
            e0 = self._payout - payout
            self._ramp = (t, e0) if ramp > 0.0 and e0 != 0.0 else None
        if self._ramp is None:
            return payout, rate
        t0, e0 = self._ramp
        frac = (t - t0) / ramp
        if frac >= 1.0:
            self._ramp = None
            return payout, rate
        return payout + e0 * (1.0 - frac), rate - e0 / ramp

    def _hold(self, t: float, problems: list[Health], *, publish: bool = True) -> Setpoint:
        if self._hold_start is None:
            self._hold_start = t
            self._hold_rate = self._rate
            if self._predictor.enabled:  # a stale or bad input: the history no longer holds
                why = "; ".join(h.message for h in problems if h.level != Level.OK) or "holding"
                self._predictor.reset(f"reset by a hold at t = {t:.3f} s: {why}")
        ramp = self.config.hold_ramp_time
        elapsed = max(0.0, t - self._hold_start)
        frac = 0.0 if ramp <= 0.0 else max(0.0, 1.0 - elapsed / ramp)
        rate = self._hold_rate * frac
        reasons = "; ".join(h.message for h in problems if h.level != Level.OK) or "holding"
        status = Health(
            SETPOINT_NAME,
            Level.WARN,
            f"holding payout {self._payout:.4g} m, rate {rate:.4g} m/s ramping to 0: {reasons}",
            {
                "payout_m": f"{self._payout:.6g}",
                "rate_m_s": f"{rate:.6g}",
                "hold_since_s": f"{self._hold_start:.9g}",
            },
        )
        return Setpoint(
            self._payout, rate, [*self._statuses(problems), status], t, holding=True, publish=publish
        )


#: The OK status of each input stream, made once (a Health is immutable).
_OK = {topic: ok(topic) for topic in (DISPLACEMENT_TOPIC, VELOCITY_TOPIC, ANGLE_TOPIC)}
#: The Health name of each input stream (tow_common.input_guard.health_name), made once.
_HEALTH_NAME = {topic: health_name(topic) for topic in _OK}
#: The input streams a status lists, in order, without and with the tow-line angle.
_INPUTS = (DISPLACEMENT_TOPIC, VELOCITY_TOPIC)
_INPUTS_WITH_ANGLE = (*_INPUTS, ANGLE_TOPIC)


def _setpoint(payout: float, rate: float, health: list[Health], t: float) -> Setpoint:
    """``Setpoint(payout, rate, health, t, holding=False, publish=True)``, the setpoint of every
    good sample: the same instance (every field, set in field order) without the frozen
    dataclass's ``__init__``, which sets each through ``object.__setattr__`` (its only work: no
    ``__post_init__``; tests/compensation/test_lazy_status.py compares the two)."""
    setpoint = _new(Setpoint)
    state = setpoint.__dict__
    state["payout"], state["rate"], state["health"], state["t"] = payout, rate, health, t
    state["holding"], state["publish"] = False, True
    return setpoint


_new = object.__new__


def _tracking_text(method: str, payout: float, rate: float) -> tuple[str, dict[str, str]]:
    """Message and values of the OK ``setpoint`` status (a :class:`LazyHealth`'s render)."""
    return (f"tracking ({method}): payout {payout:.4g} m, rate {rate:.4g} m/s",
            {"payout_m": f"{payout:.6g}", "rate_m_s": f"{rate:.6g}"})


def _angle_text(theta: float, description: tuple[Any, ...] | None,
                replaced: int = 0) -> tuple[str, dict[str, str]]:
    """Message and values of the OK ``/tow/angle`` status for the angle in use ``theta`` (rad),
    the estimator's figures (:meth:`AngleEstimator.description`) and the samples the spike guard
    replaced since start: what ``ok(ANGLE_TOPIC, ...)`` made of them (a :class:`LazyHealth`'s
    render)."""
    phrase, values = describe_estimate(description)
    return (f"{ANGLE_TOPIC}: {math.degrees(theta):.3f} deg{phrase}",
            {"angle_rad": f"{theta:.9g}", **values, "spikes_replaced": str(replaced)})


def _angle_spike_warning(theta: float, field_name: str, jump: tuple[float, int, float] | None,
                         log: SpikeLog) -> Health:
    """WARN ``/tow/angle`` after the angle guard took an excursion longer than its reach as it came
    (``jump``: stamp s, samples, residual rad; within the last 2 s), or while it keeps replacing
    spikes (:data:`KEEPS_SPIKING` within 10 s)."""
    guard = log.guard
    values = {"topic": ANGLE_TOPIC, "field": field_name, "angle_rad": f"{theta:.9g}",
              "spikes_replaced": str(guard.replaced_samples), "spikes_recent": str(log.recent_spikes()),
              "jumps": str(guard.jumps)}
    if jump is not None:
        t, _, size = jump
        message = (f"{ANGLE_TOPIC}: {field_name} left the line of its last two samples by "
                   f"{math.degrees(size):+.1f} deg at t = {t:.3f} s and stayed off for more than "
                   f"{guard.reach} samples (the guard replaces shorter bursts; a line's top angle "
                   f"does not move {math.degrees(guard.floor):g} deg off that line in a sample): "
                   "taken as it came, a jump of the sensor or a burst longer than the guard's reach?")
        values["jump_t_s"] = f"{t:.9g}"
    else:
        message = (f"{ANGLE_TOPIC}: {log.recent_spikes()} spikes of {field_name} replaced within "
                   f"{log.window:g} s (each off the line of its neighbours by more than "
                   f"{math.degrees(guard.threshold):.3g} deg): a sensor that keeps spiking")
    return Health(_HEALTH_NAME[ANGLE_TOPIC], Level.WARN, message, values)


def _worse(current: Health | None, new: Health) -> Health:
    """``new`` unless ``current`` is a more severe problem (a dropped sample must not clear an error)."""
    if current is not None and current.level >= Level.ERROR and new.level < current.level:
        return current
    return new


def _waiting(topic: str) -> Health:
    return Health(
        health_name(topic),
        Level.STALE,
        f"{topic}: no valid message yet",
        {"topic": topic, "field": "header.stamp", "value": "none"},
    )
