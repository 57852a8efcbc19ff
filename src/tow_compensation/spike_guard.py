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
        self.reset()

    def reset(self) -> None:
        """Forget the stream (a restart or a gap): the next two samples are taken as they come."""
        self._last: list[tuple[float, tuple[float, float, float]]] = []  # the last two accepted
        self._pending: Sample | None = None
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
                return []
            self._learn(dt, r, limits)
            self._accept(t, a)
            return [(t, dt, a)]
        self._pending = None
        tp, dtp, ap = held
        if off:  # the change was real: both as they came
            self._learn(dt, r, limits)
            self._accept(tp, ap)
            self._accept(t, a)
            return [held, (t, dt, a)]
        t2, a2 = self._last[-1]  # the held sample was a spike: its neighbours' line instead
        f = (tp - t2) / (t - t2) if t > t2 else 0.5
        line = (a2[0] + f * (a[0] - a2[0]), a2[1] + f * (a[1] - a2[1]), a2[2] + f * (a[2] - a2[2]))
        self.replaced += 1
        self._learn(dt, r, limits)
        self._accept(tp, line)
        self._accept(t, a)
        return [(tp, dtp, line), (t, dt, a)]
