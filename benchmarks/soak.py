"""Soak: do the three processes of ``rov-sitl`` keep their memory flat over a long run?

    python -m benchmarks.soak [--scenarios default,helix] [--vehicle-s 7200] [--speedup max]
                              [--sample-s 2] [--json]

Each scenario runs once through the launcher (no ``--log``: its logs stream to the
launcher's temporary folder, in a private TMPDIR) for ``--vehicle-s`` seconds of vehicle time
(``--duration``; the helix is extended past its 60 s). Every ``--sample-s`` the VmRSS of the
launcher, the SITL and the autopilot is read from /proc; the vehicle time is the last row of
the SITL's log stream. Reported per process: RSS after the first minute of vehicle time, RSS
at the last sample while the loop still ran (vehicle time advancing), the growth between them
(the acceptance: < 20 MB), and each process's peak (VmHWM), which includes the transient end
of the run: the children assembling their .npz, the launcher computing its figures.
"""
from __future__ import annotations

import argparse
import json
import shutil
import sys
import time
from pathlib import Path

from autopilot.protocol.row_log import last_value
from benchmarks.run_procs import (interrupt_on_sigterm, private_tmpdir, rss_mb, run_pids,
                                  start_launcher, stop)

FIRST_MINUTE_S = 60.0
LIMIT_MB = 20.0


def _vehicle_time(tmpdir: Path) -> float | None:
    for stream in tmpdir.glob("rov-sitl-*/sitl.rows"):
        try:
            return last_value(stream)
        except (OSError, ValueError):
            return None
    return None


class Samples:
    """RSS per role at the first minute of vehicle time and at the last sample."""

    def __init__(self, end_s: float = float("inf")):
        self.end_s = end_s              # vehicle time of the last tick: the loop has ended
        self.first: dict[str, float] = {}
        self.last: dict[str, float] = {}
        self.first_t = self.last_t = None
        self.peak: dict[str, float] = {}

    def take(self, pids: dict[int, str], t: float | None) -> None:
        rss = {role: rss_mb(pid) for pid, role in pids.items()}
        rss = {r: v for r, v in rss.items() if v is not None}
        for pid, role in pids.items():     # also after the loop: the launcher's figures
            self.peak[role] = max(self.peak.get(role, 0.0), rss_mb(pid, "VmHWM") or 0.0)
        if t is None or len(rss) < 3:
            return
        if t >= self.end_s or (self.last_t is not None and t <= self.last_t):
            return            # the loop has stopped: the SITL assembles its .npz (transient)
        if not self.first and t >= FIRST_MINUTE_S:
            self.first, self.first_t = rss, t
        self.last, self.last_t = rss, t

    def report(self) -> dict:
        roles = {}
        for role in ("launcher", "sitl", "autopilot"):
            a, b = self.first.get(role), self.last.get(role)
            growth = b - a if a is not None and b is not None else None
            roles[role] = {"rss_after_first_minute_mb": a, "rss_end_mb": b,
                           "growth_mb": growth, "peak_rss_mb": self.peak.get(role),
                           "ok": growth is not None and growth < LIMIT_MB}
        return {"first_sample_vehicle_s": self.first_t, "last_sample_vehicle_s": self.last_t,
                "processes": roles}


def soak(scenario: str, vehicle_s: float, speedup: str, sample_s: float, work: Path) -> dict:
    tmpdir = private_tmpdir("rov-soak-")
    args = ["--scenario", scenario, "--duration", str(vehicle_s), "--speedup", speedup,
            "--json", "--port", "0", "--can-port", "0"]
    t0 = time.monotonic()
    proc = start_launcher(args, tmpdir, work, f"soak-{scenario}")
    samples = Samples(vehicle_s - 0.02)
    try:
        while proc.poll() is None:
            samples.take(run_pids(proc.pid), _vehicle_time(tmpdir))
            time.sleep(sample_s)
    finally:
        stop(proc)
        shutil.rmtree(tmpdir, ignore_errors=True)
    out = {"scenario": scenario, "vehicle_s": vehicle_s, "speedup": speedup,
           "wall_s": time.monotonic() - t0, "launcher_exit": proc.returncode}
    out.update(samples.report())
    try:
        result = json.loads((work / f"soak-{scenario}.out").read_text())
        out["run"] = {k: result.get(k) for k in ("sim_time_s", "real_time_factor", "rmse_m")}
    except (OSError, ValueError):
        out["run"] = None
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="RSS of rov-sitl's processes over a long run")
    ap.add_argument("--scenarios", default="default,helix")
    ap.add_argument("--vehicle-s", type=float, default=7200.0, help="vehicle seconds each")
    ap.add_argument("--speedup", default="max",
                    help="max, or X: on a loaded machine 50 runs faster than max (no spinning)")
    ap.add_argument("--sample-s", type=float, default=2.0)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    interrupt_on_sigterm()
    work = private_tmpdir("rov-soak-out-")
    try:
        results = [soak(s, args.vehicle_s, args.speedup, args.sample_s, work)
                   for s in args.scenarios.split(",")]
    finally:
        shutil.rmtree(work, ignore_errors=True)
    ok = all(p["ok"] for r in results for p in r["processes"].values())
    if args.json:
        print(json.dumps({"runs": results, "limit_mb": LIMIT_MB, "ok": ok}, indent=1))
    else:
        for r in results:
            for role, p in r["processes"].items():
                print(f"{r['scenario']:10s} {role:10s} {p['rss_after_first_minute_mb']} -> "
                      f"{p['rss_end_mb']} MB ({'ok' if p['ok'] else 'FAIL'})")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
