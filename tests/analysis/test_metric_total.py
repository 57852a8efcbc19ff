"""The metric is total: degenerate clouds have area 0 with a note, and one settling rule holds
for batch, launch and report (the recording carries the run's choice)."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
import yaml

from tow_analysis.bag_reader import read_recording
from tow_analysis.ellipse import (
    DEFAULT_SETTLE_S,
    EllipseError,
    metric_ellipse,
    min_area_ellipse,
    resolve_settle,
)
from tow_analysis.report import analyse
from tow_analysis.synthetic_recording import synthetic_run


def test_a_body_that_does_not_move_has_area_zero_with_a_note():
    points = np.tile([[-3.0, -1.5]], (200, 1))
    with pytest.raises(EllipseError):
        min_area_ellipse(points)  # the strict metric still refuses
    e = metric_ellipse(points)
    assert e.area_m2 == 0.0 and e.method == "degenerate" and "line or a single point" in e.note
    assert e.center == pytest.approx((-3.0, -1.5))
    assert e.contains(points).all()
    assert json.loads(json.dumps(e.to_json()))["note"] == e.note


def test_a_body_moving_along_a_line_spans_the_segment():
    t = np.linspace(0.0, 1.0, 101)
    points = np.stack([2.0 * t, -t + 5.0], axis=1)
    e = metric_ellipse(points)
    assert e.area_m2 == 0.0
    assert 2.0 * e.semi_axes[0] == pytest.approx(np.hypot(2.0, 1.0))
    assert e.center == pytest.approx((1.0, 4.5))


def test_a_real_cloud_is_unchanged_by_the_total_metric():
    rng = np.random.default_rng(3)
    points = rng.normal(size=(500, 2)) * [0.3, 0.1]
    assert metric_ellipse(points).area_m2 == min_area_ellipse(points).area_m2 > 0.0


@pytest.mark.parametrize(("requested", "duration", "expected", "warns"), [
    (None, 60.0, DEFAULT_SETTLE_S, False),
    (None, 2 * DEFAULT_SETTLE_S, DEFAULT_SETTLE_S, False),
    (None, 5.0, 2.5, True),
    (3.0, 5.0, 3.0, False),
    (0.0, 5.0, 0.0, False),
])
def test_resolve_settle(requested, duration, expected, warns):
    settle, warning = resolve_settle(requested, duration)
    assert settle == expected and (warning is not None) == warns


@pytest.mark.parametrize("requested", [5.0, 9.0, -1.0, float("nan")])
def test_a_settle_that_leaves_nothing_is_an_error_naming_the_option(requested):
    with pytest.raises(EllipseError, match="--settle"):
        resolve_settle(requested, 5.0)


def _tow(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "tow_bringup.cli", *args], capture_output=True,
                          text=True, timeout=300)


def test_tow_batch_of_a_short_run_shrinks_the_settle_and_says_so():
    run = _tow("batch", "preliminary", "--method", "none", "--duration", "5", "--json")
    assert run.returncode == 0, run.stderr
    result = json.loads(run.stdout)["runs"][0]
    assert result["settle_s"] == 2.5 and result["samples"] > 200
    assert "excluding the first 2.5 s" in result["problems"][0]
    assert "excluding the first 2.5 s" in run.stderr


def test_tow_batch_with_a_settle_longer_than_the_run_is_one_line():
    run = _tow("batch", "preliminary", "--method", "none", "--duration", "5", "--settle", "10")
    assert run.returncode == 2
    assert "Traceback" not in run.stderr and "--settle" in run.stderr
    assert len(run.stderr.strip().splitlines()) == 1, run.stderr


def _label(bag, key: str, value: str) -> None:
    """Give the recording ``bag`` the label ``key`` (its metadata.yaml's custom_data), as the
    recorder of ``tow launch`` writes it."""
    meta = bag / "metadata.yaml"
    data = yaml.safe_load(meta.read_text())
    info = data["rosbag2_bagfile_information"]
    info["custom_data"] = {**(info.get("custom_data") or {}), key: value}
    meta.write_text(yaml.safe_dump(data))


def test_report_uses_the_settle_the_run_recorded(tmp_path):
    bag = synthetic_run(tmp_path / "run", duration_s=40.0, rate_hz=20.0)
    default = analyse(read_recording(bag))
    assert default.settle_s == DEFAULT_SETTLE_S
    _label(bag, "tow.settle_s", "25.0")
    recorded = analyse(read_recording(bag))
    assert recorded.settle_s == 25.0
    assert recorded.samples < default.samples
    assert analyse(read_recording(bag), settle_s=0.0).settle_s == 0.0  # --settle wins


@pytest.mark.parametrize(("requested", "duration", "build_up", "expected", "warning"), [
    (None, 60.0, 20.0, 20.0, None),  # the default excludes the whole fade-in
    (None, 60.0, 4.0, DEFAULT_SETTLE_S, None),  # a short one is inside the default anyway
    (None, 30.0, 20.0, 20.0, "twice the motion's build-up"),  # shrunk, never below the fade-in
    (None, 15.0, 8.0, 8.0, "twice the default"),  # half the run would end inside the fade-in
    (5.0, 60.0, 20.0, 5.0, "ends inside the motion's build-up"),  # asked for: kept, but said
    (20.0, 60.0, 20.0, 20.0, None),
])
def test_the_settle_covers_the_motions_build_up(requested, duration, build_up, expected, warning):
    settle, said = resolve_settle(requested, duration, build_up)
    assert settle == expected
    assert said is None if warning is None else warning in said


def test_a_build_up_as_long_as_the_run_is_an_error_naming_the_key():
    with pytest.raises(EllipseError, match=r"sim\.build_up_time"):
        resolve_settle(None, 15.0, 20.0)


def test_tow_batch_settles_past_the_build_up(tmp_path):
    run = _tow("batch", "preliminary", "--method", "none", "--duration", "30", "--json",
               "-p", "sim.build_up_time:=12")
    assert run.returncode == 0, run.stderr
    result = json.loads(run.stdout)["runs"][0]
    assert result["settle_s"] == 12.0 and result["problems"] == []
    asked = _tow("batch", "preliminary", "--method", "none", "--duration", "30", "--json",
                 "--settle", "5", "-p", "sim.build_up_time:=12")
    assert asked.returncode == 0, asked.stderr
    problems = json.loads(asked.stdout)["runs"][0]["problems"]
    assert any("ends inside the motion's build-up" in p for p in problems), problems


def test_report_settles_past_the_recorded_build_up(tmp_path):
    bag = synthetic_run(tmp_path / "run", duration_s=60.0, rate_hz=20.0)
    _label(bag, "tow.build_up_s", "22.0")
    result = analyse(read_recording(bag))
    assert result.settle_s == 22.0 and not result.problems
    asked = analyse(read_recording(bag), settle_s=5.0)
    assert asked.settle_s == 5.0
    assert any("ends inside the motion's build-up" in p for p in asked.problems), asked.problems
