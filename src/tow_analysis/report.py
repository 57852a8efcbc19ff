"""Bag-to-report: results per run, figures (matplotlib, Agg backend) and a Markdown report.

For each recording (:class:`tow_analysis.recording_model.Recording`) :func:`analyse` computes, after
excluding the first ``settle_s`` seconds (counted from the first ``/towfish/pose`` stamp):

* the ``coverage`` (95 %) minimum-area ellipse of the towed body's x-z positions
  (:func:`tow_analysis.ellipse.min_area_ellipse`) and the chi-square covariance ellipse;
* peak-to-peak and RMS of the body x, z, peak-to-peak of the sheave displacement x, z
  (``/sheave/displacement``) and of the payout (``/winch/state`` position);
* ``samples`` = body positions analysed, ``sim_s`` = simulated time spanned by the body stamps
  (whole recording), ``wall_s`` = the receive-time span of ``/towfish/pose`` (the recorder
  stamps wall time, so this is the wall time the simulation took), ``steady`` = the settled-tow values tow_sim
  publishes on ``/diagnostics`` (null when the recording holds no such status).

The method of a run is, in this order: an explicit label, the recording's ``tow.method``
custom_data, a method name in the folder or file name, else ``run<N>``. Each run's ``label`` is
unique in the report (:func:`assign_labels`: the method, with the scenario and then the recording
added where two runs would otherwise read the same). Reductions are ``1 - area / area_none``
against the ``none`` run **of the same scenario**. A report that mixes scenarios says so
(:func:`report_warnings`), and a run whose recording was damaged, repaired or not in lockstep
carries ``flags`` shown beside its headline area, as does one whose body series has holes in
the analysed window (:func:`stamp_gaps`: samples lost by a recorder that fell behind, or a
stream that stopped). A run without a headline area (no usable
``/towfish/pose``) has an ``error`` naming the recording and the topic; it is not reportable.

:func:`results_object` builds the docs/design.md results JSON; :func:`write_report` writes
``report.md``, ``results.json`` and the PNG figures into one folder (self-contained: relative
links only).
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.ticker import MaxNLocator

from tow_analysis.ellipse import (
    DEFAULT_COVERAGE,
    Ellipse,
    EllipseError,
    aligned_view,
    covariance_ellipse,
    metric_ellipse,
    peak_to_peak,
    reduction,
    resolve_settle,
    rms,
)
from tow_analysis.recording_model import Recording, Series, xz
from tow_analysis.stream_continuity import GAP_MIN_S, GAP_STEPS

#: At most this many points are drawn in a cloud or a time series (all are analysed).
PLOT_POINTS = 40_000

#: Reference method for reductions.
REFERENCE_METHOD = "none"


@dataclass
class RunResult:
    """What the report says about one recording."""

    method: str
    path: Path
    scenario: str | None
    ellipse: Ellipse | None
    covariance: Ellipse | None
    towfish_pp: tuple[float, float] | None
    towfish_rms: tuple[float, float] | None
    sheave_pp: tuple[float, float] | None
    payout_pp: float | None
    samples: int
    sim_s: float
    wall_s: float
    settle_s: float
    steady: dict[str, float] | None
    problems: list[str] = field(default_factory=list)
    series: dict[str, Series] = field(default_factory=dict)
    #: Unique name of the run in the report (:func:`assign_labels`); the method until then.
    label: str = ""
    #: Why the headline area must not be trusted as is: ``damaged``, ``repaired``,
    #: ``not lockstep`` (reasons in ``problems``).
    flags: list[str] = field(default_factory=list)
    #: Why there is no headline area (names recording and topic), else None.
    error: str | None = None

    def __post_init__(self) -> None:
        self.label = self.label or self.method

    @property
    def area(self) -> float | None:
        return self.ellipse.area_m2 if self.ellipse is not None else None

    @property
    def reportable(self) -> bool:
        """True when the run has its headline number, the ellipse area."""
        return self.ellipse is not None

    def to_json(self, coverage: float, reference_area: float | None) -> dict[str, Any]:
        """One ``runs[]`` entry of docs/design.md (plus extras: reduction, rms, path, problems)."""

        def num(v: float | None) -> float | None:
            return None if v is None or not math.isfinite(v) else float(v)

        pp = self.towfish_pp or (None, None)
        spp = self.sheave_pp or (None, None)
        red = (reduction(self.area, reference_area)
               if self.area is not None and reference_area else None)
        return {
            "method": self.method,
            "label": self.label,
            "scenario": self.scenario,
            "flags": self.flags,
            "ellipse_area_m2": num(self.area),
            "coverage": coverage,
            "towfish_pp_x_m": num(pp[0]),
            "towfish_pp_z_m": num(pp[1]),
            "sheave_pp_x_m": num(spp[0]),
            "sheave_pp_z_m": num(spp[1]),
            "samples": self.samples,
            "sim_s": self.sim_s,
            "wall_s": self.wall_s,
            "steady": self.steady,
            "reduction_vs_none": num(red),
            "covariance_area_m2": num(self.covariance.area_m2) if self.covariance else None,
            "towfish_rms_x_m": num(self.towfish_rms[0]) if self.towfish_rms else None,
            "towfish_rms_z_m": num(self.towfish_rms[1]) if self.towfish_rms else None,
            "payout_pp_m": num(self.payout_pp),
            "settle_s": self.settle_s,
            "n_inside": self.ellipse.n_inside if self.ellipse else None,
            "recording": str(self.path),
            "problems": self.problems,
        }


def run_method(rec: Recording, label: str | None, index: int) -> str:
    """Method name of a run: label, recording metadata, path name, else ``run<index>``."""
    return label or rec.method or f"run{index + 1}"


def _label_seconds(rec: Recording, name: str, problems: list[str]) -> float | None:
    """The recording's label ``tow.<name>`` as seconds; None when absent or not a number (said
    in ``problems``)."""
    recorded = rec.labels.get(name)
    if not recorded:
        return None
    try:
        return float(recorded)
    except ValueError:
        problems.append(f"{rec.path}: label tow.{name} = {recorded!r} is not a number: ignored")
        return None


def _settling(rec: Recording, settle_s: float | None, sim_s: float, problems: list[str]) -> float:
    """The settling interval (s) of one recording: ``settle_s`` (``tow report --settle``), else the
    run's own (label ``tow.settle_s``), else the default; never, without a warning in
    ``problems``, one that ends inside the motion's build-up (label ``tow.build_up_s``,
    ``sim.build_up_time``): ``ellipse.resolve_settle``, the rule of ``tow batch``."""
    build_up = _label_seconds(rec, "build_up_s", problems) or 0.0
    requested = settle_s if settle_s is not None else _label_seconds(rec, "settle_s", problems)
    try:
        settle, warning = resolve_settle(requested, sim_s, build_up)
    except EllipseError as exc:
        if settle_s is not None:  # asked for on the command line: the caller's to refuse
            return settle_s
        what = "recorded settling interval" if requested is not None else "settling interval"
        problems.append(f"{rec.path}: {what}: {exc}; using the default")
        settle, warning = resolve_settle(None, sim_s)
    if warning:
        problems.append(f"{rec.path}: {warning}")
    return settle


#: A step between two samples of the body series counts as a gap when it is longer than
#: ``GAP_STEPS`` of the series' own median steps, and than ``GAP_MIN_S`` (s): the rule the
#: recorder applies as it writes (:mod:`tow_analysis.stream_continuity`).


def stamp_gaps(t: np.ndarray, start: float) -> tuple[float, float, float, int] | None:
    """``(lost, largest, where, count)``: the time (s) missing from the stamps ``t`` (s, sorted)
    from ``start`` s on, the largest gap (s), the stamp it starts at (s) and how many there are;
    None when there is none. A gap is a step longer than ``max(GAP_STEPS x median step,
    GAP_MIN_S)`` (the step from ``start`` to the first stamp after it counts too); what it loses is
    the step less one median step. A recording that lost 12 s of a 100 Hz ``/towfish/pose`` (its
    recorder fell behind its 1000-message queue) had been reported as a clean area."""
    t = np.asarray(t, dtype=float)
    if t.size < 3:
        return None
    step = float(np.median(np.diff(t)))
    if not step > 0.0:
        return None
    after = t[t >= start]
    if after.size == 0:
        return None
    before = t[t < start]
    edges = np.concatenate([[start if before.size else after[0]], after])
    d = np.diff(edges)
    big = d > max(GAP_STEPS * step, GAP_MIN_S)
    if not big.any():
        return None
    k = int(np.argmax(np.where(big, d, 0.0)))
    return float((d[big] - step).sum()), float(d[k]), float(edges[k]), int(big.sum())


def analyse(
    rec: Recording,
    *,
    settle_s: float | None = None,
    coverage: float = DEFAULT_COVERAGE,
    label: str | None = None,
    index: int = 0,
) -> RunResult:
    """Results of one recording (see the module docstring). Never raises for missing data:
    what cannot be computed is None and explained in ``problems``.

    ``settle_s`` None: the interval the run itself asked for (label ``tow.settle_s``, written by
    ``tow launch --settle``), else the metric's default (``ellipse.resolve_settle``: 10 s, half
    the recording if that is shorter than twice it), the same rule as ``tow batch``."""
    problems = list(rec.problems)
    flags: list[str] = []
    if rec.damage:
        flags.append("damaged")
        problems.append(f"{rec.path}: the recording is damaged ({len(rec.damage)} problem(s), "
                        f"first: {rec.damage[0]}): its data are incomplete")
    if rec.repaired:
        flags.append("repaired")
        problems.append(f"{rec.path}: repaired recording ({rec.repaired}): what the original lost "
                        "is missing")
    breaks = rec.lockstep_breaks()
    if breaks:
        flags.append("not lockstep")
        first = breaks[0]
        problems.append(
            f"{rec.path}: tow_sim stepped past late inputs {len(breaks)} time(s), first at "
            f"t = {float(first.values.get('t', 'nan')):.3f} s ({first.values['stale_inputs']}): the "
            "machine stalled; this run is not the deterministic lockstep result")
    body = rec.series.get("towfish")
    t0 = body.t[0] if body is not None and len(body) else None
    if t0 is None:
        starts = [s.t[0] for s in rec.series.values() if len(s)]
        t0 = min(starts) if starts else 0.0
    sim_s = float(body.t[-1] - body.t[0]) if body is not None and len(body) > 1 else 0.0
    settle_s = _settling(rec, settle_s, sim_s, problems)
    cut = t0 + settle_s
    series = {k: s.after(cut) for k, s in rec.series.items()}
    if body is not None and len(body) > 1 and (gaps := stamp_gaps(body.t, cut)) is not None:
        lost, largest, where, count = gaps
        flags.append("gaps")
        problems.append(
            f"{rec.path}: {rec.body_topic}: {lost:.3g} s of the analysed window missing in {count} "
            f"gap(s) (largest {largest:.3g} s, from t = {where:.3f} s): the recorder fell behind or "
            "the stream stopped; the area is of what is left")
    ellipse = cov = None
    pp = body_rms = None
    samples = 0
    error: str | None = None
    if body is None or len(body) == 0:
        st = rec.topics.get(rec.body_topic)
        why = ("topic not in the recording" if st is None else
               f"{st.count} messages of type {st.msgtype}, none decoded" if st.count else
               "no messages")
        error = f"{rec.path}: {rec.body_topic}: {why}; no ellipse"
        problems.append(error)
    else:
        pts = xz(series["towfish"])
        samples = len(pts)
        dropped = len(series["towfish"]) - samples
        if dropped:
            problems.append(f"{rec.path}: {rec.body_topic}: {dropped} samples with NaN dropped")
        if samples == 0:
            error = (f"{rec.path}: {rec.body_topic}: no data after the {settle_s:g} s "
                     "settling interval; no ellipse")
            problems.append(error)
        else:
            pp_arr, rms_arr = peak_to_peak(pts), rms(pts)
            pp = (float(pp_arr[0]), float(pp_arr[1]))
            body_rms = (float(rms_arr[0]), float(rms_arr[1]))
            try:
                ellipse = metric_ellipse(pts, coverage)
                degenerate = ellipse.method == "degenerate"
                cov = covariance_ellipse(pts, coverage) if coverage < 1 and not degenerate else None
            except EllipseError as exc:
                error = f"{rec.path}: {rec.body_topic}: ellipse: {exc}"
                problems.append(error)
    sheave_pp = None
    sheave = series.get("sheave")
    if sheave is not None and len(sheave):
        s = peak_to_peak(xz(sheave))
        sheave_pp = (float(s[0]), float(s[1]))
    elif "/sheave/displacement" not in rec.topics:
        problems.append(f"{rec.path}: no /sheave/displacement topic")
    winch = series.get("winch")
    payout_pp = (float(np.nanmax(winch["position"]) - np.nanmin(winch["position"]))
                 if winch is not None and len(winch) else None)
    return RunResult(
        method=run_method(rec, label, index),
        path=rec.path,
        scenario=rec.scenario,
        ellipse=ellipse,
        covariance=cov,
        towfish_pp=pp,
        towfish_rms=body_rms,
        sheave_pp=sheave_pp,
        payout_pp=payout_pp,
        samples=samples,
        sim_s=sim_s,
        wall_s=wall_span(rec),
        settle_s=settle_s,
        steady=rec.steady(),
        problems=problems,
        series=series,
        flags=flags,
        error=error,
    )


def wall_span(rec: Recording) -> float:
    """Wall time of the run as recorded: receive-time span of the body topic (``/towfish/pose``;
    the recorder stamps wall time), else of the whole recording."""
    st = rec.topics.get(rec.body_topic)
    if st is not None and st.count > 1:
        return st.duration_s
    return rec.duration_s


def reference_area(runs: list[RunResult], scenario: str | None = None) -> float | None:
    """Ellipse area of the first ``none`` run of ``scenario`` (runs without a scenario label
    count as one scenario), if there is one."""
    for r in runs:
        if r.method == REFERENCE_METHOD and r.area and r.scenario == scenario:
            return r.area
    return None


def assign_labels(runs: list[RunResult]) -> None:
    """Give every run a unique ``label``: its method; where several runs share a method, the
    scenario is added, and where that is not enough either the recording's name (then a
    number)."""
    for r in runs:
        r.label = r.method
    for step in ("scenario", "recording", "number"):
        seen: dict[str, list[RunResult]] = {}
        for r in runs:
            seen.setdefault(r.label, []).append(r)
        clashes = [group for group in seen.values() if len(group) > 1]
        if not clashes:
            return
        for group in clashes:
            for i, r in enumerate(group):
                if step == "scenario":
                    if len({g.scenario for g in group}) > 1:
                        r.label = f"{r.method} ({r.scenario or 'no scenario'})"
                elif step == "recording":
                    if len({g.path.name for g in group}) > 1:
                        r.label = f"{r.label} [{r.path.name}]"
                else:
                    r.label = f"{r.label} #{i + 1}"


def scenarios(runs: list[RunResult]) -> list[str]:
    """The scenario labels of the runs, in order of appearance (runs without one left out)."""
    return list(dict.fromkeys(r.scenario for r in runs if r.scenario))


def report_warnings(runs: list[RunResult], scenario: str | None = None) -> list[str]:
    """What a reader must know before reading the numbers: mixed scenarios, a ``--scenario``
    that differs from the recordings' labels, and the flagged runs."""
    out: list[str] = []
    names = scenarios(runs)
    if len(names) > 1:
        out.append(f"the runs come from {len(names)} scenarios ({', '.join(names)}); each "
                   "reduction is against the none run of its own scenario")
    if scenario and names and any(n != scenario for n in names):
        out.append(f"--scenario {scenario} but the recordings say {', '.join(names)}")
    for r in runs:
        if r.flags:
            out.append(f"{r.label}: {', '.join(r.flags)} recording ({r.path}): its area is not "
                       "the clean result")
    return out


def report_scenario(runs: list[RunResult], scenario: str | None = None) -> str:
    """The report's scenario: ``scenario`` if given, else the recordings' label (all of them,
    comma-separated, when they differ), else ``unknown``."""
    return scenario or ", ".join(scenarios(runs)) or "unknown"


def results_object(runs: list[RunResult], scenario: str | None = None,
                   coverage: float = DEFAULT_COVERAGE,
                   errors: list[str] | None = None) -> dict[str, Any]:
    """The docs/design.md results object ``{"scenario", "runs": [...]}``, plus ``warnings``
    (:func:`report_warnings`) and ``errors`` (recordings left out: unreadable, no ellipse)."""
    assign_labels(runs)
    return {
        "scenario": report_scenario(runs, scenario),
        "runs": [r.to_json(coverage, reference_area(runs, r.scenario)) for r in runs],
        "warnings": report_warnings(runs, scenario),
        "errors": list(errors or []),
    }


# ------------------------------------------------------------------------------- figures


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", text) or "run"


def _thin(n: int, limit: int = PLOT_POINTS) -> slice:
    return slice(None, None, max(1, math.ceil(n / limit)))


def figure_cloud(run: RunResult, path: Path) -> Path | None:
    """Body x-z cloud with its ellipse (Figs 8/9) and the aligned view (Figs 13/14)."""
    body = run.series.get("towfish")
    if body is None or not len(body):
        return None
    pts = xz(body)
    if not len(pts):
        return None
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.8))
    sl = _thin(len(pts))
    ax = axes[0]
    ax.plot(pts[sl, 0], pts[sl, 1], ".", ms=1.5, alpha=0.4, color="tab:blue", label="towed body")
    if run.ellipse is not None:
        b = run.ellipse.boundary()
        ax.plot(b[:, 0], b[:, 1], "r-", lw=1.5,
                label=f"{run.ellipse.coverage:.0%} min-area ellipse, {run.ellipse.area_m2:.4g} m²")
    if run.covariance is not None:
        b = run.covariance.boundary()
        ax.plot(b[:, 0], b[:, 1], "k--", lw=0.8,
                label=f"covariance ellipse, {run.covariance.area_m2:.4g} m²")
    ax.set_xlabel("x (m, forward)")
    ax.set_ylabel("z (m, up)")
    ax.xaxis.set_major_locator(MaxNLocator(5))
    ax.set_title(f"{run.label}: towed body in the x-z plane"
                 + (f" [{', '.join(run.flags).upper()}]" if run.flags else ""))
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(loc="best", fontsize=8)
    ax.grid(True, alpha=0.3)
    ax = axes[1]
    if run.ellipse is not None:
        local, e_local = aligned_view(pts, run.ellipse)
        ax.plot(local[sl, 0], local[sl, 1], ".", ms=1.5, alpha=0.4, color="tab:blue")
        b = e_local.boundary()
        ax.plot(b[:, 0], b[:, 1], "r-", lw=1.5)
        ax.set_title("centred on the mean, rotated to the major axis")
        ax.set_xlabel("along major axis (m)")
        ax.set_ylabel("along minor axis (m)")
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(True, alpha=0.3)
    else:
        ax.axis("off")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def figure_sheave(runs: list[RunResult], path: Path) -> Path | None:
    """Sheave tow-point path in the x-z plane (Fig 7), one trace per run."""
    have = [r for r in runs if r.series.get("sheave") is not None and len(r.series["sheave"])]
    if not have:
        return None
    fig, ax = plt.subplots(figsize=(6, 5))
    for r in have:
        p = xz(r.series["sheave"])
        sl = _thin(len(p))
        ax.plot(p[sl, 0], p[sl, 1], "-", lw=0.6, alpha=0.7, label=r.label)
    ax.set_xlabel("sheave x displacement (m)")
    ax.set_ylabel("sheave z displacement (m)")
    ax.set_title("sheave tow point displacement")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def figure_timeseries(run: RunResult, path: Path) -> Path | None:
    """Body x, z, payout (state and setpoint) and tow-line angle against time."""
    panels = []
    body = run.series.get("towfish")
    if body is not None and len(body):
        panels.append("body")
    if run.series.get("winch") is not None or run.series.get("setpoint") is not None:
        panels.append("payout")
    if run.series.get("angle") is not None and len(run.series["angle"]):
        panels.append("angle")
    if not panels:
        return None
    fig, axes = plt.subplots(len(panels), 1, figsize=(10, 2.4 * len(panels)), sharex=True,
                             squeeze=False)
    for ax, kind in zip(axes[:, 0], panels, strict=True):
        if kind == "body":
            assert body is not None
            sl = _thin(len(body))
            ax.plot(body.t[sl], body["x"][sl] - np.nanmean(body["x"]), lw=0.7, label="x - mean")
            ax.plot(body.t[sl], body["z"][sl] - np.nanmean(body["z"]), lw=0.7, label="z - mean")
            ax.set_ylabel("body (m)")
        elif kind == "payout":
            for name, style in (("winch", "-"), ("setpoint", "--")):
                s = run.series.get(name)
                if s is not None and len(s):
                    sl = _thin(len(s))
                    ax.plot(s.t[sl], s["position"][sl], style, lw=0.7,
                            label="payout" if name == "winch" else "setpoint")
            ax.set_ylabel("payout (m)")
        else:
            s = run.series["angle"]
            sl = _thin(len(s))
            ax.plot(s.t[sl], np.degrees(s["position"][sl]), lw=0.7, label="tow-line angle")
            ax.set_ylabel("angle (deg)")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
    axes[-1, 0].set_xlabel("time (s)")
    axes[0, 0].set_title(f"{run.label}: time series")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


#: Bar order of the paper's figures; other names follow in the order given.
PAPER_ORDER = ("stationary", "none", "simplified_waterline", "rigorous_waterline",
               "simplified_sheave", "rigorous_sheave")


def _paper_order(run: RunResult) -> int:
    return PAPER_ORDER.index(run.method) if run.method in PAPER_ORDER else len(PAPER_ORDER)


def flag_mark(run: RunResult) -> str:
    """The headline mark of a flagged run, e.g. ``⚠ DAMAGED, NOT LOCKSTEP`` ("" when clean)."""
    return f"⚠ {', '.join(run.flags).upper()}" if run.flags else ""


def figure_areas(runs: list[RunResult], path: Path) -> Path | None:
    """Bar chart of ellipse areas per method with reductions vs ``none`` (Figs 10/15/18/19)."""
    order = {name: i for i, name in enumerate(scenarios(runs))}
    have = sorted((r for r in runs if r.area is not None),
                  key=lambda r: (order.get(r.scenario or "", -1), _paper_order(r)))
    if not have:
        return None
    fig, ax = plt.subplots(figsize=(max(5, 1.4 * len(have) + 2), 4.5))
    names = [r.label for r in have]
    areas = [r.area or 0.0 for r in have]
    bars = ax.bar(range(len(have)), areas,
                  color=["tab:red" if r.flags else "tab:blue" for r in have])
    for bar, r in zip(bars, have, strict=True):
        text = f"{r.area:.3g} m²"
        ref = reference_area(runs, r.scenario)
        if ref and r.method != REFERENCE_METHOD:
            change = 100.0 * ((r.area or 0.0) / ref - 1.0)  # -97 % = 97 % reduction
            text += f"\n{change:+.1f}%" if abs(change) >= 99.5 else f"\n{change:+.0f}%"
        if r.flags:
            text += "\n" + flag_mark(r)
        ax.annotate(text, (bar.get_x() + bar.get_width() / 2, bar.get_height()),
                    ha="center", va="bottom", fontsize=8)
    ax.set_xticks(range(len(have)), names, rotation=20, ha="right")
    ax.set_ylabel(f"{have[0].ellipse.coverage:.0%} ellipse area (m²)" if have[0].ellipse
                  else "ellipse area (m²)")
    ax.set_title("towed-body ellipse area per method")
    positive = [a for a in areas if a > 0]
    if positive and max(positive) > 50 * min(positive):  # areas span decades: log scale
        ax.set_yscale("log")
        ax.set_ylim(min(positive) / 3, max(positive) * 5)
    else:
        ax.set_ylim(0, max(areas) * 1.25 if max(areas) > 0 else 1)
    ax.grid(True, axis="y", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


# ------------------------------------------------------------------------------- report


def _fmt(v: float | None, digits: int = 4) -> str:
    return "–" if v is None or not math.isfinite(v) else f"{v:.{digits}g}"


def write_report(
    runs: list[RunResult],
    outdir: Path,
    *,
    scenario: str | None = None,
    coverage: float = DEFAULT_COVERAGE,
    unreadable: list[str] | None = None,
) -> Path:
    """Write ``report.md``, ``results.json`` and PNG figures into ``outdir``; path of the report.

    ``unreadable``: the recordings left out (unreadable, or without an ellipse), one line each.
    The warnings of :func:`report_warnings` come first, above the table; a flagged run's area
    carries its mark (:func:`flag_mark`) in the table and the bar chart."""
    outdir.mkdir(parents=True, exist_ok=True)
    result = results_object(runs, scenario, coverage, unreadable)
    (outdir / "results.json").write_text(json.dumps(result, indent=2), encoding="utf8")
    names = scenarios(runs)
    title = (f"mixed scenarios ({', '.join(names)})" if len(names) > 1 and not scenario
             else result["scenario"])
    lines = [f"# Towed-body motion report: {title}", ""]
    if result["warnings"] or unreadable:
        lines += ["**Read this first:**", ""]
        lines += [f"- ⚠ {w}" for w in result["warnings"]]
        lines += [f"- ⚠ left out: {u}" for u in unreadable or []]
        lines.append("")
    lines.append(
        f"Metric: area of the minimum-area ellipse holding {coverage:.0%} of the towed body's "
        "x-z positions (paper section III). Reductions are against the uncompensated run "
        f"(`{REFERENCE_METHOD}`) of the same scenario"
        + ("." if any(reference_area(runs, r.scenario) for r in runs) else
           "; there is no such run here.")
    )
    if runs:
        settle = runs[0].settle_s
        lines.append(f"The first {settle:g} s of each recording are excluded (settling).")
    lines += ["", "| run | scenario | ellipse area (m²) | reduction | body p-p x / z (m) | "
              "body RMS x / z (m) | sheave p-p x / z (m) | payout p-p (m) | samples | sim (s) | "
              "recording |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in runs:
        ref = reference_area(runs, r.scenario)
        red = (f"{100 * reduction(r.area, ref):.1f} %" if (ref and r.area is not None) else "–")
        pp = r.towfish_pp or (None, None)
        rr = r.towfish_rms or (None, None)
        sp = r.sheave_pp or (None, None)
        area = _fmt(r.area) + (f" **{flag_mark(r)}**" if r.flags else "")
        lines.append(
            f"| {r.label} | {r.scenario or '–'} | {area} | {red} | {_fmt(pp[0])} / {_fmt(pp[1])} | "
            f"{_fmt(rr[0])} / {_fmt(rr[1])} | {_fmt(sp[0])} / {_fmt(sp[1])} | "
            f"{_fmt(r.payout_pp)} | {r.samples} | {r.sim_s:.1f} | `{r.path}` |"
        )
    steady = next((r.steady for r in runs if r.steady), None)
    if steady and len(names) <= 1:
        lines += ["", "Settled tow before ship motion (from tow_sim diagnostics): "
                  f"trail {steady['trail_m']:.2f} m, depth {steady['depth_m']:.2f} m, "
                  f"top angle {steady['top_angle_deg']:.2f} deg, "
                  f"top tension {steady['top_tension_n']:.1f} N."]
    figs: list[tuple[str, Path | None]] = [
        ("Ellipse areas per run", figure_areas(runs, outdir / "areas.png")),
        ("Sheave tow-point path", figure_sheave(runs, outdir / "sheave.png")),
    ]
    used: set[str] = set()
    for i, r in enumerate(runs):
        slug = _slug(r.label)
        if slug in used:
            slug = f"{slug}_{i + 1}"
        used.add(slug)
        mark = f" ({flag_mark(r)})" if r.flags else ""
        figs.append((f"{r.label}: x-z cloud and ellipse{mark}",
                     figure_cloud(r, outdir / f"cloud_{slug}.png")))
        figs.append((f"{r.label}: time series",
                     figure_timeseries(r, outdir / f"timeseries_{slug}.png")))
    lines.append("")
    for title_, fig in figs:
        if fig is not None:
            lines += [f"## {title_}", "", f"![{title_}]({fig.name})", ""]
    problems = [p for r in runs for p in r.problems] + list(unreadable or [])
    if problems:
        lines += ["## Problems found in the recordings", ""]
        lines += [f"- {p}" for p in problems]
        lines.append("")
    report = outdir / "report.md"
    report.write_text("\n".join(lines), encoding="utf8")
    return report
