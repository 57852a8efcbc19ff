"""Pure core of the ``imu_to_sheave`` node: ship motion in, sheave tow-point motion out (no rclpy).

Output (``/sheave/displacement``, ``/sheave/velocity``, frame ``seakeeping``): the displacement of
the tow point from its nominal position and its velocity, by the full rigid-body transform of
``sheave.offset`` s (``tow_common.sheave_kinematics``, no small angles)::

    d = p + R s - s,        v = p_dot + R (omega x s)

Each output is stamped with the stamp of the input message that produced it.

Inputs (parameter ``input``):

* ``pose`` (default): ``/ship/pose`` from an MRU gives the CG displacement p and the attitude R
  directly. ``v`` is the derivative of ``d`` by the 3-point backward difference on the last three
  valid stamps ``t0 < t1 < t2`` (second-order accurate, no half-sample lag)::

      v2 = d2 (2 h1 + h0) / (h1 (h1 + h0)) - d1 (h1 + h0) / (h1 h0) + d0 h1 / (h0 (h1 + h0)),
      h1 = t2 - t1, h0 = t1 - t0;  two-point difference with two samples, zero with one.

* ``imu``: ``/ship/imu`` alone (orientation, angular velocity, specific force at the IMU mount
  ``imu.offset`` r). Like an MRU: R from the orientation, ``a = R (f - b) - (0, 0, g)`` (bias and
  gravity removed, both measured unless ``imu.gravity`` is a number), integrated by the drift-free
  filter of ``tow_compensation.heave_estimator`` into the IMU point's displacement ``d_i`` and
  velocity ``v_i``; then ``p = d_i - (R r - r)`` and ``v = v_i + R (omega x (s - r))``.

``imu.frame``: ``enu_flu`` (REP-103, default) or ``ned_frd``: an NED/FRD IMU is converted on input
(``R = NED_TO_ENU R_ned_frd FRD_TO_FLU``, body vectors ``FRD_TO_FLU v``), never in the data.
``heading.mode``: the seakeeping x axis is the ship's *mean* heading. ``input`` (default) takes the
input frame as seakeeping (ship_motion, an MRU in a ship frame); ``fixed`` subtracts
``heading.mean_deg``; ``track`` subtracts a first-order low-pass of the measured heading (time
constant ``heading.time_constant`` s, started at the first heading), for a geographic IMU.
The rotation ``Rz(-heading_ref)`` is applied to R and, for pose input, to p. With ``input`` and
``fixed`` the heading left after that must stay within ``heading.max_offset_deg`` (30 deg) of the
seakeeping x axis: a ship yaws a few degrees about its mean heading, so more is an input that is
not in the configured frame (a geographic heading with ``heading.mode: input``, a magnetometer-less
AHRS whose yaw drifted, a sensor mounted rotated about z). Such a sample is an ERROR naming the
orientation, the heading and the keys, and is rejected like a NaN field (the last valid
displacement held): taken, its yaw would turn the lever arm and the horizontal motion into a
wrong seakeeping frame, and the winch would follow it.

IMU input earns its OK (``tow_compensation.heave_estimator``, whose docstring has the details):
the estimator measures gravity and the accelerometer bias over ``heave.gravity_window`` s
(``imu.gravity: auto``, default; a number uses that g), starts the filter on the corrected
acceleration and holds it for ``heave.settle_time`` s (default derived from the filter: 532 s for
the default bank). Until then :meth:`ImuToSheave.on_imu` returns ``(None, [WARN "warming up, N s
left: ..."])``: **no output while the estimate is not trustworthy** (the compensator, seeing no
fresh displacement, goes to its safe hold). An implausible estimate (``heave.max_displacement``,
``heave.max_rate``, ``heave.max_horizontal``), a mean specific force pointing down (wrong
``imu.frame``) or a gravity far from Earth's (units/scale) is an ERROR with no output, and the
warm-up starts over. A dropout longer than ``heave.max_gap`` s (0.1; measured on the stamps)
restarts the filter and re-enters the warm-up (gravity and bias kept); nothing is interpolated.
The state, time left and estimates are in the values of :meth:`ImuToSheave.poll`'s health.

Bad input never produces NaN, and no input raises. A non-finite stamp, a duplicated or
out-of-order stamp: sample dropped, WARN. A NaN/inf field, a specific force beyond
``heave_estimator.MAX_SPECIFIC_FORCE`` (16 g), an angular rate beyond :data:`MAX_ANGULAR_RATE`
or a quaternion whose norm is off by more than ``input.quaternion_tolerance`` (smaller errors are
normalised): ERROR, and the output is the last valid displacement held with zero velocity
(stamped with the sample's stamp), or nothing if there never was one; for IMU input only while
the estimator is ok and within ``heave.max_gap`` s of its last valid sample (after that the
estimate is not trustworthy: nothing). No valid sample for ``input.timeout`` s: STALE from
:meth:`ImuToSheave.poll`; after such a gap the pose velocity history restarts.

One-sample spikes (``tow_compensation.spike_guard``) are replaced by their neighbours' line
before they are used: for pose input on the sheave displacement (off the straight line through
its last two samples by more than :data:`POSE_SPIKE_FLOOR` m and 8 sigma of the stream's own
residual; while a suspect sample waits for the next, the output is the last one advanced by its
velocity), for IMU input on the corrected acceleration inside the heave estimator. A jump that
stays is followed one sample late.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from tow_common.health import Health, Level
from tow_common.input_guard import (
    StreamGuard,
    check_unit_quaternion,
    fields_to_check,
    health_name,
    ok,
    problem,
)
from tow_common.scenario import Params, get_float, get_str, get_vector
from tow_common.sheave_kinematics import (
    FRD_TO_FLU,
    NED_TO_ENU,
    Rows,
    heading_of,
    rot_z,
    rotation_from_quaternion,
    rotation_rows_from_quaternion,
    shared_rotation_from_quaternion,
)
from tow_compensation.heave_estimator import (
    MAX_SPECIFIC_FORCE,
    HeaveEstimator,
    HeaveFilterConfig,
    HeaveStatus,
)
from tow_compensation.spike_guard import KEEPS_SPIKING, SpikeGuard, SpikeLog

POSE_TOPIC = "/ship/pose"
IMU_TOPIC = "/ship/imu"
INPUTS = ("pose", "imu")
IMU_FRAMES = ("enu_flu", "ned_frd")
HEADING_MODES = ("input", "fixed", "track")

Vector = NDArray[np.float64]
#: Largest accepted angular-rate component, rad/s (2000 deg/s: a common MEMS gyro full scale).
MAX_ANGULAR_RATE = math.radians(2000.0)
#: Smallest jump (m) of the pose input's sheave displacement off the straight line through its
#: last two samples called a spike (``tow_compensation.spike_guard``; also 8 sigma of the stream's
#: own residual above it): a ship's displacement leaves that line by ``a dt^2``, under 1 cm at
#: 10 Hz and more. A one-sample 1 m jump of an MRU's heave had gone to the winch as 1 m and
#: 150 m/s.
POSE_SPIKE_FLOOR = 0.1
#: Largest quaternion component the norm check is computed for (its square would overflow).
_MAX_QUATERNION_COMPONENT = 1e150

#: Field names of a pose sample, in the order :meth:`ImuToSheave.on_pose` checks them.
_POSE_FIELDS = (
    *(f"pose.position.{a}" for a in "xyz"),
    *(f"pose.orientation.{a}" for a in "xyzw"),
)
#: Field names of an IMU sample, in the order :meth:`ImuToSheave.on_imu` checks them.
_IMU_FIELDS = (
    *(f"orientation.{a}" for a in "xyzw"),
    *(f"angular_velocity.{a}" for a in "xyz"),
    *(f"linear_acceleration.{a}" for a in "xyz"),
)


@dataclass(frozen=True)
class ImuToSheaveConfig:
    """Configuration; keys in :meth:`from_params`. Lengths m, times s, angles rad."""

    offset: tuple[float, float, float]
    input: str = "pose"
    imu_frame: str = "enu_flu"
    imu_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    timeout: float = 0.5
    quaternion_tolerance: float = 0.01
    heading_mode: str = "input"
    heading_mean: float = 0.0
    heading_time_constant: float = 300.0
    heading_max_offset: float = math.radians(30.0)
    heave: HeaveFilterConfig = field(default_factory=HeaveFilterConfig)

    @classmethod
    def from_params(cls, p: Params) -> ImuToSheaveConfig:
        """Keys ``sheave.offset`` (required), ``input`` (pose|imu), ``imu.frame`` (enu_flu|ned_frd),
        ``imu.offset``, ``input.timeout``, ``input.quaternion_tolerance``, ``heading.mode``
        (input|fixed|track), ``heading.mean_deg``, ``heading.time_constant``,
        ``heading.max_offset_deg`` (deg, (0, 180]; 180: no check), ``heave.*``."""
        off = get_vector(p, "sheave.offset")
        imu_off = get_vector(p, "imu.offset", (0.0, 0.0, 0.0))
        return cls(
            offset=(off[0], off[1], off[2]),
            input=get_str(p, "input", "pose", choices=INPUTS),
            imu_frame=get_str(p, "imu.frame", "enu_flu", choices=IMU_FRAMES),
            imu_offset=(imu_off[0], imu_off[1], imu_off[2]),
            timeout=get_float(p, "input.timeout", 0.5, positive=True),
            quaternion_tolerance=get_float(p, "input.quaternion_tolerance", 0.01, positive=True, high=0.5),
            heading_mode=get_str(p, "heading.mode", "input", choices=HEADING_MODES),
            heading_mean=math.radians(get_float(p, "heading.mean_deg", 0.0)),
            heading_time_constant=get_float(p, "heading.time_constant", 300.0, positive=True),
            heading_max_offset=math.radians(get_float(p, "heading.max_offset_deg", 30.0, positive=True,
                                                      high=180.0)),
            heave=HeaveFilterConfig.from_params(p),
        )

    @property
    def topic(self) -> str:
        return POSE_TOPIC if self.input == "pose" else IMU_TOPIC


@dataclass(frozen=True)
class SheaveSample:
    """One output: ``stamp`` s, ``displacement`` m and ``velocity`` m/s (seakeeping); ``held`` when
    it repeats the last valid displacement because the input sample was rejected. ``position`` is
    the CG displacement (surge, sway, heave) m it was computed from (measured or estimated)."""

    stamp: float
    displacement: Vector
    velocity: Vector
    held: bool = False
    position: Vector | None = None


def _sample(stamp: float, displacement: Vector, velocity: Vector, held: bool,
            position: Vector | None) -> SheaveSample:
    """``SheaveSample(stamp, displacement, velocity, held, position)`` for every valid sample:
    the same instance (the same fields, set in the same order) without the frozen dataclass's
    ``__init__``, which sets each one through ``object.__setattr__`` (its only work: the class
    has no ``__post_init__`` and these are all its fields; tests/compensation/test_imu_to_sheave.py
    compares the two)."""
    sample = _new(SheaveSample)
    state = sample.__dict__
    state["stamp"], state["displacement"], state["velocity"] = stamp, displacement, velocity
    state["held"], state["position"] = held, position
    return sample


_new = object.__new__


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


class ImuToSheave:
    """Feed it ``on_pose`` or ``on_imu`` samples; each returns ``(sample or None, problems)``."""

    def __init__(self, config: ImuToSheaveConfig) -> None:
        self.config = config
        self._s = np.asarray(config.offset, dtype=float)
        self._r = np.asarray(config.imu_offset, dtype=float)
        self._s_floats = tuple(self._s.tolist())
        self._r_floats = tuple(self._r.tolist())
        self.guard = StreamGuard(config.topic, config.timeout)
        self._history: deque[tuple[float, Vector]] = deque(maxlen=3)
        #: one-sample spikes of the pose input's displacement (m: POSE_SPIKE_FLOOR)
        self._pose_spikes = SpikeGuard(floor=POSE_SPIKE_FLOOR)
        #: its replaced spikes within 10 s (noted when a held sample is decided, and at poll)
        self._pose_log = SpikeLog(self._pose_spikes)
        self._heave = HeaveEstimator(config.heave, frame=config.imu_frame)
        self._heave_status: HeaveStatus | None = None  # what _heave_health was built from
        self._heave_health: Health | None = None
        self._heading_ref: float | None = None
        #: Rz(-heading) of :meth:`_heading` when that does not depend on the input, else None
        self._rh_fixed = {"input": rot_z(-0.0), "fixed": rot_z(-config.heading_mean)}.get(
            config.heading_mode)
        #: Largest |heading| (rad) after the heading reference, checked with modes input and
        #: fixed (None: track, or heading.max_offset_deg 180)
        self._max_heading = (config.heading_max_offset if config.heading_mode != "track"
                             and config.heading_max_offset < math.pi else None)
        self._last_t: float | None = None
        self._last: SheaveSample | None = None
        self._time_lines = 0  # the guard's restarts seen (_on_time_line)
        self._status: Health | None = ok(config.topic, "waiting for the first message")  # None: ok
        self.accepted = 0
        self.rejected = 0

    @classmethod
    def from_params(cls, p: Params) -> ImuToSheave:
        return cls(ImuToSheaveConfig.from_params(p))

    # --- inputs ---------------------------------------------------------------------------------

    def on_pose(
        self, stamp: float, position: ArrayLike, orientation: ArrayLike
    ) -> tuple[SheaveSample | None, list[Health]]:
        """A ``/ship/pose``: CG displacement (m, x y z) and orientation quaternion (x, y, z, w)."""
        pos, q = _floats(position, 3), _floats(orientation, 4)
        fields = fields_to_check(_POSE_FIELDS, (*pos, *q))  # None: all finite, nothing to report
        bad = self._admit(stamp, fields, q, "pose.orientation")
        if bad:
            return self._reject(stamp, bad)
        R_in = shared_rotation_from_quaternion(q)  # (read here, never kept or changed)
        ref = self._heading(stamp, R_in)
        # Rz(-heading): made once when the heading reference is a constant (modes input, fixed)
        Rh = self._rh_fixed if self._rh_fixed is not None else rot_z(-ref)
        R = Rh @ R_in
        if self._max_heading is not None and (bad := self._off_heading(R[1, 0], R[0, 0], "pose.orientation")):
            return self._reject(stamp, bad)
        p = Rh @ np.asarray(pos)
        d = p + R @ self._s - self._s  # displacement_from_rotation's expression (shapes known)
        dt = 0.0 if self._last_t is None else stamp - self._last_t
        if self._last_t is not None and dt > self.config.timeout:
            self._history.clear()
            self._pose_spikes.reset()
        d0, d1, d2 = d.tolist()
        passed = self._pose_spikes.offer(stamp, dt, (d0, d1, d2))
        if not passed:  # held one sample (a spike, or the first of a real jump): the last
            last = self._last  # displacement advanced by its velocity meanwhile
            if last is None:  # (not reached: the guard holds only after two accepted samples)
                return self._emit(stamp, d, np.zeros(3), p)
            return self._emit(stamp, last.displacement + last.velocity * dt, last.velocity, p)
        for ts, _, ds in passed:  # a held spike comes back on its neighbours' line
            self._history.append((ts, np.array(ds)))
        if len(passed) > 1:  # a held sample decided: replaced (a spike) or taken (a jump)
            self._pose_log.note(stamp)
        d = self._history[-1][1]
        return self._emit(stamp, d, _backward_derivative(self._history), p)

    def on_imu(
        self,
        stamp: float,
        orientation: ArrayLike,
        angular_velocity: ArrayLike,
        linear_acceleration: ArrayLike,
    ) -> tuple[SheaveSample | None, list[Health]]:
        """A ``/ship/imu``: orientation (x, y, z, w), angular velocity rad/s, specific force m/s^2.

        ``(None, [health])`` while the heave estimate is not trustworthy: WARN "warming up, N s
        left" (values: state, time_left_s, ...), or ERROR for a fault (frame, gravity, implausible).

        The rigid-body steps run on plain floats (``rotation_rows_from_quaternion``, :func:`_apply`): this
        runs for every sample on the ``/ship/imu -> /winch/setpoint`` path, and a process woken
        every 10 ms pays dearly for each numpy call (docs/architecture.md, "Latency").
        """
        q, w, f = _floats(orientation, 4), _floats(angular_velocity, 3), _floats(linear_acceleration, 3)
        fields = dict(zip(_IMU_FIELDS, (*q, *w, *f), strict=True))
        fmax, wmax = MAX_SPECIFIC_FORCE, MAX_ANGULAR_RATE
        if (abs(f[0]) <= fmax and abs(f[1]) <= fmax and abs(f[2]) <= fmax and abs(w[0]) <= wmax
                and abs(w[1]) <= wmax and abs(w[2]) <= wmax):
            extra: list[Health] = []
        else:  # (NaN fails the comparisons too; check_finite names it)
            extra = _out_of_range(self.config.topic, fields)
        bad = self._admit(stamp, fields, q, "orientation", extra)
        if bad:
            return self._reject(stamp, bad)
        if self.config.imu_frame == "ned_frd":
            R_in = NED_TO_ENU @ rotation_from_quaternion(q) @ FRD_TO_FLU
            omega, force = tuple((FRD_TO_FLU @ w).tolist()), tuple((FRD_TO_FLU @ f).tolist())
        else:
            R_in, omega, force = rotation_rows_from_quaternion(q), tuple(w), tuple(f)
        heading = self._heading(stamp, R_in)
        R = _rows(R_in) if heading == 0.0 else _rows(rot_z(-heading) @ np.asarray(R_in))
        if self._max_heading is not None and (bad := self._off_heading(R[1][0], R[0][0], "orientation")):
            return self._reject(stamp, bad)
        heave = self._heave
        if not heave.step(stamp, R, force):  # a = R (f - b) - g e_z, integrated; not trustworthy yet
            return self._withhold(stamp)
        s, r = self._s_floats, self._r_floats
        rr = _apply(R, r)
        rs = _apply(R, s)
        # p = d_i - (R r - r);  d = p + R s - s;  v = v_i + R (omega x (s - r))
        di, vi = heave.displacement, heave.velocity
        p = [di[k] - (rr[k] - r[k]) for k in range(3)]
        d = [p[k] + rs[k] - s[k] for k in range(3)]
        arm = (s[0] - r[0], s[1] - r[1], s[2] - r[2])
        c = (omega[1] * arm[2] - omega[2] * arm[1], omega[2] * arm[0] - omega[0] * arm[2],
             omega[0] * arm[1] - omega[1] * arm[0])
        rc = _apply(R, c)
        v = [vi[k] + rc[k] for k in range(3)]
        return self._emit(stamp, np.array(d), np.array(v), np.array(p))

    @property
    def heave_cutoff_period(self) -> float:
        """Cut-off period (s) the IMU heave filter uses now (varies when ``heave.adaptive``)."""
        return self._heave.cutoff_period

    @property
    def heave(self) -> HeaveEstimator:
        """The IMU heave estimator (state, gravity, bias, settle time; idle for pose input)."""
        return self._heave

    # --- health ---------------------------------------------------------------------------------

    def poll(self, now: float) -> list[Health]:
        """Status for ``/diagnostics`` at time ``now`` (s, same clock as the stamps)."""
        stale = self.guard.stale(now)
        if stale is not None:
            return [stale]
        if self._status is None:  # built here, not for every sample
            values = {"accepted": str(self.accepted), "rejected": str(self.rejected),
                      "stamp": f"{self._last_t:.9g}"}
            if self.config.input == "imu":
                heave = self._heave.status()
                values.update(heave.values)
                if heave.level != Level.OK:  # ok but coarse (too few samples a wave period)
                    return [Health(health_name(self.config.topic), heave.level,
                                   f"{self.config.topic}: {heave.message}", values)]
                log = self._heave.spike_log
            else:
                log = self._pose_log
                values["spikes_replaced"] = str(self._pose_spikes.replaced)
            assert self._last_t is not None  # (an accepted sample set it)
            log.note(self._last_t)  # (the window as of the latest sample)
            if log.recent_spikes() >= KEEPS_SPIKING:
                return [self._spiking(log, values)]
            return [ok(self.config.topic, f"ok ({self.config.input} input)", values)]
        return [self._status]

    def _spiking(self, log: SpikeLog, values: dict[str, str]) -> Health:
        """WARN: the input's spike guard replaced :data:`KEEPS_SPIKING` spikes or more within
        its 10 s window (``spike_guard.SpikeLog``), naming the topic and the fields it guards
        (the pose's sheave displacement, the IMU's corrected acceleration, per seakeeping axis
        x y z) and the axis of the last; each spike was replaced, so the output is still used."""
        topic = self.config.topic
        guard = log.guard
        assert isinstance(guard, SpikeGuard)
        axis = "xyz"[guard.last_axis]
        limit = guard.threshold(guard.last_axis)
        if self.config.input == "imu":
            fields, what, unit = "linear_acceleration, orientation", "corrected acceleration", "m/s^2"
        else:
            fields, what, unit = "pose.position, pose.orientation", "sheave displacement", "m"
        field_name = f"{what} {axis} ({fields})"
        message = (f"{topic}: {log.recent_spikes()} spikes of the {field_name} replaced within "
                   f"{log.window:g} s (the last off the line of its neighbours by more than "
                   f"{limit:.3g} {unit}): a sensor that keeps spiking")
        return Health(health_name(topic), Level.WARN, message,
                      {**values, "topic": topic, "field": field_name,
                       "spikes_recent": str(log.recent_spikes()), "jumps": str(guard.jumps)})

    # --- internals ------------------------------------------------------------------------------

    def _admit(self, stamp: float, fields: dict[str, float] | None, q: list[float], qname: str,
               extra: list[Health] | None = None) -> list[Health]:
        """The guard's verdict on a sample: stamp, ``fields`` (None: all known finite) and the
        orientation ``q`` (floats) as a unit quaternion, plus the caller's ``extra`` problems."""
        tol = self.config.quaternion_tolerance
        if not extra:
            # The usual sample: a finite unit quaternion and nothing else to report. Its norm is
            # check_unit_quaternion's (the same squares of the same floats, summed as there), so
            # within the tolerance that check finds nothing, and no component is anywhere near
            # _MAX_QUATERNION_COMPONENT; anything else (a square overflowing included) goes the
            # full way below, which reaches the same verdict on its own.
            try:
                fine = all(map(math.isfinite, q)) and abs(math.sqrt(sum([v ** 2 for v in q])) - 1.0) <= tol
            except OverflowError:
                fine = False
            if fine:
                return self._accept(stamp, fields, ())
        extra = list(extra or [])
        if all(map(math.isfinite, q)):
            if max(map(abs, q)) > _MAX_QUATERNION_COMPONENT:  # v**2 would raise
                norm = f"norm {math.hypot(*q):.9g}"
                bad_q = [problem(self.config.topic, qname, norm,
                                 f"is not a unit quaternion (tolerance {tol:g})")]
            else:
                bad_q = check_unit_quaternion(self.config.topic, qname, q, tolerance=tol)
            extra += bad_q
        if extra:
            extra = [
                Health(h.name, h.level, h.message + "; holding the last valid displacement", h.values)
                for h in extra
            ]
        return self._accept(stamp, fields, extra)

    def _accept(self, stamp: float, fields: dict[str, float] | None, extra: list[Health] | tuple[()]
                ) -> list[Health]:
        """The guard's verdict on the sample, after :meth:`_on_time_line` if it started a new one."""
        verdict = self.guard.accept(float(stamp), fields, extra)
        if self.guard.restarts != self._time_lines:
            self._on_time_line()
        return verdict

    def _on_time_line(self) -> None:
        """The guard started a new time line (the stamps stepped back: ``StreamGuard``): nothing
        kept in time on the old one goes on: no displacement to hold, no derivative across the
        lines, the heading filter starts again; the IMU heave estimate is re-acquired
        (:meth:`HeaveEstimator.new_time_line`). The sample that started it is refused (its WARN
        says why); the next ones are taken."""
        self._time_lines = self.guard.restarts
        self._history.clear()
        self._pose_spikes.reset()
        self._last_t = None
        self._last = None
        if self.config.input == "imu":
            self._heave.new_time_line()

    def _reject(self, stamp: float, bad: list[Health]) -> tuple[SheaveSample | None, list[Health]]:
        self.rejected += 1
        self._status = bad[0]
        stamp_problem = any(h.values.get("field") == "header.stamp" for h in bad)
        if stamp_problem or self._last is None:
            return None, bad
        if self.config.input == "imu" and not (
            self._heave.ready and float(stamp) - self._last.stamp <= self._heave.gap_limit
        ):  # the heave estimate is not trustworthy any more: nothing to hold
            self._last = None
            return None, bad
        held = SheaveSample(float(stamp), self._last.displacement.copy(), np.zeros(3), held=True)
        return held, bad

    def _withhold(self, stamp: float) -> tuple[None, list[Health]]:
        """The heave estimate is not trustworthy (warming up, or a fault): no output; the health
        says why and for how long (rebuilt only when the estimator's status changes)."""
        self._last_t = stamp
        self._last = None
        status = self._heave.status()
        if status is not self._heave_status or self._heave_health is None:
            topic = self.config.topic
            self._heave_status = status
            self._heave_health = Health(health_name(topic), status.level, f"{topic}: {status.message}",
                                        status.values)
        self._status = self._heave_health
        return None, [self._heave_health]

    def _off_heading(self, r10: float, r00: float, field: str) -> list[Health]:
        """An ERROR if the heading ``atan2(r10, r00)`` (rad, of R after the heading reference) is
        more than ``heading.max_offset_deg`` from the seakeeping x axis (module docstring)."""
        psi = math.atan2(r10, r00)
        limit = self._max_heading
        if limit is None or abs(psi) <= limit:
            return []
        cfg = self.config
        ref = ("heading.mode input: the input frame is taken as seakeeping" if cfg.heading_mode == "input"
               else f"heading.mode fixed, heading.mean_deg = {math.degrees(cfg.heading_mean):g}")
        if cfg.input == "imu" and cfg.imu_frame == "ned_frd":  # NED_TO_ENU: north is +90 deg here
            ref += ("; with imu.frame ned_frd an NED heading of 0 (north) is 90 deg here: for a sensor "
                    "whose x is the ship's mean heading set heading.mode: fixed, heading.mean_deg: 90")
        return [problem(
            cfg.topic, field, f"heading {math.degrees(psi):.4g} deg",
            f"is {math.degrees(abs(psi)):.4g} deg from the seakeeping x axis ({ref}; more than "
            f"heading.max_offset_deg = {math.degrees(limit):g} deg): a geographic heading (set "
            "heading.mode: track, or fixed with heading.mean_deg), a drifting yaw (an AHRS without "
            "magnetometer) or a sensor mounted rotated about z; holding the last valid displacement")]

    def _heading(self, stamp: float, R_in: ArrayLike) -> float:
        mode = self.config.heading_mode
        if mode == "input":
            return 0.0
        if mode == "fixed":
            return self.config.heading_mean
        psi = heading_of(np.asarray(R_in))
        if self._heading_ref is None or self._last_t is None:
            self._heading_ref = psi
        else:
            dt = max(0.0, stamp - self._last_t)
            gain = min(1.0, dt / self.config.heading_time_constant)
            self._heading_ref = _wrap(self._heading_ref + gain * _wrap(psi - self._heading_ref))
        return self._heading_ref

    def _emit(
        self, stamp: float, d: Vector, v: Vector, position: Vector
    ) -> tuple[SheaveSample | None, list[Health]]:
        self._last_t = stamp
        if not all(map(math.isfinite, [*d.tolist(), *v.tolist()])):  # defensive: never publish NaN
            msg = "computed; holding the last valid displacement"
            bad = [problem(self.config.topic, "output", "non-finite", msg)]
            return self._reject(stamp, bad)
        self.accepted += 1
        self._last = _sample(stamp, d, v, False, position)
        self._status = None
        return self._last, []


def _rows(R: Rows | ArrayLike) -> Rows:
    """A 3x3 rotation as rows of plain floats."""
    if isinstance(R, tuple):
        return R
    a = np.asarray(R, dtype=float).tolist()
    return (tuple(a[0]), tuple(a[1]), tuple(a[2]))  # type: ignore[return-value]


def _apply(R: Rows, u: tuple[float, ...] | list[float]) -> tuple[float, float, float]:
    """``R @ u`` for a 3x3 in rows and a 3-vector, plain floats."""
    (a, b, c), (d, e, f), (g, h, i) = R
    x, y, z = u
    return (a * x + b * y + c * z, d * x + e * y + f * z, g * x + h * y + i * z)


def _floats(values: ArrayLike | Any, size: int) -> list[float]:
    """The first ``size`` values as floats; NaN for what is not a number (or too big for one)."""
    if isinstance(values, np.ndarray) and values.dtype == np.float64 and values.shape == (size,):
        return values.tolist()  # the floats of the loop below, in one call (the common case)
    try:
        items = list(values)[:size]
    except TypeError:  # not a sequence at all
        items = []
    out = []
    for v in items:
        try:
            out.append(float(v))
        except (TypeError, ValueError, OverflowError):
            out.append(math.nan)
    return out + [math.nan] * (size - len(out))


def _out_of_range(topic: str, fields: dict[str, float]) -> list[Health]:
    """ERRORs for the finite specific-force and angular-rate fields beyond the IMU full scales
    (:data:`heave_estimator.MAX_SPECIFIC_FORCE` m/s^2, :data:`MAX_ANGULAR_RATE` rad/s)."""
    out = []
    for name, value in fields.items():
        limit, unit = ((MAX_SPECIFIC_FORCE, "m/s^2") if name.startswith("linear") else
                       (MAX_ANGULAR_RATE, "rad/s") if name.startswith("angular") else (math.inf, ""))
        if math.isfinite(value) and abs(value) > limit:
            out.append(problem(topic, name, value, f"{unit} is beyond the full scale {limit:.4g} {unit}"))
    return out


def _backward_derivative(history: deque[tuple[float, Vector]]) -> Vector:
    """d/dt at the newest sample from the last 1-3 samples (see module docstring). Absurd input
    (stamps 1e-300 s apart, positions of 1e300 m) may give inf or NaN here, quietly: ``_emit``
    rejects a non-finite result."""
    if len(history) < 2:
        return np.zeros(3)
    try:  # on plain floats: the same IEEE operations, in the same order, as the numpy form below
        return np.array(_derivative_floats(history))
    except ZeroDivisionError:  # a step of 0 after underflow: numpy's quiet inf and NaN, as always
        pass
    with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
        if len(history) == 2:
            (t0, d0), (t1, d1) = history
            return (d1 - d0) / (t1 - t0)
        (t0, d0), (t1, d1), (t2, d2) = history
        h0, h1 = t1 - t0, t2 - t1
        return (d2 * (2 * h1 + h0) / (h1 * (h1 + h0)) - d1 * (h1 + h0) / (h1 * h0)
                + d0 * h1 / (h0 * (h1 + h0)))


def _derivative_floats(history: deque[tuple[float, Vector]]) -> list[float]:
    """:func:`_backward_derivative` of 2 or 3 samples one component at a time, each the same
    expression as the numpy one (so bit for bit the same); ZeroDivisionError where numpy would
    divide by zero."""
    if len(history) == 2:
        (t0, d0), (t1, d1) = history
        return [(b - a) / (t1 - t0) for a, b in zip(d0.tolist(), d1.tolist(), strict=True)]
    (t0, d0), (t1, d1), (t2, d2) = history
    h0, h1 = t1 - t0, t2 - t1
    w2, v2 = (2 * h1 + h0), (h1 * (h1 + h0))
    w1, v1 = (h1 + h0), (h1 * h0)
    v0 = (h0 * (h1 + h0))
    # the three components written out (the usual, 3-sample case: a zip and a comprehension
    # cost more than the arithmetic); the same expression for each as above
    ax, ay, az = d0.tolist()
    bx, by, bz = d1.tolist()
    cx, cy, cz = d2.tolist()
    return [cx * w2 / v2 - bx * w1 / v1 + ax * h1 / v0, cy * w2 / v2 - by * w1 / v1 + ay * h1 / v0,
            cz * w2 / v2 - bz * w1 / v1 + az * h1 / v0]
