"""The paper's motion metric: the minimum-area ellipse holding a fraction of the x-z positions.

An ellipse is ``E(c, A) = {p : (p - c)^T A (p - c) <= 1}`` with ``A`` symmetric positive
definite; its semi-axes are ``1/sqrt(eig(A))`` and its area ``pi / sqrt(det A)`` (m^2 when the
points are in m). The first semi-axis is the major one, ``angle_rad`` is its direction measured
from +x towards +z, wrapped to ``(-pi/2, pi/2]``.

Three ellipses are provided:

* :func:`enclosing_ellipse` - the exact minimum-area ellipse containing every point (Löwner-John
  ellipse), computed with the Khachiyan / Todd-Yildirim algorithm (weighted MVEE dual with
  Wolfe "away" steps) on an active set of points, then scaled so it contains all points exactly.
  Relative area error <= ``tol`` (default 1e-9) from the optimum.
* :func:`covariance_ellipse` - the chi-square confidence ellipse ``(p - mean)^T S^-1 (p - mean)
  <= k^2`` with ``k^2 = chi2_2(coverage) = -2 ln(1 - coverage)`` (exact quantile for 2 degrees of
  freedom). It holds ``coverage`` of the points only if they are Gaussian.
* :func:`min_area_ellipse` - the minimum-area ellipse holding at least ``h = ceil(coverage * N)``
  of the points (the minimum-volume-ellipsoid problem of robust statistics; combinatorial, so a
  real local optimisation over centre, shape and orientation):

  1. candidates: the covariance ellipse rescaled to hold exactly ``h`` points, a trimmed
     (MCD-style) covariance ellipse and a few random elemental starts;
  2. concentration steps: keep the ``h`` points of smallest distance in the current ellipse,
     replace it by the exact MVEE of those points (monotone: the new subset lies in the old
     ellipse, so its MVEE is no larger);
  3. peeling swaps: drop one (or, for search sets up to 5000 points, two) support points of the
     subset's MVEE, re-concentrate, keep if smaller;
  4. for large N the search runs on a random subsample; every candidate's centre and shape are
     then rescaled on ALL points so exactly ``h`` of them are inside, one more concentration step
     runs on all points, and the smallest candidate is returned.

  The result is never larger than the rescaled covariance ellipse (it is one of the candidates),
  which in turn is never larger than the chi-square ellipse whenever that one holds ``h`` points.
  Containment is verified by counting with the returned parameters (``n_inside >= h``).

Also: :func:`peak_to_peak`, :func:`rms`, :func:`reduction` and :func:`aligned_view` (the cloud
centred on its mean and rotated so the ellipse's major axis is horizontal, paper Figs 13/14).
"""

from __future__ import annotations

import math
from collections import OrderedDict
from collections.abc import Iterator
from contextlib import contextmanager
from contextvars import ContextVar
from dataclasses import dataclass, replace
from functools import lru_cache
from typing import Any

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

from tow_analysis.errors import AnalysisError

FloatArray = NDArray[np.float64]

#: Default fraction of points the metric ellipse must hold (paper: 95 %).
DEFAULT_COVERAGE = 0.95
#: Settling interval excluded from the metric by default, s (the ship motion starts abruptly at
#: t = 0): the one default of ``tow batch``, ``tow launch`` and ``tow report``.
DEFAULT_SETTLE_S = 10.0


def resolve_settle(requested: float | None, duration_s: float,
                   build_up_s: float = 0.0) -> tuple[float, str | None]:
    """The settling interval (s) to exclude from a run of ``duration_s`` s, and a warning.

    ``build_up_s`` is the run's ``sim.build_up_time`` (s): the ship motion is faded in over it
    (``tow_sim.build_up``), so the samples before it are a motion smaller than the one asked for,
    and an ellipse that includes them reads smaller than the sea's.

    ``requested`` None means the default: :data:`DEFAULT_SETTLE_S`, or the build-up when that is
    longer, shrunk to half the run (but never below the build-up; a warning says so) when the run
    is shorter than twice that. A requested interval is used as given, but must leave part of the
    run (:class:`EllipseError` otherwise, ``--settle``); one that ends inside the build-up gives a
    warning naming it. A build-up as long as the run leaves nothing to measure: EllipseError
    (``sim.build_up_time``).
    """
    if not (math.isfinite(build_up_s) and build_up_s >= 0.0):
        raise EllipseError(f"must be a number of seconds >= 0, got {build_up_s}", key="sim.build_up_time")
    if build_up_s > 0.0 and build_up_s >= duration_s:
        raise EllipseError(f"{build_up_s:g} s fades the motion in over the whole {duration_s:g} s run: "
                           "there is no full motion to measure; run longer or fade in faster",
                           key="sim.build_up_time")
    if requested is None:
        base = max(DEFAULT_SETTLE_S, build_up_s)
        if duration_s >= 2.0 * base:
            return base, None
        settle = max(0.5 * max(duration_s, 0.0), build_up_s)
        why = (f"the run is {duration_s:g} s, shorter than twice the default settling interval "
               f"({DEFAULT_SETTLE_S:g} s)" if build_up_s <= DEFAULT_SETTLE_S else
               f"the run is {duration_s:g} s, shorter than twice the motion's build-up "
               f"(sim.build_up_time = {build_up_s:g} s)")
        return settle, f"{why}: excluding the first {settle:g} s instead"
    if not (math.isfinite(requested) and requested >= 0.0):
        raise EllipseError(f"must be a number of seconds >= 0, got {requested}", key="--settle")
    if requested >= duration_s:
        raise EllipseError(f"{requested:g} s excludes the whole {duration_s:g} s run; settle less or "
                           "run longer", key="--settle")
    if requested < build_up_s:
        return float(requested), (
            f"--settle {requested:g} s ends inside the motion's build-up (sim.build_up_time = "
            f"{build_up_s:g} s): the ellipse includes the faded-in start and reads smaller than "
            f"the full motion's; settle at least {build_up_s:g} s")
    return float(requested), None


#: At most this many points take part in the search; the result is verified on all points.
SEARCH_SUBSAMPLE = 20_000
#: Search sets up to this size also try dropping pairs of support points (cost grows fast).
PAIR_MOVES_UP_TO = 5_000
#: Relative tolerance of the Khachiyan iteration inside the search (the final answer is polished).
MVEE_TOL = 1e-5


class EllipseError(AnalysisError, ValueError):
    """The points do not define an ellipse (too few, non-finite, collinear, bad coverage)."""


@dataclass(frozen=True)
class Ellipse:
    """An ellipse in the x-z plane and how many of the analysed points it holds.

    ``center`` [x, z] m; ``semi_axes`` (a, b) m with a >= b; ``angle_rad`` direction of ``a``
    from +x toward +z; ``area_m2 = pi a b``; ``coverage`` the fraction that was asked for;
    ``n_points`` points analysed, ``n_inside`` of them inside or on the boundary.
    ``method`` says which construction produced it.
    """

    center: tuple[float, float]
    semi_axes: tuple[float, float]
    angle_rad: float
    area_m2: float
    coverage: float
    n_points: int
    n_inside: int
    method: str = "min_area"
    #: Why the ellipse is degenerate (``method == "degenerate"``: the points lie on a line or
    #: a point, area 0), else "".
    note: str = ""

    @property
    def fraction_inside(self) -> float:
        """``n_inside / n_points``."""
        return self.n_inside / self.n_points if self.n_points else 0.0

    def rotation(self) -> FloatArray:
        """2x2 matrix whose columns are the unit major and minor axes."""
        c, s = math.cos(self.angle_rad), math.sin(self.angle_rad)
        return np.array([[c, -s], [s, c]])

    def shape_matrix(self) -> FloatArray:
        """``A`` of ``(p - c)^T A (p - c) <= 1``."""
        R = self.rotation()
        a, b = self._axes_nonzero()
        return R @ np.diag([1.0 / a**2, 1.0 / b**2]) @ R.T

    def _axes_nonzero(self) -> tuple[float, float]:
        """The semi-axes with a degenerate (zero) one replaced by 1e-12 of the other (or 1e-12 m),
        so that a segment or a point still has a finite shape matrix."""
        a, b = self.semi_axes
        a = a if a > 0.0 else 1e-12
        return a, (b if b > 0.0 else 1e-12 * a)

    def distance2(self, points: ArrayLike) -> FloatArray:
        """Squared normalised distance ``(u/a)^2 + (v/b)^2`` of each point (1 on the boundary)."""
        p = np.asarray(points, dtype=float).reshape(-1, 2)
        dx = p[:, 0] - self.center[0]
        dz = p[:, 1] - self.center[1]
        c, s = math.cos(self.angle_rad), math.sin(self.angle_rad)
        a, b = self._axes_nonzero()
        u = (c * dx + s * dz) / a
        v = (-s * dx + c * dz) / b
        return u * u + v * v

    def contains(self, points: ArrayLike) -> NDArray[np.bool_]:
        """Boolean mask of the points inside or on the ellipse."""
        return self.distance2(points) <= 1.0

    def boundary(self, n: int = 200) -> FloatArray:
        """``n`` points on the ellipse outline, (n, 2), for plotting."""
        t = np.linspace(0.0, 2.0 * math.pi, n)
        local = np.stack([self.semi_axes[0] * np.cos(t), self.semi_axes[1] * np.sin(t)], axis=1)
        return local @ self.rotation().T + np.asarray(self.center)

    def to_json(self) -> dict[str, object]:
        """The docs/design.md ``tow ellipse --json`` object (plus ``method``, ``fraction_inside``)."""
        return {
            "area_m2": self.area_m2,
            "coverage": self.coverage,
            "center": [self.center[0], self.center[1]],
            "semi_axes": [self.semi_axes[0], self.semi_axes[1]],
            "angle_rad": self.angle_rad,
            "n_points": self.n_points,
            "n_inside": self.n_inside,
            "method": self.method,
            "fraction_inside": self.fraction_inside,
            **({"note": self.note} if self.note else {}),
        }


# --------------------------------------------------------------------------------------------
# input checks


def validate_points(points: ArrayLike, *, minimum: int = 5) -> FloatArray:
    """(N, 2) float array of finite points, or :class:`EllipseError` saying what is wrong."""
    try:
        p = np.asarray(points, dtype=float)
    except (TypeError, ValueError) as exc:
        raise EllipseError(f"points are not numeric: {exc}") from exc
    if p.ndim != 2 or p.shape[1] != 2:
        raise EllipseError(f"points must have shape (N, 2) as x, z columns, got {p.shape}")
    bad = ~np.isfinite(p).all(axis=1)
    if bad.any():
        first = int(np.flatnonzero(bad)[0])
        raise EllipseError(
            f"{int(bad.sum())} of {len(p)} points are NaN or infinite (first at row {first}: "
            f"{p[first].tolist()}); drop them first"
        )
    if len(p) < minimum:
        raise EllipseError(f"an ellipse needs at least {minimum} points, got {len(p)}")
    return p


def _check_coverage(coverage: float) -> float:
    c = float(coverage)
    if not (0.0 < c <= 1.0) or not math.isfinite(c):
        raise EllipseError(f"coverage must be in (0, 1], got {coverage!r}")
    return c


def required_inside(n_points: int, coverage: float) -> int:
    """``h = ceil(coverage * N)``: how many points an ellipse of that coverage must hold."""
    return min(n_points, max(1, math.ceil(coverage * n_points - 1e-9)))


class DegenerateCloudError(EllipseError):
    """The points lie on a line or a single point: every ellipse holding them has area 0."""


def _check_not_collinear(p: FloatArray, what: str = "the points") -> None:
    cov = np.cov(p, rowvar=False)
    ev = np.linalg.eigvalsh(cov)
    if ev[-1] <= 0.0 or ev[0] <= 1e-12 * ev[-1]:
        spread = math.sqrt(max(ev[-1], 0.0))
        raise DegenerateCloudError(
            f"{what} lie on a line or a single point (spread {spread:.3g} m along it, "
            f"{math.sqrt(max(ev[0], 0.0)):.3g} m across): the ellipse area is zero"
        )


# --------------------------------------------------------------------------------------------
# the exact minimum-volume enclosing ellipse (MVEE)


@njit(cache=True)
def _distances_kernel(p: FloatArray, c0: float, c1: float, a00: float, a01: float, a11: float):
    n = p.shape[0]
    out = np.empty(n)
    for i in range(n):
        dx = p[i, 0] - c0
        dz = p[i, 1] - c1
        out[i] = a00 * dx * dx + 2.0 * a01 * dx * dz + a11 * dz * dz
    return out


def _distances(p: FloatArray, c: FloatArray, A: FloatArray) -> FloatArray:
    """``(p - c)^T A (p - c)`` for each row (compiled single pass over the points)."""
    return _distances_kernel(
        p, float(c[0]), float(c[1]), float(A[0, 0]), float(A[0, 1]), float(A[1, 1])
    )


@njit(cache=True)
def _take_rows(p: FloatArray, idx: NDArray[np.intp]) -> FloatArray:
    """``p[idx]`` for an (N, 2) array: the rows ``idx`` in that order, as a new C-contiguous
    array (a compiled gather; numpy's fancy indexing of rows costs ~10 ns a row)."""
    out = np.empty((idx.size, 2))
    for k in range(idx.size):
        out[k, 0] = p[idx[k], 0]
        out[k, 1] = p[idx[k], 1]
    return out


@njit(cache=True)
def _without(order: NDArray[np.intp], drop: NDArray[np.intp]) -> NDArray[np.intp]:
    """``order[~np.isin(order, drop)]``: the entries of ``order`` not in ``drop``, in order."""
    keep = np.ones(order.size, dtype=np.bool_)
    for k in range(order.size):
        for x in drop:
            if order[k] == x:
                keep[k] = False
    return order[keep]


def _area(A: FloatArray) -> float:
    det = float(A[0, 0] * A[1, 1] - A[0, 1] * A[1, 0])
    return math.pi / math.sqrt(det) if det > 0 else math.inf


@njit(cache=True)
def _khachiyan_kernel(p: FloatArray, tol: float, max_iter: int) -> tuple[FloatArray, float]:
    """Compiled Todd-Yildirim loop (see :func:`_khachiyan`): weights and accuracy reached.

    Each iteration's weight update ``u <- (1 - step) u + step e_idx`` (then a weight below 1e-14
    set to 0) is made as the next iteration's ``X`` sum reads ``u``: the very same operations on
    each weight, one pass fewer. The ``M_i`` are computed in a loop of their own (independent
    points: it vectorises) before the search for the largest and the smallest."""
    n = p.shape[0]
    x = p[:, 0].copy()
    z = p[:, 1].copy()
    u = np.full(n, 1.0 / n)
    M = np.empty(n)
    up = np.inf
    scale, step, idx = 1.0, 0.0, -1  # the update still to make to u (none yet)
    for _ in range(max_iter):
        # X = sum u_i q_i q_i^T with q = (x, z, 1); symmetric 3x3
        x00 = x01 = x02 = x11 = x12 = x22 = 0.0
        for i in range(n):
            w = u[i] * scale
            if i == idx:
                w += step
                if w < 1e-14:
                    w = 0.0
            u[i] = w
            a, b = x[i], z[i]
            x00 += w * a * a
            x01 += w * a * b
            x02 += w * a
            x11 += w * b * b
            x12 += w * b
            x22 += w
        c00 = x11 * x22 - x12 * x12
        c01 = x02 * x12 - x01 * x22
        c02 = x01 * x12 - x02 * x11
        det = x00 * c00 + x01 * c01 + x02 * c02
        if not det > 0.0:
            return u, -1.0
        c11 = x00 * x22 - x02 * x02
        c12 = x01 * x02 - x00 * x12
        c22 = x00 * x11 - x01 * x01
        for i in range(n):
            a, b = x[i], z[i]
            M[i] = (c00 * a * a + c11 * b * b + c22 + 2.0 * (c01 * a * b + c02 * a + c12 * b)) / det
        j = 0
        k = -1
        mj = -np.inf
        mk = np.inf
        for i in range(n):
            m = M[i]
            if m > mj:
                mj, j = m, i
            if u[i] > 0.0 and m < mk:
                mk, k = m, i
        up = mj / 3.0 - 1.0
        down = 1.0 - mk / 3.0
        if up <= tol and down <= tol:
            return u, up
        if up >= down:
            step = (mj - 3.0) / (3.0 * (mj - 1.0))
            idx = j
        else:
            step = (mk - 3.0) / (3.0 * (mk - 1.0))  # negative: move weight away from k
            step = max(step, -u[k] / (1.0 - u[k]))
            idx = k
        scale = 1.0 - step
    # max_iter ran out: the last update is made here
    if idx >= 0:
        for i in range(n):
            u[i] *= scale
        u[idx] += step
        if u[idx] < 1e-14:
            u[idx] = 0.0
    return u, up


def _khachiyan(
    p: FloatArray, tol: float, max_iter: int
) -> tuple[FloatArray, FloatArray, float]:
    """Todd-Yildirim (Khachiyan with away steps): weights ``u``, centre and accuracy reached.

    Dual: maximise ``log det X(u)``, ``X(u) = sum u_i q_i q_i^T`` over the simplex with
    ``q_i = (x_i, z_i, 1)``. With ``M_i = q_i^T X(u)^-1 q_i``, optimality is ``M_i <= 3`` for
    all i with equality on the support; the step toward (or away from) point j is
    ``lambda = (M_j - 3) / (3 (M_j - 1))``, limited so weights stay >= 0. Stops when
    ``max M <= 3 (1 + tol)`` and ``min_support M >= 3 (1 - tol)``: the ellipse is then within a
    factor ``(1 + tol)^(3/2)`` of the minimum area. The accuracy returned is ``max M / 3 - 1``
    (``<= tol`` unless ``max_iter`` ran out). The centre is ``sum u_i x_i``.
    """
    u, up = _khachiyan_kernel(np.ascontiguousarray(p, dtype=np.float64), tol, max_iter)
    if up < 0.0:
        raise DegenerateCloudError("the points lie on a line: the ellipse area is zero")
    return u, p.T @ u, float(up)


class _KeptAnswers:
    """The answers of :func:`_mvee_small` kept while one search runs (:func:`_kept_mvee_answers`),
    by input (dtype, shape, point bytes, tol, max_iter). A search solves the same point subsets
    again and again (its concentration and swap steps come back to them: about half the solves
    of a 60 s metric); the solve is a pure function of its input, so a kept answer is bit for bit
    the one a new solve gives. At most ``limit`` bytes of points are kept (oldest dropped)."""

    def __init__(self, limit: int = 32 * 2**20) -> None:
        self.answers: OrderedDict[tuple[Any, ...], tuple[FloatArray, FloatArray, FloatArray, float]]
        self.answers = OrderedDict()
        self.size = 0  # bytes of the kept inputs (the weights u are half as many again)
        self.limit = limit

    def keep(self, key: tuple[Any, ...], answer: tuple[FloatArray, FloatArray, FloatArray, float]) -> None:
        self.answers[key] = answer
        self.size += len(key[2])
        while self.size > self.limit and len(self.answers) > 1:
            old, _ = self.answers.popitem(last=False)
            self.size -= len(old[2])


#: The kept answers of the search running in this context (None: outside a search, none kept);
#: a context variable, so one search never answers from another's work.
_MVEE_KEPT: ContextVar[_KeptAnswers | None] = ContextVar("_MVEE_KEPT", default=None)


@contextmanager
def _kept_mvee_answers() -> Iterator[None]:
    """Keep :func:`_mvee_small`'s answers for the duration of one search (:class:`_KeptAnswers`)."""
    token = _MVEE_KEPT.set(_KeptAnswers())
    try:
        yield
    finally:
        _MVEE_KEPT.reset(token)


def _mvee_small(
    p: FloatArray, tol: float, max_iter: int
) -> tuple[FloatArray, FloatArray, FloatArray, float]:
    """Approximate MVEE of a small set by Khachiyan: centre c, shape A, weights u, accuracy
    (:func:`_mvee_small_solve`, or, within a search, its kept answer for the same input)."""
    kept = _MVEE_KEPT.get()
    if kept is None:
        return _mvee_small_solve(p, tol, max_iter)
    key = (p.dtype.str, p.shape, p.tobytes(), float(tol), int(max_iter))
    hit = kept.answers.get(key)
    if hit is None:
        hit = _mvee_small_solve(p, tol, max_iter)  # a degenerate set raises, and is not kept
        kept.keep(key, hit)
    c, A, u, reached = hit
    return c.copy(), A.copy(), u.copy(), reached


def _mvee_small_solve(
    p: FloatArray, tol: float, max_iter: int
) -> tuple[FloatArray, FloatArray, FloatArray, float]:
    """The solve of :func:`_mvee_small`."""
    u, c, reached = _khachiyan(p, tol, max_iter)
    d = p - c
    S = (d * u[:, None]).T @ d
    det = float(S[0, 0] * S[1, 1] - S[0, 1] ** 2)
    if not det > 1e-300:
        raise DegenerateCloudError("the points lie on a line: the ellipse area is zero")
    A = np.linalg.inv(S) / 2.0
    return c, A, u, reached


def _seed_indices(p: FloatArray, n_dir: int = 16, n_pool: int = 4096) -> NDArray[np.intp]:
    """A first active set: extreme points in ``n_dir`` directions of a random pool of points."""
    pool = _seed_pool(len(p), n_pool)
    return _extreme_rows(_take_rows(p, pool) @ _seed_directions(n_dir), pool)


@njit(cache=True)
def _extreme_rows(proj: FloatArray, pool: NDArray[np.intp]) -> NDArray[np.intp]:
    """``np.unique(pool[np.concatenate([proj.argmax(axis=0), proj.argmin(axis=0)])])``: per
    direction (a column of ``proj``) the first row of the largest and of the smallest projection
    (numpy's rule: the first NaN if there is one), as sorted unique ``pool`` entries; one pass."""
    n, m = proj.shape
    hi = np.zeros(m, dtype=np.intp)
    lo = np.zeros(m, dtype=np.intp)
    vhi = proj[0].copy()
    vlo = proj[0].copy()
    for i in range(1, n):
        for j in range(m):
            v = proj[i, j]
            if not v <= vhi[j] and not np.isnan(vhi[j]):  # larger, or the first NaN
                vhi[j], hi[j] = v, i
            if not v >= vlo[j] and not np.isnan(vlo[j]):
                vlo[j], lo[j] = v, i
    return np.unique(pool[np.concatenate((hi, lo))])


@lru_cache(maxsize=64)
def _seed_pool(n: int, n_pool: int) -> NDArray[np.intp]:
    """The pool of :func:`_seed_indices` for ``n`` points: all of them, or ``n_pool`` drawn by a
    generator seeded with ``n``. A function of ``n`` alone, so made once per size (read-only)."""
    pool = np.arange(n) if n <= n_pool else np.random.default_rng(n).choice(n, n_pool, False)
    pool.flags.writeable = False
    return pool


@lru_cache(maxsize=8)
def _seed_directions(n_dir: int) -> FloatArray:
    """(2, n_dir / 2) unit directions over half a turn for :func:`_seed_indices` (read-only)."""
    ang = np.linspace(0.0, math.pi, n_dir // 2, endpoint=False)
    directions = np.stack([np.cos(ang), np.sin(ang)])
    directions.flags.writeable = False
    return directions


def _mvee(
    p: FloatArray, tol: float = MVEE_TOL, max_iter: int = 2_000
) -> tuple[FloatArray, FloatArray, NDArray[np.intp], float]:
    """MVEE of all of ``p`` (any size): centre, shape ``A``, support indices, accuracy reached.

    Active set: solve on a small working set, add the points that fall outside, repeat until no
    point lies outside by more than the solver tolerance (the working set only grows, so this
    ends); finally scale ``A`` so that the largest distance over ALL points is exactly 1, so
    every point is provably inside whatever the solver's accuracy.
    """
    n = len(p)
    work = np.arange(n) if n <= 64 else _seed_indices(p)
    while True:
        c, A, u, reached = _mvee_small(_take_rows(p, work), tol, max_iter)
        d = _distances(p, c, A)
        # working-set points have d <= 1 + 1.5 * reached; only worse ones are really outside
        outside = _outside(d, 1.0 + 2.0 * max(tol, reached), work)
        if outside.size == 0:
            break
        if outside.size > 64:
            outside = outside[np.argpartition(d[outside], -64)[-64:]]
        work = _union(work, outside)
    A = A / float(d.max())
    return c, A, work[u > 1e-6], reached


@njit(cache=True)
def _outside(d: FloatArray, threshold: float, work: NDArray[np.intp]) -> NDArray[np.intp]:
    """``np.setdiff1d(np.flatnonzero(d > threshold), work)``: the points beyond ``threshold``
    that are not in the working set, ascending."""
    in_work = np.zeros(d.size, dtype=np.bool_)
    for w in work:
        in_work[w] = True
    count = 0
    for i in range(d.size):
        if d[i] > threshold and not in_work[i]:
            count += 1
    out = np.empty(count, dtype=np.intp)
    count = 0
    for i in range(d.size):
        if d[i] > threshold and not in_work[i]:
            out[count] = i
            count += 1
    return out


@njit(cache=True)
def _union(a: NDArray[np.intp], b: NDArray[np.intp]) -> NDArray[np.intp]:
    """``np.union1d(a, b)``: the sorted unique entries of both."""
    return np.unique(np.concatenate((a, b)))


def _barrier_mvee(p: FloatArray, gap: float = 1e-11) -> tuple[FloatArray, FloatArray]:
    """Exact MVEE of a few points by a log-barrier Newton method on the primal problem.

    ``min -log det L`` over symmetric ``L`` and ``b`` subject to ``|L x_i + b| <= 1``; the
    ellipse is ``A = L^2``, ``c = -L^-1 b``. Barrier ``-t log det L - sum log(1 - |L x_i + b|^2)``,
    ``t`` multiplied by 20 until the duality gap ``n / t`` (relative area) is below ``gap``.
    Used to polish Khachiyan's answer on its near-active points, where that method can stall.
    """
    n = len(p)
    Ja = np.zeros((n, 5))
    Ja[:, 0], Ja[:, 1], Ja[:, 3] = p[:, 0], p[:, 1], 1.0
    Jb = np.zeros((n, 5))
    Jb[:, 1], Jb[:, 2], Jb[:, 4] = p[:, 0], p[:, 1], 1.0
    c = p.mean(axis=0)
    A = np.linalg.inv(np.cov(p, rowvar=False))
    A = A / (float(_distances(p, c, A).max()) * 1.5)
    w, V = np.linalg.eigh(A)
    L = V @ np.diag(np.sqrt(w)) @ V.T
    bv = -L @ c
    z = np.array([L[0, 0], L[0, 1], L[1, 1], bv[0], bv[1]])
    d2 = np.array([[0.0, 0.0, 1.0], [0.0, -2.0, 0.0], [1.0, 0.0, 0.0]])

    def phi(z: FloatArray, t: float) -> float:
        ra, rb = Ja @ z, Jb @ z
        s = 1.0 - ra * ra - rb * rb
        det = z[0] * z[2] - z[1] ** 2
        if det <= 0.0 or z[0] <= 0.0 or (s <= 0.0).any():
            return math.inf
        return -t * math.log(det) - float(np.log(s).sum())

    t = 1.0
    for _ in range(40):
        final = n / t < gap
        for _ in range(60):
            ra, rb = Ja @ z, Jb @ z
            invs = 1.0 / (1.0 - ra * ra - rb * rb)
            gi = 2.0 * (Ja * ra[:, None] + Jb * rb[:, None])
            g = (gi * invs[:, None]).sum(axis=0)
            H = 2.0 * ((Ja * invs[:, None]).T @ Ja + (Jb * invs[:, None]).T @ Jb)
            H += (gi * (invs * invs)[:, None]).T @ gi
            det = z[0] * z[2] - z[1] ** 2
            dD = np.array([z[2], -2.0 * z[1], z[0]])
            g[:3] -= t * dD / det
            H[:3, :3] += t * (np.outer(dD, dD) / det**2 - d2 / det)
            try:
                step = -np.linalg.solve(H, g)
            except np.linalg.LinAlgError:
                break
            decrement = -float(g @ step)
            if decrement / 2.0 < (1e-14 if final else 1e-3):
                break
            f0, a = phi(z, t), 1.0
            while a > 1e-14 and phi(z + a * step, t) > f0 - 0.25 * a * decrement:
                a *= 0.5
            z = z + a * step
        if final:
            break
        t *= 20.0
    L = np.array([[z[0], z[1]], [z[1], z[2]]])
    return -np.linalg.solve(L, z[3:]), L @ L


def _mvee_exact(p: FloatArray) -> tuple[FloatArray, FloatArray]:
    """MVEE to near machine precision: Khachiyan to 1e-10; if it stalls (degenerate supports),
    a barrier polish on its near-active points.

    Either answer is scaled to hold all of ``p`` exactly; the smaller one is returned.
    """
    c, A, _, reached = _mvee(p, 1e-10, 20_000)
    if reached <= 1e-10:
        return c, A  # converged: area within a factor (1 + 1e-10)^(3/2) of the minimum
    d = _distances(p, c, A)
    near = np.flatnonzero(d >= 1.0 - 1e-3)
    if near.size > 48:  # keep the outermost point in each of 48 angular sectors
        w, V = np.linalg.eigh(A)
        local = (p[near] - c) @ V * np.sqrt(w)
        sector = ((np.arctan2(local[:, 1], local[:, 0]) + math.pi) / (2 * math.pi) * 48).astype(int)
        order = np.lexsort((-d[near], sector))
        first = np.ones(order.size, dtype=bool)
        first[1:] = sector[order][1:] != sector[order][:-1]
        near = near[order[first]]
    if near.size >= 3:
        try:
            c2, A2 = _barrier_mvee(p[near])
        except (np.linalg.LinAlgError, ValueError):
            return c, A
        if np.isfinite(A2).all() and np.isfinite(c2).all():
            d2 = _distances(p, c2, A2)
            A2 = A2 / float(d2.max())
            if _area(A2) < _area(A):
                return c2, A2
    return c, A


# --------------------------------------------------------------------------------------------
# building Ellipse values


def _whitened(p: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """``q = L^-1 (p - m)`` with ``m`` the mean and ``L L^T`` the covariance: (q, m, L)."""
    m = p.mean(axis=0)
    L = np.linalg.cholesky(np.cov(p, rowvar=False))
    q = np.linalg.solve(L, (p - m).T).T
    return np.ascontiguousarray(q), m, L


def _unwhiten(
    c: FloatArray, A: FloatArray, m: FloatArray, L: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Ellipse ``(q - c)^T A (q - c) <= 1`` in whitened coordinates back to the points' frame."""
    Li = np.linalg.inv(L)
    return m + L @ c, Li.T @ A @ Li


def _from_matrix(
    c: FloatArray, A: FloatArray, coverage: float, n_points: int, n_inside: int, method: str
) -> Ellipse:
    ev, vec = np.linalg.eigh(A)  # ascending: the smallest eigenvalue is the major axis
    a, b = 1.0 / math.sqrt(ev[0]), 1.0 / math.sqrt(ev[1])
    angle = math.atan2(vec[1, 0], vec[0, 0])
    if angle > math.pi / 2:
        angle -= math.pi
    elif angle <= -math.pi / 2:
        angle += math.pi
    return Ellipse(
        center=(float(c[0]), float(c[1])),
        semi_axes=(a, b),
        angle_rad=angle,
        area_m2=math.pi * a * b,
        coverage=coverage,
        n_points=n_points,
        n_inside=n_inside,
        method=method,
    )


def _verified(e: Ellipse, p: FloatArray, h: int) -> Ellipse:
    """Count the points inside ``e`` with its own parameters; grow it by rounding if needed."""
    for _ in range(10):
        d = e.distance2(p)
        n_in = int(np.count_nonzero(d <= 1.0))
        if n_in >= h:
            return replace(e, n_inside=n_in)
        r2 = float(np.partition(d, h - 1)[h - 1]) * (1.0 + 1e-14)
        g = math.sqrt(r2)
        e = replace(
            e,
            semi_axes=(e.semi_axes[0] * g, e.semi_axes[1] * g),
            area_m2=e.area_m2 * r2,
        )
    raise AssertionError("ellipse containment could not be verified")  # pragma: no cover


def _rescale(p: FloatArray, h: int, c: FloatArray, A: FloatArray) -> tuple[FloatArray, float]:
    """Scale ``A`` so exactly the ``h`` nearest points of ``p`` are inside; (A, area)."""
    d = _distances(p, c, A)
    r2 = float(np.partition(d, h - 1)[h - 1])
    if r2 <= 0.0:
        return A, 0.0
    A2 = A / r2
    return A2, _area(A2)


# --------------------------------------------------------------------------------------------
# public API


def enclosing_ellipse(points: ArrayLike) -> Ellipse:
    """Exact minimum-area ellipse containing every point (100 % coverage).

    Raises :class:`EllipseError` for fewer than 5 points, non-finite values or collinear points.
    """
    p = validate_points(points)
    _check_not_collinear(p)
    q, m, L = _whitened(p)
    c, A = _unwhiten(*_mvee_exact(q), m, L)
    e = _from_matrix(c, A, 1.0, len(p), len(p), "enclosing")
    return _verified(e, p, len(p))


def covariance_ellipse(points: ArrayLike, coverage: float = DEFAULT_COVERAGE) -> Ellipse:
    """Chi-square confidence ellipse: mean, sample covariance, ``k^2 = -2 ln(1 - coverage)``.

    ``n_inside`` counts how many points it actually holds (exactly ``coverage`` only for Gaussian
    data). ``coverage = 1`` is undefined for this ellipse and raises :class:`EllipseError`.
    """
    cov_frac = _check_coverage(coverage)
    if cov_frac >= 1.0:
        raise EllipseError("the chi-square ellipse has no 100 % level; use enclosing_ellipse")
    p = validate_points(points)
    _check_not_collinear(p)
    mean = p.mean(axis=0)
    S = np.cov(p, rowvar=False)
    k2 = -2.0 * math.log1p(-cov_frac)
    A = np.linalg.inv(S) / k2
    n_in = int(np.count_nonzero(_distances(p, mean, A) <= 1.0))
    e = _from_matrix(mean, A, cov_frac, len(p), n_in, "covariance_chi2")
    return replace(e, n_inside=int(np.count_nonzero(e.contains(p))))


def scaled_covariance_ellipse(points: ArrayLike, coverage: float = DEFAULT_COVERAGE) -> Ellipse:
    """The covariance-shaped ellipse about the mean, scaled to hold exactly ``ceil(cN)`` points.

    The smallest ellipse of the covariance's centre, shape and orientation with that coverage,
    so never larger than the chi-square ellipse when the latter holds as many points.
    """
    cov_frac = _check_coverage(coverage)
    p = validate_points(points)
    _check_not_collinear(p)
    h = required_inside(len(p), cov_frac)
    mean = p.mean(axis=0)
    A, _ = _rescale(p, h, mean, np.linalg.inv(np.cov(p, rowvar=False)))
    e = _from_matrix(mean, A, cov_frac, len(p), h, "covariance_scaled")
    return _verified(e, p, h)


def _concentrate(
    p: FloatArray, h: int, c: FloatArray, A: FloatArray, max_steps: int
) -> tuple[FloatArray, FloatArray, float, NDArray[np.intp], NDArray[np.intp]]:
    """Concentration steps from (c, A); returns c, A (h-th distance = 1), area, subset, support."""
    A, area = _rescale(p, h, c, A)
    subset = np.argpartition(_distances(p, c, A), h - 1)[:h]
    support = subset[:0]
    for _ in range(max_steps):
        c2, A2, sup, _ = _mvee(_take_rows(p, subset))  # EllipseError: h points on a line, area zero
        A2, area2 = _rescale(p, h, c2, A2)
        if not area2 < area * (1.0 - 1e-12):
            if support.size == 0:
                support = subset[sup]
            break
        c, A, area = c2, A2, area2
        support = subset[sup]
        subset = np.argpartition(_distances(p, c, A), h - 1)[:h]
    return c, A, area, subset, support


def _peel(
    p: FloatArray, h: int, c: FloatArray, A: FloatArray, area: float, rounds: int
) -> tuple[FloatArray, FloatArray, float]:
    """Swap moves: drop one support point (or two, for small sets) of the subset's MVEE,
    re-concentrate, keep the first move that gives a smaller ellipse; repeat until none does."""
    for _ in range(rounds):
        d = _distances(p, c, A)
        order = np.argpartition(d, h - 1)[:h]
        _, _, sup, _ = _mvee(_take_rows(p, order))
        improved = False
        support = order[sup]
        moves = [[s] for s in support]
        if len(p) <= PAIR_MOVES_UP_TO:  # dropping two at once escapes more local optima
            moves += [[a, b] for i, a in enumerate(support) for b in support[i + 1 :]]
        for drop in moves:
            rest = _without(order, np.asarray(drop, dtype=np.intp))
            try:
                c2, A2, _, _ = _mvee(_take_rows(p, rest))
            except EllipseError:
                continue  # fewer than h points on a line; adding some back is not degenerate
            c2, A2, area2, _, _ = _concentrate(p, h, c2, A2, max_steps=20)
            if area2 < area * (1.0 - 1e-9):
                c, A, area = c2, A2, area2
                improved = True
                break
        if not improved:
            break
    return c, A, area


def _starts(p: FloatArray, h: int, rng: np.random.Generator, n_random: int) -> list[tuple]:
    """Initial (centre, shape) pairs: covariance, trimmed covariance (C-steps), random subsets."""
    mean = p.mean(axis=0)
    S = np.cov(p, rowvar=False)
    starts = [(mean, np.linalg.inv(S))]
    # MCD-style C-steps: covariance of the h nearest points under the current covariance
    c, Si = mean, np.linalg.inv(S)
    for _ in range(5):
        q = _take_rows(p, np.argpartition(_distances(p, c, Si), h - 1)[:h])
        Sq = np.cov(q, rowvar=False)
        if np.linalg.det(Sq) <= 0:
            break
        c, Si = q.mean(axis=0), np.linalg.inv(Sq)
    starts.append((c, Si))
    # random elemental starts (FAST-MCD style), screened cheaply by their rescaled area
    n = len(p)
    pool: list[tuple[float, FloatArray, FloatArray]] = []
    for _ in range(n_random):
        idx = rng.choice(n, size=min(n, 6), replace=False)
        q = p[idx]
        Sq = np.cov(q, rowvar=False)
        if np.linalg.det(Sq) <= 1e-18 * max(np.trace(Sq) ** 2, 1e-300):
            continue
        cq, Aq = q.mean(axis=0), np.linalg.inv(Sq)
        for _ in range(2):  # two cheap C-steps
            ps = _take_rows(p, np.argpartition(_distances(p, cq, Aq), h - 1)[:h])
            Sq = np.cov(ps, rowvar=False)
            if np.linalg.det(Sq) <= 0:
                break
            cq, Aq = ps.mean(axis=0), np.linalg.inv(Sq)
        A2, area = _rescale(p, h, cq, Aq)
        pool.append((area, cq, A2))
    pool.sort(key=lambda t: t[0])
    starts.extend((cq, Aq) for _, cq, Aq in pool[:2])
    return starts


def min_area_ellipse(
    points: ArrayLike,
    coverage: float = DEFAULT_COVERAGE,
    *,
    subsample: int = SEARCH_SUBSAMPLE,
    n_random: int = 8,
    seed: int = 0,
) -> Ellipse:
    """Minimum-area ellipse holding at least ``ceil(coverage * N)`` of the points (paper metric).

    ``coverage = 1`` gives :func:`enclosing_ellipse`. The search is deterministic for a given
    ``seed``. The returned ellipse holds ``n_inside >= ceil(coverage * N)`` of ALL points (counted
    with its own parameters) and its area is never larger than :func:`scaled_covariance_ellipse`.
    Raises :class:`EllipseError` for fewer than 5 points, non-finite values, collinear points,
    a bad coverage, or when the required fraction of points lies on a line (area zero).
    """
    cov_frac = _check_coverage(coverage)
    p = validate_points(points)
    if cov_frac >= 1.0:
        return enclosing_ellipse(p)
    _check_not_collinear(p)
    n = len(p)
    h = required_inside(n, cov_frac)
    if h < 5:
        raise EllipseError(
            f"coverage {cov_frac} of {n} points keeps only {h}; an ellipse needs at least 5"
        )
    rng = np.random.default_rng(seed)
    # affine equivariance: solve for well-conditioned points (zero mean, unit covariance)
    p_orig, (p, m, L) = p, _whitened(p)
    # search on (a subsample of) the points
    if n > subsample:
        q = p[rng.choice(n, size=subsample, replace=False)]
    else:
        q = p
    hq = required_inside(len(q), cov_frac)
    try:
        with _kept_mvee_answers():
            return _min_area_search(p, p_orig, q, n, h, hq, cov_frac, rng, n_random, m, L)
    except EllipseError as exc:
        if str(exc).startswith(f"{h} of the"):
            raise
        raise DegenerateCloudError(
            f"{h} of the {n} points ({cov_frac:.0%}) lie on a line or a point: the area is zero"
        ) from exc


def _min_area_search(
    p: FloatArray,
    p_orig: FloatArray,
    q: FloatArray,
    n: int,
    h: int,
    hq: int,
    cov_frac: float,
    rng: np.random.Generator,
    n_random: int,
    m: FloatArray,
    L: FloatArray,
) -> Ellipse:
    """Steps 1-4 of :func:`min_area_ellipse` on whitened points ``p`` (``q`` the search set)."""
    found: list[tuple[FloatArray, FloatArray]] = []
    best_area = math.inf
    best: tuple[FloatArray, FloatArray] | None = None
    for c0, A0 in _starts(q, hq, rng, n_random):
        c, A, area, _, _ = _concentrate(q, hq, c0, A0, max_steps=50)
        found.append((c, A))
        if area < best_area:
            best_area, best = area, (c, A)
    if best is not None and best_area > 0.0:
        c, A, _ = _peel(q, hq, best[0], best[1], best_area, rounds=10)
        found.append((c, A))
    # verify every candidate on ALL points: rescale to hold exactly h of them
    mean = p.mean(axis=0)
    cands: list[tuple[float, FloatArray, FloatArray, str]] = []
    A_cov, area_cov = _rescale(p, h, mean, np.linalg.inv(np.cov(p, rowvar=False)))
    cands.append((area_cov, mean, A_cov, "covariance_scaled"))
    for c, A in found:
        A2, area2 = _rescale(p, h, c, A)
        cands.append((area2, c, A2, "min_area"))
    cands.sort(key=lambda t: t[0])
    area, c, A, method = cands[0]
    if n > len(q) and area > 0.0:  # polish with concentration steps on all the points
        c2, A2, area2, _, _ = _concentrate(p, h, c, A, max_steps=3)
        if area2 < area:
            area, c, A, method = area2, c2, A2, "min_area"
    if area > 0.0 and math.isfinite(area):  # exact MVEE of the final subset
        subset = np.argpartition(_distances(p, c, A), h - 1)[:h]
        c2, A2 = _mvee_exact(_take_rows(p, subset))
        A2, area2 = _rescale(p, h, c2, A2)
        if area2 < area:
            area, c, A, method = area2, c2, A2, "min_area"
    if not area > 0.0 or not math.isfinite(area):
        raise DegenerateCloudError(
            f"{h} of the {n} points ({cov_frac:.0%}) lie on a line or a point: the area is zero"
        )
    c, A = _unwhiten(c, A, m, L)
    e = _from_matrix(c, A, cov_frac, n, h, method)
    if e.semi_axes[1] < 1e-7 * e.semi_axes[0]:
        raise DegenerateCloudError(
            f"{h} of the {n} points ({cov_frac:.0%}) lie on a line or a point: the area is zero "
            f"(best ellipse {e.semi_axes[0]:.3g} m by {e.semi_axes[1]:.3g} m)"
        )
    return _verified(e, p_orig, h)


def metric_ellipse(points: ArrayLike, coverage: float = DEFAULT_COVERAGE, **options: Any) -> Ellipse:
    """The paper's metric as a total function: :func:`min_area_ellipse` (``coverage`` < 1) or
    :func:`enclosing_ellipse` (1), and for a degenerate cloud (a body that does not move, or moves
    along a line) the zero-area ellipse of the segment it spans, ``method = "degenerate"``, with
    the reason in ``note``. That is the ideal result, not an error. Other bad input (no points,
    NaN, a coverage out of range) still raises :class:`EllipseError`."""
    try:
        return min_area_ellipse(points, coverage, **options)
    except DegenerateCloudError as exc:
        return degenerate_ellipse(points, coverage, note=str(exc))


def degenerate_ellipse(points: ArrayLike, coverage: float = DEFAULT_COVERAGE, note: str = "") -> Ellipse:
    """The zero-area ellipse of points on a line or a point: centre the mean (m), major semi-axis
    half the spread along the principal direction (m), minor semi-axis 0, area 0; every point
    counts as inside."""
    p = validate_points(points)
    _, vecs = np.linalg.eigh(np.cov(p, rowvar=False))
    major = vecs[:, -1]  # principal direction (any unit vector for a single point)
    c = p.mean(axis=0)
    along = (p - c) @ major
    lo, hi = float(along.min()), float(along.max())
    mid = c + major * 0.5 * (lo + hi)
    angle = math.atan2(float(major[1]), float(major[0]))
    n = len(p)
    return Ellipse((float(mid[0]), float(mid[1])), (0.5 * (hi - lo), 0.0), angle, 0.0,
                   _check_coverage(coverage), n, n,
                   method="degenerate", note=note or "the points lie on a line or a point: area 0")


# --------------------------------------------------------------------------------------------
# companions of the metric


def peak_to_peak(values: ArrayLike) -> FloatArray:
    """``max - min`` per column (m for positions), ignoring NaN."""
    v = np.asarray(values, dtype=float)
    return np.nanmax(v, axis=0) - np.nanmin(v, axis=0)


def rms(values: ArrayLike) -> FloatArray:
    """Root-mean-square deviation from the mean per column, ``sqrt(mean((v - mean v)^2))``."""
    v = np.asarray(values, dtype=float)
    return np.sqrt(np.nanmean((v - np.nanmean(v, axis=0)) ** 2, axis=0))


def reduction(value: float, reference: float) -> float:
    """Fractional reduction against a reference run: ``1 - value / reference`` (0.97 = 97 %).

    NaN when the reference is zero or not finite.
    """
    if not math.isfinite(reference) or reference == 0.0:
        return math.nan
    return 1.0 - value / reference


def aligned_view(points: ArrayLike, ellipse: Ellipse) -> tuple[FloatArray, Ellipse]:
    """Paper Figs 13/14: points centred on their mean, rotated so the major axis is along +x.

    Returns the transformed (N, 2) points and the ellipse in that frame (angle 0). NaN rows are
    dropped.
    """
    p = np.asarray(points, dtype=float).reshape(-1, 2)
    p = p[np.isfinite(p).all(axis=1)]
    mean = p.mean(axis=0)
    R = ellipse.rotation()
    local = (p - mean) @ R  # coordinates along (major, minor)
    centre = (np.asarray(ellipse.center) - mean) @ R
    return local, replace(ellipse, center=(float(centre[0]), float(centre[1])), angle_rad=0.0)
