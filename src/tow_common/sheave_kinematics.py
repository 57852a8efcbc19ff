"""Rigid-body kinematics of the ship and its sheave tow point (pure numpy, no rclpy).

Frames (docs/design.md): ``seakeeping`` is earth-fixed in heave and moves with the mean forward speed,
x forward, y port, z up; ``base_link`` is the ship body at its CG, x forward, y port, z up.

Attitude is ``(roll, pitch, yaw)`` in rad, intrinsic Z-Y-X::

    R = Rz(yaw) @ Ry(pitch) @ Rx(roll)          (maps base_link vectors into seakeeping)

with right-hand rotations about the body axes. Because z is up, **positive pitch is bow down**
(``Ry(+p)`` turns +x towards -z) and positive roll lifts the port side (+y towards +z).

Quaternions are in the ROS order ``(x, y, z, w)`` and describe the same rotation ``R``.

The sheave tow point sits at ``offset`` in base_link. When the CG is displaced by ``position``
(surge, sway, heave) and the hull turned by ``R``, the tow point moves from ``offset`` to
``position + R @ offset``, so its displacement from the nominal position is::

    d = position + R @ offset - offset                                  (m, seakeeping)
    v = velocity + R @ (omega_body x offset)                            (m/s, seakeeping)

No small-angle approximation is made anywhere.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

Vector = NDArray[np.float64]
Matrix = NDArray[np.float64]
#: A 3x3 matrix as three rows of plain floats.
Rows = tuple[tuple[float, float, float], tuple[float, float, float], tuple[float, float, float]]

#: NED world vector -> ENU world vector (swap north/east, negate down).
NED_TO_ENU: Matrix = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
#: FRD body vector <-> FLU body vector (its own inverse).
FRD_TO_FLU: Matrix = np.diag([1.0, -1.0, -1.0])


def _vec3(value: ArrayLike, name: str) -> Vector:
    arr = np.asarray(value, dtype=float).reshape(-1)
    if arr.shape != (3,):
        raise ValueError(f"{name} must have 3 components, got shape {np.shape(value)}")
    return arr


def cross(a: ArrayLike, b: ArrayLike) -> Vector:
    """Cross product of two 3-vectors (``numpy.cross`` is slow for single vectors)."""
    ax, ay, az = np.asarray(a, dtype=float).reshape(3)
    bx, by, bz = np.asarray(b, dtype=float).reshape(3)
    return np.array([ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx])


def rot_x(angle: float) -> Matrix:
    """Right-hand rotation about x by ``angle`` rad."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(angle: float) -> Matrix:
    """Right-hand rotation about y by ``angle`` rad (z up: positive = bow down)."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(angle: float) -> Matrix:
    """Right-hand rotation about z by ``angle`` rad (positive = bow to port)."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rotation(attitude: ArrayLike) -> Matrix:
    """``R = Rz(yaw) Ry(pitch) Rx(roll)`` for attitude (roll, pitch, yaw) rad; base_link -> seakeeping."""
    roll, pitch, yaw = _vec3(attitude, "attitude")
    return rot_z(yaw) @ rot_y(pitch) @ rot_x(roll)


def attitude_from_rotation(R: ArrayLike) -> Vector:
    """Inverse of :func:`rotation`: (roll, pitch, yaw) rad with pitch in [-pi/2, pi/2].

    At pitch = +-90 deg (gimbal lock) roll and yaw are not separable; roll is then set to 0 and the
    whole rotation about the vertical goes to yaw, which gives the same matrix.
    """
    M = np.asarray(R, dtype=float)
    sp = float(np.clip(-M[2, 0], -1.0, 1.0))
    pitch = math.asin(sp)
    if abs(sp) > 1.0 - 1e-12:
        roll = 0.0
        # R[0,1] = sin(pitch) sin(roll) cos(yaw) - cos(roll) sin(yaw), with roll = 0 -> -sin(yaw)
        yaw = math.atan2(-M[0, 1], M[1, 1])
    else:
        roll = math.atan2(M[2, 1], M[2, 2])
        yaw = math.atan2(M[1, 0], M[0, 0])
    return np.array([roll, pitch, yaw])


def quaternion_from_rotation(R: ArrayLike) -> Vector:
    """Unit quaternion (x, y, z, w), w >= 0, of a rotation matrix (Shepperd's method)."""
    M = np.asarray(R, dtype=float)
    tr = M[0, 0] + M[1, 1] + M[2, 2]
    if tr > 0.0:
        s = 2.0 * math.sqrt(tr + 1.0)
        q = np.array([(M[2, 1] - M[1, 2]) / s, (M[0, 2] - M[2, 0]) / s, (M[1, 0] - M[0, 1]) / s, 0.25 * s])
    elif M[0, 0] > M[1, 1] and M[0, 0] > M[2, 2]:
        s = 2.0 * math.sqrt(1.0 + M[0, 0] - M[1, 1] - M[2, 2])
        q = np.array([0.25 * s, (M[0, 1] + M[1, 0]) / s, (M[0, 2] + M[2, 0]) / s, (M[2, 1] - M[1, 2]) / s])
    elif M[1, 1] > M[2, 2]:
        s = 2.0 * math.sqrt(1.0 + M[1, 1] - M[0, 0] - M[2, 2])
        q = np.array([(M[0, 1] + M[1, 0]) / s, 0.25 * s, (M[1, 2] + M[2, 1]) / s, (M[0, 2] - M[2, 0]) / s])
    else:
        s = 2.0 * math.sqrt(1.0 + M[2, 2] - M[0, 0] - M[1, 1])
        q = np.array([(M[0, 2] + M[2, 0]) / s, (M[1, 2] + M[2, 1]) / s, 0.25 * s, (M[1, 0] - M[0, 1]) / s])
    q /= np.linalg.norm(q)
    return -q if q[3] < 0.0 else q


#: Native-order bytes of four doubles: the bit pattern of a quaternion, as a memo key.
_QUATERNION_BYTES = struct.Struct("=4d").pack
#: The last quaternion :func:`rotation_from_quaternion` turned into a matrix, as (bytes, matrix).
_last_rotation: tuple[bytes, Matrix] | None = None


def _quaternion_key(q: ArrayLike) -> bytes | None:
    """The bit pattern of ``q`` when it is a float64 4-vector or four Python floats (the forms
    the per-sample callers pass), else None (no memo). Bytes, not a tuple of floats: ``0.0 ==
    -0.0``, but the two can give matrices differing in the sign of a zero."""
    kind = type(q)
    if kind is np.ndarray:
        return q.tobytes() if q.dtype == np.float64 and q.shape == (4,) else None  # type: ignore[union-attr]
    if (kind is list or kind is tuple) and len(q) == 4:  # type: ignore[arg-type]
        # (four type tests written out: a generator over them cost more than the key)
        x, y, z, w = q  # type: ignore[misc]
        if type(x) is float and type(y) is float and type(z) is float and type(w) is float:
            return _QUATERNION_BYTES(x, y, z, w)
    return None


def rotation_from_quaternion(q: ArrayLike) -> Matrix:
    """Rotation matrix of a quaternion (x, y, z, w); the quaternion is normalised first.

    Raises ValueError for a quaternion of (near) zero norm or with non-finite components.

    The last valid quaternion's matrix is kept: one ``/ship/pose`` goes through this twice per
    step in ``tow batch`` (``ImuToSheave`` here and the sim's ``SheaveTrack`` through
    :func:`shared_rotation_from_quaternion`). The memo is exact: the key is the quaternion's bit
    pattern and the function is pure, so a hit returns (a copy of) the very matrix a
    recomputation would give; invalid input is never memoised, so it raises every time.
    """
    global _last_rotation
    key = _quaternion_key(q)
    last = _last_rotation  # (one read: another thread may replace it; each tuple is consistent)
    if key is not None and last is not None and last[0] == key:
        return last[1].copy()  # a copy, as each call returns a matrix of its own
    R = _rotation_array(q)
    if key is not None:
        _last_rotation = (key, R.copy())
    return R


def shared_rotation_from_quaternion(q: ArrayLike) -> Matrix:
    """:func:`rotation_from_quaternion` for a caller that only reads the matrix and does not keep
    it: the same values (the same memo, the same computation), but a memoised matrix is handed
    out itself, not copied (the sim's ``SheaveTrack`` reads it once per pose). The caller must
    not change it: :func:`rotation_from_quaternion` copies from it."""
    global _last_rotation
    key = _quaternion_key(q)
    last = _last_rotation
    if key is not None and last is not None and last[0] == key:
        return last[1]
    R = _rotation_array(q)
    if key is not None:
        _last_rotation = (key, R)
    return R


def _rotation_array(q: ArrayLike) -> Matrix:
    """The (3, 3) array of :func:`rotation_rows_from_quaternion` (ValueError as it raises)."""
    r0, r1, r2 = rotation_rows_from_quaternion(q)
    return np.array((*r0, *r1, *r2)).reshape(3, 3)  # (a flat tuple converts faster than rows)


def rotation_rows_from_quaternion(q: ArrayLike) -> Rows:
    """:func:`rotation_from_quaternion` as three rows of plain floats, for code that runs for
    every sample (a numpy matrix costs more than the arithmetic)."""
    x, y, z, w = _quat(q)
    return (
        (1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)),
        (2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)),
        (2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)),
    )


def _quat(q: ArrayLike) -> tuple[float, float, float, float]:
    """The unit quaternion of ``q`` (x, y, z, w), in plain floats (this runs for every sample)."""
    if isinstance(q, (tuple, list)) and len(q) == 4:
        x, y, z, w = q
        if not (type(x) is float and type(y) is float and type(z) is float and type(w) is float):
            x, y, z, w = float(x), float(y), float(z), float(w)  # (float() of a float is itself)
    else:
        arr = np.asarray(q, dtype=float).reshape(-1)
        if arr.shape != (4,):
            raise ValueError(f"quaternion must have 4 components (x, y, z, w), got shape {np.shape(q)}")
        x, y, z, w = arr.tolist()
    if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(z) and math.isfinite(w)):
        raise ValueError(f"quaternion has non-finite components: {[x, y, z, w]}")
    # sum([x * x, ...]) written out: sum starts from the int 0, and 0 + a is a for every square
    # (never -0.0), so it is these three additions from the left
    norm = math.sqrt(x * x + y * y + z * z + w * w)
    if norm < 1e-9:
        raise ValueError("quaternion has zero norm")
    return x / norm, y / norm, z / norm, w / norm


def quaternion_from_attitude(attitude: ArrayLike) -> Vector:
    """Quaternion (x, y, z, w) of attitude (roll, pitch, yaw) rad, intrinsic Z-Y-X."""
    if type(attitude) is np.ndarray and attitude.dtype == np.float64 and attitude.shape == (3,):
        r, p, y = attitude.tolist()  # (the usual argument: _vec3 would give these very floats)
    else:
        r, p, y = _vec3(attitude, "attitude").tolist()
    roll, pitch, yaw = 0.5 * r, 0.5 * p, 0.5 * y  # plain floats
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    w = cr * cp * cy + sr * sp * sy
    q = np.array([sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy, w])
    return -q if w < 0.0 else q  # (w is q[3], as a float)


def attitude_from_quaternion(q: ArrayLike) -> Vector:
    """(roll, pitch, yaw) rad of a quaternion (x, y, z, w); see :func:`attitude_from_rotation`."""
    return attitude_from_rotation(rotation_from_quaternion(q))


def quaternion_ned_frd_to_enu_flu(q: ArrayLike) -> Vector:
    """Orientation of an NED/FRD IMU (FRD body -> NED world) as FLU body -> ENU world.

    ``R_enu_flu = NED_TO_ENU @ R_ned_frd @ FRD_TO_FLU``. Body vectors (angular rate, specific
    force) convert with ``FRD_TO_FLU @ v``. The ENU yaw is ``pi/2 - heading``.
    """
    return quaternion_from_rotation(NED_TO_ENU @ rotation_from_quaternion(q) @ FRD_TO_FLU)


def euler_rate_matrix(attitude: ArrayLike) -> Matrix:
    """E with ``omega_body = E @ (roll_rate, pitch_rate, yaw_rate)`` for Z-Y-X Euler angles::

        p = droll - sin(pitch) dyaw
        q = cos(roll) dpitch + sin(roll) cos(pitch) dyaw
        r = -sin(roll) dpitch + cos(roll) cos(pitch) dyaw
    """
    roll, pitch, _ = _vec3(attitude, "attitude")
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    return np.array([[1.0, 0.0, -sp], [0.0, cr, sr * cp], [0.0, -sr, cr * cp]])


def body_angular_velocity(attitude: ArrayLike, attitude_rate: ArrayLike) -> Vector:
    """Angular velocity in base_link (rad/s) from Euler angles and their rates (rad/s)."""
    return euler_rate_matrix(attitude) @ _vec3(attitude_rate, "attitude_rate")


def body_angular_acceleration(
    attitude: ArrayLike, attitude_rate: ArrayLike, attitude_acceleration: ArrayLike
) -> Vector:
    """d(omega_body)/dt in base_link (rad/s^2) = E @ eta_dd + dE/dt @ eta_d."""
    roll, pitch, _ = _vec3(attitude, "attitude")
    dr, dp, dy = _vec3(attitude_rate, "attitude_rate")
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    E_dot = np.array(
        [
            [0.0, 0.0, -cp * dp],
            [0.0, -sr * dr, cr * cp * dr - sr * sp * dp],
            [0.0, -cr * dr, -sr * cp * dr - cr * sp * dp],
        ]
    )
    eta_d = np.array([dr, dp, dy])
    return euler_rate_matrix(attitude) @ _vec3(attitude_acceleration, "attitude_acceleration") + E_dot @ eta_d


def sheave_displacement(position: ArrayLike, attitude: ArrayLike, offset: ArrayLike) -> Vector:
    """Tow-point displacement from nominal, seakeeping, m: ``position + R @ offset - offset``.

    ``position`` is the CG displacement (surge, sway, heave) m, ``attitude`` (roll, pitch, yaw) rad
    (positive pitch = bow down), ``offset`` the tow point in base_link, m.
    """
    return displacement_from_rotation(position, rotation(attitude), offset)


def sheave_displacements(positions: ArrayLike, attitudes: ArrayLike, offset: ArrayLike) -> Matrix:
    """:func:`sheave_displacement` of each row of ``positions`` (N, 3) m and ``attitudes`` (N, 3)
    rad: (N, 3) m. The same ``math.cos``/``math.sin``, the same matrices and the same 3x3
    products in the same order (numpy's stacked matmul runs the one-matrix kernel on each row),
    so each row is bit for bit the one-sample function's, at a fraction of its per-call cost."""
    pos = np.asarray(positions, dtype=float).reshape(-1, 3)
    att = np.asarray(attitudes, dtype=float).reshape(-1, 3)
    off = _vec3(offset, "offset")
    R = (_rot_stack(att[:, 2], 2) @ _rot_stack(att[:, 1], 1)) @ _rot_stack(att[:, 0], 0)
    return pos + R @ off - off


def _rot_stack(angles: Vector, axis: int) -> Matrix:
    """(N, 3, 3): :func:`rot_x` (axis 0), :func:`rot_y` (1) or :func:`rot_z` (2) of each angle."""
    c = np.array([math.cos(a) for a in angles.tolist()])
    s = np.array([math.sin(a) for a in angles.tolist()])
    R = np.zeros((c.size, 3, 3))
    i, j = [k for k in range(3) if k != axis]  # the plane it turns: (y, z), (x, z) or (x, y)
    R[:, axis, axis] = 1.0
    R[:, i, i] = c
    R[:, j, j] = c
    sign = -1.0 if axis == 1 else 1.0  # rot_y has +s above the diagonal, the others below
    R[:, i, j] = -sign * s
    R[:, j, i] = sign * s
    return R


def displacement_from_rotation(position: ArrayLike, R: ArrayLike, offset: ArrayLike) -> Vector:
    """:func:`sheave_displacement` with the attitude given as its rotation matrix ``R``."""
    off = _vec3(offset, "offset")
    return _vec3(position, "position") + np.asarray(R, dtype=float) @ off - off


def sheave_velocity(
    velocity: ArrayLike, attitude: ArrayLike, angular_velocity_body: ArrayLike, offset: ArrayLike
) -> Vector:
    """Tow-point velocity, seakeeping, m/s: ``velocity + R @ (omega_body x offset)``.

    ``velocity`` is the CG velocity in seakeeping (m/s), ``angular_velocity_body`` the hull's
    angular velocity in base_link (rad/s), ``offset`` the tow point in base_link (m).
    """
    return velocity_from_rotation(velocity, rotation(attitude), angular_velocity_body, offset)


def velocity_from_rotation(
    velocity: ArrayLike, R: ArrayLike, angular_velocity_body: ArrayLike, offset: ArrayLike
) -> Vector:
    """:func:`sheave_velocity` with the attitude given as its rotation matrix ``R``."""
    off = _vec3(offset, "offset")
    omega = _vec3(angular_velocity_body, "angular_velocity_body")
    return _vec3(velocity, "velocity") + np.asarray(R, dtype=float) @ cross(omega, off)


def heading_of(R: ArrayLike) -> float:
    """Heading (rad) of the body x axis projected on the horizontal plane: ``atan2(R10, R00)``."""
    M = np.asarray(R, dtype=float)
    return math.atan2(M[1, 0], M[0, 0])


def as_vector(values: Sequence[float]) -> Vector:
    """A float (3,) array of ``values`` (convenience for callers holding tuples)."""
    return _vec3(values, "vector")
