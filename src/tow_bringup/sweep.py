"""``tow sweep``: design sweeps on Dask, from a laptop (an embedded local cluster) to a cluster.

A sweep (:mod:`tow_bringup.sweep_spec`) is a set of cells, each one (key set, method) run with the
batch cores: the cell calls :func:`tow_bringup.batch.run_batch` with the key set as overrides, so
its result is exactly the ``tow batch SCENARIO --method M -p KEY:=VALUE ...`` run object.

- **Where the cells run.** Without ``--scheduler``: an embedded ``distributed.LocalCluster`` of
  ``--workers`` processes (default: the cores), one thread each, bound to 127.0.0.1 (the
  scheduler's HTTP routes on a free port of 127.0.0.1; no dashboard without bokeh).
  With ``--scheduler ADDRESS``: that Dask scheduler and its workers, same code (the workers need
  towcomp installed, and a scenario given by path must exist at the same path on them).
- **Warm workers.** A worker plugin (:class:`WarmUp`) imports the cores and runs a 0.05 s
  simulation on every worker as it joins, so the imports, the load of numba's compiled kernels and
  the first-call costs are paid once per worker, never per cell.
- **Resilience.** A failed cell (refused scenario, blow-up) is recorded with its one-line error
  and the sweep goes on. A lost worker's cells are rescheduled by Dask (up to
  ``distributed.scheduler.allowed-failures`` times). Each finished cell is appended to
  ``DIR/cells.jsonl`` at once; Ctrl-C (or SIGTERM) cancels the rest, writes the results of the
  finished cells and exits 130; re-running the same spec into the same DIR skips every cell whose
  key (:func:`tow_bringup.sweep_spec.cell_key`: the resolved parameters and
  ``tow_common.__version__``) is already there (``--retry-failed``: except the failed ones).
- **Output** in DIR: ``results.json`` (``{"sweep", "spec", "complete", "cells": [...]}``,
  docs/design.md section 7), ``results.csv`` (one flat row per cell) and PNG figures
  (:mod:`tow_bringup.sweep_figures`). Progress on stderr: a live bar on a terminal, plain lines
  otherwise.
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import gc
import json
import logging
import math
import os
import signal
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

import dask
import numpy as np
from distributed.diagnostics.plugin import WorkerPlugin

from tow_analysis.ellipse import metric_ellipse
from tow_bringup.batch import add_override_option, run_batch, simulate
from tow_bringup.sweep_spec import Cell, SweepSpec, cell_overrides, load_spec
from tow_common.errors import TowError
from tow_common.scenario import load_scenario, parse_overrides
from tow_common.stop_signal import install_stop_signal_handlers, restore_handlers

JOURNAL = "cells.jsonl"
#: The embedded cluster binds here only.
LOCALHOST = "127.0.0.1"


# --- the cell, on a worker ------------------------------------------------------------------------


def one_line(exc: BaseException) -> str:
    """An exception as one line: a project error as it reads, anything else with its type."""
    text = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
    if isinstance(exc, TowError):
        return text
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def run_cell(scenario: str, overrides: dict[str, Any], method: str, duration: float,
             settle: float | None, coverage: float) -> dict[str, Any]:
    """One cell: ``{"status", "error", "wall_s", "run"}``; any failure is the cell's, as one line."""
    start = time.perf_counter()
    try:
        result = run_batch(scenario, [method], duration, settle_s=settle, coverage=coverage,
                           overrides=overrides, name_source=False)  # (the cell names its keys)
        run, status, error = result["runs"][0], "ok", None
    except Exception as exc:  # a refused scenario, a blow-up, a bug: recorded, the sweep goes on
        run, status, error = None, "failed", one_line(exc)
    return {"status": status, "error": error, "wall_s": time.perf_counter() - start, "run": run}


#: The GIL switch interval (s) while a cell runs on a worker (Python's default: 0.005 s). A cell
#: is CPU-bound Python on one thread; the worker's other threads (its event loop, Dask's profiler)
#: wake every few ms, and each time the cell's thread hands them the GIL it comes back to cold
#: caches: a warm 60 s preliminary cell took 0.79 s at the default and 0.70 s at 0.1 s (fastest
#: of 8, benchmarks/bench_sweep.py's machine), the same result. The worker's heartbeats then wait
#: at most this long, far inside their timeouts.
CELL_SWITCH_INTERVAL = 0.1


def run_cell_on_worker(scenario: str, overrides: dict[str, Any], method: str, duration: float,
                       settle: float | None, coverage: float) -> dict[str, Any]:
    """:func:`run_cell` with the switch interval at least :data:`CELL_SWITCH_INTERVAL` while it
    runs (restored after): what the sweep submits."""
    previous = sys.getswitchinterval()
    sys.setswitchinterval(max(previous, CELL_SWITCH_INTERVAL))
    try:
        return run_cell(scenario, overrides, method, duration, settle, coverage)
    finally:
        sys.setswitchinterval(previous)


def warm_up() -> float:
    """Load the cores and their compiled kernels in this process; the seconds it took.

    The metric's too (a small cloud through ``metric_ellipse``): a 0.05 s run has too few
    samples for it, and its kernels would otherwise be loaded by the first cell. Then every object
    alive (the imported modules, numba's dispatchers; 166,000 in a Dask worker) is moved out of
    the cyclic garbage collector's way (``gc.freeze``): it lives as long as the process, and a
    cell's collections then no longer walk it (a warm cell in a worker 0.74 -> 0.69 s, fastest of
    6). Nothing here changes what a cell computes (the metric's caches are of pure functions)."""
    start = time.perf_counter()
    simulate(load_scenario("preliminary"), "rigorous_sheave", 0.05)
    metric_ellipse(np.random.default_rng(0).standard_normal((64, 2)), coverage=0.95)
    gc.collect()  # (what is garbage already is freed, not frozen)
    gc.freeze()
    return time.perf_counter() - start


class WarmUp(WorkerPlugin):
    """Runs on every worker as it joins (restarted ones too): ignore the terminal's Ctrl-C (the
    sweep's own process stops the cluster) and pay the start-up once."""

    name = "towcomp-warm-up"

    def setup(self, worker: Any) -> None:
        with contextlib.suppress(ValueError):  # only possible on the main thread
            signal.signal(signal.SIGINT, signal.SIG_IGN)
        worker.towcomp_warm_up_s = warm_up()


# --- the client side ------------------------------------------------------------------------------


@contextlib.contextmanager
def connect(workers: int | None = None, scheduler: str | None = None) -> Iterator[Any]:
    """A ``distributed.Client``: of the scheduler at ``scheduler``, else of an embedded local
    cluster of ``workers`` processes on 127.0.0.1 (closed on exit)."""
    from distributed import Client, LocalCluster

    if scheduler:
        client = Client(scheduler, timeout="30s")
        try:
            yield client
        finally:
            client.close()
        return
    n = workers or os.cpu_count() or 1
    # the workers inherit SIGINT ignored: a Ctrl-C at the terminal reaches the whole process group
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        # the scheduler's HTTP routes always listen: on a free local port, not 8787 of all hosts;
        # no statistical profiler in the workers (it samples the cell's thread every 10 ms for a
        # dashboard the embedded cluster does not serve: 0.81 -> 0.77 s a warm cell, measured);
        # and glibc's malloc left to its own trimming: Dask's MALLOC_TRIM_THRESHOLD_ of 64 KiB
        # hands every freed array of the metric's 5000 points back to the kernel, to fault it in
        # again at the next (a warm cell 0.58-0.60 -> 0.55 s, fastest of 8, three alternations)
        spawn_env = {k: v for k, v in dask.config.get("distributed.nanny.pre-spawn-environ").items()
                     if k != "MALLOC_TRIM_THRESHOLD_"}
        with dask.config.set({"distributed.worker.profile.enabled": False,
                              "distributed.nanny.pre-spawn-environ": spawn_env}):
            cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host=LOCALHOST,
                                   dashboard_address=f"{LOCALHOST}:0", worker_dashboard_address=None,
                                   silence_logs=logging.CRITICAL)
    finally:
        signal.signal(signal.SIGINT, previous)
    client = Client(cluster)
    try:
        yield client
    finally:
        with contextlib.suppress(Exception):
            client.close()
        with contextlib.suppress(Exception):
            cluster.close()


def read_journal(out_dir: Path) -> dict[str, dict[str, Any]]:
    """Finished cells of earlier runs into ``out_dir``, by key (a torn last line is ignored)."""
    done: dict[str, dict[str, Any]] = {}
    path = out_dir / JOURNAL
    if path.is_file():
        for line in path.read_text(encoding="utf-8").splitlines():
            try:
                record = json.loads(line)
            except json.JSONDecodeError:
                continue
            if isinstance(record, dict) and "key" in record:
                done[record["key"]] = record
    return done


class SweepProgress:
    """Cells done, failed and the estimated time left, on stderr: a live bar on a terminal, a
    plain line per cell (per 2 % beyond 50 cells) otherwise."""

    def __init__(self, name: str, total: int, skipped: int, *, enabled: bool = True):
        self.name, self.total, self.skipped, self.enabled = name, total, skipped, enabled
        self.done = skipped
        self.failed = 0
        self.start = time.monotonic()
        self.tty = sys.stderr.isatty()
        self._last_pct = -1

    def _eta(self) -> str:
        ran = self.done - self.skipped
        left = self.total - self.done
        if ran <= 0 or left <= 0:
            return "--" if left else "0 s"
        seconds = left * (time.monotonic() - self.start) / ran
        seconds = round(seconds)
        return f"{seconds // 60} min {seconds % 60:02d} s" if seconds >= 60 else f"{seconds} s"

    def line(self) -> str:
        return (f"sweep {self.name}: {self.done}/{self.total} cells done, {self.failed} failed, "
                f"{time.monotonic() - self.start:.0f} s elapsed, ~{self._eta()} left")

    def update(self, record: dict[str, Any]) -> None:
        self.done += 1
        if record["status"] != "ok":
            self.failed += 1
        if not self.enabled:
            return
        if record["status"] != "ok":
            back = "\r\x1b[K" if self.tty else ""  # clear the bar's line first
            print(f"{back}sweep {self.name}: cell {_label(record)} failed: {record['error']}",
                  file=sys.stderr, flush=True)
        if self.tty:
            width = 24
            filled = round(width * self.done / max(1, self.total))
            bar = "#" * filled + "." * (width - filled)
            print(f"\r[{bar}] {self.line()}   ", end="", file=sys.stderr, flush=True)
            return
        pct = int(100 * self.done / max(1, self.total))
        if self.total <= 50 or pct // 2 != self._last_pct // 2 or self.done == self.total:
            self._last_pct = pct
            print(self.line(), file=sys.stderr, flush=True)

    def start_line(self, workers: int, where: str) -> None:
        self.start = time.monotonic()  # the time left is estimated from the cells' pace only
        if self.enabled:
            print(f"sweep {self.name}: {self.total} cells, {self.skipped} already done in the output "
                  f"folder; {workers} worker(s) on {where}", file=sys.stderr, flush=True)

    def close(self) -> None:
        if self.enabled and self.tty:
            print(file=sys.stderr)


def _label(record: dict[str, Any]) -> str:
    params = ", ".join(f"{k}={json.dumps(v)}" for k, v in record["params"].items())
    return f"[{params}{', ' if params else ''}{record['method']}]"


def run_sweep(
    spec: SweepSpec,
    out_dir: str | Path,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    retry_failed: bool = False,
    progress: bool = True,
    on_result: Callable[[dict[str, Any], Any], None] | None = None,
) -> dict[str, Any]:
    """Run the cells of ``spec`` not yet finished in ``out_dir``; write and return results.json.

    ``on_result(record, client)`` is called after each finished cell (tests use it to kill a
    worker). A KeyboardInterrupt stops the sweep: the finished cells are written, and the
    returned object has ``complete`` false.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    cells = spec.cells()
    done = read_journal(out)
    if retry_failed:
        done = {k: r for k, r in done.items() if r.get("status") == "ok"}
    todo = list({c.key: c for c in cells if c.key not in done}.values())
    skipped = len({c.key for c in cells}) - len(todo)
    bar = SweepProgress(spec.name, len({c.key for c in cells}), skipped, enabled=progress)
    interrupted = False
    if todo:
        try:
            with connect(workers, scheduler) as client:
                interrupted = _run_cells(spec, todo, client, out, done, bar, on_result, scheduler)
        except KeyboardInterrupt:  # while the cluster started or stopped
            interrupted = True
        finally:
            bar.close()
    results = assemble(spec, cells, done)
    results["complete"] = not interrupted and all(c.key in done for c in cells)
    write_results(results, out)
    return results


def _run_cells(spec: SweepSpec, todo: list[Cell], client: Any, out: Path,
               done: dict[str, dict[str, Any]], bar: SweepProgress,
               on_result: Callable[[dict[str, Any], Any], None] | None, scheduler: str | None) -> bool:
    """Submit ``todo``, journal each result as it comes; True if interrupted."""
    from distributed import as_completed

    client.register_plugin(WarmUp())
    info = client.scheduler_info(n_workers=-1)
    n_workers = len(info.get("workers", {}))
    bar.start_line(n_workers, scheduler or f"an embedded local cluster ({LOCALHOST})")
    futures = {}
    for cell in todo:
        future = client.submit(run_cell_on_worker, spec.scenario, cell_overrides(spec, cell.params),
                               cell.method, spec.duration, spec.settle, spec.coverage,
                               key=f"tow-cell-{cell.key}", pure=False)
        futures[future] = cell
    try:
        with (out / JOURNAL).open("a", encoding="utf-8") as journal:
            for future in as_completed(futures):
                cell = futures[future]
                try:
                    outcome = future.result()
                except Exception as exc:  # the task itself could not run (e.g. its worker died too often)
                    outcome = {"status": "failed", "error": one_line(exc), "wall_s": None, "run": None}
                record = {"key": cell.key, "params": cell.params, "method": cell.method, **outcome}
                journal.write(json.dumps(record) + "\n")
                journal.flush()
                done[cell.key] = record
                bar.update(record)
                if on_result is not None:
                    on_result(record, client)
    except KeyboardInterrupt:
        for future in futures:
            future.cancel()
        bar.close()
        print(f"sweep {spec.name}: interrupted; {bar.done} of {bar.total} cells finished and kept",
              file=sys.stderr, flush=True)
        return True
    return False


# --- results ----------------------------------------------------------------------------------------


def _params_id(params: dict[str, Any]) -> str:
    return json.dumps(params, sort_keys=True)


def assemble(spec: SweepSpec, cells: Sequence[Cell], done: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """The results.json object: the finished cells in spec order, each with its reduction against
    the ``none`` cell of the same key set (null without one)."""
    rows = []
    for cell in cells:
        record = done.get(cell.key)
        if record is None:
            continue
        rows.append({"params": dict(cell.params), "method": cell.method, "key": cell.key,
                     "status": record["status"], "error": record.get("error"),
                     "wall_s": record.get("wall_s"), "reduction_vs_none": None,
                     "run": record.get("run")})
    reference = {_params_id(r["params"]): r["run"]["ellipse_area_m2"]
                 for r in rows if r["method"] == "none" and r["status"] == "ok"}
    for r in rows:
        ref = reference.get(_params_id(r["params"]))
        if r["status"] == "ok" and ref and math.isfinite(ref):
            r["reduction_vs_none"] = 1.0 - r["run"]["ellipse_area_m2"] / ref
    return {"sweep": spec.name, "spec": spec.as_dict(), "complete": False, "cells": rows}


def _flat(prefix: str, value: Any, into: dict[str, Any]) -> None:
    if isinstance(value, dict):
        for k, v in value.items():
            _flat(f"{prefix}{k}.", v, into)
    elif isinstance(value, list):
        into[prefix[:-1]] = "; ".join(map(str, value)) if prefix == "problems." else json.dumps(value)
    else:
        into[prefix[:-1]] = value


def csv_rows(results: dict[str, Any]) -> list[dict[str, Any]]:
    """One flat row per cell: the swept keys, method, status, error, wall_s, reduction, run.*."""
    rows = []
    for cell in results["cells"]:
        row: dict[str, Any] = {}
        for k, v in cell["params"].items():
            row[k] = json.dumps(v) if isinstance(v, (list, dict)) else v
        row.update(method=cell["method"], status=cell["status"], error=cell["error"] or "",
                   wall_s=cell["wall_s"], reduction_vs_none=cell["reduction_vs_none"])
        run = dict(cell["run"] or {})
        run.pop("method", None)
        flat: dict[str, Any] = {}
        _flat("", run, flat)
        row.update({f"run.{k}": v for k, v in flat.items()})
        rows.append(row)
    return rows


def write_results(results: dict[str, Any], out: Path) -> list[Path]:
    """results.json, results.csv and the figures into ``out``; the files written."""
    from tow_bringup.sweep_figures import write_figures

    path = out / "results.json"
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(results, indent=2) + "\n", encoding="utf-8")
    tmp.replace(path)
    rows = csv_rows(results)
    columns = list(dict.fromkeys(k for cell in results["cells"] for k in cell["params"]))
    for row in rows:
        columns += [k for k in row if k not in columns]
    with (out / "results.csv").open("w", newline="", encoding="utf-8") as f:
        writer = csv.DictWriter(f, fieldnames=columns or ["method", "status"])
        writer.writeheader()
        for row in rows:
            writer.writerow({k: "" if v is None else v for k, v in row.items()})
    return [path, out / "results.csv", *write_figures(results, out)]


def format_summary(results: dict[str, Any]) -> str:
    """A short table: mean reduction per method, and the failed cells."""
    cells = results["cells"]
    methods = list(dict.fromkeys(c["method"] for c in cells))
    lines = [f"sweep {results['sweep']}: {len(cells)} cells"
             + ("" if results.get("complete") else " (incomplete)")]
    lines.append(f"{'method':<22}{'cells':>6}{'failed':>7}{'mean area m^2':>15}{'mean reduction':>16}")
    for m in methods:
        mine = [c for c in cells if c["method"] == m]
        ok = [c for c in mine if c["status"] == "ok"]
        areas = [c["run"]["ellipse_area_m2"] for c in ok]
        reds = [c["reduction_vs_none"] for c in ok if c["reduction_vs_none"] is not None]
        area = f"{sum(areas) / len(areas):.4g}" if areas else "-"
        red = f"{100 * sum(reds) / len(reds):.1f}%" if reds else "-"
        lines.append(f"{m:<22}{len(mine):>6}{len(mine) - len(ok):>7}{area:>15}{red:>16}")
    return "\n".join(lines)


# --- command line -----------------------------------------------------------------------------------


def main(argv: Sequence[str] | None = None) -> int:
    """``tow sweep SPEC.yaml -o DIR [--workers N] [--scheduler ADDRESS] [--json]``."""
    parser = argparse.ArgumentParser(prog="tow sweep", description=__doc__.splitlines()[0])
    parser.add_argument("spec", help="sweep spec YAML (sweep: name, scenario, duration, methods, grid)")
    parser.add_argument("-o", "--output", required=True, type=Path,
                        help="output folder: results.json, results.csv, figures, cells.jsonl")
    parser.add_argument("--workers", type=int, default=None,
                        help=f"embedded cluster: worker processes (default: the cores, {os.cpu_count()})")
    parser.add_argument("--scheduler", default=None, metavar="ADDRESS",
                        help="run on an existing Dask scheduler (tcp://host:8786) instead")
    parser.add_argument("--retry-failed", action="store_true", help="run failed cells of DIR again")
    parser.add_argument("--json", action="store_true", help="print results.json on stdout")
    add_override_option(parser)
    args = parser.parse_args(argv)
    if args.workers is not None and args.workers < 1:
        print("tow sweep: --workers must be at least 1", file=sys.stderr)
        return 2
    if args.workers is not None and args.scheduler:
        print("tow sweep: --workers is for the embedded cluster; not with --scheduler", file=sys.stderr)
        return 2
    previous = install_stop_signal_handlers()  # Ctrl-C and SIGTERM: StopSignal
    try:
        spec = load_spec(args.spec, parse_overrides(args.param))
        results = run_sweep(spec, args.output, workers=args.workers, scheduler=args.scheduler,
                            retry_failed=args.retry_failed)
    except (TowError, ValueError, OSError) as exc:
        print(f"tow sweep: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("tow sweep: interrupted", file=sys.stderr)
        return 130
    finally:
        restore_handlers(previous)
    if args.json:
        print(json.dumps(results, indent=2))
    else:
        print(format_summary(results))
        print(f"results in {args.output}/ (results.json, results.csv, figures)")
    if not results["complete"]:
        return 130
    return 1 if any(c["status"] != "ok" for c in results["cells"]) else 0
