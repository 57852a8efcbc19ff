"""``input_guard.ClockRateCheck``: the rate of a stream's stamps against the node's clock.

A synthetic sensor: sample ``k`` is taken at true time ``k / rate_hz``, stamped by a clock that
runs ``1 + e`` times too fast, and reaches the node after a delay (a floor of 0.2 ms, uniform
jitter, a stall every few seconds that delivers its samples at once, as a loaded machine does);
the node's clock readings are monotonic, as a real clock's are.
"""

from __future__ import annotations

import math
import random
from collections.abc import Callable, Iterator

import pytest

from tow_common.health import Level
from tow_common.input_guard import ClockRateCheck

EPOCH = 1_790_000_000.0  # s, a wall-clock epoch time (float precision as the nodes have it)


def stream(e: float, *, rate_hz: float = 100.0, duration: float = 60.0, jitter: float = 0.005,
           stall: float = 0.3, stall_every: float = 7.0, seed: int = 1,
           t_start: float = 0.0) -> Iterator[tuple[float, float, float]]:
    """``(true time s, stamp s, node clock s)`` of each sample."""
    rng = random.Random(seed)
    last_now = -math.inf
    for k in range(math.ceil(t_start * rate_hz), int((t_start + duration) * rate_hz)):
        t = k / rate_hz
        delay = 0.0002 + rng.random() * jitter
        phase = t % stall_every
        if stall > 0.0 and phase < stall:  # the machine stalls: everything arrives at its end
            delay += stall - phase
        last_now = max(last_now, EPOCH + t + delay)
        yield t, EPOCH + t * (1.0 + e), last_now


def run(check: ClockRateCheck, samples: Iterator[tuple[float, float, float]]
        ) -> list[tuple[float, str]]:
    """Feed ``samples``; the (true time, message) of every ERROR."""
    errors = []
    for t, stamp, now in samples:
        problem = check.observe(stamp, now)
        if problem is not None:
            assert problem.level == Level.ERROR
            errors.append((t, problem.message))
    return errors


@pytest.mark.parametrize("rate_hz", [10.0, 100.0, 400.0])
@pytest.mark.parametrize("e", [0.005, 0.01, -0.01])
def test_the_rate_error_is_measured_and_refused_naming_topic_rate_and_key(e: float, rate_hz: float) -> None:
    check = ClockRateCheck("/ship/imu")
    errors = run(check, stream(e, rate_hz=rate_hz, duration=40.0))
    assert check.rate_error is not None
    assert check.rate_error == pytest.approx(e, abs=5e-5)  # 5 ms jitter, 0.3 s stalls
    assert errors, "not refused"
    first, message = errors[0][0], errors[-1][1]
    assert 16.0 < first < 19.0, f"first refused at {first:.2f} s (window 20 s, judged from 80 %)"
    assert all(t >= first for t, _ in errors) and errors[-1][0] > 39.0, "the ERROR did not hold"
    side = "fast" if e > 0 else "slow"
    assert message.startswith(f"/ship/imu: header.stamp runs {abs(e) * 100:.2f} % {side} against "
                              "the node's clock over the last 1")
    assert "input.max_clock_rate_error = 0.002" in message


@pytest.mark.parametrize("rate_hz", [1.0, 10.0, 100.0, 400.0])
@pytest.mark.parametrize("e", [50e-6, -50e-6, 0.0])
def test_a_crystal_with_jitter_and_stalls_is_never_refused(e: float, rate_hz: float) -> None:
    """50 ppm (a sensor crystal), 5 ms of delivery jitter and a 0.3 s stall every 7 s, 1-400 Hz."""
    for seed in range(3):
        check = ClockRateCheck("/ship/imu")
        assert run(check, stream(e, rate_hz=rate_hz, duration=120.0, seed=seed)) == []
        assert check.rate_error is not None and abs(check.rate_error - e) < 3e-4


def test_a_just_too_fast_clock_at_one_hertz_is_refused() -> None:
    check = ClockRateCheck("/tow/angle")
    assert run(check, stream(0.004, rate_hz=1.0, duration=60.0))
    assert check.rate_error == pytest.approx(0.004, abs=3e-4)


def test_refused_while_wrong_then_clears_once_the_stamps_agree_again() -> None:
    """1 % fast for 40 s, then the driver is fixed: the stamps go on at the node's rate from
    where they were (0.4 s ahead, inside input.max_stamp_offset)."""
    check = ClockRateCheck("/ship/pose")
    errors = run(check, stream(0.01, duration=40.0))
    assert errors and errors[-1][0] > 39.0
    later = [(t, EPOCH + 0.4 + t, now) for t, _, now in stream(0.0, duration=40.0, t_start=40.0)]
    after = run(check, iter(later))
    assert after, "the ERROR cleared at once: a window still full of the fault"
    cleared = after[-1][0]
    assert cleared < 40.0 + 0.5 * 20.0 + 1.5, f"still refused {cleared - 40.0:.1f} s after the fix"
    assert check.problem is None and abs(check.rate_error or 0.0) < 1e-4


@pytest.mark.parametrize("back", [30.0, 3600.0])
def test_a_new_time_line_is_not_a_rate(back: float) -> None:
    """A recording looped on /clock: the stamps and the node's (simulated) clock both jump back;
    and a sensor clock stepped back alone (a driver restart on a stamped sample count)."""
    check = ClockRateCheck("/ship/imu")
    samples = list(stream(0.0, duration=30.0))
    looped = [(t, s - back, now - back) for t, s, now in stream(0.0, duration=30.0, t_start=30.0)]
    assert run(check, iter(samples + looped)) == []
    assert check.restarts == 1
    check = ClockRateCheck("/ship/imu")
    stepped = [(t, s - back, now) for t, s, now in stream(0.0, duration=30.0, t_start=30.0)]
    assert run(check, iter(samples + stepped)) == []
    assert check.restarts == 1


@pytest.mark.parametrize("step", [0.05, 0.3, -0.3, 0.9])
@pytest.mark.parametrize("gap", [0.0, 5.0])
def test_an_offset_step_or_a_dropout_and_resumption_is_not_a_rate(step: float, gap: float) -> None:
    """The stamps resume ``step`` s off after a dropout of ``gap`` s (a driver restarted, a clock
    stepped forward): one step, not a slope; the window's other half is flat."""
    check = ClockRateCheck("/ship/imu")
    before = list(stream(0.0, duration=30.0))
    after = [(t, s + step, now) for t, s, now in stream(0.0, duration=60.0, t_start=30.0 + gap)]
    assert run(check, iter(before + after)) == []


def lockstep(step_period: float, duration: float, rate_hz: float, lead: Callable[[int], bool]
             ) -> Iterator[tuple[float, float, float]]:
    """Simulated time: /clock ticks ``step_period``; a sample stamped t_k is taken at clock t_k,
    or at t_{k-1} when ``lead(k)`` (``/tow/angle(t_k)`` precedes ``/clock t_k``)."""
    n = round(duration * rate_hz)
    for k in range(1, n):
        t = k / rate_hz
        tick = math.floor(t / step_period + 1e-9) * step_period
        yield t, t, tick - step_period if lead(k) else tick


@pytest.mark.parametrize("rate_hz", [1.0, 100.0, 400.0])
def test_lockstep_and_a_stepped_or_paused_simulated_clock_are_not_a_rate(rate_hz: float) -> None:
    """Lockstep (/clock at 100 Hz, inputs one step ahead by turns); a clock that steps 0.1 s at a
    time (a player at --rate 10 with /clock at 100 Hz of wall time); a clock paused 10 s with
    nothing sent, then on."""
    rng = random.Random(3)
    for step_period in (0.01, 0.1):
        check = ClockRateCheck("/ship/pose")
        assert run(check, lockstep(step_period, 90.0, rate_hz, lambda _k: rng.random() < 0.5)) == []
        # (a 1 Hz stream on a 0.1 s clock: the fit is 0.2 % off, and its scatter says so)
        assert abs(check.rate_error or 0.0) < (5e-3 if step_period * rate_hz < 1.0 else 1e-3)
    check = ClockRateCheck("/ship/pose")
    samples = list(lockstep(0.01, 30.0, rate_hz, lambda k: k % 2 == 0))
    paused = [(t + 10.0, s + 10.0, now) for t, s, now in samples if now == samples[-1][2]]
    resumed = [(t + 40.0, s + 40.0, now + 40.0) for t, s, now in samples]
    assert run(check, iter(samples + paused + resumed)) == []


def test_a_start_up_backlog_is_not_a_rate() -> None:
    """A late-matched subscription gets 5 s of history at once, then the live stream."""
    check = ClockRateCheck("/sheave/displacement")
    backlog = [(k / 100.0, EPOCH + k / 100.0, EPOCH + 5.0) for k in range(500)]
    assert run(check, iter(backlog + list(stream(0.0, t_start=5.0, duration=60.0)))) == []


def test_off_and_a_short_window() -> None:
    check = ClockRateCheck("/ship/imu", max_error=0.0)
    assert run(check, stream(0.05, duration=30.0)) == [] and check.rate_error is None
    check = ClockRateCheck("/ship/imu", window=4.0)  # 0.2 s bins
    errors = run(check, stream(0.01, duration=10.0, stall=0.0, jitter=0.002))
    assert errors and errors[0][0] < 4.0
    assert check.rate_error == pytest.approx(0.01, abs=5e-4)
    assert "over the last 4 s" in errors[-1][1]
    with pytest.raises(ValueError, match=r"input\.max_clock_rate_error"):
        ClockRateCheck("/ship/imu", max_error=-0.1)
    with pytest.raises(ValueError, match=r"input\.clock_rate_window"):
        ClockRateCheck("/ship/imu", window=0.0)
