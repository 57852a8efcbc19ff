"""Whether ``cable.links`` is fine enough for the line's *dynamics* under a moving tow point.

The static shape of a coarse mesh is checked where the tow is built (``TowModel._unsettled``:
a shape that does not settle is refused). A mesh that settles can still be too coarse for the
motion: ``deep_tow`` at 5 links settles close to 160 links (depth, trail and tension within
0.5 %, top angle 1 deg), yet its uncompensated ellipse area is 2.0 times the converged one (3
links: 3.1 times; under a 16 s heave: 4.9 times), and nothing said so. This module holds the
criterion that predicts it from the settled line alone (and, for its third clause, the ship
motion's tow-point accelerations and fastest significant period).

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
recorded one) is refused when ``eps > MAX_LOAD_FRACTION`` or a joint of the settled line turns by
more than ``MAX_BEND_DEG`` (below). Since ``eps`` falls as ``1 / links``,
the tension's variation along the line sets the link count: ``deep_tow``'s tension doubles along
its 1500 m (10.6 to 21 kN) and needs 10 links, a 3000 m line of that cable triples it and needs
20, the 40 m preliminary line (720 to 956 N) 6, a 200 m hose whose tension grows 25-fold
(60 N at its 4 kg-wet body to 1450 N) about 350. The ship motion's period does not enter these
two clauses (it enters the third, below).

**The threshold and where it comes from** (docs/simulator.md, "Mesh convergence of the
dynamics"; ``scripts/mesh_dynamics_study.py``): the 95 % ellipse area of the uncompensated body
(method ``none``, 60 s, settle 10 s) against the finest mesh run (160 links; 486 for the hose),
for 15 tows and motions (preliminary, preliminary_irregular, deep_tow, flume_13cm, sinusoidal
heave of 1-16 s on those lines, a 3000 m deep tow, a 15 m line, a 200 m hose) at 3 to 400 links:
225 meshes. With ``MAX_LOAD_FRACTION = 0.10`` every one of the 49 meshes off by more than 20 %
is refused (the smallest ``eps`` among them 0.111: the hose at 320 links, +36 %; ``deep_tow`` at
5 links, ``eps = 0.19``: 2.0 times, under a 16 s heave 4.9 times); of the 141 that pass, 137 are
within 10 % and the worst are ``deep_tow`` at 10 links (``eps = 0.09996``, -15 %) and a 15 m line
at 3 links under a 3 s heave (``eps = 0.057``, +17 %).

**The second clause, a joint's bend.** Four tows added afterwards tested that threshold. A fast
deep tow (400 m of the cable, a 500 kg body at 2.5 m/s) came out as predicted. A polyester rope
(100 m of 12 mm, 150 kg body at 2 m/s) did not: its tension hardly steps (``eps = 0.097`` at 10
links) but it turns from 12 deg to the vertical within metres of its body, and a 10-link mesh
takes that in one joint of 31 deg: +34 % under a 6 s heave (12 links, 29 deg: +18 %). So a joint
may turn by at most ``MAX_BEND_DEG = 25`` deg too (the rope passes from 17 links, 24 deg, +4 %).
It changes no other decision of the study (the largest bend at a passing ``eps`` elsewhere: 20.7
deg, the preliminary line at 6 links, -3 %), but only the rope supports it. Over all 265 meshes
the 59 off by more than 20 % are refused, and 153 of the 157 that pass are within 10 %. It errs on
the side of refusing: 27 of the 108 refused were within 10 % (preliminary at 5 links,
``eps = 0.1002``: -3 % under Table 2 motion, -15 % under the irregular sea). Every shipped
scenario passes at its own link count (20: ``eps`` 0.051 ``deep_tow``, 0.021 the preliminary
line, below 0.001 the flume lines; bends below 9 deg).

**The third clause, for a line the motion unloads.** Long light lines under Table 2 motion
passed both clauses at counts 20-96 % off (the 12 mm preliminary wire: 250 m at 32-33 links +20 to
+25 %, 400 m at 51 +42 %, 800 m at 101 +77 %, 1500 m at 191 +96 %; an 8 mm wire on 600 m at 80,
+62 %). Their tow point pulls line and body along the line harder than the settled tension holds
them (:func:`unload_ratio` ``D`` 1.45-2.1; under an irregular sea or a 3 s heave 0.2-0.4, where
the same meshes are within 10 %), and their tension falls to 1-7 % of the settled one once a cycle.
Where ``D > UNLOAD_RATIO`` the chain's wave lag ``K`` (:func:`wave_lag`: the transverse
wavelengths along the settled line at the fastest significant period times the square of the
coarsest link's share of its local wavelength) may be at most :data:`MAX_WAVE_LAG` = 0.12: every
measured mesh off by more than 20 % is then refused (79 of 380; 8 had passed), and those that pass
and are unloaded are within 11 %. Set on the first study's cases and five long-line ones, tested
on eleven held out (docs/simulator.md, "Long light lines": how, and what is not covered: a
recorded motion gets the first two clauses only). It changes no count of the first study's cases;
800 m of the wire now needs 209 links, 1500 m 487 (of the 498 its length takes).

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
from dataclasses import dataclass

import numpy as np

#: A motion component is significant when its tow-point acceleration amplitude is at least this
#: fraction of the largest component's (the rule of ``sim.step_period``'s refusal).
SIGNIFICANT_ACCEL = 0.05
#: Largest relative tension step between adjacent links of the settled line,
#: ``|T_i - T_{i+1}| / min(T_i, T_{i+1})``, for a moving tow point (the study in the module
#: docstring: every measured mesh off by more than 20 % was above it, 137 of the 141 at or below
#: it within 10 %, the worst -15 % and +17 %).
MAX_LOAD_FRACTION = 0.10
#: Largest angle (deg) between adjacent links of the settled line, for a moving tow point: a
#: bend of the line must be spread over several links (added after the threshold above missed a
#: rope bent sharply at its body; docs/simulator.md, "Mesh convergence of the dynamics").
MAX_BEND_DEG = 25.0
#: The ship motion *unloads* the line when the tow point's largest acceleration along the first
#: link, times the mass it moves along the line (line and body, ``TowModel.line_inertia``), is more
#: than this times the settled top tension (:func:`unload_ratio`): then the dynamic tension falls
#: to near nothing once a cycle (800 m of the preliminary wire under Table 2 motion, ratio 1.67:
#: down to 1 % of the settled tension and up to 17 times it) and the static criterion above does
#: not hold (docs/simulator.md, "Long light lines").
UNLOAD_RATIO = 1.0
#: Largest wave lag ``K = waves x coarse^2`` (:func:`wave_lag`) of a line the motion unloads. Set
#: on the study's threshold cases: first at 0.2 (the least ``K`` of a mesh off by more than 20 %
#: was 0.205), but the count that names sits on an erratic edge (250 m of the wire at 33 links,
#: ``K`` 0.193: +25 %), so 1.6 times below it; every unloaded mesh at or below it in the study is
#: within 11 % (docs/simulator.md, "Long light lines": which cases were held out).
MAX_WAVE_LAG = 0.12
#: Link counts tried at most, each way, for the smallest that passes (each one static solve).
PASS_TRIES = 8


@dataclass(frozen=True)
class MotionLoad:
    """What a generated ship motion asks of the line, for :data:`UNLOAD_RATIO`'s clause:
    ``frequency`` (Hz) its fastest significant component (:func:`fastest_significant_hz`),
    ``accel`` (K, 3) m/s^2 the tow point's accelerations over the checked track, ``mass`` (kg)
    what it moves along the line (line and body with its added mass along the chord) and
    ``normal_mass`` (kg/m) the line's mass plus normal added mass per length."""

    frequency: float
    accel: np.ndarray
    mass: float
    normal_mass: float


def unload_ratio(nodes: np.ndarray, tensions: np.ndarray, load: MotionLoad) -> float:
    """``D = mass x max_k |a_k . e_0| / T_0`` (dimensionless): the largest force (N) the tow
    point's accelerations ``load.accel`` (m/s^2) along the first link's unit vector ``e_0`` (of
    the settled ``nodes`` (N+1, 3) m) need to move ``load.mass`` (kg) along the line, against
    the first link's settled tension ``T_0`` (N). Above :data:`UNLOAD_RATIO` the motion can
    take the whole tension off the line once a cycle."""
    x = np.asarray(nodes, dtype=float)
    e = x[1] - x[0]
    e = e / float(np.linalg.norm(e))
    along = float(np.max(np.abs(np.asarray(load.accel, dtype=float) @ e)))
    top = float(tensions[0])
    return math.inf if top <= 0.0 else load.mass * along / top


def wave_lag(link_length: float, tensions: np.ndarray, normal_mass: float,
             frequency: float) -> tuple[float, float, float, int]:
    """``(K, waves, coarse, i)`` of links of ``link_length`` m with the settled tensions
    ``tensions`` (N,) N at ``frequency`` Hz: with the transverse wave speed ``c_i = sqrt(T_i /
    m_n)`` (m/s; ``m_n = normal_mass`` kg/m) each link spans ``p_i = l f / c_i`` local
    wavelengths; ``waves = sum_i p_i`` the wavelengths along the line, ``coarse = max_i p_i``
    (at link ``i``, 0 at the tow point: the lowest tension) and ``K = waves x coarse^2``.

    A chain of point masses carries a transverse wave of ``p`` wavelengths a link with a phase
    speed error of about ``(2 pi p)^2 / 24`` (``omega = 2 c / l sin(k l / 2)``), which the line
    accumulates over its ``waves`` wavelengths: ``K`` is that lag's bound by the coarsest link
    (over ``(2 pi)^3 / 24``, radians). It falls as ``1 / links^2``. (The lines are drag-damped,
    so this is the number that separated the study's meshes, not a derivation of their error.)"""
    t = np.asarray(tensions, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        per = np.where(t > 0.0, link_length * frequency
                       / np.sqrt(np.where(t > 0.0, t, 1.0) / normal_mass), np.inf)
    i = int(np.argmax(per))
    waves, coarse = float(np.sum(per)), float(per[i])
    return waves * coarse * coarse, waves, coarse, i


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


def bend_deg(nodes: np.ndarray) -> tuple[float, int]:
    """``(deg, j)``: the largest angle (deg) between adjacent links of the line through ``nodes``
    (N+1, 3) m, and the joint ``j`` (node ``j + 1``, the one between links ``j`` and ``j + 1``, 0
    at the tow point) where it is; ``(0.0, 0)`` for one link."""
    d = np.diff(np.asarray(nodes, dtype=float), axis=0)
    if d.shape[0] < 2:
        return 0.0, 0
    e = d / np.linalg.norm(d, axis=1)[:, None]
    cosines = np.clip(np.sum(e[1:] * e[:-1], axis=1), -1.0, 1.0)
    j = int(np.argmin(cosines))
    return math.degrees(math.acos(float(cosines[j]))), j


def _unloaded_lag(nodes: np.ndarray, tensions: np.ndarray, link_length: float,
                  load: MotionLoad | None) -> float | None:
    """The wave lag ``K`` (:func:`wave_lag`) of a settled line that ``load`` unloads
    (:func:`unload_ratio` above :data:`UNLOAD_RATIO`), else None (no clause)."""
    if load is None or unload_ratio(nodes, tensions, load) <= UNLOAD_RATIO:
        return None
    return wave_lag(link_length, tensions, load.normal_mass, load.frequency)[0]


def _excess(nodes: np.ndarray, tensions: np.ndarray, link_length: float,
            load: MotionLoad | None) -> float:
    """How far the settled line is beyond the criterion, as a link-length factor (each falls
    about as ``1 / links``): the largest of ``eps / MAX_LOAD_FRACTION``, ``bend /
    MAX_BEND_DEG`` and, for a line the motion unloads, ``sqrt(K / MAX_WAVE_LAG)`` (it passes at
    1 or less)."""
    lag = _unloaded_lag(nodes, tensions, link_length, load)
    return max(load_fraction(tensions)[0] / MAX_LOAD_FRACTION, bend_deg(nodes)[0] / MAX_BEND_DEG,
               0.0 if lag is None else math.sqrt(lag / MAX_WAVE_LAG))


def coarse_for_motion(links: int, link_length: float, nodes: np.ndarray, tensions: np.ndarray,
                      settled_at: Callable[[int], tuple[np.ndarray, np.ndarray] | None],
                      most: int, load: MotionLoad | None = None) -> str | None:
    """The refusal text (the ``cable.links`` value first, as ScenarioError's ``detail``) when the
    settled line of ``links`` links of ``link_length`` m (node positions ``nodes`` m, link
    tensions ``tensions`` N) steps its tension by more than :data:`MAX_LOAD_FRACTION` or turns
    by more than :data:`MAX_BEND_DEG` at a joint or, on a line that ``load`` (the generated ship
    motion; None for a recorded one: not checked) unloads (:data:`UNLOAD_RATIO`), lags its
    transverse waves by more than :data:`MAX_WAVE_LAG` (:func:`wave_lag`), else None.

    ``settled_at(n)`` gives the settled nodes and tensions of the same tow at ``n`` links (None
    when it does not settle); it is asked only for a refused mesh: from the estimate
    ``n' = ceil(n x)`` (``x`` the :func:`_excess`, which falls about as ``1 / links``), repeated
    with each tried count's own (at most :data:`PASS_TRIES` counts; an estimate above ``most``,
    the largest count the tow's other limits take, is tried at ``most``), then bisected down
    between the largest count refused and the first that passes (at most ``2 PASS_TRIES`` more),
    to one whose count below is refused.
    The text names that smallest passing count, or that none up to there passes. (Each try is
    one static solve: milliseconds for ``deep_tow``, about 0.4 s for a 350-link light hose.)"""
    eps, i = load_fraction(tensions)
    bend, j = bend_deg(nodes)
    lag = _unloaded_lag(nodes, tensions, link_length, load)
    if eps <= MAX_LOAD_FRACTION and bend <= MAX_BEND_DEG and (lag is None or lag <= MAX_WAVE_LAG):
        return None
    if eps > MAX_LOAD_FRACTION:
        what = (f"its settled tension steps by {100 * eps:.0f} % from link {i + 1} to link {i + 2} "
                f"({_newtons(float(tensions[i]))} to {_newtons(float(tensions[i + 1]))} N), more "
                f"than the {100 * MAX_LOAD_FRACTION:.0f} % within which the body's motion came out "
                "within 15 % of a fine mesh's (more, and it was off by up to 9 times: deep_tow at "
                "5 links, a 19 % step, gave 2.0 times the ellipse")
    elif bend > MAX_BEND_DEG:
        what = (f"the settled line turns {bend:.0f} deg from link {j + 1} to link {j + 2}, more than "
                f"the {MAX_BEND_DEG:.0f} deg a joint may take (a 100 m rope at 10 links, 31 deg "
                "at its body, gave 1.34 times the ellipse")
    else:
        assert load is not None and lag is not None
        _, waves, coarse, k = wave_lag(link_length, tensions, load.normal_mass, load.frequency)
        what = (f"the ship motion unloads this line (its tow point moves {load.mass:.0f} kg along "
                f"it with {unload_ratio(nodes, tensions, load):.2g} times its "
                f"{_newtons(float(tensions[0]))} N settled tension) and the chain then lags the "
                f"{1.0 / load.frequency:.3g} s transverse wave by {lag:.2f}: {waves:.3g} "
                f"wavelengths along the line x ({coarse:.3f} a link at link {k + 1})^2, more than "
                f"the {MAX_WAVE_LAG:g} within which long light lines came out within 11 % of a "
                "fine mesh (800 m of the preliminary wire at 101 links, 0.52, gave 1.77 times the "
                "ellipse")
    head = (f"{links}: links of {link_length:.4g} m are too long for the line's dynamics under the "
            f"ship motion: {what}; docs/simulator.md, 'Mesh convergence of the dynamics'; "
            "sim.mesh_check: false runs it anyway, warned)")

    length = links * link_length

    def excess_at(n: int) -> float | None:
        trial = settled_at(n)
        return None if trial is None else _excess(*trial, length / n, load)

    n = max(links + 1, math.ceil(links * _excess(nodes, tensions, link_length, load)))
    found, tried, low = None, links, links  # low: the largest count known to be refused
    for _ in range(PASS_TRIES):
        n = min(n, most)  # an estimate beyond the most is tried at the most
        if n <= tried:
            break
        x, tried = excess_at(n), n
        if x is not None and x <= 1.0:
            found = n
            break
        low = n
        # the excess falls as 1 / links: the next estimate from this count's (5 % on if unsettled)
        n = max(n + 1, math.ceil(n * (x if x is not None else 1.05)))
    if found is None and tried >= most:
        return (f"{head}; no link count up to {most}, the most this line's length takes, passes: "
                "its tension is too small there against its load (a heavier body or a shorter "
                "line raises it)")
    if found is None:
        return f"{head}; none of the link counts tried up to {tried} passes"
    for _ in range(2 * PASS_TRIES):  # an estimate can overshoot: bisect down to the count
        if found - low <= 1:        # whose one below is refused
            break
        mid = (low + found) // 2
        x = excess_at(mid)
        if x is not None and x <= 1.0:
            found = mid
        else:
            low = mid
    return f"{head}; cable.links: {found} passes"


def _newtons(value: float) -> str:
    """A tension for a message: whole newtons from 100 N, else 3 significant digits."""
    return f"{value:.0f}" if abs(value) >= 100.0 else f"{value:.3g}"
