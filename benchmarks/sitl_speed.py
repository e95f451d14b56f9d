"""Speed of the two-process SITL: real-time factor and the autopilot's per-iteration cost.

    python -m benchmarks.sitl_speed [--json] [--duration S]

Runs ``rov-sitl --speedup max`` on ``helix`` (realistic sensors, EKF, vectored6 thrusters,
200 Hz control) and ``paper_helix`` (ideal sensors, 1 kHz), and reads from the autopilot's log
the cost of each iteration (estimator + guidance + controller + allocation, timed inside the
autopilot; I/O excluded). Target: median <= 150 us, so that 1 kHz fits a Raspberry Pi 4.
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

CASES = ("helix", "paper_helix")    # 200 Hz realistic, 1 kHz ideal


def measure(scenario: str, duration_s: float) -> dict:
    with tempfile.TemporaryDirectory(prefix="sitl-speed-") as tmp:
        proc = subprocess.run([sys.executable, "-m", "sitl.launcher", "--scenario", scenario,
                               "--duration", str(duration_s), "--json", "--log", tmp],
                              capture_output=True, text=True, timeout=600)
        if proc.returncode != 0:
            raise RuntimeError(f"rov-sitl {scenario} failed:\n{proc.stderr}")
        run = json.loads(proc.stdout)
        with np.load(Path(tmp) / "autopilot.npz") as f:
            cols = [str(c) for c in f["columns"]]
            iter_us = f["data"][:, cols.index("iter_us")]
    return {"scenario": scenario, "control_rate_hz": run["control_rate_hz"],
            "sim_time_s": run["sim_time_s"], "wall_s": run["wall_s"],
            "real_time_factor": run["real_time_factor"],
            "iteration_us_median": float(np.median(iter_us)),
            "iteration_us_p99": float(np.percentile(iter_us, 99)),
            "iterations": int(len(iter_us)), "rmse_m": run["rmse_m"]}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--duration", type=float, default=20.0, help="simulated seconds per case")
    args = ap.parse_args(argv)
    results = [measure(name, args.duration) for name in CASES]
    if args.json:
        print(json.dumps({"cases": results}, indent=1))
        return 0
    print(f"{'scenario':<14}{'rate Hz':>8}{'RTF':>8}{'iter median us':>16}{'iter p99 us':>13}")
    for r in results:
        print(f"{r['scenario']:<14}{r['control_rate_hz']:>8.0f}{r['real_time_factor']:>8.1f}"
              f"{r['iteration_us_median']:>16.1f}{r['iteration_us_p99']:>13.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
