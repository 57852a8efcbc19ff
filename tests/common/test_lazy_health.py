"""LazyHealth reads, compares, copies and pickles as the eager Health of the same figures."""

from __future__ import annotations

import copy
import dataclasses
import pickle

import pytest

from tow_common.health import Health, LazyHealth, Level


def _render(a: float, b: float) -> tuple[str, dict[str, str]]:
    return f"x {a:.4g} m", {"a": f"{a:.6g}", "b": f"{b:.3g}"}


def _pair(a: float = 1.23456789, b: float = -0.5) -> tuple[LazyHealth, Health]:
    lazy = LazyHealth.of("input /x", Level.WARN, _render, a, b)
    message, values = _render(a, b)
    return lazy, Health("input /x", Level.WARN, message, values)


def test_reads_as_the_eager_health() -> None:
    lazy, eager = _pair()
    assert isinstance(lazy, Health)
    assert (lazy.name, lazy.level, lazy.message, lazy.values) == (eager.name, eager.level, eager.message,
                                                                  eager.values)
    assert repr(lazy) == repr(eager)
    assert lazy == eager and eager == lazy and not lazy != eager
    assert lazy != Health("input /x", Level.WARN, "other", eager.values)
    assert not lazy.ok and LazyHealth.of("n", Level.OK, _render, 1.0, 2.0).ok
    assert dataclasses.asdict(lazy) == dataclasses.asdict(eager)


def test_renders_once_on_the_first_read_of_either_field() -> None:
    calls = []

    def render(a: float) -> tuple[str, dict[str, str]]:
        calls.append(a)
        return f"{a}", {"a": str(a)}

    lazy = LazyHealth.of("n", Level.OK, render, 2.0)
    assert lazy.name == "n" and lazy.level == Level.OK and calls == []  # name, level: no render
    assert lazy.values == {"a": "2.0"} and lazy.message == "2.0" and lazy.values is lazy.values
    assert calls == [2.0]


def test_is_immutable_and_copies() -> None:
    lazy, eager = _pair()
    with pytest.raises(dataclasses.FrozenInstanceError):
        lazy.message = "changed"  # type: ignore[misc]
    assert dataclasses.replace(lazy, level=Level.OK) == dataclasses.replace(eager, level=Level.OK)
    assert pickle.loads(pickle.dumps(LazyHealth.of("n", Level.OK, _render, 3.0, 4.0))) == \
        Health("n", Level.OK, *_render(3.0, 4.0))
    assert copy.deepcopy(lazy) == eager and copy.copy(lazy) == eager
    with pytest.raises(TypeError):
        hash(lazy)
