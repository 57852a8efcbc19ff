"""tow launch says what holds a simulated graph up (tow_sim's lockstep and refused inputs)."""

from __future__ import annotations

from tow_bringup.launch import HeldNotes


def test_held_graph_is_named_once_per_period() -> None:
    """A graph whose ship poses tow_sim refuses sat 30 s per step with no word from tow launch;
    its lockstep and refused-input statuses are now relayed, each at most once per 10 s."""
    notes = HeldNotes()
    held = ("tow_sim: lockstep", 1, "waiting 2.0 s wall for /ship/pose stamped >= t = 1.040 s")
    refused = ("tow_sim: ship pose", 1, "/ship/pose: refused pose.position [0.0, 0.0, nan]")
    lines = notes.update([held, refused, ("tow_sim: simulation", 0, "running"),
                          ("tow_sim: steady tow", 0, "settled")], now=100.0)
    assert lines == [
        "WARN tow_sim: lockstep: waiting 2.0 s wall for /ship/pose stamped >= t = 1.040 s",
        "WARN tow_sim: ship pose: /ship/pose: refused pose.position [0.0, 0.0, nan]",
    ]
    assert notes.update([held, refused], now=105.0) == []
    assert notes.update([("tow_sim: lockstep", 0, "in step")], now=120.0) == []  # OK: nothing
    assert notes.update([held], now=120.0) == [lines[0]]
    assert notes.update([("tow_sim: winch payout", 2, "refused")], now=120.0) == [
        "ERROR tow_sim: winch payout: refused"]


def test_a_recorder_that_holds_the_graph_up_or_is_left_behind_is_named() -> None:
    """tow_sim's ``recorder`` status (held up by the recorder; stepping on without it) reaches
    the launcher's stderr like the lockstep's."""
    notes = HeldNotes()
    held = ("tow_sim: recorder", 1, "waiting 2.0 s wall for the recorder")
    gone = ("tow_sim: recorder", 2, "no progress from the recorder for 30.0 s wall")
    assert notes.update([held], now=0.0) == ["WARN tow_sim: recorder: waiting 2.0 s wall for the recorder"]
    assert notes.update([held], now=1.0) == []
    assert notes.update([gone], now=1.0) == [  # within the period of the WARN: shown all the same
        "ERROR tow_sim: recorder: no progress from the recorder for 30.0 s wall"]
