"""benchmarks/link_options.py's serial transports, short: a real pty pair and a real socket pair
across two processes, each tick's COMMAND answered by a STATUS."""
from __future__ import annotations

import math

import pytest

from benchmarks.link_options import SERIAL_CASES, measure_serial


@pytest.mark.parametrize("kind, mode", SERIAL_CASES)
def test_each_serial_transport_round_trips_every_tick(kind, mode):
    row = measure_serial(kind, mode, ticks=300)
    assert row["link"] == f"serial-{kind}" and row["wait"] == mode
    assert 0.0 < row["rtt_us_median"] <= row["rtt_us_p99"] and math.isfinite(row["rtt_us_p99"])
