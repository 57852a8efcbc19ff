"""IMU-only estimate of heave, surge and sway: a drift-free double integrator that earns its OK.

An MRU has no position sensor: it rotates the specific force ``f`` (body) into the seakeeping
frame with its attitude ``R``, removes gravity and the accelerometer bias,
``a = R (f - b) - (0, 0, g)``, and integrates ``a`` twice. Pure double integration drifts (any
residual bias grows as ``b t^2 / 2``), so the integration is wrapped in a high-pass that leaves the
wave band alone. :class:`HeaveEstimator` adds what makes the estimate safe to act on: it measures
``g`` and ``b``, holds its output until the filter has settled, checks the estimate against
physical bounds and restarts after a dropout (sections below).

Transfer function. The estimate ``z_hat = T(s) z`` of the true displacement ``z`` is made with a
complementary ("phase-matched") high-pass of order ``n`` with an ``m``-fold zero at the origin::

    D(s) = (s + wc)^n = sum_i C(n, i) wc^i s^(n - i)
    N(s) = s^m * (the n - m + 1 highest terms of D),  so  1 - T(s) = (D(s) - N(s)) / D(s)
    T(s) = N(s) / D(s)          displacement from true displacement
    G_z(s) = T(s) / s^2         displacement from acceleration   (what is implemented)
    G_v(s) = T(s) / s           velocity from acceleration

``1 - T`` starts with the ``s^(m-1)`` term of D, so the error falls as ``C(n, m-1) (wc/w)^(n-m+1)``
above the cut-off, instead of ``n wc/w`` for a plain ``s^n/(s+wc)^n``: with the defaults
``n = 5, m = 3`` the gain error is ``~10 (wc/w)^3`` and the phase error small (a few degrees at
``w = 5 wc``, see ``docs/ship-motion.md`` for the table). ``m = 3`` makes the steady-state
displacement response to a constant accelerometer bias (or a gravity mismatch) zero, ``T(0)/s^2``
having a simple zero at ``s = 0``; but its start-up transient is ``~2 b / wc^2`` at its peak (for
n = 5: 1.97 b / wc^2, metres for b = 5e-3 m/s^2 and cut-off periods of 25-200 s), which is why the
bias is measured and removed *before* the filter starts, and the output held until it settles.
The price of the matched numerator is gain above 1 near the cut-off (peak ``|T|`` about 1.95 for
n = 5) that amplifies noise there.

Adaptive cut-off (``heave.adaptive``, default true). A fixed cut-off is a compromise: the noise
of the estimate grows as ``cutoff_period^1.5`` (white accelerometer noise through ``T/s^2``), the
in-band error shrinks as ``cutoff_period^-3``. Like commercial MRUs, the estimator measures the
mean period of the vertical motion, ``T_m = 2 pi rms(v_z) / rms(a_z)``, and runs a bank of these
filters (cut-off periods 25, 50, 100, 200 s by default) whose two members bracketing
``cutoff_ratio * T_m`` (10 by default) are blended (see :class:`AdaptiveIntegrator`).

Implementation: ``G_z`` and ``G_v`` share the state of ``1/D(s)`` in controllable canonical form
(``x' = A x + B a``), discretised exactly for each step's ``dt`` (zero-order hold on the average
of the two end accelerations, which removes the half-sample delay); the members of the adaptive
bank are stepped as one block-diagonal system (:class:`IntegratorBank`). Each axis of
seakeeping (x surge, y sway, z heave) runs the same filter.

Warm-up state machine (:class:`HeaveEstimator`, states ``measuring`` -> ``settling`` -> ``ok``,
and ``ok`` -> ``reacquiring`` -> ``ok`` after a dropout):

* ``measuring`` (``imu.gravity: auto``, the default): for ``heave.gravity_window`` s (60) the
  estimator only averages; nothing is integrated. Then (section "Gravity and bias") ``g`` and the
  bias ``b`` are set and the filter starts from rest on the corrected acceleration.
* ``settling``: the filter runs, its output is withheld (``valid`` false) for ``heave.settle_time``
  s after its (re)start: the start-up transient of a residual bias and of the unknown initial
  velocity must die out first (section "Settling time").
* ``ok``: the estimate is output, checked against the plausibility bounds on every sample.

A fault is an ERROR kept visible (``status``) until the estimator is ``ok`` again:

* ``frame``: the mean vertical specific force points down (``< 0``; an ENU/FLU IMU at rest reads
  +g up, an NED/FRD one -g): ``imu.frame`` is wrong. Checked on the plain mean of the first
  :data:`EARLY_CHECK_TIME` s of every window (no ship makes that mean negative: it would take a
  downward acceleration above g for a whole second) and on the window's estimate.
* ``gravity``: the measured ``g`` is more than :data:`GRAVITY_TOLERANCE` (0.1 m/s^2) from Earth's
  standard 9.80665 m/s^2 (Earth's gravity lies between 9.780 and 9.832): a scale or unit error
  (an IMU reporting in g, say), or, with a numeric ``imu.gravity``, more than
  :data:`NUMERIC_GRAVITY_TOLERANCE` (1 mg) from that value (no bias is estimated then: an
  uncalibrated bias, or a wrong value). The early check uses the looser :data:`EARLY_TOLERANCE`.
  After either the window is measured again, and the output stays withheld.
* ``implausible``: in ``ok``, ``|heave| > heave.max_displacement``, ``|heave rate| > heave.max_rate``
  or ``hypot(surge, sway) > heave.max_horizontal``: no output, the filter is reset (and, in auto
  mode, gravity and bias measured again: an accelerometer step changes the bias) and the warm-up
  starts over.
* ``diverged``: a non-finite filter output (defensive; not reachable from valid input): as
  ``implausible``.

Gravity and bias (``imu.gravity: auto``). Over the window the estimator forms Hann-weighted means
(weights ``sin^2(pi tau / W) dt``, ``tau`` the time since the window opened) of the vertical
specific force ``(R f)_z``, of the body specific force ``f`` and of the body's up axis
``R^T e_z``, and sets::

    g = <(R f)_z>,           b = <f> - g <R^T e_z>      (m/s^2, b in IMU axes)

so that ``R b`` is the horizontal part of the mean ``R f`` (the horizontal means are the
horizontal bias, including the gravity a constant attitude error leaks sideways) and ``g``
absorbs the vertical bias: for a still IMU ``a = R (f - b) - g e_z`` is exactly zero, whatever
the tilt. A body-frame ``b`` stays right when the ship turns. The Hann weights matter on a moving
ship: a plain mean of the acceleration over ``W`` is ``(v(W) - v(0)) / W`` (0.01 m/s^2 for 0.5 m/s
of heave velocity over 60 s: metres of transient), the Hann mean of a wave of frequency ``w`` is
down by ``~(w W)^-3`` instead. A numeric ``imu.gravity`` uses that ``g``, estimates no bias and
starts the filter at once; the window then only checks frame and scale.

Settling time (``heave.settle_time``, default :func:`default_settle_time`). For one filter the
start-up transients are: the response to an acceleration step (a residual bias) and to an
acceleration impulse (an initial velocity the filter did not see: a restart while the ship moves).
``settle_cutoff_periods`` computes, once per (order, zeros), the last time any of the displacement
and velocity responses to those two inputs is off its final value by more than
:data:`SETTLE_FRACTION` (0.1 %) of its peak, in cut-off periods (2.66 for n = 5, m = 3; the filters
are scaled copies of each other, so the time scales with the cut-off period). The default settle
time is that times the slowest cut-off period the output can use (``cutoff_period``, or the bank's
longest member when adaptive): 532 s for the default bank (25-200 s), 319 s for a fixed 120 s
cut-off. 0.1 % rather than 1 %: after a restart at a heave velocity ``V`` the residual is
``0.001 x 0.93 V / wc``, 3 cm for V = 1 m/s and a 200 s cut-off (1 % would leave 30 cm).

Dropouts. A step longer than ``heave.max_gap`` (0.1 s: a few samples; plus the 1 us
``STAMP_TOLERANCE_S``, so a 10 Hz IMU is not cut by rounding) between the stamps of two valid
samples, or a stamp that does not increase, ends the estimate: nothing is interpolated across
the gap. Before the estimate was ``ok`` (and for a gap longer than ``heave.max_dropout``, 30 s) the
filter restarts from rest and re-enters ``settling`` (keeping ``g``, ``b`` and the measured
period); a dropout while ``measuring`` restarts the window.

Slow IMUs. The filter is discretised exactly for each step on the piecewise-linear acceleration
between samples; what a slow IMU loses is that interpolation: about ``(2 pi / N)^2 / 12`` of
the amplitude for N samples per wave period, and the phase with it. Measured (a sinusoidal
heave, fixed cut-off 10 wave periods, whose own in-band error is 0.97 % at 100 Hz; largest error
in % of the amplitude): a 2 s wave 0.97 / 1.50 / 6.1 / 38 % at 100 / 10 / 5 / 2 Hz; 5 s: 0.97 /
0.89 / 1.08 / 6.1 %; 8 s: 0.98 / 0.93 / 0.88 / 2.3 %; 15 s: 0.98 / 0.96 / 0.93 / 0.92 %. So the
filter needs about 20 samples per wave period (:data:`SAMPLES_PER_PERIOD`): 10 Hz for the
flume's 2 s, 5 Hz for a ship's 5-15 s (an MRU's 5 % with room). The gap limit is
``max(heave.max_gap, 2.5 m)``, ``m`` the stream's own step (the median of its last 5 steps, from
the third on), for ``m`` up to 0.11 s: a 10-25 Hz IMU is taken as it is, and a dropout is still
two missing samples in a row (0.25 s at 10 Hz); at 25 Hz and above (the shipped 100 Hz) ``2.5 m``
is below 0.1 s and nothing changes. A slower stream is refused from its third step, ERROR
``steps of 0.2 s (5 Hz) exceed heave.max_gap 0.1 s, so every step is a dropout; the heave filter
needs 20 samples per wave period ...: for waves of 4 s or longer set heave.max_gap: 0.5``: only
the user knows whether the waves are long enough for the rate, and says so with the key (the
limit is then ``max(heave.max_gap, 2.5 m)`` for any ``m``).

Re-acquisition (``reacquiring``: from ``ok``, a gap up to ``heave.max_dropout``). Gravity and bias
are still known, so only the motion state is lost, and restarting the filter from rest would cost
the whole settling time (532 s by default) for the unknown initial velocity alone. Instead the
estimator collects ``L = heave.reacquire_periods`` (5) mean wave periods of new data (at least
:data:`MIN_REACQUIRE_TIME`; :meth:`HeaveEstimator.reacquire_time`), output withheld, and then:

1. takes what is left of the accelerometer bias from the filter as it was before the gap
   (:meth:`IntegratorBank.input_offset`: the slowest member's state holds the input's constant
   part, the wave leaking in by ``(wc / omega)^n``) and removes it from the new data;
2. fits the wave over the window from those accelerations alone (:func:`baseline_motion`):
   velocity and displacement of wave motion average to zero (Hann-weighted means), which fixes
   the two integration constants; the fit is best in the middle of the window;
3. sets the filter there to the steady state of a sinusoid through the fitted displacement and
   velocity at the window's mean period, per axis (:func:`window_period`,
   :meth:`IntegratorBank.wave_state`), plus the steady state of the constant residual
   (:meth:`IntegratorBank.offset_state`): the state a long run on that input reaches, so no
   start-up transient follows (without the residual's part the bias's whole start-up transient,
   ``~2 b / wc^2``, would);
4. runs the filter through the second half of the window; the estimate is ``ok`` again at its
   end.

For a sinusoid this is exact up to the wave's leak into the residual (the same output as a
filter that never saw the gap, to 0.06 mm on 4 cm); in an irregular sea what is left is the
fit's error on the sea's slow content, within the uninterrupted estimator's own error for a
JONSWAP sea with 5 periods
(``tests/compensation/test_heave_estimator.py``, ``docs/ship-motion.md``). The replay costs one
filter step per collected sample, once, in the sample that completes the window.

Guards. No input raises, and no output is non-finite: a sample with a non-finite time, a rotation
entry beyond 1 or a specific force beyond :data:`MAX_SPECIFIC_FORCE` is ignored (``valid`` false,
nothing changes); a step of the bank longer than :data:`MAX_STEP` is not taken (the bank restarts);
the blend weights accept any target (``log`` of a non-positive or non-finite target is never
taken); the period estimate is used only when finite and positive.
"""

from __future__ import annotations

import bisect
import math
from collections import deque
from dataclasses import dataclass, field, replace
from functools import lru_cache
from math import comb

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import expm

from tow_common.health import Level
from tow_common.scenario import Params, ScenarioError, get_bool, get_float, get_int
from tow_common.stream_sync import STAMP_TOLERANCE_S
from tow_compensation.heave_drift import HORIZONTAL_PERIOD_CAP, Drift, HeaveDriftMonitor
from tow_compensation.spike_guard import SpikeGuard, SpikeLog

Matrix = NDArray[np.float64]
Rows = tuple[tuple[float, float, float], tuple[float, float, float], tuple[float, float, float]]

STANDARD_GRAVITY = 9.80665  #: m/s^2, Earth's standard gravity (the reference of the checks)
#: Largest ``|g - STANDARD_GRAVITY|`` (m/s^2) of a window's gravity estimate (Earth: 9.780-9.832).
GRAVITY_TOLERANCE = 0.1
#: Largest ``|g - imu.gravity|`` (m/s^2, 1 mg) of a window's estimate when ``imu.gravity`` is a
#: number: no bias is estimated then, and a mismatch of 1 mg still leaves 0.1 % x 1.97 x 0.0098
#: / wc^2 = 2 cm of start-up transient when the output starts (200 s cut-off).
NUMERIC_GRAVITY_TOLERANCE = 0.01
#: Length (s) of the plain mean of the vertical specific force that is checked first.
EARLY_CHECK_TIME = 1.0
#: Largest ``|g - STANDARD_GRAVITY|`` (m/s^2) of that 1 s mean (a ship's acceleration averages
#: well below half a g over 1 s; a unit or scale error does not).
EARLY_TOLERANCE = 5.0
#: Largest accepted specific-force component, m/s^2 (16 g: a common MEMS full scale; a ship
#: never comes near it).
MAX_SPECIFIC_FORCE = 16.0 * STANDARD_GRAVITY
#: Fraction of its peak within which every start-up response must stay (see "Settling time").
SETTLE_FRACTION = 1e-3
#: Longest step the bank takes, s (longer: restart; the estimator's ``max_gap`` is far below).
MAX_STEP = 1e4
#: Order of the Taylor series of ``exp(M d)`` for a step's offset ``d`` from the 1 ms grid.
TAYLOR_ORDER = 6
#: Largest ``|d| ||M||_1`` for that series: its remainder is then below 0.01^7 / 7! ~ 2e-18.
TAYLOR_MAX_NORM = 0.01

#: Shortest re-acquisition window, s (a fit needs some samples whatever the period).
MIN_REACQUIRE_TIME = 2.0
#: Re-acquisition window after a drift, in re-acquisition windows: the bias is fitted there too,
#: and over 5 mean periods of a 2 m JONSWAP sea its fit was 13 % off (1.13 mg for a 1 mg step:
#: 190 mm of heave error after), over 10 periods 0.1 % (60 mm, the estimator's own 52 mm).
DRIFT_REFIT_FACTOR = 2.0
#: What each seakeeping axis' estimate is called in the fault messages.
AXIS_MOTION = ("surge", "sway", "heave")
#: The cause a horizontal drift adds: the ship's own speed or heading changing (a manoeuvre is a
#: slow horizontal acceleration the drift-free filter answers with a transient of metres).
HORIZONTAL_DRIFT_CAUSE = ", or the ship changing speed or heading"

#: The IMU's own step (s) is the median of its last :data:`RATE_STEPS` steps (dropouts among
#: them), once it has at least :data:`RATE_MIN_STEPS`; see "Slow IMUs" in the module docstring.
RATE_STEPS = 5
RATE_MIN_STEPS = 3
#: A stream slower than 25 Hz steps over up to this many of its own steps (a dropout is then
#: two samples missing in a row, as 0.1 s is at 30 Hz).
GAP_STEPS = 2.5
#: Samples per wave period the filter needs ("Slow IMUs": 1.5 % of the heave at 20, 6 % at 10).
SAMPLES_PER_PERIOD = 20
#: Fewer samples per measured mean wave period than this make an ``ok`` estimate WARN (about 3 %
#: of the heave and its phase: the measured 1.5 % at 20 and 6.1 % at 10 go as ``(2 pi / N)^2``;
#: below 20, not at it, so that a 10 Hz IMU on the flume's 2 s waves, 20 a period, does not flap).
COARSE_SAMPLES_PER_PERIOD = 15
#: ... judged only when the heave's significant height (its wave part) is above this, m: a still
#: IMU's "period" is that of round-off (a still IMU read 4.5 s after 700 s, then less), and under
#: 1 cm of heave a few per cent of it is a fraction of a millimetre.
COARSE_MIN_HS = 0.01
#: Longest own step (s) that raises the gap limit by itself: 10 Hz (and 10 % of stamp jitter),
#: 20 samples per period of the shortest shipped wave (the flume's 2 s); a slower stream is
#: refused (ERROR) until ``heave.max_gap`` is set for it (module docstring).
MAX_RATE_STEP = 0.11

MEASURING, SETTLING, OK = "measuring", "settling", "ok"  #: :attr:`HeaveEstimator.state` values
REACQUIRING = "reacquiring"  #: :attr:`HeaveEstimator.state` after a dropout from ``ok``


@dataclass(frozen=True)
class HeaveFilterConfig:
    """``cutoff_period`` 2 pi / wc (s), filter order ``order`` (n), zeros at the origin ``zeros`` (m).

    ``adaptive``: run a bank of filters with cut-off periods ``min_cutoff_period * 2^k`` up to
    ``max_cutoff_period`` and blend the two that bracket ``cutoff_ratio * T_m``, where ``T_m`` is the
    measured mean period of the vertical motion (see :class:`AdaptiveIntegrator`).

    Estimator (see the module docstring): ``max_gap`` s (longest step between valid samples),
    ``max_dropout`` s (longest dropout re-acquired from new data, without the warm-up),
    ``reacquire_periods`` (new data fitted then, in mean wave periods),
    ``gravity`` m/s^2 (``None`` = auto: measured with the bias over ``gravity_window`` s),
    ``settle_time`` s (``None`` = :func:`default_settle_time`), plausibility bounds
    ``max_displacement`` m (heave), ``max_rate`` m/s (heave rate), ``max_horizontal`` m.
    """

    cutoff_period: float = 120.0
    order: int = 5
    zeros: int = 3
    adaptive: bool = True
    cutoff_ratio: float = 10.0
    min_cutoff_period: float = 25.0
    max_cutoff_period: float = 200.0
    period_time_constant: float = 120.0
    max_gap: float = 0.1
    max_dropout: float = 30.0
    reacquire_periods: float = 5.0
    gravity: float | None = None
    gravity_window: float = 60.0
    settle_time: float | None = None
    max_displacement: float = 15.0
    max_rate: float = 10.0
    max_horizontal: float = 30.0
    max_drift: float = 0.1
    max_drift_fraction: float = 0.1

    @classmethod
    def from_params(cls, p: Params) -> HeaveFilterConfig:
        """Keys ``heave.cutoff_period`` (s), ``heave.order``, ``heave.zeros``, ``heave.adaptive``,
        ``heave.cutoff_ratio``, ``heave.min_cutoff_period``, ``heave.max_cutoff_period`` (s),
        ``heave.period_time_constant`` (s), ``heave.max_gap`` (s, > 0, default 0.1),
        ``heave.max_dropout`` (s, >= 0, default 30), ``heave.reacquire_periods`` (>= 1, default 5),
        ``imu.gravity`` (m/s^2 within 0.1 of 9.80665, or ``auto``, the default),
        ``heave.gravity_window`` (s, >= 1, default 60), ``heave.settle_time`` (s, >= 0, default
        derived), ``heave.max_displacement`` (m, 15), ``heave.max_rate`` (m/s, 10),
        ``heave.max_horizontal`` (m, 30), ``heave.max_drift`` (m, 0.1) and
        ``heave.max_drift_fraction`` (0.1) (:mod:`tow_compensation.heave_drift`)."""
        cfg = cls(
            cutoff_period=get_float(p, "heave.cutoff_period", cls.cutoff_period, low=1.0),
            order=get_int(p, "heave.order", cls.order, low=2),
            zeros=get_int(p, "heave.zeros", cls.zeros, low=2),
            adaptive=get_bool(p, "heave.adaptive", cls.adaptive),
            cutoff_ratio=get_float(p, "heave.cutoff_ratio", cls.cutoff_ratio, low=2.0),
            min_cutoff_period=get_float(p, "heave.min_cutoff_period", cls.min_cutoff_period, low=1.0),
            max_cutoff_period=get_float(p, "heave.max_cutoff_period", cls.max_cutoff_period, low=1.0),
            period_time_constant=get_float(
                p, "heave.period_time_constant", cls.period_time_constant, positive=True
            ),
            max_gap=get_float(p, "heave.max_gap", cls.max_gap, positive=True),
            max_dropout=get_float(p, "heave.max_dropout", cls.max_dropout, non_negative=True),
            reacquire_periods=get_float(p, "heave.reacquire_periods", cls.reacquire_periods, low=1.0),
            gravity=_gravity_param(p),
            gravity_window=get_float(p, "heave.gravity_window", cls.gravity_window, low=EARLY_CHECK_TIME),
            settle_time=(get_float(p, "heave.settle_time", non_negative=True)
                         if "heave.settle_time" in p else None),
            max_displacement=get_float(p, "heave.max_displacement", cls.max_displacement, positive=True),
            max_rate=get_float(p, "heave.max_rate", cls.max_rate, positive=True),
            max_horizontal=get_float(p, "heave.max_horizontal", cls.max_horizontal, positive=True),
            max_drift=get_float(p, "heave.max_drift", cls.max_drift, positive=True),
            max_drift_fraction=get_float(p, "heave.max_drift_fraction", cls.max_drift_fraction,
                                         non_negative=True),
        )
        if cfg.max_cutoff_period < cfg.min_cutoff_period:
            raise ScenarioError(
                f"must be >= heave.min_cutoff_period={cfg.min_cutoff_period:g}, "
                f"got {cfg.max_cutoff_period:g}",
                key="heave.max_cutoff_period",
            )
        if not 2 <= cfg.zeros <= cfg.order:
            raise ScenarioError(
                f"must be between 2 and heave.order={cfg.order}, got {cfg.zeros}", key="heave.zeros"
            )
        if cfg.order > 8:
            raise ScenarioError(f"must be <= 8, got {cfg.order}", key="heave.order")
        return cfg

    @property
    def wc(self) -> float:
        """Cut-off angular frequency, rad/s."""
        return 2.0 * math.pi / self.cutoff_period

    def polynomials(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(N, D) coefficients, highest power first, of ``T(s) = N(s) / D(s)``."""
        n, m, wc = self.order, self.zeros, self.wc
        den = np.array([comb(n, i) * wc**i for i in range(n + 1)])
        num = np.concatenate([den[: n - m + 1], np.zeros(m)])
        return num, den

    def transfer(self, omega: ArrayLike) -> NDArray[np.complex128]:
        """``T(j omega)``: estimated / true displacement at angular frequencies ``omega`` rad/s."""
        num, den = self.polynomials()
        s = 1j * np.asarray(omega, dtype=float)
        return np.polyval(num, s) / np.polyval(den, s)


def _gravity_param(p: Params) -> float | None:
    """``imu.gravity``: ``auto`` (None) or m/s^2 within :data:`GRAVITY_TOLERANCE` of standard."""
    raw = p.get("imu.gravity", "auto")
    if raw == "auto":
        return None
    if isinstance(raw, str):
        raise ScenarioError(f"expected a number (m/s^2) or 'auto', got {raw!r}", key="imu.gravity")
    return get_float(p, "imu.gravity", low=STANDARD_GRAVITY - GRAVITY_TOLERANCE,
                     high=STANDARD_GRAVITY + GRAVITY_TOLERANCE)


def _canonical(config: HeaveFilterConfig) -> tuple[Matrix, Matrix, Matrix]:
    """``(A, Cz, Cv)`` of ``1/D(s)`` in controllable canonical form, ``B = e_0``.

    State ``x = [w^(n-1), ..., w', w]`` with ``D(d/dt) w = u``; the outputs ``N(s)/s^2`` (displacement
    from acceleration) and ``N(s)/s`` (velocity) are rows ``Cz``, ``Cv`` on that state.
    """
    num, den = config.polynomials()
    n = config.order
    A = np.zeros((n, n))
    A[0, :] = -den[1:] / den[0]
    A[1:, :-1] = np.eye(n - 1)

    def row(poly: NDArray[np.float64]) -> NDArray[np.float64]:
        r = np.zeros(n)
        r[n - poly.size :] = poly  # poly highest first, degree < n
        return r

    return A, row(num[:-2]), row(num[:-1])


@lru_cache(maxsize=32)
def settle_cutoff_periods(order: int, zeros: int, fraction: float = SETTLE_FRACTION) -> float:
    """Settling time of one filter (order n, zeros m) in cut-off periods.

    The last time at which any of four start-up responses of the filter is off its final value by
    more than ``fraction`` of its peak ``max_t |r(t)|``: displacement and velocity (``Cz x``,
    ``Cv x``) for a unit acceleration step (a bias: ``x(0) = 0``, ``u = 1``) and for a unit
    acceleration impulse (an initial velocity: ``x(0) = B``, ``u = 0``). Computed with wc = 1 on a
    grid of 0.01 rad up to 100 rad (``exp(M 0.01)`` of the augmented system once), the crossing
    interpolated linearly; the filters are scaled copies, so ``t_settle = result x cutoff_period``.
    """
    cfg = HeaveFilterConfig(cutoff_period=2.0 * math.pi, order=order, zeros=zeros, adaptive=False)
    A, cz, cv = _canonical(cfg)
    n = order
    M = np.zeros((n + 1, n + 1))
    M[:n, :n], M[0, n] = A, 1.0
    dx = 0.01
    E = expm(M * dx)
    steps = 10_000
    V = np.zeros((n + 1, 2))
    V[n, 0] = 1.0  # step: u = 1
    V[0, 1] = 1.0  # impulse: x(0) = B = e_0
    out = np.empty((steps + 1, 4))
    for k in range(steps + 1):
        x = V[:n]
        out[k, :2], out[k, 2:] = cz @ x, cv @ x
        V = E @ V
    settle = 0.0
    for j in range(4):
        r = out[:, j]
        dev = np.abs(r - r[-1])
        limit = fraction * float(np.max(np.abs(r)))
        above = np.nonzero(dev > limit)[0]
        if above.size:
            i = int(above[-1])
            x_cross = i * dx
            if i + 1 <= steps and dev[i] != dev[i + 1]:  # linear interpolation to the crossing
                x_cross += dx * (dev[i] - limit) / (dev[i] - dev[i + 1])
            settle = max(settle, x_cross)
    return settle / (2.0 * math.pi)


def slowest_cutoff_period(config: HeaveFilterConfig) -> float:
    """The longest cut-off period (s) the output can use: the bank's longest member when
    adaptive, else ``cutoff_period``."""
    return bank_periods(config)[-1] if config.adaptive else config.cutoff_period


def default_settle_time(config: HeaveFilterConfig) -> float:
    """``heave.settle_time`` when not given, s: :func:`settle_cutoff_periods` x
    :func:`slowest_cutoff_period` (532 s for the defaults)."""
    return settle_cutoff_periods(config.order, config.zeros) * slowest_cutoff_period(config)


class IntegratorBank:
    """Drift-free integrators, one per config, on the same acceleration, stepped as one system.

    The members' states are stacked into one block-diagonal system ``x' = A x + B u`` (each block
    from :func:`_canonical`), so a step costs one matrix product whatever the number of members.
    Each step holds the mean ``u_bar = (u_k + u_{k-1}) / 2`` of its two end accelerations (zero-order
    hold on the average, no half-sample delay) and is exact for its ``dt``::

        [x_k; u_bar] = exp(M dt) [x_{k-1}; u_bar],      M = [[A, B], [0, 0]]   (1/s)

    Live stamps jitter by microseconds, so nearly every step has a new ``dt``, and a full matrix
    exponential per step (tens of microseconds) would dominate the node's latency. ``dt`` is split
    at a 1 ms grid value, ``dt = g + d``, and ``exp(M dt) = exp(M g) exp(M d)`` (exact: M commutes
    with itself). ``exp(M g)`` comes from ``scipy.linalg.expm`` once per grid value;
    ``exp(M d) v`` is applied to the state by its Taylor series to order :data:`TAYLOR_ORDER`
    (the blocks ``exp(M g) M^k / k!`` are stacked per grid value, so a step is two products),
    whose remainder is below ``r^(K+1) / (K+1)!`` relative, ``r = |d| ||M||_1``. Where ``r`` exceeds
    :data:`TAYLOR_MAX_NORM` (a cut-off period of a few seconds, or ``dt`` under 0.5 ms) the step
    uses ``expm(M dt)`` itself, cached per exact value of ``dt`` (a lockstep run repeats them).

    A ``dt`` that is not positive (or not a number) does not advance the state; one above
    :data:`MAX_STEP` restarts the bank from rest at the new sample (``expm`` of a huge argument
    is not finite).
    """

    def __init__(self, configs: list[HeaveFilterConfig], axes: int = 3) -> None:
        self.configs = list(configs)
        blocks = [_canonical(c) for c in self.configs]
        n = sum(c.order for c in self.configs)
        self._n, self._axes = n, axes
        self._M = np.zeros((n + 1, n + 1))
        members = len(blocks)
        self._C = np.zeros((2 * members, n))  # rows: the members' Cz, then their Cv
        i = 0
        for k, (A, cz, cv) in enumerate(blocks):
            m = A.shape[0]
            self._M[i : i + m, i : i + m] = A
            self._M[i, n] = 1.0  # B = e_0 of the block
            self._C[k, i : i + m] = cz
            self._C[members + k, i : i + m] = cv
            i += m
        self._norm = float(np.abs(self._M).sum(axis=0).max())  # ||M||_1, 1/s
        # the slowest member's last state w obeys D(d/dt) w = u: w = u / D(0) for a constant u
        slowest = int(np.argmax([c.cutoff_period for c in self.configs]))
        self._dc_index = sum(c.order for c in self.configs[: slowest + 1]) - 1
        self._dc_gain = float(self.configs[slowest].polynomials()[1][-1])  # D(0) = wc^n, 1/s^n
        self._grid: dict[float, NDArray[np.float64]] = {}  # _series(g) per grid value g
        self._powers = np.arange(TAYLOR_ORDER + 1)
        self._exact: dict[float, NDArray[np.float64]] = {}  # exp(M dt) per dt seen
        self._v = np.zeros((n + 1, axes))  # [x; u_bar]
        self._u_prev: list[float] | None = None

    def reset(self) -> None:
        """Forget the state (restart from rest)."""
        self._v[:] = 0.0
        self._u_prev = None

    def wave_state(self, omega: ArrayLike, displacement: ArrayLike, velocity: ArrayLike
                   ) -> NDArray[np.float64]:
        """The filter state (shape (states, axes)) in the steady state of a sinusoid of ``omega``
        rad/s (per axis) through ``displacement`` (m) and ``velocity`` (m/s) now: the state a
        long run on that wave reaches.

        For ``z = Re[Z e^(j omega t)]`` the acceleration phasor is ``-omega^2 Z`` and the state
        ``x = Re[(j omega I - A)^-1 B (-omega^2) Z e^(j omega t)]``, with
        ``Z e^(j omega t) = z - j v / omega`` (since ``v = Re[j omega Z e^(j omega t)]``).
        """
        n, axes = self._n, self._axes
        A, B = self._M[:n, :n], self._M[:n, n]
        w = np.broadcast_to(np.asarray(omega, dtype=float), (axes,))
        phasor = -w**2 * (np.asarray(displacement, dtype=float) - 1j * np.asarray(velocity, dtype=float) / w)
        x = np.zeros((n, axes))
        eye = np.eye(n)
        for k in range(axes):
            x[:, k] = np.real(np.linalg.solve(1j * w[k] * eye - A, B.astype(complex)) * phasor[k])
        return x

    def input_offset(self) -> NDArray[np.float64]:
        """The constant part of the acceleration the bank has been fed (m/s^2 per axis: what is
        left of the accelerometer bias), read from the slowest member's last state ``w``, which
        obeys ``D(d/dt) w = u``: ``u_dc = D(0) w``. That is ``u`` through ``1 / (s / wc + 1)^n``:
        a wave of ``omega`` leaks in only by ``(wc / omega)^n`` (3e-8 for a 200 s cut-off and an
        8 s wave)."""
        return self._dc_gain * self._v[self._dc_index]

    def offset_state(self, offset: ArrayLike) -> NDArray[np.float64]:
        """The filter state (shape (states, axes)) in the steady state of a constant acceleration
        ``offset`` (m/s^2 per axis): ``x = -A^-1 B offset``. Its displacement output is zero for
        ``heave.zeros >= 3``, but the state is far from zero: starting without it costs the whole
        start-up transient of a bias, ``~2 offset / wc^2``."""
        n = self._n
        A, B = self._M[:n, :n], self._M[:n, n]
        return np.outer(-np.linalg.solve(A, B), np.broadcast_to(np.asarray(offset, dtype=float),
                                                                 (self._axes,)))

    @property
    def state(self) -> NDArray[np.float64]:
        """The filter state, shape (states, axes) (a copy)."""
        return self._v[: self._n].copy()

    def set_state(self, x: ArrayLike, accel: ArrayLike) -> None:
        """Set the filter state (shape (states, axes)) and the last acceleration sample (m/s^2)."""
        self._v = np.zeros((self._n + 1, self._axes))
        self._v[: self._n] = np.asarray(x, dtype=float)
        self._u_prev = np.asarray(accel, dtype=float).reshape(self._axes).tolist()

    def update(self, dt: float, accel: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Advance by ``dt`` s to a new acceleration sample (m/s^2, one per axis); return the
        members' displacements (m) and velocities (m/s), arrays of shape (members, axes)."""
        out = self._step(dt, np.asarray(accel, dtype=float).reshape(self._axes).tolist())
        members = out.shape[0] // 2
        return out[:members], out[members:]

    def update_lists(self, dt: float, accel: tuple[float, ...] | list[float]) -> list[list[float]]:
        """:meth:`update` on plain floats (the per-sample path): the rows are the members'
        displacements, then their velocities, each a list of one value per axis."""
        return self._step(dt, list(accel)).tolist()

    def _step(self, dt: float, u: list[float]) -> NDArray[np.float64]:
        """Advance to ``u`` (see the class docstring); ``C x`` of shape (2 members, axes)."""
        if dt > MAX_STEP:
            self.reset()
        if self._u_prev is None or not dt > 0.0:
            self._u_prev = u
        else:
            v = self._v
            v[self._n] = [0.5 * (a + b) for a, b in zip(u, self._u_prev, strict=True)]
            self._v = self._advance(dt, v)
            self._u_prev = u
        return self._C @ self._v[: self._n]

    def _series(self, grid: float) -> NDArray[np.float64]:
        """The blocks ``exp(M g) M^k / k!``, k = 0..K, stacked: shape ((K + 1)(n + 1), n + 1)."""
        E = expm(self._M * grid)
        blocks = [E]
        for k in range(1, TAYLOR_ORDER + 1):
            blocks.append(blocks[-1] @ self._M / k)
        return np.vstack(blocks)

    def _advance(self, dt: float, v: NDArray[np.float64]) -> NDArray[np.float64]:
        """``exp(M dt) v`` (see the class docstring)."""
        grid = round(dt, 3)
        d = dt - grid
        if grid > 0.0 and abs(d) * self._norm <= TAYLOR_MAX_NORM:
            series = self._grid.get(grid)
            if series is None:
                series = self._series(grid)
                if len(self._grid) > 64:
                    self._grid.clear()
                self._grid[grid] = series
            if d == 0.0:
                return series[: self._n + 1] @ v  # the k = 0 block: exp(M g)
            # sum_k d^k [exp(M g) M^k / k!] v, all K + 1 blocks in one product
            terms = (series @ v).reshape(TAYLOR_ORDER + 1, -1)
            return (d**self._powers @ terms).reshape(v.shape)
        E = self._exact.get(dt)
        if E is None:
            E = expm(self._M * dt)
            if len(self._exact) > 256:
                self._exact.clear()
            self._exact[dt] = E
        return E @ v


class DriftFreeIntegrator:
    """Acceleration (m/s^2, any number of axes) -> displacement (m) and velocity (m/s) via G_z, G_v."""

    def __init__(self, config: HeaveFilterConfig | None = None, axes: int = 3) -> None:
        self.config = config or HeaveFilterConfig()
        self._bank = IntegratorBank([self.config], axes)
        self.cutoff_period = self.config.cutoff_period

    def reset(self) -> None:
        """Forget the state (restart from rest)."""
        self._bank.reset()

    def restart(self) -> None:
        """Restart from rest (the same as :meth:`reset`: a fixed filter keeps nothing else)."""
        self._bank.reset()

    @property
    def bank(self) -> IntegratorBank:
        """The one-member bank behind this filter."""
        return self._bank

    @property
    def mean_period(self) -> float:
        """A fixed filter measures no period: NaN."""
        return math.nan

    def update(self, dt: float, accel: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Advance by ``dt`` s to a new acceleration sample; return (displacement, velocity)."""
        z, v = self._bank.update(dt, accel)
        return z[0], v[0]

    def update_lists(self, dt: float, accel: tuple[float, ...]) -> tuple[list[float], list[float]]:
        """:meth:`update` on plain floats: (displacement, velocity) lists."""
        rows = self._bank.update_lists(dt, accel)
        return rows[0], rows[1]


@dataclass(frozen=True)
class MotionEstimate:
    """Estimated motion of the IMU point (seakeeping): displacement m, velocity m/s, acceleration
    m/s^2 (gravity and bias removed). ``valid``: the estimator is ``ok`` and the estimate may be
    used; when false the vectors are the filter's unsettled state (zeros while measuring)."""

    t: float
    displacement: NDArray[np.float64]
    velocity: NDArray[np.float64]
    acceleration: NDArray[np.float64]
    valid: bool = True


def bank_periods(config: HeaveFilterConfig) -> list[float]:
    """Cut-off periods of the adaptive bank: ``min * 2^k`` for k = 0.. while <= max (at least 2)."""
    periods = [config.min_cutoff_period]
    while periods[-1] * 2.0 <= config.max_cutoff_period * (1 + 1e-9) or len(periods) < 2:
        periods.append(periods[-1] * 2.0)
    return periods


def _blend(logs: list[float], target: float) -> tuple[int, float]:
    """``(i, f)``: weight ``1 - f`` on member i, ``f`` on member i + 1 (``f = 0`` at the ends).

    ``target`` (s) is clamped to the bank; a non-positive target counts as the shortest period,
    +inf as the longest, NaN as the geometric middle (never a log of a non-positive number)."""
    if not target > 0.0:  # also NaN
        x = logs[0] if target <= 0.0 else 0.5 * (logs[0] + logs[-1])
    elif target == math.inf:
        x = logs[-1]
    else:
        x = min(max(math.log(target), logs[0]), logs[-1])
    i = bisect.bisect_right(logs, x) - 1
    if i >= len(logs) - 1:
        return len(logs) - 2, 1.0
    return i, (x - logs[i]) / (logs[i + 1] - logs[i])


def blend_weights(periods: list[float], target: float) -> NDArray[np.float64]:
    """Weights of the bank members: linear in log(period) between the two that bracket ``target``
    (s; any float: see :func:`_blend`)."""
    w = np.zeros(len(periods))
    if len(periods) == 1:
        w[0] = 1.0
        return w
    i, f = _blend([math.log(p) for p in periods], target)
    w[i], w[i + 1] = 1.0 - f, f
    return w


class AdaptiveIntegrator:
    """A bank of drift-free integrators blended by the measured period of the vertical motion.

    ``T_m = 2 pi sqrt(<v_z^2> / <a_z^2>)`` with exponentially weighted means (time constant
    ``period_time_constant``) of the vertical velocity estimate of the member nearest
    ``cutoff_period`` and the vertical acceleration; the target cut-off period is
    ``cutoff_ratio * T_m`` clamped to the bank (:attr:`cutoff_period`), and the output is the
    blend of the two bracketing members (weights linear in log period). Each member is a valid
    drift-free estimate, so the blend is one too, and a slowly moving weight causes no transient.
    Until one time constant has passed the target is ``cutoff_period``. :meth:`restart` restarts
    the filters from rest but keeps the period estimate (a property of the sea, not of the
    filter); :meth:`reset` forgets both.
    """

    def __init__(self, config: HeaveFilterConfig, axes: int = 3) -> None:
        self.config = config
        self.periods = bank_periods(config)
        self._logs = [math.log(T) for T in self.periods]
        self.bank = IntegratorBank([replace(config, cutoff_period=T) for T in self.periods], axes)
        self._ref = int(np.argmin([abs(math.log(T / config.cutoff_period)) for T in self.periods]))
        self.reset()

    def reset(self) -> None:
        """Restart the filters and forget the period estimate."""
        self.bank.reset()
        self._vv = 0.0
        self._aa = 0.0
        self._elapsed = 0.0
        self.cutoff_period = self.config.cutoff_period
        self.mean_period = math.nan

    def restart(self) -> None:
        """Restart the filters from rest; keep the period estimate."""
        self.bank.reset()




    def update(self, dt: float, accel: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Advance by ``dt`` s to a new acceleration sample; return the blended (displacement,
        velocity), arrays of one value per axis."""
        z, v = self.update_lists(dt, np.asarray(accel, dtype=float).reshape(-1).tolist())
        return np.array(z), np.array(v)

    def update_lists(
        self, dt: float, accel: tuple[float, ...] | list[float]
    ) -> tuple[list[float], list[float]]:
        """:meth:`update` on plain floats (the per-sample path): (displacement, velocity) lists."""
        rows = self.bank.update_lists(dt, accel)
        members = len(self.periods)
        if 0.0 < dt <= MAX_STEP:
            g = min(1.0, dt / self.config.period_time_constant)
            vz, az = rows[members + self._ref][-1], float(accel[-1])
            vv, aa = vz * vz, az * az  # not ** 2: a float power raises on overflow
            if vv < math.inf and aa < math.inf:  # (NaN fails too)
                self._vv += g * (vv - self._vv)
                self._aa += g * (aa - self._aa)
            self._elapsed += dt
            if self._elapsed >= self.config.period_time_constant and self._aa > 0.0:
                period = 2.0 * math.pi * math.sqrt(self._vv / self._aa)
                if 0.0 < period < math.inf:  # else keep the last target
                    self.mean_period = period
                    target = self.config.cutoff_ratio * period  # clamped to the bank
                    self.cutoff_period = min(max(target, self.periods[0]), self.periods[-1])
        i, f = _blend(self._logs, self.cutoff_period)
        zi, vi = rows[i], rows[members + i]
        if f == 0.0:
            return zi, vi
        zj, vj = rows[i + 1], rows[members + i + 1]
        h = 1.0 - f  # z = (1 - f) z_i + f z_(i+1), the same for v
        return ([h * a + f * b for a, b in zip(zi, zj, strict=True)],
                [h * a + f * b for a, b in zip(vi, vj, strict=True)])


def hann_weights(t: NDArray[np.float64]) -> NDArray[np.float64]:
    """Hann weights ``sin^2(pi tau / L) h`` of a window of samples at stamps ``t`` s (``tau``
    from the first, ``L`` the window, ``h`` each sample's spacing): the means of
    :func:`baseline_motion` and :func:`window_period`."""
    tau = t - t[0]
    length = tau[-1] if tau[-1] > 0.0 else 1.0
    spacing = np.gradient(tau) if tau.size > 1 else np.ones(1)
    return np.sin(np.pi * tau / length) ** 2 * spacing


def _integrals_from_rest(tau: NDArray[np.float64], accel: NDArray[np.float64]
                         ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``(Z, V)``: the double (m) and single (m/s) integrals from rest of the piecewise linear
    acceleration ``accel`` (m/s^2, shape (samples, axes)) at times ``tau`` s, exactly (the
    recurrences of :func:`baseline_motion`)."""
    h = np.diff(tau)[:, None]
    a0, a1 = accel[:-1], accel[1:]
    zeros = np.zeros((1, accel.shape[1]))
    vel = np.vstack([zeros, np.cumsum(0.5 * (a0 + a1) * h, axis=0)])
    disp = np.vstack([zeros, np.cumsum(vel[:-1] * h + (2.0 * a0 + a1) * h * h / 6.0, axis=0)])
    return disp, vel


def baseline_motion(t: NDArray[np.float64], accel: NDArray[np.float64]
                    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Displacement (m) and velocity (m/s) at every sample of a window, per axis, from its
    accelerations alone (``accel``, m/s^2, shape (samples, axes), at stamps ``t`` s): the
    baseline fit.

    Over the window ``v(tau) = v0 + V(tau)`` and ``z(tau) = z0 + v0 tau + Z(tau)``, ``V`` and ``Z``
    the single and double integrals of the (piecewise linear) acceleration from rest, exactly::

        V_k = V_(k-1) + (a_(k-1) + a_k) h / 2,   Z_k = Z_(k-1) + V_(k-1) h + (2 a_(k-1) + a_k) h^2 / 6

    Wave motion oscillates about a fixed mean position, so velocity and displacement both average
    to zero: ``v0 = -<V>`` and then ``z0 = -<v0 tau + Z>``, with Hann-weighted means (weights
    ``sin^2(pi tau / L) h``, ``L`` the window). For a wave of ``n`` periods in the window the Hann
    mean leaks ``|sin(pi n)| / (pi n (n^2 - 1))`` of the amplitude (about ``1 / (pi n^3)``) into
    the velocity; that tilts the fitted displacement about the window's centre by ``tau - L / 2``
    times it, so the fit is best in the middle of the window (``z`` and ``v`` off by that
    fraction) and worst at its ends (``~1 / n^2``).
    Motion at periods longer than the window is not seen.
    """
    tau = t - t[0]
    disp, vel = _integrals_from_rest(tau, accel)
    w = hann_weights(t)
    total = w.sum()
    if not total > 0.0:
        return disp, vel
    v0 = -(w @ vel) / total
    disp += np.outer(tau, v0)
    disp -= (w @ disp) / total
    return disp, vel + v0


def baseline_motion_and_offset(t: NDArray[np.float64], accel: NDArray[np.float64]
                               ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Displacement (m), velocity (m/s) and the constant acceleration offset (m/s^2) of a window,
    per axis, from its accelerations alone (shapes as :func:`baseline_motion`): the fit after a
    drift, when what is left of the bias is not known (``heave_drift``).

    With ``Z``, ``V`` the double and single integrals from rest (as :func:`baseline_motion`), the
    true motion is ``z = Z - (c0 + c1 tau + c2 tau^2)`` and ``v = V - (c1 + 2 c2 tau)``, where
    ``c0``, ``c1`` are the integration constants and ``2 c2`` the constant offset in the
    accelerations (it integrates to ``c2 tau^2``). Wave motion has no trend, so the constants are
    the Hann-weighted least-squares quadratic of ``Z`` (weights :func:`hann_weights`; ``tau`` scaled
    to the window for conditioning). For a 4 cm / 2 s wave the offset is then within 25 ug over 5
    to 5.5 periods and 1.3 ug over 7.7 to 10.2 (the plain Hann mean of the acceleration: 76 and
    14 ug; ``tests/compensation/test_heave_drift.py``).
    """
    tau = t - t[0]
    disp, vel = _integrals_from_rest(tau, accel)
    length = tau[-1] if tau[-1] > 0.0 else 1.0
    x = tau / length
    basis = np.column_stack([np.ones_like(x), x, x * x])
    w = hann_weights(t)
    if not w.sum() > 0.0 or tau.size < 3:
        return disp, vel, np.zeros(accel.shape[1])
    coef = np.linalg.solve(basis.T @ (w[:, None] * basis), basis.T @ (w[:, None] * disp))
    c1, c2 = coef[1] / length, coef[2] / length**2  # m/s, m/s^2 (per unscaled tau)
    disp = disp - basis @ coef
    vel = vel - (c1[None, :] + 2.0 * np.outer(tau, c2))
    return disp, vel, 2.0 * c2


def window_period(t: NDArray[np.float64], accel: NDArray[np.float64], velocity: NDArray[np.float64]
                  ) -> float:
    """Mean period (s) of the motion over a window: ``2 pi sqrt(<v^2> / <a^2>)``, Hann-weighted
    (:func:`hann_weights`), from one axis's acceleration (m/s^2) and velocity (m/s, e.g. from
    :func:`baseline_motion`) at stamps ``t`` s; NaN when the window has no acceleration."""
    w = hann_weights(t)
    aa = float(w @ (accel * accel))
    if not aa > 0.0:
        return math.nan
    return 2.0 * math.pi * math.sqrt(float(w @ (velocity * velocity)) / aa)


@dataclass(frozen=True)
class HeaveStatus:
    """What :class:`HeaveEstimator` reports: ``level`` (OK, WARN while warming up, ERROR while a
    fault is pending), ``state`` (measuring, settling, ok), ``message`` and ``values`` (strings)."""

    level: Level
    state: str
    message: str
    values: dict[str, str]


class GravityWindow:
    """Hann-weighted means over ``length`` s for the gravity and bias estimate (module docstring).

    :meth:`add` takes the vertical specific force ``(R f)_z`` and the horizontal ones, the body
    specific force ``f`` and the body's up axis ``R^T e_z`` (the last row of R), all m/s^2 or
    unitless, plain floats. ``early_mean`` is the plain mean of ``(R f)_z`` over the first
    :data:`EARLY_CHECK_TIME` s, set once they have passed.
    """

    def __init__(self, length: float) -> None:
        self.length = length
        self.reset()

    def reset(self) -> None:
        """Start over: the next sample opens the window."""
        self._start: float | None = None
        self.elapsed = 0.0  # s since the window opened
        self._w = 0.0
        self._s = [0.0] * 9  # sums of w dt times: (R f)_x, (R f)_y, (R f)_z, f (3), R^T e_z (3)
        self._early_sum = 0.0
        self._early_n = 0
        self.early_mean: float | None = None

    def add(self, t: float, rf: tuple[float, float, float], f: tuple[float, float, float],
            up: tuple[float, float, float]) -> bool:
        """Add one sample at time ``t`` (s); True once the window is complete."""
        if self._start is None:
            self._start = t
        tau = t - self._start
        dt = tau - self.elapsed
        self.elapsed = tau
        if self.early_mean is None:
            if tau <= EARLY_CHECK_TIME:
                self._early_sum += rf[2]
                self._early_n += 1
            else:
                self.early_mean = self._early_sum / max(1, self._early_n)
        if tau >= self.length:
            return True
        s = math.sin(math.pi * tau / self.length)
        w = s * s * dt  # Hann weight x sample spacing
        if w > 0.0:
            self._w += w
            acc = self._s
            for k, value in enumerate((*rf, *f, *up)):
                acc[k] += w * value
        return False

    def result(self) -> tuple[float, tuple[float, float, float], tuple[float, float]]:
        """``(g, b, h)``: vertical specific force m/s^2, body bias ``<f> - g <R^T e_z>`` m/s^2 and
        the horizontal means of ``R f`` (m/s^2, seakeeping), from the weighted means."""
        w = self._w if self._w > 0.0 else math.inf
        m = [x / w for x in self._s]
        g = m[2]
        bias = (m[3] - g * m[6], m[4] - g * m[7], m[5] - g * m[8])
        return g, bias, (m[0], m[1])


@dataclass
class _Reacquisition:
    """A dropout being re-acquired: the window ``length`` s to collect, the constant part of the
    acceleration before the gap, and the stamps (s) and corrected accelerations (m/s^2,
    seakeeping) collected so far."""

    length: float
    #: the constant part of the acceleration before the gap, m/s^2; None: fit it to the window
    #: (after a drift, :func:`baseline_motion_and_offset`)
    offset: NDArray[np.float64] | None
    times: list[float] = field(default_factory=list)
    accels: list[tuple[float, float, float]] = field(default_factory=list)
    collected: float = 0.0


class HeaveEstimator:
    """Specific force + attitude -> drift-free displacement and velocity of the IMU point, with
    the warm-up, gravity/bias estimate, plausibility bounds and dropout restarts of the module
    docstring.

    ``update(t, R, f)`` takes the attitude matrix ``R`` (IMU/base_link -> seakeeping) and the
    specific force ``f`` (m/s^2, IMU axes, about +g up at rest); the kinematic acceleration of
    the IMU point in seakeeping is ``a = R (f - b) - (0, 0, g)``. :meth:`step` is the same on plain
    floats for the per-sample path; its results are in :attr:`displacement`, :attr:`velocity`
    (lists, m and m/s). ``frame`` only names the configured ``imu.frame`` in the fault messages.
    """

    def __init__(self, config: HeaveFilterConfig | None = None, max_gap: float | None = None,
                 *, frame: str = "enu_flu") -> None:
        cfg = config or HeaveFilterConfig()
        self.filter: DriftFreeIntegrator | AdaptiveIntegrator = (
            AdaptiveIntegrator(cfg) if cfg.adaptive else DriftFreeIntegrator(cfg)
        )
        self.max_gap = cfg.max_gap if max_gap is None else max_gap
        self._steps: deque[float] = deque(maxlen=RATE_STEPS)  # the stream's latest steps, s
        self.settle_time = default_settle_time(cfg) if cfg.settle_time is None else cfg.settle_time
        self.frame = frame
        self.window = GravityWindow(cfg.gravity_window)
        self.spikes = SpikeGuard()  #: one-sample spikes of the corrected acceleration (spike_guard)
        #: its replaced spikes within 10 s, noted when a held sample is decided (the owner notes
        #: it again when it reports: ``imu_to_sheave``)
        self.spike_log = SpikeLog(self.spikes)
        #: the slow part of each axis' estimate, (surge, sway, heave) (``heave_drift``): the
        #: horizontal ones on their own ``T_z`` capped at HORIZONTAL_PERIOD_CAP times the heave's,
        #: each against its own significant motion
        self.drift_axes = tuple(
            HeaveDriftMonitor(cfg.max_drift, cfg.max_drift_fraction, cfg.period_time_constant,
                              period_cap=None if axis == 2 else HORIZONTAL_PERIOD_CAP)
            for axis in range(3))
        self.restarts = 0  #: filter restarts after dropouts
        self.reacquisitions = 0  #: dropouts re-acquired from new data (no warm-up)
        self.faults = 0  #: frame, gravity, implausible, diverged or drift faults
        self.drifts = 0  #: drifts beyond the tolerance (``heave_drift``), each re-acquired
        self.ignored = 0  #: samples ignored as invalid input
        self.reset()

    @property
    def config(self) -> HeaveFilterConfig:
        return self.filter.config

    @property
    def cutoff_period(self) -> float:
        """The cut-off period in use, s (the blend target when adaptive)."""
        return self.filter.cutoff_period

    @property
    def auto_gravity(self) -> bool:
        """``imu.gravity: auto``: g and the bias are measured."""
        return self.config.gravity is None

    @property
    def ready(self) -> bool:
        """The estimate may be used (state ``ok``)."""
        return self.state == OK

    @property
    def time_left(self) -> float:
        """Seconds of data until ``ok`` if nothing goes wrong (0 when ``ok``)."""
        if self.state == OK:
            return 0.0
        if self.state == SETTLING:
            return max(0.0, self.settle_time - self.elapsed)
        if self.state == REACQUIRING:
            return max(0.0, self._reacq.length - self._reacq.collected)
        return max(0.0, self.window.length - self.window.elapsed) + self.settle_time

    def reset(self) -> None:
        """Back to the first sample: forget the filter, the period and (auto) the gravity estimate."""
        cfg = self.config
        self.filter.reset()
        self.window.reset()
        self._steps.clear()
        self._t: float | None = None
        self.gravity = math.nan if cfg.gravity is None else cfg.gravity  #: m/s^2 in use
        self.bias: tuple[float, float, float] = (0.0, 0.0, 0.0)  #: m/s^2, IMU axes
        self.horizontal_mean: tuple[float, float] = (0.0, 0.0)  #: m/s^2, last window's
        self.measured_gravity = math.nan  #: m/s^2, last window's (both modes)
        self.displacement = [0.0, 0.0, 0.0]
        self.velocity = [0.0, 0.0, 0.0]
        self.acceleration = [0.0, 0.0, 0.0]
        self.elapsed = 0.0  # s since the filter (re)started
        self.fault: str | None = None
        self.fault_kind: str | None = None
        self.reason = "after start"
        self._window_open = True
        self._fresh = False  # the filter restarted since the last sample
        self.state = MEASURING if cfg.gravity is None else SETTLING
        self._epoch = 0
        self._status_key: tuple[int, int] | None = None
        self._status: HeaveStatus | None = None
        self._reacq: _Reacquisition | None = None
        self.spikes.reset()

    # --- samples --------------------------------------------------------------------------------

    def update(self, t: float, R: ArrayLike, specific_force: ArrayLike) -> MotionEstimate:
        """Advance to time ``t`` (s) with attitude ``R`` and specific force ``f`` (m/s^2, IMU axes)."""
        rows = np.asarray(R, dtype=float).reshape(3, 3).tolist()
        f = np.asarray(specific_force, dtype=float).reshape(3).tolist()
        valid = self.step(float(t), (tuple(rows[0]), tuple(rows[1]), tuple(rows[2])),
                          (f[0], f[1], f[2]))
        return MotionEstimate(float(t), np.array(self.displacement), np.array(self.velocity),
                              np.array(self.acceleration), valid)

    def step(self, t: float, R: Rows, f: tuple[float, float, float]) -> bool:
        """One sample on plain floats: time s, attitude rows, specific force m/s^2 (IMU axes).

        True when the estimate (:attr:`displacement`, :attr:`velocity`) may be used.
        """
        (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = R
        f0, f1, f2 = f
        lim, fmax = 1.000001, MAX_SPECIFIC_FORCE
        if not (abs(f0) <= fmax and abs(f1) <= fmax and abs(f2) <= fmax and math.isfinite(t)
                and abs(r00) <= lim and abs(r01) <= lim and abs(r02) <= lim and abs(r10) <= lim
                and abs(r11) <= lim and abs(r12) <= lim and abs(r20) <= lim and abs(r21) <= lim
                and abs(r22) <= lim):  # NaN fails every comparison
            self.ignored += 1
            return False
        rf0 = r00 * f0 + r01 * f1 + r02 * f2  # R f, seakeeping
        rf1 = r10 * f0 + r11 * f1 + r12 * f2
        rf2 = r20 * f0 + r21 * f1 + r22 * f2
        dt = 0.0
        if self._t is not None:
            dt = t - self._t
            self._steps.append(dt)
            if not 0.0 < dt <= self.max_gap + STAMP_TOLERANCE_S and not (
                    dt > 0.0 and dt <= self.gap_limit + STAMP_TOLERANCE_S):
                self._dropout(dt)
                dt = 0.0
            elif self.fault_kind == "rate":  # the stream is fast enough again
                self.fault, self.fault_kind = None, None
                self._epoch += 1
        self._t = t
        if self._fresh:  # the filter (re)starts at this sample: nothing to integrate yet
            dt, self._fresh = 0.0, False
        if self._window_open:
            window = self.window
            early = window.early_mean is None
            done = window.add(t, (rf0, rf1, rf2), (f0, f1, f2), (r20, r21, r22))
            if early and window.early_mean is not None:
                self._check_window(window.early_mean, early=True)
            elif done:
                self._close_window()
        if self.state == MEASURING:
            return False
        if self._fresh:  # (re)started at this very sample (the window just closed)
            dt, self._fresh = 0.0, False
        b0, b1, b2 = self.bias
        # a = R (f - b) - g e_z
        a = (rf0 - (r00 * b0 + r01 * b1 + r02 * b2), rf1 - (r10 * b0 + r11 * b1 + r12 * b2),
             rf2 - (r20 * b0 + r21 * b1 + r22 * b2) - self.gravity)
        samples = self.spikes.offer(t, dt, a)
        if not samples:  # held: a spike, or the first sample of a real change (spike_guard)
            if self.state != OK:
                return False
            self.displacement = [z + v * dt for z, v in zip(self.displacement, self.velocity,
                                                            strict=True)]
            return True
        if len(samples) > 1:  # a held sample decided: replaced (a spike) or taken (a jump)
            self.spike_log.note(t)
        valid = False
        for ts, dts, accel in samples:
            if self.state == MEASURING:  # a fault on the first of two: the second is not taken
                return False
            valid = self._integrate(ts, dts, accel)
        return valid

    def _integrate(self, t: float, dt: float, a: tuple[float, float, float]) -> bool:
        """Integrate one corrected acceleration ``a`` (m/s^2, seakeeping) at ``t`` s, ``dt`` s after
        the last, in the state the estimator is in; the checks of the estimate follow. True when
        the estimate may be used."""
        if self.state == REACQUIRING:
            if not self._reacquire(t, a):
                return False
            zl, vl = self.displacement, self.velocity
        else:
            zl, vl = self.filter.update_lists(dt, a)
            total = zl[0] + zl[1] + zl[2] + vl[0] + vl[1] + vl[2]
            if not total - total == 0.0:  # an inf or NaN among them (or a sum beyond 1e308)
                self._fail("diverged", "the heave filter's output is not finite; filter restarted")
                return False
            self.displacement, self.velocity, self.acceleration = zl, vl, list(a)
            if self.state == SETTLING:
                self.elapsed += dt
                if self.elapsed < self.settle_time:
                    return False
                self.state, self.fault, self.fault_kind = OK, None, None
                self._reset_drift()
                self._epoch += 1
            elif self._check_drift(dt, zl, vl):
                return False
        cfg = self.config
        if abs(zl[2]) > cfg.max_displacement:
            what = f"heave {zl[2]:.4g} m beyond heave.max_displacement {cfg.max_displacement:g} m"
        elif abs(vl[2]) > cfg.max_rate:
            what = f"heave rate {vl[2]:.4g} m/s beyond heave.max_rate {cfg.max_rate:g} m/s"
        elif math.hypot(zl[0], zl[1]) > cfg.max_horizontal:
            what = (f"horizontal displacement {math.hypot(zl[0], zl[1]):.4g} m beyond "
                    f"heave.max_horizontal {cfg.max_horizontal:g} m")
        else:
            return True
        self._fail("implausible", f"heave estimate implausible: {what}; filter restarted")
        return False

    # --- transitions ----------------------------------------------------------------------------

    def _start_filter(self, reason: str) -> None:
        """Restart the filter from rest (keeping g, b and the period estimate): ``settling``."""
        self.filter.restart()
        self.spikes.reset()
        self._reacq = None
        self._fresh = True
        self.elapsed = 0.0
        self.state = SETTLING
        self.reason = reason
        self._epoch += 1

    def _open_window(self) -> None:
        self.window.reset()
        self._window_open = True
        self._epoch += 1

    @property
    def own_step(self) -> float | None:
        """The stream's own step, s: the median of its last :data:`RATE_STEPS` steps (None before
        :data:`RATE_MIN_STEPS`)."""
        if len(self._steps) < RATE_MIN_STEPS:
            return None
        return sorted(self._steps)[len(self._steps) // 2]

    def measured_period(self) -> float:
        """The measured mean wave period, s: the adaptive bank's ``T_m``, else (a fixed cut-off)
        the heave's ``T_z`` from its drift monitor; NaN before either is known."""
        period = self.filter.mean_period
        return period if 0.0 < period < math.inf else self.drift.period

    def samples_per_period(self) -> float | None:
        """Samples of the stream per measured mean wave period (:meth:`measured_period` /
        :attr:`own_step`); None before both are known."""
        m = self.own_step
        period = self.measured_period()
        if m is None or not m > 0.0 or not 0.0 < period < math.inf:
            return None
        return period / m

    @property
    def gap_limit(self) -> float:
        """The longest step stepped over, s: ``max(heave.max_gap, 2.5 own_step)`` for an own step
        of at most 0.11 s (10 Hz) or of at most ``heave.max_gap``, else ``heave.max_gap`` ("Slow
        IMUs")."""
        if not self._steps or max(self._steps) <= self.max_gap:  # (the usual case: nothing to do)
            return self.max_gap
        m = self.own_step
        if m is None or not 0.0 < m <= max(MAX_RATE_STEP, self.max_gap + STAMP_TOLERANCE_S):
            return self.max_gap
        raised = GAP_STEPS * m
        return raised if raised > self.max_gap + STAMP_TOLERANCE_S else self.max_gap

    def _dropout(self, dt: float) -> None:
        """A step of ``dt`` s that is not in ``(0, gap_limit]``: re-acquisition (from ``ok``, at
        most ``max_dropout``) or a restart; nothing is interpolated. A stream whose own step is
        longer than the limit is refused as too slow (ERROR, fault ``rate``)."""
        m = self.own_step
        if dt > 0.0 and m is not None and m > self.gap_limit + STAMP_TOLERANCE_S:
            if self.fault_kind != "rate":
                self.faults += 1
            self.fault, self.fault_kind = (
                f"steps of {m:.3g} s ({1.0 / m:.3g} Hz) exceed heave.max_gap "
                f"{self.max_gap:g} s, so every step is a dropout; the heave filter needs "
                f"{SAMPLES_PER_PERIOD} samples per wave period (its error: 1.5 % of the heave at 20, "
                f"6 % at 10): for waves of {SAMPLES_PER_PERIOD * m:.3g} s or longer set heave.max_gap: "
                f"{GAP_STEPS * m:.3g}"), "rate"
        if dt > 0.0:
            limit = self.gap_limit
            raised = f", raised to 2.5 steps of the IMU: {limit:.3g} s" if limit > self.max_gap else ""
            reason = f"after a {dt:.3g} s dropout (heave.max_gap {self.max_gap:g} s{raised})"
        else:
            reason = f"after the stamps went back {-dt:.3g} s"
        self._interrupt(reason, reacquire=self.state == OK and 0.0 < dt <= self.config.max_dropout)

    def new_time_line(self) -> None:
        """The stamps start a new time line (a clock stepped back: ``StreamGuard``'s restart). The
        data go on, but no step across the two lines can be timed: from ``ok`` (or while already
        re-acquiring) the estimate is re-acquired on the new line, as after a short dropout;
        before ``ok`` the warm-up restarts, as after a dropout then."""
        self._t = None  # the next sample starts the line: nothing is integrated across it
        self._interrupt("after the stamps stepped back (a new time line)",
                        reacquire=self.state in (OK, REACQUIRING))

    def _interrupt(self, reason: str, *, reacquire: bool) -> None:
        """Stop the estimate for ``reason``: re-acquire (``reacquire``) or restart."""
        self.spikes.reset()
        if self._window_open:
            self.window.reset()
        if reacquire:
            self._start_reacquisition(reason)
            return
        self._reacq = None
        if self.state == MEASURING:
            self.reason = reason
            self._epoch += 1
        else:
            self.restarts += 1
            self._start_filter(reason)

    def wave_period(self) -> float:
        """The mean wave period, s: measured, else ``cutoff_period / cutoff_ratio`` (the period
        the filter is designed for)."""
        period = self.filter.mean_period
        if not 0.0 < period < math.inf:
            period = self.filter.cutoff_period / self.config.cutoff_ratio
        return period

    def reacquire_time(self) -> float:
        """Length of the re-acquisition window, s: ``reacquire_periods`` x :meth:`wave_period`,
        at least :data:`MIN_REACQUIRE_TIME`."""
        return max(MIN_REACQUIRE_TIME, self.config.reacquire_periods * self.wave_period())

    def _start_reacquisition(self, reason: str, *, fit_offset: bool = False) -> None:
        """From ``ok``, a dropout or a drift (``reason`` names it): collect new data
        (``reacquiring``). ``fit_offset`` (a drift, or a dropout while re-acquiring one): the
        bias left is fitted to the new data, not taken from the filter."""
        refit = fit_offset or (self._reacq is not None and self._reacq.offset is None)
        self.spikes.reset()
        if refit:
            self._reacq = _Reacquisition(length=DRIFT_REFIT_FACTOR * self.reacquire_time(),
                                         offset=None)
        else:
            self._reacq = _Reacquisition(length=self.reacquire_time(),
                                         offset=self.filter.bank.input_offset())
        self.reacquisitions += 1
        self.state = REACQUIRING
        self.reason = reason
        self._epoch += 1

    def _reacquire(self, t: float, a: tuple[float, float, float]) -> bool:
        """Collect one sample while ``reacquiring``; once the window is full, start the filter on
        the wave fitted to it and run it through the window (module docstring, "Dropouts"). True
        when the estimate is ``ok`` again (:attr:`displacement`, :attr:`velocity` set)."""
        b = self._reacq
        assert b is not None
        b.times.append(t)
        b.accels.append(a)
        b.collected = t - b.times[0]
        if b.collected < b.length:
            return False
        times, accels = np.array(b.times), np.array(b.accels)
        bank = self.filter.bank
        if b.offset is None:  # after a drift: the bias left is fitted with the wave
            disp, vel, offset = baseline_motion_and_offset(times, accels)
            wave = accels - offset
        else:  # what is left of the bias, from the filter before the gap; the wave is the rest
            offset = b.offset
            wave = accels - offset
            disp, vel = baseline_motion(times, wave)
        fallback = b.length / self.config.reacquire_periods
        periods = [window_period(times, wave[:, k], vel[:, k]) for k in range(3)]
        omega = [2.0 * math.pi / (p if 0.0 < p < math.inf else fallback) for p in periods]
        # start the filter where the fit is best, the window's middle, and run it to the end
        mid = int(np.searchsorted(times, 0.5 * (times[0] + times[-1])))
        bank.set_state(bank.wave_state(omega, disp[mid], vel[mid]) + bank.offset_state(offset),
                       accels[mid])
        zl, vl = disp[mid].tolist(), vel[mid].tolist()
        for k in range(mid + 1, times.size):
            zl, vl = self.filter.update_lists(float(times[k] - times[k - 1]), b.accels[k])
        self._reacq = None
        total = zl[0] + zl[1] + zl[2] + vl[0] + vl[1] + vl[2]
        if not total - total == 0.0:
            self._fail("diverged", "the heave filter's output is not finite; filter restarted")
            return False
        self.displacement, self.velocity, self.acceleration = zl, vl, list(a)
        self.state, self.fault, self.fault_kind = OK, None, None
        self._reset_drift()
        self._epoch += 1
        return True

    def _check_window(self, g: float, *, early: bool) -> bool:
        """Frame and scale check of a measured vertical specific force ``g`` (m/s^2); on a fault
        the window is measured again and the output withheld. True when it passes."""
        if g < 0.0:
            other = "ned_frd" if self.frame == "enu_flu" else "enu_flu"
            kind = "frame"
            message = (f"imu.frame {self.frame} looks wrong: the mean vertical specific force is "
                       f"{g:.4g} m/s^2, pointing down (an IMU at rest reads +g up in this frame); "
                       f"set imu.frame: {other}")
        else:
            tol = EARLY_TOLERANCE if early else GRAVITY_TOLERANCE
            configured = self.config.gravity
            kind = "gravity"
            if abs(g - STANDARD_GRAVITY) > tol:
                message = (f"measured gravity {g:.6g} m/s^2 is {abs(g - STANDARD_GRAVITY):.3g} m/s^2 "
                           f"from Earth's {STANDARD_GRAVITY} m/s^2 (more than {tol:g}): check the units "
                           "and scale of linear_acceleration (m/s^2)")
            elif early or configured is None or abs(g - configured) <= NUMERIC_GRAVITY_TOLERANCE:
                return True
            else:
                message = (f"measured gravity {g:.6g} m/s^2 is {abs(g - configured):.3g} m/s^2 from "
                           f"imu.gravity {configured:g} (more than {NUMERIC_GRAVITY_TOLERANCE:g}): an "
                           "accelerometer bias or a wrong imu.gravity; set imu.gravity: auto to "
                           "measure gravity and bias")
        self.measured_gravity = g
        self.faults += 1
        self.fault, self.fault_kind = message + "; measuring again", kind
        self.filter.reset()
        self.state = MEASURING
        self._open_window()
        return False

    def _close_window(self) -> None:
        """The window is complete: check it; in auto mode take g and b and start the filter."""
        g, bias, horizontal = self.window.result()
        self._window_open = False
        if not self._check_window(g, early=False):
            return
        self.measured_gravity, self.horizontal_mean = g, horizontal
        if self.auto_gravity:
            self.gravity, self.bias = g, bias
            self._start_filter(self.reason)
        elif self.state == MEASURING:  # a numeric g, measured again after a fault
            self._start_filter(self.reason)
        self._epoch += 1

    @property
    def drift(self) -> HeaveDriftMonitor:
        """The heave's drift monitor (``drift_axes[2]``)."""
        return self.drift_axes[2]

    def _reset_drift(self) -> None:
        for monitor in self.drift_axes:
            monitor.reset()

    def _check_drift(self, dt: float, zl: list[float], vl: list[float]) -> bool:
        """Step every axis' drift monitor on the estimate of one sample; on a drift (the heave's
        first, then surge, then sway) the fault (:meth:`_drift`). True on a drift."""
        period = self.wave_period()
        found: tuple[int, Drift] | None = None
        for axis in (2, 0, 1):
            drift = self.drift_axes[axis].update(dt, zl[axis], vl[axis], period)
            if axis == 2 and self.drift.period > 0.0:  # the horizontal axes capped on the heave's
                period = self.drift.period
            if drift is not None and found is None:
                found = (axis, drift)
        if found is None:
            return False
        self._drift(*found)
        return True

    def _drift(self, axis: int, drift: Drift) -> None:
        """The slow part of axis ``axis``' estimate is beyond the tolerance (``heave_drift``): an
        ERROR, no output, and a re-acquisition that fits the bias left to new data (the filter
        state still holds the wave; only the bias changed)."""
        cfg = self.config
        what = AXIS_MOTION[axis]
        self.faults += 1
        self.drifts += 1
        self.fault_kind = "drift"
        self.fault = (f"{what} estimate drifting: its slow part is {drift.offset:+.3g} m, beyond "
                      f"{drift.tolerance:.3g} m (heave.max_drift {cfg.max_drift:g} m + "
                      f"heave.max_drift_fraction {cfg.max_drift_fraction:g} x the significant "
                      f"{what} {drift.hs:.3g} m): an accelerometer bias that changed, an "
                      f"attitude error{HORIZONTAL_DRIFT_CAUSE if axis != 2 else ''}")
        self._start_reacquisition("after the drift", fit_offset=True)

    def _fail(self, kind: str, message: str) -> None:
        """An implausible or diverged estimate: no output, reset, warm-up from the start."""
        self.faults += 1
        self.fault, self.fault_kind = message, kind
        self.filter.reset()
        self.spikes.reset()
        self._reacq = None
        self.displacement = [0.0, 0.0, 0.0]
        self.velocity = [0.0, 0.0, 0.0]
        self._open_window()
        if self.auto_gravity:
            self.state = MEASURING
            self.reason = "after the fault"
        else:
            self._start_filter("after the fault")

    # --- status ---------------------------------------------------------------------------------

    def status(self) -> HeaveStatus:
        """Level, state, message (with the time left while warming up) and values; rebuilt only
        when the state, the whole seconds left or the spikes replaced change (the count was
        missing from the key: ``spikes_replaced`` stayed at its value when the estimate came
        ok)."""
        left = math.ceil(self.time_left)
        n = self.samples_per_period() if self.state == OK else None
        coarse = (n if n is not None and n < COARSE_SAMPLES_PER_PERIOD
                  and self.drift.hs > COARSE_MIN_HS else None)
        key = (self._epoch, left, None if coarse is None else round(coarse), self.spikes.replaced)
        if self._status is not None and key == self._status_key:
            return self._status
        cfg = self.config
        if self.state == OK and coarse is not None:
            step = self.own_step or math.nan
            message = (f"heave estimate ok but coarse: the IMU's {1.0 / step:.3g} Hz samples the "
                       f"{self.measured_period():.3g} s mean wave period {coarse:.3g} times, "
                       f"fewer than the {COARSE_SAMPLES_PER_PERIOD} that keep the heave within "
                       f"about 3 % (its error grows as (2 pi / N)^2: 6 % of the heave at 10 "
                       f"samples a period); a faster IMU output rate")
        elif self.state == OK:
            message = "heave estimate ok"
        elif self.state == REACQUIRING and self._reacq is not None:
            message = (f"re-acquiring, {left} s left: {self.reason}, fitting the wave to "
                       f"{self._reacq.length:.3g} s of new data (heave.reacquire_periods "
                       f"{cfg.reacquire_periods:g} mean periods; dropouts up to heave.max_dropout "
                       f"{cfg.max_dropout:g} s)")
        elif self.state == SETTLING:
            message = (f"warming up, {left} s left: heave filter settling {self.reason} "
                       f"(heave.settle_time {self.settle_time:.0f} s)")
        else:
            window_left = max(0.0, self.window.length - self.window.elapsed)
            what = ("measuring gravity and accelerometer bias" if self.auto_gravity
                    else "checking the IMU's frame and scale")
            message = (f"warming up, {left} s left: {what} ({window_left:.0f} s of "
                       f"heave.gravity_window {cfg.gravity_window:g} s), then the heave filter "
                       f"settles ({self.settle_time:.0f} s)")
        if self.fault is not None:
            level, message = Level.ERROR, f"{self.fault}; {message}"
        else:
            level = Level.OK if self.state == OK and coarse is None else Level.WARN
        b = self.bias
        values = {
            "state": self.state,
            "time_left_s": str(left),
            "settle_time_s": f"{self.settle_time:.1f}",
            "gravity_m_s2": f"{self.gravity:.9g}" if math.isfinite(self.gravity) else "measuring",
            "gravity_source": "auto" if self.auto_gravity else "imu.gravity",
            "measured_gravity_m_s2": f"{self.measured_gravity:.9g}",
            "accel_bias_m_s2": f"[{b[0]:.3e}, {b[1]:.3e}, {b[2]:.3e}]",
            "cutoff_period_s": f"{self.cutoff_period:.4g}",
            "restarts": str(self.restarts),
            "reacquisitions": str(self.reacquisitions),
            "faults": str(self.faults),
            "drifts": str(self.drifts),
            "spikes_replaced": str(self.spikes.replaced),
            "samples_per_period": f"{n:.3g}" if n is not None else "",
            "drift_m": f"{self.drift.offset:.3e}",
            "horizontal_drift_m": (f"[{self.drift_axes[0].offset:.3e}, "
                                   f"{self.drift_axes[1].offset:.3e}]"),
            "fault": self.fault_kind or "",
        }
        self._status_key, self._status = key, HeaveStatus(level, self.state, message, values)
        return self._status
