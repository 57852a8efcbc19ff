"""Helpers shared by the tests that start project nodes as processes (``tow node NAME``)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from collections.abc import Iterator
from contextlib import contextmanager


@contextmanager
def tow_node(name: str, *params: str) -> Iterator[subprocess.Popen]:
    """Run ``tow node NAME --ros-args -p P ...`` (this test's environment and ROS_DOMAIN_ID);
    stop it with SIGINT, as Ctrl-C would, and kill it if it does not stop within 10 s."""
    cmd = [sys.executable, "-m", "tow_compensation.cli", "node", name, "--ros-args"]
    for p in params:
        cmd += ["-p", p]
    proc = subprocess.Popen(cmd, env=dict(os.environ), stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    try:
        yield proc
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
