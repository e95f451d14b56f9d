"""benchmarks/sitl_speed.py's in-process breakdown and its ping-pong floor, on short runs."""
from __future__ import annotations

import pytest

from autopilot.allocation import Allocator
from benchmarks.sitl_speed import STAGES, host_probe, in_process, ping_pong
from config import compiled


def test_the_in_process_breakdown_times_every_stage_of_every_tick():
    allocate = Allocator.allocate                  # a slotted class: timed at the class
    out = in_process(0.5)
    assert Allocator.allocate is allocate          # put back: later allocators are untouched
    assert out["ticks"] == 100 and out["tick_us_median"] > 0.0
    assert out["compiled_modules"] == len(compiled.in_use())
    parts = out["stages"]
    assert parts["form"] == "source" and parts["ticks"] == 100
    stages = parts["stages_us"]
    assert set(STAGES) | {"tick", "autopilot_iteration", "other"} == set(stages)
    assert all(v["median"] >= 0.0 for n, v in stages.items() if n != "other")
    total = sum(stages[n]["median"] for n in STAGES)
    assert 0.0 < total <= stages["tick"]["p99"]
    assert parts["bundle_bytes_median"] > 0 and parts["answer_bytes_median"] > 0


@pytest.mark.parametrize("link", ["local", "tcp"])
def test_the_floor_is_a_round_trip_between_two_processes(link):
    out = ping_pong(73, 93, link, trips=200)
    assert out["link"] == link and out["request_bytes"] == 73 and out["answer_bytes"] == 93
    assert 0 < out["trips"] <= 200
    assert 0.0 < out["round_trip_us_median"] <= out["round_trip_us_p99"]


def test_the_host_probe_times_its_loop():
    short, longer = host_probe(10_000), host_probe(400_000)
    assert 0.0 < short < longer
