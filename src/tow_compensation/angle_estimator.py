"""The tow-line angle the rigorous laws use: the measured angle, or an estimate of its slow mean.

Pure (no rclpy), typed. Angles in rad, times in s, displacements in m (frame ``seakeeping``, z up).

Why (docs/compensation-laws.md, "Why the measured angle does not help"): the top angle the sensor
reads is the angle of the line's first metres, which whip transversally with every wave (in the
preliminary tow 1.9 deg RMS at the wave frequencies, against a slow mean that moves only when the
tow speed or current changes). The rigorous laws put the whole measured angle into the payout
through ``dp/dtheta``; the whip part multiplies the sheave displacement a second time (second-order
payout terms at 0 and twice the wave frequency) and adds nothing the body needs. What the law needs
from the sensor is the slow part: the mean direction of the line, which a nominal angle gets wrong
once the tow speed or the current changes.

Modes (``compensator.angle_estimator``)
---------------------------------------
``measured`` (default; the paper): the measured angle, optionally through the first-order
low-pass ``compensator.angle_filter`` (time constant ``tau`` s, 0 = off), exact for a held input::

    theta_k = theta_{k-1} + (1 - exp(-dt / tau)) (m_k - theta_{k-1})

its rate the difference quotient ``(theta_k - theta_{k-1}) / dt``.

``mean``: a critically damped second-order low-pass (two equal first-order stages) whose time
constant follows the wave period, ``tau = compensator.angle_estimator_periods * T_w``::

    tau x1' = m - x1,   tau x2' = x1 - x2,   estimate = x2,   rate = (x1 - x2) / tau

advanced exactly for each sample ``m`` held over the interval ``dt`` since the previous one (the
convention of the first-order filter above; ``a = exp(-dt/tau)``, ``e1 = x1 - m``, ``e2 = x2 - m``)::

    x1 <- m + e1 a,    x2 <- m + (e2 + e1 dt / tau) a

``shift``: the nominal angle ``theta0`` (``compensator.nominal_tow_angle_deg``, what the simplified
laws use), moved only when the slow mean ``x2`` of ``mean`` has left it by more than the dead band
``delta = compensator.angle_shift_deg``. With ``d = x2 - theta0`` (the non-negative garrote of
Breiman 1995, a continuous threshold whose bias falls off as ``delta^2 / d``)::

    estimate = theta0 + g(d),   g(d) = d (1 - delta^2 / d^2)  for |d| > delta,  0 otherwise
    rate     = g'(d) x2_rate,   g'(d) = 1 + delta^2 / d^2     for |d| > delta,  0 otherwise

Why: in a steady tow the line's mean angle is the nominal one (the static solve's), and what the
slow mean adds to it is its own wander: the low-frequency part of the whip and the wave groups
(preliminary_irregular, Hs 2 m: +-0.5 deg around 30.7; flume_46cm's turbulence: +-1.0 deg around
43.2; flume_13cm: 0.3 deg), which the law turns into payout errors of either sign. A change of tow
speed or current moves the mean by degrees (preliminary_speed_change: 7 deg) and stays. So the
estimate is exactly ``theta0`` (Rigorous is Simplified) until the sensor says, beyond ``delta``,
that the nominal angle is wrong; then it follows the slow mean, less a bias ``delta^2 / |d|``
(0.14 deg for a 7 deg shift with delta 1 deg). ``delta = 0`` is ``mean``. A live change of
theta0 (:attr:`AngleEstimator.nominal`) applies from the next sample.

Gain at the wave frequency ``w = 2 pi / T_w``: ``1 / (1 + (w tau)^2)`` = 1/40.5 (2.5%) for one
period per stage, so a whip of amplitude A leaves a ripple of 0.025 A; a constant angle passes
exactly (gain 1 at 0 Hz). A step of the mean is followed as ``1 - (1 + t/tau) exp(-t/tau)``: 90%
after 3.89 tau, 95% after 4.74 tau, 99% after 6.64 tau; a ramp lags by ``2 tau`` (the mean delay).

**Dropouts.** The exact step above holds each sample over the whole interval since the previous
one. Across a gap longer than ``max_gap`` (the compensator's ``compensator.angle_stale_timeout``,
after which it holds the payout anyway) that would take the first sample after the gap, whip and
all, as the angle of the whole gap: after a 30 s dropout the estimate would jump to that one
sample. A gap carries no data, so ``mean`` and ``shift`` hold their state across it (rate 0) and
go on from the next interval.

``T_w``, the wave period: ``compensator.wave_period`` if given, else measured online as the mean
interval between up-crossings of the sheave's vertical displacement ``dz`` (the compensator's own
input, so no ship-motion keys are needed): an up-crossing is counted when ``dz`` rises through
``+h`` after having been below ``-h``, ``h = 0.25 * rms(dz)`` (hysteresis against noise; the mean
square a first-order average over ``RMS_TIME`` s), and ``T_w`` is the mean of the last
``PERIOD_CROSSINGS`` intervals. Until the first interval is known the estimate holds the first
measured angle (the settled tow's, where the compensator starts) and its rate is 0.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from tow_common.scenario import ScenarioError, get_float, get_str

MODES = ("measured", "mean", "shift")
RMS_TIME = 30.0  #: s, averaging time of the mean square of dz for the hysteresis band
HYSTERESIS = 0.25  #: band half-width in units of rms(dz)
PERIOD_CROSSINGS = 8  #: up-crossing intervals averaged into T_w


@dataclass(frozen=True)
class AngleEstimatorConfig:
    """``mode`` (MODES), ``angle_filter`` tau of ``measured`` (s, 0 = off), ``periods`` (stage time
    constant in wave periods, ``mean`` and ``shift``), ``wave_period`` (s, None = measured online),
    ``dead_band`` delta of ``shift`` (rad), ``max_gap`` (s: the compensator's
    ``compensator.angle_stale_timeout``) beyond which ``mean``/``shift`` do not integrate across a
    gap between samples."""

    mode: str = "measured"
    angle_filter: float = 0.0
    periods: float = 1.0
    wave_period: float | None = None
    dead_band: float = math.radians(1.0)
    #: s: a longer gap between samples carries no data, and ``mean``/``shift`` hold across it
    max_gap: float = math.inf

    @classmethod
    def from_params(cls, p: Mapping[str, Any]) -> AngleEstimatorConfig:
        """Keys ``compensator.angle_estimator``, ``.angle_filter``, ``.angle_estimator_periods``,
        ``.wave_period``, ``.angle_shift_deg`` (ScenarioError naming the key on a bad value)."""
        mode = get_str(p, "compensator.angle_estimator", "measured", choices=MODES)
        tau = get_float(p, "compensator.angle_filter", 0.0, non_negative=True)
        if mode != "measured" and tau > 0.0:
            raise ScenarioError(
                f"{tau} s: the first-order angle filter belongs to compensator.angle_estimator "
                f"'measured'; {mode!r} has its own low-pass (compensator.angle_estimator_periods)",
                key="compensator.angle_filter",
            )
        wave_period = None
        if "compensator.wave_period" in p:
            wave_period = get_float(p, "compensator.wave_period", positive=True)
        return cls(
            mode=mode,
            angle_filter=tau,
            periods=get_float(p, "compensator.angle_estimator_periods", 1.0, positive=True),
            wave_period=wave_period,
            dead_band=math.radians(get_float(p, "compensator.angle_shift_deg", 1.0, non_negative=True)),
        )


class WavePeriod:
    """Online mean up-crossing period of a zero-mean signal (module docstring), s."""

    def __init__(self) -> None:
        self._mean_square: float | None = None
        self._last_t: float | None = None
        self._below = False
        self._last_crossing: float | None = None
        self._intervals: deque[float] = deque(maxlen=PERIOD_CROSSINGS)

    @property
    def period(self) -> float | None:
        """Mean of the last up-crossing intervals, s; None before the first interval."""
        return sum(self._intervals) / len(self._intervals) if self._intervals else None

    def new_time_line(self) -> None:
        """The stamps start a new time line (a clock stepped back): the next sample starts the
        timing again; the intervals and the mean square measured so far are kept."""
        self._last_t = None
        self._last_crossing = None

    def observe(self, t: float, value: float) -> None:
        """One sample ``value`` at time ``t`` (increasing; others are ignored)."""
        if not math.isfinite(value) or (self._last_t is not None and t <= self._last_t):
            return
        dt = 0.0 if self._last_t is None else t - self._last_t
        self._last_t = t
        square = value * value
        if self._mean_square is None:
            self._mean_square = square
        else:
            self._mean_square += (1.0 - math.exp(-dt / RMS_TIME)) * (square - self._mean_square)
        band = HYSTERESIS * math.sqrt(self._mean_square)
        if band <= 0.0:
            return
        if value < -band:
            self._below = True
        elif value > band and self._below:
            self._below = False
            if self._last_crossing is not None:
                self._intervals.append(t - self._last_crossing)
            self._last_crossing = t


class AngleEstimator:
    """The angle the rigorous laws use and its rate, from the measured samples (module docstring)."""

    def __init__(self, config: AngleEstimatorConfig, nominal: float | None = None) -> None:
        """``nominal``: theta0 (rad), required by ``shift``."""
        if config.mode == "shift" and nominal is None:
            raise ValueError("compensator.angle_estimator 'shift' needs the nominal tow angle theta0")
        self.config = config
        self.nominal = nominal
        self._waves = WavePeriod()
        self._prev: tuple[float, float] | None = None  # (stamp, estimate) of the last sample
        self._x1 = 0.0  # first stage of ``mean``/``shift``, rad
        self._x2 = 0.0  # second stage (the slow mean), rad
        self._rate = 0.0

    @classmethod
    def from_params(cls, p: Mapping[str, Any], nominal: float | None = None) -> AngleEstimator:
        return cls(AngleEstimatorConfig.from_params(p), nominal)

    @property
    def wave_period(self) -> float | None:
        """``T_w`` in use (s): the configured one, else the measured one (None before known)."""
        return self.config.wave_period if self.config.wave_period is not None else self._waves.period

    @property
    def time_constant(self) -> float | None:
        """tau of the ``mean``/``shift`` low-pass per stage, s (None while ``T_w`` is unknown); the
        ``measured`` mode's ``angle_filter``."""
        if self.config.mode == "measured":
            return self.config.angle_filter
        period = self.wave_period
        return None if period is None else self.config.periods * period

    @property
    def estimate(self) -> float | None:
        """The angle in use, rad (None before the first sample)."""
        return None if self._prev is None else self._prev[1]

    @property
    def slow_mean(self) -> float | None:
        """``mean``/``shift``: the slow mean ``x2`` of the measured angle, rad (None in ``measured``
        or before the first sample)."""
        return None if self.config.mode == "measured" or self._prev is None else self._x2

    def describe(self) -> tuple[str, dict[str, str]]:
        """What the estimate is, for ``/diagnostics``: a phrase and key values (deg)."""
        return describe_estimate(self.description())

    def description(self) -> tuple[Any, ...] | None:
        """The figures :meth:`describe` formats, as they are now (None: nothing to describe, as
        in ``measured``): immutable, so they can be formatted later (:func:`describe_estimate`)."""
        mean = self.slow_mean
        if mean is None:
            return None
        if self.config.mode == "mean":
            return ("mean", mean, self.time_constant)
        return (self.config.mode, mean, self.nominal, self.config.dead_band)

    @property
    def rate(self) -> float:
        """Its rate, rad/s (the ``measured`` mode: the difference quotient of the last interval)."""
        return self._rate

    def new_time_line(self, *, displacement: bool = False) -> None:
        """The stamps of the angle (or, ``displacement``, of the sheave displacement for the wave
        period) start a new time line (a clock stepped back: ``StreamGuard``'s restart). No step
        across the lines can be timed: the next angle is taken as after a dropout (the slow mean
        held, ``measured`` restarting at the new sample; the rate 0), the wave period's timing
        starts again."""
        if displacement:
            self._waves.new_time_line()
        elif self._prev is not None:
            self._prev = (-math.inf, self._prev[1])  # dt = inf: update's dropout branch

    def observe_displacement(self, t: float, dz: float) -> None:
        """The sheave's vertical displacement ``dz`` (m) at ``t``, for the online wave period."""
        if self.config.mode != "measured" and self.config.wave_period is None:
            self._waves.observe(float(t), float(dz))

    def update(self, stamp: float, measured: float) -> float:
        """Take one valid measured angle (rad) stamped ``stamp`` (s, increasing); the estimate."""
        stamp, measured = float(stamp), float(measured)
        if self._prev is None:
            self._x1 = self._x2 = measured
            self._rate = 0.0
            theta = measured if self.config.mode != "shift" else self._shifted(0.0)
            self._prev = (stamp, theta)
            return theta
        prev_stamp, prev = self._prev
        dt = stamp - prev_stamp
        if self.config.mode == "measured":
            theta = measured
            if self.config.angle_filter > 0.0:
                theta = prev + (1.0 - math.exp(-dt / self.config.angle_filter)) * (measured - prev)
            self._rate = (theta - prev) / dt if dt > 0.0 else 0.0
        else:
            tau = self.time_constant
            mean_rate = 0.0
            if dt > self.config.max_gap:  # a dropout: no data over it, so the low-pass holds
                tau = None  # (integrating would take this one sample as the angle all along)
            if tau is not None:  # else no wave period yet: hold the first angle
                a = math.exp(-dt / tau)
                e1, e2 = self._x1 - measured, self._x2 - measured
                self._x1 = measured + e1 * a
                self._x2 = measured + (e2 + e1 * dt / tau) * a
                mean_rate = (self._x1 - self._x2) / tau
            if self.config.mode == "mean":
                theta, self._rate = self._x2, mean_rate
            else:
                theta = self._shifted(mean_rate)
        self._prev = (stamp, theta)
        return theta

    def _shifted(self, mean_rate: float) -> float:
        """``shift``: theta0 + g(x2 - theta0), and its rate into ``_rate`` (module docstring)."""
        assert self.nominal is not None  # checked in __init__
        d, delta = self._x2 - self.nominal, self.config.dead_band
        if abs(d) <= delta:
            self._rate = 0.0
            return self.nominal
        ratio = (delta / d) ** 2
        self._rate = (1.0 + ratio) * mean_rate
        return self.nominal + d * (1.0 - ratio)


def describe_estimate(description: tuple[Any, ...] | None) -> tuple[str, dict[str, str]]:
    """:meth:`AngleEstimator.describe` of the figures :meth:`AngleEstimator.description` took."""
    if description is None:
        return "", {}
    mode, mean = description[0], description[1]
    values = {"angle_estimator": mode, "slow_mean_deg": f"{math.degrees(mean):.3f}"}
    if mode == "mean":
        return f" (slow mean, tau {description[2] or 0.0:.3g} s)", values
    nominal, dead_band = description[2], description[3]
    assert nominal is not None
    off = math.degrees(mean - nominal)
    band = math.degrees(dead_band)
    values |= {"nominal_deg": f"{math.degrees(nominal):.3f}", "shift_deg": f"{off:.3f}"}
    if abs(off) <= band:
        return f" (nominal; the line's slow mean is {off:+.2f} deg off it, within {band:g} deg)", values
    return (f" (shifted: the line's slow mean is {off:+.2f} deg off the nominal "
            f"{math.degrees(nominal):.2f} deg; compensator.nominal_tow_angle_deg is out of date)",
            values)
