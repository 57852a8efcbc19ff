"""Validation of incoming samples, shared by every node's core (pure: no rclpy).

Every check returns :class:`tow_common.health.Health` items that name the topic, the field
and the offending value, so a node can put them on ``/diagnostics`` as they are. A core decides
what is safe to do with a rejected sample; the guard only says what is wrong.

* :class:`StreamGuard` follows one input stream: stamps must be finite and strictly increasing
  (a duplicated stamp and an out-of-order stamp are both rejected, and the stream's state is not
  changed by them), fields must be finite, and the stream is stale when no *valid* sample has
  arrived for ``stale_timeout`` seconds of the caller's clock.
* :func:`check_finite`, :func:`check_range`, :func:`check_tow_angle`, :func:`check_unit_quaternion`
  are stateless checks to combine with it.
* :func:`check_stamp_offset` rejects a stamp far from the receiving node's clock (a sensor clock
  stepped by NTP/PTP, a driver restart, a GNSS-vs-system time mix-up). Nodes call it *before* a
  sample reaches a core, so the core's :class:`StreamGuard` never adopts such a stamp as its
  newest one: one sample stamped 60 s ahead would otherwise make every later valid sample "out
  of order" for 60 s. :class:`StreamGuard` runs the same check itself when given ``now``.
* :class:`ClockRateCheck` finds a sensor clock running at the wrong rate (a driver stamping
  sample counts at a wrong nominal rate): the slope of the stamps against the node's clock over
  a sliding window, long before the offset grows past ``input.max_stamp_offset``.
* :class:`InputCounter` counts one stream's samples per diagnostics period (received, dropped
  from a backlog, rejected) and reports the rate, WARN above ``input.max_rate`` or in a burst.

Health names are ``"input <topic>"`` so a diagnostics viewer groups them per stream.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping, Sequence

from tow_common.health import Health, Level


def health_name(topic: str) -> str:
    """The Health name the guard uses for ``topic``."""
    return f"input {topic}"


def _fmt(value: float) -> str:
    return f"{value:.9g}" if isinstance(value, float) else repr(value)


def problem(topic: str, field: str, value: object, message: str, level: Level = Level.ERROR) -> Health:
    """A Health naming topic, field and value: ``"<topic>: <field> = <value> <message>"``."""
    shown = _fmt(value) if isinstance(value, float) else str(value)
    return Health(
        health_name(topic),
        level,
        f"{topic}: {field} = {shown} {message}",
        {"topic": topic, "field": field, "value": shown},
    )


def ok(topic: str, message: str = "ok", values: Mapping[str, str] | None = None) -> Health:
    """An OK status for ``topic``."""
    return Health(health_name(topic), Level.OK, f"{topic}: {message}", dict(values or {}))


def check_stamp_offset(topic: str, stamp: float, now: float | None, tolerance: float | None) -> Health | None:
    """ERROR if ``stamp`` is more than ``tolerance`` s from the clock reading ``now`` (ahead or
    behind), else ``None``; ``None`` too when there is no clock reading (``now`` None, e.g. a
    simulated clock that has not started) or no tolerance. A non-finite stamp is left to
    :meth:`StreamGuard.check_stamp`.

    The message names topic, stamp, offset and tolerance, e.g. ``/ship/imu: header.stamp =
    1790000060 is 60.000 s ahead of the node clock (1790000000; tolerance input.max_stamp_offset =
    1 s); sample dropped``.
    """
    if now is None or tolerance is None or not math.isfinite(stamp):
        return None
    offset = stamp - now
    if abs(offset) <= tolerance:
        return None
    side = "ahead of" if offset > 0 else "behind"
    shown = f"{stamp:.9g}"
    return Health(
        health_name(topic),
        Level.ERROR,
        f"{topic}: header.stamp = {shown} is {abs(offset):.3f} s {side} the node clock ({now:.9g}; "
        f"tolerance input.max_stamp_offset = {tolerance:g} s); sample dropped",
        {"topic": topic, "field": "header.stamp", "value": shown, "offset_s": f"{offset:.6g}",
         "tolerance_s": f"{tolerance:g}"},
    )


def fields_to_check(names: Sequence[str], values: Sequence[float]) -> dict[str, float] | None:
    """``values`` (floats) named by ``names``, for :func:`check_finite` and
    :meth:`StreamGuard.accept`; None when every value is finite, as in nearly every sample: then
    there is nothing to report and no dict is built (the per-sample callers)."""
    return None if all(map(math.isfinite, values)) else dict(zip(names, values, strict=True))


def check_finite(topic: str, fields: Mapping[str, float]) -> list[Health]:
    """One ERROR per field that is NaN or infinite (or not a number at all)."""
    try:  # every field a finite number (the case of nearly every sample): nothing to build
        if all(map(math.isfinite, fields.values())):
            return []
    except TypeError:  # a value math.isfinite does not take (a string, None): named below
        pass
    out: list[Health] = []
    for name, value in fields.items():
        try:
            number = float(value)
        except (TypeError, ValueError):
            out.append(problem(topic, name, value, "is not a number"))
            continue
        if not math.isfinite(number):
            out.append(problem(topic, name, number, "is not finite"))
    return out


def check_range(
    topic: str,
    field: str,
    value: float,
    low: float,
    high: float,
    *,
    low_inclusive: bool = True,
    high_inclusive: bool = True,
    unit: str = "",
) -> list[Health]:
    """ERROR if ``value`` is outside ``low..high`` (bounds inclusive unless told otherwise)."""
    if not math.isfinite(value):
        return [problem(topic, field, value, "is not finite")]
    below = value < low or (value == low and not low_inclusive)
    above = value > high or (value == high and not high_inclusive)
    if below or above:
        lo, hi = ("[" if low_inclusive else "("), ("]" if high_inclusive else ")")
        return [problem(topic, field, value, f"{unit} is outside {lo}{low:g}, {high:g}{hi} {unit}".strip())]
    return []


def check_tow_angle(
    topic: str, field: str, angle_rad: float, *, min_deg: float = 0.0, max_deg: float = 90.0,
    max_inclusive: bool = True,
) -> list[Health]:
    """ERROR unless ``min_deg < angle <= max_deg`` (``< max_deg`` with ``max_inclusive`` False;
    the tow line leaves the sheave going down).

    The message gives the angle in rad and deg, e.g.
    ``/tow/angle: position[0] = 1.74532925 rad (100 deg) is outside (0, 90] deg``.
    """
    if not math.isfinite(angle_rad):
        return [problem(topic, field, angle_rad, "is not finite")]
    deg = math.degrees(angle_rad)
    if deg <= min_deg or deg > max_deg or (deg == max_deg and not max_inclusive):
        return [
            problem(
                topic,
                field,
                f"{angle_rad:.9g} rad ({deg:.6g} deg)",
                f"is outside ({min_deg:g}, {max_deg:g}{']' if max_inclusive else ')'} deg",
            )
        ]
    return []


#: What imu_to_sheave needs each ``sensor_msgs/Imu`` quantity for, by its covariance field.
IMU_QUANTITIES = (
    ("orientation_covariance[0]", "orientation", "the sheave's lever arm and the heave's vertical "
     "need it (an AHRS, MRU or INS)"),
    ("angular_velocity_covariance[0]", "angular velocity", "the sheave's velocity needs it"),
    ("linear_acceleration_covariance[0]", "linear acceleration", "the heave estimate needs it"),
)


def check_imu_provided(topic: str, covariance0: Sequence[float]) -> list[Health]:
    """One ERROR per quantity of a ``sensor_msgs/Imu`` the sensor says it does not provide:
    element 0 of its covariance is -1 (REP-145). ``covariance0``: element 0 of the orientation,
    angular velocity and linear acceleration covariances. Such a sample carries a placeholder
    (often the identity quaternion or zeros), which taken as a measurement would be silently
    wrong output."""
    return [problem(topic, field, value, f"(REP-145): the sensor does not provide {what}, and {why}; "
                    "sample dropped")
            for (field, what, why), value in zip(IMU_QUANTITIES, covariance0, strict=True)
            if value == -1.0]


def check_unit_quaternion(
    topic: str, field: str, q: Sequence[float], *, tolerance: float = 1e-3
) -> list[Health]:
    """ERROR if quaternion ``q`` (any order of 4 components) has non-finite parts or ``| |q| - 1 | > tol``."""
    try:  # (map and a list, not generators: the same calls and sum, in the same order, cheaper)
        finite = all(map(math.isfinite, q))
    except TypeError:
        finite = False
    if not finite:  # the report is built only when there is something to report
        return check_finite(topic, {f"{field}[{i}]": v for i, v in enumerate(q)})
    norm = math.sqrt(sum([float(v) ** 2 for v in q]))
    if norm == 0.0:  # REP-145: an IMU without an orientation estimate sends zeros (covariance -1)
        return [problem(topic, field, "(0, 0, 0, 0)",
                        "is all zeros: the sensor gives no orientation (REP-145: "
                        "orientation_covariance[0] = -1), and one is needed (an AHRS, MRU or INS)")]
    if abs(norm - 1.0) > tolerance:
        return [
            problem(topic, field, f"norm {norm:.9g}", f"is not a unit quaternion (tolerance {tolerance:g})")
        ]
    return []


class FrozenWatch:
    """A sensor stream whose every value repeats to the last bit while its stamps go on: a stuck
    sensor, or a driver that republishes its last sample once its serial link is gone. A real
    MRU or IMU has noise in every field, so the same floats in all of them for ``timeout`` s do
    not come from a ship at sea; taken as measurements they would be a ship at rest, with every
    status OK. ``check(stamp, values)`` gives an ERROR (and the caller drops the sample) from the
    first sample that repeats the run's first for ``timeout`` s or more, until a value changes.
    A run is samples at most ``timeout / 4`` apart: a sensor silent for a while that comes back
    with the same value has not been republishing (that is a dropout, the stream guards' matter).
    ``timeout`` 0: off."""

    def __init__(self, topic: str, timeout: float) -> None:
        if not (timeout >= 0.0 and math.isfinite(timeout)):
            raise ValueError(f"{topic}: input.frozen_timeout must be >= 0 s, got {timeout}")
        self.topic = topic
        self.timeout = float(timeout)
        self._values: tuple[float, ...] | None = None
        self._since = 0.0  # stamp of the first sample of the current run of equal values, s
        self._last = 0.0  # stamp of the run's newest sample, s
        self.frozen = 0  # samples refused

    def check(self, stamp: float, values: tuple[float, ...]) -> Health | None:
        """None for a sample to take; an ERROR naming the run for a frozen one."""
        last, self._last = self._last, stamp
        # (the usual sample: a new value, one tuple comparison)
        if values != self._values or not 0.0 <= stamp - last <= 0.25 * self.timeout:
            self._values, self._since = values, stamp
            return None
        held = stamp - self._since
        if not (self.timeout > 0.0 and held >= self.timeout):
            return None
        self.frozen += 1
        return Health(
            health_name(self.topic), Level.ERROR,
            f"{self.topic}: every field has repeated to the last bit for {held:.3g} s (since "
            f"header.stamp = {self._since:.9g}): a stuck sensor, or a driver republishing its last "
            "sample? A ship at sea is never that still; samples dropped until a value changes "
            "(input.frozen_timeout)",
            {"topic": self.topic, "field": "all", "value": "frozen", "since": f"{self._since:.9g}",
             "held_s": f"{held:.6g}"},
        )


#: Stamps in a row, each newer than the one before, all older than a stream's newest stamp by
#: more than its stale timeout, that start a new time line (:class:`StreamGuard`): at 100 Hz,
#: 20 ms of a stepped-back stream are dropped; a lone stray old stamp never restarts it.
RESTART_SAMPLES = 3


class StreamGuard:
    """Stamp order, finiteness and staleness of one input stream.

    ``accept(stamp, fields, extra, now)`` returns the problems of one sample; the sample is valid
    when the list is empty. A sample with a bad stamp (non-finite, equal to or older than the newest
    stamp seen, or, with ``max_stamp_offset`` and a clock reading ``now``, farther than that from
    ``now``: :func:`check_stamp_offset`) leaves the guard unchanged: a rejected stamp is never
    remembered, so it cannot make later good samples look out of order. A sample with a good
    stamp but bad fields (or ``extra`` problems from the caller's own checks) advances the newest
    stamp, so a later copy of it is still caught as a duplicate, but not the last *valid* stamp
    that staleness is measured from.

    **A new time line.** A clock stepped back (an NTP/PTP correction of the clock that stamps the
    samples), a recording played again from its start, a driver restarted with its clock: then
    every later stamp is older than the newest one seen, and a guard that only dropped them would
    hold the stream for as long as the step (hours, or for ever for a looped recording). So a
    stamp older than the newest by more than ``stale_timeout`` (not a late sample: a step back)
    that is the :data:`RESTART_SAMPLES`-th in a row of such stamps, each newer than the one before
    it, starts a new time line: the guard forgets the old one and takes that stamp as its newest
    (:attr:`restarts` counts this, :attr:`restart_notice` says it, a WARN), so the sample passes.
    The caller then restarts whatever it keeps in time (:attr:`restarts` changed); the ones before
    it in the run were dropped as out of order. A stamp far from the receiving node's own clock is
    refused before it gets here (:func:`check_stamp_offset`), so a restarted sensor clock that is
    not the node's stays refused.
    """

    def __init__(self, topic: str, stale_timeout: float, max_stamp_offset: float | None = None):
        if not (stale_timeout > 0 and math.isfinite(stale_timeout)):
            raise ValueError(
                f"{topic}: stale_timeout must be a positive number of seconds, got {stale_timeout}"
            )
        if max_stamp_offset is not None and not max_stamp_offset > 0:
            raise ValueError(f"{topic}: max_stamp_offset must be positive, got {max_stamp_offset}")
        self.topic = topic
        self.stale_timeout = float(stale_timeout)
        self.max_stamp_offset = max_stamp_offset
        self.last_stamp: float | None = None
        self.last_valid_stamp: float | None = None
        self._since: float | None = None  # first time the guard saw a clock reading
        #: Time lines started (see the class docstring), and the WARN of the latest start.
        self.restarts = 0
        self.restart_notice: Health | None = None
        self._back: tuple[float, int] | None = None  # (newest stamp, length) of a run of step-backs
        self._notice_due = False  # the next accept reports restart_notice

    def check_stamp(self, stamp: float, now: float | None = None) -> list[Health]:
        """Problems with ``stamp`` alone, against clock reading ``now`` if given. It changes the
        guard only to follow a step back of the stamps (the class docstring): the stamp that
        completes one starts the new time line and passes."""
        if not math.isfinite(stamp):
            return [problem(self.topic, "header.stamp", stamp, "is not finite; sample dropped")]
        if now is not None and self.max_stamp_offset is not None:  # (else check_stamp_offset: None)
            far = check_stamp_offset(self.topic, stamp, now, self.max_stamp_offset)
            if far is not None:
                return [far]
        if self.last_stamp is not None:
            if stamp == self.last_stamp:
                return [
                    problem(
                        self.topic,
                        "header.stamp",
                        stamp,
                        "duplicates the previous stamp; sample dropped",
                        Level.WARN,
                    )
                ]
            if stamp < self.last_stamp:
                if self._stepped_back(stamp):
                    return []
                return [
                    problem(
                        self.topic,
                        "header.stamp",
                        stamp,
                        f"is older than the previous stamp {self.last_stamp:.9g} (out of order); "
                        "sample dropped",
                        Level.WARN,
                    )
                ]
            self._back = None  # a stamp on the time line ends any run of step-backs
        return []

    def _stepped_back(self, stamp: float) -> bool:
        """Follow a run of stamps older than the newest by more than ``stale_timeout``; True (the
        guard now on the new time line, the notice set) when ``stamp`` completes one."""
        assert self.last_stamp is not None
        step = self.last_stamp - stamp
        if step <= self.stale_timeout:  # late, not a step back (and it breaks any run)
            self._back = None
            return False
        run = self._back
        length = run[1] + 1 if run is not None and stamp > run[0] else 1
        if length < RESTART_SAMPLES:
            self._back = (stamp, length)
            return False
        self._back = None
        self.restarts += 1
        self.restart_notice = problem(
            self.topic, "header.stamp", stamp,
            f"is {step:.6g} s before the newest stamp {self.last_stamp:.9g}, and {RESTART_SAMPLES} "
            "stamps in order came from there: the stamps stepped back (a clock step, a recording "
            "played again, a restarted driver); the stream restarts on the new time line",
            Level.WARN)
        self.last_stamp = None
        self.last_valid_stamp = None
        self._since = None
        self._notice_due = True
        return True

    def accept(
        self, stamp: float, fields: Mapping[str, float] | None = None, extra: Sequence[Health] = (),
        now: float | None = None, *, stamp_checked: bool = False,
    ) -> list[Health]:
        """Check one sample (against clock reading ``now`` if given); record it when valid.
        Returns its problems (empty = valid). ``stamp_checked``: the caller has just had
        :meth:`check_stamp` pass this stamp (and ``now``) with nothing in between, so it is not
        checked again (it would pass again). The sample that starts a new time line is recorded
        but not valid: its problems are the :attr:`restart_notice` (WARN), so the caller, which
        restarts its own state on it, takes the next one."""
        stamp = float(stamp)
        if not stamp_checked:
            bad = self.check_stamp(stamp, now)
            if bad:
                return bad
        if self._since is None:
            self._since = stamp
        self.last_stamp = stamp
        # (no fields and no extra: check_finite of nothing, [] + [], as a new list)
        bad = check_finite(self.topic, fields or {}) + list(extra) if fields or extra else []
        if self._notice_due:
            self._notice_due = False
            assert self.restart_notice is not None
            bad.insert(0, self.restart_notice)
        if not bad:
            self.last_valid_stamp = stamp
        return bad

    def age(self, now: float) -> float | None:
        """Seconds since the last valid sample (``None`` if there never was one)."""
        return None if self.last_valid_stamp is None else now - self.last_valid_stamp

    def stale(self, now: float) -> Health | None:
        """STALE when no valid sample for more than ``stale_timeout`` s of ``now``, else ``None``.

        Before any valid sample the timeout runs from the first ``now`` (or stamp) the guard saw.
        """
        if self._since is None:
            self._since = now
        if self.last_valid_stamp is None:
            waited = now - self._since
            if waited > self.stale_timeout:
                return Health(
                    health_name(self.topic),
                    Level.STALE,
                    f"{self.topic}: no valid message for {waited:.3g} s (timeout {self.stale_timeout:g} s)",
                    {"topic": self.topic, "field": "header.stamp", "value": "none", "age_s": f"{waited:.6g}"},
                )
            return None
        age = now - self.last_valid_stamp
        if age > self.stale_timeout:
            return Health(
                health_name(self.topic),
                Level.STALE,
                f"{self.topic}: stale, last valid header.stamp = {self.last_valid_stamp:.9g} "
                f"is {age:.3g} s old "
                f"(timeout {self.stale_timeout:g} s)",
                {
                    "topic": self.topic,
                    "field": "header.stamp",
                    "value": f"{self.last_valid_stamp:.9g}",
                    "age_s": f"{age:.6g}",
                },
            )
        return None


def publishers_name(topic: str) -> str:
    """The Health name of an input's publisher count (``node_runtime.InputStream``)."""
    return f"publishers {topic}"


def publishers_health(topic: str, count: int, nodes: Sequence[str]) -> Health:
    """The status of ``count`` publishers on an input ``topic`` (``nodes``: their node names, for
    the message): OK for at most one, else ERROR (field ``publishers``): samples of two sources
    interleaved on one topic cannot be told apart, so none is taken."""
    values = {"topic": topic, "field": "publishers", "value": str(count), "nodes": ", ".join(nodes)}
    if count <= 1:
        return Health(publishers_name(topic), Level.OK, f"{topic}: {count} publisher", values)
    return Health(
        publishers_name(topic), Level.ERROR,
        f"{topic}: {count} publishers ({', '.join(nodes) or 'unnamed'}): samples from more than one "
        "source cannot be told apart, so none is taken until one publisher is left (two sensors, "
        "or two compensators, on one topic? a process that died without closing stays listed "
        "until its DDS lease ends, about 20 s)", values)


def rate_name(topic: str) -> str:
    """The Health name of :class:`InputCounter` for ``topic``."""
    return f"rate {topic}"


class InputCounter:
    """Samples of one input stream per diagnostics period: the rate, backlog drops and bursts.

    The node calls :meth:`received` for every sample it takes from the middleware (``now`` = a
    wall or monotonic clock reading, s), :meth:`dropped` for samples it threw away unprocessed
    (a backlog: only the newest few are processed) and :meth:`rejected` for samples refused by a
    check. :meth:`report` closes the period and returns its status: OK with the counts and the
    rate, or WARN when the stream came faster than ``max_rate`` Hz over the period, or in a burst
    (more than ``max_rate * burst_window`` samples within one ``burst_window``), or when samples
    were dropped. Nothing is dropped silently: every drop is in ``dropped`` and in the totals.
    Cheap per sample (a comparison and two additions): it runs on the latency path.
    """

    def __init__(self, topic: str, max_rate: float, burst_window: float = 0.1) -> None:
        if not (max_rate > 0 and math.isfinite(max_rate)):
            raise ValueError(f"{topic}: max_rate must be a positive number of Hz, got {max_rate}")
        if not burst_window > 0:
            raise ValueError(f"{topic}: burst_window must be positive, got {burst_window}")
        self.topic = topic
        self.name = rate_name(topic)
        self.max_rate = float(max_rate)
        self.burst_window = float(burst_window)
        self._burst_limit = max_rate * burst_window  # samples in one window
        self.total_received = 0
        self.total_dropped = 0
        self.total_rejected = 0
        self._period_start: float | None = None
        self._received = 0
        self._dropped = 0
        self._rejected = 0
        self._window_end = -math.inf
        self._window_count = 0
        self._peak = 0  # most samples in one burst window this period
        self._flagged = False  # an over-rate window was already signalled this period

    def received(self, now: float, n: int = 1) -> bool:
        """``n`` samples arrived at ``now``. True the first time in a period that a burst window
        overflows (so the node can report at once, not only at the end of the period)."""
        if self._period_start is None:
            self._period_start = now
        self._received += n
        self.total_received += n
        if now >= self._window_end:
            self._window_end = now + self.burst_window
            self._window_count = n
        else:
            self._window_count += n
        if self._window_count > self._peak:
            self._peak = self._window_count
            if self._peak > self._burst_limit and not self._flagged:
                self._flagged = True
                return True
        return False

    def dropped(self, n: int = 1) -> None:
        """``n`` samples were taken but not processed (backlog)."""
        self._dropped += n
        self.total_dropped += n

    def rejected(self, n: int = 1) -> None:
        """``n`` samples were refused by a check (e.g. :func:`check_stamp_offset`)."""
        self._rejected += n
        self.total_rejected += n

    def status(self, now: float) -> Health:
        """The status of the period so far (does not close it)."""
        start = self._period_start if self._period_start is not None else now
        span = now - start
        rate = self._received / span if span > 0 else 0.0
        peak_rate = self._peak / self.burst_window
        values = {
            "topic": self.topic,
            "received": str(self._received),
            "dropped": str(self._dropped),
            "rejected": str(self._rejected),
            "period_s": f"{span:.3g}",
            "rate_hz": f"{rate:.4g}",
            "peak_rate_hz": f"{peak_rate:.4g}",
            "max_rate_hz": f"{self.max_rate:g}",
            "total_received": str(self.total_received),
            "total_dropped": str(self.total_dropped),
            "total_rejected": str(self.total_rejected),
        }
        counts = (f"{self._received} received, {self._dropped} dropped, {self._rejected} rejected in "
                  f"{span:.3g} s")
        problems = []
        if span >= self.burst_window and rate > self.max_rate:  # (a shorter period says nothing)
            problems.append(f"{rate:.4g} Hz is above input.max_rate = {self.max_rate:g} Hz")
        if self._peak > self._burst_limit:
            problems.append(f"burst of {self._peak} samples in {self.burst_window:g} s "
                            f"({peak_rate:.4g} Hz, input.max_rate = {self.max_rate:g} Hz)")
        if self._dropped:
            problems.append(f"{self._dropped} dropped unprocessed (a backlog thinned, the newest kept)")
        if problems:
            return Health(self.name, Level.WARN, f"{self.topic}: {'; '.join(problems)} ({counts})", values)
        return Health(self.name, Level.OK, f"{self.topic}: {rate:.4g} Hz ({counts})", values)

    def report(self, now: float) -> Health:
        """The status of the period ending at ``now``; a new period starts."""
        health = self.status(now)
        self._period_start = now
        self._received = self._dropped = self._rejected = 0
        self._window_end, self._window_count, self._peak = -math.inf, 0, 0  # windows start afresh
        self._flagged = False
        return health


#: Defaults of ``input.max_clock_rate_error`` (a fraction) and ``input.clock_rate_window`` (s).
DEFAULT_MAX_CLOCK_RATE_ERROR = 0.002
DEFAULT_CLOCK_RATE_WINDOW = 20.0
#: Bins of one window (:class:`ClockRateCheck`): a bin spans at least ``window / RATE_BINS`` s
#: of the node's clock and at least :data:`RATE_BIN_SAMPLES` samples.
RATE_BINS = 20
RATE_BIN_SAMPLES = 3
#: A stamp this much older than the newest one (s), or a node clock this much before its last
#: reading, is a step back (not a late sample, not a reading of the same instant): the rate
#: estimate starts again (a new time line).
RATE_RESTART_STEP_S = 1.0


def _slope(points: Sequence[tuple[float, float]]) -> tuple[float, float]:
    """Least-squares slope b of ``y = a + b x`` through ``points`` ``(x, y)`` (at least two, not
    all at one x), ``b = sum (x - xm)(y - ym) / sum (x - xm)^2``, and its standard error from the
    residuals, ``sqrt(sum r^2 / (n - 2) / sum (x - xm)^2)`` (0 for two points)."""
    n = len(points)
    xm = sum(p[0] for p in points) / n
    ym = sum(p[1] for p in points) / n
    sxx = sum((p[0] - xm) ** 2 for p in points)
    if not sxx > 0.0:
        return 0.0, math.inf
    b = sum((p[0] - xm) * (p[1] - ym) for p in points) / sxx
    if n <= 2:
        return b, 0.0
    rss = sum((p[1] - ym - b * (p[0] - xm)) ** 2 for p in points)
    return b, math.sqrt(rss / (n - 2) / sxx)


class ClockRateCheck:
    """The rate of one stream's stamps against the receiving node's clock: a sensor clock running
    fast or slow, found long before its offset reaches ``input.max_stamp_offset``.

    Causes: a driver that stamps ``sample_count * nominal_dt`` while the sensor runs at 99.5 Hz
    (0.5 % fast), a free-running sensor oscillator, a wrong configured rate. The stamps' dt is
    then off by that fraction: the heave estimator integrates over the wrong dt (about 1 mm of IMU
    heave per 1 % on the flume motion), and the live winch places setpoints by their stamps.

    **Estimate.** For each sample the node's clock ``r`` (s) when it is taken and its stamp ``s``
    (s) give the offset ``y = s - r``. With stamps running at ``1 + e`` times the node's rate,
    ``y = y0 + e r - delay``: the rate error ``e`` is the slope of ``y`` against ``r``. The delivery
    delay (DDS jitter of milliseconds, a stall of a loaded machine, a burst) is one-sided: it only
    lowers ``y``. So the samples are put in bins of at least ``window / 20`` s (1 s) of the
    node's clock and :data:`RATE_BIN_SAMPLES` (3) samples, and each bin keeps only its
    least-delayed sample (the largest ``y``): of the 100 samples of a 1 s bin at 100 Hz one sits on
    the delivery floor (tens of us on shared memory), and a stall or burst shorter than a bin
    changes nothing. ``e`` is the least-squares slope through the bins of the last ``window`` s of
    the node's clock: ``e = sum (r_i - rm)(y_i - ym) / sum (r_i - rm)^2``.

    **Precision.** With N bins over T s and a per-bin scatter sigma of the floor, the slope's
    standard error is ``sigma sqrt(12 / N) / T``: 1 ms over 20 bins of 20 s is 39 ppm. Whatever the
    scatter, a per-bin error bounded by E moves the slope by at most ``3 E / T``: 0.015 % per ms
    over 20 s (the default ``window``), 0.075 % for a floor that wanders by 5 ms, which takes a
    machine loaded for whole seconds. A shorter window is proportionally worse: 4 s, 0.075 % per ms.

    **Verdict.** ERROR when ``|e| > max_error + 3 s_e`` over a window at least 80 % full (and 6
    bins), ``s_e`` the slope's standard error from the fit's own residuals (a coarse clock, a
    1 Hz stream with a scattered floor: the fit cannot tell 0.2 %, so it does not claim it), and
    each half of the window's bins has a slope of the same sign, beyond ``max_error / 2``. A rate
    error runs through the whole window; a step of the offset (a clock stepped, a driver
    restarted, a dropout after which the stamps resume elsewhere) lies in one half or between
    them, and the other half is flat: a step is not a rate and is not reported as one (a step
    beyond ``input.max_stamp_offset`` is refused as such). The ERROR holds while the window says
    so: once the stamps agree again it clears about half a window later (when the newer half is
    flat; 1.9 s on a 3 s window in the live test). A node clock that goes back, or a stamp
    before the newest, by more than :data:`RATE_RESTART_STEP_S` (a new time line: a clock stepped
    back, a looped recording, a restarted driver) starts the estimate again; a dropout longer
    than the window empties it (its bins leave the window).

    **Threshold** (``input.max_clock_rate_error``, default 0.002 = 0.2 %). A sensor's crystal is
    within 20-100 ppm, and a node clock that NTP slews moves at most 500 ppm (ntpd's limit): the
    default is 20 times the worst crystal and 4 times the slew, and 2.7 times the worst-case
    error of the estimate over a 5 ms wander of the delivery floor. Below it the harm is small:
    0.2 % is 0.2 mm of flume heave and 0.2 % of a setpoint interval. Above it are the faults
    named above (0.5 % for 99.5 Hz stamped as 100 Hz), which the offset check would find only
    after ``input.max_stamp_offset / e`` (200 s at 0.5 %, 500 s at 0.2 %). 0 turns it off.

    ``observe(stamp, now)`` costs a few comparisons per sample; the fit runs when a bin closes.
    """

    def __init__(self, topic: str, max_error: float = DEFAULT_MAX_CLOCK_RATE_ERROR,
                 window: float = DEFAULT_CLOCK_RATE_WINDOW) -> None:
        if not (max_error >= 0.0 and math.isfinite(max_error)):
            raise ValueError(f"{topic}: input.max_clock_rate_error must be >= 0, got {max_error}")
        if not (window > 0.0 and math.isfinite(window)):
            raise ValueError(f"{topic}: input.clock_rate_window must be positive s, got {window}")
        self.topic = topic
        self.max_error = float(max_error)
        self.window = float(window)
        self.bin_width = self.window / RATE_BINS
        #: The newest estimate (None: the window not full enough yet), its span s and samples.
        self.rate_error: float | None = None
        self.span = 0.0
        self.samples = 0
        #: The ERROR while the rate is wrong (None: agreeing, or not known yet).
        self.problem: Health | None = None
        self.restarts = 0  #: estimates started again (a new time line)
        self._reset()

    def _reset(self) -> None:
        self._origin: float | None = None  # node clock at the start of the time line, s
        self._last_now = -math.inf
        self._last_stamp = -math.inf
        self._bins: deque[tuple[float, float, int]] = deque()  # (r - origin, y, samples) per bin
        self._bin_end = -math.inf  # node clock (from the origin) at which the open bin may close
        self._bin_x = 0.0
        self._bin_y = -math.inf  # the open bin's least-delayed sample
        self._bin_n = 0
        self.rate_error = None
        self.span = 0.0
        self.samples = 0
        self.problem = None

    def observe(self, stamp: float, now: float | None) -> Health | None:
        """Take one sample's ``stamp`` (s) and the node's clock ``now`` (s; None: no clock yet);
        the ERROR while the stamps' rate is wrong, else None."""
        if self.max_error == 0.0 or now is None or not math.isfinite(stamp):
            return None
        if (now < self._last_now - RATE_RESTART_STEP_S
                or stamp < self._last_stamp - RATE_RESTART_STEP_S):
            self.restarts += 1
            self._reset()
        self._last_now = now
        self._last_stamp = max(stamp, self._last_stamp)
        if self._origin is None:
            self._origin = now
        x = now - self._origin
        y = stamp - now
        if x >= self._bin_end and self._bin_n >= RATE_BIN_SAMPLES:
            self._close_bin()
        if self._bin_n == 0:
            self._bin_end = x + self.bin_width
        self._bin_n += 1
        if y > self._bin_y:
            self._bin_x, self._bin_y = x, y
        return self.problem

    def _close_bin(self) -> None:
        bins = self._bins
        bins.append((self._bin_x, self._bin_y, self._bin_n))
        self._bin_n, self._bin_y = 0, -math.inf
        newest = bins[-1][0]
        while bins and bins[0][0] < newest - self.window:
            bins.popleft()
        self.span = newest - bins[0][0]
        self.samples = sum(b[2] for b in bins)
        if len(bins) < 6 or self.span < 0.8 * self.window:
            self.rate_error = None
            self.problem = None
            return
        points = [(b[0], b[1]) for b in bins]
        e, error = _slope(points)
        self.rate_error = e
        mid = 0.5 * (points[0][0] + points[-1][0])
        first = [p for p in points if p[0] <= mid]
        second = [p for p in points if p[0] > mid]
        halves = [_slope(half)[0] if len(half) >= 2 else 0.0 for half in (first, second)]
        wrong = (abs(e) > self.max_error + 3.0 * error
                 and all(h * e > 0.0 and abs(h) > 0.5 * self.max_error for h in halves))
        self.problem = self._report(e) if wrong else None

    def _report(self, e: float) -> Health:
        side = "fast" if e > 0 else "slow"
        return Health(
            health_name(self.topic), Level.ERROR,
            f"{self.topic}: header.stamp runs {abs(e) * 100:.2f} % {side} against the node's clock "
            f"over the last {self.span:.0f} s ({self.samples} samples; tolerance "
            f"input.max_clock_rate_error = {self.max_error:g}): a sensor clock at the wrong rate, or "
            "a driver stamping its sample count at a wrong nominal rate? samples dropped until the "
            "stamps agree again",
            {"topic": self.topic, "field": "header.stamp", "value": f"{e:.6g}",
             "rate_error": f"{e:.6g}", "window_s": f"{self.span:.6g}",
             "tolerance": f"{self.max_error:g}"})
