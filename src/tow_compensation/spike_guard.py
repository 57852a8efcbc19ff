"""One-sample spikes in an IMU's acceleration, replaced before the heave filter integrates them.

A ship's acceleration is smooth at IMU rates: wave motion changes it by ``omega |a| dt`` per sample
(mm/s^2 at 50-400 Hz). A single corrupted sample (a bit error that passed the driver, an
electrical glitch, a one-sample attitude jump that rotates gravity sideways) is not; integrated
twice, it is a velocity step ``r dt`` that the drift-free filter turns into a displacement error of
order ``r dt / wc`` for a cut-off period: measured on the default bank at 50 Hz (Hs 2 m), one
0.5 g sample put the heave 0.69 m off and one 5 g sample 3.6 m, with status OK until the drift
check (``heave_drift``) saw it seconds later; on the flume filter one 0.5 g sample at 100 Hz was
63 mm on a 40 mm motion. Samples beyond the 16 g full scale are already ignored.

:class:`SpikeGuard` works on the corrected acceleration ``a = R (f - b) - g e_z`` (m/s^2, per
seakeeping axis), so an attitude spike is seen too. Each sample is compared with the straight
line through the last two accepted ones::

    r_k = a_k - (a_(k-1) + (a_(k-1) - a_(k-2)) (t_k - t_(k-1)) / (t_(k-1) - t_(k-2)))
    suspect when |r_k| > max(SPIKE_FLOOR, SPIKE_SIGMAS * 1.2533 <|r|>)   on any axis

``<|r|>`` is an exponential mean (time constant :data:`SCALE_TIME`; a plain mean over its first
samples, so it is known after a few) of the residuals, each clipped at the threshold, so spikes
do not raise it and a vibrating mount or a slow stream's coarse sampling does (1.2533 turns a
Gaussian's mean absolute value into its standard deviation). A suspect sample is held, not integrated; the
next sample decides:

* it is back on the line: the held sample was a spike. It is replaced by the straight line
  between its neighbours (counted in :attr:`replaced`), and both are integrated;
* it is off the line too: the change was real (a shock, a jump of the motion) and both samples
  are integrated as they came.

A clean stream is never delayed; a suspect sample is decided one sample late (while it is held the
estimator outputs its last estimate advanced by its velocity). A spike of two or more samples
(an IMU at 400 Hz glitching for 5 ms) is taken as real; the drift check then sees its effect.
What a false call costs is small by design: a real sample replaced by its neighbours' line, an
error of ``r dt`` in velocity at most, below what the threshold lets through anyway.
"""

from __future__ import annotations

from typing import Protocol

#: Smallest residual (m/s^2) called a spike: 0.03 g. Below it one sample at 50 Hz is at most
#: 6 mm/s of velocity, a few centimetres of heave through the default bank.
SPIKE_FLOOR = 0.3
#: Residuals, in standard deviations of the stream's own residual, called a spike above the floor.
SPIKE_SIGMAS = 8.0
#: Averaging time of the residual's scale, s.
SCALE_TIME = 10.0
#: Mean absolute value to standard deviation, for a Gaussian: sqrt(pi / 2).
MAD_TO_SIGMA = 1.2533

Sample = tuple[float, float, tuple[float, float, float]]  #: (t s, dt s, acceleration m/s^2)


class SpikeGuard:
    """Held, replaced or passed samples of the corrected acceleration (module docstring)."""

    def __init__(self, floor: float = SPIKE_FLOOR, sigmas: float = SPIKE_SIGMAS,
                 time_constant: float = SCALE_TIME) -> None:
        """``floor``: smallest residual called a spike, in the signal's unit (m/s^2 for the
        acceleration, m for a displacement); ``sigmas``; ``time_constant`` s."""
        self.floor = floor
        self.sigmas = sigmas
        self.time_constant = time_constant
        self.replaced = 0  #: spikes replaced since start (kept across resets)
        #: held samples whose next was off the line too, both taken as they came (kept across resets)
        self.jumps = 0
        #: (t s, 2 samples, residual) of the last of those: its first sample's residual on the
        #: axis farthest off (in the signal's unit)
        self.last_jump: tuple[float, int, float] | None = None
        #: the axis (0, 1, 2) on which the last replaced spike was farthest off its threshold
        self.last_axis = 0
        self.reset()

    def reset(self) -> None:
        """Forget the stream (a restart or a gap): the next two samples are taken as they come."""
        self._last: list[tuple[float, tuple[float, float, float]]] = []  # the last two accepted
        self._pending: Sample | None = None
        self._pending_off = (0, 0.0)  # the held sample's axis farthest off and its residual
        self._scale = [0.0, 0.0, 0.0]  # <|r|> per axis, in the signal's unit
        self._learnt = 0  # residuals in the scale so far

    @property
    def pending(self) -> bool:
        """A suspect sample is held."""
        return self._pending is not None

    def _residual(self, t: float, a: tuple[float, float, float]) -> tuple[float, float, float]:
        (t1, a1), (t2, a2) = self._last[-2], self._last[-1]
        ratio = (t - t2) / (t2 - t1) if t2 > t1 else 0.0
        return (a[0] - (a2[0] + (a2[0] - a1[0]) * ratio), a[1] - (a2[1] + (a2[1] - a1[1]) * ratio),
                a[2] - (a2[2] + (a2[2] - a1[2]) * ratio))

    def threshold(self, axis: int) -> float:
        """The residual beyond which a sample is suspect now on ``axis`` (0, 1, 2), signal's unit."""
        return self._thresholds()[axis]

    def _thresholds(self) -> list[float]:
        return [max(self.floor, self.sigmas * MAD_TO_SIGMA * s) for s in self._scale]

    def _learn(self, dt: float, r: tuple[float, float, float], limits: list[float]) -> None:
        self._learnt += 1
        g = max(min(1.0, dt / self.time_constant), 1.0 / self._learnt) if dt > 0.0 else 0.0
        for k in range(3):
            self._scale[k] += g * (min(abs(r[k]), limits[k]) - self._scale[k])

    def _accept(self, t: float, a: tuple[float, float, float]) -> None:
        self._last.append((t, a))
        if len(self._last) > 2:
            del self._last[0]

    def offer(self, t: float, dt: float, a: tuple[float, float, float]) -> list[Sample]:
        """The sample at ``t`` s, ``dt`` s after the previous one, acceleration ``a`` (m/s^2): the
        samples to integrate now, in order (none while one is held, two once it is decided)."""
        if len(self._last) < 2:
            self._accept(t, a)
            return [(t, dt, a)]
        r = self._residual(t, a)
        limits = self._thresholds()
        off = abs(r[0]) > limits[0] or abs(r[1]) > limits[1] or abs(r[2]) > limits[2]
        held = self._pending
        if held is None:
            if off:
                self._pending = (t, dt, a)
                self._pending_off = _farthest(r, limits)
                return []
            self._learn(dt, r, limits)
            self._accept(t, a)
            return [(t, dt, a)]
        self._pending = None
        tp, dtp, ap = held
        if off:  # the change was real: both as they came
            self.jumps += 1
            self.last_jump = (tp, 2, self._pending_off[1])
            self._learn(dt, r, limits)
            self._accept(tp, ap)
            self._accept(t, a)
            return [held, (t, dt, a)]
        t2, a2 = self._last[-1]  # the held sample was a spike: its neighbours' line instead
        f = (tp - t2) / (t - t2) if t > t2 else 0.5
        line = (a2[0] + f * (a[0] - a2[0]), a2[1] + f * (a[1] - a2[1]), a2[2] + f * (a[2] - a2[2]))
        self.replaced += 1
        self.last_axis = self._pending_off[0]
        self._learn(dt, r, limits)
        self._accept(tp, line)
        self._accept(t, a)
        return [(tp, dtp, line), (t, dt, a)]


def _farthest(r: tuple[float, float, float], limits: list[float]) -> tuple[int, float]:
    """``(axis, residual)`` of the axis of ``r`` farthest beyond its limit (relative to it)."""
    k = max(range(3), key=lambda i: abs(r[i]) / limits[i] if limits[i] > 0.0 else abs(r[i]))
    return k, r[k]


Point = tuple[float, float]  #: (t s, value)


class BurstGuard:
    """Spikes and bursts of up to ``reach`` samples of one scalar stream, replaced by the line
    between their neighbours; a longer excursion taken as it came and counted as a jump.

    The tow-line angle and the load-cell tension (``compensator``, ``winch``). Each sample is
    compared with the straight line through the last two accepted ones, extrapolated to its
    stamp (the residual ``r`` of :class:`SpikeGuard`); it is off when ``|r| > max(floor, sigmas *
    1.2533 <|r|>)`` (the scale learnt as in :class:`SpikeGuard`, from accepted samples only).
    Off samples are held, up to ``reach`` of them in a row:

    * a sample back on the line ends the burst: the held samples are replaced by the straight line
      between the last accepted sample and this one (:attr:`replaced` bursts,
      :attr:`replaced_samples` samples) and passed on with it;
    * the ``reach + 1``-th off sample in a row: the change was real, or a burst longer than the
      guard's reach. Every held sample is passed on as it came, :attr:`jumps` counts it and
      :attr:`last_jump` keeps ``(t of its first sample, samples, residual of its first)``, which
      the owner reports (a jump beyond the floor is not something its stream does).

    ``floor`` may be changed between samples (the tension's floor follows its level). A clean
    stream is never delayed; a held sample is passed on ``reach`` samples late at most. Stamps must
    increase (the owner's stamp check drops the others); :meth:`reset` after a gap or a new time
    line (the next two samples are taken as they come; held samples are dropped).
    """

    def __init__(self, floor: float, reach: int, sigmas: float = SPIKE_SIGMAS,
                 time_constant: float = SCALE_TIME) -> None:
        """``floor``: smallest residual called off, in the stream's unit; ``reach`` >= 1 samples."""
        if reach < 1:
            raise ValueError(f"BurstGuard reach must be >= 1 sample, got {reach}")
        self.floor = floor
        self.reach = reach
        self.sigmas = sigmas
        self.time_constant = time_constant
        self.replaced = 0  #: bursts (of 1..reach samples) replaced since start (kept across resets)
        self.replaced_samples = 0  #: samples replaced in them
        self.jumps = 0  #: excursions longer than ``reach`` taken as they came
        self.last_jump: tuple[float, int, float] | None = None  #: (t s, samples, residual) of the last
        self.reset()

    def reset(self) -> None:
        """Forget the stream: the next two samples are taken as they come; held ones are dropped."""
        self._last: list[Point] = []
        self._held: list[Point] = []
        self._scale = 0.0
        self._learnt = 0

    @property
    def pending(self) -> int:
        """Samples held now."""
        return len(self._held)

    @property
    def last_stamp(self) -> float | None:
        """Stamp of the newest accepted sample, s (None after a reset)."""
        return self._last[-1][0] if self._last else None

    @property
    def threshold(self) -> float:
        """The residual beyond which a sample is off now, in the stream's unit."""
        return max(self.floor, self.sigmas * MAD_TO_SIGMA * self._scale)

    def _accept(self, t: float, x: float) -> None:
        last = self._last
        last.append((t, x))
        if len(last) > 2:
            del last[0]

    def offer(self, t: float, x: float) -> list[Point]:
        """The sample ``x`` stamped ``t`` s: the samples to use now, in order (none while held)."""
        last = self._last
        if len(last) < 2:
            self._accept(t, x)
            return [(t, x)]
        (t1, x1), (t2, x2) = last
        r = x - (x2 + (x2 - x1) * ((t - t2) / (t2 - t1) if t2 > t1 else 0.0))
        limit = self.threshold
        held = self._held
        if abs(r) <= limit:
            self._learnt += 1
            g = max(min(1.0, (t - t2) / self.time_constant), 1.0 / self._learnt)
            self._scale += g * (abs(r) - self._scale)
            if not held:  # (the usual sample: on the line, nothing held)
                self._accept(t, x)
                return [(t, x)]
            # back on the line: the held samples were a burst, their neighbours' line instead
            span = t - t2
            out = [(th, x2 + (th - t2) / span * (x - x2) if span > 0.0 else x2) for th, _ in held]
            self.replaced += 1
            self.replaced_samples += len(held)
            self._held = []
            out.append((t, x))
            for point in out[-2:]:
                self._accept(*point)
            return out
        held.append((t, x))
        if len(held) <= self.reach:
            return []
        # off for more than the reach: a real change (or a burst longer than the guard sees)
        tj, xj = held[0]
        self.jumps += 1
        self.last_jump = (tj, len(held), xj - (x2 + (x2 - x1) * ((tj - t2) / (t2 - t1) if t2 > t1 else 0.0)))
        self._held = []
        for point in held[-2:]:
            self._accept(*point)
        return held


class CountingGuard(Protocol):
    """What :class:`SpikeLog` reads of a guard (:class:`BurstGuard`, :class:`SpikeGuard`)."""

    replaced: int
    jumps: int
    last_jump: tuple[float, int, float] | None


class SpikeLog:
    """What a :class:`BurstGuard` or a :class:`SpikeGuard` did lately, for a stream's status: the
    times of its replaced bursts within ``window`` s (``KEEPS_SPIKING`` of them make the stream's
    status WARN) and the last jump while it is younger than ``jump_window`` s
    (:data:`JUMP_REPORT_S`: at least one report of a once-a-second ``/diagnostics``).

    :meth:`note` after every offer keeps the window exact; an owner may instead note only
    after the offers that decided a held sample (those that returned two or more samples: the only
    ones that change the guard's counts) and once more when it reports, with the stamp of its
    latest sample (the window then prunes what is older): the same counts at the report, no
    per-sample cost (``imu_to_sheave``, ``heave_estimator``)."""

    def __init__(self, guard: CountingGuard, window: float = SCALE_TIME,
                 jump_window: float | None = None) -> None:
        self.guard = guard
        self.window = window
        self.jump_window = JUMP_REPORT_S if jump_window is None else jump_window
        self._seen = (0, 0)  # the guard's (replaced, jumps) at the last look
        self._times: list[float] = []  # stamps of the replaced bursts within the window, s

    def note(self, t: float) -> None:
        """After each offer at stamp ``t`` s: take what the guard replaced since the last call."""
        g = self.guard
        if (g.replaced, g.jumps) == self._seen:
            if self._times and t - self._times[0] > self.window:
                self._times = [s for s in self._times if t - s <= self.window]
            return
        self._times += [t] * (g.replaced - self._seen[0])
        self._seen = (g.replaced, g.jumps)
        self._times = [s for s in self._times if t - s <= self.window]

    def recent_jump(self, t: float) -> tuple[float, int, float] | None:
        """The guard's last jump if it began within ``jump_window`` s before ``t``, else None."""
        jump = self.guard.last_jump
        return jump if jump is not None and t - jump[0] <= self.jump_window else None

    def recent_spikes(self) -> int:
        """Bursts replaced within the window (as of the last :meth:`note`)."""
        return len(self._times)


#: s a jump taken as it came keeps its stream's status WARN (:meth:`SpikeLog.recent_jump`).
JUMP_REPORT_S = 2.0
#: Replaced bursts within :attr:`SpikeLog.window` (10 s) that make a stream's status WARN: a
#: sensor that keeps spiking is worth a look even while every spike is replaced.
KEEPS_SPIKING = 3
