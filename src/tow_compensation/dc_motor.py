"""Permanent-magnet DC motor driving the winch drum (paper section IV, Table 3); no rclpy here.

State equations (SI units), armature circuit and rotor, motor shaft coordinates::

    L di/dt  = V - R i - Ke w                      armature: V volts, i amperes
    J dw/dt  = Kt i - b w + F r / G                rotor: w rad/s at the motor shaft
    d(theta)/dt = w                                theta rad at the motor shaft

    payout = r * theta / G   (m),  payout rate = r * w / G   (m/s)

with ``Kt = Ke`` (SI: N m/A = V s/rad), ``F`` the line tension at the drum (N, pulls cable off the
drum, i.e. drives + payout), ``r`` the drum radius (m) and ``G`` the gear ratio (motor turns per
drum turn). ``J`` is the rotor inertia at the motor shaft (drum inertia and gear losses are not
modelled: Table 3 gives none). ``V = duty * supply_voltage`` is the average PWM voltage: the PWM
carrier is assumed much faster than the electrical time constant ``L/R`` (1 ms).

Over one control tick the duty and the tension are held constant (zero-order hold), so the linear
system ``x' = A x + B u`` with ``x = (theta, w, i)`` and ``u = (V, F r / G)`` is integrated
*exactly* with the matrix exponential of the augmented matrix ``[[A, B], [0, 0]] * dt``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy.linalg import expm

from tow_common.scenario import Params, get_float, get_int
from tow_compensation.winch_backend import DEMAND_STEP_S, BackendTruth, WinchBackend, payout_rates

#: Table 3 of the paper.
TABLE3_BACK_EMF_CONSTANT = 1.4e-3  # V s/rad (= N m/A)
TABLE3_RESISTANCE = 5.0  # ohm
TABLE3_INDUCTANCE = 5.0e-3  # H
TABLE3_INERTIA = 1.0e-5  # kg m^2
TABLE3_FRICTION = 1.4e-4  # N m s/rad


@dataclass(frozen=True)
class MotorParams:
    """Motor, drum and drive. Units: V s/rad, ohm, H, kg m^2, N m s/rad, m, -, V, counts/rev."""

    back_emf_constant: float = TABLE3_BACK_EMF_CONSTANT
    resistance: float = TABLE3_RESISTANCE
    inductance: float = TABLE3_INDUCTANCE
    inertia: float = TABLE3_INERTIA
    friction: float = TABLE3_FRICTION
    #: ASSUMPTION: the paper gives no drum size; a 20 mm radius fishing-line spool.
    drum_radius: float = 0.02
    #: ASSUMPTION: Table 3 lists no gearbox, so the motor drives the drum directly.
    gear_ratio: float = 1.0
    #: ASSUMPTION: a 12 V H-bridge supply (common for myRIO-driven small DC motors).
    supply_voltage: float = 12.0
    encoder_counts_per_rev: int = 720

    @staticmethod
    def from_params(p: Params) -> MotorParams:
        """Read ``winch.*`` keys (see docs/winch.md); raises ScenarioError naming the key."""
        d = MotorParams()
        return MotorParams(
            back_emf_constant=get_float(p, "winch.back_emf_constant", d.back_emf_constant, positive=True),
            resistance=get_float(p, "winch.resistance", d.resistance, positive=True),
            inductance=get_float(p, "winch.inductance", d.inductance, positive=True),
            inertia=get_float(p, "winch.inertia", d.inertia, positive=True),
            friction=get_float(p, "winch.friction", d.friction, non_negative=True),
            drum_radius=get_float(p, "winch.drum_radius", d.drum_radius, positive=True),
            gear_ratio=get_float(p, "winch.gear_ratio", d.gear_ratio, positive=True),
            supply_voltage=get_float(p, "winch.supply_voltage", d.supply_voltage, positive=True),
            encoder_counts_per_rev=get_int(
                p, "winch.encoder_counts_per_rev", d.encoder_counts_per_rev, low=1
            ),
        )

    @property
    def torque_constant(self) -> float:
        """Kt = Ke in SI units, N m/A."""
        return self.back_emf_constant

    @property
    def metres_per_motor_rad(self) -> float:
        """Payout per radian of the motor shaft, m/rad (= r / G)."""
        return self.drum_radius / self.gear_ratio

    def stall_line_pull(self, current_max: float) -> float:
        """Largest steady line pull the drum holds, N: the stall torque at the current limit
        (``min(V / R, current_max)``) through the gear, ``Kt i G / r``."""
        current = min(self.supply_voltage / self.resistance, current_max)
        return self.torque_constant * current / self.metres_per_motor_rad

    @property
    def metres_per_count(self) -> float:
        """Payout per encoder count (encoder on the drum), m."""
        return 2.0 * math.pi * self.drum_radius / self.encoder_counts_per_rev

    def steady_speed_voltage(self, motor_speed: float) -> float:
        """Armature voltage (V) that holds ``motor_speed`` (rad/s) without load: ``w (Ke + R b / Kt)``."""
        return motor_speed * (self.back_emf_constant + self.resistance * self.friction / self.torque_constant)

    def matrices(self) -> tuple[np.ndarray, np.ndarray]:
        """Continuous-time ``A`` (3x3) and ``B`` (3x2) for ``x = (theta, w, i)``, ``u = (V, T_line)``."""
        ke, kt = self.back_emf_constant, self.torque_constant
        R, L, J, b = self.resistance, self.inductance, self.inertia, self.friction
        A = np.array([[0.0, 1.0, 0.0], [0.0, -b / J, kt / J], [0.0, -ke / L, -R / L]])
        B = np.array([[0.0, 0.0], [0.0, 1.0 / J], [1.0 / L, 0.0]])
        return A, B


@lru_cache(maxsize=64)
def _discretise(
    params: MotorParams, dt: float
) -> tuple[tuple[tuple[float, ...], ...], tuple[tuple[float, ...], ...]]:
    """Exact zero-order-hold discretisation ``x+ = Ad x + Bd u`` over ``dt`` s, as nested tuples."""
    A, B = params.matrices()
    M = np.zeros((5, 5))
    M[:3, :3] = A
    M[:3, 3:] = B
    E = expm(M * dt)
    Ad = tuple(tuple(float(v) for v in row) for row in E[:3, :3])
    Bd = tuple(tuple(float(v) for v in row) for row in E[:3, 3:])
    return Ad, Bd


class DcMotorBackend(WinchBackend):
    """The default backend: the Table 3 motor on a drum, integrated exactly between duty updates."""

    def __init__(self, params: MotorParams) -> None:
        self.params = params
        self._theta = 0.0  # motor shaft angle, rad (0 at start-up = payout 0)
        self._omega = 0.0  # motor speed, rad/s
        self._current = 0.0  # armature current, A
        self._voltage = 0.0  # applied armature voltage, V

    def write_duty(self, duty: float) -> None:
        """Signed duty, clipped to [-1, 1]; voltage = duty * supply voltage."""
        duty = max(-1.0, min(1.0, float(duty)))
        self._voltage = duty * self.params.supply_voltage

    def advance(self, dt: float, line_tension_n: float) -> None:
        """Integrate the motor exactly over ``dt`` s with constant voltage and tension (N)."""
        if dt <= 0.0:
            return
        Ad, Bd = _discretise(self.params, round(dt, 12))
        (a00, a01, a02), (a10, a11, a12), (a20, a21, a22) = Ad
        (b00, b01), (b10, b11), (b20, b21) = Bd
        u0 = self._voltage
        u1 = line_tension_n * self.params.metres_per_motor_rad  # torque at the motor shaft, N m
        th, w, i = self._theta, self._omega, self._current
        self._theta = a00 * th + a01 * w + a02 * i + b00 * u0 + b01 * u1
        self._omega = a10 * th + a11 * w + a12 * i + b10 * u0 + b11 * u1
        self._current = a20 * th + a21 * w + a22 * i + b20 * u0 + b21 * u1

    def read_encoder(self) -> int:
        """Drum angle in counts, rounded to the nearest count (mid-tread quantiser)."""
        drum_rev = self._theta / self.params.gear_ratio / (2.0 * math.pi)
        return math.floor(drum_rev * self.params.encoder_counts_per_rev + 0.5)

    def read_current(self) -> float:
        return self._current

    def truth(self) -> BackendTruth:
        m = self.params.metres_per_motor_rad
        return BackendTruth(
            payout=self._theta * m,
            rate=self._omega * m,
            motor_speed=self._omega,
            current=self._current,
            torque=self.params.torque_constant * self._current,
            voltage=self._voltage,
        )


# --- payout demand against the motor's limits (is the DC-motor winch sized for the motion?) ------


@dataclass(frozen=True)
class MotorDemand:
    """What a payout history asks of the DC motor, peaks over the history.

    ``speed`` m/s = max |dp/dt| (drum surface); ``current`` A = max |i| and ``voltage`` V = max |V|
    of the steady armature circuit that gives the rotor the payout's motion against the line
    tension ``F`` (module docstring, ``L di/dt`` neglected: ``L / R`` = 1 ms for Table 3)::

        w = v G / r,  alpha = a G / r,  i = (J alpha + b w - F r / G) / Kt,  V = R i + Ke w
    """

    speed: float
    current: float
    voltage: float


def motor_demand(t: np.ndarray, payout: np.ndarray, tension: np.ndarray, params: MotorParams,
                 step_s: float = DEMAND_STEP_S) -> MotorDemand:
    """The :class:`MotorDemand` of the payout history ``payout`` (m at ``t`` s, uniformly sampled)
    with line tension ``tension`` (N), by central differences over ``step_s`` s."""
    k, v, a = payout_rates(t, payout, step_s)
    f_t = np.asarray(tension, dtype=float)
    if k == 0:  # a still drum holding the largest tension
        i = float(np.max(f_t, initial=0.0)) * params.metres_per_motor_rad / params.torque_constant
        return MotorDemand(0.0, abs(i), abs(params.resistance * i))
    per_rad = params.metres_per_motor_rad
    w, alpha = v / per_rad, a / per_rad
    i = (params.inertia * alpha + params.friction * w - f_t[k:-k] * per_rad) / params.torque_constant
    volts = params.resistance * i + params.back_emf_constant * w
    return MotorDemand(speed=float(np.max(np.abs(v))), current=float(np.max(np.abs(i))),
                       voltage=float(np.max(np.abs(volts))))


def motor_shortfalls(demand: MotorDemand, params: MotorParams, current_max: float,
                     rate_max: float) -> list[str]:
    """One phrase per limit the demand exceeds (empty: the motor is sized for it), e.g.
    ``current 1.2 A > winch.current_max = 0.95 A``."""
    rows = (
        ("speed", demand.speed, rate_max, "winch.rate_max", "m/s"),
        ("current", demand.current, current_max, "winch.current_max", "A"),
        ("voltage", demand.voltage, params.supply_voltage, "winch.supply_voltage", "V"),
    )
    return [f"{name} {need:.3g} {unit} > {key} = {limit:g} {unit}"
            for name, need, limit, key, unit in rows if need > limit]
