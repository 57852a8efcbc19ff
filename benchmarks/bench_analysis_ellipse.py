"""Benchmark: the 95 % minimum-area ellipse (and the 100 % one) on one million points.

Target (issue 5): one million points in under 2 s. Prints the time of each case, the area, the
covariance-ellipse area for comparison, and checks containment by counting all points.
Run: ``.venv/bin/python benchmarks/bench_analysis_ellipse.py``.
"""

from __future__ import annotations

import math
import time

import numpy as np

from tow_analysis.ellipse import (
    enclosing_ellipse,
    min_area_ellipse,
    required_inside,
    scaled_covariance_ellipse,
)

N = 1_000_000
TARGET_S = 2.0


def cases(rng: np.random.Generator) -> dict[str, np.ndarray]:
    t = np.linspace(0.0, 2000.0, N)
    liss = np.stack([2.0 * np.sin(t), 0.7 * np.sin(t + 0.6)], axis=1)
    noisy = liss + 0.05 * rng.normal(size=liss.shape)
    gauss = rng.normal(size=(N, 2)) @ np.array([[2.0, 0.0], [0.6, 0.5]])
    out = noisy.copy()
    k = N // 50
    out[:k] = rng.uniform(-40.0, 40.0, size=(k, 2))  # 2 % wild outliers
    return {"lissajous": liss, "noisy lissajous": noisy, "gaussian": gauss,
            "with 2% outliers": out}


def main() -> int:
    rng = np.random.default_rng(0)
    min_area_ellipse(rng.normal(size=(1000, 2)))  # JIT warm-up (cached after the first run)
    worst = 0.0
    print(f"{'case':<18} {'coverage':>8} {'time s':>8} {'area m2':>12} {'cov-scaled m2':>14} "
          f"{'inside':>9}")
    for name, p in cases(rng).items():
        for coverage in (0.95, 1.0):
            t0 = time.perf_counter()
            e = min_area_ellipse(p, coverage) if coverage < 1 else enclosing_ellipse(p)
            dt = time.perf_counter() - t0
            worst = max(worst, dt)
            inside = int(np.count_nonzero(e.contains(p)))
            assert inside >= required_inside(N, coverage), (name, inside)
            ref = scaled_covariance_ellipse(p, coverage).area_m2
            print(f"{name:<18} {coverage:>8.2f} {dt:>8.3f} {e.area_m2:>12.6g} {ref:>14.6g} "
                  f"{inside:>9d}")
    exact = math.pi * 2.0 * 0.7 * abs(math.sin(0.6))
    print(f"lissajous exact 100% area pi a b |sin phi| = {exact:.6g} m^2")
    verdict = "PASS" if worst < TARGET_S else "FAIL"
    print(f"slowest case {worst:.3f} s for {N} points (target < {TARGET_S} s): {verdict}")
    return 0 if worst < TARGET_S else 1


if __name__ == "__main__":
    raise SystemExit(main())
