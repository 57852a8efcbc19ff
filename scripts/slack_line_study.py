"""Slack line or the chain's numerics? A batch run's tow point and payout replayed into MoorDyn.

For each case: ``tow batch``'s run (``tow_bringup.batch.simulate``) is recorded step by step (the
tow-point position and payout handed to ``TowModel.step``, the first link's step-mean tension
``TowModel.top_link_mean_tension`` and the turbulence velocity); then the same tow point and payout
are played open loop into (a) the rigid chain again and (b) MoorDyn (``tow_sim.moordyn_reference``,
elastic segments that carry no compression), both on the same case changed where MoorDyn needs
it: the tow point ``height`` m under the surface (MoorDyn has no partial submergence) and, for the
flume, no buffeting or joint damping, a monofilament's EA (3 GPa) and the turbulence's uniform
velocity ``u'(t)`` moved into the tow point (``-int u' dt``; equivalent but for the frame's
inertia). MoorDyn's line length follows the payout (``SetLineUnstretchedLength``). A MoorDyn
segment is *slack* when it is shorter than its unstretched length by more than 0.1 % (the settled
stretch is 0.004-0.04 %). Printed per case: the chain's negative steps and their runs, how many
of them fall within a step of a MoorDyn slack segment, MoorDyn's slack runs and its least top
tension, and the runs the slack measure (``tow_sim.slack``) keeps. Results: docs/simulator.md,
"Slack line".

    PYTHONPATH=src .venv/bin/python scripts/slack_line_study.py [--duration 15]
"""

from __future__ import annotations

import argparse
import ctypes
import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from tow_bringup import batch
from tow_common.scenario import load_scenario
from tow_sim import tow_model
from tow_sim.moordyn_reference import MoorDynReference
from tow_sim.slack import SlackLog
from tow_sim.tow_config import TowConfig

SLACK_STRAIN = -1e-3  # a MoorDyn segment this much shorter than its unstretched length is slack
NYLON_E_PA = 3.0e9  # monofilament's Young's modulus, Pa (order of magnitude)
SUBSAMPLES = 5  # MoorDyn strains sampled this many times a step
#: moordyn's SetLineUnstretchedLength(Vel) return None without a reference of their own (each call
#: takes one of None's: -1000 for 1000 calls, moordyn 2.x on CPython 3.11, whose None is not
#: immortal; Close and SetVerbosity a few more), which crashed the interpreter ("none_dealloc")
#: after enough calls. Each such call here gives None a reference back that is never released.
def _give_none_back(count: int) -> None:
    for _ in range(count):
        ctypes.pythonapi.Py_IncRef(ctypes.py_object(None))

FLUME = {"body.buffeting.enabled": False, "cable.joint_damping": 0.0}
CASES: list[tuple[str, str, float, dict[str, Any], bool]] = [
    # scenario, method, tow point height above the surface (m), changes, turbulence to the track
    ("preliminary", "simplified_waterline", -1.0, {}, False),
    ("preliminary_winch_undersized", "simplified_sheave", -1.0, {}, False),
    ("deep_tow", "rigorous_sheave", -1.0, {}, False),
    ("flume_stationary", "none", -0.02, FLUME, True),
    ("flume_46cm", "none", -0.02, FLUME, True),
]


@dataclass
class Recorder:
    """Every ``TowModel.step`` of a run: end time, tow point, payout, step mean, turbulence."""

    rows: list[tuple[float, ...]] = field(default_factory=list)

    def install(self) -> Any:
        original = tow_model.TowModel.step
        rows = self.rows

        def step(model: Any, t_end: Any, position: Any, velocity: Any, payout: Any,
                 rate: Any) -> None:
            original(model, t_end, position, velocity, payout, rate)
            rows.append((float(t_end), *map(float, position), float(payout),
                         model.top_link_mean_tension, *model._turb.velocity.tolist()))

        tow_model.TowModel.step = step  # type: ignore[method-assign]
        return original


def runs(mask: np.ndarray, t: np.ndarray) -> list[tuple[float, int]]:
    """Runs of True: (end time of the first step, steps)."""
    idx = np.flatnonzero(mask)
    if not idx.size:
        return []
    return [(round(float(t[g[0]]), 2), len(g))
            for g in np.split(idx, np.flatnonzero(np.diff(idx) > 1) + 1)]


def kept(t: np.ndarray, mean: np.ndarray, slack: np.ndarray) -> str:
    """The episodes ``tow_sim.slack`` keeps (after 0.1 s), and how many of them have a MoorDyn
    slack segment at one of their steps or a step either side."""
    log = SlackLog()
    prev = 0.0
    for te, m in zip(t, mean, strict=True):
        log.add(prev, te, m if te > 0.1 else 1.0)
        prev = te
    episodes = log.so_far()
    hit = sum(bool(slack[(t > e.start_s - 0.015) & (t < e.end_s + 0.015)].any()) for e in episodes)
    return f"{len(episodes)}, {hit} with MoorDyn slack"


def study(scenario: str, method: str, height: float, changes: dict[str, Any], turbulence: bool,
          duration: float) -> None:
    rec = Recorder()
    original = rec.install()
    try:
        steady, _ = batch.simulate(load_scenario(scenario), method, duration)
        rows = np.array(rec.rows)
        rec.rows.clear()
        t, track, payout = rows[:, 0], rows[:, 1:4].copy(), rows[:, 4]
        batch_mean = rows[:, 5] / steady["top_tension_n"]
        p = {k: v for k, v in load_scenario(scenario).all_params().items()
             if not k.startswith(("motion.", "winch.", "compensator."))}
        p.update(changes)
        p["sheave.height_above_waterline"] = height
        if turbulence:  # u' uniform: the tow point moves by -int u' dt in a steady flow
            span = np.diff(np.concatenate([[0.0], t]))
            u = np.vstack([np.zeros(3), rows[:, 6:9]])
            track -= np.cumsum(0.5 * (u[1:] + u[:-1]) * span[:, None], axis=0)
            p["flow.turbulence.intensity"] = 0.0
        chain = tow_model.TowModel.from_params(p)
        settled = chain.steady.top_tension_n
        last_t, last_payout = 0.0, 0.0
        for te, pos, out in zip(t, track, payout, strict=True):
            chain.step(te, pos, np.zeros(3), out, (out - last_payout) / (te - last_t))
            last_t, last_payout = te, out
        chain_mean = np.array([r[5] for r in rec.rows]) / settled
    finally:
        tow_model.TowModel.step = original  # type: ignore[method-assign]
    cfg = TowConfig.from_params(p)
    ea = NYLON_E_PA * cfg.area if turbulence else None
    axial = 2.0 * math.sqrt((ea or 2.1e11 * cfg.area) / (cfg.link_length ** 2 * cfg.mass_per_length))
    dt = min(2e-3 if cfg.length > 500 else 2e-4, 0.5 / axial)
    wall = time.perf_counter()
    _give_none_back(16)  # Create, SetVerbosity, Close
    with MoorDynReference.from_params(p, ea=ea, dt=dt) as md:
        ref = md.settle(max_time=8000.0, tol=1e-4, chunk=5.0 if cfg.length > 500 else 1.0)
        start, n = md.t, cfg.links
        least_strain, top = np.empty(t.size), np.empty(t.size)
        last_t, last_payout, last_pos = 0.0, 0.0, np.asarray(cfg.sheave_offset, float)
        for k, (te, pos, out) in enumerate(zip(t, track, payout, strict=True)):
            rate = (out - last_payout) / (te - last_t)
            strain, tension = math.inf, 0.0
            for j in range(1, SUBSAMPLES + 1):
                f = j / SUBSAMPLES
                length = cfg.length + last_payout + f * (out - last_payout)
                md._md.SetLineUnstretchedLength(md._line, length)
                md._md.SetLineUnstretchedLengthVel(md._line, rate)
                _give_none_back(2)
                md.step(start + last_t + f * (te - last_t), last_pos + f * (pos - last_pos))
                nodes = np.array([md._md.GetLineNodePos(md._line, i) for i in range(n + 1)])
                seg = np.linalg.norm(np.diff(nodes, axis=0), axis=1) / (length / n) - 1.0
                strain = min(strain, float(seg.min()))
                tension += md.segment_tension / SUBSAMPLES
            least_strain[k], top[k] = strain, tension
            last_t, last_payout, last_pos = te, out, pos
    late = t > 0.1
    slack = least_strain < SLACK_STRAIN
    near = slack | np.roll(slack, 1) | np.roll(slack, -1)
    print(f"== {scenario}/{method} (tow point {height:g} m, {changes or ''}"
          f"{' turbulence in the track' if turbulence else ''}), {duration:g} s: settled top "
          f"tension batch {steady['top_tension_n']:.4g} N, chain {settled:.4g} N, MoorDyn "
          f"{ref.top_tension_n:.4g} N (MoorDyn dt {dt:.1e} s, {time.perf_counter() - wall:.0f} s)")
    for label, mean in (("batch", batch_mean), ("chain replay", chain_mean)):
        neg = (mean < 0) & late
        print(f"  {label:12s}: {int(neg.sum())} negative steps, {int((neg & near).sum())} within a "
              f"step of a MoorDyn slack segment; least {mean[late].min():.3g} of the settled; "
              f"episodes kept: {kept(t, mean * settled, slack)}; runs {runs(neg, t)[:10]}")
    print(f"  MoorDyn: slack (strain < {SLACK_STRAIN:g}) at {int((slack & late).sum())} steps, runs "
          f"{runs(slack & late, t)[:10]}; least step-mean top tension "
          f"{top[late].min() / ref.top_tension_n:.3f} of the settled")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=15.0)
    parser.add_argument("--case", type=int, action="append", help="index into CASES")
    args = parser.parse_args()
    for i, case in enumerate(CASES):
        if args.case is None or i in args.case:
            study(*case, duration=args.duration)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
