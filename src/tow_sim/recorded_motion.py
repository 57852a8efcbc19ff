"""Ship motion from a recording: ``/ship/pose`` of a rosbag2 interpolated in time (pure).

``tow batch`` on a ``motion.type: bag`` scenario (``motion.bag: PATH``) needs the ship state at
every step, as ship_motion provides for the generated motions. This reads the recorded poses
(time since the bag start, CG displacement and attitude), and interpolates them with cubic
splines (``scipy.interpolate.CubicSpline``), whose first and second derivatives give velocity
and acceleration; they are built when a state is first asked for (the ``tow launch`` preflight
only checks the frames and the coverage). Attitude is unwrapped before interpolation. Past the
end of the recording the state holds the last sample with zero rates; a run asks
:meth:`RecordedMotion.check_covers` first, so that a run longer than the recording is refused
instead of measuring a ship at rest.

A relative ``motion.bag`` path is looked up beside the scenario file, then in the working
directory, then in the repository root (where ``bags/`` lives).
"""

from __future__ import annotations

from array import array
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from tow_common.bag_replay import pose_splines
from tow_common.scenario import Params, ScenarioError, get_str
from tow_common.sheave_kinematics import (
    attitude_from_quaternion,
    body_angular_acceleration,
    euler_rate_matrix,
)
from tow_sim.ship_motion import ShipState

_REPO_ROOT = Path(__file__).resolve().parents[2]
#: The type of the recorded ship poses (docs/design.md, ``/ship/pose``).
POSE_TYPE = "geometry_msgs/msg/PoseStamped"
#: The frame of the ship poses (docs/design.md section 2).
FRAME = "seakeeping"
#: The ``header.frame_id`` values tow_sim takes on ``/ship/pose`` (docs/design.md section 3).
SIM_FRAMES = ("", FRAME)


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


def pose_frame_id(imu_to_sheave: Params) -> str:
    """The ``header.frame_id`` imu_to_sheave's parameters (its ``input.frame_id``) ask of a ship
    pose: what a recorded ``/ship/pose`` must carry to pass the graph (``seakeeping`` unless set)."""
    return get_str(imu_to_sheave, "input.frame_id", FRAME) if "input.frame_id" in imu_to_sheave else FRAME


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

    def splines(self) -> tuple[Any, Any]:
        """The cubic splines (position m, attitude rad, of time s) through the poses
        (:func:`tow_common.bag_replay.pose_splines`), built on the first call: the launch
        preflight, which only checks the frames and the coverage (:meth:`check_covers`), never
        builds them (an hour at 100 Hz: some 200 MB while they are built)."""
        built = self.__dict__.get("_splines")
        if built is None:
            built = pose_splines(self.t, self.position, self.attitude)
            object.__setattr__(self, "_splines", built)
        return built

    @classmethod
    def from_params(cls, p: Params, base: str | Path | None = None,
                    frame_id: str = FRAME) -> RecordedMotion:
        """Read ``/ship/pose`` of the recording named by ``motion.bag``; its poses must carry the
        ``header.frame_id`` the graph's imu_to_sheave takes (``frame_id``: its ``input.frame_id``,
        default ``seakeeping``; ``''`` takes any frame tow_sim takes: ``''`` or ``seakeeping``)."""
        frame = str(frame_id)
        frames = SIM_FRAMES if frame == "" else tuple(f for f in SIM_FRAMES if f == frame)
        if not frames:
            raise ScenarioError(
                f"{frame!r}: the graph's tow_sim takes a ship pose only in "
                f"{' or '.join(repr(f) for f in SIM_FRAMES)}, so no recorded /ship/pose could pass "
                "both it and imu_to_sheave (motion.type: bag)", key="input.frame_id")
        path = bag_path(p, base)
        return _from_bag_cached(str(path), _file_stamp(path), frames)

    @classmethod
    def from_bag(cls, path: str | Path, topic: str = "/ship/pose",
                 frames: tuple[str, ...] | None = (FRAME,)) -> RecordedMotion:
        """Poses of ``topic`` in the recording at ``path``, timed by their header stamps from the
        first (the sample times; receive times only when the stamps cannot be used, see
        :func:`tow_common.bag_replay.load_plan`)."""
        from tow_common.bag_replay import load_plan

        plan = load_plan(path, [topic], expected=(topic,), timing="stamp")
        msgtype = plan.types.get(topic)
        if msgtype is None:
            listed = ", ".join(plan.recorded_topics) or "none"
            raise ScenarioError(
                f"{path}: no {topic} in the recording (topics: {listed}); motion.type: bag reads "
                f"the ship's motion from {topic} ({POSE_TYPE}); an IMU-only recording is played "
                "to a live graph instead (tow bag play, imu_to_sheave input:=imu)", key="motion.bag")
        if msgtype != POSE_TYPE:
            raise ScenarioError(
                f"{path}: {topic} has type {msgtype}, the recorded motion needs {POSE_TYPE}",
                key="motion.bag")
        from rosbags.typesys import Stores, get_typestore

        ts = get_typestore(Stores.ROS2_JAZZY)
        rows = array("d")  # t, position, attitude of each finite pose: 7 floats, no objects
        bad: list[float] = []  # times of samples with NaN, infinite or zero-quaternion fields, s
        refused: dict[str, int] = {}
        for m in plan.iter_messages():  # read from the file one at a time
            msg = ts.deserialize_cdr(m.data, m.msgtype)
            if frames is not None and msg.header.frame_id not in frames:
                refused[msg.header.frame_id] = refused.get(msg.header.frame_id, 0) + 1
                continue
            q = msg.pose.orientation
            pos = msg.pose.position
            att = attitude_from_quaternion([q.x, q.y, q.z, q.w])
            row = [m.t, pos.x, pos.y, pos.z, *att]
            if np.all(np.isfinite(row)) and np.isfinite([q.x, q.y, q.z, q.w]).all() \
                    and q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w > 0.0:
                rows.extend(row)
            else:
                bad.append(m.t)
        if refused:
            frame = max(refused, key=lambda f: refused[f])
            raise ScenarioError(
                f"{path}: {sum(refused.values())} of {plan.count} {topic} samples have "
                f"header.frame_id {frame!r}, not {' or '.join(repr(f) for f in frames or ())}: the "
                "graph's tow_sim and imu_to_sheave refuse such a ship pose (tow launch would hold "
                "on it); record the ship's motion in the seakeeping frame (docs/design.md section 3)",
                key="motion.bag")
        if bad and rows:
            raise ScenarioError(
                f"{path}: {len(bad)} of {plan.count} {topic} samples hold NaN or infinite "
                f"values or a zero quaternion, the first at t = {bad[0]:.3f} s: the graph's tow_sim "
                "refuses each and holds the run for lockstep_timeout (30 s) a sample, so tow batch "
                "does not interpolate over them either; remove them from the recording",
                key="motion.bag")
        if not rows:
            raise ScenarioError(f"{path}: no finite {topic} samples")
        data = np.frombuffer(rows, dtype=float).reshape(-1, 7)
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
        pos, att = self.splines()
        return pos(tt), att(tt)

    def state(self, t: float) -> ShipState:
        """Interpolated ship state at ``t`` s since the start of the recording."""
        tt = float(min(max(t, 0.0), self.t[-1]))
        inside = 0.0 <= t <= self.t[-1]
        pos, att = self.splines()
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


def _file_stamp(path: Path) -> tuple[tuple[str, int, int], ...]:
    """(name, mtime ns, size) of the recording's files: a recording written again reads again."""
    files = sorted(path.iterdir()) if path.is_dir() else [path]
    return tuple((f.name, f.stat().st_mtime_ns, f.stat().st_size) for f in files if f.is_file())


@lru_cache(maxsize=4)
def _from_bag_cached(path: str, stamp: tuple[tuple[str, int, int], ...],
                     frames: tuple[str, ...]) -> RecordedMotion:
    """:meth:`RecordedMotion.from_bag`, once per recording (and ``stamp``, its files' state):
    ``tow batch --method all`` runs each method on the same motion, and a long recording took
    seconds to decode (an hour at 100 Hz: 12 s) for each. RecordedMotion is frozen."""
    del stamp  # (part of the key only)
    return RecordedMotion.from_bag(path, frames=frames)
