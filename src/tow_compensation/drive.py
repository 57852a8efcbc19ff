"""Ship-scale AHC winch: a velocity-controlled electric drive, gearbox and drum (no rclpy here).

``winch.model: drive`` (docs/winch.md, "Drive model"). Real active-heave-compensation winches are
built as a frequency-converter (VFD) drive in speed control, a gearbox and a drum: the winch PLC
closes the position loop and sends the drive a **speed reference** and an optional **torque
feed-forward** over a fieldbus; the drive closes a fast speed loop on the motor encoder and limits
torque, speed, acceleration (its ramp generator) and power. Everything here is in **line
coordinates** at the drum surface, SI units, + = payout (cable off the drum)::

    command path:  (v_c, F_ff)(t) = what the PLC wrote at t - T_d        transport delay T_d, s
                   v_c  <- clip(v_c, +-v_max)                             speed limit, m/s
                   v_r' = clip((v_c - v_r) / h, +-a_max)                   ramp generator, m/s^2
    speed loop:    e    = v_r - v                                          m/s
                   F_c  = K_p e + z + F_ff,   z' = K_i e                    N (PI, integrator z)
                   F_m  = clip(F_c, +-min(F_max, P_max / |v|))             line pull and power
    mechanics:     M v' = F_m + F_t,   x' = v                              F_t = line tension, N

``M`` (kg) is the inertia of motor, gearbox and drum reflected to the line,
``M = (J_motor G^2 + J_drum) / r^2``; the payload is not in ``M``: the simulator's cable and body
load the drum through the tension ``F_t`` (it pulls cable off the drum, so it drives + payout).
The drive is tuned for its own ``M`` from the bandwidth ``f_b`` (Hz), ``w = 2 pi f_b``:

- ``second_order`` (default): PI speed loop, ``K_p = 2 zeta w M``, ``K_i = w^2 M``. From speed
  reference to speed, ``v / v_r = (2 zeta w s + w^2) / (s^2 + 2 zeta w s + w^2)``; a load step
  ``F_t`` makes the drum give transiently, ``v / F_t = s / (M (s^2 + 2 zeta w s + w^2))``, and the
  integrator brings the speed back (not the position: that is the outer loop's job).
- ``first_order``: P speed loop, ``K_p = w M``, no integrator: ``v / v_r = w / (s + w)``
  (time constant ``1 / w``); a steady tension leaves a speed droop ``F_t / K_p``.

With the torque feed-forward ``F_ff = M a_ref`` and ``v_c = v_ref`` both loops track a reference
exactly (``M s (v - v_ref) = -(K_p + K_i / s)(v - v_ref)``), apart from the delay and the limits;
``F_ff = -F_t`` cancels the tension (the tension feed-forward of :mod:`tow_compensation.winch`).

The drive's speed controller is sampled at :data:`DRIVE_RATE` (8 kHz, ASSUMPTION: a typical VFD
speed-loop rate); the force is held over each sub-step and the mechanics integrated exactly over
it. **Anti-windup**: the integrator integrates only while the force is not limited, or while the
speed error drives it back out of the limit (conditional integration), and it never exceeds
``+-F_max``, so no limit winds it up. The transport delay is applied to whole commands; with
1 kHz control ticks a delay that is a multiple of 1 ms is exact.

Saturation bookkeeping: for each limit the seconds it was active in total and the drive time it
was last active (:meth:`DriveBackend.saturation`), for the ``drive`` diagnostics of the winch.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from tow_common.scenario import Params, get_float, get_str
from tow_compensation.winch_backend import DEMAND_STEP_S, BackendTruth, WinchBackend, payout_rates

VELOCITY_LOOPS = ("second_order", "first_order")

#: Sample rate of the drive's own speed controller, Hz (ASSUMPTION: typical VFD speed loop).
DRIVE_RATE = 8000.0

#: The limits the drive reports, in the order of the messages, with the key that sets each.
LIMITS: dict[str, str] = {
    "speed": "winch.drive.speed_max",
    "acceleration": "winch.drive.accel_max",
    "line_pull": "winch.drive.line_pull_max",
    "power": "winch.drive.power_max",
}


@dataclass(frozen=True)
class DriveParams:
    """``winch.drive.*``. Units: Hz, -, s, kg, m/s, m/s^2, N, W, 1/s, -.

    Defaults are a representative research-vessel electric AHC winch (docs/winch.md, "Drive
    model": sources and ASSUMPTIONs): 50 kN line pull, 2 m/s, 80 kW at the drum, 9400 kg of
    reflected inertia, a 4 Hz speed loop behind 10 ms of fieldbus and PLC delay.
    """

    velocity_loop: str = "second_order"
    bandwidth: float = 4.0
    damping: float = 0.7
    delay: float = 0.01
    mass: float = 9400.0
    speed_max: float = 2.0
    accel_max: float = 5.0
    line_pull_max: float = 50.0e3
    power_max: float = 80.0e3
    kp: float = 6.0
    kd: float = 0.0

    @staticmethod
    def from_params(p: Params) -> DriveParams:
        """Read the ``winch.drive.*`` keys; a bad value raises ScenarioError naming the key."""
        d = DriveParams()
        return DriveParams(
            velocity_loop=get_str(p, "winch.drive.velocity_loop", d.velocity_loop, choices=VELOCITY_LOOPS),
            bandwidth=get_float(p, "winch.drive.bandwidth", d.bandwidth, positive=True, high=100.0),
            damping=get_float(p, "winch.drive.damping", d.damping, positive=True, high=5.0),
            delay=get_float(p, "winch.drive.delay", d.delay, non_negative=True, high=1.0),
            mass=get_float(p, "winch.drive.mass", d.mass, positive=True),
            speed_max=get_float(p, "winch.drive.speed_max", d.speed_max, positive=True),
            accel_max=get_float(p, "winch.drive.accel_max", d.accel_max, positive=True),
            line_pull_max=get_float(p, "winch.drive.line_pull_max", d.line_pull_max, positive=True),
            power_max=get_float(p, "winch.drive.power_max", d.power_max, positive=True),
            kp=get_float(p, "winch.drive.kp", d.kp, non_negative=True),
            kd=get_float(p, "winch.drive.kd", d.kd, non_negative=True),
        )

    @property
    def omega(self) -> float:
        """Speed-loop bandwidth, rad/s."""
        return 2.0 * math.pi * self.bandwidth

    @property
    def speed_gains(self) -> tuple[float, float]:
        """(K_p N/(m/s), K_i N/m) of the drive's speed controller (module docstring)."""
        w, m = self.omega, self.mass
        if self.velocity_loop == "first_order":
            return w * m, 0.0
        return 2.0 * self.damping * w * m, w * w * m

    @property
    def lag(self) -> float:
        """Low-frequency lag of speed behind speed reference without feed-forward, s: the
        delay plus ``1 / w`` (first order) or ``0`` (second order: the zero cancels it at low
        frequency; the lag is then of second order in ``s``)."""
        return self.delay + (1.0 / self.omega if self.velocity_loop == "first_order" else 0.0)


class DriveBackend(WinchBackend):
    """The drive of the module docstring; encoder on the drum, ``metres_per_count`` m per count."""

    def __init__(self, params: DriveParams, metres_per_count: float) -> None:
        self.params = params
        self.q = metres_per_count
        self._kp, self._ki = params.speed_gains
        self._x = 0.0  # payout, m
        self._v = 0.0  # line speed, m/s
        self._z = 0.0  # PI integrator, N
        self._vr = 0.0  # ramped speed reference, m/s
        self._force = 0.0  # motor line pull, N (+ = payout direction)
        self._power = 0.0  # mechanical power F_m v at the start of the last sub-step, W
        self._cmd = (0.0, 0.0)  # command in force: (speed reference m/s, force feed-forward N)
        self._queue: deque[tuple[float, float, float]] = deque()  # (apply at s, v_c, F_ff)
        self._time = 0.0  # drive time, s (0 at start-up)
        self._total = dict.fromkeys(LIMITS, 0.0)  # seconds each limit was active
        self._last = dict.fromkeys(LIMITS, -math.inf)  # drive time each limit was last active

    # --- the seam ------------------------------------------------------------------------------

    def write_duty(self, duty: float) -> None:
        """Generic seam: duty in [-1, 1] is the speed reference as a fraction of ``speed_max``."""
        self.write_command(max(-1.0, min(1.0, float(duty))) * self.params.speed_max, 0.0)

    def write_command(self, speed_m_s: float, force_ff_n: float) -> None:
        """Send a speed reference (m/s) and a torque feed-forward as line force (N); applied
        after ``params.delay`` s."""
        if self.params.delay <= 0.0:
            self._cmd = (speed_m_s, force_ff_n)
        else:
            self._queue.append((self._time + self.params.delay, speed_m_s, force_ff_n))

    def advance(self, dt: float, line_tension_n: float) -> None:
        """Run the drive for ``dt`` s with the given line tension (N), in equal sub-steps of at
        most ``1 / DRIVE_RATE`` s."""
        if dt <= 0.0:
            return
        n = max(1, math.ceil(dt * DRIVE_RATE - 1e-6))
        h = dt / n
        p = self.params
        for _ in range(n):
            while self._queue and self._queue[0][0] <= self._time + 1e-9:
                _, v_c, f_ff = self._queue.popleft()
                self._cmd = (v_c, f_ff)
            v_c, f_ff = self._cmd
            if abs(v_c) > p.speed_max:
                v_c = math.copysign(p.speed_max, v_c)
                self._mark("speed", h)
            step = p.accel_max * h
            if abs(v_c - self._vr) > step:
                self._vr += math.copysign(step, v_c - self._vr)
                self._mark("acceleration", h)
            else:
                self._vr = v_c
            v = self._v
            e = self._vr - v
            f_cmd = self._kp * e + self._z + f_ff
            limit, which = p.line_pull_max, "line_pull"
            if abs(v) * p.line_pull_max > p.power_max:
                limit, which = p.power_max / abs(v), "power"
            f = min(max(f_cmd, -limit), limit)
            if f != f_cmd:
                self._mark(which, h)
            if self._ki and (f == f_cmd or (f_cmd - f) * e < 0.0):  # conditional integration
                self._z = min(max(self._z + self._ki * e * h, -p.line_pull_max), p.line_pull_max)
            a = (f + line_tension_n) / p.mass
            self._x += v * h + 0.5 * a * h * h
            self._v = v + a * h
            self._force = f
            self._power = f * v
            self._time += h

    def read_encoder(self) -> int:
        """Drum angle in counts, rounded to the nearest count (+ = payout)."""
        return math.floor(self._x / self.q + 0.5)

    def truth(self) -> BackendTruth:
        """Payout m, rate m/s; ``torque`` is the motor's line pull in N (not N m) here."""
        return BackendTruth(payout=self._x, rate=self._v, torque=self._force)

    # --- drive-specific read-outs --------------------------------------------------------------

    @property
    def time(self) -> float:
        """Drive time, s (0 at start-up)."""
        return self._time

    @property
    def force(self) -> float:
        """Motor line pull now, N (+ = payout direction)."""
        return self._force

    @property
    def power(self) -> float:
        """Mechanical power ``F_m v`` at the start of the last sub-step, W (limited to
        ``power_max`` in magnitude)."""
        return self._power

    @property
    def integrator(self) -> float:
        """The speed controller's integral term, N."""
        return self._z

    @property
    def speed_reference(self) -> float:
        """The ramped speed reference the speed loop follows now, m/s."""
        return self._vr

    def saturation(self) -> dict[str, tuple[float, float]]:
        """Per limit: (seconds active in total, seconds since it was last active; inf if never)."""
        return {k: (self._total[k], self._time - self._last[k]) for k in LIMITS}

    def _mark(self, limit: str, h: float) -> None:
        self._total[limit] += h
        self._last[limit] = self._time + h


# --- payout demand against the drive's limits (is the winch sized for the sea?) --------------------


@dataclass(frozen=True)
class PayoutDemand:
    """What a payout history asks of a drive, peaks over the history (SI, line coordinates).

    ``speed`` m/s = max |dp/dt|; ``accel`` m/s^2 = max |d^2p/dt^2|; ``force`` N = max |M a - F_t|,
    the motor line pull that gives the drum (reflected inertia ``mass`` M kg) the payout
    acceleration ``a`` against the line tension ``F_t`` (from ``M v' = F_m + F_t``: ``F_m = M a -
    F_t``); ``power`` W = max |F_m v|; ``tension`` N = max F_t.
    """

    speed: float
    accel: float
    force: float
    power: float
    tension: float
    mass: float


def payout_demand(t: np.ndarray, payout: np.ndarray, tension: np.ndarray, mass: float,
                  step_s: float = DEMAND_STEP_S) -> PayoutDemand:
    """Peaks of speed, acceleration, motor line pull and power that the payout history ``payout``
    (m, at times ``t`` s, uniformly sampled) with line tension ``tension`` (N) asks of a drum of
    reflected inertia ``mass`` (kg): central differences over ``step_s`` (:func:`payout_rates`)."""
    f_t = np.asarray(tension, dtype=float)
    k, v, a = payout_rates(t, payout, step_s)
    if k == 0:
        return PayoutDemand(0.0, 0.0, 0.0, 0.0, float(np.max(f_t, initial=0.0)), mass)
    force = mass * a - f_t[k:-k]
    return PayoutDemand(
        speed=float(np.max(np.abs(v))),
        accel=float(np.max(np.abs(a))),
        force=float(np.max(np.abs(force))),
        power=float(np.max(np.abs(force * v))),
        tension=float(np.max(f_t)),
        mass=float(mass),
    )


def shortfalls(demand: PayoutDemand, params: DriveParams) -> list[str]:
    """One phrase per drive limit the demand exceeds (empty: the drive is sized for it), e.g.
    ``speed 2.48 m/s > winch.drive.speed_max = 2 m/s``."""
    rows = (
        ("speed", demand.speed, params.speed_max, "m/s"),
        ("acceleration", demand.accel, params.accel_max, "m/s^2"),
        ("line_pull", demand.force, params.line_pull_max, "N"),
        ("power", demand.power, params.power_max, "W"),
    )
    return [f"{name.replace('_', ' ')} {need:.3g} {unit} > {LIMITS[name]} = {limit:g} {unit}"
            for name, need, limit, unit in rows if need > limit]
