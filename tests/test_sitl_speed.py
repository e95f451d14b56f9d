"""benchmarks/sitl_speed.py's in-process breakdown and its ping-pong floor, on short runs."""
from __future__ import annotations

import pytest

from autopilot.allocation import Allocator
from benchmarks.sitl_speed import STAGES, host_probe, in_process, median_run, ping_pong, ratios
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


def _case(thrusters: str, factors: list[float]) -> dict:
    runs = [{"scenario": "helix", "thrusters": thrusters, "link": "local",
             "real_time_factor": f, "tick_us": 5e3 / f} for f in factors]   # 1 s, 200 ticks
    return median_run(runs)


def test_the_ratios_are_of_the_median_runs_and_round_by_round():
    # round 2 is a slow spell for every path: the median runs come from different rounds
    hil = _case("hil", [60.0, 30.0, 50.0])
    can = _case("can", [45.0, 24.0, 50.0])
    one = median_run([{"real_time_factor": f, "wall_s": 1.0 / f, "ticks": 200}
                      for f in (120.0, 60.0, 100.0)])
    assert hil["real_time_factor"] == 50.0 and hil["real_time_factors"] == [60.0, 30.0, 50.0]
    out = ratios([hil, can], one)
    assert out["can_over_hil"] == pytest.approx(45.0 / 50.0)
    assert out["serial_over_hil"] is None
    assert out["hil_tick_over_compute"] == pytest.approx(100.0 / 50.0)
    paired = out["paired"]
    assert paired["can_over_hil"] == pytest.approx(0.8)        # of 0.75, 0.8, 1.0
    assert paired["serial_over_hil"] is None
    assert paired["hil_tick_over_compute"] == pytest.approx(2.0)   # 2.0 in every round
