"""The metric's compiled helpers against the numpy expressions they stand for, bit for bit.

The metric must not change by a single bit when a numpy step is replaced by a compiled loop, so
each helper is compared with ``==`` on the bytes (index order included) on random input with
ties, duplicates and, where numpy defines an answer for them, NaNs.
"""

from __future__ import annotations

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
