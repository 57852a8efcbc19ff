"""`tow report` cannot mislead: unique labels, mixed-scenario warnings, a headline mark on damaged,
repaired or non-lockstep runs, and exit codes that match what was written."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from mcap.reader import make_reader

from tow_analysis import report_cli
from tow_analysis.bag_reader import read_recording
from tow_analysis.bag_repair import copy_readable
from tow_analysis.bag_writer import BagWriter
from tow_analysis.recording_model import Diagnostic
from tow_analysis.report import analyse, assign_labels, results_object
from tow_analysis.synthetic_recording import pose_stamped_cdr, synthetic_run


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    base = tmp_path_factory.mktemp("mislead")
    return {
        "none_a": synthetic_run(base / "a" / "none", duration_s=20.0, method="none", scenario="a",
                                noise_m=0.0),
        "none_b": synthetic_run(base / "b" / "none", duration_s=20.0, method="none", scenario="b",
                                body_amplitude=(1.0, 1.7), noise_m=0.0),
        "rig_b": synthetic_run(base / "b" / "rig", duration_s=20.0, method="rigorous_sheave",
                               scenario="b", body_amplitude=(0.1, 0.1), noise_m=0.0),
        "none_a2": synthetic_run(base / "a" / "none_again", duration_s=20.0, method="none",
                                 scenario="a", noise_m=0.0, seed=3),
    }


def _report(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, dict | None, str]:
    status = report_cli.main(args)
    captured = capsys.readouterr()
    return status, (json.loads(captured.out) if captured.out.strip() else None), captured.err


def test_the_same_method_from_two_scenarios_gets_two_labels_and_a_warning(
        runs: dict[str, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "report"
    status, result, err = _report([str(runs["none_a"]), str(runs["none_b"]), str(runs["rig_b"]),
                                   "-o", str(out), "--json"], capsys)
    assert status == 0
    assert result is not None
    labels = [r["label"] for r in result["runs"]]
    assert labels == ["none (a)", "none (b)", "rigorous_sheave"]
    assert [r["method"] for r in result["runs"]] == ["none", "none", "rigorous_sheave"]
    assert result["scenario"] == "a, b"  # not the first scenario's name
    assert any("2 scenarios (a, b)" in w for w in result["warnings"])
    assert "WARNING: the runs come from 2 scenarios (a, b)" in err
    # the reduction of b's run is against b's none run, not a's
    areas = {r["label"]: r["ellipse_area_m2"] for r in result["runs"]}
    rig = result["runs"][2]
    assert rig["reduction_vs_none"] == pytest.approx(1 - areas["rigorous_sheave"] / areas["none (b)"])
    md = (out / "report.md").read_text()
    assert md.startswith("# Towed-body motion report: mixed scenarios (a, b)")
    assert md.index("Read this first") < md.index("| run | scenario |")
    assert "| none (a) | a |" in md and "| none (b) | b |" in md
    assert (out / "cloud_none_a_.png").exists() and (out / "cloud_none_b_.png").exists()


def test_the_same_method_and_scenario_twice_is_told_apart_by_the_recording(
        runs: dict[str, Path]) -> None:
    got = [analyse(read_recording(runs[k]), settle_s=0.0) for k in ("none_a", "none_a2")]
    assign_labels(got)
    assert [r.label for r in got] == ["none [none]", "none [none_again]"]
    same = [analyse(read_recording(runs["none_a"]), settle_s=0.0) for _ in range(2)]
    assign_labels(same)
    assert [r.label for r in same] == ["none #1", "none #2"]
    assert results_object(same)["warnings"] == []  # one scenario, clean runs: nothing to warn


def test_scenario_option_that_disagrees_is_a_warning(runs: dict[str, Path]) -> None:
    run = analyse(read_recording(runs["none_a"]))
    result = results_object([run], scenario="flume_46cm")
    assert result["scenario"] == "flume_46cm"
    assert result["warnings"] == ["--scenario flume_46cm but the recordings say a"]


def _chunked_bag(path: Path, n_chunks: int = 6, per_chunk: int = 200) -> Path:
    with BagWriter(path, labels={"method": "rigorous_sheave", "scenario": "a"}) as bag:
        bag.add_topic("/towfish/pose", "geometry_msgs/msg/PoseStamped")
        for i in range(n_chunks * per_chunk):
            t = 0.01 * i
            bag.write("/towfish/pose", round(t * 1e9),
                      pose_stamped_cdr(t, "seakeeping", (0.3 * (i % 37), 0.0, -0.2 * (i % 23))))
            if (i + 1) % per_chunk == 0:
                bag.flush()  # one chunk per flush
    return path


def _corrupt_chunk(bag: Path, index: int) -> None:
    mcap = next(bag.glob("*.mcap"))
    with mcap.open("rb") as f:
        chunks = sorted(make_reader(f).get_summary().chunk_indexes, key=lambda c: c.chunk_start_offset)
    assert len(chunks) > index
    data = bytearray(mcap.read_bytes())
    at = chunks[index].chunk_start_offset + 80  # inside the compressed records
    data[at : at + 16] = b"\xff" * 16
    mcap.write_bytes(bytes(data))


def test_a_corrupt_bag_is_marked_in_the_headline(tmp_path: Path,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    bag = _chunked_bag(tmp_path / "corrupt")
    _corrupt_chunk(bag, 2)
    rec = read_recording(bag)
    assert rec.damage and 0 < rec.topics["/towfish/pose"].count < 1200  # a chunk was skipped
    out = tmp_path / "report"
    status, result, err = _report([str(bag), "-o", str(out), "--json", "--settle", "0"], capsys)
    assert status == 0  # reported, but marked
    assert result is not None
    [run] = result["runs"]
    assert run["flags"] == ["damaged", "gaps"]  # the skipped chunk is a 2 s hole in the series
    assert any("damaged, gaps recording" in w for w in result["warnings"])
    assert "WARNING: rigorous_sheave: damaged, gaps recording" in err
    md = (out / "report.md").read_text()
    row = next(line for line in md.splitlines() if line.startswith("| rigorous_sheave |"))
    assert "⚠ DAMAGED" in row  # beside the area itself, not only in the problems further down
    assert md.index("damaged, gaps recording") < md.index("| run |")


def test_repaired_and_non_lockstep_runs_are_flagged(tmp_path: Path) -> None:
    bag = _chunked_bag(tmp_path / "src", n_chunks=3)
    copy_readable(bag, tmp_path / "fixed")
    run = analyse(read_recording(tmp_path / "fixed"))
    assert run.flags == ["repaired"] and run.reportable
    rec = read_recording(bag)
    assert analyse(rec).flags == []  # the clean original
    rec.diagnostics.append(Diagnostic(1.0, 1, "tow_sim: lockstep", "stepped past",
                                      {"t": "1.0", "stale_inputs": "/winch/state"}))
    assert analyse(rec).flags == ["not lockstep"]


def test_nothing_to_report_writes_nothing_and_exits_1(tmp_path: Path,
                                                      capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "report"
    status, result, err = _report(["/nonexistent", "-o", str(out)], capsys)
    assert status == 1 and result is None and not out.exists()
    assert "tow report: error: /nonexistent: no such file or folder" in err
    no_body = synthetic_run(tmp_path / "no_body", duration_s=5.0, topics=("/sheave/displacement",))
    status, result, err = _report([str(no_body), "-o", str(out), "--json"], capsys)
    assert status == 1 and result is None and not out.exists()
    assert f"tow report: error: {no_body}: /towfish/pose: topic not in the recording" in err
    assert "no run could be reported; no report written" in err


def test_one_unreportable_recording_is_named_and_the_rest_reported(
        runs: dict[str, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    empty = tmp_path / "empty_pose"
    with BagWriter(empty, labels={"method": "none"}) as bag:
        bag.add_topic("/towfish/pose", "geometry_msgs/msg/PoseStamped")
    out = tmp_path / "report"
    status, result, err = _report([str(runs["none_a"]), str(empty), "-o", str(out), "--json"],
                                  capsys)
    assert status == 1
    assert result is not None and [r["label"] for r in result["runs"]] == ["none"]
    assert result["errors"] == [f"{empty}: /towfish/pose: no messages; no ellipse"]
    assert f"tow report: error: {empty}: /towfish/pose: no messages" in err
    assert f"left out: {empty}: /towfish/pose: no messages" in (out / "report.md").read_text()


def _bag_with_hole(path: Path, hole: tuple[float, float] | None) -> Path:
    """30 s of a 100 Hz /towfish/pose with the samples in ``hole`` (start, end s) left out."""
    with BagWriter(path, labels={"method": "none", "scenario": "a"}) as bag:
        bag.add_topic("/towfish/pose", "geometry_msgs/msg/PoseStamped")
        for i in range(3000):
            t = 0.01 * i
            if hole is not None and hole[0] < t < hole[1]:
                continue
            bag.write("/towfish/pose", round(t * 1e9),
                      pose_stamped_cdr(t, "seakeeping", (0.3 * (i % 37), 0.0, -0.2 * (i % 23))))
    return path


def test_a_recording_with_a_hole_in_its_body_series_is_flagged(tmp_path: Path) -> None:
    # seen in a demo run: the recorder fell behind its queue and lost 12 s of /towfish/pose, and
    # the report gave the area of what was left as the run's with no word
    run = analyse(read_recording(_bag_with_hole(tmp_path / "hole", (14.0, 20.0))))
    assert run.flags == ["gaps"] and run.reportable
    line = next(p for p in run.problems if "missing in 1 gap" in p)
    assert "5.99 s of the analysed window" in line and "from t = 14.000 s" in line
    assert analyse(read_recording(_bag_with_hole(tmp_path / "clean", None))).flags == []
    # a hole inside the settling interval is not in the analysed window
    early = analyse(read_recording(_bag_with_hole(tmp_path / "early", (2.0, 6.0))))
    assert early.flags == []


def test_stamp_gaps_measures_what_is_missing() -> None:
    import numpy as np

    from tow_analysis.report import stamp_gaps

    t = np.arange(0.0, 60.0, 0.01)
    assert stamp_gaps(t, 10.0) is None
    holed = t[(t < 3.0) | (t > 15.0)]
    lost, largest, where, count = stamp_gaps(holed, 10.0)
    assert count == 1 and where == 10.0 and lost == pytest.approx(5.0, abs=0.02)
    lost, largest, where, count = stamp_gaps(holed, 0.0)
    assert where == pytest.approx(2.99) and largest == pytest.approx(12.02, abs=0.01)
    assert stamp_gaps(np.arange(0.0, 600.0, 1.0), 10.0) is None  # a 1 Hz USBL: its own steps
