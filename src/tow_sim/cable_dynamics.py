"""Rigid-link lumped-mass cable: forces, joint moments and the RATTLE integrator (numba).

Formulation
-----------
Nodes ``x_0 .. x_N`` (m, seakeeping). ``x_0`` is the tow point (kinematic: it follows the
sheave), ``x_N`` the towed body. Link ``i`` joins ``x_i`` and ``x_{i+1}`` and is rigid:

    g_i(x) = 1/2 (|x_{i+1} - x_i|^2 - L_i(t)^2) = 0,      L_0(t) = L_0 + payout(t)

(the paper's prismatic joint at the sheave is the time-varying first length; the re-mesh in
:mod:`tow_sim.tow_model` keeps ``L_0`` within [0.35, 1.6] nominal link lengths). Node masses are
lumped: ``m_j = mu (L_{j-1} + L_j)/2`` (+ body mass at ``N``) plus the anisotropic added mass of
:mod:`tow_sim.hydrodynamics`, ``M_j = m_j I + sum m_a (I - t t^T)``. Equations of motion::

    M_j a_j = F_j(x, v, t) + T_j t_j - T_{j-1} t_{j-1},     j = 1..N

with link tensions ``T_i`` (N) the Lagrange multipliers of the constraints, ``t_i`` the link unit
vectors and ``F_j`` gravity, buoyancy, drag, body loads and the joint moments below.

Joints (interior nodes, universal joints as in the paper): bending angle
``theta = acos(t_{j-1} . t_j)``, potential ``k theta^2 / 2`` and damping moment ``c (w_j - w_{j-1})``
with link angular velocities ``w_i = t_i x (v_{i+1} - v_i) / L_i``. As forces::

    F_{j+1} += k theta/sin(theta) (t_a - cos(theta) t_b)/L_b     (t_a = t_{j-1}, t_b = t_j)
    F_{j-1} += k theta/sin(theta) (t_b - cos(theta) t_a)/L_a * (-1)... (exact gradient, see code)
    damping: couple (M x t)/L on the far node, -(M x t)/L on the near node of each link

Integrator: RATTLE (velocity Verlet with constraint projection; Andersen 1983)::

    v+ = v_n + dt/2 M^-1 (F_n + G_n^T T)            T from g(x_{n+1}) = 0 (Newton, tridiagonal)
    x_{n+1} = x_n + dt v+
    F_{n+1} = F(x_{n+1}, v+, t_{n+1})               (velocity-dependent loads use v+)
    v_{n+1} = v+ + dt/2 M^-1 (F_{n+1} + G_{n+1}^T T')   T' from d/dt g = 0 (linear, tridiagonal)

One force evaluation per step. The constraints remove the stiff axial mode (a steel cable's axial
wave would need dt ~ 1e-5 s); what remains explicit has the stability limits (per node ``j``)::

    tension (transverse zig-zag)  dt < 2 / sqrt(2 (T_a/L_a + T_b/L_b) / m_j)
    joint stiffness               dt < 2 / sqrt(16 k / (m_j L_min^2))
    drag (linearised)             dt < 2 m_j / (rho Cdn d L |v_r|)

For the preliminary case (steel 12 mm, 2 m links, ~1 kN) these allow ~60 ms; the model uses
``min(sim.dt, sim.stability_safety * limit)``. RATTLE is symplectic and time-reversible for
constant masses: with drag and damping off the energy error stays bounded, O(dt^2) (test 4).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from tow_sim.hydrodynamics import (
    BODY_M,
    CJ,
    KJ,
    LIN_DAMP,
    MU,
    PIN_BODY,
    body_loads,
    link_loads,
)

# status codes of integrate()
OK = 0
REMESH = 1
NEWTON_FAILED = 2
NOT_FINITE = 3
RUNAWAY = 4

MAX_SPEED = 500.0  # m/s: any node faster than this is a numerical blow-up
NEWTON_TOL = 1e-12  # relative constraint residual |g_i| / L_i^2
NEWTON_MAX = 30


@numba.njit(cache=True)
def _inv3(m: np.ndarray, out: np.ndarray) -> None:
    """``out = inv(m)`` for a symmetric positive-definite 3x3 matrix (cofactors)."""
    a, b, c = m[0, 0], m[0, 1], m[0, 2]
    d, e, f = m[1, 0], m[1, 1], m[1, 2]
    g, h, i = m[2, 0], m[2, 1], m[2, 2]
    c00 = e * i - f * h
    c01 = f * g - d * i
    c02 = d * h - e * g
    det = a * c00 + b * c01 + c * c02
    r = 1.0 / det
    out[0, 0] = c00 * r
    out[0, 1] = (c * h - b * i) * r
    out[0, 2] = (b * f - c * e) * r
    out[1, 0] = c01 * r
    out[1, 1] = (a * i - c * g) * r
    out[1, 2] = (c * d - a * f) * r
    out[2, 0] = c02 * r
    out[2, 1] = (b * g - a * h) * r
    out[2, 2] = (a * e - b * d) * r


@numba.njit(cache=True)
def compute_forces(
    x: np.ndarray,
    v: np.ndarray,
    L: np.ndarray,
    t: float,
    par: np.ndarray,
    prof_d: np.ndarray,
    prof_f: np.ndarray,
    turb: np.ndarray,
    F: np.ndarray,
    Minv: np.ndarray,
    mass: np.ndarray,
) -> None:
    """External + joint forces ``F`` (N+1, 3) in N and inverse node masses ``Minv`` (N+1, 3, 3).

    ``Minv[0]`` is zero (the tow point is kinematic), as is ``Minv[N]`` when the body is pinned.
    ``mass`` (3, 3) is scratch space.
    """
    n = L.shape[0]
    F[:, :] = 0.0
    madd = np.zeros((n + 1, 3, 3))
    fa = np.zeros(3)
    fb = np.zeros(3)
    for i in range(n):
        fa[:] = 0.0
        fb[:] = 0.0
        ma, sc = link_loads(x[i], x[i + 1], v[i], v[i + 1], L[i], par, prof_d, prof_f, turb, fa, fb)
        for k in range(3):
            F[i, k] += fa[k]
            F[i + 1, k] += fb[k]
        if ma > 0.0:
            d = x[i + 1] - x[i]
            d = d / math.sqrt(d[0] ** 2 + d[1] ** 2 + d[2] ** 2)
            for r in range(3):
                for c in range(3):
                    p = (1.0 if r == c else 0.0) - d[r] * d[c]
                    madd[i, r, c] += (1.0 - sc) * ma * p
                    madd[i + 1, r, c] += sc * ma * p
    # joints at interior nodes
    kj = par[KJ]
    cj = par[CJ]
    if kj > 0.0 or cj > 0.0:
        for j in range(1, n):
            da = x[j] - x[j - 1]
            db = x[j + 1] - x[j]
            la = math.sqrt(da[0] ** 2 + da[1] ** 2 + da[2] ** 2)
            lb = math.sqrt(db[0] ** 2 + db[1] ** 2 + db[2] ** 2)
            ta = da / la
            tb = db / lb
            # moment on link b (link a gets the opposite), N m
            m_b = np.zeros(3)
            if kj > 0.0:
                cth = ta[0] * tb[0] + ta[1] * tb[1] + ta[2] * tb[2]
                cth = min(1.0, max(-1.0, cth))
                th = math.acos(cth)
                sth = math.sqrt(max(0.0, 1.0 - cth * cth))
                ratio = th / sth if sth > 1e-8 else 1.0
                # -k theta n with n = (ta x tb)/sin(theta)
                m_b[0] -= kj * ratio * (ta[1] * tb[2] - ta[2] * tb[1])
                m_b[1] -= kj * ratio * (ta[2] * tb[0] - ta[0] * tb[2])
                m_b[2] -= kj * ratio * (ta[0] * tb[1] - ta[1] * tb[0])
            if cj > 0.0:
                dva = v[j] - v[j - 1]
                dvb = v[j + 1] - v[j]
                wa = np.cross(ta, dva) / la
                wb = np.cross(tb, dvb) / lb
                m_b -= cj * (wb - wa)
            # couple on link b: (M x t_b)/L_b at node j+1, opposite at node j
            cb = np.cross(m_b, tb) / lb
            ca = np.cross(-m_b, ta) / la
            for k in range(3):
                F[j + 1, k] += cb[k]
                F[j, k] -= cb[k]
                F[j, k] += ca[k]
                F[j - 1, k] -= ca[k]
    # body
    bm = np.zeros(3)
    body_loads(x[n], v[n], t, par, prof_d, prof_f, turb, F[n], bm)
    # mass matrices
    mu = par[MU]
    Minv[0, :, :] = 0.0
    for j in range(1, n + 1):
        mj = 0.5 * mu * L[j - 1]
        if j < n:
            mj += 0.5 * mu * L[j]
        else:
            mj += par[BODY_M]
        for r in range(3):
            for c in range(3):
                mass[r, c] = madd[j, r, c]
            mass[r, r] += mj
        if j == n:
            for r in range(3):
                mass[r, r] += bm[r]
        if par[LIN_DAMP] > 0.0:
            for r in range(3):
                F[j, r] -= par[LIN_DAMP] * mj * v[j, r]
        _inv3(mass, Minv[j])
    if par[PIN_BODY] > 0.5:
        Minv[n, :, :] = 0.0


@numba.njit(cache=True)
def _thomas(a: np.ndarray, b: np.ndarray, c: np.ndarray, r: np.ndarray, out: np.ndarray) -> None:
    """Solve the tridiagonal system ``a_i y_{i-1} + b_i y_i + c_i y_{i+1} = r_i`` into ``out``."""
    n = b.shape[0]
    cp = np.empty(n)
    dp = np.empty(n)
    cp[0] = c[0] / b[0]
    dp[0] = r[0] / b[0]
    for i in range(1, n):
        den = b[i] - a[i] * cp[i - 1]
        cp[i] = c[i] / den
        dp[i] = (r[i] - a[i] * dp[i - 1]) / den
    out[n - 1] = dp[n - 1]
    for i in range(n - 2, -1, -1):
        out[i] = dp[i] - cp[i] * out[i + 1]


@numba.njit(cache=True)
def _mv(m: np.ndarray, u: np.ndarray) -> np.ndarray:
    return m @ u


@numba.njit(cache=True)
def rattle_step(
    x: np.ndarray,
    v: np.ndarray,
    L: np.ndarray,
    ldot0: float,
    t_next: float,
    dt: float,
    sheave_next: np.ndarray,
    sheave_vel: np.ndarray,
    par: np.ndarray,
    prof_d: np.ndarray,
    prof_f: np.ndarray,
    turb_next: np.ndarray,
    F: np.ndarray,
    Minv: np.ndarray,
    lam: np.ndarray,
    tension: np.ndarray,
) -> int:
    """One RATTLE step from ``t_n`` to ``t_next`` in place; ``L`` already holds ``L(t_next)``.

    ``F``/``Minv`` hold the forces and inverse masses at ``t_n`` on entry and at ``t_next`` on
    exit; ``lam`` (N,) the position multipliers (warm start), ``tension`` (N,) the link tensions at
    ``t_next`` (N). Returns a status code.
    """
    n = L.shape[0]
    h = 0.5 * dt * dt
    k = 0.5 * dt
    pin = par[PIN_BODY] > 0.5
    # old link directions
    tt = np.empty((n, 3))
    for i in range(n):
        d = x[i + 1] - x[i]
        tt[i] = d / math.sqrt(d[0] ** 2 + d[1] ** 2 + d[2] ** 2)
    # unconstrained half kick and drift
    xp = np.empty_like(x)
    vh = np.empty_like(v)
    xp[0] = sheave_next
    vh[0] = sheave_vel
    for j in range(1, n + 1):
        vh[j] = v[j] + k * _mv(Minv[j], F[j])
        xp[j] = x[j] + dt * vh[j]
    if pin:
        xp[n] = x[n]
        vh[n] = 0.0
    # Newton on the multipliers: g_i = 1/2 (|d_i|^2 - L_i^2) = 0
    xn = np.empty_like(x)
    a = np.zeros(n)
    b = np.zeros(n)
    c = np.zeros(n)
    r = np.zeros(n)
    delta = np.zeros(n)
    wt_same = np.empty((n, 3))  # (Minv_i + Minv_{i+1}) t_i
    wt_up = np.empty((n, 3))  # Minv_{i+1} t_{i+1}
    wt_dn = np.empty((n, 3))  # Minv_i t_{i-1}
    for i in range(n):
        wt_same[i] = _mv(Minv[i] + Minv[i + 1], tt[i])
        if i + 1 < n:
            wt_up[i] = _mv(Minv[i + 1], tt[i + 1])
        if i > 0:
            wt_dn[i] = _mv(Minv[i], tt[i - 1])
    converged = False
    for _it in range(NEWTON_MAX):
        for j in range(n + 1):
            g = np.zeros(3)
            if j < n:
                g += lam[j] * tt[j]
            if j > 0:
                g -= lam[j - 1] * tt[j - 1]
            xn[j] = xp[j] + h * _mv(Minv[j], g)
        worst = 0.0
        for i in range(n):
            d = xn[i + 1] - xn[i]
            r[i] = -0.5 * (d[0] ** 2 + d[1] ** 2 + d[2] ** 2 - L[i] * L[i])
            worst = max(worst, abs(r[i]) / (L[i] * L[i]))
            b[i] = -h * (d[0] * wt_same[i, 0] + d[1] * wt_same[i, 1] + d[2] * wt_same[i, 2])
            c[i] = 0.0
            a[i] = 0.0
            if i + 1 < n:
                c[i] = h * (d[0] * wt_up[i, 0] + d[1] * wt_up[i, 1] + d[2] * wt_up[i, 2])
            if i > 0:
                a[i] = h * (d[0] * wt_dn[i, 0] + d[1] * wt_dn[i, 1] + d[2] * wt_dn[i, 2])
        if worst < NEWTON_TOL:
            converged = True
            break
        _thomas(a, b, c, r, delta)
        for i in range(n):
            lam[i] += delta[i]
    if not converged:
        return NEWTON_FAILED
    # positions and constrained half-step velocities
    for j in range(n + 1):
        g = np.zeros(3)
        if j < n:
            g += lam[j] * tt[j]
        if j > 0:
            g -= lam[j - 1] * tt[j - 1]
        vh[j] = vh[j] + k * _mv(Minv[j], g)
        x[j] = xn[j]
    x[0] = sheave_next
    vh[0] = sheave_vel
    # forces at the new positions
    mass = np.empty((3, 3))
    compute_forces(x, vh, L, t_next, par, prof_d, prof_f, turb_next, F, Minv, mass)
    # second half kick with velocity projection: t_i . (v_{i+1} - v_i) = Ldot_i
    ts = np.empty((n, 3))
    for i in range(n):
        d = x[i + 1] - x[i]
        ts[i] = d / math.sqrt(d[0] ** 2 + d[1] ** 2 + d[2] ** 2)
    vs = np.empty_like(v)
    vs[0] = sheave_vel
    for j in range(1, n + 1):
        vs[j] = vh[j] + k * _mv(Minv[j], F[j])
    if pin:
        vs[n] = 0.0
    for i in range(n):
        dv = vs[i + 1] - vs[i]
        r[i] = -(ts[i, 0] * dv[0] + ts[i, 1] * dv[1] + ts[i, 2] * dv[2])
        if i == 0:
            r[i] += ldot0
        w = _mv(Minv[i] + Minv[i + 1], ts[i])
        b[i] = -k * (ts[i, 0] * w[0] + ts[i, 1] * w[1] + ts[i, 2] * w[2])
        a[i] = 0.0
        c[i] = 0.0
        if i + 1 < n:
            w = _mv(Minv[i + 1], ts[i + 1])
            c[i] = k * (ts[i, 0] * w[0] + ts[i, 1] * w[1] + ts[i, 2] * w[2])
        if i > 0:
            w = _mv(Minv[i], ts[i - 1])
            a[i] = k * (ts[i, 0] * w[0] + ts[i, 1] * w[1] + ts[i, 2] * w[2])
    _thomas(a, b, c, r, tension)
    for j in range(n + 1):
        g = np.zeros(3)
        if j < n:
            g += tension[j] * ts[j]
        if j > 0:
            g -= tension[j - 1] * ts[j - 1]
        v[j] = vs[j] + k * _mv(Minv[j], g)
    v[0] = sheave_vel
    # blow-up checks
    for j in range(n + 1):
        for q in range(3):
            if not (math.isfinite(x[j, q]) and math.isfinite(v[j, q])):
                return NOT_FINITE
        if v[j, 0] ** 2 + v[j, 1] ** 2 + v[j, 2] ** 2 > MAX_SPEED * MAX_SPEED:
            return RUNAWAY
    return OK


@numba.njit(cache=True)
def integrate(
    x: np.ndarray,
    v: np.ndarray,
    L: np.ndarray,
    t0: float,
    dt: float,
    nsteps: int,
    sheave0: np.ndarray,
    sheave_vel: np.ndarray,
    l0_start: float,
    l0_rate: float,
    l0_low: float,
    l0_high: float,
    par: np.ndarray,
    prof_d: np.ndarray,
    prof_f: np.ndarray,
    turb: np.ndarray,
    noise: np.ndarray,
    ou_a: float,
    ou_b: float,
    F: np.ndarray,
    Minv: np.ndarray,
    lam: np.ndarray,
    tension: np.ndarray,
) -> tuple[int, int]:
    """Run up to ``nsteps`` RATTLE steps of ``dt`` from ``t0``.

    The tow point moves as ``sheave0 + sheave_vel (t - t0)``; the first link as
    ``L_0(t) = l0_start + l0_rate (t - t0)``. Turbulence is the Ornstein-Uhlenbeck update
    ``u' <- ou_a u' + ou_b xi_k`` with the given normal deviates ``noise[k]`` (3,). Stops early
    with ``REMESH`` before a step that would take ``L_0`` outside ``[l0_low, l0_high]``.
    Returns ``(status, steps done)``.
    """
    sn = np.empty(3)
    for s in range(nsteps):
        tau = (s + 1) * dt
        l0 = l0_start + l0_rate * tau
        if l0 < l0_low or l0 > l0_high:
            return REMESH, s
        L[0] = l0
        for q in range(3):
            turb[q] = ou_a * turb[q] + ou_b * noise[s, q]
            sn[q] = sheave0[q] + sheave_vel[q] * tau
        status = rattle_step(
            x, v, L, l0_rate, t0 + tau, dt, sn, sheave_vel, par, prof_d, prof_f, turb,
            F, Minv, lam, tension,
        )
        if status != OK:
            return status, s
    return OK, nsteps
