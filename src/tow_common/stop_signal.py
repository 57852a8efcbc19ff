"""The exception the project's SIGINT/SIGTERM handlers raise: :class:`StopSignal`.

A stop signal becomes an exception in the main thread, so that a process busy in a long start-up
(a settle, a cluster start) stops at once and its ``finally`` clauses close what it opened. The
exception is a *subclass* of :class:`KeyboardInterrupt`, never ``KeyboardInterrupt`` itself, for
one reason measured here:

CPython 3.11 ``pythonrun.c`` (``run_eval_code_obj``) sets the interpreter's
``_Py_UnhandledKeyboardInterrupt`` flag when code run through ``PyRun_String`` ends in an
exception whose type *is* ``KeyboardInterrupt``, and ``Py_RunMain`` then ends a ``python -m``
process by killing it with SIGINT, even when the exception was caught and the process finished
cleanly. pybind11 runs such code (rclpy's ``_rclpy_pybind11`` imports modules through
``PyRun_String``), and a Python signal handler runs wherever the main thread is. Seen in CI: a
recorder SIGTERMed while it was still starting caught the interrupt, closed its bag, returned 0,
and exited by signal 2 with nothing on stderr. The check is an identity test on the type, so a
subclass leaves the flag alone; every ``except KeyboardInterrupt`` still catches it.
"""

from __future__ import annotations

import signal
from types import FrameType
from typing import NoReturn


class StopSignal(KeyboardInterrupt):
    """SIGINT or SIGTERM asked this process to stop (``args[0]``: the signal's name)."""


def raise_stop_signal(signum: int, frame: FrameType | None) -> NoReturn:
    """A ``signal.signal`` handler: raise :class:`StopSignal` in the main thread."""
    raise StopSignal(signal.Signals(signum).name)


def install_stop_signal_handlers(*signals: signal.Signals) -> dict[signal.Signals, object]:
    """Make each of ``signals`` (default SIGINT and SIGTERM) raise :class:`StopSignal`; the
    handlers they had before, to restore with :func:`restore_handlers`. A signal this process was
    started with ignored stays ignored (``nohup``, a shell's background job), as Python leaves it."""
    previous = {}
    for sig in signals or (signal.SIGINT, signal.SIGTERM):
        if signal.getsignal(sig) is signal.SIG_IGN:
            continue
        previous[sig] = signal.signal(sig, raise_stop_signal)
    return previous


def restore_handlers(previous: dict[signal.Signals, object]) -> None:
    """Put back the handlers :func:`install_stop_signal_handlers` replaced."""
    for sig, handler in previous.items():
        signal.signal(sig, handler)  # type: ignore[arg-type]
