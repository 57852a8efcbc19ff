"""Loads on cable links and on the towed body: weight, buoyancy, drag, added mass, buffeting.

Compiled with numba (``cache=True``); each function states the numpy-level equation it
implements. All vectors are in the seakeeping frame (x forward, y port, z up), SI units.
The still waterline is ``z_w``; water flows at ``u = (-U f(depth) + u'_x, u'_y, u'_z)`` with the
depth profile factor ``f`` and the turbulent fluctuation ``u'`` (see :mod:`tow_sim.flow`).

Per link of rest length ``l`` between nodes ``a`` and ``b`` (unit vector ``t = (b - a)/|b - a|``),
only the submerged part ``s in [s0, s1]`` (``s`` = fraction along the link, ``z(s)`` linear)
gets water loads. With ``phi = s1 - s0`` and the centroid ``sc = (s0 + s1)/2`` of that part::

    weight    W = -mu g l e_z                   split 1/2, 1/2 to a, b
    buoyancy  B = +rho g A l phi e_z            split (1 - sc), sc
    drag      v_r = (1 - sc) v_a + sc v_b - u(z(sc))
              normal_tangential (default, MoorDyn convention):
                v_t = (v_r . t) t,  v_n = v_r - v_t
                D = -1/2 rho Cdn d l phi |v_n| v_n - 1/2 rho Cdt pi d l phi |v_t| v_t
              per_axis (paper, section III):  D_k = -1/2 rho Cdn d l phi v_r,k |v_r,k|
              split (1 - sc), sc
    added mass  m_a = Ca rho A l phi (I - t t^T)   split (1 - sc), sc

This split of buoyancy is the exact gradient of the buoyancy potential
``-rho g A l int_sub (z(s) - z_w) ds``, so the surface crossing is conservative (test 4).

Towed body (a point mass at the last node; its axis is held along +x, the towing direction, as
fins keep a towed body head to the flow). With the submerged fraction
``f_b = clip((z_w - z)/D + 1/2, 0, 1)`` and ``v_r = v - u(z)``::

    weight, buoyancy   -m g e_z + rho V g f_b e_z
    cylinder drag      -1/2 rho f_b [Cd A_f |v_rx| v_rx e_x + Cd_cross L D |v_r,yz| v_r,yz]
    sphere drag        -1/2 rho f_b Cd A_f |v_r| v_r
    added mass         rho V f_b diag(Ca, Ca_cross, Ca_cross)  (cylinder), rho V f_b Ca I (sphere)
    buffeting (sphere) 1/2 rho f_b |v_r|^2 A_f C_b [lat cos(w t + p) e_y + sin(w t + p) e_z],
                       w = 2 pi St U / D  (Strouhal shedding, after Sakamoto & Haniu)
"""

from __future__ import annotations

import math

import numba
import numpy as np

# indices into the packed parameter vector ``par`` (see tow_model._pack_parameters)
RHO = 0  # water density, kg/m^3
GRAV = 1  # gravity, m/s^2
ZW = 2  # still waterline z, m
MU = 3  # cable mass per length, kg/m
AREA = 4  # cable cross-section, m^2
DIAM = 5  # cable diameter, m
CDN = 6  # normal drag coefficient
CDT = 7  # tangential drag coefficient
CA = 8  # normal added-mass coefficient
KJ = 9  # joint stiffness, N m/rad
CJ = 10  # joint damping, N m s/rad
PER_AXIS = 11  # 1.0 = paper's per-axis drag
BODY_M = 12  # body mass, kg
BODY_V = 13  # body volume, m^3
BODY_D = 14  # body diameter, m
BODY_SPHERE = 15  # 1.0 = sphere
BODY_CDA = 16  # frontal Cd * A, m^2
BODY_CDX = 17  # cross-flow Cd * L * D, m^2
BODY_CA_AX = 18  # axial added mass, kg (fully submerged)
BODY_CA_CR = 19  # cross-flow added mass, kg
BUFF_AMP = 20  # buffeting C_b * A_f, m^2 (0 = off)
BUFF_OMEGA = 21  # buffeting angular frequency, rad/s
BUFF_LAT = 22  # lateral/vertical amplitude ratio
BUFF_PHASE = 23  # phase, rad
SPEED = 24  # tow speed U, m/s
PIN_BODY = 25  # 1.0 = body node held fixed (test configurations)
LIN_DAMP = 26  # mass-proportional damping to the frame, 1/s (relaxation only; 0 in runs)
NPAR = 27


@numba.njit(cache=True, error_model="numpy", inline="always")
def flow_factor(depth: float, prof_d: np.ndarray, prof_f: np.ndarray) -> float:
    """Speed multiplier at ``depth`` below the waterline: ``np.interp(depth, prof_d, prof_f)``."""
    if prof_d.shape[0] == 0:
        return 1.0
    return np.interp(depth, prof_d, prof_f)


@numba.njit(cache=True, error_model="numpy")
def submerged_interval(za: float, zb: float, zw: float) -> tuple[float, float]:
    """Fractions ``(s0, s1)`` of a straight link below ``zw`` (``s0 == s1`` when dry)."""
    if za < zw and zb < zw:
        return 0.0, 1.0
    if za >= zw and zb >= zw:
        return 0.0, 0.0
    sw = (zw - za) / (zb - za)
    if za < zw:
        return 0.0, sw
    return sw, 1.0


@numba.njit(cache=True, error_model="numpy")
def link_loads(
    x: np.ndarray,
    v: np.ndarray,
    i: int,
    rest: float,
    par: np.ndarray,
    prof_d: np.ndarray,
    prof_f: np.ndarray,
    turb: np.ndarray,
    F: np.ndarray,
) -> tuple[float, float]:
    """Add the loads (N) of link ``i`` (nodes ``i``, ``i+1`` of ``x``/``v``) to ``F[i]``, ``F[i+1]``.

    Returns (added mass of the submerged part kg, its centroid fraction ``sc``).
    """
    rho = par[RHO]
    g = par[GRAV]
    zw = par[ZW]
    j = i + 1
    dx = x[j, 0] - x[i, 0]
    dy = x[j, 1] - x[i, 1]
    dz = x[j, 2] - x[i, 2]
    ln = math.sqrt(dx * dx + dy * dy + dz * dz)
    tx = dx / ln
    ty = dy / ln
    tz = dz / ln
    w = par[MU] * g * rest
    F[i, 2] -= 0.5 * w
    F[j, 2] -= 0.5 * w
    s0, s1 = submerged_interval(x[i, 2], x[j, 2], zw)
    phi = s1 - s0
    if phi <= 0.0:
        return 0.0, 0.5
    sc = 0.5 * (s0 + s1)
    ca = 1.0 - sc
    lsub = rest * phi
    buoy = rho * g * par[AREA] * lsub
    F[i, 2] += ca * buoy
    F[j, 2] += sc * buoy
    # relative velocity at the centroid of the submerged part
    zc = x[i, 2] + sc * dz
    fac = flow_factor(zw - zc, prof_d, prof_f)
    rx = ca * v[i, 0] + sc * v[j, 0] - (-par[SPEED] * fac + turb[0])
    ry = ca * v[i, 1] + sc * v[j, 1] - turb[1]
    rz = ca * v[i, 2] + sc * v[j, 2] - turb[2]
    d = par[DIAM]
    if par[PER_AXIS] > 0.5:
        k = -0.5 * rho * par[CDN] * d * lsub
        gx = k * rx * abs(rx)
        gy = k * ry * abs(ry)
        gz = k * rz * abs(rz)
    else:
        vt = rx * tx + ry * ty + rz * tz
        nx = rx - vt * tx
        ny = ry - vt * ty
        nz = rz - vt * tz
        vn = math.sqrt(nx * nx + ny * ny + nz * nz)
        kn = -0.5 * rho * par[CDN] * d * lsub * vn
        kt = -0.5 * rho * par[CDT] * math.pi * d * lsub * abs(vt)
        gx = kn * nx + kt * vt * tx
        gy = kn * ny + kt * vt * ty
        gz = kn * nz + kt * vt * tz
    F[i, 0] += ca * gx
    F[i, 1] += ca * gy
    F[i, 2] += ca * gz
    F[j, 0] += sc * gx
    F[j, 1] += sc * gy
    F[j, 2] += sc * gz
    return par[CA] * rho * par[AREA] * lsub, sc


@numba.njit(cache=True, error_model="numpy")
def body_submerged_fraction(z: float, par: np.ndarray) -> float:
    """``f_b = clip((z_w - z)/D + 1/2, 0, 1)``: linear over the body diameter."""
    f = (par[ZW] - z) / par[BODY_D] + 0.5
    if f < 0.0:
        return 0.0
    if f > 1.0:
        return 1.0
    return f


@numba.njit(cache=True, error_model="numpy")
def body_loads(
    x: np.ndarray,
    v: np.ndarray,
    j: int,
    t: float,
    par: np.ndarray,
    prof_d: np.ndarray,
    prof_f: np.ndarray,
    turb: np.ndarray,
    F: np.ndarray,
    madd: np.ndarray,
) -> None:
    """Add the loads (N) of the body at node ``j`` to ``F[j]`` and its added-mass diagonal (kg)
    to ``madd`` (3,)."""
    rho = par[RHO]
    g = par[GRAV]
    f = F[j]
    f[2] -= par[BODY_M] * g
    fb = body_submerged_fraction(x[j, 2], par)
    if fb <= 0.0:
        return
    f[2] += rho * par[BODY_V] * g * fb
    fac = flow_factor(par[ZW] - x[j, 2], prof_d, prof_f)
    rx = v[j, 0] - (-par[SPEED] * fac + turb[0])
    ry = v[j, 1] - turb[1]
    rz = v[j, 2] - turb[2]
    if par[BODY_SPHERE] > 0.5:
        vr = math.sqrt(rx * rx + ry * ry + rz * rz)
        k = -0.5 * rho * fb * par[BODY_CDA] * vr
        f[0] += k * rx
        f[1] += k * ry
        f[2] += k * rz
        madd[0] += fb * par[BODY_CA_AX]
        madd[1] += fb * par[BODY_CA_AX]
        madd[2] += fb * par[BODY_CA_AX]
        if par[BUFF_AMP] > 0.0:
            amp = 0.5 * rho * fb * vr * vr * par[BUFF_AMP]
            ph = par[BUFF_OMEGA] * t + par[BUFF_PHASE]
            f[1] += amp * par[BUFF_LAT] * math.cos(ph)
            f[2] += amp * math.sin(ph)
    else:
        f[0] += -0.5 * rho * fb * par[BODY_CDA] * abs(rx) * rx
        vc = math.sqrt(ry * ry + rz * rz)
        kc = -0.5 * rho * fb * par[BODY_CDX] * vc
        f[1] += kc * ry
        f[2] += kc * rz
        madd[0] += fb * par[BODY_CA_AX]
        madd[1] += fb * par[BODY_CA_CR]
        madd[2] += fb * par[BODY_CA_CR]
