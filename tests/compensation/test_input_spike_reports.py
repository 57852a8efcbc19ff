"""The pose and IMU inputs' spike guards report on ``/diagnostics`` like the angle's and the
tension's (``spike_guard.SpikeLog``): the replaced count in the status values, and a WARN naming
the topic and the field while a stream keeps spiking (``KEEPS_SPIKING`` within 10 s), gone
once it has stopped for 10 s. Before, a pose stream spiking every second read OK with no count,
and an IMU's ``spikes_replaced`` stayed at its value when the estimate came ok (0)."""

from __future__ import annotations

import math

from tow_common.health import Level
from tow_compensation.imu_to_sheave import ImuToSheave
from tow_compensation.spike_guard import KEEPS_SPIKING

DT = 0.01  #: s, 100 Hz
G = 9.80665
LEVEL = [0.0, 0.0, 0.0, 1.0]
#: A flume-scale heave filter (tests/compensation/test_imu_to_sheave.py's FLUME, 10 s cut-off):
#: ok after about 37 s.
FLUME = {"heave.adaptive": False, "heave.cutoff_period": 10.0, "heave.gravity_window": 10.0,
         "heave.max_displacement": 0.2, "heave.max_rate": 0.5, "heave.max_horizontal": 0.2}


def _spiked(k: int, first: int, last: int) -> bool:
    """A one-sample spike once a second (at sample 50 of each) from sample ``first`` to ``last``."""
    return first <= k < last and k % 100 == 50


def _pose_run(core: ImuToSheave, k0: int, k1: int, first: int, last: int, size: float = 1.0) -> None:
    for k in range(k0, k1):
        z = 0.04 * math.sin(math.pi * k * DT) + (size if _spiked(k, first, last) else 0.0)
        out, bad = core.on_pose(k * DT, [0.0, 0.0, z], LEVEL)
        assert out is not None and not bad


def test_a_pose_stream_spiking_every_second_warns_naming_topic_and_field_then_clears() -> None:
    core = ImuToSheave.from_params({"sheave.offset": [-5.5, 0.0, 2.5]})
    _pose_run(core, 0, 1000, 0, 0)
    [h] = core.poll(999 * DT)
    assert h.level == Level.OK and h.values["spikes_replaced"] == "0", h
    # one spike: replaced and counted, no WARN (fewer than KEEPS_SPIKING within 10 s)
    _pose_run(core, 1000, 1100, 1000, 1100)
    [h] = core.poll(1099 * DT)
    assert h.level == Level.OK and h.values["spikes_replaced"] == "1", h
    # a spike every second: WARN once KEEPS_SPIKING are within 10 s
    _pose_run(core, 1100, 1000 + 100 * KEEPS_SPIKING, 1000, 3000)
    [h] = core.poll((999 + 100 * KEEPS_SPIKING) * DT)
    assert h.level == Level.WARN, h
    assert h.message.startswith("/ship/pose: ") and "keeps spiking" in h.message, h.message
    assert "pose.position" in h.message and "sheave displacement z" in h.message, h.message
    assert h.values["topic"] == "/ship/pose" and "pose.position" in h.values["field"]
    assert h.values["spikes_recent"] == str(KEEPS_SPIKING)
    assert h.values["spikes_replaced"] == str(KEEPS_SPIKING)
    _pose_run(core, 1000 + 100 * KEEPS_SPIKING, 3000, 1000, 3000)
    [h] = core.poll(2999 * DT)
    assert h.level == Level.WARN and h.values["spikes_replaced"] == "20" and h.values["spikes_recent"] == "10"
    # stopped: OK again once fewer than KEEPS_SPIKING are within 10 s (the third last, at
    # 27.5 s, decided at 27.51), the count kept
    _pose_run(core, 3000, 3740, 0, 0)
    [h] = core.poll(3739 * DT)
    assert h.level == Level.WARN and h.values["spikes_recent"] == "3", h  # 27.51 is 9.88 s old
    _pose_run(core, 3740, 3770, 0, 0)
    [h] = core.poll(3769 * DT)
    assert h.level == Level.OK and h.values["spikes_replaced"] == "20", h


def test_small_pose_jitter_is_not_called_spiking() -> None:
    # 2 cm once a second: below the pose guard's 0.1 m floor, nothing replaced, nothing warned
    core = ImuToSheave.from_params({"sheave.offset": [-5.5, 0.0, 2.5]})
    _pose_run(core, 0, 3000, 1000, 3000, size=0.02)
    [h] = core.poll(2999 * DT)
    assert h.level == Level.OK and h.values["spikes_replaced"] == "0", h


def _imu_run(core: ImuToSheave, k0: int, k1: int, first: int, last: int) -> None:
    for k in range(k0, k1):
        a = G - 0.04 * math.pi**2 * math.sin(math.pi * k * DT) + (0.5 * G if _spiked(k, first, last) else 0.0)
        core.on_imu(k * DT, LEVEL, [0.0, 0.0, 0.0], [0.0, 0.0, a])


def test_an_imu_spiking_every_second_warns_naming_topic_and_field_and_counts_each() -> None:
    core = ImuToSheave.from_params({"sheave.offset": [-5.5, 0.0, 2.5], "input": "imu", **FLUME})
    _imu_run(core, 0, 5000, 0, 0)
    [h] = core.poll(4999 * DT)
    assert h.level == Level.OK and h.values["spikes_replaced"] == "0", h  # ok from 37 s
    _imu_run(core, 5000, 5100, 5000, 5100)
    [h] = core.poll(5099 * DT)
    assert h.level == Level.OK and h.values["spikes_replaced"] == "1", h  # (was "0": a stale status)
    _imu_run(core, 5100, 8000, 5000, 8000)
    [h] = core.poll(7999 * DT)
    assert h.level == Level.WARN, h
    assert h.message.startswith("/ship/imu: ") and "keeps spiking" in h.message, h.message
    assert "linear_acceleration" in h.message and "corrected acceleration z" in h.message, h.message
    assert h.values["topic"] == "/ship/imu" and h.values["spikes_replaced"] == "30"
    assert h.values["spikes_recent"] == "10"
    _imu_run(core, 8000, 9100, 0, 0)
    [h] = core.poll(9099 * DT)
    assert h.level == Level.OK and h.values["spikes_replaced"] == "30", h
