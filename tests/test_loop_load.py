"""SYS_STATUS.load: the main loop's busy share of its vehicle time (autopilot/runtime.py)."""
import pytest

from autopilot.runtime import LoopLoad


def test_the_load_is_the_busy_share_of_each_complete_span():
    meter = LoopLoad(span_s=1.0)
    for k in range(200):                        # 1 s at 200 Hz, 1 ms of work a tick
        meter.add(k * 0.005, 0.001)
        assert meter.load == 0.0                # no span complete yet
    meter.add(1.0, 0.004)                       # closes the first second
    assert meter.load == pytest.approx(0.2)
    for k in range(1, 200):
        meter.add(1.0 + k * 0.005, 0.004)
    meter.add(2.0, 0.0)
    assert meter.load == pytest.approx(0.8)     # busier second, higher load


def test_a_restarted_clock_starts_a_new_span():
    meter = LoopLoad(span_s=1.0)
    for k in range(201):
        meter.add(k * 0.005, 0.001)
    assert meter.load == pytest.approx(0.2)
    meter.add(0.0, 0.5)                         # a new SITL run: its time from zero
    meter.add(0.5, 0.5)
    assert meter.load == pytest.approx(0.2)     # held until the new span completes
    meter.add(1.0, 0.0)
    assert meter.load == pytest.approx(1.0)
