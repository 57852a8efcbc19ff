"""A slack line in a run of rigid links: the episodes a real line would be slack (no rclpy).

The chain's link tensions are Lagrange multipliers, so a link can push; a cable cannot. Where a
real line goes slack the rigid chain shows a negative tension instead, and the snap taut that
follows cannot be shown at all. Not every negative tension is a slack line, though: the step
mean of the first link (the constraint impulse over the step divided by its span,
``TowModel.top_link_mean_tension``) also dips below zero for single steps where an elastic line
stays taut. The study in docs/simulator.md ("Slack line") ran the batch runs' tow-point and
payout histories into MoorDyn (elastic segments that carry no compression): its segments went
slack (shorter than their unstretched length by more than 0.1 %) at the times of the chain's
*runs* of negative steps (a waterline law on ``preliminary``: 440 of the chain's 537 negative
steps within a step of a MoorDyn slack segment; the undersized winch's Simplified Sheave: 85 of
90), and never at the *isolated* negative steps of ``deep_tow`` Rigorous Sheave (69 in 30 s;
MoorDyn's least top tension 24 % of the settled one) or of the turbulent flume runs (7-14;
MoorDyn 21 %). Those isolated steps do not converge away with a smaller ``sim.dt``: they are the
rigid chain's instantaneous answer to rough forcing (the Ornstein-Uhlenbeck turbulence in the
water, the 75 m links' chatter), not a slack line.

So a **slack episode** is a run of consecutive steps whose first-link step-mean tension is
below zero lasting at least :data:`SLACK_MIN_S` (the runs seen on real slack lasted 0.05-0.38 s;
the isolated steps 0.01-0.02 s, at ``sim.step_period`` 0.005 or 0.01 s). Its span is from the
start of its first step to the end of its last. Feeding one step costs one comparison (and a
few more while in an episode).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from tow_common.health import Health, Level

#: Shortest run of negative first-link step-mean tensions (s) that is a slack line.
SLACK_MIN_S = 0.05
#: Episodes a problem line or diagnostic names one by one (the rest are counted).
NAMED_EPISODES = 4
#: Start of the ``tow batch`` problem line (:func:`slack_problem`).
SLACK_LINE = "slack line"


@dataclass(frozen=True)
class SlackEpisode:
    """Consecutive steps with the first link's step-mean tension below zero: from ``start_s``
    (start of the first step) to ``end_s`` (end of the last), s; ``steps`` of them; the least
    step-mean tension ``least_n`` (N, negative) in the step ending at ``least_t`` (s)."""

    start_s: float
    end_s: float
    steps: int
    least_n: float
    least_t: float

    @property
    def duration_s(self) -> float:
        """``end_s - start_s``, s."""
        return self.end_s - self.start_s


class SlackLog:
    """The slack episodes of a run, fed one step at a time (:meth:`add`).

    ``min_s`` (s) is the shortest run of negative steps kept (:data:`SLACK_MIN_S`); shorter runs
    are only counted in :attr:`negative_steps`."""

    def __init__(self, min_s: float = SLACK_MIN_S) -> None:
        if not (min_s >= 0.0 and math.isfinite(min_s)):
            raise ValueError(f"slack episode length must be a finite number >= 0 s, got {min_s}")
        self.min_s = float(min_s)
        self.episodes: list[SlackEpisode] = []
        #: Every step with a negative first-link step mean, in episodes or not.
        self.negative_steps = 0
        self._steps = 0  # steps in the open run (0: none open)
        self._start = 0.0
        self._end = 0.0
        self._least = 0.0
        self._least_t = 0.0

    def add(self, t_start: float, t_end: float, mean_tension: float) -> None:
        """One step from ``t_start`` to ``t_end`` (s) whose first link carried ``mean_tension``
        (N, the step mean) on average."""
        if mean_tension < 0.0:
            self.negative_steps += 1
            if self._steps == 0:
                self._start = t_start
                self._least = mean_tension
                self._least_t = t_end
            elif mean_tension < self._least:
                self._least = mean_tension
                self._least_t = t_end
            self._steps += 1
            self._end = t_end
        elif self._steps:
            self._close()

    def _open(self) -> SlackEpisode | None:
        """The open run as an episode when it is already long enough, else None."""
        if self._steps and self._end - self._start >= self.min_s - 1e-9:
            return SlackEpisode(self._start, self._end, self._steps, self._least, self._least_t)
        return None

    def _close(self) -> None:
        episode = self._open()
        if episode is not None:
            self.episodes.append(episode)
        self._steps = 0

    def so_far(self) -> list[SlackEpisode]:
        """The episodes up to now, including a run still open that is long enough."""
        episode = self._open()
        return self.episodes + ([episode] if episode is not None else [])


def episodes_after(episodes: list[SlackEpisode], t0: float) -> list[SlackEpisode]:
    """The episodes that end after ``t0`` (s): those in a window starting at ``t0``."""
    return [e for e in episodes if e.end_s > t0]


def _summary(episodes: list[SlackEpisode], settled_n: float) -> str:
    """``N episodes, X s in all: a-b s (n steps), ...; least T N (P % of the settled top
    tension S N) at t s``."""
    named = ", ".join(f"{e.start_s:.2f}-{e.end_s:.2f} s ({e.steps} steps)"
                      for e in episodes[:NAMED_EPISODES])
    more = f" and {len(episodes) - NAMED_EPISODES} more" if len(episodes) > NAMED_EPISODES else ""
    least = min(episodes, key=lambda e: e.least_n)
    share = f" ({100.0 * least.least_n / settled_n:.0f} % of the settled top tension " \
            f"{settled_n:.4g} N)" if settled_n > 0.0 else ""
    total = sum(e.duration_s for e in episodes)
    return (f"{len(episodes)} episode{'s' if len(episodes) != 1 else ''}, {total:.2f} s in all: "
            f"{named}{more}; least {least.least_n:.4g} N{share} at {least.least_t:.2f} s")


def slack_problem(episodes: list[SlackEpisode], settle_s: float, settled_n: float,
                  min_s: float = SLACK_MIN_S) -> str | None:
    """The ``tow batch`` problem line for the slack episodes after the settling interval
    ``settle_s`` (s), or None when there is none. ``settled_n``: the settled top tension, N."""
    late = episodes_after(episodes, settle_s)
    if not late:
        return None
    return (f"{SLACK_LINE}: link 0 (at the sheave) in compression for {min_s:g} s or longer "
            f"after the {settle_s:g} s settling interval, where a real line is slack and then "
            f"snaps taut (rigid links cannot show either; docs/simulator.md, \"Slack line\"): "
            f"{_summary(late, settled_n)}")


def slack_health(log: SlackLog, t: float, build_up_s: float, settled_n: float) -> Health:
    """The ``tow_sim`` node's ``slack line`` status at ``t`` (s): WARN once an episode has ended
    after the ship motion's build-up (``sim.build_up_time``, s; 0: from the start), OK
    otherwise; the counts since the start and since the end of the build-up either way (the
    node does not know a run's settling interval)."""
    every = log.so_far()
    late = episodes_after(every, build_up_s)
    values = {
        "episodes": str(len(every)),
        "episodes_after_build_up": str(len(late)),
        "slack_s_after_build_up": f"{sum(e.duration_s for e in late):.3f}",
        "negative_steps": str(log.negative_steps),
        "min_episode_s": f"{log.min_s:g}",
        "build_up_s": f"{build_up_s:g}",
    }
    if late:
        least = min(late, key=lambda e: e.least_n)
        values["least_tension_n"] = f"{least.least_n:.6g}"
        values["least_t"] = f"{least.least_t:.3f}"
        after = f"after the {build_up_s:g} s build-up" if build_up_s > 0.0 else "since the start"
        return Health("slack line", Level.WARN,
                      f"link 0 in compression for {log.min_s:g} s or longer {after} (a real "
                      f"line is slack there): {_summary(late, settled_n)}", values)
    return Health("slack line", Level.OK,
                  f"no slack line (runs of compression of {log.min_s:g} s or longer) by "
                  f"t = {t:.3f} s", values)
