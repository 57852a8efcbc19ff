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

    d(t)  = z_hat through 1 / (1 + s / w_d)^3,  w_d = 2 pi / (DRIFT_PERIODS T_m)       (m)
    Hs    = 4 sqrt(<z_hat^2>)  (exponential mean, time constant tau; the significant heave, m)
    drift when |d| > heave.max_drift + heave.max_drift_fraction * Hs

``T_m`` is the mean wave period (s) the estimator measures, else its design period. Each stage
is stepped exactly for its ``dt`` (``y += (1 - exp(-w_d dt)) (u - y)``, a first-order hold is not
needed at these rates). A wave of period ``T_m`` leaks into ``d`` by ``(1 + DRIFT_PERIODS^2)^-1.5``
(1.5 %), one at ``2 T_m`` by 11 %.

The defaults are measured, not guessed (``tests/compensation/test_heave_drift.py``,
``docs/ship-motion.md`` "Drift"): over 3 h of JONSWAP seas (Hs 1-4 m, Tp 5-15 s, 60 ug/sqrt(Hz)
accelerometer noise at 20 Hz) on the default bank, ``max |d|`` was 4.7-5.7 % of Hs in wind seas
and 98 mm in a 0.5 m / 15 s swell, where the accelerometer noise through the 100 s cut-off
dominates (55 mm for a still IMU). So the default tolerance is ``0.1 m + 0.1 Hs``: above both
with a margin of about 1.5. It is a ship-scale default: a flume-scale filter needs
``heave.max_drift`` of a few millimetres (5 mm in the fault matrix).

Detection cannot be immediate: the slow part of a wave record is known only over a few wave
periods, and the error grows from the first sample. It is the difference between an ``ok``
status for the whole transient (a cut-off period) and an ERROR, a held winch and a re-fitted bias
after a few wave periods (:meth:`HeaveEstimator._drift`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

#: Period of the drift low-pass in mean wave periods (its cut-off is ``1 / (DRIFT_PERIODS T_m)``).
DRIFT_PERIODS = 4.0
#: Order of the drift low-pass (critically damped stages).
DRIFT_ORDER = 3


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

    def __init__(self, max_drift: float, max_drift_fraction: float, time_constant: float) -> None:
        self.max_drift = max_drift
        self.max_drift_fraction = max_drift_fraction
        self.time_constant = time_constant
        self.reset()

    def reset(self) -> None:
        """Start over (the estimate restarted): the low-pass from zero, ``Hs`` unknown."""
        self._stages = [0.0] * DRIFT_ORDER
        self._mean_square = 0.0
        self._elapsed = 0.0
        self.offset = 0.0  #: the slow part of the estimate, m

    @property
    def hs(self) -> float:
        """Significant heave of the estimate so far, m (4 rms)."""
        return 4.0 * math.sqrt(self._mean_square)

    @property
    def tolerance(self) -> float:
        """Largest slow part accepted now, m."""
        return self.max_drift + self.max_drift_fraction * self.hs

    def update(self, dt: float, heave: float, period: float) -> Drift | None:
        """One sample ``dt`` s after the last: ``heave`` (m) estimated, mean wave ``period`` (s).
        The :class:`Drift` when the slow part is beyond the tolerance, else None."""
        if not (dt > 0.0 and period > 0.0 and math.isfinite(heave)):
            return None
        self._elapsed += dt
        # exponential mean with the start weighted as a plain mean (no bias toward 0)
        g = min(1.0, max(dt / self.time_constant, dt / self._elapsed))
        self._mean_square += g * (heave * heave - self._mean_square)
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
