"""Ship motion from a recording: ``/ship/pose`` of a rosbag2 interpolated in time (pure).

``tow batch`` on a ``motion.type: bag`` scenario (``motion.bag: PATH``) needs the ship state at
every step, as ship_motion provides for the generated motions. This reads the recorded poses
(time since the bag start, CG displacement and attitude), and interpolates them with cubic
splines (``scipy.interpolate.CubicSpline``), whose first and second derivatives give velocity
and acceleration. Attitude is unwrapped before interpolation. Past the end of the recording the
state holds the last sample with zero rates; a run asks :meth:`RecordedMotion.check_covers` first,
so that a run longer than the recording is refused instead of measuring a ship at rest.

A relative ``motion.bag`` path is looked up beside the scenario file, then in the working
directory, then in the repository root (where ``bags/`` lives).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import CubicSpline

from tow_common.scenario import Params, ScenarioError, get_str
from tow_common.sheave_kinematics import (
    attitude_from_quaternion,
    body_angular_acceleration,
    euler_rate_matrix,
)
from tow_sim.ship_motion import ShipState

_REPO_ROOT = Path(__file__).resolve().parents[2]


def bag_path(p: Params, base: str | Path | None = None) -> Path:
    """The recording named by ``motion.bag``, resolved as the module docstring says."""
    raw = get_str(p, "motion.bag")
    path = Path(raw)
    candidates = [path] if path.is_absolute() else []
    if not path.is_absolute():
        if base is not None:
            candidates.append(Path(base).parent / path)
        candidates += [Path.cwd() / path, _REPO_ROOT / path]
    for candidate in candidates:
        if candidate.exists():
            return candidate
    tried = ", ".join(dict.fromkeys(str(c) for c in candidates))  # (cwd may be the repo root)
    raise ScenarioError(f"recording {raw!r} not found (tried {tried})", key="motion.bag")


@dataclass(frozen=True)
class RecordedMotion:
    """Splines through recorded poses: ``t`` (N,) s, ``position`` (N, 3) m, ``attitude`` (N, 3) rad."""

    t: NDArray[np.float64]
    position: NDArray[np.float64]
    attitude: NDArray[np.float64]
    #: Where the poses came from (the recording's path, for messages).
    source: str = "the recording"

    def __post_init__(self) -> None:
        if self.t.size < 4:
            raise ScenarioError(f"a recorded motion needs at least 4 poses, got {self.t.size}")
        if np.any(np.diff(self.t) <= 0):
            raise ScenarioError("recorded pose times must increase strictly")
        object.__setattr__(self, "_pos", CubicSpline(self.t, self.position, axis=0))
        object.__setattr__(self, "_att", CubicSpline(self.t, np.unwrap(self.attitude, axis=0), axis=0))

    @classmethod
    def from_params(cls, p: Params, base: str | Path | None = None) -> RecordedMotion:
        """Read ``/ship/pose`` of the recording named by ``motion.bag``."""
        return cls.from_bag(bag_path(p, base))

    @classmethod
    def from_bag(cls, path: str | Path, topic: str = "/ship/pose") -> RecordedMotion:
        """Poses of ``topic`` in the recording at ``path``, timed from the bag start."""
        from tow_common.bag_replay import load_plan

        plan = load_plan(path, [topic], expected=(topic,))
        from rosbags.typesys import Stores, get_typestore

        ts = get_typestore(Stores.ROS2_JAZZY)
        rows = []
        for m in plan.messages:
            msg = ts.deserialize_cdr(m.data, m.msgtype)
            q = msg.pose.orientation
            pos = msg.pose.position
            att = attitude_from_quaternion([q.x, q.y, q.z, q.w])
            row = [m.t, pos.x, pos.y, pos.z, *att]
            if np.all(np.isfinite(row)):
                rows.append(row)
        if not rows:
            raise ScenarioError(f"{path}: no finite {topic} samples")
        data = np.asarray(rows)
        return cls(data[:, 0] - data[0, 0], data[:, 1:4], data[:, 4:7], str(path))

    @property
    def duration(self) -> float:
        """Seconds from the first to the last recorded pose."""
        return float(self.t[-1])

    def check_covers(self, duration: float) -> None:
        """Refuse (ScenarioError naming ``--duration``) a run of ``duration`` s that outlasts the
        recording (by more than 1 ms): the ship would stand still for the rest of it, and the
        metric would measure that. ``tow launch``'s player ends at the recording's end too."""
        if duration > self.duration + 1e-3:
            raise ScenarioError(
                f"{duration:g} s is longer than the ship motion recorded in {self.source} "
                f"({self.duration:.3f} s of /ship/pose): run at most {self.duration:.3f} s "
                "(motion.type: bag)", key="--duration")

    def pose(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """``(position, attitude)`` (m, rad) at ``t`` s: those of :meth:`state`, alone."""
        tt = float(min(max(t, 0.0), self.t[-1]))
        return self._pos(tt), self._att(tt)  # type: ignore[attr-defined]

    def state(self, t: float) -> ShipState:
        """Interpolated ship state at ``t`` s since the start of the recording."""
        tt = float(min(max(t, 0.0), self.t[-1]))
        inside = 0.0 <= t <= self.t[-1]
        pos, att = self._pos, self._att  # type: ignore[attr-defined]
        a = att(tt)
        rate = att(tt, 1) if inside else np.zeros(3)
        acc_att = att(tt, 2) if inside else np.zeros(3)
        return ShipState(
            t=float(t),
            position=pos(tt),
            attitude=a,
            velocity=pos(tt, 1) if inside else np.zeros(3),
            acceleration=pos(tt, 2) if inside else np.zeros(3),
            attitude_rate=rate,
            angular_velocity=euler_rate_matrix(a) @ rate,
            attitude_acceleration=acc_att,
            angular_acceleration=body_angular_acceleration(a, rate, acc_att),
        )
