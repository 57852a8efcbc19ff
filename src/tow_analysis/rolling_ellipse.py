"""The rolling ellipse of node ``recorder``: the 95 % minimum-area ellipse of the last seconds of
towed-body x-z positions, reported on ``/diagnostics`` (pure: no rclpy).

:class:`RollingEllipse` keeps the last ``window_s`` seconds of positions;
:func:`pose_xz_from_cdr` reads (stamp, x, z) from a recorded ``/towfish/pose`` without building a
message object (:func:`tow_common.ros_cdr.decode_pose_stamped`).

The recorder computes the ellipse off its executor thread (:class:`EllipseWorker`): its
subscriptions and its timer share one thread, and an ellipse of the window took 20-50 ms a second
(``benchmarks/bench_recorder.py``); the first one in a fresh checkout, whose numba kernels were
not compiled yet, took 6 s on an idle machine and 14 s in a running graph, during which no
message was taken and a lockstep graph's recording lost 10 s of every topic. :func:`warm_up`
runs the very call the timer makes, so every kernel is compiled (or loaded) before the node
subscribes.
"""

from __future__ import annotations

import math
from collections import deque
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np

from tow_analysis.ellipse import DEFAULT_COVERAGE, EllipseError, min_area_ellipse
from tow_common.health import Health, Level
from tow_common.ros_cdr import decode_pose_stamped


def pose_xz_from_cdr(data: bytes | memoryview) -> tuple[float, float, float]:
    """(stamp s, x m, z m) of CDR ``geometry_msgs/PoseStamped`` bytes; raises
    :class:`tow_common.ros_cdr.CdrError` (a ``ValueError``) for bytes of another layout."""
    pose = decode_pose_stamped(data)
    return pose.sec + 1e-9 * pose.nanosec, pose.position[0], pose.position[2]


@dataclass
class RollingEllipse:
    """The minimum-area ellipse of the last ``window_s`` seconds of x-z positions (diagnostics)."""

    window_s: float = 60.0
    coverage: float = DEFAULT_COVERAGE
    max_points: int = 20_000
    #: The diagnostic's ellipse uses at most this many points, evenly spaced in the window: the
    #: full search took 0.1-0.2 s a call and starved the recorder's own callbacks on a busy machine.
    metric_points: int = 1500
    _t: deque[float] = field(default_factory=deque)
    _xz: deque[tuple[float, float]] = field(default_factory=deque)

    def add(self, t: float, x: float, z: float) -> None:
        """Add one position (s, m, m); drops non-finite values and data older than the window."""
        if not (math.isfinite(t) and math.isfinite(x) and math.isfinite(z)):
            return
        if self._t and t < self._t[-1]:  # time went back (bag restarted): start afresh
            self._t.clear()
            self._xz.clear()
        self._t.append(t)
        self._xz.append((x, z))
        while self._t and (t - self._t[0] > self.window_s or len(self._t) > self.max_points):
            self._t.popleft()
            self._xz.popleft()

    def __len__(self) -> int:
        return len(self._t)

    def health(self) -> Health:
        """Rolling ellipse area as a diagnostics status (WARN while it cannot be computed)."""
        n = len(self._t)
        if n < 5:
            return Health("towfish_ellipse", Level.WARN, f"waiting for /towfish/pose ({n} points)")
        try:
            xz = np.asarray(self._xz)
            if len(xz) > self.metric_points:
                xz = xz[np.linspace(0, len(xz) - 1, self.metric_points).astype(int)]
            e = min_area_ellipse(xz, self.coverage, n_random=2)
        except EllipseError as exc:
            return Health("towfish_ellipse", Level.WARN, str(exc), {"n_points": str(n)})
        span = self._t[-1] - self._t[0]
        return Health(
            "towfish_ellipse",
            Level.OK,
            f"{self.coverage:.0%} ellipse area {e.area_m2:.4g} m^2 over the last {span:.1f} s",
            {
                "area_m2": f"{e.area_m2:.6g}",
                "coverage": f"{self.coverage}",
                "semi_axes_m": f"{e.semi_axes[0]:.6g} {e.semi_axes[1]:.6g}",
                "angle_rad": f"{e.angle_rad:.6g}",
                "n_points": str(n),
                "window_s": f"{span:.3f}",
            },
        )

    def snapshot(self) -> RollingEllipse:
        """A copy of the window (the deques copied), for :meth:`health` on another thread."""
        copy = RollingEllipse(self.window_s, self.coverage, self.max_points, self.metric_points)
        copy._t, copy._xz = deque(self._t), deque(self._xz)
        return copy


def warm_up() -> Health:
    """Compile or load every numba kernel :meth:`RollingEllipse.health` uses, by making that very
    call on a cloud like a towed body's (30 s at 100 Hz, more than ``metric_points``). A small
    cloud took another path of the search: three kernels (``_take_rows``, ``_extreme_rows``,
    ``_union``) were then compiled by the recorder's first report in the running graph."""
    rng = np.random.default_rng(0)
    rolling = RollingEllipse(window_s=60.0)
    for i in range(3000):
        t = 0.01 * i
        rolling.add(t, 0.3 * math.sin(1.3 * t) + 0.01 * rng.standard_normal(),
                    0.2 * math.sin(0.7 * t + 0.5) + 0.01 * rng.standard_normal())
    return rolling.health()


class EllipseWorker:
    """:meth:`RollingEllipse.health` on a thread of its own, so that the recorder's executor
    thread goes on taking messages while it runs (numba's kernels and numpy hand the interpreter
    back between their calls). :meth:`poll` returns the newest finished status (so what is
    published is one timer period old) and starts the next computation on a snapshot of the
    window when the worker is idle: a slow computation delays the next status, never a message."""

    def __init__(self, rolling: RollingEllipse) -> None:
        self.rolling = rolling
        self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="rolling_ellipse")
        self._future: Future[Health] | None = None
        self.last = Health("towfish_ellipse", Level.WARN, "waiting for /towfish/pose (0 points)")

    def poll(self) -> Health:
        """The newest finished status; starts the next one when the worker is idle."""
        if self._future is not None and self._future.done():
            try:
                self.last = self._future.result()
            except Exception as exc:  # a bug in the metric: say so, keep recording
                self.last = Health("towfish_ellipse", Level.ERROR,
                                   f"the rolling ellipse failed: {type(exc).__name__}: {exc}")
            self._future = None
        if self._future is None:
            self._future = self._pool.submit(self.rolling.snapshot().health)
        return self.last

    def close(self) -> None:
        """Stop the worker (a computation under way is finished first; tens of ms)."""
        self._pool.shutdown(wait=True, cancel_futures=True)
