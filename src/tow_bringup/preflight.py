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

from tow_bringup.batch import nominal_angle_off
from tow_common.methods import node_for
from tow_common.scenario import Scenario
from tow_compensation.compensator import Compensator
from tow_compensation.imu_to_sheave import ImuToSheave
from tow_compensation.winch import Winch
from tow_sim.angle_sensor import AngleSensor
from tow_sim.imu_model import ImuModel
from tow_sim.lockstep import SimNodeConfig
from tow_sim.recorded_motion import RecordedMotion
from tow_sim.ship_motion import ShipMotion
from tow_sim.tow_model import TowModel


def check_graph(scenario: Scenario, methods: Sequence[str], *, live: bool) -> list[str]:
    """Raise ScenarioError (one line, the key and value) if a node of the graph of ``methods`` on
    ``scenario`` would refuse its configuration; for a simulated graph (``live`` False) also if
    the simulated winch cannot hold the settled tow (:meth:`Winch.check_holds`). Returns the
    warnings to print: a law whose nominal tow angle is not the settled tow's
    (:func:`tow_bringup.batch.nominal_angle_off`), each prefixed with its method."""
    winch = Winch.from_params(scenario.params("winch_driver"))
    ImuToSheave.from_params(scenario.params("imu_to_sheave"))
    laws = [Compensator.from_params(scenario.params(node_for(method)), method) for method in methods]
    if live:  # the ship's sensors drive a live graph: no simulator, no ship_motion
        return []
    motion = scenario.params("ship_motion")
    if motion.get("motion.type") == "bag":
        RecordedMotion.from_params(motion, base=scenario.source)
    else:
        ShipMotion.from_params(motion)
        ImuModel.from_params(motion)
    sim = scenario.params("tow_sim")
    SimNodeConfig.from_params(sim)
    AngleSensor.from_params(sim)
    steady = TowModel.from_params(sim).settle()
    winch.check_holds(steady.top_tension_n)
    return [f"{law.method}: {line}" for law in laws
            for line in nominal_angle_off(law.config, steady.top_angle_deg)]
