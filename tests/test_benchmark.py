"""The paper benchmark as a user runs it: a real process, its JSON, its figures."""
import json
import subprocess
import sys

import pytest

from benchmarks.paper import run_case2
from sitl.scenario import load_scenario


@pytest.fixture(scope="module")
def quick_result(tmp_path_factory):
    out = tmp_path_factory.mktemp("figs")
    proc = subprocess.run([sys.executable, "-m", "benchmarks.paper", "--quick", "--json",
                           "--out", str(out)], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout), out


def test_case1_meets_the_acceptance_figures(quick_result):
    result, _ = quick_result
    c1 = result["case1"]
    assert set(c1) >= {"SMC", "DSMC", "OSMC", "PID"}
    for name in ("DSMC", "OSMC"):
        assert c1[name]["rmse_m"] <= 0.012 and c1[name]["mae_m"] <= 0.0012
    assert c1["OSMC"]["overshoot_m"] <= 0.0127 and c1["OSMC"]["transient_s"] <= 0.1
    assert c1["SMC"]["rmse_m"] >= 2 * max(c1["DSMC"]["rmse_m"], c1["OSMC"]["rmse_m"])
    assert set(result["timing"]) >= {"helix_60s_wall_s", "osmc_step_us", "plant_step_us",
                                     "total_wall_s"}
    assert "case2" not in result


def test_quick_run_writes_case1_figures(quick_result):
    _, out = quick_result
    for name in ("fig4_track.png", "fig5_errors.png", "fig6_thrust.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_case2_dsmc_breaks_at_4_mps_where_osmc_holds():
    comb = load_scenario("paper_comb")
    _, _, osmc, _ = run_case2(comb, "OSMC", 4.0)
    _, _, dsmc, _ = run_case2(comb, "DSMC", 4.0)
    assert osmc <= 0.01
    assert dsmc >= 10 * osmc
