"""A stop signal that lands inside code run through ``PyRun_String`` (pybind11 does this inside
rclpy) must not turn a clean exit into death by SIGINT: :mod:`tow_common.stop_signal`."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from tow_common.stop_signal import StopSignal, install_stop_signal_handlers, restore_handlers

#: Runs ``CODE`` through the C API's PyRun_String, as pybind11's eval does, and catches what it
#: raises; the process then ends normally with status 0.
_EVAL = """
import ctypes
run = ctypes.pythonapi.PyRun_String
run.restype = ctypes.py_object
run.argtypes = [ctypes.c_char_p, ctypes.c_int, ctypes.py_object, ctypes.py_object]
def in_c_eval(code):
    run(code.encode(), 257, {{}}, {{}})  # 257: Py_file_input
"""


def _run_module(tmp_path: Path, body: str) -> subprocess.CompletedProcess[str]:
    """Run ``body`` as ``python -m`` (how the tests and ``tow node`` start nodes); its result."""
    (tmp_path / "stop_probe.py").write_text(_EVAL.format() + textwrap.dedent(body))
    return subprocess.run([sys.executable, "-m", "stop_probe"], cwd=tmp_path, env=dict(os.environ),
                          capture_output=True, text=True, timeout=60)


def test_a_caught_keyboard_interrupt_from_a_c_eval_kills_python_by_sigint(tmp_path: Path) -> None:
    """The CPython behaviour the module works around (if this stops failing, it can go)."""
    done = _run_module(tmp_path, """
        import sys
        try:
            in_c_eval("raise KeyboardInterrupt")
        except KeyboardInterrupt:
            print("caught")
        sys.exit(0)
    """)
    assert done.stdout.strip() == "caught"
    assert done.returncode == -signal.SIGINT


def test_a_caught_stop_signal_from_a_c_eval_exits_with_the_status_given(tmp_path: Path) -> None:
    done = _run_module(tmp_path, """
        import sys
        from tow_common.stop_signal import StopSignal
        try:
            in_c_eval("from tow_common.stop_signal import StopSignal\\nraise StopSignal('SIGTERM')")
        except KeyboardInterrupt as exc:
            print("caught", type(exc).__name__, exc)
        sys.exit(0)
    """)
    assert done.stdout.strip() == "caught StopSignal SIGTERM"
    assert done.returncode == 0, done.stderr


@pytest.mark.ros
@pytest.mark.parametrize("sig", ["SIGTERM", "SIGINT"])
def test_a_node_stopped_while_starting_inside_a_c_eval_exits_0(ros_domain: int, tmp_path: Path,
                                                              sig: str) -> None:
    """run_node's handler raises while the node is still being made; here the signal is served
    inside a PyRun_String, as it was in CI in rclpy's own (a recorder: -2, nothing on stderr)."""
    done = _run_module(tmp_path, f"""
        import sys
        from tow_common.node_runtime import run_node

        def make():
            in_c_eval("import os, signal, time\\nos.kill(os.getpid(), signal.{sig})\\ntime.sleep(5)")
            raise AssertionError("the stop signal did not interrupt the start-up")

        sys.exit(run_node(make, []))
    """)
    assert done.returncode == 0, (done.returncode, done.stderr[-2000:])
    assert "Traceback" not in done.stderr


def test_the_handlers_raise_stop_signal_naming_the_signal_and_restore() -> None:
    before = signal.getsignal(signal.SIGTERM)
    previous = install_stop_signal_handlers(signal.SIGTERM)
    try:
        with pytest.raises(StopSignal, match="SIGTERM"):
            os.kill(os.getpid(), signal.SIGTERM)
            for _ in range(1000):  # the handler runs at a bytecode boundary in here
                pass
    finally:
        restore_handlers(previous)
    assert signal.getsignal(signal.SIGTERM) is before
    assert issubclass(StopSignal, KeyboardInterrupt) and StopSignal is not KeyboardInterrupt
