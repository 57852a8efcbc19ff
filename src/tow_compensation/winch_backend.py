"""The seam between the winch controller and the thing that moves the cable (no rclpy here).

:class:`tow_compensation.winch.Winch` runs the paper's PD loop (section IV) once per control
tick (1 kHz). Each tick it reads the drum encoder, computes a PWM duty and writes it; between
ticks time passes. A *backend* is what sits on the other side of those two calls:

- :class:`tow_compensation.dc_motor.DcMotorBackend` (the default) integrates the DC-motor and
  drum model of Table 3 exactly over each tick.
- A real drive plugs in here by subclassing :class:`WinchBackend`: ``write_duty`` sets the
  H-bridge (sign = direction pin, magnitude = PWM duty 0..1), ``read_encoder`` returns the drum
  encoder count, ``advance`` waits until the next control tick (on hardware, real time passes by
  itself; the method is where a real-time loop would block or where a drive that closes the loop
  itself is fed), ``read_current`` returns the current sensor or NaN.

Conventions shared by every backend:

- duty is signed in [-1, 1]: sign-magnitude drive, ``|duty|`` is the paper's PWM signal "ranging
  from 0 to 1" and the sign is the direction bit; + drives the drum in the payout direction.
- The encoder counts drum revolutions, ``encoder_counts_per_rev`` per turn, increasing with payout;
  count 0 is the payout at start-up (payout 0 m).
- ``line_tension_n`` (N) is the tension of the line at the drum; it pulls cable off the drum, i.e.
  it drives the drum in the + payout direction.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

#: Differencing step for :func:`payout_rates`, s: central differences over +-50 ms, so that the
#: angle sensor's quantisation steps in a rigorous law's setpoint (< 1 mm) do not read as
#: accelerations of ~10 m/s^2 (a step d over h^2), while a 0.7 Hz wave's second derivative is
#: under-read by only (w h)^2 / 12 = 0.4 %.
DEMAND_STEP_S = 0.05


def payout_rates(t: np.ndarray, payout: np.ndarray,
                 step_s: float = DEMAND_STEP_S) -> tuple[int, np.ndarray, np.ndarray]:
    """``(k, v, a)``: the payout rate ``v`` (m/s) and acceleration ``a`` (m/s^2) of the uniformly
    sampled history ``payout`` (m, at ``t`` s) by central differences over ``step_s`` (rounded to
    ``k`` samples), at samples ``k .. n-k-1``; ``k = 0`` and empty arrays under 3 samples."""
    t = np.asarray(t, dtype=float)
    p = np.asarray(payout, dtype=float)
    if t.size < 3:
        return 0, np.empty(0), np.empty(0)
    dt = float(np.median(np.diff(t)))
    k = max(1, min(round(step_s / dt), (t.size - 1) // 2))
    h = k * dt
    v = (p[2 * k:] - p[:-2 * k]) / (2.0 * h)
    a = (p[2 * k:] - 2.0 * p[k:-k] + p[:-2 * k]) / (h * h)
    return k, v, a


@dataclass(frozen=True)
class BackendTruth:
    """What a simulated backend knows beyond the encoder (NaN where a real drive cannot tell).

    ``payout`` m, ``rate`` m/s (drum surface), ``motor_speed`` rad/s, ``current`` A,
    ``torque`` N m (electromagnetic motor torque ``Kt * i``), ``voltage`` V applied to the armature.
    """

    payout: float = math.nan
    rate: float = math.nan
    motor_speed: float = math.nan
    current: float = math.nan
    torque: float = math.nan
    voltage: float = math.nan


class WinchBackend(ABC):
    """Abstract plant of the winch controller: PWM duty in, drum encoder count out."""

    @abstractmethod
    def write_duty(self, duty: float) -> None:
        """Apply a signed duty in [-1, 1] until the next call (zero-order hold)."""

    @abstractmethod
    def advance(self, dt: float, line_tension_n: float) -> None:
        """Let ``dt`` seconds pass with the last duty and the given line tension (N)."""

    @abstractmethod
    def read_encoder(self) -> int:
        """The drum encoder count now (integer, + = payout)."""

    def read_current(self) -> float:
        """Armature current in A if the drive measures it, else NaN."""
        return math.nan

    def truth(self) -> BackendTruth:
        """The full state of a simulated plant; a real drive returns what it measures (NaN else)."""
        return BackendTruth(current=self.read_current())
