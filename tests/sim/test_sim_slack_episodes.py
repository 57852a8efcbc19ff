"""tow_sim.slack: runs of compression in link 0 of SLACK_MIN_S or longer are a slack line; single
negative steps are not (docs/simulator.md, "Slack line"). Pure functions and the SimLoop status."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import pytest
from test_sim_node_lockstep import FakeModel

from tow_common.health import Level
from tow_sim.angle_sensor import AngleSensor
from tow_sim.lockstep import SimLoop, SimNodeConfig
from tow_sim.slack import (
    SLACK_LINE,
    SLACK_MIN_S,
    SlackEpisode,
    SlackLog,
    episodes_after,
    slack_health,
    slack_problem,
)

STEP = 0.01


def _feed(log: SlackLog, tensions: list[float], step: float = STEP) -> SlackLog:
    for k, tension in enumerate(tensions):
        log.add(k * step, (k + 1) * step, tension)
    return log


def test_a_run_of_negative_steps_as_long_as_the_minimum_is_an_episode() -> None:
    steps = round(SLACK_MIN_S / STEP)
    log = _feed(SlackLog(), [5.0] * 3 + [-1.0, -4.0] + [-2.0] * (steps - 2) + [3.0])
    (episode,) = log.episodes
    assert episode.steps == steps
    assert episode.start_s == pytest.approx(0.03) and episode.end_s == pytest.approx(0.03 + SLACK_MIN_S)
    assert episode.least_n == -4.0 and episode.least_t == pytest.approx(0.05)
    assert episode.duration_s == pytest.approx(SLACK_MIN_S)
    assert log.negative_steps == steps


def test_shorter_runs_are_counted_but_are_not_episodes() -> None:
    steps = round(SLACK_MIN_S / STEP)
    # isolated negative steps and a run one step short (the flume's and deep_tow's pattern)
    log = _feed(SlackLog(), [1.0, -0.01, 1.0, -30.0, 1.0] + [-1.0] * (steps - 1) + [1.0])
    assert log.episodes == [] and log.so_far() == []
    assert log.negative_steps == 2 + steps - 1


def test_the_minimum_is_in_seconds_not_steps() -> None:
    """At sim.step_period 0.005 s a run needs twice the steps."""
    fine = 0.005
    steps = round(SLACK_MIN_S / fine)
    assert _feed(SlackLog(), [-1.0] * (steps - 1) + [1.0], fine).episodes == []
    assert len(_feed(SlackLog(), [-1.0] * steps + [1.0], fine).episodes) == 1


def test_a_run_still_open_at_the_end_counts_once_long_enough() -> None:
    steps = round(SLACK_MIN_S / STEP)
    log = _feed(SlackLog(), [1.0] + [-1.0] * (steps - 1))
    assert log.so_far() == []
    log.add(steps * STEP, (steps + 1) * STEP, -2.0)
    (open_episode,) = log.so_far()
    assert open_episode.steps == steps and open_episode.least_n == -2.0
    assert log.episodes == []  # not closed yet


def test_zero_tension_is_not_compression() -> None:
    assert _feed(SlackLog(), [0.0] * 20).negative_steps == 0


@pytest.mark.parametrize("bad", [-0.01, math.nan, math.inf])
def test_a_bad_minimum_is_refused(bad: float) -> None:
    with pytest.raises(ValueError, match="slack episode length"):
        SlackLog(bad)


def _episode(start: float, end: float, least: float) -> SlackEpisode:
    return SlackEpisode(start, end, round((end - start) / STEP), least, start + STEP)


def test_episodes_after_keeps_those_ending_after_the_time() -> None:
    a, b, c = _episode(1.0, 1.1, -1.0), _episode(4.95, 5.05, -2.0), _episode(9.0, 9.2, -3.0)
    assert episodes_after([a, b, c], 5.0) == [b, c]
    assert episodes_after([a, b, c], 9.2) == []


def test_problem_line_names_the_episodes_link_and_least_tension() -> None:
    episodes = [_episode(1.0, 1.1, -50.0), _episode(12.0, 12.15, -95.5), _episode(20.0, 20.07, -3.0)]
    line = slack_problem(episodes, 10.0, 955.9)
    assert line is not None and line.startswith(SLACK_LINE)
    assert "link 0" in line and "after the 10 s settling interval" in line
    assert "2 episodes, 0.22 s in all" in line
    assert "12.00-12.15 s (15 steps), 20.00-20.07 s (7 steps)" in line
    assert "least -95.5 N (-10 % of the settled top tension 955.9 N) at 12.01 s" in line
    assert "1.00-1.10" not in line  # inside the settling interval
    assert slack_problem(episodes[:1], 10.0, 955.9) is None


def test_problem_line_counts_the_episodes_it_does_not_name() -> None:
    episodes = [_episode(10.0 + k, 10.1 + k, -1.0 - k) for k in range(6)]
    line = slack_problem(episodes, 0.0, 100.0)
    assert line is not None and "6 episodes" in line and "and 2 more" in line
    assert "least -6 N" in line


def test_health_warns_only_for_episodes_after_the_build_up() -> None:
    log = _feed(SlackLog(), [1.0] * 100 + [-1.0] * 8 + [1.0] * 10)  # 1.00-1.08 s
    early = slack_health(log, 2.0, 5.0, 900.0)
    assert early.level == Level.OK and early.name == "slack line"
    assert early.values["episodes"] == "1" and early.values["episodes_after_build_up"] == "0"
    assert early.values["negative_steps"] == "8"
    warn = slack_health(log, 2.0, 0.0, 900.0)
    assert warn.level == Level.WARN and "since the start" in warn.message
    assert warn.values["episodes_after_build_up"] == "1"
    assert warn.values["least_tension_n"] == "-1" and warn.values["least_t"] == "1.010"
    assert "1.00-1.08 s (8 steps)" in warn.message


# --- SimLoop: the node's status -------------------------------------------------------------------
@dataclass
class ScriptedTension(FakeModel):
    """A model whose first link's step-mean tension follows ``script`` (N per step)."""

    script: list[float] = field(default_factory=list)
    top_link_mean_tension: float = 900.0

    def step(self, t_end, position, velocity, payout, rate) -> None:
        k = round(t_end / STEP) - 1
        self.top_link_mean_tension = self.script[k] if k < len(self.script) else 900.0
        self.t = t_end


def _status(script: list[float], build_up: float, steps: int) -> dict[str, object]:
    cfg = SimNodeConfig.from_params({"sheave.offset": [-5.5, 0.0, 2.5], "cable.length": 40.0,
                                     "sim.build_up_time": build_up})
    loop = SimLoop(ScriptedTension(script=script), AngleSensor.from_params({}), cfg, RuntimeError)
    for _ in range(steps):
        assert loop.step()
    (health,) = [h for h in loop.status() if h.name == "slack line"]
    return {"level": health.level, **health.values}


def test_node_status_warns_once_a_slack_episode_ends_after_the_build_up() -> None:
    script = [900.0] * 300 + [-20.0] * 10 + [900.0] * 10  # 3.00-3.10 s
    assert _status(script, 0.0, 304)["level"] == Level.OK  # open, 0.04 s so far
    assert _status(script, 0.0, 305)["level"] == Level.WARN  # open, 0.05 s: already one
    after = _status(script, 0.0, 320)
    assert after["level"] == Level.WARN and after["episodes_after_build_up"] == "1"
    within = _status(script, 5.0, 320)  # the ship motion still fading in
    assert within["level"] == Level.OK and within["episodes"] == "1"


def test_node_status_ignores_single_negative_steps() -> None:
    script = [900.0, -5000.0] * 100
    status = _status(script, 0.0, 200)
    assert status["level"] == Level.OK and status["negative_steps"] == "100"
