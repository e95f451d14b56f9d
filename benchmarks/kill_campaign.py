"""Kill campaign: SIGKILL one process of a ``rov-sitl`` run at a random time, then check that
nothing of the run is left.

    python -m benchmarks.kill_campaign [--trials 20] [--targets launcher,sitl,autopilot]
                                       [--scenario helix] [--duration 30] [--max-delay-s 5]
                                       [--state DIR] [--seed 1] [--json]

A trial starts the launcher (no ``--log``, TMPDIR a private folder), waits until the target
runs, sleeps a random time (uniform up to ``--max-delay-s``), kills the target with SIGKILL and
checks (the run paced, ``paced_speedup``, so that the kill lands while it flies): no process
of the run (the launcher and every process whose environment names it) is left 2 s later; the
private TMPDIR is empty (no temporary folder, no log stream); with ``--state DIR`` (given to
the launcher), every parameter file there parses and is as before the campaign, and no
temporary file of an interrupted write is left. Whatever is left is killed before the next
trial.
"""
from __future__ import annotations

import argparse
import json
import os
import random
import shutil
import signal
import sys
import time
from pathlib import Path

from benchmarks.run_procs import (interrupt_on_sigterm, private_tmpdir, run_pids,
                                  start_launcher, wait_gone)

GRACE_S = 2.0


def _wait_for(launcher, role: str, timeout_s: float = 60.0) -> dict[int, str]:
    """Poll until a process of ``role`` runs in the launcher's run; the run's pids so far."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and launcher.poll() is None:
        pids = run_pids(launcher.pid)
        if role in pids.values():
            return pids
        time.sleep(0.01)
    return run_pids(launcher.pid)


def _state_files(state: Path | None) -> dict[str, str]:
    if state is None or not state.exists():
        return {}
    return {p.name: p.read_text() for p in state.iterdir() if p.is_file()}


def _state_problems(state: Path | None, before: dict[str, str]) -> list[str]:
    """Parameter files that do not parse or changed (no trial sets a parameter), and what
    an interrupted write would leave (a temporary file, a file set aside as corrupt)."""
    problems = []
    for name, text in _state_files(state).items():
        if name.endswith((".tmp", ".corrupt")):
            problems.append(f"{name}: left behind")
            continue
        try:
            json.loads(text)
        except ValueError as exc:
            problems.append(f"{name}: {exc}")
        if name in before and text != before[name]:
            problems.append(f"{name}: changed")
    return problems + [f"{n}: gone" for n in before if n not in _state_files(state)]


def _kill_and_watch(launcher, target: str, delay_s: float):
    """Wait for ``target``, sleep ``delay_s``, SIGKILL it: (its pid or None, the pids of the
    run left after GRACE_S, how long they took to go)."""
    pids = _wait_for(launcher, target)
    time.sleep(delay_s)
    seen = {**pids, **run_pids(launcher.pid)}
    victim = next((p for p, r in seen.items() if r == target), None)
    if victim is not None:
        try:
            os.kill(victim, signal.SIGKILL)
        except ProcessLookupError:
            victim = None
    left, waited = wait_gone(seen, GRACE_S)
    left = sorted(set(left) | set(run_pids(launcher.pid)))   # and any started meanwhile
    return victim, {p: seen.get(p, "?") for p in left}, waited


def paced_speedup(duration_s: float, max_delay_s: float) -> float:
    """The speedup at which a run of ``duration_s`` lasts twice the longest delay (at least
    real time): a kill then lands mid-run on any machine, where at ``--speedup max`` a fast one
    flies a 30 s helix in half a second, before the kill."""
    return max(duration_s / (2.0 * max(max_delay_s, 0.5)), 1.0)


def trial(n: int, target: str, delay_s: float, args, work: Path) -> dict:
    tmpdir = private_tmpdir("rov-kill-")
    cmd = ["--scenario", args.scenario, "--duration", str(args.duration), "--json",
           "--speedup", f"{paced_speedup(args.duration, args.max_delay_s):g}",
           "--port", "0", "--can-port", "0", "--give-up", "5"]
    if args.state is not None:
        cmd += ["--state", str(args.state)]
    launcher = start_launcher(cmd, tmpdir, work, f"trial{n}")
    try:
        victim, left, waited = _kill_and_watch(launcher, target, delay_s)
        litter = sorted(str(p.relative_to(tmpdir)) for p in tmpdir.rglob("*"))
    finally:
        for pid in run_pids(launcher.pid):            # clean up for the next trial
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        launcher.wait()
        shutil.rmtree(tmpdir, ignore_errors=True)
    return {"trial": n, "target": target, "delay_s": round(delay_s, 3),
            "killed": victim is not None, "left": sorted(left.values()),
            "gone_after_s": round(waited, 3), "litter": litter,
            "state_problems": _state_problems(args.state, args.state_before),
            "launcher_exit": launcher.returncode}


def campaign(args) -> dict:
    rng = random.Random(args.seed)
    args.state_before = _state_files(args.state)
    work = private_tmpdir("rov-kill-out-")
    trials = []
    try:
        for target in args.targets.split(","):
            for _ in range(args.trials):
                trials.append(trial(len(trials), target, rng.uniform(0.0, args.max_delay_s),
                                    args, work))
    finally:
        shutil.rmtree(work, ignore_errors=True)
    summary = {}
    for target in args.targets.split(","):
        mine = [t for t in trials if t["target"] == target]
        summary[target] = {"trials": len(mine), "killed": sum(t["killed"] for t in mine),
                           "processes_left": sum(bool(t["left"]) for t in mine),
                           "litter": sum(bool(t["litter"]) for t in mine),
                           "state_problems": sum(bool(t["state_problems"]) for t in mine),
                           "max_gone_after_s": max((t["gone_after_s"] for t in mine), default=0)}
    ok = all(s["processes_left"] == 0 and s["litter"] == 0 and s["state_problems"] == 0
             for s in summary.values())
    return {"summary": summary, "ok": ok, "trials": trials}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="SIGKILL campaign against rov-sitl's processes")
    ap.add_argument("--trials", type=int, default=20, help="trials per target")
    ap.add_argument("--targets", default="launcher,sitl,autopilot")
    ap.add_argument("--scenario", default="helix")
    ap.add_argument("--duration", type=float, default=30.0, help="vehicle seconds per run")
    ap.add_argument("--max-delay-s", type=float, default=5.0)
    ap.add_argument("--state", type=Path, default=None, help="--state folder for the runs")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    interrupt_on_sigterm()
    out = campaign(args)
    if args.json:
        print(json.dumps(out, indent=1))
    else:
        for target, s in out["summary"].items():
            print(f"{target:10s} {s}")
    return 0 if out["ok"] else 1


if __name__ == "__main__":
    sys.exit(main())
