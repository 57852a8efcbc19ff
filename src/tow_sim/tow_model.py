"""Public API of the cable and towed-body simulator (docs/architecture.md, docs/simulator.md).

Formulation (defended in full in :mod:`tow_sim.cable_dynamics`): a chain of ``cable.links``
**rigid links** with lumped node masses, universal joints with rotational stiffness and damping,
the tow point as a kinematic node moving with the sheave, and the paper's prismatic payout joint
as a time-varying first-link length with re-meshing. Rigid links, as in the paper's SimMechanics
model, remove the axial mode of a steel cable (EA ~ 2e7 N on 2 m, 2 kg elements: highest axial
frequency 2 sqrt(EA/(l m)) ~ 5e3 rad/s, explicit steps < 0.4 ms; MoorDyn runs such a line at
0.2 ms); the constraint tensions are solved implicitly each step by RATTLE (a tridiagonal Newton
solve), leaving only the mild transverse/drag limits (~50 ms for the preliminary case).

Frames and units: seakeeping frame (x forward, y port, z up, origin at the ship's mean CG), SI.
The water flows at ``-x`` with ``flow.speed``; the still waterline is
``z_w = sheave.offset[2] - sheave.height_above_waterline``.

Usage::

    model = TowModel.from_params(scenario.all_params())
    steady = model.settle()                       # SteadyTow(trail_m, depth_m, ...)
    model.step(t_end, sheave_position, sheave_velocity, payout, payout_rate)
    model.body_position, model.top_angle, model.top_tension, model.node_positions

``sheave_position`` is the **absolute** tow-point position in seakeeping at ``t_end``
(``sheave.offset + displacement``; nominal = ``sheave.offset``). Within the step the tow point
follows the cubic Hermite from its previous position and velocity to the target, with the step's
difference quotient as the end velocity (C1: no velocity jump at step boundaries, whose impulses
whipped the light top nodes of fine meshes); ``sheave_velocity`` is recorded only. ``payout``
(m, + = more cable out, relative to nominal) follows the same kind of cubic.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, replace
from typing import Any

import numba
import numpy as np

from tow_common.health import Health, Level
from tow_common.sheave_kinematics import sheave_displacements
from tow_sim import hydrodynamics as hd
from tow_sim.build_up import build_up_factor
from tow_sim.cable_dynamics import (
    NEWTON_FAILED,
    NOT_FINITE,
    OK,
    REMESH,
    RUNAWAY,
    compute_forces,
    integrate,
    stability_limit,
)
from tow_sim.errors import SimError
from tow_sim.flow import SpeedSchedule, Turbulence, profile_arrays
from tow_sim.mesh_dynamics import (
    SIGNIFICANT_ACCEL,  # noqa: F401 (its home was here; the step-period docstring names it)
    MotionLoad,
    coarse_for_motion,
    fastest_significant_hz,
)
from tow_sim.static_tow import StaticSolveError, solve_static
from tow_sim.tow_config import TowConfig

SPLIT_AT = 1.6  # first link split when longer than this many nominal link lengths
MAX_OCEAN_DEPTH = 11000.0  # m, deeper than the deepest sounding (Challenger Deep, ~10 935 m)
MERGE_AT = 0.35  # first link merged with the next when shorter than this
TAUT_CHECK_S = 60.0  # s of generated ship motion checked by TowModel.slack_under_motion
TAUT_CHECK_DT = 0.01  # s, its sampling (the sim step)
MAX_SUBSTEPS = 200_000  # integrator steps per step() call before the input is refused
RESTORE_RATE = 0.05  # m/s at which length lost to a merge's chord is paid back into link 0

_STATUS_TEXT = {
    NEWTON_FAILED: "constraint (tension) solve did not converge",
    NOT_FINITE: "non-finite node position or velocity",
    RUNAWAY: "node speed above 500 m/s",
}


class SimulationBlowUp(SimError):  # noqa: N818 (name fixed by docs/architecture.md)
    """The integration failed; ``t`` (s) is when, ``detail`` says what and the state."""

    def __init__(self, t: float, detail: str):
        super().__init__(f"simulation blew up at t={t:.6f} s: {detail}")
        self.t = t
        self.detail = detail


@dataclass(frozen=True)
class SteadyTow:
    """The settled tow (docs/design.md ``steady`` keys): horizontal sheave-to-body distance (m),
    body depth below still water (m), tow-line angle at the sheave below horizontal (deg),
    tension there (N)."""

    trail_m: float
    depth_m: float
    top_angle_deg: float
    top_tension_n: float

    def as_dict(self) -> dict[str, float]:
        return asdict(self)


def _pack_parameters(cfg: TowConfig) -> np.ndarray:
    """The flat parameter vector the compiled kernels read (indices in hydrodynamics)."""
    par = np.zeros(hd.NPAR)
    par[hd.RHO] = cfg.water_density
    par[hd.GRAV] = cfg.gravity
    par[hd.ZW] = cfg.waterline_z
    par[hd.MU] = cfg.mass_per_length
    par[hd.AREA] = cfg.area
    par[hd.DIAM] = cfg.diameter
    par[hd.CDN] = cfg.cd_normal
    par[hd.CDT] = cfg.cd_tangential
    par[hd.CA] = cfg.added_mass
    par[hd.KJ] = cfg.joint_stiffness
    par[hd.CJ] = cfg.joint_damping
    par[hd.PER_AXIS] = 1.0 if cfg.drag_model == "per_axis" else 0.0
    par[hd.BODY_M] = cfg.body_mass
    par[hd.BODY_V] = cfg.body_volume
    par[hd.BODY_D] = cfg.body_diameter
    sphere = cfg.body_shape == "sphere"
    par[hd.BODY_SPHERE] = 1.0 if sphere else 0.0
    par[hd.BODY_CDA] = cfg.body_cd * cfg.body_drag_area
    par[hd.BODY_CDX] = 0.0 if sphere else cfg.body_cd_cross * cfg.body_length * cfg.body_diameter
    rho_v = cfg.water_density * cfg.body_volume
    par[hd.BODY_CA_AX] = cfg.body_added_mass * rho_v
    par[hd.BODY_CA_CR] = (cfg.body_added_mass if sphere else cfg.body_added_mass_cross) * rho_v
    if sphere and cfg.buffeting:
        par[hd.BUFF_AMP] = cfg.buffeting_amplitude * cfg.body_drag_area
        par[hd.BUFF_OMEGA] = 2.0 * math.pi * cfg.buffeting_strouhal * cfg.flow_speed / (
            cfg.body_diameter
        )
        par[hd.BUFF_LAT] = cfg.buffeting_lateral_ratio
        par[hd.BUFF_PHASE] = 2.0 * math.pi * np.random.default_rng(cfg.seed + 1).random()
    par[hd.SPEED] = cfg.flow_speed
    return par


def _hermite_floats(
    p0: list[float], p1: list[float], m0: list[float], m1: list[float]
) -> tuple[list[float], list[float], list[float], list[float]]:
    """Monomial coefficients, rows ``c0..c3`` (plain floats, one per component), of the cubic with
    ``c(0) = p0``, ``c(1) = p1``, ``c'(0) = m0``, ``c'(1) = m1`` (``m`` = velocity x span):
    ``p(u) = c0 + c1 u + c2 u^2 + c3 u^3``, i.e. ``c2 = 3 (p1 - p0) - 2 m0 - m1``,
    ``c3 = 2 (p0 - p1) + m0 + m1``. Each element is the same IEEE operations, in the same order,
    as the elementwise numpy expressions it replaced, so the coefficients are bit for bit theirs.
    The step runs it compiled, unrolled for its 3-vector and scalar (:func:`_input_cubics`); this
    general form is what that is tested against."""
    c2, c3 = [], []
    for a, b, u, w in zip(p0, p1, m0, m1, strict=True):
        d = b - a
        c2.append(3.0 * d - 2.0 * u - w)
        c3.append(-2.0 * d + u + w)
    return list(p0), list(m0), c2, c3


def _three_floats(value: Any) -> tuple[float, float, float]:
    """``float`` of each of the three components of ``value`` (m or m/s). A float64 3-vector, the
    usual argument, converts in one ``tolist`` call: the same floats as ``float`` of each element.
    Anything else goes element by element (and raises as unpacking or ``float`` does)."""
    if type(value) is np.ndarray and value.dtype == np.float64 and value.shape == (3,):
        x, y, z = value.tolist()
        return x, y, z
    x, y, z = value
    return float(x), float(y), float(z)


def _peak_from_rows(c2: list[float], c3: list[float], span: float) -> float:
    """Largest ``|d^2 p/dt^2|`` of the cubic over the step (linear in u: at an end), m/s^2:
    ``2 c2 / span^2`` at the start, ``(2 c2 + 6 c3) / span^2`` at the end (rows as plain floats)."""
    # (sums of lists, not of generators: the same terms added in the same order, cheaper)
    a0 = math.sqrt(sum([x * x for x in c2]))
    a1 = math.sqrt(sum([(2.0 * x + 6.0 * y) ** 2 for x, y in zip(c2, c3, strict=True)]))
    return max(2.0 * a0, a1) / (span * span)


#: The exponent of the squares in the end-of-step norms, handed to :func:`_step_plan` as an
#: argument. Python's ``x ** 2`` (in :func:`_peak_from_rows`, the form the plan stands for) is C
#: ``pow(x, 2.0)``, which glibc does not always round as ``x * x`` (about one random double in
#: 1200 differs in the last bit); compiled with a constant exponent, LLVM rewrites ``pow(x, 2.0)``
#: as ``x * x``, so the kernel takes the exponent at run time and calls the very ``pow`` Python
#: calls (tests/sim/test_sim_float_paths.py checks it on the doubles where the two differ).
_SQUARE = 2.0


@numba.njit(cache=True, error_model="numpy")
def _square(x: float, two: float) -> float:
    """``x ** two``, with ``two`` the run-time :data:`_SQUARE`: libm's ``pow(x, 2.0)``, Python's
    ``x ** 2`` of a float."""
    return x**two


@numba.njit(cache=True, error_model="numpy")
def _overflows(v: float, square: float) -> bool:
    """True when Python's ``v ** 2`` raises OverflowError: ``v`` finite, its square inf."""
    return square == math.inf and abs(v) != math.inf


@numba.njit(cache=True, error_model="numpy")
def _input_cubics(
    s0: np.ndarray, r0: np.ndarray, px: float, py: float, pz: float, span: float, delta: float,
    rate0: float, restore: float, two: float, S: np.ndarray, Q: np.ndarray, p1: np.ndarray,
    rate1: np.ndarray,
) -> float:
    """The step's input cubics (module docstring), written into ``S``, ``Q``, ``p1`` and
    ``rate1`` (none of them ``s0`` or ``r0``); returns ``accel``.

    ``S`` (4, 3) the tow point's rows ``c0..c3`` (m) from its start ``s0`` and rate ``r0`` (m/s)
    to the target ``p1 = (px, py, pz)`` (m) with the end rate ``rate1 = (p1 - s0) / span``
    (m/s); ``Q`` (4,) the payout's rows relative to its start, for a payout moving by ``delta``
    (m) from rate ``rate0`` (m/s) to ``delta / span``, with the merge's pay-back ``restore`` (m)
    added to ``c1``; ``accel`` the sum of the two peak accelerations (m/s^2).

    Bit for bit what the step computed on plain Python floats: ``_hermite_floats`` and
    ``_peak_from_rows`` (the elementwise numpy expressions before them), each element the same
    IEEE operations in the same order (no fast-math: LLVM neither reassociates nor fuses a
    multiply and an add into an FMA); Python's ``sum`` of a list of floats (3.11) is ``0 + x0 +
    x1 + ...`` from the left, so the norms are sums started at ``0.0``; ``max(a, b)`` is ``b if b
    > a else a``; the squares of the end norms go through ``pow(x, two)`` (:data:`_SQUARE`).
    One compiled call instead of the Python arithmetic and four small arrays (it runs every
    lockstep step); the arrays are the caller's (a compiled function's new arrays cost more to
    hand back than the arithmetic). -1.0 (never an acceleration) where Python's ``**`` raised
    OverflowError (a finite value whose square overflows: a tow point some 1e153 m away); the
    step raises it then."""
    p1[0] = px
    p1[1] = py
    p1[2] = pz
    start = 0.0
    end = 0.0
    for k in range(3):
        a = s0[k]
        b = p1[k]
        q = (b - a) / span  # the end rate
        u = span * r0[k]  # m0 = start velocity x span
        w = span * q  # m1 = end velocity x span
        d = b - a
        e = 3.0 * d - 2.0 * u - w
        f = -2.0 * d + u + w
        start += e * e
        g = 2.0 * e + 6.0 * f
        square = _square(g, two)
        if _overflows(g, square):
            return -1.0  # (Python's ** raised OverflowError here)
        end += square
        S[0, k] = a
        S[1, k] = u
        S[2, k] = e
        S[3, k] = f
        rate1[k] = q
    first = 2.0 * math.sqrt(start)
    last = math.sqrt(end)
    peak_s = (last if last > first else first) / (span * span)
    # the payout, relative to its start (delta - 0.0 is delta for every float: left out)
    u = span * rate0
    w = span * (delta / span)
    c2 = 3.0 * delta - 2.0 * u - w
    c3 = -2.0 * delta + u + w
    first = 2.0 * math.sqrt(0.0 + c2 * c2)
    g = 2.0 * c2 + 6.0 * c3
    square = _square(g, two)
    if _overflows(g, square):
        return -1.0
    last = math.sqrt(0.0 + square)
    peak_q = (last if last > first else first) / (span * span)
    Q[0] = 0.0
    Q[1] = u + restore  # c1 plus the merge's pay-back, linear (at most RESTORE_RATE)
    Q[2] = c2
    Q[3] = c3
    return peak_s + peak_q


#: Most elements :func:`_pairwise_block` sums itself (numpy's PW_BLOCKSIZE).
_PW_BLOCK = 128


@numba.njit(cache=True, error_model="numpy")
def _pairwise_block(a: np.ndarray, lo: int, n: int) -> float:
    """numpy's pairwise sum of ``a[lo:lo + n]`` for ``n <= 128`` (float64), the loop
    ``np.add.reduce`` runs on a contiguous array (numpy/_core/src/umath/loops_utils.h.src): a
    plain sum from 0.0 below 8 elements, else eight running sums, added as a tree, then the
    remainder one by one."""
    if n < 8:
        res = 0.0
        for i in range(n):
            res += a[lo + i]
        return res
    r0, r1, r2, r3 = a[lo], a[lo + 1], a[lo + 2], a[lo + 3]
    r4, r5, r6, r7 = a[lo + 4], a[lo + 5], a[lo + 6], a[lo + 7]
    i = 8
    while i < n - (n % 8):
        j = lo + i
        r0 += a[j]
        r1 += a[j + 1]
        r2 += a[j + 2]
        r3 += a[j + 3]
        r4 += a[j + 4]
        r5 += a[j + 5]
        r6 += a[j + 6]
        r7 += a[j + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[lo + i]
        i += 1
    return res


@numba.njit(cache=True, error_model="numpy")
def _array_sum(a: np.ndarray) -> float:
    """``float(a.sum())`` of a float64 vector, bit for bit: numpy starts the reduction from 0.0
    (so ``-0.0`` sums to ``0.0``) and adds the pairwise sum, which above 128 elements is the sum
    of its two halves (the first a multiple of 8 long), each summed the same way. The halving
    runs on an explicit stack, not by recursion (a recursive function loaded from numba's cache
    crashed the process)."""
    n = a.shape[0]
    if n <= _PW_BLOCK:
        return 0.0 + _pairwise_block(a, 0, n)
    # post-order walk of the halving tree: frames (start, length, children pushed), partial sums
    los = np.empty(130, np.int64)
    lens = np.empty(130, np.int64)
    done = np.empty(130, np.int64)
    sums = np.empty(130)
    top = 0
    los[0], lens[0], done[0] = 0, n, 0
    count = 0
    while top >= 0:
        lo, m = los[top], lens[top]
        if m <= _PW_BLOCK:
            sums[count] = _pairwise_block(a, lo, m)
            count += 1
            top -= 1
            continue
        half = m // 2
        half -= half % 8
        if done[top] == 0:  # the first half
            done[top] = 1
            top += 1
            los[top], lens[top], done[top] = lo, half, 0
        elif done[top] == 1:  # then the second
            done[top] = 2
            top += 1
            los[top], lens[top], done[top] = lo + half, m - half, 0
        else:  # both summed: first + second
            count -= 1
            sums[count - 1] = sums[count - 1] + sums[count]
            top -= 1
    return 0.0 + sums[0]


@numba.njit(cache=True, error_model="numpy")
def _stability_under(
    L: np.ndarray, tension: np.ndarray, steady: np.ndarray, v: np.ndarray, par: np.ndarray,
    speed: float, mu: float, accel: float,
) -> float:
    """:meth:`TowModel.stability_step`'s limit (s) for the tow point and payout accelerating at
    ``accel`` m/s^2 (``speed`` the flow speed bound m/s, ``mu`` the cable's kg/m): with
    ``accel > 0`` the reference tensions are ``np.maximum(np.abs(tension), np.abs(steady)) +
    mass * accel`` (N), ``mass = mu * L.sum() + m_body + max(m_a,ax, m_a,cr)`` (kg), else the
    settled ``steady``; then ``stability_limit``. The same IEEE operations in the same order as
    those numpy expressions (``_array_sum`` is numpy's pairwise sum; the maximum of two
    non-negative values is either one, NaN the one numpy gives), in one compiled call."""
    if not accel > 0.0:
        return stability_limit(L, tension, steady, v, par, speed)
    ax = par[hd.BODY_CA_AX]
    cr = par[hd.BODY_CA_CR]
    mass = mu * _array_sum(L) + par[hd.BODY_M] + (cr if cr > ax else ax)
    extra = mass * accel
    n = tension.shape[0]
    ref = np.empty(n)
    for i in range(n):
        a = abs(tension[i])
        b = abs(steady[i])
        ref[i] = (a if (a >= b or a != a) else b) + extra
    return stability_limit(L, tension, ref, v, par, speed)


@numba.njit(cache=True, error_model="numpy")
def _step_plan(
    s0: np.ndarray, r0: np.ndarray, px: float, py: float, pz: float, span: float, delta: float,
    rate0: float, restore: float, two: float, S: np.ndarray, Q: np.ndarray, p1: np.ndarray,
    rate1: np.ndarray, L: np.ndarray, tension: np.ndarray, steady: np.ndarray, v: np.ndarray,
    par: np.ndarray, speed: float, mu: float,
) -> tuple[float, float]:
    """:func:`_input_cubics` (into ``S``, ``Q``, ``p1``, ``rate1``) and :func:`_stability_under`
    at its ``accel`` in one call: ``(accel, limit)`` (what :meth:`TowModel.step` needs before
    integrating)."""
    accel = _input_cubics(s0, r0, px, py, pz, span, delta, rate0, restore, two, S, Q, p1, rate1)
    limit = _stability_under(L, tension, steady, v, par, speed, mu, accel)
    return accel, limit


#: The last static solution in this process: (its inputs' shapes and bytes, node positions,
#: tensions); see :func:`_static_solution`.
_last_static: tuple[tuple[Any, ...], np.ndarray, np.ndarray] | None = None


def _static_solution(sheave: np.ndarray, L: np.ndarray, par: np.ndarray, prof_d: np.ndarray,
                     prof_f: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray]:
    """``solve_static(sheave, L, par, prof_d, prof_f)`` (copies; SimulationBlowUp at ``t`` if it
    fails), the last solution in this process reused for the same input bytes.

    ``solve_static`` is a pure function of these arrays, so the kept solution of the same bytes
    is bit for bit the one a new solve gives: SimLoop settles the model ``__init__`` has just
    settled, and every cell of a sweep with the same tow (the methods at one set of keys, a
    warm worker running the same cell again) settles the same line. Kept process-wide like
    ``sheave_kinematics``' rotation memo (one tuple, read once: each is consistent)."""
    global _last_static
    arrays = (sheave, L, par, prof_d, prof_f)
    key = tuple((a.dtype.str, a.shape, a.tobytes()) for a in arrays)
    last = _last_static
    if last is not None and last[0] == key:
        return last[1].copy(), last[2].copy()
    try:
        x, T = solve_static(*arrays)
    except StaticSolveError as exc:
        raise SimulationBlowUp(t, f"static solver: {exc}") from exc
    _last_static = (key, x.copy(), T.copy())
    return x, T


#: Lockstep steps per period of the tow point's fastest significant motion component at least
#: (:func:`_check_step_period`).
STEPS_PER_PERIOD = 35


def _check_step_period(p: Mapping[str, Any], motion: Any, offset: np.ndarray) -> None:
    """Refuse a ``sim.step_period`` too coarse for the generated ship motion (ScenarioError).

    The model gets the tow point once per lockstep step and follows a C1 cubic between (its end
    velocity the step's difference quotient), so a step that is a sizeable part of the motion's
    period distorts the tow point's acceleration and with it the body's motion. Measured on
    ``preliminary`` (``none``, 30 s), the ellipse area against 0.01 s: 0.3 % at 0.025 s,
    1.4 % at 0.03, 3.6 % at 0.04, 36 % at 0.1, 145 % at 0.2, 760 % at 0.5, and at 1 s the
    0.7 Hz heave is aliased (-44 %); ``deep_tow`` (Tp 9 s): 0.6 % at 0.1 s, 7 % at 0.2 s. The
    fastest significant component is the highest frequency ``f_max`` whose tow-point acceleration
    amplitude ``omega^2 (|c_surge| + |c_sway| + |c_heave| + r (|c_roll| + |c_pitch| + |c_yaw|))``
    (``r = |sheave.offset|`` m, the lever arm of the rotations) is at least ``SIGNIFICANT_ACCEL``
    of the largest (:func:`tow_sim.mesh_dynamics.fastest_significant_hz`); the step must be at
    most ``1 / (STEPS_PER_PERIOD f_max)`` s (``preliminary``:
    0.7 Hz, 0.0408 s; ``deep_tow``: 0.25 Hz, 0.114 s; the default 0.01 s takes up to 2.86 Hz)."""
    from tow_common.scenario import ScenarioError, get_float

    if motion.omega.size == 0:
        return
    step = get_float(p, "sim.step_period", 0.01, positive=True, high=1.0)
    f_max = fastest_significant_hz(motion.omega, motion.coeff, float(np.linalg.norm(offset)))
    if f_max is None:
        return
    most = 1.0 / (STEPS_PER_PERIOD * f_max)
    if step > most:
        raise ScenarioError(
            f"{step:g} s samples the tow point's {f_max:.3g} Hz motion {1.0 / (step * f_max):.3g} "
            f"times a period: the tow point, followed as a cubic between steps, would move the "
            f"body wrongly (preliminary: ellipse +36 % at 0.1 s); at most {most:.3g} s "
            f"({STEPS_PER_PERIOD} steps a period) keeps it within a few per cent",
            key="sim.step_period",
        )


#: The last tow-point track of :func:`_check_track`: (its inputs, the track).
_last_track: tuple[tuple[Any, ...], np.ndarray] | None = None


def _check_track(motion: Any, offset: np.ndarray, build_up: float) -> np.ndarray:
    """The tow-point displacements (K, 3) m that :meth:`TowModel.slack_under_motion` checks:
    ``motion`` (a ``ShipMotion``) sampled every ``TAUT_CHECK_DT`` s over ``TAUT_CHECK_S`` s at the
    sheave ``offset``, faded in over ``build_up`` s as the sim applies it (tow_sim.build_up).

    A pure function of the motion's harmonics (``kind``, ``omega``, ``coeff``: all a
    ``ShipMotion`` is), the offset and ``build_up``, so the last track is reused, bit for bit, for
    the same inputs (every cell of a sweep with the same motion); the caller never changes it."""
    global _last_track
    key = (motion.kind, motion.omega.dtype.str, motion.omega.tobytes(), motion.coeff.dtype.str,
           motion.coeff.shape, motion.coeff.tobytes(), offset.tobytes(), float(build_up))
    last = _last_track
    if last is not None and last[0] == key:
        return last[1]
    times = np.arange(0.0, TAUT_CHECK_S + 0.5 * TAUT_CHECK_DT, TAUT_CHECK_DT)
    traj = motion.trajectory(times)
    disp = sheave_displacements(traj.position, traj.attitude, offset)
    if build_up > 0.0:  # the motion as the sim applies it (tow_sim.build_up)
        r = np.array([build_up_factor(float(t), build_up)[0] for t in times])
        disp = disp[0] + r[:, None] * (disp - disp[0])
    disp.flags.writeable = False  # (kept: nobody may change it)
    _last_track = (key, disp)
    return disp


@dataclass(frozen=True)
class Slack:
    """Why a tow point motion would slacken the line (:meth:`TowModel.slack_under_motion`):
    ``text`` the one-line cause, ``jolt`` True when the worst moment is the start from rest,
    ``hint`` the way out appended to :attr:`message`."""

    text: str
    jolt: bool
    hint: str = ""

    @property
    def message(self) -> str:
        return self.text + self.hint


#: Build-up times (s) :func:`_build_up_hint` tries, shortest first: up to half the checked track.
BUILD_UP_TRIALS = (2.0, 5.0, 10.0, 20.0, 30.0)


def _build_up_hint(model: TowModel, motion: Any, offset: np.ndarray, build_up: float) -> str:
    """The way out of a start jolt (``"; ..."``): the shortest :data:`BUILD_UP_TRIALS` fade-in
    (``sim.build_up_time``, tow_sim.build_up) under which the line stays taut over the checked
    track, or, if none does, that fading in does not help (the motion itself is too violent)."""
    for trial in BUILD_UP_TRIALS:
        if trial > build_up and model.slack_under_motion(
                _check_track(motion, offset, trial), TAUT_CHECK_DT) is None:
            return (f"; fade the motion in, as offshore codes start: -p sim.build_up_time:={trial:g} "
                    "(s) keeps the line taut (the analysis then settles past it)")
    return (f"; fading the motion in (sim.build_up_time up to {BUILD_UP_TRIALS[-1]:g} s) does not "
            "keep it taut: the motion is too violent for this tow (a heavier body, a longer "
            "line or a smaller sea)")


def _top_tension(top: list[float], second: list[float], load: list[float], mean: float) -> float:
    """:attr:`TowModel.top_tension` (N) from node 0 and node 1 (m), the loads on node 0 (N) and
    the first link's mean tension (N)."""
    # component by component on plain floats: the same operations, in the same order, as a
    # loop over the three (and the same sum() of the three squares), without its iterators
    (ax, ay, az), (bx, by, bz) = top, second
    fx, fy, fz = load
    dx, dy, dz = bx - ax, by - ay, bz - az
    k = mean / math.sqrt(dx ** 2 + dy ** 2 + dz ** 2)
    return math.sqrt(sum([(k * dx + fx) ** 2, (k * dy + fy) ** 2, (k * dz + fz) ** 2]))


@numba.njit(cache=True, error_model="numpy")
def _top_tension_compiled(x: np.ndarray, F: np.ndarray, mean: float, two: float) -> float:
    """:func:`_top_tension` of nodes ``x[0]``, ``x[1]`` (m), loads ``F[0]`` (N) and the mean
    tension (N), compiled: the same IEEE operations in the same order (the squares through
    libm's ``pow`` with the run-time exponent ``two``, :data:`_SQUARE`; ``sum`` of the list
    from 0.0). NaN where Python raises (coincident nodes: ZeroDivisionError; a finite value
    whose square overflows: OverflowError); a caller goes to :func:`_top_tension` for any
    result that is not finite, which then raises or gives the very same value."""
    ax, ay, az = x[0, 0], x[0, 1], x[0, 2]
    dx, dy, dz = x[1, 0] - ax, x[1, 1] - ay, x[1, 2] - az
    sx, sy, sz = _square(dx, two), _square(dy, two), _square(dz, two)
    if _overflows(dx, sx) or _overflows(dy, sy) or _overflows(dz, sz):
        return math.nan
    root = math.sqrt(sx + sy + sz)
    if root == 0.0:
        return math.nan
    k = mean / root
    ex, ey, ez = k * dx + F[0, 0], k * dy + F[0, 1], k * dz + F[0, 2]
    tx, ty, tz = _square(ex, two), _square(ey, two), _square(ez, two)
    if _overflows(ex, tx) or _overflows(ey, ty) or _overflows(ez, tz):
        return math.nan
    return math.sqrt(0.0 + tx + ty + tz)


class TowModel:
    """Lumped-mass cable from the sheave to the towed body; see the module docstring."""

    def __init__(self, cfg: TowConfig):
        self.cfg = cfg
        #: The mesh refusal's line when ``sim.mesh_check: false`` let the tow run (from_params)
        self.mesh_warning: str | None = None
        self._par = _pack_parameters(cfg)
        self._prof_d, self._prof_f = profile_arrays(cfg)
        self._turb = Turbulence.from_config(cfg)
        self._speed = SpeedSchedule.from_config(cfg)  # flow.speed_change (tow_sim.flow)
        self._l_nom = cfg.link_length
        n = cfg.links
        self._L = np.full(n, self._l_nom)
        self._l0_base = self._l_nom  # L_0 = l0_base + payout - pending restore
        self._pending = 0.0
        self._payout = 0.0
        self._payout_rate = 0.0
        self._sheave = np.array(cfg.sheave_offset, dtype=float)
        self._sheave_rate = np.zeros(3)  # tow-point velocity at the end of the last step, m/s
        self._payout_rate_dq = 0.0  # payout rate at the end of the last step, m/s
        self._t = 0.0
        self._x = np.zeros((n + 1, 3))
        self._v = np.zeros((n + 1, 3))
        self._F = np.zeros((n + 1, 3))
        self._Minv = np.zeros((n + 1, 3, 3))
        self._lam = np.zeros(n)
        self._tension = np.zeros(n)
        self._steady: SteadyTow | None = None
        self._zeros: dict[int, np.ndarray] = {}  # _zero_noise's
        self._S = np.empty((4, 3))  # the step's tow point cubic, m (_step_plan writes it)
        self._Q = np.empty(4)  # the step's payout cubic, m
        self._steady_tension = np.zeros(n)
        self._top_mean = 0.0  # first-link tension averaged over the last step, N
        try:
            self.settle()
        except SimulationBlowUp as exc:
            raise self._unsettled(exc) from exc
        self._check_submerged()

    def _unsettled(self, exc: SimulationBlowUp) -> Exception:
        """The error for a tow whose static shape does not converge at ``cable.links``.

        The discrete shape can fold where a long link crosses the waterline: its share of the
        line's weight grows as it climbs out of the water (``w_air = rho_c A g`` above,
        ``(rho_c - rho_w) A g`` below, N/m), so the link direction that balances a node's loads
        jumps with the body depth and the shot tow point skips the sheave's height (a 200 m,
        7 cm hose of 1040 kg/m^3 to a sheave 8 m above the water: 10 m links miss it by 0.9 m,
        30 settle). A real line's shape is continuous; finer links resolve the crossing. So the
        finer link counts 1.5x, 2x, 3x, 4x, 6x, 8x (within ``MAX_LINKS`` and the shortest link)
        are tried and the first that settles is named: a ``ScenarioError`` on ``cable.links``.
        If none settles the solver's error is returned as it is."""
        from tow_common.scenario import ScenarioError
        from tow_sim.tow_config import MAX_LINKS, MIN_LINK_FRACTION

        cfg = self.cfg
        reach = cfg.length + max(abs(c) for c in cfg.sheave_offset)
        tried: list[int] = []
        for factor in (1.5, 2.0, 3.0, 4.0, 6.0, 8.0):
            n = math.ceil(factor * cfg.links)
            if n > MAX_LINKS or cfg.length / n < MIN_LINK_FRACTION * reach:
                break
            trial = replace(cfg, links=n)
            try:
                solve_static(self._sheave.copy(), np.full(n, trial.link_length),
                             _pack_parameters(trial), self._prof_d.copy(), self._prof_f.copy())
            except StaticSolveError:
                tried.append(n)
                continue
            also = f" ({', '.join(map(str, tried))} do not)" if tried else ""
            return ScenarioError(
                f"{cfg.links}: the static solver finds no steady towed shape with "
                f"{cfg.link_length:.3g} m links ({exc.detail.removeprefix('static solver: ')}; "
                "long links crossing the waterline can fold the discrete shape); "
                f"cable.links: {n} settles{also}",
                key="cable.links",
            )
        return exc

    def _check_submerged(self) -> None:
        """Refuse a steady tow with the body not fully under water (it would ride or float at
        the surface: submerged fraction ``f_b < 1``, depth of its centre below ``D/2``), or
        deeper than any ocean (:data:`MAX_OCEAN_DEPTH`: no seabed is modelled, so a 20 km line
        settled its body 16 km down)."""
        depth = self.cfg.waterline_z - float(self._x[-1, 2])
        if depth > MAX_OCEAN_DEPTH:
            from tow_common.scenario import ScenarioError

            raise ScenarioError(
                f"{self.cfg.length:g} m: the steady tow puts the body {depth:.4g} m deep, deeper "
                f"than any ocean ({MAX_OCEAN_DEPTH:g} m, the Challenger Deep); the model has no "
                "seabed: shorten the line", key="cable.length")
        if hd.body_submerged_fraction(float(self._x[-1, 2]), self._par) < 1.0:
            from tow_common.scenario import ScenarioError

            raise ScenarioError(
                f"{self.cfg.body_mass:g} kg: the steady tow puts the body's centre {depth:.3g} m "
                f"below the still water (wet weight {self.cfg.body_wet_weight:.3g} N), less "
                f"than half its {self.cfg.body_diameter:g} m diameter: it floats at the surface",
                key="body.mass",
            )

    @classmethod
    def from_params(cls, p: Mapping[str, Any]) -> TowModel:
        """Build from flat scenario keys (raises ScenarioError naming key and value). With a
        generated ship motion among the keys (``motion.type`` sinusoid or spectrum) the tow is
        first checked to stay taut under it (:meth:`slack_under_motion`)."""
        from tow_common.scenario import get_bool

        model = cls(TowConfig.from_params(p))
        strict = get_bool(p, "sim.mesh_check", True)
        build_up = model.cfg.build_up_time  # tow_sim.build_up
        if p.get("motion.type") in ("sinusoid", "spectrum"):
            from tow_sim.ship_motion import ShipMotion

            offset = np.array(model.cfg.sheave_offset, dtype=float)
            motion = ShipMotion.from_params(p)
            _check_step_period(p, motion, offset)
            track = _check_track(motion, offset, build_up)
            f_max = fastest_significant_hz(motion.omega, motion.coeff, float(np.linalg.norm(offset)))
            if f_max is not None:
                model.check_mesh_for_motion(strict=strict, load=model.motion_load(track, f_max))
            why = model.slack_under_motion(track, TAUT_CHECK_DT)
            if why is not None:
                from tow_common.scenario import ScenarioError

                if why.jolt:
                    why = replace(why, hint=_build_up_hint(model, motion, offset, build_up))
                raise ScenarioError(why.message, key="motion.type")
        elif p.get("motion.type") == "bag":  # a recorded ship motion moves the tow point
            model.check_mesh_for_motion(strict=strict)
        return model

    def motion_load(self, track: np.ndarray, frequency: float) -> MotionLoad:
        """What the ship motion asks of this line (:class:`tow_sim.mesh_dynamics.MotionLoad`):
        the tow point's accelerations (m/s^2, second differences of the checked ``track`` (K, 3)
        m sampled every ``TAUT_CHECK_DT`` s), the fastest significant ``frequency`` (Hz), the
        mass moved along the line (:attr:`line_inertia`, kg) and the line's mass plus normal
        added mass per length (kg/m)."""
        cfg = self.cfg
        accel = np.diff(np.asarray(track, dtype=float), 2, axis=0) / (TAUT_CHECK_DT * TAUT_CHECK_DT)
        return MotionLoad(frequency=float(frequency), accel=accel, mass=self.line_inertia,
                          normal_mass=cfg.mass_per_length
                          + cfg.added_mass * cfg.water_density * cfg.area)

    def check_mesh_for_motion(self, *, strict: bool = True, load: MotionLoad | None = None) -> None:
        """Refuse (ScenarioError on ``cable.links``) a settled mesh too coarse for the line's
        dynamics under a moving tow point (:func:`tow_sim.mesh_dynamics.coarse_for_motion`: a
        tension step between adjacent links above ``MAX_LOAD_FRACTION``, a joint turning
        more than ``MAX_BEND_DEG``, or, on a line the generated motion ``load`` unloads
        (``UNLOAD_RATIO``; a recorded motion passes None), a transverse wave lag above
        ``MAX_WAVE_LAG``), naming the smallest link count that passes. Reads the
        static shape and tensions of :meth:`settle` (microseconds); only a refused mesh solves
        the static shape again, at the link counts it tries. Not ``strict`` (``sim.mesh_check:
        false``): the same line is kept in :attr:`mesh_warning` and the tow runs."""
        from tow_common.scenario import ScenarioError
        from tow_sim.tow_config import MAX_LINKS, MIN_LINK_FRACTION

        cfg = self.cfg
        reach = cfg.length + max(abs(c) for c in cfg.sheave_offset)
        most = min(MAX_LINKS, math.floor(cfg.length / (MIN_LINK_FRACTION * reach)))

        def settled_at(n: int) -> tuple[np.ndarray, np.ndarray] | None:
            trial = replace(cfg, links=n)
            try:
                return solve_static(self._sheave.copy(), np.full(n, trial.link_length),
                                    _pack_parameters(trial), self._prof_d.copy(),
                                    self._prof_f.copy())
            except StaticSolveError:
                return None

        why = coarse_for_motion(cfg.links, cfg.link_length, self._x, self._steady_tension,
                                settled_at, most, load)
        if why is None:
            return
        if not strict:
            self.mesh_warning = (f"cable.links: {why} (sim.mesh_check: false: run anyway; the "
                                 "body's motion may be off by several times)")
            return
        raise ScenarioError(why, key="cable.links")

    def slack_under_motion(self, displacement: np.ndarray, dt: float) -> Slack | None:
        """Why the line cannot follow a tow point motion taut (:class:`Slack`), else None.

        ``displacement`` (K, 3) m: tow-point displacements sampled every ``dt`` s from t = 0 (the
        model starts at rest where the motion starts, :meth:`start_at`, so a motion that starts
        moving is a jolt). With ``e`` the
        unit chord from the tow point to the settled body, the line goes slack when the tow point
        accelerates toward the body (``a . e``) faster than the body can sink away from it,
        ``a_sink = T_N / (m_body + m_added,e)`` (``T_N`` the settled tension of the last link:
        the wet weight and drag that pull the body away), **and** moves toward it farther than
        the line's sag can take up (``cable out - chord``): a sagging line (the preliminary 40 m
        line, 1.7 m of sag) absorbs the approach by sagging more, a straight one cannot. A slack
        line then snaps taut; an inextensible rigid-link line answers with an unbounded impulse
        that whips its light nodes (the 3 m / 300 kg / 4 m/s line under Table 2 motion: 1.2 MN,
        40 m/s, blow-up at ~1.3 s), and this model has no slack or axial elasticity to
        represent it (docs/simulator.md, "Known limits").
        """
        d = np.asarray(displacement, dtype=float).reshape(-1, 3)
        if d.shape[0] < 3:
            return None
        chord = self._x[-1] - self._x[0]
        span = float(np.linalg.norm(chord))
        e = chord / span
        # the model starts settled at rest: the motion's first step from rest counts too
        along = np.concatenate(([d[0] @ e], d @ e))
        acc = np.diff(along, 2) / dt**2
        acc[0] = abs(acc[0])  # a jolt from rest is an impulse on a straight line either way
        accel = float(np.max(acc))
        jolt = int(np.argmax(acc)) == 0
        start = (f" (at t = 0, where the motion starts at {abs(along[2] - along[1]) / dt:.3g} m/s "
                 "along the line from a tow at rest)") if jolt else ""
        approach = 0.5 * float(np.ptp(along))
        reserve = self.cable_out - span
        mass = self._body_mass_along(e)
        pull = float(self._steady_tension[-1])
        sink = pull / mass
        if not (accel > sink and approach > reserve):
            return None
        return Slack(
            f"the tow point accelerates {'along the line' if jolt else 'toward the body'} "
            f"at up to {accel:.3g} m/s^2{start} "
            f"over {approach:.3g} m, more than the body can sink ({sink:.3g} m/s^2: {pull:.4g} N "
            f"over {mass:.4g} kg with added mass) and more than the line's sag takes up "
            f"({reserve:.3g} m): the line would go slack and snap taut, which rigid "
            "inextensible links cannot represent", jolt)

    # ---- read-outs ---------------------------------------------------------------------------
    @property
    def t(self) -> float:
        """Simulated time, s."""
        return self._t

    @property
    def body_position(self) -> np.ndarray:
        """Towed body position (3,) m, seakeeping."""
        return self._x[-1].copy()

    @property
    def body_velocity(self) -> np.ndarray:
        """Towed body velocity (3,) m/s, seakeeping."""
        return self._v[-1].copy()

    @property
    def node_positions(self) -> np.ndarray:
        """All nodes (N+1, 3) m from the tow point to the body (N changes with re-meshing)."""
        return self._x.copy()

    @property
    def node_velocities(self) -> np.ndarray:
        """All node velocities (N+1, 3) m/s."""
        return self._v.copy()

    @property
    def link_lengths(self) -> np.ndarray:
        """Current link lengths (N,) m from the sheave down."""
        return self._L.copy()

    @property
    def tensions(self) -> np.ndarray:
        """Link tensions (N,) N from the sheave down."""
        return self._tension.copy()

    @property
    def top_link_mean_tension(self) -> float:
        """The first link's tension averaged over the last step, N: its constraint impulse over
        the step divided by the step's span (the substeps' ``(T + T')/2``, plus a projection's
        impulse). Negative: the link pushed over the step (``tow_sim.slack``)."""
        return self._top_mean

    @property
    def top_tension(self) -> float:
        """Line tension at the tow point, N: the magnitude of the force the cable puts on the
        sheave, ``|T_0 t_0 + F_0|`` (first-link tension plus the loads lumped on node 0, i.e.
        half the first link's weight, buoyancy and drag). ``T_0`` is the mean over the last
        :meth:`step` (its constraint impulse / duration), so the inertia of the line and body
        under the tow point's motion is in it; it refers to mid-step."""
        top, second = self._x[:2].tolist()
        return _top_tension(top, second, self._F[0].tolist(), self._top_mean)

    @property
    def top_angle(self) -> float:
        """Tow-line angle at the sheave below horizontal, going aft, rad (x-z plane)."""
        x0, x1 = self._x[:2].tolist()
        return math.atan2(x0[2] - x1[2], x0[0] - x1[0])

    def line_angle(self, length: float) -> float:
        """Tow-line angle below horizontal, going aft (rad, x-z plane), of the chord from the tow
        point to the point ``length`` m along the line (linear within its link; the body's node
        beyond the line's end): what a line follower of that arm length reads, whatever the mesh
        and however re-meshing has cut the first link (:attr:`top_angle` is the first link's)."""
        x = self._x
        seg = np.sqrt(np.sum(np.diff(x, axis=0) ** 2, axis=1))
        ends = np.cumsum(seg)
        k = int(np.searchsorted(ends, length))  # the link that holds the point
        if k >= seg.size:
            point = x[-1]
        else:
            start = ends[k] - seg[k]
            f = (length - start) / seg[k] if seg[k] > 0.0 else 1.0
            point = x[k] + f * (x[k + 1] - x[k])
        return math.atan2(float(x[0, 2] - point[2]), float(x[0, 0] - point[0]))

    def readouts(self) -> tuple[np.ndarray, np.ndarray, float, float]:
        """``(body_position, body_velocity, top_angle, top_tension)`` (m, m/s, rad, N): the four
        properties a lockstep step publishes, in one call (the first two nodes read once): new
        arrays and the very floats the properties give."""
        x = self._x
        top, second = x[:2].tolist()
        angle = math.atan2(top[2] - second[2], top[0] - second[0])  # top_angle's
        tension = _top_tension_compiled(x, self._F, self._top_mean, _SQUARE)
        if not math.isfinite(tension):  # (as the property raises or gives it)
            tension = _top_tension(top, second, self._F[0].tolist(), self._top_mean)
        return x[-1].copy(), self._v[-1].copy(), angle, tension

    @property
    def flow_speed(self) -> float:
        """Relative water speed in use (the water flows at -x), m/s: ``flow.speed``, or the
        ``flow.speed_change`` schedule's value over the last step."""
        return float(self._par[hd.SPEED])

    @property
    def cable_out(self) -> float:
        """Cable length between the sheave and the body, m."""
        return float(self._L.sum())  # (np.sum's own reduction, without its dispatch)

    @property
    def line_inertia(self) -> float:
        """Mass that the payout moves along the line, kg: the cable out (``mass_per_length`` x
        :attr:`cable_out`) plus the body with its added mass along the sheave-to-body chord
        (``m_a,ax e_x^2 + m_a,cr (e_y^2 + e_z^2)``). The rigid links carry a payout acceleration
        ``a`` to all of it at once, so the top tension answers ``-line_inertia * a`` (a first
        estimate: the line's curvature adds normal added mass)."""
        chord = self._x[-1] - self._x[0]
        e = chord / float(np.linalg.norm(chord))
        return self.cfg.mass_per_length * self.cable_out + self._body_mass_along(e)

    def _body_mass_along(self, e: np.ndarray) -> float:
        """The body's mass with its added mass along the unit vector ``e``, kg:
        ``m_body + m_a,ax e_x^2 + m_a,cr (e_y^2 + e_z^2)`` (axial added mass along the body's +x)."""
        ca = np.array((self._par[hd.BODY_CA_AX], self._par[hd.BODY_CA_CR], self._par[hd.BODY_CA_CR]))
        return self.cfg.body_mass + float(ca @ (e * e))

    @property
    def payout(self) -> float:
        """Current payout relative to nominal, m."""
        return self._payout

    @property
    def payout_limits(self) -> tuple[float, float]:
        """Smallest and largest payout (m) the model accepts."""
        return (-(self.cfg.length - 0.5 * self._l_nom), self.cfg.spare_length)

    @property
    def steady(self) -> SteadyTow | None:
        """The last settled state (from :meth:`settle`)."""
        return self._steady

    @property
    def waterline_z(self) -> float:
        """Still waterline z in seakeeping, m."""
        return self.cfg.waterline_z

    def health(self) -> Health:
        """WARN when a link is in compression: a real cable would go slack there, the rigid
        links of this model push instead (figures: time, least tension, which link)."""
        i = int(np.argmin(self._tension))
        values = {
            "t_s": f"{self._t:.3f}",
            "min_tension_n": f"{self._tension[i]:.3f}",
            "link": str(i),
            "links": str(self._L.size),
            "top_tension_n": f"{self.top_tension:.3f}",
        }
        if self._tension[i] < 0.0:
            return Health("tow_model", Level.WARN,
                          f"link {i} in compression ({self._tension[i]:.1f} N): slack cable",
                          values)
        return Health("tow_model", Level.OK, "cable taut", values)

    # ---- set-up ------------------------------------------------------------------------------
    def settle(self) -> SteadyTow:
        """Put the cable at its static towed shape for the current sheave and payout."""
        x, T = _static_solution(self._sheave, self._L, self._par, self._prof_d, self._prof_f, self._t)
        self._x = x
        self._v = np.zeros_like(x)
        self._sheave_rate = np.zeros(3)
        self._payout_rate_dq = 0.0
        self._tension = T.copy()
        self._lam = T.copy()
        self._steady_tension = T.copy()
        self._top_mean = float(T[0])
        self._refresh_forces()
        d = x[-1] - x[0]
        self._steady = SteadyTow(
            trail_m=float(math.hypot(d[0], d[1])),
            depth_m=float(self.cfg.waterline_z - x[-1, 2]),
            top_angle_deg=math.degrees(self.top_angle),
            top_tension_n=self.top_tension,
        )
        return self._steady

    def set_node_positions(self, positions: np.ndarray, velocities: np.ndarray | None = None) -> None:
        """Replace the state (initial conditions). Link lengths are taken from ``positions``;
        node 0 must be the current tow point."""
        x = np.array(positions, dtype=float)
        if x.ndim != 2 or x.shape[1] != 3 or x.shape[0] < 2 or not np.all(np.isfinite(x)):
            raise ValueError(f"positions must be finite (N+1, 3), got shape {x.shape}")
        if np.linalg.norm(x[0] - self._sheave) > 1e-9:
            raise ValueError(f"node 0 {x[0]} is not at the tow point {self._sheave}")
        L = np.linalg.norm(np.diff(x, axis=0), axis=1)
        if np.any(L <= 0.0):
            raise ValueError("coincident nodes")
        v = np.zeros_like(x) if velocities is None else np.array(velocities, dtype=float)
        if v.shape != x.shape or not np.all(np.isfinite(v)):
            raise ValueError(f"velocities must be finite {x.shape}, got shape {v.shape}")
        self._x, self._v, self._L = x, v, L
        self._sheave_rate = v[0].copy()
        self._payout_rate_dq = 0.0
        self._top_mean = 0.0
        self._l0_base = L[0] - self._payout
        self._pending = 0.0
        n = L.shape[0]
        self._lam = np.zeros(n)
        self._tension = np.zeros(n)
        self._steady_tension = np.zeros(n)
        self._refresh_forces()

    def start_at(self, sheave_position: np.ndarray) -> None:
        """Start the settled tow where the ship motion starts (before the first step).

        The tow is settled with the tow point at its nominal position, but a ship motion seldom
        starts there: a spectrum sea, a recording or a sinusoid with a phase starts displaced.
        Stepping from the nominal position to the motion's first one is an impulse on the whole
        line in one step (a short heavy line started 0.76 m off its tow point blew up in its
        first step). So the settled shape is translated rigidly to put node 0 at
        ``sheave_position`` (m, absolute, seakeeping): the inextensible line's constraints hold
        exactly (the same link vectors), the tensions are the settled ones, and the tow starts at
        rest there, as :meth:`slack_under_motion` assumes (a motion that starts *moving* is
        still a jolt from rest: one ship pose carries no velocity). The still water does not
        move: a vertical shift changes every node's depth by the same amount. Only at t = 0
        (ValueError after a step); :class:`tow_sim.lockstep.SimLoop` calls it with each ship pose
        before its first step, for the node and ``tow batch`` alike.
        """
        p = np.asarray(sheave_position, dtype=float).reshape(3)
        if not np.all(np.isfinite(p)):
            raise ValueError(f"non-finite start: sheave {p.tolist()}")
        if self._t != 0.0:
            raise ValueError(f"start_at at t = {self._t} s: only before the first step")
        self._x = self._x + (p - self._sheave)
        self._sheave = p
        self._refresh_forces()

    def pin_body(self, position: np.ndarray) -> None:
        """Test configuration: hold the body node fixed at ``position`` (both ends pinned).

        The cable starts as a symmetric V between the pins; run :meth:`relax` to settle it
        (:meth:`settle`, the towed static solution, does not apply to a pinned body).
        """
        p = np.asarray(position, dtype=float)
        span = p - self._sheave
        s = float(np.linalg.norm(span))
        total = self.cable_out
        if not s < total:
            raise ValueError(f"pins {s:.3f} m apart need a cable longer than {total:.3f} m")
        self._par[hd.PIN_BODY] = 1.0
        e = span / s
        down = np.array([0.0, 0.0, -1.0]) - np.dot([0.0, 0.0, -1.0], e) * e
        down = down / np.linalg.norm(down) if np.linalg.norm(down) > 0 else np.array([0, 1.0, 0])
        h = math.sqrt((total / 2.0) ** 2 - (s / 2.0) ** 2)
        apex = self._sheave + 0.5 * span + h * down
        arc = np.concatenate([[0.0], np.cumsum(self._L)])
        x = np.empty((arc.size, 3))
        for j, a in enumerate(arc):
            if a <= total / 2.0:
                x[j] = self._sheave + (apex - self._sheave) * (a / (total / 2.0))
            else:
                x[j] = apex + (p - apex) * ((a - total / 2.0) / (total / 2.0))
        # the chord of a link across the apex is shorter than its rest length: use the chords
        self.set_node_positions(x)

    def relax(self, duration: float, rate: float = 1.0) -> None:
        """Integrate ``duration`` s with extra damping ``-rate m v`` (1/s) to reach rest."""
        self._par[hd.LIN_DAMP] = rate
        try:
            self.step(self._t + duration, self._sheave, np.zeros(3), self._payout, 0.0)
        finally:
            self._par[hd.LIN_DAMP] = 0.0
            self._refresh_forces()

    def mechanical_energy(self) -> float:
        """Kinetic + potential energy, J: the invariant with drag and damping off.

        ``E = sum 1/2 v_j^T M_j v_j + sum m_j g z_j - rho g A sum_i L_i int_sub (z - z_w) ds
        + sum k theta^2/2 + U_body``, with the body buoyancy potential ``U_body`` of
        :func:`tow_sim.hydrodynamics.body_submerged_fraction`.
        """
        cfg = self.cfg
        g, rho, zw = cfg.gravity, cfg.water_density, cfg.waterline_z
        x, v, L = self._x, self._v, self._L
        n = L.size
        mass = np.zeros(n + 1)
        mass[1:] += 0.5 * cfg.mass_per_length * L
        mass[:-1] += 0.5 * cfg.mass_per_length * L
        mass[-1] += cfg.body_mass
        Minv = self._Minv
        kinetic = 0.0
        for j in range(1, n + 1):
            if np.any(Minv[j]):
                kinetic += 0.5 * v[j] @ np.linalg.solve(Minv[j], v[j])
        potential = float(np.sum(mass[1:] * g * x[1:, 2]))
        for i in range(n):
            za, zb = x[i, 2], x[i + 1, 2]
            s0, s1 = hd.submerged_interval(za, zb, zw)
            if s1 > s0:
                # int_{s0}^{s1} (za + s (zb - za) - zw) ds
                integral = (za - zw) * (s1 - s0) + 0.5 * (zb - za) * (s1**2 - s0**2)
                potential -= rho * g * cfg.area * L[i] * integral
        D = cfg.body_diameter
        u0 = zw + 0.5 * D - x[-1, 2]
        if u0 > 0.0:
            depth_int = u0 * u0 / (2.0 * D) if u0 <= D else u0 - 0.5 * D
            potential += rho * cfg.body_volume * g * depth_int
        if cfg.joint_stiffness > 0.0:
            t = np.diff(x, axis=0) / L[:, None]
            c = np.clip(np.sum(t[:-1] * t[1:], axis=1), -1.0, 1.0)
            potential += 0.5 * cfg.joint_stiffness * float(np.sum(np.arccos(c) ** 2))
        return float(kinetic + potential)

    # ---- time stepping -----------------------------------------------------------------------
    def stability_step(self, accel: float = 0.0) -> float:
        """Largest stable explicit step (s) for the current state (see cable_dynamics).

        ``accel`` (m/s^2) is the largest acceleration of the tow point plus that of the payout
        over the coming step: the line must follow it, so every link may carry up to
        ``(m_line + m_body + m_added,body) * accel`` (N) more than now, which lowers the
        transverse (zig-zag) limit ``2/sqrt(2 (T_a/L_a + T_b/L_b)/m_j)``."""
        return _stability_under(self._L, self._tension, self._steady_tension, self._v, self._par,
                                self._stability_speed(), self.cfg.mass_per_length, accel)

    def _stability_speed(self) -> float:
        """The flow speed the stability limit bounds the relative water speed with, m/s: the
        schedule's largest plus three turbulence standard deviations."""
        cfg = self.cfg
        return self._speed.max_speed + 3.0 * cfg.turbulence_intensity * cfg.flow_speed

    def step(
        self,
        t_end: float,
        sheave_position: np.ndarray | Sequence[float],
        sheave_velocity: np.ndarray | Sequence[float],
        payout: float,
        payout_rate: float,
    ) -> None:
        """Integrate to ``t_end`` (s) with the tow point moving to ``sheave_position`` (absolute,
        m, seakeeping) and the payout to ``payout`` (m), both on the C1 cubic of the module
        docstring. The position and velocity: float64 3-vectors or any three numbers.

        Raises ValueError for non-finite inputs, ``t_end`` before ``t`` or a payout outside
        :attr:`payout_limits`; :class:`SimulationBlowUp` if the integration fails.
        """
        px, py, pz = _three_floats(sheave_position)
        vx, vy, vz = _three_floats(sheave_velocity)
        t_end = float(t_end)
        payout = float(payout)
        payout_rate = float(payout_rate)
        if not math.isfinite(t_end + payout + payout_rate + px + py + pz + vx + vy + vz):
            raise ValueError(
                f"non-finite step input: t_end={t_end}, sheave={[px, py, pz]}, "
                f"velocity={[vx, vy, vz]}, payout={payout}, rate={payout_rate}"
            )
        lo, hi = self.payout_limits
        if not lo <= payout <= hi:
            raise ValueError(f"payout {payout} m outside the cable's limits [{lo:.3f}, {hi:.3f}] m")
        span = t_end - self._t
        if span < -1e-12:
            raise ValueError(f"t_end {t_end} s is before the model time {self._t} s")
        if span <= 1e-12:
            return
        delta = payout - self._payout
        payout_rate_dq = delta / span
        restore = min(self._pending, RESTORE_RATE * span)
        # C1 inputs over the step: cubic Hermite from (position, velocity) at the start to the
        # target with the step's difference quotient as the end velocity (module docstring), for
        # the tow point (S) and the payout (Q), and the stability limit under the inertia the
        # step's input accelerations add to the tensions now: one compiled call (_step_plan: the
        # same operations as _hermite_floats, _peak_from_rows and stability_step's arrays)
        cfg = self.cfg
        # S and Q: the model's, rewritten each step (the integrator only reads them, during the
        # step); p1 and rate1: new, they become the sheave's state
        S, Q, p1, rate1 = self._S, self._Q, np.empty(3), np.empty(3)
        accel, limit = _step_plan(
            self._sheave, self._sheave_rate, px, py, pz, span, delta, self._payout_rate_dq,
            restore, _SQUARE, S, Q, p1, rate1, self._L, self._tension, self._steady_tension,
            self._v, self._par, self._stability_speed(), cfg.mass_per_length)
        if accel < 0.0:  # a square too large for a float, as Python's ** said it
            raise OverflowError(34, "Numerical result out of range")
        dt_max = min(cfg.dt, cfg.stability_safety * limit)
        nsteps = max(1, math.ceil(span / dt_max - 1e-9))
        if nsteps > MAX_SUBSTEPS:
            raise SimulationBlowUp(
                self._t,
                f"the step to t={t_end:.6f} s asks the tow point and payout for "
                f"{accel:.3g} m/s^2, which needs {nsteps} integrator steps of {dt_max:.2e} s "
                f"(limit {MAX_SUBSTEPS}): sheave {np.array2string(p1, precision=3)} m, "
                f"payout {payout:.3f} m",
            )
        dt = span / nsteps
        if not self._speed.constant:  # U at the step's middle, held over the step (tow_sim.flow)
            self._par[hd.SPEED] = self._speed.at(self._t + 0.5 * span)
        turb = self._turb
        # without turbulence the deviates are zeros, which the kernel only reads: one array of
        # them per step count is kept (_zero_noise), not a new one each step
        noise = turb.deviates(nsteps) if turb.enabled else self._zero_noise(nsteps)
        ou_a, ou_b = turb.coefficients(dt)
        saved = self._snapshot()
        try:
            self._advance(nsteps, dt, span, S, Q, noise, ou_a, ou_b)
        except SimulationBlowUp:
            self._restore(saved)
            raise
        self._t = t_end
        self._sheave = p1  # (new arrays of the plan's, nobody else holds)
        self._sheave_rate = rate1
        self._payout_rate_dq = payout_rate_dq
        self._pending -= restore
        self._l0_base = self._L.item(0) - payout + self._pending  # (item: float() of it)
        self._payout = payout
        self._payout_rate = payout_rate

    def _zero_noise(self, nsteps: int) -> np.ndarray:
        """``np.zeros((nsteps, 3))``, what ``Turbulence.deviates`` gives with the turbulence
        off, kept per ``nsteps`` (up to 256 substeps: the usual few): the integrator reads the
        deviates and never writes them."""
        kept = self._zeros.get(nsteps)
        if kept is None:
            kept = np.zeros((nsteps, 3))
            if nsteps <= 256:
                self._zeros[nsteps] = kept
        return kept

    def _advance(
        self,
        nsteps: int,
        dt: float,
        span: float,
        S: np.ndarray,
        Q: np.ndarray,
        noise: np.ndarray,
        ou_a: float,
        ou_b: float,
    ) -> None:
        """Run ``nsteps`` integrator steps, re-meshing whenever the first link needs it."""
        done_total = 0
        stalled = False
        tsum = 0.0
        l0_off = float(self._L[0])
        while done_total < nsteps:
            t0 = self._t
            remaining = nsteps - done_total
            low = MERGE_AT * self._l_nom if self._L.size > 1 else 1e-3 * self._l_nom
            status, done, part = integrate(
                self._x, self._v, self._L, t0, dt, remaining, done_total * dt, span, S, Q,
                l0_off, low, SPLIT_AT * self._l_nom, self._par, self._prof_d,
                self._prof_f, self._turb.velocity, noise[done_total:] if done_total else noise,
                ou_a, ou_b, self._F, self._Minv, self._lam, self._tension,
            )
            done_total += done
            tsum += part
            self._t = t0 + done * dt
            if status == OK:
                self._top_mean = tsum / nsteps
                return  # step() sets the end-of-step sheave position
            if status == REMESH:
                if done == 0 and stalled:
                    raise SimulationBlowUp(self._t, "re-mesh cannot keep the first link in range")
                stalled = done == 0
                l0_off += self._remesh()
                continue
            if status != OK:
                raise SimulationBlowUp(self._t + dt, self._blowup_detail(status))

    def _snapshot(self) -> tuple[Any, ...]:
        """Everything a step changes, to restore it when the step blows up."""
        # F and Minv are recomputed from x, v on restore; re-meshing replaces (never mutates)
        # steady_tension, so keeping the reference is enough
        return (
            self._x.copy(), self._v.copy(), self._L.copy(), self._lam.copy(),
            self._tension.copy(), self._steady_tension, self._turb.velocity.copy(), self._t,
            self._sheave, self._pending, self._l0_base, self._top_mean,
            self._sheave_rate, self._payout_rate_dq,
        )

    def _restore(self, saved: tuple[Any, ...]) -> None:
        (self._x, self._v, self._L, self._lam, self._tension, self._steady_tension, turb,
         self._t, self._sheave, self._pending, self._l0_base, self._top_mean,
         self._sheave_rate, self._payout_rate_dq) = saved
        self._turb.velocity[:] = turb
        self._refresh_forces()

    # ---- internals ---------------------------------------------------------------------------
    def _refresh_forces(self) -> None:
        """Forces and inverse masses for the current state (sized to the current mesh)."""
        m = self._x.shape[0]
        if self._F.shape[0] != m:
            self._F = np.zeros((m, 3))
            self._Minv = np.zeros((m, 3, 3))
        compute_forces(
            self._x, self._v, self._L, self._t, self._par, self._prof_d, self._prof_f,
            self._turb.velocity, self._F, self._Minv, np.empty((m, 3, 3)),
        )

    def _remesh(self) -> float:
        """Split an over-long first link or merge an over-short one into the next.

        Returns the change of the first link's length, m."""
        x, v, L = self._x, self._v, self._L
        old = float(L[0])
        if L[0] >= 0.5 * (SPLIT_AT + MERGE_AT) * self._l_nom:
            # split: new node on the (straight) first link, l_nom from node 1
            a = (L[0] - self._l_nom) / L[0]
            xn = x[0] + a * (x[1] - x[0])
            vn = v[0] + a * (v[1] - v[0])
            self._x = np.insert(x, 1, xn, axis=0)
            self._v = np.insert(v, 1, vn, axis=0)
            self._L = np.insert(L, 1, self._l_nom)
            self._L[0] = L[0] - self._l_nom
            self._lam = np.insert(self._lam, 0, self._lam[0])
            self._tension = np.insert(self._tension, 0, self._tension[0])
            self._steady_tension = np.insert(self._steady_tension, 0, self._steady_tension[0])
        else:
            # merge: drop node 1; the new first link is the chord to node 2, and the length the
            # chord is short of L0 + L1 is paid back into the first link at RESTORE_RATE
            chord = float(np.linalg.norm(x[2] - x[0]))
            self._pending += float(L[0] + L[1]) - chord
            self._x = np.delete(x, 1, axis=0)
            self._v = np.delete(v, 1, axis=0)
            self._L = np.delete(L, 1)
            self._L[0] = chord
            self._lam = np.delete(self._lam, 0)
            self._tension = np.delete(self._tension, 0)
            self._steady_tension = np.delete(self._steady_tension, 0)
        self._refresh_forces()
        return float(self._L[0]) - old

    def _blowup_detail(self, status: int) -> str:
        x, v = self._x, self._v
        bad = np.where(~np.all(np.isfinite(x) & np.isfinite(v), axis=1))[0]
        speed = np.linalg.norm(np.nan_to_num(v), axis=1)
        j = int(bad[0]) if bad.size else int(np.argmax(speed))
        return (
            f"{_STATUS_TEXT.get(status, f'status {status}')}; node {j} of {x.shape[0] - 1} at "
            f"{np.array2string(x[j], precision=3)} m, velocity "
            f"{np.array2string(v[j], precision=3)} m/s; top tension {self._tension[0]:.1f} N; "
            f"sheave {np.array2string(self._sheave, precision=3)} m, payout {self._payout:.3f} m"
        )
