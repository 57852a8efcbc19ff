"""The metric's compiled helpers against the numpy expressions they stand for, bit for bit.

The metric must not change by a single bit when a numpy step is replaced by a compiled loop, so
each helper is compared with ``==`` on the bytes (index order included) on random input with
ties, duplicates and, where numpy defines an answer for them, NaNs.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from tow_analysis import ellipse as el


def rounded_cloud(rng: np.random.Generator, n: int) -> np.ndarray:
    """(n, 2) points on a coarse grid: many equal coordinates and projections (ties)."""
    return np.round(rng.standard_normal((n, 2)) * 3.0) / 2.0


@pytest.mark.parametrize("seed", range(5))
def test_take_rows_is_fancy_indexing(seed: int) -> None:
    rng = np.random.default_rng(seed)
    p = rng.standard_normal((int(rng.integers(1, 3000)), 2))
    idx = rng.integers(0, len(p), int(rng.integers(0, 5000)))
    got = el._take_rows(p, idx)
    want = p[idx]
    assert got.shape == want.shape and got.flags.c_contiguous
    assert got.tobytes() == want.tobytes()


@pytest.mark.parametrize("seed", range(5))
def test_without_is_isin_complement(seed: int) -> None:
    rng = np.random.default_rng(seed)
    order = rng.permutation(4000)[: int(rng.integers(1, 4000))]
    drop = rng.choice(order, size=int(rng.integers(0, 4)), replace=False)
    drop = np.append(drop, 5000)  # an entry not in order drops nothing
    assert el._without(order, drop).tobytes() == order[~np.isin(order, drop)].tobytes()


@pytest.mark.parametrize("seed", range(5))
def test_outside_and_union_are_setdiff1d_and_union1d(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 5000))
    d = np.round(rng.exponential(1.0, n), 2)  # ties at the threshold
    d[rng.integers(0, n, 3)] = np.nan  # never outside
    work = np.unique(rng.integers(0, n, int(rng.integers(1, 40))))
    threshold = 1.5
    want = np.setdiff1d(np.flatnonzero(d > threshold), work, assume_unique=True)
    got = el._outside(d, threshold, work)
    assert got.dtype == want.dtype and got.tobytes() == want.tobytes()
    extra = rng.permutation(n)[: int(rng.integers(0, 70))]  # unsorted, as after argpartition
    extra = np.setdiff1d(extra, work)[rng.permutation(np.setdiff1d(extra, work).size)]
    assert el._union(work, extra).tobytes() == np.union1d(work, extra).tobytes()


@pytest.mark.parametrize("seed", range(6))
def test_extreme_rows_are_first_argmax_and_argmin(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 5000))
    p = rounded_cloud(rng, n)
    pool = el._seed_pool(n, 4096)
    proj = p[pool] @ el._seed_directions(16)
    if seed % 3 == 2:  # numpy's rule for NaN: the first NaN is both the max and the min
        proj[rng.integers(0, len(pool), 4), rng.integers(0, proj.shape[1], 4)] = np.nan
    want = np.unique(pool[np.concatenate([proj.argmax(axis=0), proj.argmin(axis=0)])])
    assert el._extreme_rows(proj, pool).tobytes() == want.tobytes()


def todd_yildirim(p: np.ndarray, tol: float, max_iter: int) -> tuple[list[float], float]:
    """The loop of ``_khachiyan``'s docstring in plain Python floats, one step after another as
    written there (weights, accuracy reached; -1 for a degenerate set)."""
    n = len(p)
    pts = [(float(a), float(b)) for a, b in p]
    u = [1.0 / n] * n
    up = math.inf
    for _ in range(max_iter):
        x00 = x01 = x02 = x11 = x12 = x22 = 0.0
        for (a, b), w in zip(pts, u, strict=True):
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
        M = [(c00 * a * a + c11 * b * b + c22 + 2.0 * (c01 * a * b + c02 * a + c12 * b)) / det
             for a, b in pts]
        j, mj = 0, -math.inf
        k, mk = -1, math.inf
        for i, m in enumerate(M):
            if m > mj:
                mj, j = m, i
            if u[i] > 0.0 and m < mk:
                mk, k = m, i
        up = mj / 3.0 - 1.0
        down = 1.0 - mk / 3.0
        if up <= tol and down <= tol:
            break
        if up >= down:
            step, idx = (mj - 3.0) / (3.0 * (mj - 1.0)), j
        else:
            step, idx = max((mk - 3.0) / (3.0 * (mk - 1.0)), -u[k] / (1.0 - u[k])), k
        u = [w * (1.0 - step) for w in u]
        u[idx] += step
        if u[idx] < 1e-14:
            u[idx] = 0.0
    return u, up


@pytest.mark.parametrize("seed", range(8))
def test_khachiyan_kernel_is_the_plain_loop(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = int(rng.integers(4, 24))
    p = rng.standard_normal((n, 2)) @ rng.standard_normal((2, 2))
    if seed % 4 == 3:
        p = rounded_cloud(rng, n)  # ties among the M_i
    for tol, max_iter in ((1e-5, 1), (1e-5, 2), (1e-5, 400), (1e-2, 400), (1e-12, 150)):
        u, up = el._khachiyan_kernel(p, tol, max_iter)
        u_ref, up_ref = todd_yildirim(p, tol, max_iter)
        assert u.tobytes() == np.array(u_ref).tobytes() and repr(up) == repr(up_ref)


def test_khachiyan_kernel_reports_a_degenerate_set() -> None:
    p = np.column_stack([np.arange(6.0), 2.0 * np.arange(6.0)])
    u, up = el._khachiyan_kernel(p, 1e-5, 100)
    u_ref, up_ref = todd_yildirim(p, 1e-5, 100)
    assert up == up_ref == -1.0 and u.tobytes() == np.array(u_ref).tobytes()
