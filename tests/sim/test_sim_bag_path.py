"""motion.bag resolution (tow_sim.recorded_motion.bag_path): a missing recording is one line
naming each place tried once."""

from __future__ import annotations

from pathlib import Path

import pytest

from tow_common.scenario import ScenarioError
from tow_sim import recorded_motion
from tow_sim.recorded_motion import bag_path


def test_a_missing_recording_names_each_place_tried_once(monkeypatch: pytest.MonkeyPatch,
                                                         tmp_path: Path) -> None:
    """From the repository root (where tow is usually run) the cwd and the repo root are the
    same folder: it was listed twice ('tried /x/nosuch.mcap, /repo/nosuch.mcap,
    /repo/nosuch.mcap')."""
    monkeypatch.chdir(recorded_motion._REPO_ROOT)
    with pytest.raises(ScenarioError) as err:
        bag_path({"motion.bag": "nosuch.mcap"}, base=tmp_path / "my_tow.yaml")
    message = str(err.value)
    assert message.startswith("motion.bag: recording 'nosuch.mcap' not found (tried ")
    tried = message.split("(tried ", 1)[1].rstrip(")").split(", ")
    assert tried == [str(tmp_path / "nosuch.mcap"), str(recorded_motion._REPO_ROOT / "nosuch.mcap")]
