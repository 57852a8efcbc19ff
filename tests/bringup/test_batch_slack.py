"""tow batch names a slack line (tow_sim.slack) where the elastic reference goes slack too, and
not the isolated negative steps of a taut line (docs/simulator.md, "Slack line")."""

from __future__ import annotations

import pytest

from tow_bringup.batch import simulate, summarise
from tow_common.scenario import load_scenario
from tow_sim.slack import SLACK_LINE, SLACK_MIN_S, SlackLog


def _run(scenario: str, method: str, duration: float, settle: float) -> tuple[dict, list[str]]:
    steady, trace = simulate(load_scenario(scenario), method, duration)
    run = summarise(method, trace, steady, settle_s=settle, coverage=0.95, wall_s=0.0)
    return {"steady": steady, "slack": trace.slack}, run["problems"]


def test_an_undersized_winch_s_sheave_law_slackens_the_line_and_says_so() -> None:
    """preliminary_winch_undersized, Simplified Sheave, 30 s: the drive at its limits lets the
    line go slack near 6.1, 10.2, 16.1 and 26.1 s (MoorDyn on the same tow point and payout: a
    segment shorter than its unstretched length at 40 of the 45 negative steps)."""
    run, problems = _run("preliminary_winch_undersized", "simplified_sheave", 30.0, 10.0)
    (line,) = [p for p in problems if p.startswith(SLACK_LINE)]
    late = [e for e in run["slack"] if e.end_s > 10.0]
    assert len(late) >= 2 and all(e.duration_s >= SLACK_MIN_S - 1e-9 for e in late)
    assert f"{len(late)} episodes" in line and "link 0" in line
    assert f"{late[0].start_s:.2f}-{late[0].end_s:.2f} s ({late[0].steps} steps)" in line
    least = min(e.least_n for e in late)
    assert least < 0.0 and f"least {least:.4g} N" in line
    # the episodes inside the settling interval are not the window's
    assert any(e.end_s <= 10.0 for e in run["slack"])
    assert f"{run['slack'][0].start_s:.2f}-" not in line


def test_a_waterline_law_on_the_preliminary_tow_slackens_the_line() -> None:
    _, problems = _run("preliminary", "simplified_waterline", 15.0, 5.0)
    assert any(p.startswith(SLACK_LINE) for p in problems)


@pytest.mark.parametrize(
    ("scenario", "method"),
    [("preliminary", "rigorous_sheave"),  # the paper's case: taut throughout
     ("deep_tow", "rigorous_sheave"),  # 70 isolated negative steps; MoorDyn taut (24 % of T)
     ("flume_46cm", "none")],  # 14 isolated negative steps under turbulence; MoorDyn taut
)
def test_a_taut_line_s_isolated_negative_steps_are_not_a_slack_line(
    scenario: str, method: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    negative: list[float] = []
    add = SlackLog.add

    def spy(self: SlackLog, t_start: float, t_end: float, mean_tension: float) -> None:
        if mean_tension < 0.0 and t_end > 10.0:
            negative.append(mean_tension)
        add(self, t_start, t_end, mean_tension)

    monkeypatch.setattr(SlackLog, "add", spy)
    run, problems = _run(scenario, method, 30.0, 10.0)
    assert not any(p.startswith(SLACK_LINE) for p in problems)
    assert run["slack"] == ()
    if scenario != "preliminary":  # the negative steps a plain "tension < 0" would have named
        assert len(negative) >= 3
