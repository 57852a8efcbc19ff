"""The scenario keys of a node as ROS parameters: declared with descriptors, checked when set.

Every node's configuration is visible through the standard parameter services
(``/<node>/list_parameters``, ``get_parameters``, ``describe_parameters``, ``set_parameters``;
``ros2 param list /winch_driver`` where the ROS CLI is installed), whether it came from
``-p scenario:=NAME`` (how ``tow launch`` starts every node), ``--params-file`` or ``-p key:=value``.

At start-up (:func:`declare_parameters`, or :func:`ensure_declared` from
``node_runtime.run_node`` for the nodes that declare nothing themselves) a node declares:

- every scenario key it *uses*: the keys its cores and wrapper looked up in the mapping that
  ``node_runtime.node_params`` returned (a :class:`TrackedParams`), with the given value, else the
  schema default, else the value in effect that the node passes (``effective``), else unset;
- every key it was *given* (scenario section, params file, ``-p``), also the ones it does not read
  (described as such), so a scenario's keys look the same however they arrived;
- ``scenario`` and ``use_sim_time`` (both read once at start-up: read-only).

Each descriptor comes from :mod:`tow_common.scenario_keys` (one source of truth): description
with the unit and the default, ``additional_constraints`` with the type and bounds in words,
``FloatingPointRange``/``IntegerRange`` where the schema has bounds (a bound that is open, such
as "> 0", is shown closed in the range and enforced by the validation below), and
``read_only=True`` for every key that is not live-tunable in this node. The parameters are
dynamically typed (a float key also takes ``2``, as a scenario file does), so that the type check
is the project's own and its refusal names key and value.

Live-tunable keys (:data:`LIVE_KEYS`, per node): a ``set_parameters`` of one is checked by the
same code as start-up: the node's ``retune`` builds the core's configuration from the node's
parameters with the new value (``WinchConfig.from_params``, ``CompensatorConfig.from_params``,
i.e. the typed getters of :mod:`tow_common.scenario`). A refusal is ``successful=False`` with the
reason ``KEY:=VALUE refused: ...``; an accepted change is applied by the node (``retune``
returns the action), logged, and reported on ``/diagnostics`` as status ``<node>: parameters``
(OK, ``key``, ``value``, ``previous``; repeated with the node's periodic diagnostics). A read-only
key is refused by rclpy before any of that (``Trying to set a read-only parameter: KEY.``), and so
is a value outside the descriptor's range (``Parameter KEY out of range ... value: V``); a name the
node did not declare is refused naming the closest scenario key. All of this runs at start-up and
in the set-parameters callback only, never on a message path.
"""

from __future__ import annotations

import array
import sys
import weakref
from collections.abc import Callable, Iterable, Mapping
from typing import Any

from tow_common.middleware import apply_host_only

apply_host_only()

from rcl_interfaces.msg import (  # noqa: E402  (rclpy after apply_host_only)
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
    SetParametersResult,
)
from rclpy.exceptions import InvalidParameterValueException  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402

from tow_common import scenario_keys  # noqa: E402
from tow_common.health import Health, Level  # noqa: E402
from tow_common.scenario import ScenarioError  # noqa: E402
from tow_common.scenario_keys import KeySpec  # noqa: E402

#: The keys a ``set_parameters`` may change while the node runs, per node kind, and what applying
#: them does. Every other key is read-only. (``scenario_keys`` also flags ``sim.cable_marker_period``
#: and ``sim.diagnostics_period`` as safe to change; tow_sim does not re-read them yet, so they are
#: read-only there.)
LIVE_KEYS: dict[str, dict[str, str]] = {
    "winch_driver": {
        "winch.kp": "the PD loop uses the new proportional gain from its next control tick",
        "winch.kd": "the PD loop uses the new derivative gain from its next control tick",
    },
    "compensator": {
        "compensator.nominal_tow_angle_deg":
            "theta0 of the simplified laws (and theta_ref of rigorous_waterline with "
            "compensator.waterline_reference nominal) from the next sample; the setpoint ramps from "
            "the last payout to the new law's over compensator.hold_ramp_time, as after a hold",
    },
}

#: Name of the ``/diagnostics`` status that reports applied parameter changes.
STATUS_NAME = "parameters"
#: ROS parameters that rclpy itself declares (and, but for use_sim_time, describes).
ROS_OWN = ("use_sim_time", "start_type_description_service")

_FLOAT_MAX = sys.float_info.max
_INT_MIN, _INT_MAX = -(2**63), 2**63 - 1

#: A retune: the node's parameters with the new values -> the action that applies them; raises
#: ScenarioError (naming key and value) if the values are refused.
Retune = Callable[[Mapping[str, Any]], Callable[[], None]]


class TrackedParams(dict):
    """A node's flat configuration (``node_runtime.node_params``) that remembers every key looked
    up (``in``, ``[]``, ``get``): the keys the node uses, declared as its parameters."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.used: set[str] = set()

    def __contains__(self, key: object) -> bool:
        self.used.add(str(key))
        return super().__contains__(key)

    def __getitem__(self, key: str) -> Any:
        self.used.add(key)
        return super().__getitem__(key)

    def get(self, key: str, default: Any = None) -> Any:
        self.used.add(key)
        return super().get(key, default)


#: Each node's tracked configuration (registered by ``node_params``) and its declarations.
_TRACKED: weakref.WeakKeyDictionary[Node, TrackedParams] = weakref.WeakKeyDictionary()
_DECLARED: weakref.WeakKeyDictionary[Node, NodeParameters] = weakref.WeakKeyDictionary()


def track(node: Node, params: TrackedParams) -> None:
    """Remember ``params`` as ``node``'s configuration (for :func:`ensure_declared`)."""
    _TRACKED[node] = params


# --- descriptors ----------------------------------------------------------------------------------


def _bound(value: float) -> str:
    return f"{value:g}"


def constraints(spec: KeySpec) -> str:
    """The type and bounds of a key in words (``float, > 0, <= 90``; ``one of: a, b``)."""
    words = {"vector": "3 floats", "list": "list of floats", "str_list": "strings (or 'a,b')",
             "float_or_vector": "float or 3 floats", "float_or_auto": "float or 'auto'",
             "float_or_bool": "float (true = 1, false = 0)"}
    parts = [words.get(spec.type, spec.type)]
    if spec.low is not None:
        parts.append(f"{'>' if spec.low_open else '>='} {_bound(spec.low)}")
    if spec.high is not None:
        parts.append(f"<= {_bound(spec.high)}")
    if spec.choices:
        parts.append("one of: " + ", ".join(spec.choices))
    return ", ".join(parts)


def _default_text(spec: KeySpec) -> str:
    if spec.default is scenario_keys.REQUIRED:
        text = "required"
    elif spec.default is scenario_keys.UNSET:
        text = "unset (off)"
    elif spec.default is scenario_keys.DERIVED:
        text = "derived"
    else:
        text = repr(spec.default)
    return f"{text} ({spec.default_note})" if spec.default_note else text


def descriptor(spec: KeySpec, *, live: str | None = None, used: bool | None = True,
               with_range: bool = True) -> ParameterDescriptor:
    """The ParameterDescriptor of a scenario key: description with unit and default, the type and
    bounds in ``additional_constraints`` and as a range, ``read_only`` unless ``live`` (what a live
    change does). ``used`` False: the node was given the key but does not read it (None: unknown)."""
    unit = f" [{spec.unit}]" if spec.unit else ""
    text = f"{spec.description}{unit}; default: {_default_text(spec)}"
    if spec.alias_of:
        text += f"; alias of {spec.alias_of}"
    if used is False:
        text += "; given, but this node does not read it"
    text += f"; live-tunable: {live}" if live else "; read-only: read once at start-up"
    desc = ParameterDescriptor(description=text, additional_constraints=constraints(spec),
                               read_only=live is None, dynamic_typing=True)
    if with_range and (spec.low is not None or spec.high is not None):
        if spec.type == "int":
            desc.integer_range = [IntegerRange(
                from_value=_INT_MIN if spec.low is None else int(spec.low),
                to_value=_INT_MAX if spec.high is None else int(spec.high), step=1)]
        elif spec.type in ("float", "float_or_auto", "float_or_bool", "float_or_vector"):
            desc.floating_point_range = [FloatingPointRange(
                from_value=-_FLOAT_MAX if spec.low is None else float(spec.low),
                to_value=_FLOAT_MAX if spec.high is None else float(spec.high), step=0.0)]
    return desc


def _number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def ros_value(spec: KeySpec | None, value: Any) -> Any:
    """``value`` as a ROS parameter value of the key's type: a float key's ``2`` as ``2.0``, an int
    key's ``20.0`` as ``20``, a vector as floats; what ROS cannot hold as the text of it; None = unset."""
    if value is None:
        return None
    kind = spec.type if spec is not None else ""
    if isinstance(value, tuple):
        value = list(value)
    if kind in ("float", "float_or_auto", "float_or_bool", "float_or_vector") and _number(value):
        value = float(value)
    elif kind == "int" and isinstance(value, float) and value.is_integer():
        value = int(value)
    elif isinstance(value, list) and value and all(_number(v) for v in value):
        value = [float(v) for v in value]
    try:
        Parameter.Type.from_parameter_value(value)
    except TypeError:
        return str(value)
    return value


# --- declaration and the set-parameters callback -----------------------------------------------


class NodeParameters:
    """A node's declared scenario keys and its set-parameters validation (module docstring)."""

    def __init__(self, node: Node, params: Mapping[str, Any], *, live: Mapping[str, str] | None = None,
                 retune: Retune | None = None, effective: Mapping[str, Any] | None = None,
                 report: Callable[[list[Health]], None] | None = None) -> None:
        self.node = node
        self.live = dict(live or {})
        self.retune = retune
        self.report = report
        tracked = getattr(params, "used", None)
        used = None if tracked is None else set(tracked)  # (before this class looks keys up)
        params = dict(params)  # a plain copy: the look-ups below are not the node's
        self.values: dict[str, Any] = dict(params)  # the node's configuration, live changes applied
        self.changes: list[Health] = []  # the last applied change per key, for /diagnostics
        self._pending: list[tuple[Callable[[], None], list[tuple[str, Any, Any]]]] = []
        # what the node was started with (params file, -p; scenario:= itself), merged or not
        given = {name: p.value for name, p in node.get_parameters_by_prefix("").items()}
        known = {k for k in (used or ()) if scenario_keys.lookup(k) is not None}
        names = sorted((known | set(params) | set(given)) - set(ROS_OWN))
        self.declared: set[str] = set()
        for name in names:
            spec = scenario_keys.lookup(name)
            if spec is None or spec.role == scenario_keys.ROS:
                continue  # qos_overrides.*: rclpy declares and describes them
            if name in params:
                value = params[name]
            elif name in given:
                value = given[name]
            elif effective and name in effective:
                value = effective[name]
            elif isinstance(spec.default, scenario_keys._Marker):
                value = None
            else:
                value = spec.default
            is_used = None if used is None else (name in used or name == "scenario")
            self._declare(name, spec, ros_value(spec, value), is_used)
        self._describe_use_sim_time()
        node.add_on_set_parameters_callback(self._on_set)
        node.add_post_set_parameters_callback(self._on_post_set)
        _DECLARED[node] = self

    def _declare(self, name: str, spec: KeySpec, value: Any, used: bool | None) -> None:
        node = self.node
        if node.has_parameter(name):  # declared by rclpy from --params-file/-p, no descriptor
            node.undeclare_parameter(name)
        live = self.live.get(name)
        try:
            node.declare_parameter(name, value, descriptor(spec, live=live, used=used),
                                   ignore_override=True)
        except InvalidParameterValueException:  # outside the schema's range: a key not read here
            node.declare_parameter(name, value, descriptor(spec, live=live, used=used, with_range=False),
                                   ignore_override=True)
        self.declared.add(name)

    def _describe_use_sim_time(self) -> None:
        """use_sim_time is read once at start-up (QoS, clocks): read-only, described."""
        node = self.node
        if not node.has_parameter("use_sim_time") or node.describe_parameter("use_sim_time").read_only:
            return
        spec = scenario_keys.KEYS["use_sim_time"]
        node.set_descriptor("use_sim_time", ParameterDescriptor(
            description=f"{spec.description}; read-only: read once at start-up",
            additional_constraints="bool", read_only=True, type=ParameterType.PARAMETER_BOOL))

    def _on_set(self, parameters: list[Parameter]) -> SetParametersResult:
        """Validate a set of parameters like start-up; remember the action for after the store."""
        self._pending = []
        changes: list[tuple[str, Any, Any]] = []
        candidate = dict(self.values)
        for param in parameters:
            name, value = param.name, param.value
            if isinstance(value, array.array):  # rclpy's numeric arrays: a list, as in a scenario
                value = value.tolist()
            if name in ROS_OWN or name.startswith("qos_overrides."):
                continue  # rclpy's own (read-only by their descriptors)
            if name not in self.declared:
                close = scenario_keys.closest(name)
                if scenario_keys.lookup(name) is not None:
                    why = "a scenario key this node does not read"
                else:
                    why = "unknown scenario key; " + (f"did you mean {close}?" if close else "no similar key")
                return SetParametersResult(
                    successful=False, reason=f"{name}:={value!r} refused: not a parameter of "
                                             f"{self.node.get_name()} ({why})")
            if name not in self.live:  # (rclpy refuses read-only keys before this callback)
                return SetParametersResult(successful=False,
                                           reason=f"{name}:={value!r} refused: read-only")
            if value is None:
                return SetParametersResult(successful=False,
                                           reason=f"{name}:=<unset> refused: a value is required")
            changes.append((name, value, self.values.get(name, self._current(name))))
            candidate[name] = value
        if not changes:
            return SetParametersResult(successful=True)
        if self.retune is None:
            return SetParametersResult(successful=False, reason="this node applies no live change")
        try:
            action = self.retune(candidate)
        except ScenarioError as exc:
            key = exc.key or changes[0][0]
            value = candidate.get(key, changes[0][1])
            return SetParametersResult(successful=False, reason=f"{key}:={value!r} refused: {exc.detail}")
        self._pending = [(action, changes)]
        return SetParametersResult(successful=True)

    def _current(self, name: str) -> Any:
        return self.node.get_parameter(name).value if self.node.has_parameter(name) else None

    def _on_post_set(self, parameters: list[Parameter]) -> None:
        """Apply the validated change (rclpy has stored it) and report it on /diagnostics."""
        pending, self._pending = self._pending, []
        for action, changes in pending:
            action()
            for name, value, previous in changes:
                self.values[name] = value
                health = Health(STATUS_NAME, Level.OK,
                                f"{name} set to {value!r} (was {previous!r}) at run time",
                                {"key": name, "value": str(value), "previous": str(previous)})
                self.changes = [h for h in self.changes if h.values.get("key") != name] + [health]
                self.node.get_logger().info(health.message)
                if self.report is not None:
                    self.report([health])

    def statuses(self) -> list[Health]:
        """The last applied change of each key (for the node's periodic diagnostics)."""
        return list(self.changes)


def declare_parameters(node: Node, params: Mapping[str, Any], *, live: Mapping[str, str] | None = None,
                       retune: Retune | None = None, effective: Mapping[str, Any] | None = None,
                       report: Callable[[list[Health]], None] | None = None) -> NodeParameters:
    """Declare ``node``'s scenario keys (``params`` from ``node_runtime.node_params``) with their
    descriptors; ``live`` (from :data:`LIVE_KEYS`) are the keys a ``set_parameters`` may change,
    checked and applied by ``retune``; ``effective`` the values in effect of used keys that were
    not given (a derived default); ``report`` publishes a change's status on ``/diagnostics``."""
    return NodeParameters(node, params, live=live, retune=retune, effective=effective, report=report)


def ensure_declared(node: Node) -> None:
    """Declare the parameters of a node that did not declare them itself (all read-only): its
    tracked configuration, else the parameters it was given."""
    if node in _DECLARED:
        return
    NodeParameters(node, _TRACKED.get(node, {}))


def declared_names(node: Node) -> Iterable[str]:
    """The scenario keys ``node`` declared (empty if it declared none)."""
    decl = _DECLARED.get(node)
    return sorted(decl.declared) if decl is not None else ()
