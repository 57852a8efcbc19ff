"""Build-up: the ship motion faded in at the start of a simulation (``sim.build_up_time``).

The tow is settled at rest where the motion starts (``TowModel.start_at``), but a motion that
starts *moving* (a sinusoid at its zero crossing, a spectrum sea at any instant) then meets a line
at rest: in the first step the tow point jumps from rest to the motion's speed, an impulse that a
light or straight line cannot take (``TowModel.slack_under_motion`` refuses it). Offshore
simulation codes start the same way for the same reason: OrcaFlex, for one, ramps wave and vessel
motion in over a build-up stage. Here the tow point's displacement from where the motion starts,
``d(t) - d0``, is scaled by the smoothstep

    r(u) = 3 u^2 - 2 u^3,   u = t / T,   r' = 6 u (1 - u) / T     (0 <= t <= T; r = 1 after)

so position and velocity are continuous at both ends and the start is at rest: the applied
motion is ``d0 + r (d - d0)`` with velocity ``r v + r' (d - d0)`` (m, m/s). ``T = 0`` (the
default) is off: the motion as given, the paper's start. The build-up belongs to the start-up
transient, which the analysis excludes: the settling interval is at least ``T`` by default
(``tow_analysis.ellipse.resolve_settle``; ``tow batch``, and ``tow report`` through the recording's
``tow.build_up_s`` label), and a ``--settle`` that ends inside it is warned of.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

Vector = NDArray[np.float64]


def build_up_factor(t: float, duration: float) -> tuple[float, float]:
    """``(r, dr/dt)`` of the smoothstep at ``t`` s for a build-up of ``duration`` s (1/s for
    the rate); ``(1, 0)`` once ``t >= duration`` and for ``duration <= 0``."""
    if duration <= 0.0 or t >= duration:
        return 1.0, 0.0
    u = max(t, 0.0) / duration
    return u * u * (3.0 - 2.0 * u), 6.0 * u * (1.0 - u) / duration


def built_up(t: float, duration: float, start: Vector, position: Vector, velocity: Vector
             ) -> tuple[Vector, Vector]:
    """The applied tow-point position (m) and velocity (m/s) at ``t`` s: ``start + r (position
    - start)`` and ``r velocity + r' (position - start)``."""
    r, rate = build_up_factor(t, duration)
    if r == 1.0:
        return position, velocity
    offset = position - start
    return start + r * offset, r * velocity + rate * offset
