"""The in-process runner (campaign/runner.py) against ``rov-sitl --thrusters hil``:

    python -m benchmarks.runner_equivalence [--json] [--scenario NAME ...] [--duration S]
                                            [--rows FILE]

For every scenario of config/scenarios/ and config/scenarios/faults/ that ends by itself
(not ``default``: a day paced to wall time) and that the runner does not refuse
(``sensor_link_silent``, ``gcs_silent``, ``pilot_silent``): the figures of both paths, equal
when every figure in ``FIGURES`` agrees within 1e-9 relative (None with None), and each path's
wall time (the launcher's SITL loop, the runner's own stepping). Shortest scenarios first;
``--rows FILE`` appends each row as a JSON line as soon as it is measured. Asserts nothing
(tests/test_runner.py does, on short runs).
"""
from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import time
from pathlib import Path

from campaign.runner import REFUSED_KINDS, run
from sitl.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]
FIGURES = ("rmse_m", "rmse_after_5s_m", "mae_m", "max_err_m", "est_rmse_m",
           "saturated_fraction", "steps", "matched_ticks", "sim_time_s")
REL_TOL = 1e-9
LONGEST_S = 3600.0          # longer than this: a scenario waiting for a ground station


def scenarios() -> list[tuple[str, str | None]]:
    """(name, why it is skipped or None), every scenario, shortest first."""
    names = sorted(p.stem for p in (ROOT / "config" / "scenarios").glob("*.yaml"))
    names += sorted("faults/" + p.stem
                    for p in (ROOT / "config" / "scenarios" / "faults").glob("*.yaml"))
    out = []
    for name in names:
        s = load_scenario(name)
        refused = [f.kind for f in s.faults if f.kind in REFUSED_KINDS]
        why = (f"refused: {refused[0]}" if refused else
               f"does not end by itself ({s.duration_s:g} s)" if s.duration_s > LONGEST_S
               else None)
        out.append((s.duration_s / s.dt_s, name, why))
    return [(name, why) for _, name, why in sorted(out)]


def rov_sitl(name: str, duration: float | None) -> dict:
    cmd = [sys.executable, "-m", "sitl.launcher", "--scenario", name, "--json",
           "--thrusters", "hil"] + (["--duration", str(duration)] if duration else [])
    done = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, timeout=3600)
    if done.returncode != 0:
        raise RuntimeError(f"rov-sitl {name}: exit {done.returncode}: "
                           f"{done.stderr.strip().splitlines()[-1:]}")
    return json.loads(done.stdout)


def same(a, b) -> bool:
    if a is None or b is None:
        return a is None and b is None
    return math.isclose(a, b, rel_tol=REL_TOL, abs_tol=0.0) or a == b


def compare(name: str, duration: float | None) -> dict:
    start = time.perf_counter()
    inproc = run(name, duration)
    inproc_total = time.perf_counter() - start
    sitl = rov_sitl(name, duration)
    differ = [k for k in FIGURES if not same(inproc.get(k), sitl.get(k))]
    return {"scenario": name, "equal": not differ, "differ": differ,
            "rmse_in_process_m": inproc["rmse_m"], "rmse_rov_sitl_m": sitl["rmse_m"],
            "wall_in_process_s": inproc["wall_s"], "wall_in_process_total_s": inproc_total,
            "wall_rov_sitl_s": sitl["wall_s"], "sim_time_s": inproc["sim_time_s"],
            "in_process": {k: inproc.get(k) for k in FIGURES},
            "rov_sitl": {k: sitl.get(k) for k in FIGURES}}


def _fmt(x) -> str:
    return "-" if x is None else f"{x:.12g}" if isinstance(x, float) else str(x)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", action="append", help="only these (repeatable)")
    ap.add_argument("--duration", type=float, default=None, help="simulated seconds, each")
    ap.add_argument("--rows", type=Path, default=None, help="append each row here (JSON lines)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    rows = []
    print(f"{'scenario':32} {'rmse in-process':>17} {'rmse rov-sitl':>17} equal "
          f"{'wall ip s':>9} {'wall sitl s':>11}", file=sys.stderr)
    for name, why in scenarios():
        if args.scenario and name not in args.scenario:
            continue
        row = {"scenario": name, "skipped": why} if why else compare(name, args.duration)
        rows.append(row)
        if args.rows is not None:
            with args.rows.open("a") as f:
                f.write(json.dumps(row) + "\n")
        if why:
            print(f"{name:32} skipped: {why}", file=sys.stderr)
        else:
            print(f"{name:32} {_fmt(row['rmse_in_process_m']):>17} "
                  f"{_fmt(row['rmse_rov_sitl_m']):>17} {'yes' if row['equal'] else 'NO':5} "
                  f"{row['wall_in_process_s']:9.2f} {row['wall_rov_sitl_s']:11.2f}"
                  + (f"  differ: {row['differ']}" if row["differ"] else ""), file=sys.stderr)
    if args.json:
        print(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
