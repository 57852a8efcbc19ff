"""The ``tow`` command, shaped after the ``ros2`` CLI (see docs/design.md, "Commands").

Each sub-command is implemented by a ``main(argv) -> int`` function in the module that owns it;
this file only dispatches, so a reader knows where a change belongs. A sub-command whose module
is not built yet says so plainly and exits with status 2.
"""

from __future__ import annotations

import importlib
import importlib.util
import os
import sys
from collections.abc import Callable, Sequence

from tow_common.errors import TowError
from tow_common.methods import METHODS, node_for
from tow_common.middleware import apply_host_only
from tow_common.stop_signal import install_stop_signal_handlers

#: Node name -> "module:function" running that node with rclpy arguments.
NODES: dict[str, str] = {
    "ship_motion": "tow_sim.ship_motion_node:main",
    "imu_to_sheave": "tow_compensation.imu_to_sheave_node:main",
    "simplified_waterline": "tow_compensation.compensator_node:main_simplified_waterline",
    "rigorous_waterline": "tow_compensation.compensator_node:main_rigorous_waterline",
    "simplified_sheave": "tow_compensation.compensator_node:main_simplified_sheave",
    "rigorous_sheave": "tow_compensation.compensator_node:main_rigorous_sheave",
    "no_compensation": "tow_compensation.compensator_node:main_no_compensation",
    "winch_driver": "tow_compensation.winch_driver_node:main",
    "tow_sim": "tow_sim.tow_sim_node:main",
    "recorder": "tow_analysis.recorder_node:main",
}

#: Compensator nodes that can be composed with imu_to_sheave: ``tow node imu_to_sheave+NAME``
#: runs both in one process (``tow_compensation.composed_node``).
COMPOSABLE = tuple(node_for(m) for m in METHODS)

#: Sub-command -> "module:function" taking the remaining argv.
COMMANDS: dict[str, str] = {
    "launch": "tow_bringup.launch:main",
    "batch": "tow_bringup.batch:main",
    "sweep": "tow_bringup.sweep:main",
    "bag": "tow_analysis.bag_cli:main",
    "report": "tow_analysis.report_cli:main",
    "ellipse": "tow_analysis.ellipse_cli:main",
    "foxglove": "tow_bringup.foxglove_bridge:main",
}

USAGE = """usage: tow <command> [args]

commands:
  node NAME [--ros-args ...]   run one node: {nodes}
                               (imu_to_sheave+COMPENSATOR: both composed in one process)
  launch SCENARIO [--method M] [--duration S] [--record PATH] [--live] [-p KEY:=VALUE]
         [--foxglove [PORT]]   start the node graph as processes and stop it cleanly
  batch SCENARIO [--method M|all] [--duration S] [-p KEY:=VALUE] [--json]
                               deterministic in-process run of the same cores
  sweep SPEC.yaml -o DIR [--workers N] [--scheduler ADDRESS] [--json]
                               a design sweep of batch runs on Dask (local cluster or a scheduler)
  bag play|record|info ...     replay, record or describe a rosbag2 (MCAP)
  report RECORDING... [-o DIR] [--json]
                               turn recordings into a report
  ellipse FILE [--coverage 0.95] [--json]
                               the 95% minimum-area ellipse of x,z points
  foxglove [--port 8765] [--host 127.0.0.1]
                               serve a running graph's topics to Foxglove (WebSocket)

`tow <command> --help` for the options of one command.
"""


def _load(target: str, what: str) -> Callable[[list[str]], int] | None:
    module_name, func_name = target.split(":")
    if importlib.util.find_spec(module_name) is None:
        print(f"tow: {what} is not built yet (no module {module_name})", file=sys.stderr)
        return None
    module = importlib.import_module(module_name)
    return getattr(module, func_name)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``tow`` console script: a :class:`TowError` becomes one line and exit 2,
    a closed output pipe (``tow ... | head``) a quiet exit, a Ctrl-C or SIGTERM that a sub-command
    does not handle itself (``tow batch``, ``tow report``) the line ``tow: interrupted`` and exit
    130, not a traceback (the nodes, launch, sweep and foxglove install their own handlers)."""
    install_stop_signal_handlers()
    try:
        return _dispatch(list(sys.argv[1:] if argv is None else argv))
    except TowError as exc:
        print(f"tow: {exc}", file=sys.stderr)
        return 2
    except (KeyboardInterrupt, SystemError) as exc:
        # (a Ctrl-C inside numba code arrives wrapped in SystemError; any other SystemError is a bug)
        if isinstance(exc, SystemError) and not isinstance(exc.__cause__, KeyboardInterrupt):
            raise
        print("\ntow: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # the reader went away: stop writing (and keep Python from complaining at exit)
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 1


def _dispatch(args: list[str]) -> int:
    apply_host_only()  # before anything can start DDS in this process or its children
    if not args or args[0] in {"-h", "--help", "help"}:
        print(USAGE.format(nodes=", ".join(NODES)))
        return 0 if args else 2
    command, rest = args[0], args[1:]
    if command == "node":
        if not rest or rest[0] in {"-h", "--help"}:
            print("usage: tow node NAME [--ros-args ...]\nnodes: " + ", ".join(NODES))
            return 0 if rest else 2
        name = rest[0]
        if name.startswith("imu_to_sheave+"):
            if name.split("+", 1)[1] not in COMPOSABLE:
                print(f"tow: cannot compose {name!r}; imu_to_sheave composes with one of "
                      f"{', '.join(COMPOSABLE)}", file=sys.stderr)
                return 2
            composed = _load("tow_compensation.composed_node:main", f"node {name}")
            return 2 if composed is None else int(composed(name, rest[1:]) or 0)  # type: ignore[call-arg]
        if name not in NODES:
            print(f"tow: unknown node {name!r}; nodes: {', '.join(NODES)}", file=sys.stderr)
            return 2
        func = _load(NODES[name], f"node {name}")
        return 2 if func is None else int(func(rest[1:]) or 0)
    if command in COMMANDS:
        func = _load(COMMANDS[command], f"'tow {command}'")
        return 2 if func is None else int(func(rest) or 0)
    print(f"tow: unknown command {command!r}\n\n" + USAGE.format(nodes=", ".join(NODES)), file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main())
