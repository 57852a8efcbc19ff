"""Pure logic of the ``tow_sim`` node: lockstep clock, input tracking and guards (no rclpy).

The node (``tow_sim_node``) only converts messages to numbers and back; everything it decides
lives here so that it is unit-tested without ROS.

Clocking (docs/architecture.md, "Clocking of a simulated-time graph run"). With
``t_k = k * sim.step_period``:

1. publish the outputs for ``t_k`` (``/towfish/pose``, ``/tow/angle``, ``/tow/cable``),
2. publish ``/clock = t_k``,
3. wait until ``/ship/pose`` and ``/winch/state`` stamped ``>= t_k`` have arrived. A wait longer
   than ``lockstep_warn_after`` wall seconds (default 2 s) is reported once on ``/diagnostics``
   (WARN, naming the inputs); after ``lockstep_timeout`` wall seconds (default 30 s) the node
   steps anyway on the last values and WARNs again. Stepping past a stale input changes the
   result (one held step of a 2.5 cm/step payout kicks the body's slow mode: the preliminary
   rigorous_sheave area grew sixfold), so the timeout is long: a stalled machine only slows a
   run down, and only a node that hangs for good makes the simulation go on without it,
4. step the model to ``t_{k+1}``: ``TowModel.step`` takes the tow-point position and the payout
   at ``t_{k+1}`` and moves both there on a C1 cubic from where they were (docs/simulator.md),
   so the node passes ``x_{k+1} = x_k + v_k dt`` (pose at ``t_k`` plus the estimated velocity)
   and ``L_{k+1} = L_k + Ldot_k dt`` (the winch state's payout plus its rate), ``dt = t_{k+1} -
   t_k``. Extrapolating both keeps sheave and payout in step with each other; extrapolating only
   the sheave would put the payout one step behind it, which for the rigorous_sheave law on the
   preliminary case raised the body's 95 % ellipse area by about 65 %. A stale input is held
   (zero velocity or rate).

Recorder: when a recorder is part of the graph (a publisher of ``/recorder/progress`` at the
start, or a progress message since), the step from ``t_k`` also waits until the recorder has
written ``/towfish/pose`` up to ``t_k - recorder_lead`` (:class:`RecorderGate`; default 1 s of
simulated time, far inside its 1000-sample queues at 100 Hz), and the run ends only once it has
written the last step. A recorder held up thus holds the simulation up instead of losing samples
(seen: a recorder held 14 s by a numba compilation lost 10 s of every topic). A wait longer than
``lockstep_warn_after`` is a WARN; after ``recorder_timeout`` wall seconds without progress the
node steps on without the recorder (ERROR: the recording may now lose samples) until it reports
again. Waiting changes only when a step is taken, never what it computes.

``real_time: true`` paces the steps on wall time instead (one step per ``sim.step_period`` wall
seconds, latest inputs, no waiting), for live demos; ``lockstep: false`` without ``real_time``
runs free, as fast as it can, on the latest inputs.

Sheave kinematics: ``/ship/pose`` carries the CG displacement ``p`` (m, seakeeping) and the
attitude quaternion; the tow point is at ``offset + d`` with the rigid-body displacement
``d = p + R(q) @ offset - offset`` (``tow_common.sheave_kinematics``, no small angles).
``/ship/pose`` has no twist, so the sheave velocity is the backward difference of the last two
displacements, ``v_k = (d_k - d_{k-1}) / (s_k - s_{k-1})`` with their stamps ``s``; it is zero until
two poses have arrived, and zero while the pose is stale (the sheave is then held where it was).

Payout guard: a ``/winch/state`` payout ``L`` (m, relative to nominal, + = paid out) is refused,
with a diagnostic, when it or its rate is not finite, when ``|L| > sim.max_payout`` (optional), or
when it is outside what the cable allows: ``TowModel.payout_limits`` (no more than the spare cable
on the drum, ``cable.spare_length``, and at least half a link left in the water) and
``cable.length + L > sim.min_cable_length``. The sim keeps running on the last valid value.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from tow_common.health import Health, Level
from tow_common.scenario import get_bool, get_float, get_vector
from tow_common.sheave_kinematics import shared_rotation_from_quaternion
from tow_common.stream_sync import STAMP_TOLERANCE_S
from tow_sim.build_up import built_up
from tow_sim.slack import SlackLog, slack_health

Vector = NDArray[np.float64]

#: Input topics the lockstep clock waits for.
SHIP_POSE = "/ship/pose"
WINCH_STATE = "/winch/state"
REQUIRED_INPUTS = (SHIP_POSE, WINCH_STATE)

#: Stamps within this many seconds of ``t_k`` count as ``>= t_k`` (ns stamps, float times).


@dataclass(frozen=True)
class SimNodeConfig:
    """Settings of the sim node loop (SI units; times in s).

    ``step_period`` sim.step_period, ``duration`` sim.duration (None = run until stopped),
    ``lockstep`` / ``real_time`` the clocking mode, ``lockstep_timeout`` wall seconds to wait for
    inputs before stepping on stale values, ``lockstep_warn_after`` wall seconds of waiting before
    a WARN that the graph is held up, ``max_payout`` / ``min_cable_length`` the payout guard,
    ``offset`` sheave.offset,
    ``cable_length`` cable.length, ``cable_period`` sim seconds between ``/tow/cable`` markers,
    ``diagnostics_period`` wall seconds between periodic ``/diagnostics``, ``build_up_time``
    sim.build_up_time (the ship motion faded in over it: :mod:`tow_sim.build_up`; 0 = off),
    ``recorder_lead`` simulated s the lockstep may run ahead of a recorder's progress (0 = off),
    ``recorder_timeout`` wall s of waiting for a recorder before stepping on without it.
    """

    step_period: float = 0.01
    duration: float | None = None
    lockstep: bool = True
    real_time: bool = False
    lockstep_timeout: float = 30.0
    lockstep_warn_after: float = 2.0
    max_payout: float = math.inf
    min_cable_length: float = 0.0
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    cable_length: float = 1.0
    cable_period: float = 0.1
    diagnostics_period: float = 1.0
    build_up_time: float = 0.0
    recorder_lead: float = 1.0
    recorder_timeout: float = 30.0

    @property
    def waits_for_inputs(self) -> bool:
        """True when each step waits for the inputs of ``t_k`` (lockstep, not paced on wall time)."""
        return self.lockstep and not self.real_time

    @staticmethod
    def from_params(p: Mapping[str, Any]) -> SimNodeConfig:
        """Read the node keys (see the module docstring); raises ScenarioError naming the key."""
        duration = p.get("sim.duration")
        cable_length = get_float(p, "cable.length", positive=True)
        return SimNodeConfig(
            step_period=get_float(p, "sim.step_period", 0.01, positive=True, high=1.0),
            build_up_time=get_float(p, "sim.build_up_time", 0.0, non_negative=True),
            duration=None
            if duration in (None, "", 0, 0.0)
            else get_float(p, "sim.duration", positive=True),
            lockstep=get_bool(p, "lockstep", True),
            real_time=get_bool(p, "real_time", False),
            lockstep_timeout=get_float(p, "lockstep_timeout", 30.0, positive=True),
            lockstep_warn_after=get_float(p, "lockstep_warn_after", 2.0, positive=True),
            max_payout=get_float(p, "sim.max_payout", positive=True)
            if "sim.max_payout" in p
            else math.inf,
            min_cable_length=get_float(p, "sim.min_cable_length", 0.0, non_negative=True),
            offset=get_vector(p, "sheave.offset"),  # type: ignore[arg-type]
            cable_length=cable_length,
            cable_period=get_float(p, "sim.cable_marker_period", 0.1, non_negative=True),
            diagnostics_period=get_float(p, "sim.diagnostics_period", 1.0, positive=True),
            recorder_lead=get_float(p, "recorder_lead", 1.0, non_negative=True),
            recorder_timeout=get_float(p, "recorder_timeout", 30.0, positive=True),
        )


def step_time(k: int, step_period: float) -> float:
    """``t_k = k * step_period`` (no accumulated round-off), s."""
    return k * step_period


@dataclass
class LockstepGate:
    """Which inputs have arrived for ``t_k`` and how long (wall time) the node has waited."""

    timeout: float
    warn_after: float = math.inf
    latest: dict[str, float] = field(default_factory=dict)
    _wait_start: float | None = None
    _warned: bool = False

    def record(self, topic: str, stamp: float) -> None:
        """An input on ``topic`` stamped ``stamp`` s arrived (keeps the newest stamp)."""
        self.latest[topic] = max(stamp, self.latest.get(topic, -math.inf))

    def missing(self, t_k: float) -> list[str]:
        """Required inputs that have no message stamped ``>= t_k`` yet."""
        return [
            name
            for name in REQUIRED_INPUTS
            if self.latest.get(name, -math.inf) < t_k - STAMP_TOLERANCE_S
        ]

    def start_wait(self, wall_now: float) -> None:
        """The clock for ``t_k`` was published at wall time ``wall_now``."""
        self._wait_start = wall_now
        self._warned = False

    def held_up(self, t_k: float, wall_now: float) -> tuple[list[str], float] | None:
        """``(missing_inputs, waited_s)`` once per wait, when the wait for ``t_k`` has lasted
        ``warn_after`` wall seconds with inputs still missing; otherwise None."""
        if self._warned or self._wait_start is None:
            return None
        waited = wall_now - self._wait_start
        missing = self.missing(t_k)
        if not missing or waited < self.warn_after:
            return None
        self._warned = True
        return missing, waited

    def decide(self, t_k: float, wall_now: float) -> tuple[bool, list[str]]:
        """``(step_now, stale_inputs)``: step when all inputs are in, or stale after the timeout."""
        missing = self.missing(t_k)
        if not missing:
            return True, []
        if self._wait_start is not None and wall_now - self._wait_start >= self.timeout:
            return True, missing
        return False, missing


@dataclass
class RecorderGate:
    """Keeps the lockstep within ``lead`` simulated s of what the graph's recorder has written.

    ``written`` is the newest ``/recorder/progress`` (s): the recorder has written
    ``/towfish/pose`` up to it. Until a recorder has :meth:`joined` the gate holds nothing; a
    recorder that has joined but not reported yet counts as having written up to 0 s (the run's
    start). ``timeout`` wall s of one wait without a report make the gate give up on the recorder
    (until it reports again); ``warn_after`` wall s make a WARN, once per wait.
    """

    lead: float
    timeout: float
    warn_after: float = math.inf
    present: bool = False
    written: float = 0.0
    given_up: bool = False
    _wait_t: float | None = None
    _wait_start: float = 0.0
    _warned: bool = False

    def join(self) -> None:
        """A recorder is in the graph (its progress publisher was seen)."""
        self.present = True

    def report(self, stamp: float) -> Health | None:
        """A ``/recorder/progress`` of ``stamp`` s arrived; an OK note if the gate had given up."""
        self.present = True
        self.written = max(self.written, stamp)
        self._wait_start_reset()
        if not self.given_up:
            return None
        self.given_up = False
        return Health("recorder", Level.OK,
                      f"the recorder reports again (written up to t = {self.written:.3f} s); "
                      "the lockstep waits for it again", {"written_t": f"{self.written:.6f}"})

    def _wait_start_reset(self) -> None:
        self._wait_t = None  # a report restarts the clock of the current wait

    def holds(self, t_k: float, wall_now: float, lead: float | None = None) -> tuple[bool, Health | None]:
        """``(hold, note)``: True while the step from ``t_k`` must wait for the recorder (``lead``:
        this one instead of :attr:`lead`, 0 at the end of the run); the note is the WARN after
        ``warn_after`` or the ERROR when it gives up (each once)."""
        lead = self.lead if lead is None else lead
        if self.lead <= 0.0 or not self.present or self.given_up:
            return False, None
        behind = t_k - self.written
        if behind <= lead + STAMP_TOLERANCE_S:
            self._wait_t = None
            return False, None
        if self._wait_t != t_k:
            self._wait_t, self._wait_start, self._warned = t_k, wall_now, False
        waited = wall_now - self._wait_start
        values = {"t": f"{t_k:.6f}", "written_t": f"{self.written:.6f}",
                  "waited_s": f"{waited:.3f}"}
        if waited >= self.timeout:
            self.given_up = True
            return False, Health(
                "recorder", Level.ERROR,
                f"no progress from the recorder for {waited:.1f} s wall (it has written "
                f"/towfish/pose up to t = {self.written:.3f} s, {behind:.2f} s behind t = "
                f"{t_k:.3f} s): stepping on without it after recorder_timeout = "
                f"{self.timeout:g} s; the recording may lose samples", values)
        if not self._warned and waited >= self.warn_after:
            self._warned = True
            return True, Health(
                "recorder", Level.WARN,
                f"waiting {waited:.1f} s wall for the recorder: it has written /towfish/pose up "
                f"to t = {self.written:.3f} s, {behind:.2f} s behind t = {t_k:.3f} s "
                f"(recorder_lead {self.lead:g} s; it steps on without it after recorder_timeout "
                f"= {self.timeout:g} s)", values)
        return True, None


@dataclass
class SheaveTrack:
    """Sheave position and velocity (seakeeping) from the stream of ``/ship/pose`` messages."""

    offset: Vector
    _stamps: list[float] = field(default_factory=list)
    #: the last two displacements, m, as (x, y, z) plain floats
    _disp: list[tuple[float, float, float]] = field(default_factory=list)

    @staticmethod
    def with_offset(offset: tuple[float, float, float]) -> SheaveTrack:
        return SheaveTrack(offset=np.asarray(offset, dtype=float))

    def update(self, stamp: float, position: Vector, quaternion: Vector) -> Health | None:
        """Take a pose (CG displacement m, quaternion x,y,z,w); a Health if it is refused."""
        pos = np.asarray(position, dtype=float)
        p = pos.tolist()
        if pos.shape != (3,) or not all(map(math.isfinite, p)) or not math.isfinite(stamp):
            return Health(
                "ship pose",
                Level.WARN,
                f"{SHIP_POSE}: refused pose.position {p} (not finite); holding the sheave",
                {"stamp": f"{stamp:.3f}"},
            )
        try:
            R = shared_rotation_from_quaternion(quaternion)  # (read here, never changed)
        except ValueError as exc:
            return Health(
                "ship pose",
                Level.WARN,
                f"{SHIP_POSE}: refused pose.orientation: {exc}; holding the sheave",
                {"stamp": f"{stamp:.3f}"},
            )
        if self._stamps and stamp <= self._stamps[-1]:
            return None  # duplicate or out of order: the newer one is kept
        # d = pos + R @ offset - offset: the product stays numpy's (BLAS), the sum and difference
        # are elementwise, so component by component on plain floats they are its very values
        rx, ry, rz = (R @ self.offset).tolist()
        ox, oy, oz = self.offset.tolist()
        px, py, pz = p
        self._stamps = [*self._stamps[-1:], stamp]
        self._disp = [*self._disp[-1:], (px + rx - ox, py + ry - oy, pz + rz - oz)]
        return None

    @property
    def last_stamp(self) -> float:
        return self._stamps[-1] if self._stamps else -math.inf

    def displacement(self) -> Vector:
        """Latest tow-point displacement from nominal, m (zero before the first pose)."""
        return np.array(self._disp[-1]) if self._disp else np.zeros(3)

    def state(self, fresh: bool = True) -> tuple[Vector, Vector]:
        """Absolute sheave position ``offset + d`` m and velocity m/s for the next step.

        ``fresh=False`` (the pose is stale) holds the sheave: zero velocity.
        """
        position, velocity = self.state_floats(fresh)
        return np.array(position), np.array(velocity)

    def state_floats(self, fresh: bool = True) -> tuple[tuple[float, float, float],
                                                        tuple[float, float, float]]:
        """:meth:`state` as plain floats, for the step that runs every lockstep period: the
        elementwise ``offset + d`` and ``(d1 - d0) / dt`` of the numpy form, component by
        component (each element of a numpy add, subtract or divide is the one IEEE operation on
        those two floats, so these are its very values)."""
        ox, oy, oz = self.offset.tolist()
        disp = self._disp
        if disp:
            dx, dy, dz = disp[-1]
            position = (ox + dx, oy + dy, oz + dz)
        else:  # offset + zeros(3): x + 0.0 is x but for -0.0, whose sum is +0.0 (as numpy's)
            position = (ox + 0.0, oy + 0.0, oz + 0.0)
        if not fresh or len(self._stamps) < 2:
            return position, (0.0, 0.0, 0.0)
        dt = self._stamps[1] - self._stamps[0]
        (ax, ay, az), (bx, by, bz) = disp
        return position, ((bx - ax) / dt, (by - ay) / dt, (bz - az) / dt)


@dataclass
class PayoutGuard:
    """Last valid winch payout (m) and rate (m/s); refuses NaN and beyond-cable values."""

    max_payout: float
    cable_length: float
    min_cable_length: float
    limits: tuple[float, float] = (-math.inf, math.inf)
    payout: float = 0.0
    rate: float = 0.0

    @staticmethod
    def from_config(
        config: SimNodeConfig, limits: tuple[float, float] = (-math.inf, math.inf)
    ) -> PayoutGuard:
        """Guard with the node's limits and the model's ``payout_limits`` (m)."""
        return PayoutGuard(config.max_payout, config.cable_length, config.min_cable_length,
                           (float(limits[0]), float(limits[1])))

    def check(self, payout: float, rate: float) -> str | None:
        """Why ``(payout, rate)`` is refused, or None if it is acceptable."""
        if not math.isfinite(payout):
            return f"payout {payout} is not finite"
        if not math.isfinite(rate):
            return f"payout rate {rate} is not finite"
        if abs(payout) > self.max_payout:
            return f"payout {payout:.3f} m is beyond sim.max_payout = {self.max_payout:.3f} m"
        lo, hi = self.limits
        if not lo <= payout <= hi:
            return f"payout {payout:.3f} m is outside what the cable allows [{lo:.3f}, {hi:.3f}] m"
        if self.cable_length + payout <= self.min_cable_length:
            return (
                f"payout {payout:.3f} m leaves {self.cable_length + payout:.3f} m of cable "
                f"(<= sim.min_cable_length = {self.min_cable_length:.3f} m)"
            )
        return None

    def extrapolate(self, delta: float) -> float:
        """The last valid payout moved by ``delta`` m, kept within the limits (m)."""
        # max(a, b, c) and min(a, b) written out (this runs every step): the builtins keep the
        # first extreme, replacing it only by a later item that compares > (max) or < (min),
        # which is what these tests do, in the same order (NaN included)
        low, high = self.limits
        lo = low
        b = -self.max_payout
        if b > lo:
            lo = b
        c = self.min_cable_length - self.cable_length
        if c > lo:
            lo = c
        hi = high
        b = self.max_payout
        if b < hi:
            hi = b
        value = self.payout + delta
        if lo > value:  # min(max(value, lo), hi)
            value = lo
        return hi if hi < value else value

    def update(self, payout: float, rate: float) -> Health | None:
        """Accept the value or keep the last valid one; a Health naming the refused value."""
        reason = self.check(payout, rate)
        if reason is None:
            self.payout, self.rate = float(payout), float(rate)
            return None
        return Health(
            "winch payout",
            Level.WARN,
            f"{WINCH_STATE}: refused {reason}; running on the last valid payout {self.payout:.3f} m",
            {"refused_payout_m": str(payout), "refused_rate_m_s": str(rate),
             "held_payout_m": f"{self.payout:.6f}"},
        )


def tow_line_marker_points(node_positions: Any) -> list[tuple[float, float, float]]:
    """Cable node positions (N+1, 3) m as a list of finite (x, y, z) tuples for a LINE_STRIP."""
    arr = np.asarray(node_positions, dtype=float).reshape(-1, 3)
    return [(x, y, z) for x, y, z in arr.tolist()]  # tolist: the floats, in one call


def steady_health(steady: Any) -> Health:
    """The settled tow (TowModel.settle()) as an OK diagnostic with the DESIGN ``steady`` keys."""
    return Health(
        "steady tow",
        Level.OK,
        f"settled: trail {steady.trail_m:.3f} m, depth {steady.depth_m:.3f} m, "
        f"top angle {steady.top_angle_deg:.2f} deg, top tension {steady.top_tension_n:.1f} N",
        {
            "trail_m": f"{steady.trail_m:.6f}",
            "depth_m": f"{steady.depth_m:.6f}",
            "top_angle_deg": f"{steady.top_angle_deg:.6f}",
            "top_tension_n": f"{steady.top_tension_n:.6f}",
        },
    )


def stale_health(t_k: float, stale: list[str], waited: float) -> Health:
    """WARN naming the inputs that had no message stamped >= t_k when the timeout expired."""
    return Health(
        "lockstep",
        Level.WARN,
        f"stepped past t = {t_k:.3f} s without {', '.join(stale)} stamped >= t "
        f"after waiting {waited:.2f} s wall; using the last values (this run no longer matches "
        "a lockstep run on an idle machine)",
        {"t": f"{t_k:.6f}", "stale_inputs": ",".join(stale)},
    )


@dataclass
class StepOutputs:
    """What the node publishes for ``t``: body position (None once the model has blown up),
    a measured tow-line angle (None between sensor samples), the cable node positions (None when
    no marker is due) and the diagnostics raised since the last call."""

    t: float
    body_position: Vector | None
    body_velocity: Vector | None
    angle: float | None
    cable: list[tuple[float, float, float]] | None
    events: list[Health]
    #: Top tension N at ``t`` (the force of the line on the sheave), sent with each angle sample.
    tension: float | None = None
    #: The model's true top angle at ``t``, rad (what the sensor sampled; None once blown up).
    top_angle: float | None = None


class SimLoop:
    """The node's loop around a TowModel and an AngleSensor, free of ROS.

    ``model`` follows the ``tow_sim.tow_model.TowModel`` interface (``settle``, ``step``, ``t``,
    ``body_position``, ``body_velocity``, ``top_angle``, ``top_tension``, ``node_positions``);
    ``blow_up`` is the exception type it raises instead of producing NaN.
    """

    def __init__(
        self,
        model: Any,
        sensor: Any,
        config: SimNodeConfig,
        blow_up: type[Exception],
    ) -> None:
        self.model = model
        self.sensor = sensor
        self.config = config
        self._blow_up = blow_up
        self.gate = LockstepGate(config.lockstep_timeout, config.lockstep_warn_after)
        self.recorder = RecorderGate(config.recorder_lead, config.recorder_timeout,
                                     config.lockstep_warn_after)
        self.track = SheaveTrack.with_offset(config.offset)
        limits = getattr(model, "payout_limits", (-math.inf, math.inf))
        self.guard = PayoutGuard.from_config(config, limits)
        self.k = 0
        self.failure: Health | None = None
        self.steady = model.settle()
        self.steady_status = steady_health(self.steady)
        self._events: list[Health] = [self.steady_status]
        self._next_cable_t = 0.0
        self.refused = 0
        self.stale_steps = 0
        self._start = np.asarray(config.offset, dtype=float)  # tow point where the motion starts
        #: The recorder gate's last WARN/ERROR/OK note, for the node's log (it clears it).
        self.recorder_note: Health | None = None
        #: Runs of compression in the first link (tow_sim.slack), from the model's step means
        #: (``top_link_mean_tension``; a model without it is not watched).
        self.slack = SlackLog()
        self._watch_slack = hasattr(model, "top_link_mean_tension")

    # --- time ----------------------------------------------------------------------------------
    @property
    def t(self) -> float:
        """Current simulated time t_k, s (step_time's ``k * step_period``, written out: read
        several times a step)."""
        return self.k * self.config.step_period

    @property
    def finished(self) -> bool:
        """True once ``t_k`` has reached ``sim.duration``."""
        d = self.config.duration
        return d is not None and self.t >= d - STAMP_TOLERANCE_S

    # --- inputs --------------------------------------------------------------------------------
    def on_pose(self, stamp: float, position: Any, quaternion: Any) -> None:
        """A ``/ship/pose`` message: stamp s, CG displacement m, quaternion (x, y, z, w)."""
        problem = self.track.update(stamp, np.asarray(position, float), np.asarray(quaternion, float))
        if problem is None:
            self.gate.record(SHIP_POSE, stamp)
            if self.k == 0:  # the settled tow starts where the motion does
                self._start = self.track.state(fresh=True)[0]
                start = getattr(self.model, "start_at", None)
                if start is not None:
                    start(self._start)
        else:
            self._events.append(problem)

    def on_winch(self, stamp: float, payout: float, rate: float) -> None:
        """A ``/winch/state`` message: stamp s, payout m (+ = out), rate m/s."""
        problem = self.guard.update(payout, rate)
        if problem is not None:
            self.refused += 1
            self._events.append(problem)
        # a refused value still answers the lockstep: the winch has reported for this stamp
        self.gate.record(WINCH_STATE, stamp)

    def on_bad_input(self, health: Health) -> None:
        """A message the node could not even decode (wrong names, frame, sizes)."""
        self._events.append(health)

    # --- outputs -------------------------------------------------------------------------------
    def outputs(self) -> StepOutputs:
        """The outputs for the current ``t_k`` (called once per step, before /clock)."""
        t = self.t
        events, self._events = self._events, []
        if self.failure is not None:
            return StepOutputs(t, None, None, None, None, events)
        model = self.model
        readouts = getattr(model, "readouts", None)  # the four in one call (TowModel.readouts)
        if readouts is not None:  # new float64 arrays and floats, as the properties give them
            body, vel, top_angle, tension = readouts()
        else:
            body = np.array(model.body_position, dtype=float)  # (np.array: always a copy)
            vel = np.array(model.body_velocity, dtype=float)
            top_angle = float(model.top_angle)
            tension = None
        arm = self.sensor.config.length  # a follower of a fixed arm, not the first link
        if arm is not None:
            top_angle = float(model.line_angle(arm))
        angle = self.sensor.measure(t, top_angle)
        cable = None
        if t >= self._next_cable_t - STAMP_TOLERANCE_S:
            cable = tow_line_marker_points(model.node_positions)
            self._next_cable_t = t + self.config.cable_period
        if tension is None:
            tension = float(model.top_tension)
        return StepOutputs(t, body, vel, angle, cable, events, tension, top_angle)

    def pending_events(self) -> list[Health]:
        """Diagnostics raised since the last :meth:`outputs` (and clears them)."""
        events, self._events = self._events, []
        return events

    # --- stepping ------------------------------------------------------------------------------
    def clock_published(self, wall_now: float) -> None:
        """``/clock = t_k`` went out at wall time ``wall_now``: start waiting for the inputs."""
        self.gate.start_wait(wall_now)

    def ready(self, wall_now: float) -> tuple[bool, list[str]]:
        """Lockstep decision for t_k: ``(step_now, stale_inputs)``: the inputs of t_k are in (or
        stale after the timeout) and the recorder, if any, is within its lead
        (:meth:`recorder_holds`)."""
        go, stale = self.gate.decide(self.t, wall_now)
        if go and self.recorder_holds(wall_now):
            return False, stale
        return go, stale

    def recorder_holds(self, wall_now: float, final: bool = False) -> bool:
        """True while the recorder is too far behind t_k (``final``: behind t_k at all, for the
        end of the run); its WARN or ERROR goes to the events and to :attr:`recorder_note`."""
        hold, note = self.recorder.holds(self.t, wall_now, 0.0 if final else None)
        if note is not None:
            self._events.append(note)
            self.recorder_note = note
        return hold

    def on_recorder_progress(self, stamp: float) -> None:
        """A ``/recorder/progress`` message: the recorder has written up to ``stamp`` s."""
        note = self.recorder.report(stamp)
        if note is not None:
            self._events.append(note)
            self.recorder_note = note

    def held_up(self, wall_now: float) -> Health | None:
        """A WARN (once per step) when the inputs of t_k are ``lockstep_warn_after`` s late."""
        late = self.gate.held_up(self.t, wall_now)
        if late is None:
            return None
        missing, waited = late
        health = Health(
            "lockstep",
            Level.WARN,
            f"waiting {waited:.1f} s wall for {', '.join(missing)} stamped >= t = {self.t:.3f} s; "
            f"the simulation is held (it steps on the last values after lockstep_timeout = "
            f"{self.config.lockstep_timeout:g} s)",
            {"t": f"{self.t:.6f}", "waiting_for": ",".join(missing)},
        )
        self._events.append(health)
        return health

    def step(self, stale: list[str] | None = None, waited: float = 0.0) -> bool:
        """Advance the model from t_k to t_{k+1}; False (and a diagnostic) if it blew up."""
        if self.failure is not None:
            return False
        stale = stale or []
        if stale:
            self.stale_steps += 1
            self._events.append(stale_health(self.t, stale, waited))
        (px, py, pz), vel = self.track.state_floats(SHIP_POSE not in stale)
        k, period = self.k, self.config.step_period
        t_next = (k + 1) * period  # step_time(k + 1), and self.t's k * period, written out
        span = t_next - k * period
        vx, vy, vz = vel
        # tow point at t_{k+1}: position + velocity * span, elementwise (state_floats: the same
        # IEEE operations as on the arrays); handed to the model as three floats each (it takes
        # any 3-sequence: TowModel.step converts them to the very floats again)
        target: Any = (px + vx * span, py + vy * span, pz + vz * span)
        velocity: Any = vel
        if self.config.build_up_time > 0.0:  # the motion faded in (tow_sim.build_up)
            target, velocity = built_up(t_next, self.config.build_up_time, self._start,
                                        np.array(target), np.array(velocity))
        rate = 0.0 if WINCH_STATE in stale else self.guard.rate
        payout = self.guard.extrapolate(rate * span)  # payout at t_{k+1}, within the limits
        try:
            self.model.step(t_next, target, velocity, payout, rate)
        except (self._blow_up, ValueError) as exc:
            # one line: a blow-up's own text already says "simulation blew up at t"; callers
            # (tow batch) prefix theirs, so the message carries only what and where
            if isinstance(exc, self._blow_up):
                what = getattr(exc, "detail", None) or str(exc)
                when = getattr(exc, "t", self.t)
                text = f"{what} (at t = {when:.6f} s, in the step from {self.t:.4f} s)"
            else:
                text = f"step from t = {self.t:.4f} s to {t_next:.4f} s refused: {exc}"
            self.failure = Health(
                "simulation",
                Level.ERROR,
                f"{text}; no more poses are published",
                {
                    "t": f"{self.t:.6f}",
                    "sheave_position": str(np.round(target, 6).tolist()),
                    "sheave_velocity": str(np.round(velocity, 6).tolist()),
                    "payout_m": f"{payout:.6f}",
                    "payout_rate_m_s": f"{rate:.6f}",
                    "detail": str(exc),
                },
            )
            self._events.append(self.failure)
            return False
        if self._watch_slack:
            self.slack.add(k * period, t_next, self.model.top_link_mean_tension)
        self.k += 1
        return True

    def status(self) -> list[Health]:
        """Periodic diagnostics: the steady tow, the slack-line status (tow_sim.slack: WARN
        once link 0 was in compression for ``SLACK_MIN_S`` after ``sim.build_up_time``) and the
        running state."""
        if self.failure is not None:
            return [self.steady_status, self.failure]
        level = Level.OK
        slack = ([slack_health(self.slack, self.t, self.config.build_up_time,
                               self.steady.top_tension_n)] if self._watch_slack else [])
        return [
            self.steady_status,
            *slack,
            Health(
                "simulation",
                level,
                f"running at t = {self.t:.3f} s",
                {
                    "t": f"{self.t:.6f}",
                    "payout_m": f"{self.guard.payout:.6f}",
                    "top_tension_n": f"{float(self.model.top_tension):.3f}",
                    "refused_payouts": str(self.refused),
                    "stale_steps": str(self.stale_steps),
                },
            ),
        ]
