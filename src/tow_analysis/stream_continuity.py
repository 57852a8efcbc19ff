"""What the recorder checks of the streams it writes, and what it tells a lockstep sim (pure: no rclpy).

* :class:`StampGaps`: holes in a stream's ``header.stamp`` as the messages are written, by the
  rule ``tow report`` applies to the body series afterwards (:func:`tow_analysis.report.stamp_gaps`):
  a step longer than ``max(GAP_STEPS x median step, GAP_MIN_S)``. Samples lost by the recorder
  (its queue overflowed while it was held up) and samples never sent (a sensor's dropout) look the
  same here; the recorder reports both on ``/diagnostics`` as it records, instead of leaving them
  to be found in the report.
* :class:`ProgressReport`: when the recorder publishes ``/recorder/progress``
  (``tow_common.node_runtime.RECORDER_PROGRESS_TOPIC``) (the newest
  ``/towfish/pose`` stamp it has written, simulated s), which tow_sim's lockstep waits for
  (:class:`tow_sim.lockstep.RecorderGate`, docs/architecture.md "Clocking").
"""

from __future__ import annotations

import math
import statistics
from collections import deque
from dataclasses import dataclass, field

from tow_common.health import Health, Level

#: A step between two samples counts as a gap when it is longer than this many of the stream's
#: own median steps, and than :data:`GAP_MIN_S` (also the rule of ``tow report``).
GAP_STEPS = 10.0
GAP_MIN_S = 0.5  #: s
#: The median step is taken over this many of the last steps.
MEDIAN_STEPS = 51
#: Simulated seconds of progress between two ``/recorder/progress`` messages.
PROGRESS_STEP_S = 0.1


@dataclass
class Gap:
    """A hole in a stream: ``after`` (s) the stamp it starts at, ``step`` (s) its length,
    ``lost`` (s) the time missing (the step less one median step)."""

    after: float
    step: float
    lost: float


@dataclass
class StampGaps:
    """The gaps of one stream's stamps (s), fed one stamp at a time, in the order written."""

    _last: float | None = None
    _steps: deque[float] = field(default_factory=lambda: deque(maxlen=MEDIAN_STEPS))
    gaps: list[Gap] = field(default_factory=list)

    def add(self, stamp: float) -> Gap | None:
        """Take the next stamp; the :class:`Gap` it closes, if any. A stamp at or before the
        previous one (a duplicate, a restarted time line) is no step."""
        if not math.isfinite(stamp):
            return None
        last, self._last = self._last, stamp if self._last is None else max(self._last, stamp)
        if last is None or stamp <= last:
            return None
        step = stamp - last
        gap = None
        if step > GAP_MIN_S and len(self._steps) >= 2:  # (only then is the median needed)
            median = statistics.median(self._steps)
            if step > GAP_STEPS * median:
                gap = Gap(last, step, step - median)
                self.gaps.append(gap)
        if gap is None:  # a gap is no step of the stream's rate
            self._steps.append(step)
        return gap

    @property
    def lost_s(self) -> float:
        """Time missing from the stream so far, s."""
        return sum(g.lost for g in self.gaps)


def continuity_health(gaps: dict[str, StampGaps], lost_samples: dict[str, int]) -> Health:
    """The recorder's ``continuity`` status: OK while no written stream has a hole in its
    ``header.stamp`` and the middleware reported no lost sample; else WARN naming each topic,
    the time missing and where the largest hole is."""
    holes = {t: g for t, g in gaps.items() if g.gaps}
    lost = {t: n for t, n in lost_samples.items() if n}
    values = {f"gaps {t}": f"{len(g.gaps)} ({g.lost_s:.3f} s)" for t, g in holes.items()}
    values.update({f"lost_samples {t}": str(n) for t, n in lost.items()})
    if not holes and not lost:
        return Health("continuity", Level.OK, "no gap in the written streams' header.stamp", values)
    parts = []
    for topic, g in holes.items():
        big = max(g.gaps, key=lambda x: x.step)
        parts.append(f"{topic}: {g.lost_s:.2f} s missing in {len(g.gaps)} gap(s), the largest "
                     f"{big.step:.2f} s after header.stamp {big.after:.3f} s")
    parts += [f"{topic}: the middleware reports {n} sample(s) lost" for topic, n in lost.items()]
    return Health("continuity", Level.WARN,
                  "the recording has holes (samples lost by the recorder, or never sent): "
                  + "; ".join(parts), values)


@dataclass
class ProgressReport:
    """When to publish ``/recorder/progress``: once the written ``/towfish/pose`` stamps have
    advanced :data:`PROGRESS_STEP_S` since the last report (and at each timer call)."""

    step_s: float = PROGRESS_STEP_S
    written: float | None = None
    reported: float | None = None

    def wrote(self, stamp: float) -> bool:
        """A ``/towfish/pose`` stamped ``stamp`` s was written; True when a report is due."""
        if not math.isfinite(stamp):
            return False
        self.written = stamp if self.written is None else max(self.written, stamp)
        return self.reported is None or self.written - self.reported >= self.step_s - 1e-9

    def due(self) -> bool:
        """True when what was written has not been reported yet (the timer's check)."""
        return self.written is not None and self.written != self.reported

    def take(self) -> float:
        """The stamp to report now, s (marks it reported)."""
        assert self.written is not None
        self.reported = self.written
        return self.written
