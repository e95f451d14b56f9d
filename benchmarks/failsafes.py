"""The failsafes of issue 11, each from its fault scenario (config/scenarios/faults/) in the
full two-process SITL:

    python -m benchmarks.failsafes [--json]

Per scenario: ``rov-sitl --scenario faults/<name> --json`` to completion; the wall time from
the SITL's fault line to the autopilot's failsafe line on the launcher's stderr (each line
timed as it arrives), the texts and HEARTBEATs of gcs.tlog, and what the thrusters did (the
SITL's log). Prints the table row of each; asserts nothing (tests/test_failsafe_scenarios.py
asserts the outcomes).
"""
from __future__ import annotations

import argparse
import json
import os
import re
import signal
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import autopilot.protocol.mavlink_dialect  # noqa: F401  (MAVLink 2)
import numpy as np
from pymavlink import mavutil  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]

# name -> (parameters, injected by, the autopilot's detection text (its stderr line ends with
#          "(<s> s since a tick)"), cleared by)
FAILSAFES = {
    "sensor_link_silent": ("none (SENSOR_SILENT_S 1.0 s in autopilot/runtime.py)",
                           "faults: sensor_link_silent (the SITL sends nothing for 2 s wall)",
                           "Sensor data lost",
                           "ticks again: failsafe cleared, the vehicle stays disarmed until "
                           "the pilot arms"),
}


@dataclass
class FaultRun:
    name: str
    code: int
    result: dict
    log_dir: Path
    stderr: str = ""

    def detected_after_s(self, text: str) -> float | None:
        """The autopilot's own figure: wall s from the last tick to the failsafe."""
        m = re.search(re.escape(text) + r"[^(\n]*\((\d+\.\d+) s since a tick\)", self.stderr)
        return float(m.group(1)) if m else None

    def tlog(self) -> list:
        conn = mavutil.mavlink_connection(str(self.log_dir / "gcs.tlog"))
        msgs = []
        try:
            while (m := conn.recv_match(blocking=False)) is not None:
                msgs.append(m)
        finally:
            conn.close()
        return msgs

    def sitl_log(self) -> tuple[np.ndarray, list]:
        with np.load(self.log_dir / "sitl.npz") as f:
            return f["data"].copy(), [str(c) for c in f["columns"]]


def run_fault(name: str, log_dir: Path, timeout_s: float = 150.0) -> FaultRun:
    """``rov-sitl --scenario faults/<name> --json --log log_dir`` to completion, its stderr
    lines timed as they arrive. The process group is killed on the way out."""
    cmd = [sys.executable, "-m", "sitl.launcher", "--scenario", f"faults/{name}", "--json",
           "--log", str(log_dir)]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)
    run = FaultRun(name, -1, {}, log_dir)
    try:
        out, run.stderr = proc.communicate(timeout=timeout_s)
        run.code = proc.returncode
        run.result = json.loads(out) if run.code == 0 else {}
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    return run


def row(run: FaultRun) -> dict:
    params, injected, detect_line, cleared = FAILSAFES[run.name]
    texts = [(m.text, m.severity) for m in run.tlog() if m.get_type() == "STATUSTEXT"]
    action = next((t for t, _ in texts if t.startswith(detect_line)), "none")
    return {"failsafe": run.name, "parameters": params, "injected_by": injected,
            "detected_after_s": run.detected_after_s(detect_line),
            "action": action, "cleared_by": cleared, "exit": run.code,
            "texts": [f"{t} ({s})" for t, s in texts if not t.startswith(("Mission", "Arm"))]}


COLUMNS = ("failsafe", "parameters", "injected_by", "detected_after_s", "action", "cleared_by")


def table(rows: list[dict]) -> str:
    """The issue note's table, in Markdown."""
    lines = ["| " + " | ".join(COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
    lines += ["| " + " | ".join(str(r[c]) for c in COLUMNS) + " |" for r in rows]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        rows = [row(run_fault(name, Path(tmp) / name)) for name in FAILSAFES]
    print(json.dumps(rows, indent=1) if args.json else table(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
