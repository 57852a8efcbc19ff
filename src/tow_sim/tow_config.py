"""Configuration of the cable and towed-body model, read from flat scenario keys.

Every key is SI (m, kg, s, N) unless its name ends in ``_deg``. Keys fixed by docs/design.md
(``cable.*``, ``body.*``, ``flow.speed``, ``sheave.*``) keep their meaning there; the extra keys
this model reads are listed in :class:`TowConfig` and in docs/simulator.md. Non-physical values
raise :class:`tow_common.scenario.ScenarioError` naming the key and the value.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from tow_common.scenario import (
    ScenarioError,
    get_bool,
    get_float,
    get_int,
    get_str,
    get_vector,
)

DRAG_MODELS = ("normal_tangential", "per_axis")
BODY_SHAPES = ("cylinder", "sphere")
MAX_CABLE_LENGTH = 1e5  # m
MAX_LINKS = 10_000
MIN_LINK_FRACTION = 2e-3  # smallest link length / (cable length + largest tow-point coordinate)
MAX_DIAMETER_FRACTION = 0.1  # largest cable diameter / cable length (a slender line)
#: Densities a cable (kg/m^3, from a foam-filled hose array to tungsten-armoured cable) and the
#: water (fresh to brine) can have: outside, the value is a unit mistake (7.85 for steel's
#: 7.85 g/cm^3 made a line lighter than foam that ran, slowly and wrongly).
CABLE_DENSITY_RANGE = (100.0, 25000.0)
WATER_DENSITY_RANGE = (900.0, 1300.0)


@dataclass(frozen=True)
class TowConfig:
    """All parameters of the cable, body, flow and integrator (SI units).

    Cable (``cable.*``): ``length`` m, ``links``, ``diameter`` m, ``density`` kg/m^3,
    ``cd_normal`` (on d*l), ``cd_tangential`` (on pi*d*l), ``added_mass`` (normal, on the
    displaced volume), ``joint_stiffness`` N m/rad, ``joint_damping`` N m s/rad,
    ``drag_model`` (``normal_tangential`` | ``per_axis``: the paper's section III form
    F_k = 0.5 rho (d l) Cd v_k |v_k| per axis).

    Body (``body.*``): ``shape``, ``mass`` kg, ``volume`` m^3 (default: from the shape),
    ``length`` m (cylinder), ``diameter`` m, ``cd`` (frontal), ``drag_area`` m^2 (frontal,
    overrides the shape's), ``added_mass`` (cylinder: axial; sphere: isotropic; on rho*volume),
    ``cd_cross`` and ``added_mass_cross`` (cylinder cross-flow, on L*D and rho*volume),
    ``buffeting.enabled|amplitude_coefficient|strouhal|lateral_ratio`` (sphere only;
    ``buffeting.lift_coefficient`` is accepted for ``amplitude_coefficient``).

    Flow: ``flow.speed`` m/s (water flows at -x), ``flow.profile.depth`` m below the still
    waterline with ``flow.profile.factor`` (speed multiplier, linear interpolation, held beyond
    the ends), ``flow.turbulence.intensity`` (std / speed, per component) and
    ``flow.turbulence.time_scale`` s, ``flow.speed_change.{time, speed, ramp}`` (s, m/s, s: the
    relative water speed changes from ``flow.speed`` to ``speed`` over ``ramp`` s from ``time``,
    :class:`tow_sim.flow.SpeedSchedule`; absent = constant). ``water.density`` kg/m^3, ``sim.gravity`` m/s^2,
    ``sim.build_up_time`` (s: the ship motion faded in, tow_sim.build_up),
    ``sim.seed``, ``sim.dt`` (largest integrator step, s), ``sim.stability_safety`` (fraction of
    the explicit stability limit used), ``cable.spare_length`` (cable on the drum beyond nominal).
    """

    # cable
    length: float
    links: int
    diameter: float
    density: float
    cd_normal: float
    cd_tangential: float
    added_mass: float
    joint_stiffness: float
    joint_damping: float
    drag_model: str
    spare_length: float
    # body
    body_shape: str
    body_mass: float
    body_volume: float
    body_length: float
    body_diameter: float
    body_cd: float
    body_drag_area: float
    body_added_mass: float
    body_cd_cross: float
    body_added_mass_cross: float
    buffeting: bool
    buffeting_amplitude: float
    buffeting_strouhal: float
    buffeting_lateral_ratio: float
    # geometry, environment
    sheave_offset: tuple[float, float, float]
    height_above_waterline: float
    water_density: float
    gravity: float
    flow_speed: float
    profile_depth: tuple[float, ...]
    profile_factor: tuple[float, ...]
    turbulence_intensity: float
    turbulence_time_scale: float
    speed_change_time: float | None
    speed_change_speed: float
    speed_change_ramp: float
    seed: int
    dt: float
    stability_safety: float
    build_up_time: float = 0.0

    # ---- derived quantities ------------------------------------------------------------------
    @property
    def waterline_z(self) -> float:
        """Still waterline in seakeeping, m: ``sheave.offset[2] - sheave.height_above_waterline``."""
        return self.sheave_offset[2] - self.height_above_waterline

    @property
    def area(self) -> float:
        """Cable cross-section pi d^2 / 4, m^2."""
        return math.pi * self.diameter**2 / 4.0

    @property
    def mass_per_length(self) -> float:
        """Cable mass per length, kg/m."""
        return self.density * self.area

    @property
    def wet_weight_per_length(self) -> float:
        """Cable weight minus buoyancy per length when submerged, N/m."""
        return (self.density - self.water_density) * self.area * self.gravity

    @property
    def body_wet_weight(self) -> float:
        """Body weight minus buoyancy when submerged, N."""
        return (self.body_mass - self.water_density * self.body_volume) * self.gravity

    @property
    def link_length(self) -> float:
        """Nominal link length, m."""
        return self.length / self.links

    @classmethod
    def from_params(cls, p: Mapping[str, Any]) -> TowConfig:
        """Read and check the keys; raises ScenarioError naming the key and the value."""
        length = get_float(p, "cable.length", positive=True)
        if "flow.speed_change.speed" in p and "flow.speed_change.time" not in p:
            raise ScenarioError("needs flow.speed_change.time (when the change starts)",
                                key="flow.speed_change.speed")
        links = get_int(p, "cable.links", 20)
        if links < 1:
            raise ScenarioError(f"must be a positive link count, got {links}", key="cable.links")
        diameter = get_float(p, "cable.diameter", positive=True)
        density = get_float(p, "cable.density", positive=True)
        _check_density(density, "cable.density", CABLE_DENSITY_RANGE, "steel is 7850")
        shape = get_str(p, "body.shape", "cylinder", choices=BODY_SHAPES)
        body_diameter = get_float(p, "body.diameter", positive=True)
        if shape == "cylinder":
            body_length = get_float(p, "body.length", positive=True)
            shape_volume = math.pi * body_diameter**2 / 4.0 * body_length
            shape_area = math.pi * body_diameter**2 / 4.0
            cd_default, ca_default = 0.05, 0.1
        else:
            body_length = get_float(p, "body.length", body_diameter, positive=True)
            shape_volume = math.pi * body_diameter**3 / 6.0
            shape_area = math.pi * body_diameter**2 / 4.0
            cd_default, ca_default = 0.47, 0.5
        drag_area = get_float(p, "body.drag_area", shape_area, non_negative=True)
        cfg = cls(
            length=length,
            links=links,
            diameter=diameter,
            density=density,
            cd_normal=get_float(p, "cable.cd_normal", 1.2, non_negative=True),
            cd_tangential=get_float(p, "cable.cd_tangential", 0.008, non_negative=True),
            added_mass=get_float(p, "cable.added_mass", 1.0, non_negative=True),
            joint_stiffness=get_float(p, "cable.joint_stiffness", 0.0, non_negative=True),
            joint_damping=get_float(p, "cable.joint_damping", 0.0, non_negative=True),
            drag_model=get_str(p, "cable.drag_model", "normal_tangential", choices=DRAG_MODELS),
            spare_length=get_float(p, "cable.spare_length", length, non_negative=True),
            body_shape=shape,
            body_mass=get_float(p, "body.mass", positive=True),
            body_volume=get_float(p, "body.volume", shape_volume, non_negative=True),
            body_length=body_length,
            body_diameter=body_diameter,
            body_cd=get_float(p, "body.cd", cd_default, non_negative=True),
            body_drag_area=drag_area,
            body_added_mass=get_float(p, "body.added_mass", ca_default, non_negative=True),
            body_cd_cross=get_float(p, "body.cd_cross", 1.2, non_negative=True),
            body_added_mass_cross=get_float(p, "body.added_mass_cross", 1.0, non_negative=True),
            buffeting=get_bool(p, "body.buffeting.enabled", False),
            buffeting_amplitude=get_float(
                p,
                "body.buffeting.amplitude_coefficient",
                # accepted alias (the flume scenarios use it)
                get_float(p, "body.buffeting.lift_coefficient", 0.1, non_negative=True),
                non_negative=True,
            ),
            buffeting_strouhal=get_float(p, "body.buffeting.strouhal", 0.2, positive=True),
            buffeting_lateral_ratio=get_float(
                p, "body.buffeting.lateral_ratio", 0.0, non_negative=True
            ),
            sheave_offset=get_vector(p, "sheave.offset"),  # type: ignore[arg-type]
            height_above_waterline=get_float(p, "sheave.height_above_waterline"),
            water_density=_check_density(get_float(p, "water.density", 1025.0, positive=True),
                                         "water.density", WATER_DENSITY_RANGE, "sea water is 1025"),
            gravity=get_float(p, "sim.gravity", 9.81, positive=True),
            flow_speed=get_float(p, "flow.speed", 0.0, non_negative=True),
            profile_depth=get_vector(p, "flow.profile.depth", (), size=None),
            profile_factor=get_vector(p, "flow.profile.factor", (), size=None),
            turbulence_intensity=get_float(
                p, "flow.turbulence.intensity", 0.0, non_negative=True
            ),
            turbulence_time_scale=get_float(p, "flow.turbulence.time_scale", 1.0, positive=True),
            speed_change_time=(
                get_float(p, "flow.speed_change.time", non_negative=True)
                if "flow.speed_change.time" in p else None
            ),
            speed_change_speed=(
                get_float(p, "flow.speed_change.speed", non_negative=True)
                if "flow.speed_change.time" in p else get_float(p, "flow.speed", 0.0)
            ),
            speed_change_ramp=get_float(p, "flow.speed_change.ramp", 0.0, non_negative=True),
            seed=get_int(p, "sim.seed", 0, low=0),
            dt=get_float(p, "sim.dt", 0.005, positive=True, high=0.1),
            stability_safety=get_float(p, "sim.stability_safety", 0.3, positive=True, high=1.0),
            build_up_time=get_float(p, "sim.build_up_time", 0.0, non_negative=True),
        )
        cfg._check_towable()
        return cfg

    def _check_towable(self) -> None:
        """Reject configurations no steady tow exists for, naming the deciding key."""
        if len(self.profile_depth) != len(self.profile_factor):
            raise ScenarioError(
                f"needs as many entries as flow.profile.depth ({len(self.profile_depth)}), "
                f"got {len(self.profile_factor)}",
                key="flow.profile.factor",
            )
        if any(b <= a for a, b in zip(self.profile_depth, self.profile_depth[1:], strict=False)):
            raise ScenarioError(
                f"depths must increase strictly, got {list(self.profile_depth)}",
                key="flow.profile.depth",
            )
        if any(f < 0.0 for f in self.profile_factor):
            raise ScenarioError(
                f"factors must not be negative, got {list(self.profile_factor)}",
                key="flow.profile.factor",
            )
        if self.speed_change_time is not None and self.buffeting and self.body_shape == "sphere":
            raise ScenarioError(
                "a speed change with sphere buffeting is not modelled (the shedding frequency "
                "would have to follow the speed); turn body.buffeting.enabled off",
                key="flow.speed_change.time",
            )
        if self.height_above_waterline >= self.length:
            raise ScenarioError(
                f"tow point {self.height_above_waterline} m above water cannot reach the water "
                f"with cable.length {self.length} m: the body cannot be towed",
                key="sheave.height_above_waterline",
            )
        # numerical range: positions carry ~2.2e-16 |x| of round-off and the link constraint is
        # solved to |g_i|/L_i^2 < 1e-12, so a link must be longer than ~2e-3 of the largest
        # coordinate; the longest tow cables are ~10 km, 100 km bounds run time and memory
        if self.length > MAX_CABLE_LENGTH:
            raise ScenarioError(
                f"{self.length:g} m is beyond any tow line (at most {MAX_CABLE_LENGTH:g} m): "
                "its links and run time would leave the model's numerical range",
                key="cable.length",
            )
        if self.links > MAX_LINKS:
            raise ScenarioError(
                f"{self.links} links exceed {MAX_LINKS} (memory and run time)", key="cable.links"
            )
        reach = self.length + max(abs(c) for c in self.sheave_offset)
        if self.link_length < MIN_LINK_FRACTION * reach:
            raise ScenarioError(
                f"{self.links} links make {self.link_length:.3g} m links, below "
                f"{MIN_LINK_FRACTION:g} x {reach:.3g} m (line plus tow-point offset): the link "
                "constraints would drown in round-off; at most "
                f"{math.floor(self.length / (MIN_LINK_FRACTION * reach))} links",
                key="cable.links",
            )
        # the line is slender (drag on d l and pi d l per length, added mass on the displaced
        # volume, the body a point at its end): a "cable" thicker than a tenth of its length is
        # no line (12 for 0.012, a diameter in mm, made a 40 m line 12 m thick that ran, with a
        # top tension of 306 MN); links may be shorter than the diameter (a finer mesh of the
        # same slender line)
        if self.diameter > MAX_DIAMETER_FRACTION * self.length:
            raise ScenarioError(
                f"{self.diameter:g} m is {self.diameter / self.length:.3g} of the {self.length:g} m "
                f"line: the model's links are slender (diameter at most {MAX_DIAMETER_FRACTION:g} "
                f"of the length, here {MAX_DIAMETER_FRACTION * self.length:.3g} m); the key is in "
                "m (12 mm is 0.012)",
                key="cable.diameter",
            )
        total_wet = self.body_wet_weight + self.wet_weight_per_length * self.length
        if total_wet <= 0.0:
            raise ScenarioError(
                f"{self.body_volume} m^3 makes body and cable float (net wet weight "
                f"{total_wet:.3g} N <= 0): the body cannot be towed submerged",
                key="body.volume",
            )


def _check_density(value: float, key: str, bounds: tuple[float, float], example: str) -> float:
    """``value`` (kg/m^3) if within ``bounds``, else ScenarioError naming ``key``: the key is in
    kg/m^3 (a density in g/cm^3 is 1000 times too small)."""
    lo, hi = bounds
    if not lo <= value <= hi:
        raise ScenarioError(
            f"{value:g} kg/m^3 is outside [{lo:g}, {hi:g}] kg/m^3: the key is in kg/m^3 ({example}; "
            f"a density in g/cm^3 is 1000 times too small)", key=key)
    return value
