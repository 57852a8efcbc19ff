"""Whether ``cable.links`` is fine enough for the line's *dynamics* under a moving tow point.

The static shape of a coarse mesh is checked where the tow is built (``TowModel._unsettled``:
a shape that does not settle is refused). A mesh that settles can still be too coarse for the
motion: ``deep_tow`` at 5 links settles close to 160 links (depth, trail and tension within
0.5 %, top angle 1 deg), yet its uncompensated ellipse area is 2.0 times the converged one (3
links: 3.1 times; under a 16 s heave: 4.9 times), and nothing said so. This module holds the
criterion that predicts it from the settled line alone.

**The criterion: the load one link carries against the tension.** A lumped chain carries the
line's distributed load (wet weight, drag; ``q`` N/m) as point loads at its nodes, so the tension
steps at every node by about ``q l`` instead of varying along the line (``l`` the link length,
m). Where that step is a sizeable part of the tension the chain misrepresents what the tension
sets in the dynamics: the local transverse stiffness and wave speed ``c = sqrt(T / m_n)`` (m/s;
``m_n`` the line's mass plus normal added mass per length, kg/m), and the direction in which
the motion passes along the line to the body. So the criterion is the largest relative step
of the settled tensions ``T_i`` (N, link 0 at the tow point) between adjacent links::

    eps = max_i |T_i - T_{i+1}| / min(T_i, T_{i+1})        (dimensionless)

which is ``l / L_T`` with ``L_T = T / |dT/ds|`` the length (m) over which the line's tension
changes by itself: the mesh must be fine against the scale on which the tension varies.
A tow whose tow point moves (a generated ship motion with a significant component, or a
recorded one) is refused when ``eps > MAX_LOAD_FRACTION``. Since ``eps`` falls as ``1 / links``,
the tension's variation along the line sets the link count: ``deep_tow``'s tension doubles along
its 1500 m (10.6 to 21 kN) and needs 10 links, a 3000 m line of that cable triples it and needs
20, the 40 m preliminary line (720 to 956 N) 6, a 200 m hose whose tension grows 25-fold
(60 N at its 4 kg-wet body to 1450 N) about 350. The ship motion's period does not enter.

**The threshold and where it comes from** (docs/simulator.md, "Mesh convergence of the
dynamics"; ``scripts/mesh_dynamics_study.py``): the 95 % ellipse area of the uncompensated body
(method ``none``, 60 s, settle 10 s) against the finest mesh run (160 links; 486 for the hose),
for 15 tows and motions (preliminary, preliminary_irregular, deep_tow, flume_13cm, sinusoidal
heave of 1-16 s on those lines, a 3000 m deep tow, a 15 m line, a 200 m hose) at 3 to 400 links:
225 meshes. With ``MAX_LOAD_FRACTION = 0.10`` every one of the 49 meshes off by more than 20 %
is refused (the smallest ``eps`` among them 0.111: the hose at 320 links, +36 %; ``deep_tow`` at
5 links, ``eps = 0.19``: 2.0 times, under a 16 s heave 4.9 times); of the 141 that pass, 137 are
within 10 % and the worst are ``deep_tow`` at 10 links (``eps = 0.09996``, -15 %) and a 15 m line
at 3 links under a 3 s heave (``eps = 0.057``, +17 %). It errs on the side of refusing: 17 of the
84 refused meshes were within 10 % (preliminary at 5 links, ``eps = 0.1002``: -3 % under Table 2
motion, -15 % under the irregular sea). Every shipped scenario passes at its own link count
(20: ``deep_tow`` 0.051, the preliminary line 0.021, the flume lines below 0.001).

**What was tried and does not predict it:** links per transverse wavelength at the motion's
fastest significant period, ``n = min_i c_i P / l_i``. ``deep_tow`` under a 16 s heave is off by
-47 % at 8 links with ``n = 8.1``, while under a 4 s heave 5 links with ``n = 1.3`` (below the
chain's cutoff ``n = pi``) are within 7 %; the preliminary line under a 3 s heave is -46 % at 3
links with ``n = 6.0``. These lines are heavily drag-damped (a transverse wave decays as
``exp(-b s / (2 sqrt(T m_n)))``, ``b`` the linearised normal drag N s/m^2: within tens of metres
here), so what reaches the body is the motion passed along the line, not a transverse wave. Nor
the bend between links (the preliminary line is right at 5 links with 23 deg, ``deep_tow``
wrong at 8 with 6 deg).

**Not covered:** the hose passes at 400 links (``eps = 0.088``: +8 % and -9 % against 486), but
486 is the finest mesh its length takes (shorter links drown in round-off), so its convergence
is not shown; a hose with a lighter body finds no count that passes and is refused saying so. The
criterion is of the uncompensated line under tow-point motion: turbulence and the compensated
runs (Rigorous Sheave on the measured angle loses its compensation on *fine* meshes,
docs/simulator.md) are outside it; a ``stationary`` tow is not checked.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

#: A motion component is significant when its tow-point acceleration amplitude is at least this
#: fraction of the largest component's (the rule of ``sim.step_period``'s refusal).
SIGNIFICANT_ACCEL = 0.05
#: Largest relative tension step between adjacent links of the settled line,
#: ``|T_i - T_{i+1}| / min(T_i, T_{i+1})``, for a moving tow point (the study in the module
#: docstring: every measured mesh off by more than 20 % was above it, 137 of the 141 at or below
#: it within 10 %, the worst -15 % and +17 %).
MAX_LOAD_FRACTION = 0.10
#: Link counts tried at most, each way, for the smallest that passes (each one static solve).
PASS_TRIES = 8


def fastest_significant_hz(omega: np.ndarray, coeff: np.ndarray, lever: float) -> float | None:
    """The highest frequency (Hz) among the motion's harmonics whose tow-point acceleration
    amplitude ``omega^2 (|c_surge| + |c_sway| + |c_heave| + r (|c_roll| + |c_pitch| + |c_yaw|))``
    (``omega`` rad/s, ``coeff`` (6, M) m and rad, ``r = lever`` m, the sheave's distance from
    the CG) is at least :data:`SIGNIFICANT_ACCEL` of the largest; None when nothing moves."""
    if omega.size == 0:
        return None
    c = np.abs(coeff)
    accel = omega**2 * (c[:3].sum(axis=0) + lever * c[3:].sum(axis=0))
    if not np.any(accel > 0.0):
        return None
    return float(np.max(omega[accel >= SIGNIFICANT_ACCEL * np.max(accel)])) / (2 * math.pi)


def load_fraction(tensions: np.ndarray) -> tuple[float, int]:
    """``(eps, i)``: the largest relative step ``|T_i - T_{i+1}| / min(T_i, T_{i+1})`` of the
    link tensions ``tensions`` (N,) N and the link ``i`` where it is (0 at the tow point;
    ``(0.0, 0)`` for one link; ``inf`` where a link is not in tension)."""
    t = np.asarray(tensions, dtype=float)
    if t.size < 2:
        return 0.0, 0
    low = np.minimum(t[1:], t[:-1])
    step = np.abs(np.diff(t))
    with np.errstate(divide="ignore", invalid="ignore"):
        frac = np.where(low > 0.0, step / np.where(low > 0.0, low, 1.0), np.inf)
    i = int(np.argmax(frac))
    return float(frac[i]), i


def coarse_for_motion(links: int, link_length: float, tensions: np.ndarray,
                      tensions_at: Callable[[int], np.ndarray | None], most: int) -> str | None:
    """The refusal text (the ``cable.links`` value first, as ScenarioError's ``detail``) when the
    settled line of ``links`` links of ``link_length`` m with link tensions ``tensions`` (N)
    exceeds :data:`MAX_LOAD_FRACTION`, else None.

    ``tensions_at(n)`` gives the settled link tensions of the same tow at ``n`` links (None when
    it does not settle); it is asked only for a refused mesh: from the estimate
    ``n' = ceil(n eps_n / MAX_LOAD_FRACTION)`` (``eps`` falls as ``1 / links``), repeated with
    each tried count's own ``eps`` (at most :data:`PASS_TRIES` counts, none above ``most``, the
    largest count the tow's other limits take), then down while the count below passes too.
    The text names that smallest passing count, or that none up to there passes. (Each try is
    one static solve: milliseconds for ``deep_tow``, about 0.4 s for a 350-link light hose.)"""
    eps, i = load_fraction(tensions)
    if eps <= MAX_LOAD_FRACTION:
        return None
    upper, lower = float(tensions[i]), float(tensions[i + 1])
    head = (f"{links}: links of {link_length:.4g} m are too long for the line's dynamics under the "
            f"ship motion: its settled tension steps by {100 * eps:.0f} % from link {i + 1} to link "
            f"{i + 2} ({_newtons(upper)} to {_newtons(lower)} N), more than the "
            f"{100 * MAX_LOAD_FRACTION:.0f} % within which the body's motion came out within 15 % of "
            "a fine mesh's (more, and it was off by up to 9 times: deep_tow at 5 links, a 19 % step, "
            "gave 2.0 times the ellipse; docs/simulator.md, 'Mesh convergence of the dynamics')")

    def fraction_at(n: int) -> float | None:
        trial = tensions_at(n)
        return None if trial is None else load_fraction(trial)[0]

    n, found, tried = max(links + 1, math.ceil(links * eps / MAX_LOAD_FRACTION)), None, links
    for _ in range(PASS_TRIES):
        if n > most:
            break
        frac, tried = fraction_at(n), n
        if frac is not None and frac <= MAX_LOAD_FRACTION:
            found = n
            break
        # eps falls as 1 / links: the next estimate from this count's own (5 % on where none settles)
        n = max(n + 1, math.ceil(n * (frac / MAX_LOAD_FRACTION if frac is not None else 1.05)))
    if found is None and n > most:
        return (f"{head}; no link count up to {most}, the most this line's length takes, passes: "
                "its tension is too small there against its load (a heavier body or a shorter "
                "line raises it)")
    if found is None:
        return f"{head}; none of the link counts tried up to {tried} passes"
    for _ in range(PASS_TRIES):  # an estimate can overshoot: the smallest count that passes
        frac = fraction_at(found - 1) if found - 1 > links else None
        if frac is None or frac > MAX_LOAD_FRACTION:
            break
        found -= 1
    return f"{head}; cable.links: {found} passes"


def _newtons(value: float) -> str:
    """A tension for a message: whole newtons from 100 N, else 3 significant digits."""
    return f"{value:.0f}" if abs(value) >= 100.0 else f"{value:.3g}"
