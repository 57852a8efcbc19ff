"""What the recorder checks of the streams it writes (tow_analysis.stream_continuity), its
rolling ellipse off the executor thread, and its warm-up (every numba kernel before it subscribes)."""

from __future__ import annotations

import subprocess
import sys
import textwrap
import threading
import time

import numpy as np

from tow_analysis.rolling_ellipse import EllipseWorker, RollingEllipse
from tow_analysis.stream_continuity import ProgressReport, StampGaps, continuity_health
from tow_common.health import Level


def test_a_hole_in_the_stamps_is_found_as_the_report_finds_it() -> None:
    gaps = StampGaps()
    stamps = [0.01 * i for i in range(300)] + [0.01 * i for i in range(500, 800)]
    found = [g for g in map(gaps.add, stamps) if g is not None]
    assert len(found) == 1 and abs(found[0].after - 2.99) < 1e-9 and abs(found[0].step - 2.01) < 1e-9
    assert abs(gaps.lost_s - 2.0) < 1e-9
    status = continuity_health({"/towfish/pose": gaps, "/ship/pose": StampGaps()}, {})
    assert status.level == Level.WARN
    assert "/towfish/pose: 2.00 s missing in 1 gap(s), the largest 2.01 s after header.stamp 2.990 s" \
        in status.message and "/ship/pose" not in status.message


def test_jitter_slow_streams_duplicates_and_restarts_are_no_holes() -> None:
    rng = np.random.default_rng(1)
    jittered = StampGaps()
    for t in np.cumsum(0.01 + 0.004 * rng.random(5000)):  # 100 Hz, 4 ms jitter
        assert jittered.add(float(t)) is None
    slow = StampGaps()  # a 1 Hz stream: a 0.9-1.1 s step is its rate, not a hole
    assert all(slow.add(t + 0.1 * rng.random()) is None for t in range(100))
    again = StampGaps()  # duplicates and a time line played again from its start
    for t in [0.0, 0.01, 0.01, 0.02, 0.0, 0.01, 0.02, 0.03]:
        assert again.add(t) is None
    status = continuity_health({"/a": jittered, "/b": slow, "/c": again}, {})
    assert status.level == Level.OK


def test_lost_samples_reported_by_the_middleware_are_named() -> None:
    status = continuity_health({}, {"/ship/imu": 12})
    assert status.level == Level.WARN and "/ship/imu: the middleware reports 12 sample(s) lost" \
        in status.message


def test_progress_is_reported_every_tenth_of_a_second_and_at_the_timer() -> None:
    progress = ProgressReport()
    due = [progress.wrote(0.01 * i) and progress.take() for i in range(31)]
    assert [round(d, 2) for d in due if d is not False] == [0.0, 0.1, 0.2, 0.3]
    progress.wrote(0.31)
    assert progress.due() and progress.take() == 0.31 and not progress.due()


def test_warm_up_compiles_every_kernel_the_timer_uses() -> None:
    """The first rolling-ellipse report of a fresh checkout compiled three numba kernels that
    warm_up's small cloud had not used: 6 s on an idle machine, 14 s in a running graph, when
    the recorder took no message and its bag lost 10 s of every topic. After warm_up, a report on
    a towed body's cloud must find every kernel ready (in a fresh process: the suite's others
    have compiled them already)."""
    code = textwrap.dedent("""
        import numba, numpy as np
        from tow_analysis import ellipse
        from tow_analysis.recorder_node import warm_up
        from tow_analysis.rolling_ellipse import RollingEllipse
        def kernels():
            return {n: len(f.signatures) for n, f in vars(ellipse).items()
                    if isinstance(f, numba.core.registry.CPUDispatcher)}
        warm_up()
        before = kernels()
        rng = np.random.default_rng(7)
        r = RollingEllipse(window_s=60.0)
        for i in range(6000):  # a minute at 100 Hz: drift, two periods, noise
            t = 0.01 * i
            r.add(t, 0.002 * t + 0.4 * np.sin(0.9 * t) + 0.005 * rng.standard_normal(),
                  0.1 * np.sin(2.1 * t + 1.0) + 0.05 * np.sin(0.3 * t) + 0.005 * rng.standard_normal())
        assert r.health().level == 0
        after = kernels()
        print(sorted(n for n in after if not before[n]), sorted(n for n in after if after[n] > before[n]))
    """)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-3000:]
    assert out.stdout.strip() == "[] []", f"(not compiled by warm_up, compiled by the report): {out.stdout}"


def test_the_ellipse_worker_leaves_the_calling_thread_free() -> None:
    """The metric runs on the worker: a caller that polls it is back at once, even while a
    computation that takes long is under way."""
    rolling = RollingEllipse(window_s=60.0)
    for i in range(3000):
        rolling.add(0.01 * i, np.sin(0.013 * i), 0.5 * np.cos(0.007 * i))
    release = threading.Event()
    slow = rolling.snapshot
    rolling.snapshot = lambda: _Slow(slow(), release)  # type: ignore[method-assign]
    worker = EllipseWorker(rolling)
    try:
        t0 = time.perf_counter()
        first = worker.poll()
        assert time.perf_counter() - t0 < 0.5 and first.level == Level.WARN  # nothing finished yet
        assert worker.poll() is first  # still under way: the last status again, at once
        release.set()
        deadline = time.monotonic() + 30.0
        while worker.poll().level != Level.OK and time.monotonic() < deadline:
            time.sleep(0.05)
        assert worker.last.level == Level.OK and "area" in worker.last.message
    finally:
        release.set()
        worker.close()


class _Slow:
    """A window whose health() waits for ``release`` first (a computation that takes long)."""

    def __init__(self, inner: RollingEllipse, release: threading.Event) -> None:
        self.inner, self.release = inner, release

    def health(self) -> object:
        self.release.wait(30.0)
        return self.inner.health()
