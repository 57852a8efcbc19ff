"""Is the winch's position loop stable? Closed-loop poles of the sampled loop (no rclpy here).

A PD gain, a drive delay or a speed-loop bandwidth can make the winch's position loop unstable:
the drum then oscillates by itself, with a zero setpoint, and a run measures that oscillation as
ship motion (``winch.drive.kp: 500`` made the uncompensated `preliminary_winch` area 1.7x larger,
``winch.drive.delay: 0.5`` 16x, with nothing but the drive-limit warning that calls the winch
undersized). :func:`position_loop` gives the loop's closed-loop poles, so such a configuration is
refused before it runs (:func:`check_position_loop`, called by :meth:`WinchConfig.from_params`,
hence by ``tow batch``, ``tow launch``'s preflight, the ``winch_driver`` node and its live gain
changes), with the gain at which the loop is still stable.

**The model** is the small-signal, zero-reference part of :mod:`tow_compensation.winch`'s loop,
sampled exactly as the code runs it at ``h = 1 / winch.control_rate``: limits, the encoder's
quantisation, the ramp generator and the line are left out (the line loads the drum through the
tension, a disturbance here; with ``winch.tension_feedforward`` the drive cancels the tension it
measures, and without it the line's elasticity adds stiffness). Tick ``k``::

    y_k   = c p_k                                  position read-out (counts, or m for ``drive``)
    s_k   = s_{k-1} + alpha ((y_k - y_{k-1}) / h - s_{k-1})      speed, alpha = h / (tau + h)
    u_k   = -kp y_k - kd s_k                        duty (dc_motor) or speed reference m/s (drive)
    p_{k+1} = A p_k + B_new u_{k-N} + B_old u_{k-N-1}              plant over one tick

``tau`` = ``winch.derivative_filter`` s. The plant maps:

* ``dc_motor`` (:mod:`tow_compensation.dc_motor`): ``p = (theta, w, i)``, the exact zero-order-hold
  discretisation of the motor over ``h`` with ``V = duty V_supply`` (``B_new`` its voltage column
  times ``V_supply``, ``B_old = 0``, ``N = 0``: the duty acts from the tick it is computed);
  ``c = counts per motor radian = CPR / (2 pi G)``.
* ``drive`` (:mod:`tow_compensation.drive`): ``p = (x, v, z)`` (payout m, speed m/s, the PI
  integrator over the reflected inertia, m/s^2), the drive's own sub-steps of ``h_d = h / n``
  (``n = ceil(h DRIVE_RATE)``) composed over the tick, each (speed reference ``v_c``, speed error
  ``e = v_c - v``, ``K_p / M = 2 zeta w``, ``K_i / M = w^2``)::

      a = (K_p / M) e + z,   x += v h_d + a h_d^2 / 2,   v += a h_d,   z += (K_i / M) e h_d

  The transport delay ``T_d`` (``winch.drive.delay``) makes a command act ``j = ceil(T_d / h_d)``
  sub-steps after it is written: ``N = j // n`` whole ticks, and in the tick it arrives the first
  ``j % n`` sub-steps still run on the previous command (``B_old``); ``c = (1, 0, 0)``.

The closed loop is the linear recurrence on ``S_k = (p_k, y_{k-1}, s_{k-1}, u_{k-1}, ...,
u_{k-N-1})``; it is stable when every eigenvalue of its matrix lies inside the unit circle. The
dominant one, ``lambda``, gives the growth rate ``ln|lambda| / h`` (1/s) and the frequency
``|arg lambda| / (2 pi h)`` (Hz). ``kp = 0`` leaves the drum's position free (``lambda = 1``): not
unstable, but it does not hold a payout. ``tests/compensation/test_winch_stability.py`` checks the
poles against the winch core itself: an initial offset decays below the predicted critical gain
and grows above it, at the predicted frequency.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy.optimize import brentq

from tow_compensation.dc_motor import MotorParams, _discretise
from tow_compensation.drive import DRIVE_RATE, DriveParams

#: Spectral radius above which the loop counts as unstable (round-off in the eigenvalues of a
#: free integrator, ``kp = 0``, stays far below it).
UNSTABLE_RADIUS = 1.0 + 1e-9
#: Most ticks of transport delay analysed at the control rate (:func:`analysis_tick`).
MAX_DELAY_TICKS = 200
#: Relative resolution of the stable-gain search of :func:`largest_stable_kp`, and how many
#: halvings of the gain it tries before it says no gain is stable.
KP_SEARCH_TOLERANCE = 1e-2
MAX_HALVINGS = 40


@dataclass(frozen=True)
class LoopPoles:
    """The dominant closed-loop pole of the winch's position loop.

    ``radius`` = ``|lambda|`` (stable below 1), ``growth`` 1/s (``ln|lambda| / h``: negative =
    decay), ``frequency`` Hz of the oscillation (0 for a real pole).
    """

    radius: float
    growth: float
    frequency: float

    @property
    def stable(self) -> bool:
        return self.radius <= UNSTABLE_RADIUS


@dataclass(frozen=True)
class SampledPlant:
    """One control tick of the plant: ``p+ = A p + B_new u_{k-N} + B_old u_{k-N-1}``, read-out
    ``y = c p``; ``h`` s. Arrays as nested tuples so that the plant is hashable (cached)."""

    A: tuple[tuple[float, ...], ...]
    B_new: tuple[float, ...]
    B_old: tuple[float, ...]
    c: tuple[float, ...]
    delay_ticks: int
    h: float


def dc_motor_plant(motor: MotorParams, h: float) -> SampledPlant:
    """The DC motor over a tick of ``h`` s, input duty, read-out in encoder counts."""
    Ad, Bd = _discretise(motor, round(h, 12))
    b = tuple(row[0] * motor.supply_voltage for row in Bd)
    counts_per_rad = motor.encoder_counts_per_rev / (2.0 * math.pi * motor.gear_ratio)
    return SampledPlant(A=Ad, B_new=b, B_old=(0.0, 0.0, 0.0), c=(counts_per_rad, 0.0, 0.0),
                        delay_ticks=0, h=h)


def analysis_tick(h: float, delay: float) -> float:
    """The tick (s) a loop with control period ``h`` s and transport delay ``delay`` s is analysed
    on: ``h``, or for a delay of more than :data:`MAX_DELAY_TICKS` ticks a multiple of ``h`` that
    it spans that many (the eigenvalue problem grows as the cube of the delay's ticks: 7 s for a
    1 s delay at 1 kHz). The loop behind such a delay turns unstable below about
    ``pi / (2 delay)`` rad/s (0.25 Hz for 1 s), where the longer sampling (5 ms for 1 s) lags by
    under a degree: the critical gain moves by under 1 % (``test_winch_stability``)."""
    ticks = delay / h
    if ticks <= MAX_DELAY_TICKS:
        return h
    return h * math.ceil(ticks / MAX_DELAY_TICKS)


def drive_plant(drive: DriveParams, h: float) -> SampledPlant:
    """The drive over a tick of ``h`` s (module docstring), input speed reference m/s, read-out m."""
    n = max(1, math.ceil(h * DRIVE_RATE - 1e-6))
    hd = h / n
    kpm, kim = drive.speed_gains[0] / drive.mass, drive.speed_gains[1] / drive.mass
    # one sub-step: a = kpm (u - v) + z
    A_s = np.array([[1.0, hd - 0.5 * kpm * hd * hd, 0.5 * hd * hd],
                    [0.0, 1.0 - kpm * hd, hd],
                    [0.0, -kim * hd, 1.0]])
    B_s = np.array([0.5 * kpm * hd * hd, kpm * hd, kim * hd])
    j = 0 if drive.delay <= 0.0 else math.ceil(drive.delay / hd - 1e-9)
    ticks, old = divmod(j, n)
    # the first `old` sub-steps on the previous command, the rest on the new one
    A = np.eye(3)
    b_old = np.zeros(3)
    b_new = np.zeros(3)
    for i in range(n):
        A = A_s @ A
        b_old = A_s @ b_old + (B_s if i < old else 0.0)
        b_new = A_s @ b_new + (0.0 if i < old else B_s)
    return SampledPlant(A=tuple(map(tuple, A.tolist())), B_new=tuple(b_new.tolist()),
                        B_old=tuple(b_old.tolist()), c=(1.0, 0.0, 0.0), delay_ticks=ticks, h=h)


def closed_loop_matrix(plant: SampledPlant, kp: float, kd: float, tau: float) -> np.ndarray:
    """The matrix of the recurrence on ``S_k`` (module docstring)."""
    A, c = np.array(plant.A), np.array(plant.c)
    m, h, N = A.shape[0], plant.h, plant.delay_ticks
    alpha = h / (tau + h) if tau > 0.0 else 1.0
    size = m + 2 + N + 1
    iy, isp, iu = m, m + 1, m + 2  # y_{k-1}, s_{k-1}, u_{k-1} (then u_{k-2}, ...)
    s_row = np.zeros(size)  # s_k
    s_row[:m] = alpha * c / h
    s_row[iy] = -alpha / h
    s_row[isp] = 1.0 - alpha
    u_row = -kd * s_row  # u_k
    u_row[:m] -= kp * c

    def delayed(j: int) -> np.ndarray:
        """The row giving u_{k-j}."""
        if j == 0:
            return u_row
        row = np.zeros(size)
        row[iu + j - 1] = 1.0
        return row

    M = np.zeros((size, size))
    M[:m, :m] = A
    M[:m] += np.outer(plant.B_new, delayed(N)) + np.outer(plant.B_old, delayed(N + 1))
    M[iy, :m] = c
    M[isp] = s_row
    M[iu] = u_row
    for j in range(1, N + 1):  # u_{k-j} moves one place down
        M[iu + j, iu + j - 1] = 1.0
    return M


@lru_cache(maxsize=256)
def position_loop(plant: SampledPlant, kp: float, kd: float, tau: float) -> LoopPoles:
    """The dominant closed-loop pole of the loop with gains ``kp``, ``kd`` and speed filter
    ``tau`` s (units of the plant's read-out and input)."""
    eig = np.linalg.eigvals(closed_loop_matrix(plant, kp, kd, tau))
    lam = eig[int(np.argmax(np.abs(eig)))]
    radius = float(abs(lam))
    growth = math.log(radius) / plant.h if radius > 0.0 else -math.inf
    frequency = abs(math.atan2(lam.imag, lam.real)) / (2.0 * math.pi * plant.h)
    return LoopPoles(radius=radius, growth=growth, frequency=frequency)


def largest_stable_kp(plant: SampledPlant, kp: float, kd: float, tau: float) -> float:
    """The gain at which the loop turns unstable, to :data:`KP_SEARCH_TOLERANCE` (relative),
    given that it is unstable at ``kp``: halving from ``kp`` until stable, then Brent's method on
    the dominant pole's radius minus 1. 0 if no gain down to ``kp / 2**MAX_HALVINGS`` is stable
    with this ``kd`` and ``tau``."""
    hi, lo = kp, 0.5 * kp
    for _ in range(MAX_HALVINGS):
        if position_loop(plant, lo, kd, tau).stable:
            break
        hi, lo = lo, 0.5 * lo
    else:
        return 0.0
    margin = lambda g: position_loop(plant, g, kd, tau).radius - UNSTABLE_RADIUS  # noqa: E731
    return float(brentq(margin, lo, hi, xtol=KP_SEARCH_TOLERANCE * lo))
