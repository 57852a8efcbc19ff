"""The scenario-key schema (tow_common.scenario_keys): unknown keys are refused everywhere, and the
schema cannot drift from the code that reads the keys.

The completeness checks run every core's ``from_params`` (as ``tow batch`` builds them, see
``tow_bringup.batch.simulate``) on every shipped scenario with a mapping that records each key the
core asks for, and scan the sources for the keys the node wrappers read.
"""

from __future__ import annotations

import dataclasses
import math
import os
import re
import subprocess
import sys
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from tow_common import scenario_keys
from tow_common.methods import METHODS, node_for
from tow_common.scenario import (
    Scenario,
    ScenarioError,
    check_keys,
    check_node_params,
    load_scenario,
    resolve_scenario,
    shipped_scenarios,
)
from tow_common.scenario_keys import ALIAS, CORE, DERIVED, KEYS, NODE, PLANNED, REQUIRED, ROS, UNSET

ROOT = Path(__file__).resolve().parents[2]
SRC = ROOT / "src"
TOW = Path(sys.executable).parent / "tow"


# --- (a) the shipped scenarios ----------------------------------------------------------------------


@pytest.mark.parametrize("name", shipped_scenarios())
def test_shipped_scenario_keys_are_all_known(name: str) -> None:
    scenario = load_scenario(name)  # raises on an unknown key
    keys = [*scenario.shared, *(k for s in scenario.nodes.values() for k in s)]
    assert keys
    assert [k for k in keys if scenario_keys.lookup(k) is None] == []


# --- (b) load_scenario --------------------------------------------------------------------------------


def _misspelled(tmp_path: Path, extra: dict[str, Any], section: str = "/**") -> Path:
    """flume_46cm with ``extra`` (nested) added to ``section``."""
    tree = yaml.safe_load(resolve_scenario("flume_46cm").read_text(encoding="utf-8"))
    tree.setdefault(section, {"ros__parameters": {}})["ros__parameters"].update(extra)
    path = tmp_path / "flume_46cm.yaml"
    path.write_text(yaml.safe_dump(tree), encoding="utf-8")
    return path


def test_load_scenario_refuses_a_misspelled_key_naming_key_file_and_suggestion(tmp_path: Path) -> None:
    path = _misspelled(tmp_path, {"winch": {"payout_maxx": 0.3}})
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    exc = info.value
    assert exc.key == "winch.payout_maxx"
    assert exc.source == str(path)
    assert str(exc) == (f"{path}: winch.payout_maxx: unknown scenario key; "
                        "did you mean winch.payout_max?")


def test_load_scenario_refuses_an_unknown_key_in_a_node_section(tmp_path: Path) -> None:
    path = _misspelled(tmp_path, {"cable": {"lenght": 2.0}}, section="tow_sim")
    with pytest.raises(ScenarioError,
                       match=r"cable\.lenght: unknown scenario key; did you mean cable\.length\?"):
        load_scenario(path)


def test_an_unknown_key_without_a_similar_one_says_so(tmp_path: Path) -> None:
    path = _misspelled(tmp_path, {"zzqx_unrelated": 1, "winch": {"payout_maxx": 0.3}})
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert info.value.key in {"zzqx_unrelated", "winch.payout_maxx"}
    message = str(info.value)
    assert "also unknown:" in message and "zzqx_unrelated" in message and "winch.payout_maxx" in message
    with pytest.raises(ScenarioError, match=r"zzqx_unrelated: unknown scenario key; no similar key$"):
        check_keys(["zzqx_unrelated"], source="x.yaml")


def test_ros_internal_parameters_and_the_alias_are_accepted(tmp_path: Path) -> None:
    path = _misspelled(tmp_path, {
        "use_sim_time": True,
        "start_type_description_service": False,
        "qos_overrides": {"/ship/imu": {"subscription": {"reliability": "best_effort", "depth": 10}}},
        "body": {"buffeting": {"lift_coefficient": 0.2}},
    })
    load_scenario(path)


def test_node_parameters_name_the_params_file_holding_the_key(tmp_path: Path) -> None:
    path = _misspelled(tmp_path, {"winch": {"payout_maxx": 0.3}})
    argv = ["tow", "node", "winch_driver", "--ros-args", "--params-file", str(path)]
    with pytest.raises(ScenarioError) as info:
        check_node_params({"winch.payout_maxx": 0.3, "use_sim_time": False}, "winch_driver", argv)
    assert info.value.source == str(path)
    with pytest.raises(ScenarioError) as info:
        check_node_params({"winch.payout_maxx": 0.3}, "winch_driver", ["tow", "--ros-args"])
    assert str(info.value) == ("--ros-args: winch.payout_maxx: unknown scenario key; "
                               "did you mean winch.payout_max?")


# --- (c) tow batch and tow launch --------------------------------------------------------------------


def _one_error_line(stderr: str, prefix: str, path: Path) -> None:
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert "Traceback" not in stderr, stderr
    assert lines == [f"{prefix}{path}: winch.payout_maxx: unknown scenario key; "
                     "did you mean winch.payout_max?"], stderr


def test_tow_batch_refuses_an_unknown_key(tmp_path: Path) -> None:
    path = _misspelled(tmp_path, {"winch": {"payout_maxx": 0.3}})
    out = subprocess.run([str(TOW), "batch", str(path), "--duration", "1"], capture_output=True,
                         text=True, timeout=120, cwd=tmp_path)
    assert out.returncode == 2, out
    assert out.stdout == ""
    _one_error_line(out.stderr, "tow batch: ", path)


def test_tow_launch_refuses_an_unknown_key_before_starting_a_node(tmp_path: Path) -> None:
    path = _misspelled(tmp_path, {"winch": {"payout_maxx": 0.3}})
    record = tmp_path / "rec"
    out = subprocess.run([str(TOW), "launch", str(path), "--duration", "1", "--record", str(record)],
                         capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert out.returncode != 0, out
    _one_error_line(out.stderr, "tow launch: ", path)
    # no node was started: no node logs, no recording, no default log folder
    assert sorted(p.name for p in tmp_path.iterdir()) == ["flume_46cm.yaml"]


# --- (d) a node ------------------------------------------------------------------------------------------


@pytest.mark.ros
def test_a_node_exits_with_one_line_on_an_unknown_key(ros_domain: int) -> None:
    out = subprocess.run(
        [str(TOW), "node", "winch_driver", "--ros-args", "-p", "scenario:=preliminary",
         "-p", "winch.payout_maxx:=0.3"],
        capture_output=True, text=True, timeout=60, env=dict(os.environ),
    )
    assert out.returncode == 2, out
    assert "Traceback" not in out.stderr + out.stdout, out
    lines = [line for line in out.stderr.splitlines() if line.strip()]
    assert lines == ["tow: --ros-args: winch.payout_maxx: unknown scenario key; "
                     "did you mean winch.payout_max?"], out.stderr


@pytest.mark.ros
def test_a_node_names_the_file_of_an_unknown_key(ros_domain: int, tmp_path: Path) -> None:
    path = _misspelled(tmp_path, {"compensator": {"stale_timout": 0.2}})
    out = subprocess.run(
        [str(TOW), "node", "simplified_sheave", "--ros-args", "-p", f"scenario:={path}"],
        capture_output=True, text=True, timeout=60, env=dict(os.environ),
    )
    assert out.returncode == 2, out
    assert "Traceback" not in out.stderr + out.stdout, out
    assert out.stderr.strip() == (f"tow: {path}: compensator.stale_timout: unknown scenario key; "
                                  "did you mean compensator.stale_timeout?")


# --- (e) completeness: the keys the code reads are the schema ----------------------------------------


class RecordingParams(dict):
    """A params mapping that records every key asked for (``[]``, ``get``, ``in``); iterating it
    is refused, since a core reading keys that way would escape the record."""

    def __init__(self, data: dict[str, Any], log: set[str]) -> None:
        super().__init__(data)
        self.log = log

    def __getitem__(self, key: str) -> Any:
        self.log.add(key)
        return super().__getitem__(key)

    def get(self, key: str, default: Any = None) -> Any:
        self.log.add(key)
        return super().get(key, default)

    def __contains__(self, key: object) -> bool:
        self.log.add(str(key))
        return super().__contains__(key)

    def _refuse(self, *args: Any, **kwargs: Any) -> Any:
        raise AssertionError("a core iterates its params: it must ask for each key by name")

    __iter__ = keys = items = values = copy = _refuse  # type: ignore[assignment]


def _with(p: dict[str, Any], key: str, value: Any) -> dict[str, Any]:
    """``p`` with one key set (still recording into the same log if ``p`` records)."""
    data = dict(dict.items(p))
    data[key] = value
    return RecordingParams(data, p.log) if isinstance(p, RecordingParams) else data


Builder = Callable[[dict[str, Any]], Any]


def _builders(scenario: Scenario) -> Iterator[tuple[str, str, Builder]]:
    """(label, node whose params it reads, builder) for every core of the graph, as tow batch
    builds them (and ship_motion's IMU model); the ship motion once per generator type."""
    from tow_compensation.compensator import Compensator
    from tow_compensation.imu_to_sheave import ImuToSheave
    from tow_compensation.winch import Winch
    from tow_sim.angle_sensor import AngleSensor
    from tow_sim.imu_model import ImuModel
    from tow_sim.lockstep import SimNodeConfig
    from tow_sim.recorded_motion import RecordedMotion
    from tow_sim.ship_motion import ShipMotion
    from tow_sim.tow_model import TowModel

    yield "SimNodeConfig", "tow_sim", SimNodeConfig.from_params
    yield "TowModel", "tow_sim", TowModel.from_params
    yield "AngleSensor", "tow_sim", AngleSensor.from_params
    yield "ImuModel", "ship_motion", ImuModel.from_params
    if scenario.params("ship_motion").get("motion.type") == "bag":
        yield "RecordedMotion", "ship_motion", lambda p: RecordedMotion.from_params(p, base=scenario.source)
    else:
        yield "ShipMotion", "ship_motion", ShipMotion.from_params
    for kind in ("sinusoid", "spectrum", "stationary"):
        yield f"ShipMotion[{kind}]", "ship_motion", lambda p, kind=kind: ShipMotion.from_params(
            _with(p, "motion.type", kind))
    yield "ImuToSheave", "imu_to_sheave", ImuToSheave.from_params
    for method in METHODS:
        yield f"Compensator[{method}]", node_for(method), lambda p, m=method: Compensator.from_params(p, m)
    yield "Winch", "winch_driver", Winch.from_params


def _record(scenario: Scenario) -> dict[str, set[str]]:
    """Keys each core asks for on ``scenario``."""
    reads: dict[str, set[str]] = {}
    for label, node, build in _builders(scenario):
        log: set[str] = set()
        build(RecordingParams(scenario.params(node), log))
        reads[label] = log
    return reads


@pytest.fixture(scope="module")
def core_reads() -> dict[str, dict[str, set[str]]]:
    """scenario name -> core label -> keys read."""
    return {name: _record(load_scenario(name)) for name in shipped_scenarios()}


def _all_core_keys(core_reads: dict[str, dict[str, set[str]]]) -> set[str]:
    return {k for per_core in core_reads.values() for keys in per_core.values() for k in keys}


_SOURCE_PATTERNS = (
    re.compile(r'\bget_(?:float|int|str|bool|vector)\(\s*\w+\s*,\s*"([^"]+)"'),
    re.compile(r'\b(?:p|params|\))\.get\(\s*"([^"]+)"'),
    re.compile(r'"([^"]+)"\s+(?:not\s+)?in\s+(?:p|params)\b'),
    re.compile(r'\bget_parameter\(\s*"([^"]+)"'),
)


def _source_keys() -> dict[str, set[str]]:
    """Key literals the sources read (typed getters, ``p.get``, ``in p``, ``get_parameter``)."""
    found: dict[str, set[str]] = {}
    for path in sorted(SRC.rglob("*.py")):
        if path.name in {"scenario.py", "scenario_keys.py"}:
            continue
        text = path.read_text(encoding="utf-8")
        for pattern in _SOURCE_PATTERNS:
            for match in pattern.finditer(text):
                found.setdefault(match.group(1), set()).add(str(path.relative_to(ROOT)))
    return found


def test_every_key_a_core_reads_is_in_the_schema(core_reads: dict[str, dict[str, set[str]]]) -> None:
    missing = sorted(k for k in _all_core_keys(core_reads) if scenario_keys.lookup(k) is None)
    assert missing == [], f"read by a core but not in tow_common/scenario_keys.py: {missing}"


def test_every_key_the_sources_read_is_in_the_schema() -> None:
    found = _source_keys()
    assert "winch.state_rate" in found and "output" in found  # the scan sees node-only reads
    missing = {k: sorted(v) for k, v in found.items() if scenario_keys.lookup(k) is None}
    assert missing == {}, f"read in src/ but not in tow_common/scenario_keys.py: {missing}"


def test_every_schema_key_is_read(core_reads: dict[str, dict[str, set[str]]]) -> None:
    """Core keys by a core; node-only keys by a node wrapper and by no core; aliases by a core."""
    read = _all_core_keys(core_reads)
    in_sources = _source_keys()
    unread = [s.key for s in KEYS.values() if s.role in (CORE, ALIAS) and s.key not in read]
    assert unread == [], f"in the schema as core keys but read by no core: {unread}"
    node_read_by_core = [s.key for s in KEYS.values() if s.role == NODE and s.key in read]
    assert node_read_by_core == [], f"role node, but a core reads them (make them core): {node_read_by_core}"
    node_unread = [s.key for s in KEYS.values() if s.role == NODE and s.key not in in_sources]
    assert node_unread == [], f"role node, but no source reads them: {node_unread}"
    for spec in KEYS.values():
        if spec.role == ALIAS:
            assert KEYS[spec.alias_of].role == CORE, spec
    assert {s.key for s in KEYS.values() if s.role == ROS} == {
        "use_sim_time", "start_type_description_service", "qos_overrides.*"}


def test_planned_keys_are_not_read_yet(core_reads: dict[str, dict[str, set[str]]]) -> None:
    """A planned key that the code now reads must get its real role, default and range."""
    read = _all_core_keys(core_reads) | set(_source_keys())
    now_read = [s.key for s in KEYS.values() if s.role == PLANNED and s.key in read]
    assert now_read == [], (f"now read by the code: give them role core (or node), their default "
                            f"and range in tow_common/scenario_keys.py: {now_read}")


# --- (f) defaults, ranges and choices agree with the code ------------------------------------------------


def _config_builders() -> dict[str, tuple[str, Builder]]:
    """core label -> (node, builder of a comparable config); same labels as :func:`_builders`."""
    from tow_compensation.compensator import CompensatorConfig
    from tow_compensation.imu_to_sheave import ImuToSheaveConfig
    from tow_compensation.winch import WinchConfig
    from tow_sim.angle_sensor import AngleSensorConfig
    from tow_sim.imu_model import ImuConfig
    from tow_sim.lockstep import SimNodeConfig
    from tow_sim.ship_motion import ShipMotion
    from tow_sim.tow_config import TowConfig

    def _tow_model_config(p: dict[str, Any]) -> TowConfig:
        """What TowModel.from_params validates, as a comparable config: TowConfig, and the ship
        motion it reads for the taut-line check (sinusoid or spectrum motion) and the lockstep
        step it checks against that motion (sim.step_period)."""
        motion = ShipMotion.from_params(p) if p.get("motion.type") in ("sinusoid", "spectrum") else None
        config = TowConfig.from_params(p)
        if motion is not None:
            from tow_sim.tow_model import _check_step_period

            _check_step_period(p, motion, np.array(config.sheave_offset))
        return config

    builders: dict[str, tuple[str, Builder]] = {
        "ShipMotion": ("ship_motion", ShipMotion.from_params),
        "SimNodeConfig": ("tow_sim", SimNodeConfig.from_params),
        "TowModel": ("tow_sim", _tow_model_config),
        "AngleSensor": ("tow_sim", AngleSensorConfig.from_params),
        "ImuModel": ("ship_motion", ImuConfig.from_params),
        "ImuToSheave": ("imu_to_sheave", ImuToSheaveConfig.from_params),
        "Winch": ("winch_driver", WinchConfig.from_params),
    }
    for kind in ("sinusoid", "spectrum", "stationary"):
        builders[f"ShipMotion[{kind}]"] = ("ship_motion", lambda p, kind=kind: ShipMotion.from_params(
            _with(p, "motion.type", kind)))
    for method in METHODS:
        builders[f"Compensator[{method}]"] = (node_for(method),
                                              lambda p, m=method: CompensatorConfig.from_params(p, m))
    return builders


def _same(a: Any, b: Any) -> bool:
    if dataclasses.is_dataclass(a) and type(a) is type(b):
        return all(_same(getattr(a, f.name), getattr(b, f.name)) for f in dataclasses.fields(a))
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return bool(np.array_equal(a, b))
    if hasattr(a, "__dict__") and type(a) is type(b) and not isinstance(a, type):
        return _same(vars(a), vars(b))
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, (tuple, list)) and isinstance(b, (tuple, list)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    return bool(a == b)


def _concrete(spec: scenario_keys.KeySpec) -> bool:
    return not any(spec.default is m for m in (REQUIRED, UNSET, DERIVED))


def test_schema_defaults_are_the_code_defaults(core_reads: dict[str, dict[str, set[str]]]) -> None:
    """Giving a key its schema default explicitly builds the same config as leaving it out."""
    builders = _config_builders()
    checked: set[str] = set()
    wrong: dict[str, str] = {}
    for name in shipped_scenarios():
        scenario = load_scenario(name)
        for label, keys in core_reads[name].items():
            if label not in builders:
                continue
            node, build = builders[label]
            params = scenario.params(node)
            base = build(params)
            for key in sorted(keys):
                spec = scenario_keys.lookup(key)
                if key in params or spec is None or spec.role == PLANNED or not _concrete(spec):
                    continue
                try:
                    same = _same(build({**params, key: spec.default}), base)
                except ScenarioError as exc:
                    wrong[key] = f"{label}: the schema default {spec.default!r} is refused: {exc}"
                    continue
                checked.add(key)
                if not same:
                    wrong[key] = f"{label} on {name}: the schema default {spec.default!r} is not the code's"
    assert wrong == {}
    concrete_core = {s.key for s in KEYS.values() if s.role == CORE and _concrete(s)}
    # every concrete default was checked on some scenario where the key is absent
    shipped_everywhere = {k for k in concrete_core if all(
        k in load_scenario(n).all_params() for n in shipped_scenarios())}
    assert sorted(concrete_core - checked - shipped_everywhere) == []


def _outside(spec: scenario_keys.KeySpec) -> list[Any]:
    """Values just outside the schema range."""
    values: list[Any] = []
    step = 1 if spec.type == "int" else 1e-6
    if spec.low is not None:
        values.append(spec.low if spec.low_open else spec.low - max(step, abs(spec.low) * 1e-6))
    if spec.high is not None:
        values.append(spec.high + max(step, abs(spec.high) * 1e-6))
    if spec.type == "int":
        values = [int(v) for v in values]
    return values


def test_schema_ranges_are_enforced_by_the_code(core_reads: dict[str, dict[str, set[str]]]) -> None:
    """A value just outside a key's schema range is refused by each core that reads it."""
    builders = _config_builders()
    name = "preliminary"
    scenario = load_scenario(name)
    accepted: list[str] = []
    checked: set[str] = set()
    for label, keys in core_reads[name].items():
        if label not in builders:
            continue
        node, build = builders[label]
        params = scenario.params(node)
        for key in sorted(keys):
            spec = scenario_keys.lookup(key)
            if spec is None or spec.role != CORE:
                continue
            for value in _outside(spec):
                checked.add(key)
                try:
                    build({**params, key: value})
                except ScenarioError:
                    continue
                accepted.append(f"{key} = {value!r} ({label})")
    assert accepted == [], "outside the schema range but accepted by the code"
    ranged = {s.key for s in KEYS.values() if s.role == CORE and (s.low is not None or s.high is not None)}
    assert sorted(ranged - checked) == []


def test_schema_choices_are_the_code_choices() -> None:
    from tow_compensation.drive import VELOCITY_LOOPS
    from tow_compensation.imu_to_sheave import HEADING_MODES, IMU_FRAMES, INPUTS
    from tow_compensation.winch import FEEDFORWARDS, GAIN_SETS, MODELS
    from tow_sim.ship_motion import MOTION_TYPES
    from tow_sim.tow_config import BODY_SHAPES, DRAG_MODELS

    assert KEYS["motion.type"].choices == MOTION_TYPES
    assert KEYS["imu.frame"].choices == IMU_FRAMES
    assert KEYS["input"].choices == INPUTS
    assert KEYS["heading.mode"].choices == HEADING_MODES
    assert KEYS["winch.model"].choices == MODELS
    assert KEYS["winch.gain_set"].choices == tuple(GAIN_SETS)
    assert KEYS["winch.feedforward"].choices == FEEDFORWARDS
    assert KEYS["winch.drive.velocity_loop"].choices == VELOCITY_LOOPS
    assert KEYS["body.shape"].choices == BODY_SHAPES
    assert KEYS["cable.drag_model"].choices == DRAG_MODELS


def test_an_unlisted_choice_is_refused(core_reads: dict[str, dict[str, set[str]]]) -> None:
    builders = _config_builders()
    scenario = load_scenario("preliminary")
    refused: set[str] = set()
    for label, keys in core_reads["preliminary"].items():
        if label not in builders:
            continue
        node, build = builders[label]
        for key in keys:
            spec = scenario_keys.lookup(key)
            # the ShipMotion[kind] variants set motion.type themselves; TowModel only looks at it
            # to decide on its taut-line check (ShipMotion, which runs the motion, refuses it)
            if spec is None or not spec.choices or (
                    key == "motion.type" and ("[" in label or label == "TowModel")):
                continue
            with pytest.raises(ScenarioError, match="must be one of"):
                build({**scenario.params(node), key: "no_such_choice"})
            refused.add(key)
    assert sorted(k for k, s in KEYS.items() if s.choices) == sorted(refused)


def test_schema_entries_are_well_formed() -> None:
    assert len(KEYS) > 150
    for spec in KEYS.values():
        assert spec.description and "\n" not in spec.description, spec.key
        assert spec.unit == "" or not spec.unit.startswith(" "), spec.key
        if spec.default is DERIVED or spec.role == PLANNED:
            assert spec.default_note, spec.key
        if spec.low is not None and spec.high is not None:
            assert spec.low <= spec.high, spec.key
        if _concrete(spec) and spec.type == "float" and spec.default is not None:
            value = float(spec.default)
            assert math.isfinite(value)
            assert spec.low is None or value > spec.low or (value == spec.low and not spec.low_open), spec.key
            assert spec.high is None or value <= spec.high, spec.key
    live = sorted(k for k, s in KEYS.items() if s.live_tunable)
    assert live == ["sim.cable_marker_period", "sim.diagnostics_period", "winch.kd", "winch.kp"]


# --- docs/design.md section 6 lists the same keys -----------------------------------------------------


def _expand(token: str, previous: list[str]) -> list[str]:
    """A key cell token of the docs table: ``a.{b,c}.d``, ``.rel`` (same prefix as the previous
    key) or ``_rel`` (same stem as the previous key, up to its last ``_``)."""
    match = re.search(r"\{([^}]*)\}", token)
    if match:
        return [k for alt in match.group(1).split(",")
                for k in _expand(token[: match.start()] + alt.strip() + token[match.end():], previous)]
    if token.startswith("."):
        return list(dict.fromkeys(p.rsplit(".", 1)[0] + token for p in previous))
    if token.startswith("_"):
        return list(dict.fromkeys(p.rsplit("_", 1)[0] + token for p in previous))
    return [token]


def _design_keys() -> set[str]:
    text = (ROOT / "docs" / "design.md").read_text(encoding="utf-8")
    section = text.split("## 6. ", 1)[1].split("\n## ", 1)[0]
    keys: set[str] = set()
    for line in section.splitlines():
        if not line.startswith("| `"):
            continue
        cell = line[2:].split(" | ", 1)[0]
        previous: list[str] = []
        for token in re.findall(r"`([^`]+)`", cell):
            expanded = _expand(token, previous)
            keys.update(expanded)
            if not token.startswith((".", "_")):
                previous = expanded
    return keys


def test_design_md_section_6_lists_the_schema_keys() -> None:
    documented = _design_keys()
    assert sorted(documented - set(KEYS)) == [], "in docs/design.md section 6 but not in the schema"
    assert sorted(set(KEYS) - documented) == [], "in the schema but not in docs/design.md section 6"
