"""Steady towed shape of the lumped-mass cable, solved directly (no transient).

In the steady tow every node is at rest in the seakeeping frame and the water flows past at
``-U x``. The loads on node ``j`` are those of :mod:`tow_sim.hydrodynamics` with zero node
velocity (the joint moments are left out: the static shape is exact for ``joint_stiffness = 0``
and a close start otherwise). At rest every load lies in the x-z plane (weight and buoyancy along
z, drag of the flow along x; turbulence and buffeting are left out), so the steady chain is planar
(``y`` = the tow point's). Node equilibrium with rigid links (N, unit vectors
``t_i = (x_{i+1} - x_i)/L_i``)::

    0 = T_j t_j - T_{j-1} t_{j-1} + F_j           j = 1..N   (T_N = 0, F_N includes the body)

**Method: shooting from the body up, then a 2-D search for the body position.**

1. *Inner (one node)*: knowing ``x_j`` and everything below, the link above satisfies
   ``T_{j-1} t_{j-1} = G(t_{j-1})``, ``G(u) = T_j t_j + F_j^{below} + F_j^{link j-1}(u)``, where the
   last term (half the upper link's weight, buoyancy share and drag) depends on the unknown
   direction ``u = (cos a, 0, sin a)``. With ``b(a) = atan2(G_z, G_x)`` the equation is the scalar
   ``r(a) = wrap(b(a) - a) = 0`` with ``G . u > 0`` (tension, not compression); then
   ``T_{j-1} = |G|``. It is solved first by the relaxed fixed point ``a <- b(a)`` (fast; enough for
   a heavy body) and, when that does not contract (a light or neutral body on a cable with little
   or no tangential drag: near the critical angle the fixed-point map has slope about -1), by a
   bracketing root search: ``r`` sampled outward from the fixed point's start in 1 deg steps up to
   +-180 deg until it changes sign with ``G . u > 0``, then Brent's method (scipy ``brentq``) to
   ``|da| < 1e-14 rad``. Converged when ``|r(a)| < 1e-12`` rad (fixed point: successive directions
   within 1e-13).
2. *Outer (whole line)*: the shape so built ends at some ``x_0(body)``. The residual
   ``R(body) = x_0(body) - sheave`` (x and z) is driven to zero first by shifting the body by
   ``-R`` (exact when the loads do not depend on absolute position; they do only through the
   waterline and the depth profile, so this converges in a few passes), and if that fails to shrink
   ``R`` by a Newton iteration on (x, z) with a finite-difference Jacobian and step halving.
   **Converged when** ``|R| < 1e-10 * cable length`` (m). The returned chain is shifted by the last
   ``-R`` so that node 0 is exactly at the tow point; it is then the exact discrete equilibrium of
   the dynamic model to within that residual, so a settled run starts without a transient.

The method needs no heavy body: a neutral body (``body.mass = rho V``), zero tangential drag,
any link count and lines from a metre to kilometres (the node equation is scaled by ``|G|``, so
neither the length nor the tension level matters). It fails (``StaticSolveError``) only when no
taut steady tow exists: a node where the loads cancel (``G = 0`` for every direction).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import brentq

from tow_sim.errors import SimError
from tow_sim.hydrodynamics import BUFF_AMP, body_loads, link_loads

INNER_TOL = 1e-12  # rad: |wrap(b(a) - a)| at a converged link direction
FIXED_POINT_TOL = 1e-13  # successive unit directions in the fixed point
OUTER_TOL = 1e-10  # tow-point mismatch / cable length


class StaticSolveError(SimError):
    """The static shape did not converge (reported with the deciding numbers)."""


def _link_share(
    xa: np.ndarray, xb: np.ndarray, rest: float, par: np.ndarray, prof: tuple[np.ndarray, ...]
) -> tuple[np.ndarray, np.ndarray]:
    """Loads (N) of one link at rest on its upper (``a``) and lower (``b``) node."""
    x = np.empty((2, 3))  # np.stack((xa, xb)) without its generic checks (runs ~2000 times)
    x[0] = xa
    x[1] = xb
    F = np.zeros((2, 3))
    link_loads(x, _AT_REST, 0, rest, par, prof[0], prof[1], _NO_TURBULENCE, F)
    return F[0], F[1]


#: Node velocities and turbulence of a link at rest: read (never written) by link_loads.
_AT_REST = np.zeros((2, 3))
_NO_TURBULENCE = np.zeros(3)


def _wrap(a: float) -> float:
    """Angle wrapped to (-pi, pi]."""
    return math.atan2(math.sin(a), math.cos(a))


def _direction(
    xj: np.ndarray, load: np.ndarray, length: float, guess: np.ndarray, j: int,
    par: np.ndarray, prof: tuple[np.ndarray, ...],
) -> tuple[np.ndarray, float]:
    """Unit direction ``u`` of the link above node ``j`` and its tension (N), see step 1."""

    def total(u: np.ndarray) -> np.ndarray:
        _, fb = _link_share(xj - length * u, xj, length, par, prof)
        return load + fb

    # 1. relaxed fixed point u <- G(u)/|G(u)|
    u = guess.copy()
    relax = 1.0
    prev_err = math.inf
    for _ in range(100):
        g = total(u)
        norm = float(np.linalg.norm(g))
        if norm == 0.0:
            break
        u_new = g / norm
        err = float(np.linalg.norm(u_new - u))
        if err < FIXED_POINT_TOL:
            return u_new, norm
        if err > prev_err:
            relax = max(0.1, relax * 0.5)
        prev_err = err
        u = u + relax * (u_new - u)
        nu = float(np.linalg.norm(u))
        if nu == 0.0:
            break
        u = u / nu

    # 2. bracketing root of r(a) = wrap(b(a) - a) in the x-z plane, with G . u > 0
    def unit(a: float) -> np.ndarray:
        return np.array((math.cos(a), 0.0, math.sin(a)))

    def residual(a: float) -> tuple[float, float]:
        g = total(unit(a))
        if g[0] == 0.0 and g[2] == 0.0:
            return math.nan, 0.0
        return _wrap(math.atan2(g[2], g[0]) - a), g[0] * math.cos(a) + g[2] * math.sin(a)

    a0 = math.atan2(guess[2], guess[0])
    r0, p0 = residual(a0)
    if math.isfinite(r0) and abs(r0) < INNER_TOL and p0 > 0.0:
        return unit(a0), float(np.linalg.norm(total(unit(a0))))
    step = math.radians(1.0)
    best: tuple[float, float] | None = None
    for side in (1.0, -1.0):
        a_prev, r_prev, p_prev = a0, r0, p0
        for k in range(1, 181):
            a = a0 + side * k * step
            r, pull = residual(a)
            if (math.isfinite(r) and math.isfinite(r_prev) and pull > 0.0 and p_prev > 0.0
                    and r * r_prev <= 0.0 and abs(r - r_prev) < math.pi):
                lo, hi = (a_prev, a) if a_prev < a else (a, a_prev)
                root = brentq(lambda s: residual(s)[0], lo, hi, xtol=1e-14, rtol=1e-15,
                              maxiter=200)
                if best is None or abs(root - a0) < abs(best[0] - a0):
                    best = (root, abs(root - a0))
                break
            a_prev, r_prev, p_prev = a, r, pull
    if best is None:
        raise StaticSolveError(
            f"node {j} of the static shape: no link direction balances the loads "
            f"(|G| {np.linalg.norm(total(guess)):.3g} N): no taut steady tow"
        )
    u = unit(best[0])
    g = total(u)
    if abs(residual(best[0])[0]) > 1e-9:
        raise StaticSolveError(
            f"node {j} of the static shape: link direction residual "
            f"{residual(best[0])[0]:.2e} rad after the root search"
        )
    return u, float(np.linalg.norm(g))


def _shoot(
    body: np.ndarray, L: np.ndarray, par: np.ndarray, prof: tuple[np.ndarray, ...]
) -> tuple[np.ndarray, np.ndarray]:
    """Build the equilibrium chain upward from the body position; returns (x, T)."""
    n = L.shape[0]
    x = np.empty((n + 1, 3))
    T = np.empty(n)
    x[n] = body
    F = np.zeros((1, 3))
    zero = np.zeros(3)
    body_loads(body[None, :], np.zeros((1, 3)), 0, 0.0, par, prof[0], prof[1], zero, F, np.zeros(3))
    load = F[0].copy()
    load[1] = 0.0  # planar: no load across the flow at rest
    nl = float(np.linalg.norm(load))
    # start: along the body's load, or down and aft for a neutral body without drag
    u = load / nl if nl > 0.0 else np.array((-math.sqrt(0.5), 0.0, -math.sqrt(0.5)))
    for j in range(n, 0, -1):
        u, tension = _direction(x[j], load, float(L[j - 1]), u, j, par, prof)
        T[j - 1] = tension
        x[j - 1] = x[j] - L[j - 1] * u
        if j > 1:
            fa, _ = _link_share(x[j - 1], x[j], L[j - 1], par, prof)
            load = tension * u + fa
            load[1] = 0.0
    return x, T


def solve_static(
    sheave: np.ndarray,
    L: np.ndarray,
    par: np.ndarray,
    prof_d: np.ndarray,
    prof_f: np.ndarray,
    guess: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Steady node positions (N+1, 3) m and link tensions (N,) N for the tow point ``sheave``.

    ``L`` are the link lengths (m) from the sheave down; ``par``/``prof_*`` as in
    :mod:`tow_sim.hydrodynamics` (turbulence and buffeting are left out of the steady state).
    ``guess`` is a starting body position (default: hanging straight down). Method and
    convergence criterion: module docstring.
    """
    par = par.copy()
    par[BUFF_AMP] = 0.0
    prof = (prof_d, prof_f)
    sheave = np.asarray(sheave, dtype=float)
    total = float(np.sum(L))
    tol = OUTER_TOL * total
    body = np.array(guess, dtype=float) if guess is not None else sheave - [0.0, 0.0, total]
    body[1] = sheave[1]

    def residual(b: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        x, T = _shoot(b, L, par, prof)
        return x, T, x[0] - sheave

    # (a) shift iteration
    x, T, res = residual(body)
    best = float(np.linalg.norm(res))
    for _ in range(60):
        if best < tol:
            return x - res, T
        trial = body - res
        x_t, T_t, res_t = residual(trial)
        nt = float(np.linalg.norm(res_t))
        if not nt < best:
            break
        body, x, T, res, best = trial, x_t, T_t, res_t, nt
    # (b) Newton on the body's (x, z) with a finite-difference Jacobian and step halving
    for _ in range(60):
        if best < tol:
            return x - res, T
        h = 1e-7 * total
        J = np.empty((2, 2))
        for c, axis in enumerate((0, 2)):
            b = body.copy()
            b[axis] += h
            J[:, c] = (residual(b)[2][[0, 2]] - res[[0, 2]]) / h
        try:
            dxz = np.linalg.solve(J, -res[[0, 2]])
        except np.linalg.LinAlgError:
            dxz = -res[[0, 2]]
        step = np.array((dxz[0], 0.0, dxz[1]))
        for _half in range(30):
            trial = body + step
            x_t, T_t, res_t = residual(trial)
            nt = float(np.linalg.norm(res_t))
            if nt < best:
                body, x, T, res, best = trial, x_t, T_t, res_t, nt
                break
            step *= 0.5
        else:
            break
    if best < tol:
        return x - res, T
    raise StaticSolveError(
        f"steady shape did not converge: tow point mismatch {best:.3e} m "
        f"(criterion {tol:.3e} m = {OUTER_TOL:g} x cable length)"
    )
