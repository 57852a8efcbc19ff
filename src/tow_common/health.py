"""Pure health reports that nodes publish on ``/diagnostics`` (no rclpy here).

A core returns :class:`Health` values; :mod:`tow_common.node_runtime` turns them into
``diagnostic_msgs/DiagnosticStatus``. Levels follow diagnostic_msgs: OK 0, WARN 1, ERROR 2, STALE 3.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from enum import IntEnum
from typing import Any


class Level(IntEnum):
    """diagnostic_msgs/DiagnosticStatus levels."""

    OK = 0
    WARN = 1
    ERROR = 2
    STALE = 3


@dataclass(frozen=True)
class Health:
    """One status line: who reports it, how bad, what happened, and key figures as strings."""

    name: str
    level: Level
    message: str
    values: dict[str, str] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return self.level == Level.OK


class _Rendered:
    """``LazyHealth.message`` / ``.values``: renders both on the first read of either and keeps
    them in the instance (a non-data descriptor: the instance's own attribute wins from then on,
    and ``Health.__init__``, e.g. through ``dataclasses.replace``, sets it as for any Health)."""

    def __set_name__(self, owner: type, name: str) -> None:
        self.name = name

    def __get__(self, obj: Any, owner: type | None = None) -> Any:
        if obj is None:
            return self
        state = obj.__dict__
        message, values = state["_render"](*state["_args"])
        state["message"], state["values"] = message, values
        return state[self.name]


class LazyHealth(Health):
    """A :class:`Health` whose ``message`` and ``values`` are formatted only when read.

    ``LazyHealth.of(name, level, render, *args)``: ``render(*args)`` returns ``(message,
    values)``; it runs at most once, on the first read of either (a node reads them when it
    publishes ``/diagnostics``, not for every sample; the name and level, which decide whether a
    status changed, are plain attributes). ``args`` are the figures at the time of the report
    (numbers and strings, never a live object), so the text read later is the text an eager
    Health made at that time would carry. It compares equal to a Health with the same fields and
    reads (``repr`` included) as one."""

    message = _Rendered()  # type: ignore[assignment]
    values = _Rendered()  # type: ignore[assignment]

    @classmethod
    def of(cls, name: str, level: Level, render: Callable[..., tuple[str, dict[str, str]]],
           *args: Any) -> LazyHealth:
        """The lazy Health; its fields set directly (it is as immutable as any Health)."""
        health = object.__new__(cls)
        state = health.__dict__
        state["name"], state["level"], state["_render"], state["_args"] = name, level, render, args
        return health

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Health):
            return NotImplemented
        return ((self.name, self.level, self.message, self.values)
                == (other.name, other.level, other.message, other.values))

    __hash__ = None  # type: ignore[assignment]  # (a Health is unhashable too: its values dict)

    def __repr__(self) -> str:
        return (f"Health(name={self.name!r}, level={self.level!r}, message={self.message!r}, "
                f"values={self.values!r})")


def worst(items: list[Health]) -> Level:
    """The most severe level among ``items`` (OK when empty)."""
    return max((h.level for h in items), default=Level.OK)
