"""The one list of every scenario key the project reads: name, type, unit, default, range, meaning.

A scenario (``tow_common.scenario``) and a node's parameters (``--params-file``, ``-p``) may hold
only the keys listed here; any other key is refused at start-up, naming the key, the file and the
closest known key (:func:`tow_common.scenario.check_keys`), so that a misspelled limit
(``winch.payout_maxx``) can never leave a run on its default. ``docs/design.md`` section 6 is the
prose of this table; ``tests/common/test_scenario_keys.py`` checks, from the cores themselves, that
every key they read is here, that every key here is read, and that defaults, ranges and choices
agree with the code.

Each key is a flat dotted name, as the loader flattens nested mappings (``cable.length``). A name
with ``*`` is a pattern (``fnmatch``: ``*`` matches anything, dots included), used for the
ROS-internal ``qos_overrides.*``.

``role`` says who reads the key:

- :data:`CORE`: a core's ``from_params`` (what ``tow batch`` runs; the completeness test records it);
- :data:`NODE`: only a node wrapper (``*_node.py``) reads it;
- :data:`ALIAS`: an accepted other name of ``alias_of``;
- :data:`ROS`: ROS-internal parameters a node always accepts;
- :data:`PLANNED`: named ahead of the change that reads it (the test asks for the real role once
  the code reads the key).

Ranges are what the code enforces: ``low``/``high`` bounds, inclusive unless ``low_open`` (e.g.
"positive" is ``low=0, low_open=True``). ``live_tunable`` marks the few keys whose change while a
node runs is obviously safe; everything else is read once at start-up (this will feed ROS
``ParameterDescriptor.read_only``). Plain data only: this module imports nothing of the project.
"""

from __future__ import annotations

import difflib
import fnmatch
from dataclasses import dataclass
from typing import Any

CORE = "core"
NODE = "node"
ALIAS = "alias"
ROS = "ros"
PLANNED = "planned"
ROLES = (CORE, NODE, ALIAS, ROS, PLANNED)

#: Value types: float, int, bool, str; ``vector`` = 3 floats; ``list`` = a non-empty list of floats;
#: ``str_list`` = strings (or one comma-separated string); ``float_or_vector`` = one float for all
#: three axes or 3 floats; ``float_or_auto`` = a float or the string ``auto``; ``float_or_bool`` = a
#: float (``true`` counts as 1, ``false`` as 0).
TYPES = ("float", "int", "bool", "str", "vector", "list", "str_list", "float_or_vector",
         "float_or_auto", "float_or_bool")


class _Marker:
    """A default that is not a value."""

    def __init__(self, name: str) -> None:
        self.name = name

    def __repr__(self) -> str:
        return self.name


#: The key must be given (``default_note`` says when, if only sometimes).
REQUIRED = _Marker("REQUIRED")
#: Absent means "off" / "none" (no clamp, no end time, ...).
UNSET = _Marker("UNSET")
#: The default depends on other keys or the context; ``default_note`` says how.
DERIVED = _Marker("DERIVED")


@dataclass(frozen=True)
class KeySpec:
    """One scenario key (see the module docstring)."""

    key: str
    type: str
    unit: str
    default: Any
    description: str
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    choices: tuple[str, ...] = ()
    live_tunable: bool = False
    role: str = CORE
    alias_of: str | None = None
    default_note: str = ""

    def __post_init__(self) -> None:
        if self.type not in TYPES:
            raise ValueError(f"{self.key}: unknown type {self.type!r}")
        if self.role not in ROLES:
            raise ValueError(f"{self.key}: unknown role {self.role!r}")
        if (self.role == ALIAS) != (self.alias_of is not None):
            raise ValueError(f"{self.key}: alias_of is given exactly for role alias")

    @property
    def is_pattern(self) -> bool:
        return "*" in self.key


_POS = {"low": 0.0, "low_open": True}  # must be > 0
_NONNEG = {"low": 0.0}  # must be >= 0


def _k(key: str, type_: str, unit: str, default: Any, description: str, **kw: Any) -> KeySpec:
    return KeySpec(key, type_, unit, default, description, **kw)


def _motion_axes() -> list[KeySpec]:
    specs = []
    for axis in ("surge", "sway", "heave"):
        specs += [
            _k(f"motion.{axis}.amplitude", "float", "m", 0.0, f"sinusoid {axis} amplitude", **_NONNEG),
            _k(f"motion.{axis}.frequency", "float", "Hz", 0.0, f"sinusoid {axis} frequency",
               low=0.0, high=50.0),
            _k(f"motion.{axis}.phase_deg", "float", "deg", 0.0, f"sinusoid {axis} phase"),
        ]
    for axis in ("roll", "pitch", "yaw"):
        specs += [
            _k(f"motion.{axis}.amplitude_deg", "float", "deg", 0.0, f"sinusoid {axis} amplitude",
               low=0.0, high=90.0),
            _k(f"motion.{axis}.frequency", "float", "Hz", 0.0, f"sinusoid {axis} frequency",
               low=0.0, high=50.0),
            _k(f"motion.{axis}.phase_deg", "float", "deg", 0.0, f"sinusoid {axis} phase"),
        ]
    return specs


_SPECS: list[KeySpec] = [
    # --- geometry ---------------------------------------------------------------------------------
    _k("sheave.offset", "vector", "m", REQUIRED, "tow point in base_link (paper: [-5.5, 0, 2.5])"),
    _k("sheave.height_above_waterline", "float", "m", REQUIRED,
       "nominal tow-point height above still water",
       default_note="required by tow_sim and the waterline laws (> 0 there); 0 for the sheave laws"),
    # --- ship motion (ship_motion, tow batch) -----------------------------------------------------
    _k("motion.type", "str", "", "stationary", "ship motion generator",
       choices=("sinusoid", "spectrum", "stationary", "bag")),
    _k("motion.rate", "float", "Hz", 100.0, "ship_motion publishing rate", high=2000.0, role=NODE,
       **_POS),
    *_motion_axes(),
    _k("motion.spectrum.significant_height", "float", "m", 1.0, "JONSWAP significant wave height",
       **_NONNEG),
    _k("motion.spectrum.peak_period", "float", "s", 6.0, "JONSWAP peak period", low=0.5, high=60.0),
    _k("motion.spectrum.gamma", "float", "", 3.3, "JONSWAP peak enhancement", low=1.0, high=10.0),
    _k("motion.spectrum.heading_deg", "float", "deg", 180.0, "wave direction (180 = head seas)"),
    _k("motion.spectrum.ship_speed", "float", "m/s", 0.0, "ship speed for the encounter frequency",
       **_NONNEG),
    _k("motion.spectrum.components", "int", "", 256, "wave harmonics", low=8),
    _k("motion.seed", "int", "", 0, "seed of the wave phases", low=0),
    _k("motion.vessel.length", "float", "m", 25.0, "vessel length (response operators)", **_POS),
    _k("motion.vessel.beam", "float", "m", 7.0, "vessel beam", **_POS),
    _k("motion.vessel.draft", "float", "m", 2.0, "vessel draft", **_POS),
    _k("motion.vessel.heave_period", "float", "s", 3.5, "heave natural period", **_POS),
    _k("motion.vessel.heave_damping", "float", "", 0.3, "heave damping ratio", **_POS),
    _k("motion.vessel.pitch_period", "float", "s", 3.5, "pitch natural period", **_POS),
    _k("motion.vessel.pitch_damping", "float", "", 0.3, "pitch damping ratio", **_POS),
    _k("motion.vessel.roll_period", "float", "s", 6.0, "roll natural period", **_POS),
    _k("motion.vessel.roll_damping", "float", "", 0.1, "roll damping ratio", **_POS),
    _k("motion.bag", "str", "", REQUIRED, "recording with /ship/pose (path beside the scenario, "
       "cwd or repo root)", default_note="required for motion.type bag"),
    # --- IMU (model in ship_motion; mount and frame in imu_to_sheave) ------------------------------
    _k("imu.offset", "vector", "m", (0.0, 0.0, 0.0), "IMU mount in base_link (model and lever arm)"),
    _k("imu.frame", "str", "", "enu_flu", "axes convention of /ship/imu",
       choices=("enu_flu", "ned_frd")),
    _k("imu.accel_noise", "float", "m/s^2", 0.0, "accelerometer white-noise std per sample",
       **_NONNEG),
    _k("imu.gyro_noise", "float", "rad/s", 0.0, "gyro white-noise std per sample", **_NONNEG),
    _k("imu.accel_bias", "float_or_vector", "m/s^2", 0.0, "constant accelerometer bias"),
    _k("imu.gyro_bias", "float_or_vector", "rad/s", 0.0, "constant gyro bias"),
    _k("imu.orientation_noise_deg", "float", "deg", 0.0, "orientation noise std per axis",
       **_NONNEG),
    _k("imu.seed", "int", "", 0, "IMU noise seed", low=0),
    _k("imu.gravity", "float_or_auto", "m/s^2", "auto", "gravity removed from the IMU's specific "
       "force, or auto (measured with the accelerometer bias over heave.gravity_window)",
       low=9.70665, high=9.90665),
    # --- imu_to_sheave ------------------------------------------------------------------------------
    _k("input", "str", "", "pose", "imu_to_sheave input: /ship/pose or /ship/imu",
       choices=("pose", "imu")),
    _k("input.timeout", "float", "s", 0.5, "STALE after this long without a valid sample", **_POS),
    _k("input.frame_id", "str", "", DERIVED, "header.frame_id the input must carry ('' = any)",
       role=NODE, default_note="seakeeping for input pose, '' (any) for input imu"),
    _k("input.quaternion_tolerance", "float", "", 0.01,
       "quaternion norm error normalised below, rejected above", high=0.5, **_POS),
    _k("input.max_stamp_offset", "float", "s", 1.0, "largest accepted offset of an input stamp "
       "from the node's clock (wall time; simulated time: the /clock once started), ahead or behind",
       role=NODE, **_POS),
    _k("input.max_clock_rate_error", "float", "", 0.002, "largest accepted rate error of an input's "
       "stamps against the node's clock (a fraction: 0.002 = 0.2 %), fitted over "
       "input.clock_rate_window; beyond it the stream is refused (ERROR) until they agree; 0 = off; "
       "not on simulated time",
       role=NODE, high=1.0, **_NONNEG),
    _k("input.clock_rate_window", "float", "s", 20.0, "sliding window of node-clock time over which "
       "an input's stamp rate is fitted (a delivery floor that wanders by E s moves the fit by at "
       "most 3 E / window)", role=NODE, **_POS),
    _k("input.max_rate", "float", "Hz", 1000.0, "an input stream faster than this (over a period or "
       "in a 0.1 s burst) is reported WARN", role=NODE, **_POS),
    _k("input.frozen_timeout", "float", "s", 2.0, "a live sensor stream (/ship/pose, /ship/imu, /tow/angle) "
       "whose every field repeats to the last bit for this long is refused as frozen (ERROR); 0 = "
       "off; not on simulated time", role=NODE, **_NONNEG),
    _k("heading.mode", "str", "", "input", "mean-heading reference", choices=("input", "fixed", "track")),
    _k("heading.mean_deg", "float", "deg", 0.0, "fixed mean heading"),
    _k("heading.time_constant", "float", "s", 300.0, "mean-heading tracking time constant", **_POS),
    _k("heading.max_offset_deg", "float", "deg", 30.0, "with heading.mode input or fixed, a sample whose "
       "heading is further than this from the seakeeping x axis is rejected (ERROR); 180 = off",
       high=180.0, **_POS),
    _k("heave.cutoff_period", "float", "s", 120.0, "drift-free integrator cut-off period", low=1.0),
    _k("heave.order", "int", "", 5, "integrator filter order", low=2, high=8),
    _k("heave.zeros", "int", "", 3, "zeros at the origin (2 <= zeros <= heave.order)", low=2, high=8),
    _k("heave.adaptive", "bool", "", True, "cut-off follows the measured mean period"),
    _k("heave.cutoff_ratio", "float", "", 10.0, "adaptive cut-off period / mean period", low=2.0),
    _k("heave.min_cutoff_period", "float", "s", 25.0, "shortest cut-off period of the filter bank",
       low=1.0),
    _k("heave.max_cutoff_period", "float", "s", 200.0, "longest cut-off period of the filter bank "
       "(>= heave.min_cutoff_period)", low=1.0),
    _k("heave.period_time_constant", "float", "s", 120.0, "averaging time of the mean period", **_POS),
    _k("heave.max_gap", "float", "s", 0.1, "longest stamp gap the filter steps over (raised to 2.5 of "
       "the IMU's own steps for a 10-25 Hz IMU; a slower one is refused until this is set for it); "
       "a longer one restarts it and re-enters the warm-up", **_POS),
    _k("heave.max_dropout", "float", "s", 30.0, "longest dropout from a settled estimate that is "
       "re-acquired from new data (heave.reacquire_periods mean periods); a longer one restarts the "
       "filter and re-enters the warm-up; 0: always the warm-up", **_NONNEG),
    _k("heave.reacquire_periods", "float", "", 5.0, "new data fitted after a dropout, in mean wave "
       "periods (at least 2 s)", low=1.0),
    _k("heave.gravity_window", "float", "s", 60.0, "Hann-weighted window of the gravity and bias "
       "estimate at start (imu.gravity auto)", low=1.0),
    _k("heave.settle_time", "float", "s", DERIVED, "time the output is withheld after a (re)start "
       "of the filter", **_NONNEG,
       default_note="computed from the filter: responses within 0.1 % of their peak"),
    _k("heave.max_displacement", "float", "m", 15.0, "largest plausible heave displacement", **_POS),
    _k("heave.max_rate", "float", "m/s", 10.0, "largest plausible heave rate", **_POS),
    _k("heave.max_horizontal", "float", "m", 30.0, "largest plausible horizontal displacement",
       **_POS),
    _k("heave.max_drift", "float", "m", 0.1, "largest slow part of the heave estimate (periods "
       "beyond 4 mean wave periods) plus heave.max_drift_fraction x the significant heave: beyond it "
       "ERROR, no output, the bias fitted again (a ship-scale default; a flume needs mm)", **_POS),
    _k("heave.max_drift_fraction", "float", "", 0.1, "share of the estimate's significant heave "
       "(4 rms) added to heave.max_drift", **_NONNEG),
    # --- compensator --------------------------------------------------------------------------------
    _k("compensator.nominal_tow_angle_deg", "float_or_auto", "deg", REQUIRED,
       "theta0 of the simplified laws; auto = the settled top angle of the scenario's tow, which "
       "tow batch, tow launch and tow sweep solve and pass on", high=90.0,
       default_note="20 for method none", **_POS),
    _k("compensator.stale_timeout", "float", "s", 0.5, "hold after this long without valid sheave "
       "input", **_POS),
    _k("compensator.angle_stale_timeout", "float", "s", 1.0, "hold after this long without a valid "
       "angle", **_POS),
    _k("compensator.hold_ramp_time", "float", "s", 0.5, "rate ramps to 0 over this while holding; "
       "after a hold the setpoint ramps from the held payout to the law's over it (0 = at once)",
       **_NONNEG),
    _k("compensator.max_payout", "float", "m", UNSET, "clamp |payout| (absent: no clamp)", **_POS),
    _k("compensator.angle_filter", "float", "s", 0.0, "low-pass time constant on the measured angle",
       **_NONNEG),
    _k("compensator.angle_rate_feedforward", "bool", "", False, "add dp/dtheta theta_dot"),
    _k("compensator.angle_estimator", "str", "", "measured", "angle of the rigorous laws: the "
       "measured one (the paper), its slow mean (wave-period low-pass), or shift: the nominal angle "
       "moved only by a slow mean beyond angle_shift_deg", choices=("measured", "mean", "shift")),
    _k("compensator.angle_estimator_periods", "float", "", 1.0, "mean and shift estimates: low-pass "
       "time constant per stage in wave periods", **_POS),
    _k("compensator.angle_shift_deg", "float", "deg", 1.0, "shift estimate: dead band of the slow "
       "mean around the nominal angle (0 = the mean estimate)", **_NONNEG),
    _k("compensator.wave_period", "float", "s", UNSET, "mean estimate: wave period (absent: from "
       "the up-crossings of the sheave heave)", **_POS),
    _k("compensator.waterline_reference", "str", "", "first_angle",
       "theta_ref of the rigorous waterline law", choices=("first_angle", "nominal")),
    _k("compensator.predictor", "str", "", "none", "rate predictor: none (the paper) or ar (the "
       "setpoint's rate ahead by the loop delay, RLS autoregressive model of the law's output)",
       choices=("none", "ar")),
    _k("compensator.prediction_horizon", "float", "s", DERIVED, "how far ahead the predictor predicts "
       "the setpoint's rate", default_note="winch.drive.delay with winch.model drive (else 0), plus "
       "one sample period", low=0.0, high=2.0),
    _k("compensator.predictor_order", "int", "", 10, "predictor: autoregressive regressors "
       "(increments); a sum of N sinusoids needs 2N", low=1, high=64),
    _k("compensator.predictor_spacing", "float", "s", 0.08, "predictor: spacing of the lagged "
       "increments", low=0.0, low_open=True, high=10.0),
    _k("compensator.predictor_memory", "float", "s", 60.0, "predictor: RLS forgetting time constant",
       **_POS),
    _k("compensator.tick_period", "float", "s", 0.1, "staleness timer period", role=NODE, **_POS),
    _k("compensator.pair_timeout", "float", "s", DERIVED, "wall wait for a stamp's velocity/angle",
       role=NODE, default_note="0.05 on wall time, 10 in simulated time", **_POS),
    # --- winch ----------------------------------------------------------------------------------------
    _k("winch.model", "str", "", "dc_motor", "winch backend (ideal: payout = guarded setpoint; "
       "drive: ship-scale velocity-controlled AHC drive, winch.drive.*)",
       choices=("dc_motor", "ideal", "drive")),
    _k("winch.back_emf_constant", "float", "V s/rad", 1.4e-3, "motor back-EMF constant (Table 3)",
       **_POS),
    _k("winch.resistance", "float", "ohm", 5.0, "motor resistance (Table 3)", **_POS),
    _k("winch.inductance", "float", "H", 5.0e-3, "motor inductance (Table 3)", **_POS),
    _k("winch.inertia", "float", "kg m^2", 1.0e-5, "motor and drum inertia (Table 3)", **_POS),
    _k("winch.friction", "float", "N m s/rad", 1.4e-4, "viscous friction (Table 3)", **_NONNEG),
    _k("winch.drum_radius", "float", "m", 0.02, "drum radius", **_POS),
    _k("winch.gear_ratio", "float", "", 1.0, "motor turns per drum turn", **_POS),
    _k("winch.supply_voltage", "float", "V", 12.0, "drive supply voltage", **_POS),
    _k("winch.encoder_counts_per_rev", "int", "counts/rev", 720, "encoder resolution", low=1),
    _k("winch.gain_set", "str", "", "table3", "named PD gain set", choices=("table3", "tuned_0p12s")),
    _k("winch.kp", "float", "duty/count", DERIVED, "PD proportional gain", live_tunable=True,
       default_note="from winch.gain_set (table3: 0.0067; tuned_0p12s: 0.022)", **_NONNEG),
    _k("winch.kd", "float", "duty/(count/s)", DERIVED, "PD derivative gain", live_tunable=True,
       default_note="from winch.gain_set (table3: 0.00049; tuned_0p12s: 0.0011)", **_NONNEG),
    _k("winch.control_rate", "float", "Hz", 1000.0, "control loop rate", **_POS),
    _k("winch.velocity_feedforward", "float_or_bool", "", DERIVED, "setpoint-rate feedforward factor",
       default_note="1 with winch.feedforward velocity or velocity_acceleration, else 0", **_NONNEG),
    _k("winch.feedforward", "str", "", "none", "feed-forward of the setpoint: none (the paper's PD), "
       "velocity (its rate), velocity_acceleration (rate and the acceleration derived from the rates)",
       choices=("none", "velocity", "velocity_acceleration")),
    _k("winch.acceleration_filter", "float", "s", 0.0, "low-pass time constant of the setpoint "
       "acceleration derived from consecutive setpoint rates (0: raw difference)", **_NONNEG),
    _k("winch.tension_feedforward", "bool", "", False, "cancel the measured line tension (/tow/angle "
       "effort, a load cell) with a torque feed-forward"),
    _k("winch.tension_timeout", "float", "s", 0.1, "a tension sample older than this is stale: no "
       "tension feed-forward, WARN", **_POS),
    _k("winch.drive.velocity_loop", "str", "", "second_order", "drive speed loop: second_order (PI) "
       "or first_order (P)", choices=("second_order", "first_order")),
    _k("winch.drive.bandwidth", "float", "Hz", 4.0, "drive speed-loop natural frequency (first "
       "order: corner frequency)", high=100.0, **_POS),
    _k("winch.drive.damping", "float", "", 0.7, "drive speed-loop damping ratio (second order)",
       high=5.0, **_POS),
    _k("winch.drive.delay", "float", "s", 0.01, "transport delay of the drive's commands (fieldbus "
       "and PLC)", high=1.0, **_NONNEG),
    _k("winch.drive.mass", "float", "kg", 9400.0, "motor, gear and drum inertia reflected to the "
       "line, (J_motor G^2 + J_drum) / r^2", **_POS),
    _k("winch.drive.speed_max", "float", "m/s", 2.0, "drive line speed limit", **_POS),
    _k("winch.drive.accel_max", "float", "m/s^2", 5.0, "drive ramp limit of the speed reference", **_POS),
    _k("winch.drive.line_pull_max", "float", "N", 50.0e3, "drive torque limit as line pull", **_POS),
    _k("winch.drive.power_max", "float", "W", 80.0e3, "drive mechanical power limit |F v|", **_POS),
    _k("winch.drive.kp", "float", "1/s", 6.0, "drive model: position gain (speed reference per m "
       "of error)", **_NONNEG),
    _k("winch.drive.kd", "float", "", 0.0, "drive model: gain on the error rate", **_NONNEG),
    _k("winch.derivative_filter", "float", "s", 0.0, "derivative low-pass time constant", **_NONNEG),
    _k("winch.payout_min", "float", "m", DERIVED, "lowest payout of the envelope the compensator "
       "and the winch enforce (< winch.payout_max; the range holds 0)", high=0.0,
       default_note="-min(5, 0.25 cable.length); -5 without cable.length"),
    _k("winch.payout_max", "float", "m", DERIVED, "highest payout of the envelope (the range holds 0)",
       low=0.0, default_note="min(5, 0.25 cable.length); 5 without cable.length"),
    _k("winch.rate_max", "float", "m/s", 5.0, "payout rate limit", **_POS),
    _k("winch.current_max", "float", "A", 2.0, "motor current limit", **_POS),
    _k("winch.setpoint_timeout", "float", "s", 0.5, "hold after this long without a setpoint", **_POS),
    _k("winch.hold_deceleration", "float", "m/s^2", 2.0, "braking deceleration of a hold", **_POS),
    _k("winch.jump_margin", "float", "m", 0.002, "setpoint jump tolerated beyond rate_max * dt",
       **_NONNEG),
    _k("winch.state_rate", "float", "Hz", 100.0, "/winch/state rate on wall time", role=NODE, **_POS),
    # --- cable and body (tow_sim) -------------------------------------------------------------------
    _k("cable.length", "float", "m", REQUIRED, "tow line length", **_POS),
    _k("cable.diameter", "float", "m", REQUIRED, "tow line diameter", **_POS),
    _k("cable.density", "float", "kg/m^3", REQUIRED, "tow line density", **_POS),
    _k("cable.links", "int", "", 20, "lumped-mass links", low=1),
    _k("cable.cd_normal", "float", "", 1.2, "normal drag coefficient (on d l)", **_NONNEG),
    _k("cable.cd_tangential", "float", "", 0.008, "tangential drag coefficient (on pi d l)",
       **_NONNEG),
    _k("cable.added_mass", "float", "", 1.0, "normal added-mass coefficient", **_NONNEG),
    _k("cable.joint_stiffness", "float", "N m/rad", 0.0, "bending joint stiffness", **_NONNEG),
    _k("cable.joint_damping", "float", "N m s/rad", 0.0, "bending joint damping", **_NONNEG),
    _k("cable.drag_model", "str", "", "normal_tangential", "cable drag model",
       choices=("normal_tangential", "per_axis")),
    _k("cable.spare_length", "float", "m", DERIVED, "cable on the drum beyond nominal",
       default_note="cable.length", **_NONNEG),
    _k("body.shape", "str", "", "cylinder", "towed body shape", choices=("cylinder", "sphere")),
    _k("body.mass", "float", "kg", REQUIRED, "towed body mass", **_POS),
    _k("body.diameter", "float", "m", REQUIRED, "towed body diameter", **_POS),
    _k("body.length", "float", "m", REQUIRED, "towed body length",
       default_note="required for a cylinder; body.diameter for a sphere", **_POS),
    _k("body.volume", "float", "m^3", DERIVED, "displaced volume", default_note="from the shape",
       **_NONNEG),
    _k("body.drag_area", "float", "m^2", DERIVED, "frontal drag area (overrides the shape's)",
       default_note="pi d^2 / 4", **_NONNEG),
    _k("body.cd", "float", "", DERIVED, "frontal drag coefficient",
       default_note="0.05 (cylinder), 0.47 (sphere)", **_NONNEG),
    _k("body.added_mass", "float", "", DERIVED, "axial (sphere: isotropic) added-mass coefficient",
       default_note="0.1 (cylinder), 0.5 (sphere)", **_NONNEG),
    _k("body.cd_cross", "float", "", 1.2, "cylinder cross-flow drag coefficient", **_NONNEG),
    _k("body.added_mass_cross", "float", "", 1.0, "cylinder cross-flow added-mass coefficient",
       **_NONNEG),
    _k("body.buffeting.enabled", "bool", "", False, "sphere vortex buffeting"),
    _k("body.buffeting.amplitude_coefficient", "float", "", 0.1, "buffeting force coefficient",
       **_NONNEG),
    _k("body.buffeting.lift_coefficient", "float", "", 0.1, "buffeting force coefficient",
       role=ALIAS, alias_of="body.buffeting.amplitude_coefficient", **_NONNEG),
    _k("body.buffeting.strouhal", "float", "", 0.2, "buffeting Strouhal number", **_POS),
    _k("body.buffeting.lateral_ratio", "float", "", 0.0, "lateral / vertical buffeting", **_NONNEG),
    # --- flow, environment, integrator --------------------------------------------------------------
    _k("flow.speed", "float", "m/s", 0.0, "tow speed through the water", **_NONNEG),
    _k("flow.profile.depth", "list", "m", UNSET, "depths below still water of the speed profile "
       "(absent: uniform flow)"),
    _k("flow.profile.factor", "list", "", UNSET, "speed factor at each flow.profile.depth"),
    _k("flow.turbulence.intensity", "float", "", 0.0, "turbulence std / speed per component",
       **_NONNEG),
    _k("flow.turbulence.time_scale", "float", "s", 1.0, "turbulence integral time scale", **_POS),
    _k("flow.speed_change.time", "float", "s", UNSET, "the relative water speed starts changing "
       "from flow.speed to flow.speed_change.speed (absent: constant speed)", **_NONNEG),
    _k("flow.speed_change.speed", "float", "m/s", REQUIRED, "relative water speed after the change",
       default_note="required with flow.speed_change.time", **_NONNEG),
    _k("flow.speed_change.ramp", "float", "s", 0.0, "duration of the linear speed change (0 = step)",
       **_NONNEG),
    _k("water.density", "float", "kg/m^3", 1025.0, "water density", **_POS),
    _k("sim.gravity", "float", "m/s^2", 9.81, "gravity of the simulator", **_POS),
    _k("sim.seed", "int", "", 0, "turbulence, buffeting and angle-noise seed", low=0),
    _k("sim.dt", "float", "s", 0.005, "largest integrator step", high=0.1, **_POS),
    _k("sim.stability_safety", "float", "", 0.3, "fraction of the stability limit", high=1.0, **_POS),
    # --- tow-line angle sensor ------------------------------------------------------------------------
    _k("sensor.angle.rate", "float", "Hz", 100.0, "angle sensor rate", **_POS),
    _k("sensor.angle.length", "float", "m", DERIVED, "arm of the line follower: the angle of the "
       "chord from the tow point to the point this far along the line", **_POS,
       default_note="the first link (the paper's 20-link model; mesh-dependent)"),
    _k("sensor.angle.noise_deg", "float", "deg", 0.0, "angle noise std", **_NONNEG),
    _k("sensor.angle.bias_deg", "float", "deg", 0.0, "angle bias", low=-90.0, high=90.0),
    _k("sensor.angle.resolution_deg", "float", "deg", 360.0 / 4096.0, "angle quantisation",
       low=0.0, high=90.0),
    # --- tow_sim node: clocking and guards --------------------------------------------------------------
    _k("sim.mesh_check", "bool", "", True, "refuse a mesh too coarse for the line's dynamics "
       "under the ship motion (false: run it, with a warning)"),
    _k("sim.step_period", "float", "s", 0.01, "lockstep step (the /clock tick)", high=1.0, **_POS),
    _k("sim.build_up_time", "float", "s", 0.0, "the ship motion faded in over this at the start "
       "(smoothstep; 0 = off, the motion as given)", **_NONNEG),
    _k("sim.duration", "float", "s", UNSET, "stop after this simulated time (exit 0); 0 = none",
       **_NONNEG),
    _k("lockstep", "bool", "", True, "tow_sim waits for the inputs of each step"),
    _k("real_time", "bool", "", False, "tow_sim paces its steps on wall time"),
    _k("lockstep_timeout", "float", "s", 30.0, "wall seconds before stepping on stale inputs", **_POS),
    _k("lockstep_warn_after", "float", "s", 2.0, "wall seconds held up before a WARN", **_POS),
    _k("recorder_lead", "float", "s", 1.0, "tow_sim steps at most this far (simulated time) ahead "
       "of what a recorder in the graph has written (/recorder/progress); 0 = never waits", **_NONNEG),
    _k("recorder_timeout", "float", "s", 30.0, "wall seconds tow_sim waits for a recorder that "
       "reports no progress before it steps on without it (ERROR)", **_POS),
    _k("sim.max_payout", "float", "m", UNSET, "tow_sim refuses larger payouts (absent: none)", **_POS),
    _k("sim.min_cable_length", "float", "m", 0.0, "tow_sim refuses payouts leaving less cable",
       **_NONNEG),
    _k("sim.cable_marker_period", "float", "s", 0.1, "/tow/cable period (simulated time)",
       live_tunable=True, **_NONNEG),
    _k("sim.diagnostics_period", "float", "s", 1.0, "periodic diagnostics (wall time)",
       live_tunable=True, **_POS),
    _k("sim.blowup_exit_after", "float", "s", 5.0, "exit delay after a blow-up (wall time)",
       role=NODE, **_NONNEG),
    # --- recorder (node only) ----------------------------------------------------------------------------
    _k("output", "str", "", DERIVED, "recording path", role=NODE,
       default_note="recording_<UTC time>"),
    _k("topics", "str_list", "", DERIVED, "topics to record", role=NODE,
       default_note="the topics of docs/design.md section 3"),
    _k("method", "str", "", "", "method label of the recording", role=NODE),
    _k("scenario_name", "str", "", DERIVED, "scenario label of the recording", role=NODE,
       default_note="the scenario parameter"),
    _k("window_s", "float", "s", 60.0, "rolling ellipse window", role=NODE),
    _k("flush_period_s", "float", "s", 1.0, "recording flush period", role=NODE),
    _k("settle_s", "str", "", "", "settling interval the run asked for (s, or empty = the default), "
       "stored as label tow.settle_s so that tow report reproduces the run's figure", role=NODE),
    _k("build_up_s", "str", "", "", "the run's sim.build_up_time (s, or empty = none), stored as "
       "label tow.build_up_s so that tow report settles past the faded-in start", role=NODE),
    # --- every node ----------------------------------------------------------------------------------------
    _k("scenario", "str", "", UNSET, "scenario name or path whose keys the node reads", role=NODE),
    _k("use_sim_time", "bool", "", False, "run on /clock", role=ROS),
    _k("start_type_description_service", "bool", "", True, "ROS type description service", role=ROS),
    _k("qos_overrides.*", "str", "", UNSET, "ROS QoS overrides of a node's publishers/subscriptions",
       role=ROS),
]

#: Every key by name (patterns included, under their pattern).
KEYS: dict[str, KeySpec] = {}
for _spec in _SPECS:
    if _spec.key in KEYS:
        raise ValueError(f"scenario key {_spec.key} listed twice")
    KEYS[_spec.key] = _spec
del _spec

#: The pattern entries.
PATTERNS: tuple[KeySpec, ...] = tuple(s for s in KEYS.values() if s.is_pattern)


def lookup(key: str) -> KeySpec | None:
    """The spec of ``key`` (exact name, else the first matching pattern), or None if unknown."""
    spec = KEYS.get(key)
    if spec is not None:
        return spec
    return next((p for p in PATTERNS if fnmatch.fnmatchcase(key, p.key)), None)


def closest(key: str) -> str | None:
    """The known key most like ``key`` (``difflib``), or None if none is close."""
    names = [k for k, s in KEYS.items() if not s.is_pattern]
    match = difflib.get_close_matches(key, names, n=1)
    return match[0] if match else None
