"""The four compensation laws of the paper (section II) and the uncompensated reference.

Each law turns the sheave tow point's displacement from its nominal position (and its rate)
into a winch payout setpoint relative to nominal (and its rate, the velocity feed-forward).
They are pure functions of plain floats/numpy: no state, no rclpy.

Conventions (docs/design.md, docs/architecture.md)
---------------------------------------------
* Frame ``seakeeping``: x forward (tow direction), y to port, z up. SI units, radians.
* ``d = (dx, dy, dz)``: sheave displacement from its nominal position, m;
  ``v = (vx, vy, vz)``: its rate, m/s.
* ``theta``: tow-line angle below horizontal where the line leaves the sheave, going aft, rad;
  measured, in (0, 180) deg (past 90 the line leans forward of the vertical), nominal (theta0) in
  (0, 90]. The unit vector from the sheave toward the body along the (straight) line is
  ``u = (-cos theta, 0, -sin theta)``.
* ``h0 = sheave.height_above_waterline`` (m): nominal height of the tow point above still water.
* Payout ``p`` positive = more cable out; ``p = 0`` in the nominal (settled, motionless) tow.

Geometry (paper section II, Figures 3-5)
----------------------------------------
*Waterline methods* (Figure 4) try to keep the same point of the cable at the water entry. The
line from the sheave to the water is treated as straight, so the exposed (in-air) length is

    L(h, theta) = h / sin(theta),      h = h0 + dz  (sheave height above still water, m).

Keeping the same cable point at the water entry means the winch must change the payout by
exactly the change of exposed length from the nominal tow:

    p = L(h0 + dz, theta) - L(h0, theta_ref).

Simplified Waterline uses the nominal constant angle ``theta0`` for both terms:
``p = dz / sin(theta0)``. Rigorous Waterline uses the measured ``theta`` for the present exposed
length; ``theta_ref`` is the angle of the nominal tow (``theta0`` by default here, the first
measured angle in :class:`tow_compensation.compensator.Compensator` by default). With
``theta = theta_ref = theta0`` the rigorous law is exactly the simplified one. Surge and sway
do not enter the waterline laws (the paper: "the effects ... on the sheave's vertical motion").

Sensitivity to the angle: ``dp/dtheta = -h cos(theta) / sin(theta)^2``. The factor
``1/sin(theta)^2`` makes the rigorous waterline law amplify angle noise at shallow angles and
with a high sheave, which is the instability the paper reports in the flume (section IV/V).

If the sheave goes below the water (``h < 0``) no cable is exposed: ``L = 0`` (the law
saturates, the rate is 0). A nominal height ``h0 <= 0`` makes the waterline laws meaningless
(no exposed line in the nominal tow); they raise ``ValueError`` and the compensator refuses
such a configuration with a clear error naming ``sheave.height_above_waterline``.

*Sheave methods* (Figure 5) project the tow point's displacement onto the tow-line direction.
For a body point at distance ``L`` along ``u`` from the nominal sheave, the straight-line
distance after the sheave moves by ``d`` is ``|L u - d| = L - u.d + O(|d|^2 / L)``, so the extra
cable needed is

    p = -u.d = dx cos(theta) + dz sin(theta)

(sway is perpendicular to the line in this plane and is ignored, as in the paper). Simplified
Sheave uses ``theta0``, Rigorous Sheave the measured ``theta``. The angle sensitivity is
``dp/dtheta = -dx sin(theta) + dz cos(theta)``: proportional to the (small) displacement, not
to the sheave height, so the rigorous sheave law is far less sensitive to angle noise.

Velocity feed-forward
---------------------
The returned rate is the exact time derivative of the returned payout:
``dp/dt = dp/dd . v + dp/dtheta * theta_dot``. ``theta_dot`` (``angle_rate``) defaults to 0:
differentiating a noisy angle sensor amplifies noise, so the compensator only passes it when
``compensator.angle_rate_feedforward`` is true. With a constant angle the rate is exact.

Signs, checked by the tests: sheave up (``dz > 0``) -> pay out; sheave forward (``dx > 0``) ->
pay out (sheave laws only); sheave down or aft -> reel in.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from tow_common.methods import METHODS

Vector = Sequence[float] | np.ndarray

#: Payout law signature: (displacement, velocity, geometry, measured_angle, angle_rate) -> (p, dp/dt).
Law = Callable[..., tuple[float, float]]


@dataclass(frozen=True)
class LawGeometry:
    """What the laws need to know about the tow.

    ``height_above_waterline``: h0, nominal tow point height above still water, m (waterline laws).
    ``nominal_tow_angle``: theta0, the constant angle the simplified laws assume, rad.
    ``reference_angle``: theta_ref, the angle of the nominal tow for the rigorous waterline law's
    nominal exposed length, rad; ``None`` = ``nominal_tow_angle``.
    """

    height_above_waterline: float
    nominal_tow_angle: float
    reference_angle: float | None = None

    @property
    def theta_ref(self) -> float:
        return self.nominal_tow_angle if self.reference_angle is None else self.reference_angle


def _dxz(vec: Vector) -> tuple[float, float]:
    if type(vec) is np.ndarray and vec.dtype == np.float64 and vec.shape == (3,):
        x, _, z = vec.tolist()  # (the usual argument: the floats float(arr[i]) gives, in one call)
        return x, z
    arr = np.asarray(vec, dtype=float).reshape(-1)
    if arr.shape != (3,):
        raise ValueError(f"expected a 3-vector (x, y, z), got shape {arr.shape}")
    return float(arr[0]), float(arr[2])


def _check_angle(theta: float, what: str) -> float:
    """A nominal angle (theta0): in (0, 90] deg, the line leaving the sheave down and aft."""
    if not (0.0 < theta <= 0.5 * math.pi):
        raise ValueError(f"{what} must be in (0, 90] deg, got {math.degrees(theta):.6g} deg")
    return float(theta)


def _check_line_angle(theta: float, what: str) -> float:
    """A measured angle (or theta_ref latched from one): in (0, 180) deg. Past 90 deg the line
    leans forward of the vertical, ``u = (-cos theta, 0, -sin theta)`` with ``cos theta < 0``
    (a slow or stopped tow swinging under the ship's surge and roll: the preliminary line at
    0 m/s reads 86-96 deg); the sheave laws' ``-u . d`` and the exposed length ``h / sin theta``
    hold there as below 90 deg. At 0 and 180 deg the line is level with the sheave and
    ``h / sin theta`` is unbounded."""
    if not (0.0 < theta < math.pi):
        raise ValueError(f"{what} must be in (0, 180) deg, got {math.degrees(theta):.6g} deg")
    return float(theta)


def _require_angle(measured_angle: float | None, law: str) -> float:
    if measured_angle is None:
        raise ValueError(f"{law} needs the measured tow-line angle, got None")
    return _check_line_angle(float(measured_angle), f"{law}: measured tow-line angle")


def exposed_length(height: float, theta: float) -> float:
    """Straight in-air cable length from a sheave ``height`` m above still water at angle ``theta``.

    ``L = max(h, 0) / sin(theta)`` m; 0 when the sheave is at or below the water.
    """
    return max(height, 0.0) / math.sin(_check_line_angle(theta, "tow-line angle"))


def _waterline(
    dz: float, vz: float, h0: float, theta: float, theta_ref: float, theta_rate: float
) -> tuple[float, float]:
    """p = L(h0 + dz, theta) - L(h0, theta_ref); dp/dt = (vz sin th - h cos th th') / sin^2 th."""
    if not h0 > 0.0:
        raise ValueError(
            f"waterline laws need the sheave above the waterline: sheave.height_above_waterline = {h0} m"
        )
    h = h0 + dz
    payout = exposed_length(h, theta) - exposed_length(h0, theta_ref)
    if h <= 0.0:  # saturated: no exposed cable, the length does not change with dz
        return payout, 0.0
    s, c = math.sin(theta), math.cos(theta)
    rate = vz / s - h * c / (s * s) * theta_rate
    return payout, rate


def _sheave(
    dx: float, dz: float, vx: float, vz: float, theta: float, theta_rate: float
) -> tuple[float, float]:
    """p = dx cos th + dz sin th; dp/dt = vx cos th + vz sin th + th' (-dx sin th + dz cos th)."""
    c, s = math.cos(theta), math.sin(theta)
    payout = dx * c + dz * s
    rate = vx * c + vz * s + theta_rate * (-dx * s + dz * c)
    return payout, rate


def simplified_waterline(
    displacement: Vector,
    velocity: Vector,
    geometry: LawGeometry,
    measured_angle: float | None = None,
    angle_rate: float = 0.0,
) -> tuple[float, float]:
    """Simplified Waterline: ``p = dz / sin(theta0)``, ``dp/dt = vz / sin(theta0)`` (m, m/s).

    ``measured_angle`` and ``angle_rate`` are ignored (the nominal angle is assumed constant).
    Saturates at ``p = -h0 / sin(theta0)`` when the sheave dips below the water (``dz < -h0``).
    """
    _, dz = _dxz(displacement)
    _, vz = _dxz(velocity)
    th0 = _check_angle(geometry.nominal_tow_angle, "compensator.nominal_tow_angle_deg")
    return _waterline(dz, vz, geometry.height_above_waterline, th0, th0, 0.0)


def rigorous_waterline(
    displacement: Vector,
    velocity: Vector,
    geometry: LawGeometry,
    measured_angle: float | None = None,
    angle_rate: float = 0.0,
) -> tuple[float, float]:
    """Rigorous Waterline: ``p = (h0 + dz) / sin(theta) - h0 / sin(theta_ref)`` (m).

    ``theta`` = ``measured_angle`` (rad, required), ``theta_ref`` = ``geometry.theta_ref``.
    ``dp/dt = vz / sin(theta) - (h0 + dz) cos(theta) / sin(theta)^2 * angle_rate`` (m/s).
    """
    _, dz = _dxz(displacement)
    _, vz = _dxz(velocity)
    theta = _require_angle(measured_angle, "rigorous_waterline")
    th_ref = _check_line_angle(geometry.theta_ref, "reference tow-line angle")
    return _waterline(dz, vz, geometry.height_above_waterline, theta, th_ref, float(angle_rate))


def simplified_sheave(
    displacement: Vector,
    velocity: Vector,
    geometry: LawGeometry,
    measured_angle: float | None = None,
    angle_rate: float = 0.0,
) -> tuple[float, float]:
    """Simplified Sheave: ``p = dx cos(theta0) + dz sin(theta0)``, rate likewise from ``v`` (m, m/s)."""
    dx, dz = _dxz(displacement)
    vx, vz = _dxz(velocity)
    th0 = _check_angle(geometry.nominal_tow_angle, "compensator.nominal_tow_angle_deg")
    return _sheave(dx, dz, vx, vz, th0, 0.0)


def rigorous_sheave(
    displacement: Vector,
    velocity: Vector,
    geometry: LawGeometry,
    measured_angle: float | None = None,
    angle_rate: float = 0.0,
) -> tuple[float, float]:
    """Rigorous Sheave: ``p = dx cos(theta) + dz sin(theta)`` with the measured ``theta`` (m).

    ``dp/dt = vx cos(theta) + vz sin(theta) + angle_rate * (-dx sin(theta) + dz cos(theta))`` (m/s).
    """
    dx, dz = _dxz(displacement)
    vx, vz = _dxz(velocity)
    theta = _require_angle(measured_angle, "rigorous_sheave")
    return _sheave(dx, dz, vx, vz, theta, float(angle_rate))


def no_compensation(
    displacement: Vector,
    velocity: Vector,
    geometry: LawGeometry,
    measured_angle: float | None = None,
    angle_rate: float = 0.0,
) -> tuple[float, float]:
    """Method ``none``: the winch holds the nominal payout, ``(0.0, 0.0)``."""
    return 0.0, 0.0


#: Method name (``tow_common.methods.METHODS``, the one list) -> law.
LAWS: dict[str, Law] = {
    "none": no_compensation,
    "simplified_waterline": simplified_waterline,
    "rigorous_waterline": rigorous_waterline,
    "simplified_sheave": simplified_sheave,
    "rigorous_sheave": rigorous_sheave,
}


def law_for(method: str) -> Law:
    """The law of ``method``; ValueError naming the known methods otherwise."""
    try:
        return LAWS[method]
    except KeyError:
        raise ValueError(f"unknown method {method!r}; methods: {', '.join(METHODS)}") from None

