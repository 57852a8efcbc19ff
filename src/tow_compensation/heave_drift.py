"""The slow part of an IMU heave estimate: the drift that says the estimate is wrong.

Wave heave oscillates about a fixed mean, within the wave band (periods of a few seconds to
about 20 s); a ship has no vertical motion much slower than its waves. The drift-free filter of
:mod:`tow_compensation.heave_estimator` rejects a *constant* accelerometer bias (its ``m = 3``
zeros at the origin), but a bias that *changes* while the estimate is ``ok`` (a MEMS bias
shifting with temperature or after a shock, a tilt error of the attitude leaking gravity) passes
through it as a slow transient ``b h(t)``: ``h`` rises as ``t^2 / 2`` and peaks near
``2 / wc^2`` after about half a cut-off period. On the flume filter (10 s cut-off, 4 cm / 2 s
motion) 1 mg on z is 50 mm of heave error 4.8 s later; on the default bank in a 2 m sea (48 s
cut-off) it is 1.16 m 26 s later. Nothing in the estimate's own checks sees it until
``heave.max_displacement`` (15 m).

:class:`HeaveDriftMonitor` measures that slow part and compares it with what wave motion allows::

    d(t)  = z_hat through 1 / (1 + s / w_d)^3,  w_d = 2 pi / (DRIFT_PERIODS T_z)       (m)
    T_z   = 2 pi sqrt(<(z_hat - d)^2> / <v_hat^2>)   (the displacement's mean period, s)
    Hs    = 4 sqrt(<(z_hat - d)^2>)  (exponential means, time constant tau; d of the sample
            before; the significant heave of the wave part, m)
    drift when |d| > heave.max_drift + heave.max_drift_fraction * Hs

``<.>`` are exponential means over ``tau``; until ``T_z`` is known (a plain mean over the first
samples: at once) the estimator's mean wave period, else its design period, stands in. ``T_z``,
not the estimator's ``T_m = 2 pi rms(v) / rms(a)``: the acceleration weighs the short waves, and
in a swell under a wind sea (Hs 1.5 m at 16 s and 6 s) ``T_m`` was 3.8 s, a low-pass at 4 ``T_m``
passed the swell by a third, and the check called 35 drifts an hour; the displacement weighs the
swell. Each stage
is stepped exactly for its ``dt`` (``y += (1 - exp(-w_d dt)) (u - y)``, a first-order hold is not
needed at these rates). A wave of period ``T_z`` leaks into ``d`` by ``(1 + DRIFT_PERIODS^2)^-1.5``
(1.4 %), one at ``2 T_z`` by 9 %.

The defaults are measured, not guessed (``tests/compensation/test_heave_drift.py``,
``docs/ship-motion.md`` "Drift"): over 3 h per sea on the default bank with 60 ug/sqrt(Hz)
accelerometer noise at 20 Hz, the largest ``|d|`` against the tolerance ``0.1 m + 0.1 Hs`` was
0.15-0.33 in wind seas (Hs 1-4 m, Tp 5-12 s), 0.66 in a 0.5 m / 15 s swell (the noise through the
100 s cut-off dominates there; 0.11 for a still IMU) and 0.39-0.57 in three swells under wind seas
(Hs 1-2 m at 14-20 s with 1-2 m at 5-8 s): a margin of 1.5 or more. It is a ship-scale default: a
flume-scale filter needs ``heave.max_drift`` of a few millimetres (5 mm in the fault matrix).

Detection cannot be immediate: the slow part of a wave record is known only over a few wave
periods, and the error grows from the first sample (``b t^2 / 2``). For steps near the tolerance
the check comes at or after the transient's peak (1 mg on the flume: 5.3 s, the peak at 4.8 s); what
it changes is that the status no longer says OK for the rest of it (a cut-off period and more),
the winch holds and the bias is fitted again (:meth:`HeaveEstimator._drift`); for larger steps it
also cuts the peak (5 mg in a 2 m sea: 3.1 m at OK against 7.7 m).

Surge and sway (``HeaveEstimator.drift_axes``) are watched alike: the sheave laws pay out
``dx cos(theta)``, and a bias on x, a tilt error, or the ship changing speed (a slow horizontal
acceleration) is a transient of metres there. Two differences, measured (docs/ship-motion.md,
"Horizontal drift"): a horizontal axis' low-pass follows its own ``T_z`` only up to
:data:`HORIZONTAL_PERIOD_CAP` times the heave's (a quiet axis, surge in a beam sea, would take
the transient itself for its waves: ``T_z`` 130 s, a 1 mg step seen 158 s late), and not the
heave's alone (in a swell under a wind sea the surge then called 31 drifts an hour). On every
axis ``Hs`` is taken from the *wave part* ``z_hat - d``, so a drift does not raise its own
tolerance.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

#: Period of the drift low-pass in mean wave periods (its cut-off is ``1 / (DRIFT_PERIODS T_m)``).
DRIFT_PERIODS = 4.0
#: Order of the drift low-pass (critically damped stages).
DRIFT_ORDER = 3
#: A horizontal axis' own ``T_z`` is taken up to this many times the heave's (module docstring).
HORIZONTAL_PERIOD_CAP = 2.0


@dataclass(frozen=True)
class Drift:
    """A drift beyond the tolerance: the slow part ``offset`` (m), the ``tolerance`` (m) and the
    significant heave ``hs`` (m) it was set from."""

    offset: float
    tolerance: float
    hs: float


class HeaveDriftMonitor:
    """Slow part of a heave estimate against ``max_drift + max_drift_fraction * Hs`` (module
    docstring). ``time_constant`` (s) is the averaging time of ``Hs``."""

    def __init__(self, max_drift: float, max_drift_fraction: float, time_constant: float,
                 *, period_cap: float | None = None) -> None:
        self.max_drift = max_drift
        self.max_drift_fraction = max_drift_fraction
        self.time_constant = time_constant
        #: None: the low-pass follows this series' own ``T_z`` once known; a number: its own
        #: ``T_z`` up to that many times the ``period`` given to :meth:`update` (a horizontal
        #: axis: :data:`HORIZONTAL_PERIOD_CAP` times the heave's)
        self.period_cap = period_cap
        self.reset()

    def reset(self) -> None:
        """Start over (the estimate restarted): the low-pass from zero, ``Hs`` unknown."""
        self._stages = [0.0] * DRIFT_ORDER
        self._mean_square = 0.0
        self._rate_square = 0.0
        self._elapsed = 0.0
        self.offset = 0.0  #: the slow part of the estimate, m

    @property
    def hs(self) -> float:
        """Significant heave of the estimate's wave part so far, m (4 rms of ``z_hat - d``)."""
        return 4.0 * math.sqrt(self._mean_square)

    @property
    def tolerance(self) -> float:
        """Largest slow part accepted now, m."""
        return self.max_drift + self.max_drift_fraction * self.hs

    @property
    def period(self) -> float:
        """The displacement's mean period ``T_z`` so far, s (NaN before any motion)."""
        if not self._rate_square > 0.0:
            return math.nan
        return 2.0 * math.pi * math.sqrt(self._mean_square / self._rate_square)

    def update(self, dt: float, heave: float, rate: float, period: float) -> Drift | None:
        """One sample ``dt`` s after the last: ``heave`` (m) and its ``rate`` (m/s) estimated (or
        a horizontal axis' displacement and rate), the mean wave ``period`` (s, used until
        ``T_z`` is known, and as the cap of :attr:`period_cap`). The
        :class:`Drift` when the slow part is beyond the tolerance, else None."""
        if not (dt > 0.0 and period > 0.0 and math.isfinite(heave) and math.isfinite(rate)):
            return None
        self._elapsed += dt
        # exponential mean with the start weighted as a plain mean (no bias toward 0)
        g = min(1.0, max(dt / self.time_constant, dt / self._elapsed))
        wave = heave - self.offset  # the wave part: the slow part so far does not raise Hs
        self._mean_square += g * (wave * wave - self._mean_square)
        self._rate_square += g * (rate * rate - self._rate_square)
        own = self.period
        if own > 0.0:  # (NaN fails)
            period = own if self.period_cap is None else min(own, self.period_cap * period)
        alpha = -math.expm1(-2.0 * math.pi * dt / (DRIFT_PERIODS * period))
        u = heave
        stages = self._stages
        for k in range(DRIFT_ORDER):
            stages[k] += alpha * (u - stages[k])
            u = stages[k]
        self.offset = u
        tolerance = self.tolerance
        if abs(u) > tolerance:
            return Drift(u, tolerance, self.hs)
        return None
