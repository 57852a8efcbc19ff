"""``tow foxglove``: the graph's topics, live, in Foxglove (the Foxglove SDK's WebSocket server).

The server speaks the Foxglove WebSocket protocol (``foxglove.websocket.v1``); foxglove-sdk 0.30
accepts it under its current subprotocol name only, ``foxglove.sdk.v1``, as the Foxglove app
and foxglove_bridge 3.x do (a client that offers only the legacy name is refused, HTTP 400).

An rclpy node (``foxglove_bridge``) subscribes to the topics of :data:`TOPICS` and re-publishes
every message, as the CDR bytes it received, on a Foxglove channel of the same name with its ROS 2
message definition as the schema (``ros2msg`` schema encoding, ``cdr`` message encoding), so
Foxglove decodes, plots and shows them as it does a ROS 2 bag: the plots take any field
(``/winch/setpoint.position[0]``), the 3D panel draws the ``/tow/cable`` Marker and the poses, the
diagnostics panels read ``/diagnostics``. It also publishes ``/tow/scene``, a ``foxglove.SceneUpdate``
built from the newest cable, ship and towfish samples: the cable as a line, the sheave and the body
as spheres, the hull as a box, in frame ``seakeeping``.

The server binds 127.0.0.1 unless ``--host`` says otherwise (default port 8765); DDS stays
host-only as everywhere in the project (``tow_common.middleware``). ``tow launch --foxglove [PORT]``
runs this bridge inside the graph it starts; ``tow foxglove`` serves a graph that is already
running on the environment's ``ROS_DOMAIN_ID``. Open it in the Foxglove app with "Open connection"
-> Foxglove WebSocket -> ``ws://localhost:8765`` and import ``docs/foxglove/towcomp_layout.json``.
"""

from __future__ import annotations

import argparse
import errno
import math
import socket
import sys
from collections.abc import Sequence
from typing import Any

from tow_common.errors import TowError
from tow_common.middleware import apply_host_only
from tow_common.ros_cdr import CdrError, decode_pose_stamped
from tow_common.stop_signal import install_stop_signal_handlers

#: Default WebSocket port (Foxglove's own default) and host (this machine only).
DEFAULT_PORT = 8765
DEFAULT_HOST = "127.0.0.1"
#: Topic -> ROS 2 type re-published as it is (``ros2msg`` schema, CDR payload).
TOPICS: dict[str, str] = {
    "/ship/pose": "geometry_msgs/msg/PoseStamped",
    "/sheave/displacement": "geometry_msgs/msg/Vector3Stamped",
    "/sheave/velocity": "geometry_msgs/msg/Vector3Stamped",
    "/winch/setpoint": "sensor_msgs/msg/JointState",
    "/winch/state": "sensor_msgs/msg/JointState",
    "/tow/angle": "sensor_msgs/msg/JointState",
    "/towfish/pose": "geometry_msgs/msg/PoseStamped",
    "/tow/cable": "visualization_msgs/msg/Marker",
    "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
}
#: The derived 3D scene (``foxglove.SceneUpdate``, protobuf) and its frame.
SCENE_TOPIC = "/tow/scene"
SCENE_FRAME = "seakeeping"
#: Subscription depth: a viewer may drop samples, never hold the graph up (best effort, volatile).
DEPTH = 100


class FoxgloveError(TowError, RuntimeError):
    """The Foxglove server cannot be started (SDK missing, port in use, bad host); one line."""


def require_sdk() -> Any:
    """The ``foxglove`` module, or a one-line :class:`FoxgloveError` saying how to install it."""
    try:
        import foxglove
    except ImportError as exc:
        raise FoxgloveError(
            "foxglove-sdk is not installed; install the pinned tree: pip install -r requirements.lock "
            "(or pip install foxglove-sdk==0.30.3)"
        ) from exc
    return foxglove


def check_port(host: str, port: int) -> None:
    """Raise :class:`FoxgloveError` if ``host:port`` cannot be bound now (in use, bad host or port)."""
    if not 0 <= port <= 65535:
        raise FoxgloveError(f"Foxglove port {port} is outside 0-65535")
    try:
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)
    except OSError as exc:
        raise FoxgloveError(f"Foxglove host {host!r} cannot be resolved: {exc.strerror or exc}") from exc
    family, kind, proto, _name, address = infos[0]
    with socket.socket(family, kind, proto) as probe:
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # as the server binds
        try:
            probe.bind(address)
        except OSError as exc:
            if exc.errno == errno.EADDRINUSE:
                raise FoxgloveError(f"Foxglove port {port} on {host} is in use; choose another with "
                                    "--port (tow launch: --foxglove PORT)") from exc
            raise FoxgloveError(f"cannot bind the Foxglove server to {host}:{port}: "
                                f"{exc.strerror or exc}") from exc


def start_server(host: str, port: int) -> Any:
    """Start the SDK's WebSocket server on ``host:port``; errors as one-line :class:`FoxgloveError`."""
    foxglove = require_sdk()
    check_port(host, port)
    try:
        return foxglove.start_server(name="towcomp", host=host, port=port)
    except RuntimeError as exc:  # the SDK's FoxgloveError: a bind that failed after the check
        raise FoxgloveError(f"cannot start the Foxglove server on {host}:{port}: {exc}") from exc


def ros2msg_schema(msgtype: str) -> bytes:
    """The ROS 2 message definition of ``msgtype`` with its dependencies, as rosbag2 stores it."""
    from rosbags.typesys import Stores, get_typestore

    text, _digest = get_typestore(Stores.ROS2_JAZZY).generate_msgdef(msgtype, ros_version=2)
    return text.encode()


class SceneBuilder:
    """Turns the newest ship pose, towfish pose and cable marker into one ``foxglove.SceneUpdate``.

    Sizes follow the tow's span (sheave to body), so the flume rig and the ship-scale tow both read
    well: the sheave a sphere of 3 % of the span, the body 5 %, the hull a box from the ship's CG
    to the sheave and as far forward.
    """

    def __init__(self) -> None:
        self.ship: tuple[tuple[float, float, float], tuple[float, float, float, float]] | None = None
        self.body: tuple[float, float, float] | None = None

    def scene(self, cable: Sequence[tuple[float, float, float]]) -> Any:
        """The scene for a cable polyline (sheave first, body last); None with fewer than 2 points."""
        if len(cable) < 2:
            return None
        from foxglove.messages import (
            Color,
            CubePrimitive,
            LinePrimitive,
            LinePrimitiveLineType,
            Point3,
            Pose,
            Quaternion,
            SceneEntity,
            SceneUpdate,
            SpherePrimitive,
            Vector3,
        )

        sheave = cable[0]
        body = self.body or cable[-1]
        span = max(math.dist(sheave, body), 1e-3)

        def pose(p: Sequence[float], q: Sequence[float] = (0.0, 0.0, 0.0, 1.0)) -> Any:
            return Pose(position=Vector3(x=p[0], y=p[1], z=p[2]),
                        orientation=Quaternion(x=q[0], y=q[1], z=q[2], w=q[3]))

        def ball(p: Sequence[float], size: float, color: Any) -> Any:
            return SpherePrimitive(pose=pose(p), size=Vector3(x=size, y=size, z=size), color=color)

        entities = [
            SceneEntity(frame_id=SCENE_FRAME, id="cable", lines=[LinePrimitive(
                type=LinePrimitiveLineType.LineStrip, pose=pose((0.0, 0.0, 0.0)), thickness=2.0,
                scale_invariant=True, points=[Point3(x=x, y=y, z=z) for x, y, z in cable],
                color=Color(r=0.9, g=0.9, b=0.2, a=1.0))]),
            SceneEntity(frame_id=SCENE_FRAME, id="sheave",
                        spheres=[ball(sheave, 0.03 * span, Color(r=1.0, g=0.4, b=0.1, a=1.0))]),
            SceneEntity(frame_id=SCENE_FRAME, id="towfish",
                        spheres=[ball(body, 0.05 * span, Color(r=0.2, g=0.6, b=1.0, a=1.0))]),
        ]
        if self.ship is not None:
            position, orientation = self.ship
            length = max(2.0 * abs(sheave[0] - position[0]), 0.1 * span)
            entities.append(SceneEntity(frame_id=SCENE_FRAME, id="ship", cubes=[CubePrimitive(
                pose=pose(position, orientation),
                size=Vector3(x=length, y=0.3 * length, z=max(0.1 * length, abs(sheave[2] - position[2]))),
                color=Color(r=0.7, g=0.7, b=0.75, a=0.6))]))
        return SceneUpdate(entities=entities)


def _message_class(msgtype: str) -> Any:
    """The rclpy message class of ``pkg/msg/Name``."""
    import importlib

    package, _msg, name = msgtype.split("/")
    return getattr(importlib.import_module(f"{package}.msg"), name)


def make_bridge_node() -> Any:
    """The rclpy node that re-publishes :data:`TOPICS` and ``/tow/scene`` on Foxglove channels.

    ``rclpy`` must be initialised; the Foxglove server (if any) is started by the caller, and the
    channels are advertised to it as they are made.
    """
    import foxglove
    from foxglove.channels import SceneUpdateChannel
    from rclpy.node import Node
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from rclpy.serialization import deserialize_message
    from visualization_msgs.msg import Marker

    node = Node("foxglove_bridge")
    qos = QoSProfile(depth=DEPTH, reliability=ReliabilityPolicy.BEST_EFFORT,
                     durability=DurabilityPolicy.VOLATILE)
    scene_channel = SceneUpdateChannel(SCENE_TOPIC)
    builder = SceneBuilder()
    keep: list[Any] = [scene_channel]

    for topic, msgtype in TOPICS.items():
        schema = foxglove.Schema(name=msgtype, encoding="ros2msg", data=ros2msg_schema(msgtype))
        channel = foxglove.Channel(topic, schema=schema, message_encoding="cdr")
        keep.append(channel)

        def forward(data: bytes, channel: Any = channel, topic: str = topic) -> None:
            channel.log(bytes(data))
            try:
                if topic == "/ship/pose":
                    fields = decode_pose_stamped(data)
                    builder.ship = (fields.position, fields.orientation)
                elif topic == "/towfish/pose":
                    builder.body = decode_pose_stamped(data).position
                elif topic == "/tow/cable":
                    marker = deserialize_message(bytes(data), Marker)
                    scene = builder.scene([(p.x, p.y, p.z) for p in marker.points])
                    if scene is not None:
                        scene_channel.log(scene)
            except (CdrError, ValueError, TypeError) as exc:  # a bad sample: say so, keep serving
                node.get_logger().warning(f"{topic}: sample not drawn in {SCENE_TOPIC}: {exc}",
                                          throttle_duration_sec=5.0)

        node.create_subscription(_message_class(msgtype), topic, forward, qos, raw=True)
    node._tow_foxglove_channels = keep  # type: ignore[attr-defined]  # channels live with the node
    return node


def main(argv: Sequence[str] | None = None) -> int:
    """``tow foxglove [--port P] [--host H] [--ros-args ...]``: serve a running graph until Ctrl-C."""
    parser = argparse.ArgumentParser(prog="tow foxglove", description=__doc__.splitlines()[0],
                                     epilog="Further --ros-args ... go to the bridge node's rclpy.")
    parser.add_argument("--port", type=int, default=DEFAULT_PORT,
                        help=f"WebSocket port (default {DEFAULT_PORT}; 0 = any free port)")
    parser.add_argument("--host", default=DEFAULT_HOST,
                        help=f"address to bind (default {DEFAULT_HOST}: this machine only)")
    argv = list(sys.argv[1:] if argv is None else argv)
    split = argv.index("--ros-args") if "--ros-args" in argv else len(argv)
    args = parser.parse_args(argv[:split])
    ros_args = argv[split:]
    apply_host_only()  # before rclpy.init
    install_stop_signal_handlers()  # Ctrl-C and SIGTERM: StopSignal (tow_common.stop_signal)
    try:
        server = start_server(args.host, args.port)
    except FoxgloveError as exc:
        print(f"tow foxglove: {exc}", file=sys.stderr)
        return 2
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

    rclpy.init(args=["tow_foxglove", *ros_args])
    node = None
    executor = SingleThreadedExecutor()
    try:
        node = make_bridge_node()
        executor.add_node(node)
        print(f"tow foxglove: serving {len(TOPICS) + 1} topics on ws://{args.host}:{server.port} "
              "(foxglove.sdk.v1); Ctrl-C to stop", file=sys.stderr, flush=True)
        while rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        executor.shutdown()
        if node is not None:
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
        server.stop()
    return 0


if __name__ == "__main__":
    sys.exit(main())
