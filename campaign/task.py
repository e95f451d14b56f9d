"""One campaign run on a worker: ``execute(RunSpec) -> Row``. It never raises for the run's
own failure (a bad value, a diverging vehicle, a refused fault): that is a row with its error
text, so one bad point never loses a campaign. It writes nothing but temporary files; the
client stores the row."""
from __future__ import annotations

import gc
import json
import os
import socket
import subprocess
import sys
import tempfile
import time
import traceback
from pathlib import Path

import yaml

from campaign.spec import RunSpec
from campaign.store import Row
from config.scenario_keys import open_scenario

SITL_TIMEOUT_S = 3600.0


def execute(run: RunSpec) -> Row:
    start = time.perf_counter()
    try:
        metrics, error = RUNNERS[run.runner](run), None
    except Exception as exc:                       # the run's failure is its row
        metrics = None
        error = f"{type(exc).__name__}: {exc}"[:2000]
        if not isinstance(exc, (ValueError, RuntimeError)):
            error += "\n" + traceback.format_exc(limit=-3)[-2000:]
    return Row(run.key, run.point, metrics, error, time.perf_counter() - start, worker_name())


def worker_name() -> str:
    try:
        from distributed import get_worker
        return str(get_worker().address)
    except (ImportError, ValueError):
        return f"{socket.gethostname()}:{os.getpid()}"


# ---------------------------------------------------------------------- the runners
def run_inprocess(run: RunSpec) -> dict:
    from campaign.runner import run as fly
    _freeze_heap()
    return fly(run.scenario, run.duration_s, None, run.overrides)


_heap_frozen = False


def _freeze_heap() -> None:
    """Once per worker process, its modules imported: what the heap holds (~10^5 objects of
    the interpreter, Dask, numpy) put out of the cyclic collector's reach (``gc.freeze``).
    Else a full collection walks all of it (~60 ms) about every other run; the runs' own
    objects are collected as before."""
    global _heap_frozen
    if not _heap_frozen:
        gc.freeze()
        _heap_frozen = True


def run_closed_loop(run: RunSpec) -> dict:
    """benchmarks/closed_loop.py (the paper's runs: perfect measurements, no autopilot
    pipeline); the figures of benchmarks/paper.py's tables."""
    from benchmarks.closed_loop import simulate
    from sitl.scenario import load_scenario
    scenario = load_scenario(run.scenario, run.overrides)
    if run.duration_s is not None:
        import dataclasses
        scenario = dataclasses.replace(scenario, duration_s=run.duration_s)
    wall = time.perf_counter()
    log = simulate(scenario, scenario.controller)
    out = {"scenario": run.scenario, "runner": "closed_loop", "controller": scenario.controller,
           **log.metrics(scenario.current_on_s).as_dict()}
    out["wall_s"] = time.perf_counter() - wall
    out["real_time_factor"] = scenario.duration_s / out["wall_s"]
    return out


def run_sitl(run: RunSpec) -> dict:
    """``rov-sitl --json`` on the scenario with the run's overrides written to a YAML file."""
    with tempfile.TemporaryDirectory(prefix="rov-campaign-") as tmp:
        cfg = open_scenario(run.scenario, run.overrides)
        path = Path(tmp) / f"{Path(run.scenario).name}.yaml"
        path.write_text(yaml.safe_dump(cfg.data, sort_keys=False))
        cmd = [sys.executable, "-m", "sitl.launcher", "--scenario", str(path), "--thrusters",
               run.thrusters, "--speedup", "max", "--json", "--log", str(Path(tmp) / "log")]
        if run.duration_s is not None:
            cmd += ["--duration", str(run.duration_s)]
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=SITL_TIMEOUT_S)
        if proc.returncode != 0:
            raise RuntimeError(f"rov-sitl exited {proc.returncode}: "
                               f"{proc.stderr.strip()[-1500:]}")
        return json.loads(proc.stdout)


RUNNERS = {"inprocess": run_inprocess, "sitl": run_sitl, "closed_loop": run_closed_loop}
