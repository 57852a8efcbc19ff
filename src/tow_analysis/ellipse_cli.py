"""``tow ellipse FILE [--coverage 0.95] [--json]``: the minimum-area ellipse of x, z points.

FILE is a CSV of x, z (m; a header row naming ``x`` and ``z`` columns is used if present,
otherwise the first two columns; ``#`` comments allowed) or a recording (bag folder or
``.mcap``), in which case the x, z of ``/towfish/pose`` are used. ``--settle S`` drops the first
S seconds of a recording. Prints the docs/design.md JSON object with ``--json``.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from tow_analysis.bag_reader import read_recording
from tow_analysis.ellipse import (
    DEFAULT_COVERAGE,
    EllipseError,
    covariance_ellipse,
    metric_ellipse,
)
from tow_analysis.errors import AnalysisError, RecordingError
from tow_analysis.recording_model import xz


class InputError(AnalysisError, ValueError):
    """The input file cannot be turned into x, z points; ``source`` names the file."""


def read_csv_points(path: Path) -> np.ndarray:
    """(N, 2) x, z (m) from a CSV file; errors name the file, row and value."""
    try:
        text = path.read_text(encoding="utf8")
    except OSError as exc:
        raise InputError(f"cannot read: {exc.strerror or exc}", source=str(path)) from exc
    except UnicodeDecodeError as exc:
        raise InputError(f"not a text CSV (byte {exc.start} is not UTF-8); give a CSV of x,z or a "
                         "recording", source=str(path)) from exc
    rows = [r for r in csv.reader(line for line in text.splitlines()
                                  if line.strip() and not line.lstrip().startswith("#"))]
    if not rows:
        raise InputError("no data rows", source=str(path))
    cx, cz, start = 0, 1, 0
    header = [c.strip().lower() for c in rows[0]]
    try:
        float(header[0])
    except (ValueError, IndexError):
        start = 1
        if "x" in header and "z" in header:
            cx, cz = header.index("x"), header.index("z")
    out = []
    for i, row in enumerate(rows[start:], start=start + 1):
        if len(row) <= max(cx, cz):
            raise InputError(f"row {i} has {len(row)} columns, need x and z", source=str(path))
        try:
            out.append((float(row[cx]), float(row[cz])))
        except ValueError as exc:
            raise InputError(f"row {i}: not a number: {exc}", source=str(path)) from exc
    if not out:
        raise InputError("a header but no data rows", source=str(path))
    return np.asarray(out, dtype=float).reshape(-1, 2)


def load_points(path: Path, settle_s: float = 0.0, topic: str = "/towfish/pose") -> np.ndarray:
    """(N, 2) x, z points (m) from a CSV or a recording (``settle_s`` s dropped from a recording;
    the body position read from ``topic``)."""
    if path.is_dir() or path.suffix in {".mcap", ".db3", ".bag"}:
        rec = read_recording(path, topics=[topic], body_topic=topic)
        for problem in rec.problems:
            print(f"tow ellipse: warning: {problem}", file=sys.stderr)
        series = rec.series.get("towfish")
        if series is None or len(series) == 0:
            raise InputError(f"no {topic} messages to analyse", source=str(path))
        if settle_s > 0 and len(series):
            series = series.after(series.t[0] + settle_s)
        return xz(series)
    return read_csv_points(path)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``tow ellipse``."""
    parser = argparse.ArgumentParser(prog="tow ellipse", description=__doc__.splitlines()[0])
    parser.add_argument("file", type=Path, help="CSV of x,z or a recording")
    parser.add_argument("--coverage", type=float, default=DEFAULT_COVERAGE,
                        help="fraction of points inside (default 0.95)")
    parser.add_argument("--settle", type=float, default=0.0, help="skip the first S s (bags)")
    parser.add_argument("--json", action="store_true", help="print the docs/design.md JSON object")
    parser.add_argument("--towfish-topic", default="/towfish/pose", metavar="TOPIC",
                        help="recordings: read the body position from TOPIC (default /towfish/pose)")
    args = parser.parse_args(list(sys.argv[1:] if argv is None else argv))
    try:
        points = load_points(args.file, args.settle, args.towfish_topic)
        nonfinite = ~np.isfinite(points).all(axis=1)
        if nonfinite.any():
            raise InputError(
                f"{int(nonfinite.sum())} rows hold NaN or infinite values "
                f"(first: row {int(np.flatnonzero(nonfinite)[0]) + 1} of the data)",
                source=str(args.file),
            )
        e = metric_ellipse(points, args.coverage)
    except (InputError, RecordingError, EllipseError) as exc:
        print(f"tow ellipse: {args.file}: {exc}" if str(args.file) not in str(exc)
              else f"tow ellipse: {exc}", file=sys.stderr)
        return 1
    result = e.to_json()
    if args.coverage < 1.0 and e.method != "degenerate":
        cov = covariance_ellipse(points, args.coverage)
        result["covariance_area_m2"] = cov.area_m2
        result["covariance_n_inside"] = cov.n_inside
    if args.json:
        print(json.dumps(result))
    else:
        print(f"{args.coverage:.0%} minimum-area ellipse of {e.n_points} points "
              f"({e.n_inside} inside): area {e.area_m2:.6g} m^2")
        print(f"  centre x={e.center[0]:.6g} z={e.center[1]:.6g} m, semi-axes "
              f"{e.semi_axes[0]:.6g} x {e.semi_axes[1]:.6g} m, angle "
              f"{math.degrees(e.angle_rad):.3f} deg from +x")
        if "covariance_area_m2" in result:
            print(f"  covariance (chi-square) ellipse: {result['covariance_area_m2']:.6g} m^2 "
                  f"holding {result['covariance_n_inside']} points")
    return 0
