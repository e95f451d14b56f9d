"""The in-process runner (campaign/runner.py) flies the same run as rov-sitl (hil), figure for
figure, deterministically, and refuses the fault kinds that need the wall clock or a second
process with a one-line error."""
import pytest

from benchmarks.runner_equivalence import FIGURES, rov_sitl, same
from campaign import runner

WALL_KEYS = ("wall_s", "real_time_factor", "iteration_us_median", "iteration_us_p99")


@pytest.mark.parametrize("name, duration", [("helix", 5.0), ("paper_helix", 2.0)])
def test_in_process_equals_rov_sitl(name, duration):
    inproc = runner.run(name, duration)
    sitl = rov_sitl(name, duration)
    assert inproc["steps"] == sitl["steps"] > 0
    assert inproc["rmse_m"] is not None
    for key in FIGURES:
        assert same(inproc[key], sitl[key]), (key, inproc[key], sitl[key])


def test_in_process_is_deterministic():
    a = runner.run("helix", 3.0)
    b = runner.run("helix", 3.0)
    assert {k: v for k, v in a.items() if k not in WALL_KEYS} == \
        {k: v for k, v in b.items() if k not in WALL_KEYS}


def test_a_wall_time_fault_is_refused_in_one_line(capsys):
    assert runner.main(["faults/sensor_link_silent", "--json"]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1
    assert "sensor_link_silent" in lines[0] and "rov-sitl" in lines[0]
    with pytest.raises(runner.Refused):
        runner.run("faults/gcs_silent")
