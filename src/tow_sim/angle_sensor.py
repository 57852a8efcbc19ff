"""Tow-line angle sensor: the paper's balanced cable follower read by an absolute encoder.

The paper's flume rig (section V) measures the angle of the tow line as it leaves the sheave with
a balanced cable follower on a non-contact absolute encoder. This pure model turns the true
tow-line angle of the simulator (rad, below horizontal, going aft) into what such a sensor reports:

    measured_k = Q( true(t_k) + bias + n_k ),   n_k ~ N(0, sigma^2) i.i.d.,
    Q(a)      = r * round(a / r)                (absolute encoder, zero on the count grid),

sampled at ``t_k = k / rate`` (the first call at or after each grid time returns a sample, every
other call returns ``None``). Units: configuration in degrees and Hz, angles in and out in rad.

Parameters (flat scenario keys, all optional):

| key | default | meaning |
|---|---|---|
| ``sensor.angle.rate`` | 100.0 | sample rate, Hz (> 0) |
| ``sensor.angle.noise_deg`` | 0.0 | standard deviation of the follower's Gaussian jitter, deg |
| ``sensor.angle.bias_deg`` | 0.0 | constant mounting offset, deg |
| ``sensor.angle.resolution_deg`` | 360/4096 | one encoder count (12 bit), deg; 0 = none |
| ``sensor.angle.length`` | first link | follower arm, m: the chord to the point this far along the line |
| ``sim.seed`` | 0 | seed of the noise; the same seed gives the same samples |

Which angle is "true". By default the first link's (``TowModel.top_angle``), as in the paper's
20-link SimMechanics model. That angle depends on the mesh: a finer mesh has a shorter first link
(and re-meshing cuts it as the cable pays out), which whips more with every transverse wave, and
a law that feeds the angle back (Rigorous Sheave on the measured angle) does not converge with
``cable.links`` (``preliminary``: 2.4e-4 m^2 at 20 links, 6.5e-2 at 80). With
``sensor.angle.length`` the sensor reads the chord over a fixed arm instead, as a real follower
does, and the result converges (2.5 / 2.6 / 2.7e-4 m^2 at 20 / 40 / 80 links with 2 m, the
20-link first link; docs/simulator.md, "Mesh convergence").

The noise stream is drawn from ``numpy.random.default_rng([seed, STREAM])`` so it is independent
of other seeded cores that use ``sim.seed`` with their own stream number.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from tow_common.scenario import get_float, get_int

#: Stream number that separates this sensor's noise from other users of ``sim.seed``.
STREAM = 0xA5E

#: 12-bit absolute encoder: one count in degrees.
DEFAULT_RESOLUTION_DEG = 360.0 / 4096.0


@dataclass(frozen=True)
class AngleSensorConfig:
    """Sensor settings: rate Hz, noise/bias/resolution in degrees, noise seed."""

    rate_hz: float = 100.0
    noise_deg: float = 0.0
    bias_deg: float = 0.0
    resolution_deg: float = DEFAULT_RESOLUTION_DEG
    seed: int = 0
    length: float | None = None  #: follower arm, m (None: the first link)

    @staticmethod
    def from_params(p: Mapping[str, Any]) -> AngleSensorConfig:
        """Read the ``sensor.angle.*`` keys and ``sim.seed``; raises ScenarioError on bad values."""
        return AngleSensorConfig(
            rate_hz=get_float(p, "sensor.angle.rate", 100.0, positive=True),
            noise_deg=get_float(p, "sensor.angle.noise_deg", 0.0, non_negative=True),
            bias_deg=get_float(p, "sensor.angle.bias_deg", 0.0, low=-90.0, high=90.0),
            resolution_deg=get_float(
                p,
                "sensor.angle.resolution_deg",
                DEFAULT_RESOLUTION_DEG,
                non_negative=True,
                high=90.0,
            ),
            seed=get_int(p, "sim.seed", 0, low=0),
            length=(get_float(p, "sensor.angle.length", positive=True)
                    if "sensor.angle.length" in p else None),
        )


def quantise(angle_rad: float, resolution_rad: float) -> float:
    """Nearest encoder count: ``r * round(a / r)`` (identity when ``r == 0``), rad."""
    if resolution_rad <= 0.0:
        return angle_rad
    return resolution_rad * round(angle_rad / resolution_rad)


@dataclass
class AngleSensor:
    """Sampled, noisy, biased, quantised tow-line angle; see the module docstring."""

    config: AngleSensorConfig
    _rng: np.random.Generator = field(init=False, repr=False)
    _last_index: int | None = field(init=False, default=None)
    _last_t: float = field(init=False, default=-math.inf)

    def __post_init__(self) -> None:
        self.reset()

    @staticmethod
    def from_params(p: Mapping[str, Any]) -> AngleSensor:
        """Sensor configured from flat scenario keys (see the module docstring)."""
        return AngleSensor(AngleSensorConfig.from_params(p))

    def reset(self) -> None:
        """Back to the state right after construction (same seed, no sample taken)."""
        self._rng = np.random.default_rng([self.config.seed, STREAM])
        self._last_index = None
        self._last_t = -math.inf

    def measure(self, t: float, true_angle: float) -> float | None:
        """Reading at time ``t`` s of the true angle ``true_angle`` rad; None between samples.

        A sample is due at the first call with ``t >= k / rate`` for each integer ``k`` (a small
        tolerance absorbs float round-off of ``t``). Raises ValueError if ``t`` is not finite or
        goes backwards, or if ``true_angle`` is not finite (the simulator never produces NaN).
        """
        if not math.isfinite(t):
            raise ValueError(f"angle sensor: time must be finite, got {t}")
        if t < self._last_t:
            raise ValueError(f"angle sensor: time went backwards ({t} s after {self._last_t} s)")
        if not math.isfinite(true_angle):
            raise ValueError(f"angle sensor: true angle must be finite, got {true_angle}")
        self._last_t = t
        index = math.floor(t * self.config.rate_hz + 1e-6)
        if self._last_index is not None and index <= self._last_index:
            return None
        self._last_index = index
        noise = 0.0
        if self.config.noise_deg > 0.0:
            noise = self.config.noise_deg * float(self._rng.standard_normal())
        reading = true_angle + math.radians(self.config.bias_deg + noise)
        return quantise(reading, math.radians(self.config.resolution_deg))
