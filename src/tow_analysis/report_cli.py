"""``tow report RECORDING... [-o DIR] [--json] [--settle S] [--label M ...]``: bag-to-report.

Reads each recording (bag folder or ``.mcap``), computes the docs/design.md results per run and writes
``DIR/report.md`` with PNG figures and ``DIR/results.json`` (default DIR: ``report``).
``--json`` prints the results object on stdout. ``--label`` names the method of each recording
in order (otherwise the recording's ``tow.method`` metadata or its folder name is used).

A recording that cannot be read, or has no usable ``/towfish/pose`` (so no ellipse), is left out
with one error line naming it (and the topic; ``--towfish-topic`` reads the body position from
another topic, a USBL's); the exit status is then 1, and when no run is left
nothing is written at all. Warnings that change how the numbers read (mixed scenarios; a run
whose recording was damaged, repaired or not in lockstep) are printed first, and head the report.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from tow_analysis.bag_reader import read_recording
from tow_analysis.ellipse import DEFAULT_COVERAGE, DEFAULT_SETTLE_S
from tow_analysis.errors import RecordingError
from tow_analysis.report import (
    RunResult,
    analyse,
    assign_labels,
    report_warnings,
    results_object,
    write_report,
)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``tow report``."""
    parser = argparse.ArgumentParser(prog="tow report", description=__doc__.splitlines()[0])
    parser.add_argument("recordings", nargs="+", type=Path, metavar="RECORDING")
    parser.add_argument("-o", "--output", type=Path, default=None,
                        help="report folder (default: report; not written with --json alone)")
    parser.add_argument("--json", action="store_true", help="print the docs/design.md results object")
    parser.add_argument("--settle", type=float, default=None,
                        help="exclude the first S seconds of each recording (default: what the run "
                             f"asked for, else {DEFAULT_SETTLE_S:g} s, half a recording shorter than "
                             "twice that)")
    parser.add_argument("--coverage", type=float, default=DEFAULT_COVERAGE)
    parser.add_argument("--label", action="append", default=[],
                        help="method name of the N-th recording (repeat in order)")
    parser.add_argument("--scenario", default=None, help="scenario name for the report")
    parser.add_argument("--towfish-topic", default="/towfish/pose", metavar="TOPIC",
                        help="read the body position from TOPIC (e.g. a USBL's; PoseStamped, "
                             "PointStamped, PoseWithCovarianceStamped or Odometry; default "
                             "/towfish/pose)")
    args = parser.parse_args(list(sys.argv[1:] if argv is None else argv))
    if args.label and len(args.label) > len(args.recordings):
        parser.error(f"{len(args.label)} labels for {len(args.recordings)} recordings")
    if not args.towfish_topic.startswith("/"):
        parser.error(f"--towfish-topic must be an absolute topic name, got {args.towfish_topic!r}")
    if args.settle is not None and args.settle < 0:
        parser.error("--settle must be >= 0")
    start = time.perf_counter()
    runs: list[RunResult] = []
    left_out: list[str] = []
    for i, path in enumerate(args.recordings):
        try:
            rec = read_recording(path, body_topic=args.towfish_topic)
        except RecordingError as exc:
            left_out.append(str(exc))
            print(f"tow report: error: {exc}", file=sys.stderr)
            continue
        label = args.label[i] if i < len(args.label) else None
        run = analyse(rec, settle_s=args.settle, coverage=args.coverage, label=label, index=i)
        if not run.reportable:
            left_out.append(run.error or f"{path}: no ellipse")
            print(f"tow report: error: {left_out[-1]}", file=sys.stderr)
            continue
        for problem in run.problems:
            print(f"tow report: warning: {problem}", file=sys.stderr)
        runs.append(run)
    if not runs:
        print("tow report: no run could be reported; no report written", file=sys.stderr)
        return 1
    assign_labels(runs)
    for warning in report_warnings(runs, args.scenario):
        print(f"tow report: WARNING: {warning}", file=sys.stderr)
    if args.output is not None or not args.json:
        out = args.output or Path("report")
        report = write_report(runs, out, scenario=args.scenario, coverage=args.coverage,
                              unreadable=left_out)
        print(f"tow report: wrote {report} ({len(runs)} runs"
              + (f", {len(left_out)} left out" if left_out else "")
              + f") in {time.perf_counter() - start:.1f} s", file=sys.stderr)
    if args.json:
        print(json.dumps(results_object(runs, args.scenario, args.coverage, left_out)))
    return 1 if left_out else 0
