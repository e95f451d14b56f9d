"""Campaign throughput (issue 13): realistic 60 s helix runs per minute with the in-process
runner on a Dask LocalCluster, with 1 and with 2 workers, the single-core rate, and where one
run's time goes.

    python -m benchmarks.campaign_speed [--runs 24] [--duration 60] [--json]

Each measure is a fresh campaign (a temporary DIR) of ``--runs`` seeds of ``helix``, timed from
its first submission to its last row stored, on a cluster started and warmed beforehand (the
workers' imports are not the runs' cost). ``scaling`` is the 2-worker rate over the 1-worker
rate. The profile is cProfile on one run, its own time per part (``profile_parts_s``, by the
module a function lives in) and the 15 functions of most own time; with compiled modules in
use it runs on the sources, in a child (``profile_one``). Figures printed, nothing asserted.
"""
from __future__ import annotations

import argparse
import cProfile
import json
import os
import pstats
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from campaign.cli import open_client, run_campaign
from config import compiled

# where a run's own time goes, by the module a function lives in (first match wins)
PARTS = (("sitl/sensor", "sensors"), ("sitl/plant", "plant"), ("sitl/thruster", "thrusters"),
         ("sitl/environment", "current"), ("sitl/", "sitl other"),
         ("autopilot/estimation", "estimator"), ("autopilot/control", "controller"),
         ("autopilot/guidance", "guidance"), ("autopilot/allocation", "allocation"),
         ("autopilot/core", "vehicle core"), ("autopilot/protocol", "encode / decode"),
         ("campaign/", "runner"),
         ("pymavlink", "pymavlink"), ("autopilot/", "autopilot other"),
         ("numpy", "numpy"), ("scipy", "scipy"))


def campaign_file(folder: Path, runs: int, duration_s: float) -> Path:
    path = folder / "speed.yaml"
    path.write_text(f"name: speed\nscenario: helix\nduration_s: {duration_s}\n"
                    f"seeds: {runs}\n")
    return path


def rate(workers: int, runs: int, duration_s: float) -> dict:
    with tempfile.TemporaryDirectory(prefix="campaign-speed-") as tmp:
        path = campaign_file(Path(tmp), runs, duration_s)
        client = open_client(None, workers)
        try:
            client.run(lambda: __import__("campaign.task") and __import__("campaign.runner"))
            out = run_campaign(str(path), Path(tmp) / "out", quiet=True, client=client)
        finally:
            cluster = client.cluster
            client.close()
            cluster.close()
    return {"workers": workers, "runs": out["computed"], "wall_s": out["wall_s"],
            "runs_per_min": out["runs_per_min"], "errors": out["errors"]}


def single_core(runs: int, duration_s: float) -> dict:
    """The same runs one after the other in this process (no Dask)."""
    from campaign.spec import load_campaign
    from campaign.task import execute
    with tempfile.TemporaryDirectory(prefix="campaign-speed-") as tmp:
        specs = load_campaign(str(campaign_file(Path(tmp), runs, duration_s))).runs()
        start = time.perf_counter()
        walls = [execute(spec).wall_s for spec in specs]
    total = time.perf_counter() - start
    return {"runs": runs, "wall_s": total, "runs_per_min": 60.0 * runs / total,
            "run_s_median": sorted(walls)[len(walls) // 2]}


def profile_one(duration_s: float) -> dict:
    """cProfile of one run, its own time by part. A compiled function shows only where Python
    calls it, and the compiled tick (campaign/lockstep.py) calls the whole pipeline natively:
    with compiled modules in use the profile runs in a child on the sources
    (``OSMC_ROV_PURE_PYTHON=1``), the shares of the plain form, and ``wall_s_compiled`` is the
    same run as this install runs it, unprofiled."""
    if not compiled.in_use():
        return _profiled(duration_s)
    env = {**os.environ, compiled.PURE_ENV: "1"}
    proc = subprocess.run([sys.executable, "-m", "benchmarks.campaign_speed", "--profile",
                           str(duration_s)], capture_output=True, text=True, env=env,
                          timeout=1800, check=True)
    out = json.loads(proc.stdout)
    from campaign.runner import run
    start = time.perf_counter()
    run("helix", duration_s)
    out["wall_s_compiled"] = time.perf_counter() - start
    out["compiled_modules"] = len(compiled.in_use())
    return out


def _profiled(duration_s: float) -> dict:
    from campaign.runner import run
    prof = cProfile.Profile()
    start = time.perf_counter()
    prof.runcall(run, "helix", duration_s)
    wall = time.perf_counter() - start
    stats = pstats.Stats(prof)
    parts: dict[str, float] = {}
    rows = []
    for (file, line, func), (_cc, _nc, tottime, _ct, _callers) in stats.stats.items():
        part = next((name for key, name in PARTS if key in file), "python / other")
        parts[part] = parts.get(part, 0.0) + tottime
        rows.append((tottime, f"{Path(file).name}:{line}({func})"))
    top = [{"function": f, "own_s": round(t, 4)} for t, f in sorted(rows, reverse=True)[:15]]
    return {"form": "source", "wall_s_profiled": wall, "profile_parts_s": dict(
        sorted(((k, round(v, 4)) for k, v in parts.items()), key=lambda kv: -kv[1])),
        "top_functions": top}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=24)
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--profile", type=float, help=argparse.SUPPRESS)   # profile_one's child
    args = ap.parse_args(argv)
    if args.profile:
        print(json.dumps(_profiled(args.profile)))
        return 0
    one, two = rate(1, args.runs, args.duration), rate(2, args.runs, args.duration)
    out = {"scenario": "helix", "duration_s": args.duration, "one_worker": one,
           "two_workers": two, "scaling": two["runs_per_min"] / one["runs_per_min"],
           "single_core": single_core(max(2, args.runs // 4), args.duration),
           **profile_one(args.duration)}
    if args.json:
        print(json.dumps(out, indent=1))
    else:
        print(f"helix {args.duration:g} s runs: {two['runs_per_min']:.1f}/min on 2 workers, "
              f"{one['runs_per_min']:.1f}/min on 1 (scaling {out['scaling']:.2f}x); single "
              f"core {out['single_core']['runs_per_min']:.1f}/min")
        for part, sec in out["profile_parts_s"].items():
            print(f"  {part:<16} {sec:8.3f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
