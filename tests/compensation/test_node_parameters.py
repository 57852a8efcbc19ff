"""The scenario keys as ROS parameters of real nodes (subprocesses), through the parameter services.

A node started with ``-p scenario:=preliminary`` (as ``tow launch`` starts it) lists its whole
configuration with descriptions and ranges; ``set_parameters`` refuses a wrong type, an
out-of-range value, a read-only key and an unknown name with a reason naming key and value, and
applies a live-tunable key, which changes what the node does and shows on ``/diagnostics``.
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
from collections.abc import Iterator
from importlib import resources
from typing import Any

import pytest

from ros_harness import ProbeNode, tow_node
from tow_common.middleware import apply_host_only

apply_host_only()

from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from geometry_msgs.msg import Vector3Stamped  # noqa: E402
from rcl_interfaces.msg import Parameter as ParameterMsg  # noqa: E402
from rcl_interfaces.msg import ParameterType  # noqa: E402
from rcl_interfaces.srv import (  # noqa: E402
    DescribeParameters,
    GetParameters,
    ListParameters,
    SetParameters,
)
from rclpy.parameter import Parameter  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from tow_common.node_runtime import STREAM_QOS, seconds_to_stamp, stamp_to_seconds  # noqa: E402
from tow_common.scenario import load_scenario  # noqa: E402

pytestmark = pytest.mark.ros

SERVICE_TIMEOUT = 30.0  # s: a loaded machine may take long to start a node and match its services


class ParamProbe(ProbeNode):
    """Parameter-service clients for one node, plus its /diagnostics and the stream topics."""

    def __init__(self, node_name: str) -> None:
        super().__init__("param_probe")
        self.target = node_name
        n = self.node
        self.list_client = n.create_client(ListParameters, f"/{node_name}/list_parameters")
        self.get_client = n.create_client(GetParameters, f"/{node_name}/get_parameters")
        self.describe_client = n.create_client(DescribeParameters, f"/{node_name}/describe_parameters")
        self.set_client = n.create_client(SetParameters, f"/{node_name}/set_parameters")
        self.diagnostics: list[Any] = []  # DiagnosticStatus of the target node
        n.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, 10)

    def _on_diag(self, msg: DiagnosticArray) -> None:
        self.diagnostics += [s for s in msg.status if s.name.startswith(f"{self.target}: ")]

    def call(self, client: Any, request: Any) -> Any:
        assert self.spin_until(client.service_is_ready, SERVICE_TIMEOUT), f"{client.srv_name} not up"
        future = client.call_async(request)
        assert self.spin_until(future.done, SERVICE_TIMEOUT), f"{client.srv_name}: no answer"
        return future.result()

    def names(self) -> list[str]:
        return list(self.call(self.list_client, ListParameters.Request()).result.names)

    def values(self, names: list[str]) -> dict[str, Any]:
        reply = self.call(self.get_client, GetParameters.Request(names=names))
        return {n: Parameter.from_parameter_msg(ParameterMsg(name=n, value=v)).value
                for n, v in zip(names, reply.values, strict=True)}

    def describe(self, names: list[str]) -> dict[str, Any]:
        reply = self.call(self.describe_client, DescribeParameters.Request(names=names))
        return dict(zip(names, reply.descriptors, strict=True))

    def set(self, name: str, value: Any) -> Any:
        """The SetParametersResult of setting ``name`` to ``value``."""
        msg = Parameter(name, value=value).to_parameter_msg()
        return self.call(self.set_client, SetParameters.Request(parameters=[msg])).results[0]

    def change_reported(self, key: str, value: str) -> bool:
        return any(s.name == f"{self.target}: parameters" and s.level == b"\x00"
                   and {kv.key: kv.value for kv in s.values}.get("key") == key
                   and {kv.key: kv.value for kv in s.values}.get("value") == value
                   for s in self.diagnostics)


@pytest.fixture
def winch_probe(ros_domain: int) -> Iterator[ParamProbe]:
    p = ParamProbe("winch_driver")
    try:
        yield p
    finally:
        p.close()


def test_scenario_node_lists_its_configuration_with_descriptors(winch_probe: ParamProbe) -> None:
    p = winch_probe
    with tow_node("winch_driver", "scenario:=preliminary"):
        names = p.names()
        scenario = load_scenario("preliminary").params("winch_driver")
        # every key of the scenario, and the keys the driver reads by default, are parameters
        missing = set(scenario) - set(names)
        assert not missing, f"scenario keys not listed: {sorted(missing)}"
        used = {"winch.kp", "winch.kd", "winch.rate_max", "winch.setpoint_timeout", "winch.state_rate",
                "winch.encoder_counts_per_rev", "winch.payout_max", "input.max_rate", "scenario"}
        assert used <= set(names), sorted(used - set(names))
        values = p.values(["winch.model", "cable.length", "winch.kp", "winch.rate_max", "scenario",
                           "sheave.offset", "winch.encoder_counts_per_rev"])
        assert values["winch.model"] == "ideal"  # from the scenario
        assert values["cable.length"] == 40.0
        assert values["winch.kp"] == pytest.approx(0.0067)  # in effect: gain set table3
        assert values["winch.rate_max"] == 5.0  # the schema default
        assert values["scenario"] == "preliminary"
        assert list(values["sheave.offset"]) == [-5.5, 0.0, 2.5]
        assert values["winch.encoder_counts_per_rev"] == 720

        desc = p.describe(names)
        for name in names:
            if name != "start_type_description_service":
                assert desc[name].description, f"{name} has no description"
        kp = desc["winch.kp"]
        assert "duty/count" in kp.description and not kp.read_only
        assert kp.floating_point_range[0].from_value == 0.0
        assert kp.type == ParameterType.PARAMETER_DOUBLE
        assert desc["winch.rate_max"].read_only and "[m/s]" in desc["winch.rate_max"].description
        assert "> 0" in desc["winch.rate_max"].additional_constraints
        assert desc["winch.encoder_counts_per_rev"].integer_range[0].from_value == 1
        assert "one of: dc_motor, ideal" in desc["winch.model"].additional_constraints
        assert desc["winch.model"].read_only
        assert "does not read" in desc["body.mass"].description  # given, not read by the driver
        assert desc["use_sim_time"].read_only


def test_params_file_and_scenario_list_the_same_keys(winch_probe: ParamProbe) -> None:
    p = winch_probe
    with tow_node("winch_driver", "scenario:=preliminary"):
        from_scenario = set(p.names())
    path = str(resources.files("tow_common") / "scenarios" / "preliminary.yaml")
    cmd = [sys.executable, "-m", "tow_bringup.cli", "node", "winch_driver",
           "--ros-args", "--params-file", path]
    proc = subprocess.Popen(cmd, env=dict(os.environ), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    q = ParamProbe("winch_driver")  # fresh clients: none matched to the stopped node's services
    try:
        from_file = set(q.names())
        assert from_file == from_scenario - {"scenario"}
        desc = q.describe(["winch.model", "winch.kp", "cable.links"])
        assert desc["winch.model"].read_only and desc["winch.model"].description
        assert not desc["winch.kp"].read_only
        assert desc["cable.links"].integer_range[0].from_value == 1
        assert not q.set("winch.kp", "banana").successful
    finally:
        q.close()
        proc.send_signal(signal.SIGINT)
        proc.wait(15)


def test_set_parameters_refuses_bad_values_with_a_reason(winch_probe: ParamProbe) -> None:
    p = winch_probe
    with tow_node("winch_driver", "scenario:=preliminary"):
        wrong = p.set("winch.kp", "banana")
        assert not wrong.successful
        assert "winch.kp" in wrong.reason and "banana" in wrong.reason, wrong.reason
        low = p.set("winch.kp", -0.5)
        assert not low.successful
        assert "winch.kp" in low.reason and "-0.5" in low.reason, low.reason
        negative_int = p.set("winch.kd", -1)  # an integer passes the float range: the getter refuses it
        assert not negative_int.successful
        assert "winch.kd" in negative_int.reason and "negative" in negative_int.reason, negative_int.reason
        read_only = p.set("winch.model", "dc_motor")
        assert not read_only.successful and "read-only" in read_only.reason
        assert "winch.model" in read_only.reason
        no_effect = p.set("winch.kp", 0.01)  # a valid gain the ideal winch has no loop for
        assert not no_effect.successful and "no effect with winch.model ideal" in no_effect.reason, \
            no_effect.reason
        unknown = p.set("winch.kpp", 0.01)
        assert not unknown.successful and "did you mean winch.kp" in unknown.reason, unknown.reason
        assert p.values(["winch.kp", "winch.kd", "winch.model"]) == {
            "winch.kp": pytest.approx(0.0067), "winch.kd": pytest.approx(0.00049), "winch.model": "ideal"}
        assert "winch.kpp" not in p.names()


class WinchProbe(ParamProbe):
    """Publishes sim-time setpoints, collects ``/winch/state`` by stamp."""

    def __init__(self) -> None:
        super().__init__("winch_driver")
        self.pub_sp = self.node.create_publisher(JointState, "/winch/setpoint", STREAM_QOS)
        self.states: dict[float, float] = {}
        self.node.create_subscription(JointState, "/winch/state", self._on_state, STREAM_QOS)

    def _on_state(self, msg: JointState) -> None:
        self.states[round(stamp_to_seconds(msg.header.stamp), 6)] = float(msg.position[0])

    def run(self, position: float, stamps: list[float]) -> list[float]:
        """Send one setpoint per stamp (s), wait for each state; the payouts (m)."""
        for t in stamps:
            msg = JointState()
            msg.header.stamp = seconds_to_stamp(t)
            msg.name, msg.position, msg.velocity = ["winch"], [position], [0.0]
            self.pub_sp.publish(msg)
            assert self.spin_until(lambda t=t: round(t, 6) in self.states, 15.0), f"no state at {t}"
        return [self.states[round(t, 6)] for t in stamps]


def test_live_gain_is_applied_and_reported(ros_domain: int) -> None:
    p = WinchProbe()
    try:
        # Simulated time, data-driven: each setpoint advances the DC-motor plant to its stamp, so
        # the response does not depend on how busy the machine is. With both gains 0 the drive
        # gets no voltage and the drum does not turn; with the paper's kp it follows the setpoint.
        with tow_node("winch_driver", "scenario:=preliminary", "use_sim_time:=true", "winch.model:=dc_motor",
                      "winch.kp:=0.0", "winch.kd:=0.0"):
            assert p.spin_until(lambda: p.pub_sp.get_subscription_count() > 0, SERVICE_TIMEOUT)
            before = p.run(0.02, [0.01 * k for k in range(1, 31)])
            assert before == [0.0] * 30
            result = p.set("winch.kp", 0.0067)
            assert result.successful, result.reason
            assert p.values(["winch.kp"])["winch.kp"] == 0.0067
            after = p.run(0.02, [0.01 * k for k in range(31, 131)])
            assert after[-1] == pytest.approx(0.02, abs=0.002), after[-10:]
            assert p.spin_until(lambda: p.change_reported("winch.kp", "0.0067"), 5.0), \
                [(s.name, s.message) for s in p.diagnostics]
            # a gain that would make the loop oscillate is refused, with the gain that would not
            unstable = p.set("winch.kp", 1.0)
            assert not unstable.successful and "unstable" in unstable.reason, unstable.reason
            assert "stable for winch.kp below" in unstable.reason, unstable.reason
            assert p.values(["winch.kp"])["winch.kp"] == 0.0067
    finally:
        p.close()


class CompensatorProbe(ParamProbe):
    """Publishes sim-time sheave samples, collects the setpoints by stamp."""

    def __init__(self, node_name: str) -> None:
        super().__init__(node_name)
        self.pub_disp = self.node.create_publisher(Vector3Stamped, "/sheave/displacement", STREAM_QOS)
        self.pub_vel = self.node.create_publisher(Vector3Stamped, "/sheave/velocity", STREAM_QOS)
        self.payouts: dict[float, float] = {}
        self.node.create_subscription(JointState, "/winch/setpoint", self._on_setpoint, STREAM_QOS)

    def _on_setpoint(self, msg: JointState) -> None:
        self.payouts[round(stamp_to_seconds(msg.header.stamp), 6)] = float(msg.position[0])

    def sample(self, t: float, d: tuple[float, float, float]) -> float:
        for pub, xyz in ((self.pub_vel, (0.0, 0.0, 0.0)), (self.pub_disp, d)):
            msg = Vector3Stamped()
            msg.header.stamp = seconds_to_stamp(t)
            msg.header.frame_id = "seakeeping"
            msg.vector.x, msg.vector.y, msg.vector.z = xyz
            pub.publish(msg)
        assert self.spin_until(lambda: round(t, 6) in self.payouts, 15.0), f"no setpoint at {t}"
        return self.payouts[round(t, 6)]


def test_live_nominal_tow_angle_changes_the_setpoint(ros_domain: int) -> None:
    p = CompensatorProbe("simplified_sheave")
    d = (0.1, 0.0, 0.2)
    try:
        with tow_node("simplified_sheave", "scenario:=preliminary", "use_sim_time:=true",
                      "compensator.hold_ramp_time:=0.0"):
            assert p.spin_until(lambda: p.pub_disp.get_subscription_count() > 0, SERVICE_TIMEOUT)
            th = math.radians(30.7)
            assert p.sample(0.01, d) == pytest.approx(d[0] * math.cos(th) + d[2] * math.sin(th), abs=1e-9)
            zero = p.set("compensator.nominal_tow_angle_deg", 0.0)  # in the range's edge: the core refuses
            assert not zero.successful and "nominal_tow_angle_deg" in zero.reason and "0.0" in zero.reason
            steep = p.set("compensator.nominal_tow_angle_deg", 95.0)
            assert not steep.successful and "95.0" in steep.reason
            ok = p.set("compensator.nominal_tow_angle_deg", 60)  # an integer, as a scenario may give it
            assert ok.successful, ok.reason
            th = math.radians(60.0)
            assert p.sample(0.02, d) == pytest.approx(d[0] * math.cos(th) + d[2] * math.sin(th), abs=1e-9)
            assert p.spin_until(lambda: p.change_reported("compensator.nominal_tow_angle_deg", "60"), 5.0)
            assert not p.set("compensator.stale_timeout", 1.0).successful  # read-only
    finally:
        p.close()
