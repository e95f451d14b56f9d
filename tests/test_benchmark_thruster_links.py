"""The thruster-link benchmark as a user runs it: its --quick JSON has every figure. No
assertion is on the wall clock (the latencies and RMSEs depend on the machine's load)."""
import json
import subprocess
import sys

LATENCY_KEYS = {"sent", "received", "period_ms", "median_us", "p90_us", "p99_us", "max_us"}
RUN_KEYS = {"rmse_m", "rmse_after_5s_m", "real_time_factor", "round_trip_us_median",
            "round_trip_us_p99", "bus_wait_us_median", "bus_wait_us_p99", "rmse_ratio_to_hil",
            "within_10pct_of_hil"}


def test_quick_json_has_every_figure():
    proc = subprocess.run([sys.executable, "-m", "benchmarks.thruster_links", "--quick",
                           "--json", "--duration", "3"],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout)
    assert set(result["latency"]) == {"can_frame", "can_raw_command", "serial_command"}
    for figures in result["latency"].values():
        assert set(figures) == LATENCY_KEYS
        assert 0 < figures["received"] <= figures["sent"]
        order = [figures[k] for k in ("median_us", "p90_us", "p99_us", "max_us")]
        assert 0 < order[0] and order == sorted(order)
    assert result["serial_wire"]["command_bytes"] == 20
    assert set(result["runs"]) == {"hil", "can", "serial"}
    for name, run in result["runs"].items():
        assert set(run) >= RUN_KEYS
        assert run["rmse_m"] > 0 and run["real_time_factor"] > 0
        assert (run["bus_wait_us_median"] is None) == (name == "hil")
    assert result["runs"]["hil"]["rmse_ratio_to_hil"] == 1.0
