"""Preflight of a graph: build, in this process, the core of every node ``tow launch`` is about to
start, so that a scenario a node would refuse is refused here first, in one line naming the key
(:class:`~tow_common.scenario.ScenarioError`), before any process starts.

Each node builds its core from its own parameters at start (``Winch.from_params``,
``ImuToSheave.from_params``, ``Compensator.from_params``, ``ShipMotion.from_params`` and
``ImuModel.from_params``, or ``RecordedMotion.from_params`` for a bag, and tow_sim's
``SimNodeConfig``/``TowModel``/``AngleSensor``); these are the same calls on the same parameters
(``Scenario.params(node)``). Without this, a bad key was found by the node that reads it, after
the others had started, and ``tow launch`` reported it as that node's exit with its log's tail,
where ``tow batch`` refuses it at once.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from tow_bringup.batch import (
    check_winch_on_tow,
    nominal_angle_off,
    short_follower,
    with_settled_angle,
)
from tow_common.methods import node_for
from tow_common.scenario import Params, Scenario
from tow_compensation.compensator import AUTO_ANGLE, NOMINAL_KEY, Compensator
from tow_compensation.imu_to_sheave import ImuToSheave
from tow_compensation.winch import Winch
from tow_sim.angle_sensor import AngleSensor
from tow_sim.imu_model import ImuModel
from tow_sim.lockstep import SimNodeConfig
from tow_sim.recorded_motion import RecordedMotion, pose_frame_id
from tow_sim.ship_motion import ShipMotion
from tow_sim.tow_model import TowModel


@dataclass(frozen=True)
class Preflight:
    """What the preflight found: the warnings to print (each prefixed with its method) and the
    settled top angle of the scenario's tow that the nodes get for
    ``compensator.nominal_tow_angle_deg: auto`` (deg; None when no law of the graph asks for
    ``auto``, whether or not the tow was solved)."""

    warnings: list[str]
    settled_angle_deg: float | None

    def overrides(self, overrides: Params) -> Params:
        """``overrides`` (``tow launch -p``) with ``auto`` resolved to the settled angle, so that
        every node gets the float ``tow batch`` uses."""
        if self.settled_angle_deg is None:
            return overrides
        return {**overrides, NOMINAL_KEY: self.settled_angle_deg}


def check_graph(scenario: Scenario, methods: Sequence[str], *, live: bool,
                duration: float | None = None) -> Preflight:
    """Raise ScenarioError (one line, the key and value) if a node of the graph of ``methods`` on
    ``scenario`` would refuse its configuration; for a simulated graph (``live`` False) also if
    the simulated winch cannot run the settled tow (:func:`tow_bringup.batch.check_winch_on_tow`:
    it cannot hold the line, or is a drive too light for it), or if a recorded
    ship motion is shorter than the run's ``duration`` s (:meth:`RecordedMotion.check_covers`;
    None: not checked). The warnings are
    those of a law whose nominal tow angle is not the settled tow's
    (:func:`tow_bringup.batch.nominal_angle_off`) and of a rigorous law on the measured angle of
    a first link shorter than the paper's (:func:`tow_bringup.batch.short_follower`)."""
    winch = Winch.from_params(scenario.params("winch_driver"))
    ImuToSheave.from_params(scenario.params("imu_to_sheave"))
    law_params = {m: scenario.params(node_for(m)) for m in methods}
    auto = any(p.get(NOMINAL_KEY) == AUTO_ANGLE for p in law_params.values())
    model = TowModel.from_params(scenario.params("tow_sim")) if auto or not live else None
    steady = None if model is None else model.settle()
    settled = None if steady is None else steady.top_angle_deg
    # (without a settled tow no law asks for auto: its parameters are used as they are)
    laws = [Compensator.from_params(p if settled is None else with_settled_angle(p, settled), m)
            for m, p in law_params.items()]
    resolved = settled if auto else None
    if live:  # the ship's sensors drive a live graph: no simulator, no ship_motion
        return Preflight([], resolved)
    motion = scenario.params("ship_motion")
    if motion.get("motion.type") == "bag":
        recorded = RecordedMotion.from_params(
            motion, base=scenario.source, frame_id=pose_frame_id(scenario.params("imu_to_sheave")))
        if duration is not None:
            recorded.check_covers(duration)
    else:
        ShipMotion.from_params(motion)
        ImuModel.from_params(motion)
    sim = scenario.params("tow_sim")
    step = SimNodeConfig.from_params(sim).step_period
    AngleSensor.from_params(sim)
    assert model is not None and steady is not None and settled is not None
    check_winch_on_tow(winch, model, steady.top_tension_n, step)
    warnings = [f"{law.method}: {line}" for law in laws
                for line in nominal_angle_off(law.config, settled)]
    warnings += [f"{m}: {line}" for m in methods if (line := short_follower(scenario, m))]
    if model.mesh_warning:  # sim.mesh_check: false let a coarse mesh run
        warnings.append(f"tow_sim: {model.mesh_warning}")
    return Preflight(warnings, resolved)
