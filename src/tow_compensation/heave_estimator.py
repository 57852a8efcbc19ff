"""IMU-only estimate of heave, surge and sway: a drift-free double integrator (pure numpy).

An MRU has no position sensor: it rotates the specific force ``f`` (body) into the seakeeping
frame with its attitude ``R``, removes gravity, ``a = R f + g`` with ``g = (0, 0, -9.81)``, and
integrates ``a`` twice. Pure double integration drifts (any accelerometer bias ``b`` grows as
``b t^2 / 2``), so the integration is wrapped in a high-pass that leaves the wave band alone.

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
having a simple zero at ``s = 0``; its transient settles in a few cut-off periods. The price is
gain above 1 near the cut-off (peak ``|T|`` about 1.95 for n = 5) that amplifies noise there.

Adaptive cut-off (``heave.adaptive``, default true). A fixed cut-off is a compromise: the noise
of the estimate grows as ``cutoff_period^1.5`` (white accelerometer noise through ``T/s^2``), the
in-band error shrinks as ``cutoff_period^-3``. Like commercial MRUs, the estimator measures the
mean period of the vertical motion, ``T_m = 2 pi rms(v_z) / rms(a_z)``, and runs a bank of these
filters (cut-off periods 25, 50, 100, 200 s by default) whose two members bracketing
``cutoff_ratio * T_m`` (10 by default) are blended (see :class:`AdaptiveIntegrator`).

Implementation: ``G_z`` and ``G_v`` share the state of ``1/D(s)`` in controllable canonical form
(``x' = A x + B a``), discretised exactly for each step's ``dt`` (zero-order hold on the average
of the two end accelerations, which removes the half-sample delay), cached per ``dt``. Each
axis of seakeeping (x surge, y sway, z heave) runs the same filter.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from math import comb

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import expm

from tow_compensation.scenario import Params, ScenarioError, get_bool, get_float, get_int

GRAVITY = np.array([0.0, 0.0, -9.81])  #: m/s^2 in seakeeping (z up)


@dataclass(frozen=True)
class HeaveFilterConfig:
    """``cutoff_period`` 2 pi / wc (s), filter order ``order`` (n), zeros at the origin ``zeros`` (m).

    ``adaptive``: run a bank of filters with cut-off periods ``min_cutoff_period * 2^k`` up to
    ``max_cutoff_period`` and blend the two that bracket ``cutoff_ratio * T_m``, where ``T_m`` is the
    measured mean period of the vertical motion (see :class:`AdaptiveIntegrator`).
    """

    cutoff_period: float = 120.0
    order: int = 5
    zeros: int = 3
    adaptive: bool = True
    cutoff_ratio: float = 10.0
    min_cutoff_period: float = 25.0
    max_cutoff_period: float = 200.0
    period_time_constant: float = 120.0
    max_gap: float = 10.0

    @classmethod
    def from_params(cls, p: Params) -> HeaveFilterConfig:
        """Keys ``heave.cutoff_period`` (s), ``heave.order``, ``heave.zeros``, ``heave.adaptive``,
        ``heave.cutoff_ratio``, ``heave.min_cutoff_period``, ``heave.max_cutoff_period`` (s),
        ``heave.period_time_constant`` (s), ``heave.max_gap`` (s)."""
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


class DriftFreeIntegrator:
    """Acceleration (m/s^2, any number of axes) -> displacement (m) and velocity (m/s) via G_z, G_v."""

    def __init__(self, config: HeaveFilterConfig | None = None, axes: int = 3) -> None:
        self.config = config or HeaveFilterConfig()
        num, den = self.config.polynomials()
        n = self.config.order
        a = den[1:] / den[0]
        # controllable canonical form of 1/D: x = [w^(n-1), ..., w', w] with D(d/dt) w = u
        self._A = np.zeros((n, n))
        self._A[0, :] = -a
        self._A[1:, :-1] = np.eye(n - 1)
        self._B = np.zeros(n)
        self._B[0] = 1.0
        # output rows: y = sum_k c_k w^(k) -> coefficients on the state ordering above
        def row(poly: NDArray[np.float64]) -> NDArray[np.float64]:
            r = np.zeros(n)
            r[n - poly.size :] = poly  # poly highest first, degree < n
            return r

        self._Cz = row(num[:-2])  # N(s) / s^2, degree n - 2
        self._Cv = row(num[:-1])  # N(s) / s, degree n - 1
        self._axes = axes
        self._x = np.zeros((n, axes))
        self._u_prev: NDArray[np.float64] | None = None
        self._cache: dict[int, tuple[NDArray[np.float64], NDArray[np.float64]]] = {}

    def reset(self) -> None:
        """Forget the state (restart from rest)."""
        self._x[:] = 0.0
        self._u_prev = None

    def _discrete(self, dt: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        key = round(dt * 1e7)
        hit = self._cache.get(key)
        if hit is None:
            n = self.config.order
            M = np.zeros((n + 1, n + 1))
            M[:n, :n] = self._A * dt
            M[:n, n] = self._B * dt
            E = expm(M)
            hit = (E[:n, :n], E[:n, n])
            if len(self._cache) > 64:
                self._cache.clear()
            self._cache[key] = hit
        return hit

    def update(self, dt: float, accel: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Advance by ``dt`` s to a new acceleration sample; return (displacement, velocity)."""
        u = np.asarray(accel, dtype=float).reshape(self._axes)
        if self._u_prev is None or dt <= 0.0:
            self._u_prev = u
        else:
            Ad, Bd = self._discrete(dt)
            self._x = Ad @ self._x + np.outer(Bd, 0.5 * (u + self._u_prev))
            self._u_prev = u
        return self._Cz @ self._x, self._Cv @ self._x


@dataclass(frozen=True)
class MotionEstimate:
    """Estimated motion of the IMU point (seakeeping): displacement m, velocity m/s, acceleration m/s^2."""

    t: float
    displacement: NDArray[np.float64]
    velocity: NDArray[np.float64]
    acceleration: NDArray[np.float64]


def bank_periods(config: HeaveFilterConfig) -> list[float]:
    """Cut-off periods of the adaptive bank: ``min * 2^k`` for k = 0.. while <= max (at least 2)."""
    periods = [config.min_cutoff_period]
    while periods[-1] * 2.0 <= config.max_cutoff_period * (1 + 1e-9) or len(periods) < 2:
        periods.append(periods[-1] * 2.0)
    return periods


def blend_weights(periods: list[float], target: float) -> NDArray[np.float64]:
    """Weights of the bank members: linear in log(period) between the two that bracket ``target``."""
    logs = np.log(periods)
    x = float(np.clip(math.log(target), logs[0], logs[-1]))
    w = np.zeros(len(periods))
    i = int(np.searchsorted(logs, x, side="right")) - 1
    if i >= len(periods) - 1:
        w[-1] = 1.0
        return w
    f = (x - logs[i]) / (logs[i + 1] - logs[i])
    w[i], w[i + 1] = 1.0 - f, f
    return w


class AdaptiveIntegrator:
    """A bank of drift-free integrators blended by the measured period of the vertical motion.

    ``T_m = 2 pi sqrt(<v_z^2> / <a_z^2>)`` with exponentially weighted means (time constant
    ``period_time_constant``) of the vertical velocity estimate of the member nearest
    ``cutoff_period`` and the vertical acceleration; the target cut-off period is
    ``cutoff_ratio * T_m`` clamped to the bank, and the output is the blend of the two bracketing
    members (weights linear in log period). Each member is a valid drift-free estimate, so the blend
    is one too, and a slowly moving weight causes no transient. Until one time constant has passed
    the target is ``cutoff_period``.
    """

    def __init__(self, config: HeaveFilterConfig, axes: int = 3) -> None:
        self.config = config
        self.periods = bank_periods(config)
        self.members = [DriftFreeIntegrator(replace(config, cutoff_period=T), axes) for T in self.periods]
        self._ref = int(np.argmin([abs(math.log(T / config.cutoff_period)) for T in self.periods]))
        self.reset()

    def reset(self) -> None:
        for m in self.members:
            m.reset()
        self._vv = 0.0
        self._aa = 0.0
        self._elapsed = 0.0
        self.cutoff_period = self.config.cutoff_period
        self.mean_period = math.nan

    def update(self, dt: float, accel: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        u = np.asarray(accel, dtype=float)
        outs = [m.update(dt, u) for m in self.members]
        if dt > 0.0:
            g = min(1.0, dt / self.config.period_time_constant)
            self._vv += g * (float(outs[self._ref][1][-1]) ** 2 - self._vv)
            self._aa += g * (float(u[-1]) ** 2 - self._aa)
            self._elapsed += dt
            if self._elapsed >= self.config.period_time_constant and self._aa > 0.0:
                self.mean_period = 2.0 * math.pi * math.sqrt(self._vv / self._aa)
                self.cutoff_period = self.config.cutoff_ratio * self.mean_period
        w = blend_weights(self.periods, self.cutoff_period)
        disp = sum(wi * o[0] for wi, o in zip(w, outs, strict=True) if wi > 0.0)
        vel = sum(wi * o[1] for wi, o in zip(w, outs, strict=True) if wi > 0.0)
        return np.asarray(disp), np.asarray(vel)


class HeaveEstimator:
    """Specific force + attitude -> drift-free displacement and velocity of the IMU point.

    ``update(t, R, f)`` takes the attitude matrix ``R`` (IMU/base_link -> seakeeping) and the
    specific force ``f`` (m/s^2, IMU axes, +9.81 up at rest); the kinematic acceleration of the
    IMU point in seakeeping is ``a = R f + g``. The first sample initialises the filter; a gap in
    the samples up to ``max_gap`` s (default ``config.max_gap``) is bridged by the trapezoid of its
    two end accelerations, which keeps the bias compensation the filter has built up; a longer gap
    (or a non-increasing time) restarts it from rest.
    """

    def __init__(self, config: HeaveFilterConfig | None = None, max_gap: float | None = None) -> None:
        cfg = config or HeaveFilterConfig()
        self.filter: DriftFreeIntegrator | AdaptiveIntegrator = (
            AdaptiveIntegrator(cfg) if cfg.adaptive else DriftFreeIntegrator(cfg)
        )
        self.max_gap = cfg.max_gap if max_gap is None else max_gap
        self._t: float | None = None

    @property
    def config(self) -> HeaveFilterConfig:
        return self.filter.config

    @property
    def cutoff_period(self) -> float:
        """The cut-off period in use, s (the blend target when adaptive)."""
        f = self.filter
        return f.cutoff_period if isinstance(f, AdaptiveIntegrator) else f.config.cutoff_period

    def reset(self) -> None:
        self.filter.reset()
        self._t = None

    def update(self, t: float, R: ArrayLike, specific_force: ArrayLike) -> MotionEstimate:
        a = np.asarray(R, dtype=float) @ np.asarray(specific_force, dtype=float) + GRAVITY
        if self._t is not None and not (0.0 < t - self._t <= self.max_gap):
            self.filter.reset()
        dt = 0.0 if self._t is None else t - self._t
        disp, vel = self.filter.update(dt, a)
        self._t = t
        return MotionEstimate(t, disp, vel, a)
