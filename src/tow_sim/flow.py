"""Water flow past the tow: uniform speed, optional depth profile, seeded turbulence.

In the seakeeping frame (moving with the ship's mean speed) the water flows at ``-x``::

    u(z, t) = (-U f(z_w - z) + u'_x(t), u'_y(t), u'_z(t))

``f`` is the depth profile (``flow.profile.depth`` m below the still waterline and
``flow.profile.factor``; linear interpolation, held constant beyond the ends; ``f = 1`` without a
profile). The turbulence ``u'`` is spatially uniform: each component an independent
Ornstein-Uhlenbeck (first-order Gauss-Markov) process with standard deviation
``sigma = I U`` (``flow.turbulence.intensity`` I) and integral time scale ``T``
(``flow.turbulence.time_scale``), advanced exactly over a step ``dt``::

    u'_{k+1} = a u'_k + sigma sqrt(1 - a^2) xi_k,     a = exp(-dt / T),  xi_k ~ N(0, 1)

The deviates ``xi_k`` come from ``numpy.random.default_rng(sim.seed)``, so the same seed and the
same sequence of steps give identical flows (test 6).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tow_sim.tow_config import TowConfig


@dataclass
class Turbulence:
    """Seeded OU turbulence state; ``velocity`` (3,) m/s is updated inside the integrator."""

    sigma: float
    time_scale: float
    rng: np.random.Generator
    velocity: np.ndarray

    @classmethod
    def from_config(cls, cfg: TowConfig) -> Turbulence:
        sigma = cfg.turbulence_intensity * cfg.flow_speed
        rng = np.random.default_rng(cfg.seed)
        # start from the stationary distribution so the statistics hold from t = 0
        start = sigma * rng.standard_normal(3) if sigma > 0.0 else np.zeros(3)
        return cls(sigma, cfg.turbulence_time_scale, rng, start)

    @property
    def enabled(self) -> bool:
        return self.sigma > 0.0

    def coefficients(self, dt: float) -> tuple[float, float]:
        """``(a, b)`` of the exact update ``u' <- a u' + b xi`` over ``dt`` s."""
        if not self.enabled:
            return 1.0, 0.0
        a = math.exp(-dt / self.time_scale)
        return a, self.sigma * math.sqrt(max(0.0, 1.0 - a * a))

    def deviates(self, steps: int) -> np.ndarray:
        """Normal deviates (steps, 3) for the next ``steps`` integrator steps (zeros if off)."""
        if not self.enabled:
            return np.zeros((steps, 3))
        return self.rng.standard_normal((steps, 3))


def profile_arrays(cfg: TowConfig) -> tuple[np.ndarray, np.ndarray]:
    """``(depth m, factor)`` arrays of the depth profile (empty = uniform flow)."""
    return np.asarray(cfg.profile_depth, dtype=float), np.asarray(cfg.profile_factor, dtype=float)
