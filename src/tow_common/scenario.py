"""Scenario files: ROS 2 parameter files shared by live nodes and batch runs.

A scenario is a ROS 2 parameters YAML file::

    /**:                       # keys every node sees
      ros__parameters:
        sheave: {offset: [-5.5, 0.0, 2.5], height_above_waterline: 2.0}
    tow_sim:                   # keys for one node (override /** for that node)
      ros__parameters:
        cable: {links: 20}

Nested mappings are flattened to dotted names (``sheave.offset``) exactly as rclpy does for a
``--params-file``, so :meth:`Scenario.params` returns what a node started with that file sees.
A SCENARIO argument is either a shipped name (a file in ``tow_common/scenarios/``) or a path.

Every key must be one of :mod:`tow_common.scenario_keys` (the one list of the keys the project
reads): :func:`load_scenario` and a node's start-up (:func:`check_node_params`) refuse any other
key, naming the key, the file and the closest known key, so that a misspelled key cannot leave a
run on a default. Cores read their configuration from such a flat mapping through the typed
getters below, which raise :class:`ScenarioError` naming the key and the offending value.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import yaml

from tow_common import scenario_keys
from tow_common.errors import TowError

SHARED_SECTION = "/**"
PARAMS_KEY = "ros__parameters"

Params = Mapping[str, Any]


class ScenarioError(TowError, ValueError):
    """A scenario file or parameter is missing, malformed or non-physical (``source`` the file,
    ``key`` the scenario key)."""

    def __init__(self, message: str, *, key: str | None = None, source: str | None = None):
        super().__init__(message, source=source, key=key)

    def with_source(self, scenario: Scenario, overrides: Params | None) -> ScenarioError:
        """This error naming where its key's value came from, when it names a key but no source:
        the ``-p`` override (:data:`OVERRIDE_SOURCE`) that set it, else the scenario file (which
        holds the value, or is where a defaulted key would go). A refused value then reads
        ``FILE: KEY: what`` as an unknown key does (``tow batch``, ``tow launch``), so a user with
        several scenario files sees which one to edit. Unchanged otherwise."""
        if self.source is not None or self.key is None:
            return self
        given = flatten(overrides) if overrides else {}
        source = OVERRIDE_SOURCE if self.key in given else scenario.source
        return ScenarioError(self.detail, key=self.key, source=source)


def shipped_scenarios() -> list[str]:
    """Names of the scenarios that ship with the package, sorted."""
    folder = resources.files("tow_common") / "scenarios"
    return sorted(p.name[: -len(".yaml")] for p in folder.iterdir() if p.name.endswith(".yaml"))


def resolve_scenario(name_or_path: str | Path) -> Path:
    """Path of a shipped scenario name or of an existing YAML file; clear error otherwise."""
    candidate = Path(name_or_path)
    if candidate.suffix in {".yaml", ".yml"} or candidate.exists():
        if not candidate.is_file():
            raise ScenarioError(f"scenario file {candidate} does not exist")
        return candidate
    shipped = resources.files("tow_common") / "scenarios" / f"{name_or_path}.yaml"
    if not shipped.is_file():
        names = ", ".join(shipped_scenarios())
        raise ScenarioError(f"unknown scenario {name_or_path!r}; shipped scenarios: {names}")
    return Path(str(shipped))


def flatten(tree: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Flatten nested mappings to dotted keys, as rclpy does for parameter files."""
    flat: dict[str, Any] = {}
    for key, value in tree.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            flat.update(flatten(value, prefix=f"{name}."))
        else:
            flat[name] = value
    return flat


@dataclass(frozen=True)
class Scenario:
    """A loaded scenario: the shared keys and each node's own section, flattened."""

    name: str
    source: str
    shared: dict[str, Any] = field(default_factory=dict)
    nodes: dict[str, dict[str, Any]] = field(default_factory=dict)

    def params(self, node_name: str | None = None) -> dict[str, Any]:
        """Flat parameters one node sees: the ``/**`` keys overridden by its own section."""
        merged = dict(self.shared)
        if node_name is not None:
            merged.update(self.nodes.get(node_name, {}))
        return merged

    def all_params(self) -> dict[str, Any]:
        """Every key of the file merged (node sections over shared) for in-process batch runs."""
        merged = dict(self.shared)
        for section in self.nodes.values():
            merged.update(section)
        return merged

    def with_overrides(self, overrides: Params) -> Scenario:
        """A copy whose shared keys are updated by ``overrides`` (flat dotted keys)."""
        shared = dict(self.shared)
        shared.update(overrides)
        nodes = {n: {k: v for k, v in s.items() if k not in overrides} for n, s in self.nodes.items()}
        return Scenario(self.name, self.source, shared, nodes)


def parse_scenario(text: str, *, name: str = "<string>", source: str = "<string>") -> Scenario:
    """Parse the text of a ROS 2 parameters file into a :class:`Scenario`."""
    try:
        tree = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        what = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise ScenarioError(f"not valid YAML{where}: {what}", source=source) from exc
    if tree is None:
        tree = {}
    if not isinstance(tree, Mapping):
        raise ScenarioError("top level must map node names to {ros__parameters: ...}", source=source)
    shared: dict[str, Any] = {}
    nodes: dict[str, dict[str, Any]] = {}
    for node_name, section in tree.items():
        if not isinstance(section, Mapping) or PARAMS_KEY not in section:
            raise ScenarioError(
                f"section {node_name!r} must contain '{PARAMS_KEY}'", source=source
            )
        body = section[PARAMS_KEY] or {}
        if not isinstance(body, Mapping):
            raise ScenarioError(f"{node_name}.{PARAMS_KEY} must be a mapping", source=source)
        flat = flatten(body)
        if str(node_name) in (SHARED_SECTION, "/*"):
            shared.update(flat)
        else:
            nodes[str(node_name).lstrip("/")] = flat
    return Scenario(name=name, source=source, shared=shared, nodes=nodes)


def load_scenario(name_or_path: str | Path, overrides: Params | None = None) -> Scenario:
    """Load a shipped scenario by name, or a ROS 2 parameters file by path; every key of every
    section must be a known key (:func:`check_keys`). ``overrides`` (flat dotted keys, e.g. from
    :func:`parse_overrides`) pass the same check (source ``-p``) and then replace the file's value
    of each key in every section (:meth:`Scenario.with_overrides`)."""
    path = resolve_scenario(name_or_path)
    name = path.stem if Path(name_or_path).suffix else str(name_or_path)
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"not a text YAML file (byte {exc.start} is not UTF-8)",
                            source=str(path)) from exc
    except OSError as exc:
        raise ScenarioError(f"cannot read: {exc.strerror or exc}", source=str(path)) from exc
    scenario = parse_scenario(text, name=name, source=str(path))
    check_keys([*scenario.shared, *(k for section in scenario.nodes.values() for k in section)],
               source=scenario.source)
    if overrides:
        flat = flatten(overrides)
        check_keys(flat, source=OVERRIDE_SOURCE)
        scenario = scenario.with_overrides(flat)
    return scenario


#: How an error names a ``-p KEY:=VALUE`` override (in place of a file).
OVERRIDE_SOURCE = "-p"


def parse_overrides(items: Iterable[str]) -> dict[str, Any]:
    """``KEY:=VALUE`` items (ROS ``-p`` syntax, the value typed as YAML: ``2`` int, ``0.5`` float,
    ``true`` bool, ``[0, 0, 1]`` list, else a string) -> flat dotted keys, later items winning. A
    mapping value is flattened (``winch:={kp: 0.01}`` is ``winch.kp``). Every key must be a known
    scenario key, checked like a file's (:func:`check_keys`: the closest known key is named)."""
    flat: dict[str, Any] = {}
    for item in items:
        key, sep, text = str(item).partition(":=")
        key = key.strip()
        if not sep or not key:
            raise ScenarioError(f"expected KEY:=VALUE, got {item!r}", source=OVERRIDE_SOURCE)
        try:
            value = yaml.safe_load(text)
        except yaml.YAMLError as exc:
            what = getattr(exc, "problem", None) or str(exc).splitlines()[0]
            raise ScenarioError(f"value {text!r} is not valid YAML: {what}", key=key,
                                source=OVERRIDE_SOURCE) from exc
        if value is None:
            raise ScenarioError("empty value", key=key, source=OVERRIDE_SOURCE)
        flat.update(flatten({key: value}))
    check_keys(flat, source=OVERRIDE_SOURCE)
    return flat


# --- known keys ------------------------------------------------------------------------------------


def check_keys(keys: Iterable[str], *, source: str | None = None) -> None:
    """Raise :class:`ScenarioError` for the first key that :mod:`tow_common.scenario_keys` does
    not know: ``source: key: unknown scenario key; did you mean CLOSEST?`` (others after it are
    listed at the end of the same line)."""
    unknown = list(dict.fromkeys(k for k in keys if scenario_keys.lookup(str(k)) is None))
    if not unknown:
        return
    key = str(unknown[0])
    close = scenario_keys.closest(key)
    message = "unknown scenario key; " + (f"did you mean {close}?" if close else "no similar key")
    if len(unknown) > 1:
        message += f" (also unknown: {', '.join(map(str, unknown[1:]))})"
    raise ScenarioError(message, key=key, source=source)


def params_files(argv: Sequence[str]) -> list[str]:
    """The files given by ``--params-file FILE`` in a command line's ROS arguments."""
    return [argv[i + 1] for i, arg in enumerate(argv[:-1]) if arg == "--params-file"]


def check_node_params(keys: Iterable[str], node_name: str, argv: Sequence[str] = ()) -> None:
    """Refuse unknown keys among the parameters a node was started with (``--params-file``,
    ``-p``); the error names the ``--params-file`` of ``argv`` that holds the key for this node,
    else ``--ros-args`` (a ``-p key:=value``)."""
    try:
        check_keys(keys)
    except ScenarioError as exc:
        source = "--ros-args"
        for path in params_files(argv):
            try:
                text = Path(path).read_text(encoding="utf-8")
                if exc.key in parse_scenario(text).params(node_name):
                    source = path
                    break
            except (OSError, ScenarioError):
                continue
        raise ScenarioError(exc.detail, key=exc.key, source=source) from None


# --- typed getters used by the cores' ``from_params`` -------------------------------------------


def get_float(
    p: Params,
    key: str,
    default: float | None = None,
    *,
    positive: bool = False,
    non_negative: bool = False,
    low: float | None = None,
    high: float | None = None,
) -> float:
    """A finite float parameter, checked against the given bounds; raises ScenarioError."""
    if key not in p:
        if default is None:
            raise ScenarioError("required parameter is missing", key=key)
        return float(default)
    raw = p[key]
    if isinstance(raw, bool):
        raise ScenarioError(f"expected a number, got {raw!r}", key=key)
    try:
        value = float(raw)
    except (TypeError, ValueError) as exc:
        raise ScenarioError(f"expected a number, got {raw!r}", key=key) from exc
    if not math.isfinite(value):
        raise ScenarioError(f"must be finite, got {value}", key=key)
    if positive and value <= 0.0:
        raise ScenarioError(f"must be positive, got {value}", key=key)
    if non_negative and value < 0.0:
        raise ScenarioError(f"must not be negative, got {value}", key=key)
    if low is not None and value < low:
        raise ScenarioError(f"must be >= {low}, got {value}", key=key)
    if high is not None and value > high:
        raise ScenarioError(f"must be <= {high}, got {value}", key=key)
    return value


def get_int(p: Params, key: str, default: int | None = None, *, low: int | None = None) -> int:
    """An integer parameter (a float with an integral value is accepted)."""
    if key not in p:
        if default is None:
            raise ScenarioError("required parameter is missing", key=key)
        return int(default)
    raw = p[key]
    if isinstance(raw, bool) or not isinstance(raw, (int, float)) or float(raw) != int(raw):
        raise ScenarioError(f"expected an integer, got {raw!r}", key=key)
    value = int(raw)
    if low is not None and value < low:
        raise ScenarioError(f"must be >= {low}, got {value}", key=key)
    return value


def get_bool(p: Params, key: str, default: bool) -> bool:
    """A boolean parameter."""
    if key not in p:
        return default
    raw = p[key]
    if not isinstance(raw, bool):
        raise ScenarioError(f"expected true or false, got {raw!r}", key=key)
    return raw


def get_str(p: Params, key: str, default: str | None = None, *, choices: Iterable[str] = ()) -> str:
    """A string parameter, optionally one of ``choices``."""
    if key not in p:
        if default is None:
            raise ScenarioError("required parameter is missing", key=key)
        return default
    raw = p[key]
    if not isinstance(raw, str):
        raise ScenarioError(f"expected a string, got {raw!r}", key=key)
    allowed = tuple(choices)
    if allowed and raw not in allowed:
        raise ScenarioError(f"must be one of {', '.join(allowed)}; got {raw!r}", key=key)
    return raw


def get_vector(
    p: Params, key: str, default: Iterable[float] | None = None, *, size: int | None = 3
) -> tuple[float, ...]:
    """A list of finite floats: exactly ``size`` of them, or any non-empty list if ``size`` is None."""
    if key not in p:
        if default is None:
            raise ScenarioError("required parameter is missing", key=key)
        return tuple(float(v) for v in default)
    raw = p[key]
    if size is None:
        if not isinstance(raw, (list, tuple)) or not raw:
            raise ScenarioError(f"expected a non-empty list of numbers, got {raw!r}", key=key)
    elif not isinstance(raw, (list, tuple)) or len(raw) != size:
        raise ScenarioError(f"expected a list of {size} numbers, got {raw!r}", key=key)
    try:
        values = tuple(float(v) for v in raw)
    except (TypeError, ValueError) as exc:
        raise ScenarioError(f"expected numbers, got {raw!r}", key=key) from exc
    if not all(math.isfinite(v) for v in values):
        raise ScenarioError(f"must be finite, got {raw!r}", key=key)
    return values
