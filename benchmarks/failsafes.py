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

from autopilot.core.parameters import PERSIST_FORMAT, PERSIST_VERSION  # noqa: E402
from sitl.scenario import load_scenario  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]



@dataclass(frozen=True)
class Failsafe:
    parameters: str
    injected_by: str
    text: str                      # the STATUSTEXT it starts with
    action: str
    cleared_by: str
    fault_at_s: float | None       # simulated time of the fault; None: a wall-time fault, its
                                   # delay from the autopilot's "(<s> s since a tick)"
    params: tuple = ()             # (name, value) set before the run (its --state)
    thrusters: str = "hil"         # rov-sitl --thrusters


FAILSAFES = {
    "sensor_link_silent": Failsafe(
        "none (SENSOR_SILENT_S 1.0 s, autopilot/runtime.py)",
        "faults: sensor_link_silent (the SITL sends nothing for 2 s wall)",
        "Sensor data lost", "disarm (CRITICAL text, system_status CRITICAL)",
        "ticks again: NOTICE text, failsafe cleared, stays disarmed until the pilot arms", None),
    "battery_low": Failsafe(
        "BATT_LOW_VOLT 10.5, BATT_LOW_TIMER 10, BATT_FS_LOW_ACT 3 (default 0; also "
        "BATT_CRT_VOLT, BATT_LOW_MAH, BATT_CRT_MAH, BATT_CAPACITY, BATT_FS_CRT_ACT)",
        "faults: battery_sag 7 V at 2 s (a failed cell)",
        "Battery 1 is low", "BATT_FS_LOW_ACT 3: SURFACE (0 none, 1 warn, 2 disarm); CRITICAL "
        "text, system_status CRITICAL, SYS_STATUS battery unhealthy",
        "latched until restart (ArduPilot)", 2.0, (("BATT_FS_LOW_ACT", 3),)),
    "leak": Failsafe(
        "FS_LEAK_ENABLE 1 (0 disabled, 1 warn only, 2 surface)",
        "faults: leak at 3 s for 3 s (NAMED_VALUE_INT LEAK on the lockstep link)",
        "Leak Detected", "FS_LEAK_ENABLE 1: warn (CRITICAL text every 20 s, system_status "
        "CRITICAL); 2: SURFACE", "dry again: cleared at once (system_status ACTIVE)", 3.0),
    "over_temperature": Failsafe(
        "FS_TEMP_ENABLE 1 (default 0), FS_TEMP_MAX 62", "faults: over_temperature 70 C at 3 s",
        "Internal temperature critical!", "warn only (WARNING text every 30 s, system_status "
        "CRITICAL)", "a reading below FS_TEMP_MAX: cleared at once", 3.0,
        (("FS_TEMP_ENABLE", 1),)),
    "over_pressure": Failsafe(
        "FS_PRESS_ENABLE 1 (default 0), FS_PRESS_MAX 105000",
        "faults: over_pressure 110000 Pa at 3 s", "Internal pressure critical!",
        "warn only (WARNING text every 30 s, system_status CRITICAL)",
        "a reading below FS_PRESS_MAX: cleared at once", 3.0, (("FS_PRESS_ENABLE", 1),)),
    # the navigation failsafes (autopilot/core/nav_failsafes.py), on the sensor-health states
    "imu_dropout": Failsafe(
        "none (the main-loop failsafe: sensor health, 0.5 s)",
        "faults: sensor_dropout imu at 3 s for 2 s (HIL_SENSOR's IMU bits clear)",
        "IMU data lost", "disarm (CRITICAL text, system_status CRITICAL, SYS_STATUS gyro and "
        "accel unhealthy)", "IMU back: NOTICE text, stays disarmed until the pilot arms", 3.0),
    "imu_freeze": Failsafe(
        "none (sensor health: 10 identical samples over 0.5 s)",
        "faults: sensor_freeze imu at 3 s", "IMU frozen", "disarm (CRITICAL text)",
        "IMU varying again: NOTICE text, stays disarmed", 3.0),
    "depth_dropout": Failsafe(
        "none (ArduSub failsafe_sensors_check; sensor health 0.5 s)",
        "faults: sensor_dropout depth at 3 s for 3 s", "Depth sensor error!",
        "MANUAL if the mode holds depth (CRITICAL text, system_status CRITICAL, SYS_STATUS "
        "pressure unhealthy)", "healthy again: INFO text, the mode stays MANUAL", 3.0),
    "depth_freeze": Failsafe(
        "none (sensor health: 10 identical readings over 0.5 s)",
        "faults: sensor_freeze depth at 3 s", "Depth sensor error!", "MANUAL (CRITICAL text)",
        "varying again: INFO text", 3.0),
    "compass_dropout": Failsafe(
        "none (sensor health 0.5 s)", "faults: sensor_dropout compass at 3 s for 3 s",
        "Compass data lost", "warn (WARNING text, SYS_STATUS mag unhealthy); heading on the "
        "gyro", "back: INFO text", 3.0),
    "compass_freeze": Failsafe(
        "none (sensor health)", "faults: sensor_freeze compass at 3 s", "Compass frozen",
        "warn (WARNING text), not fused", "varying again: INFO text", 3.0),
    "dvl_dropout": Failsafe(
        "none (sensor health: 5 periods of each track)",
        "faults: sensor_dropout dvl at 3 s for 3 s", "DVL bottom lock lost",
        "warn (WARNING texts, SYS_STATUS VISION_POSITION unhealthy); USBL and IMU carry the "
        "estimate", "back: INFO texts", 3.0),
    "dvl_freeze": Failsafe(
        "none (sensor health)", "faults: sensor_freeze dvl at 3 s", "DVL bottom track frozen",
        "warn (WARNING text), not fused", "varying again: INFO text", 3.0),
    "dvl_bottom_lock_loss": Failsafe(
        "none (sensor health: 5 periods at 10 Hz)", "faults: dvl_bottom_lock_loss at 3 s for 3 s",
        "DVL bottom lock lost", "warn (WARNING text); the water track goes on",
        "lock back: INFO text", 3.0),
    "usbl_dropout": Failsafe(
        "none (sensor health: 5 periods at 5 Hz); then the position failsafe (sigma > 5 m: "
        "ALT_HOLD)", "faults: sensor_dropout usbl at 3 s", "USBL data lost",
        "warn (WARNING text, SYS_STATUS GPS unhealthy); DVL dead reckoning",
        "fixes back: INFO text", 3.0),
    "usbl_freeze": Failsafe(
        "none (sensor health: 10 identical fixes)", "faults: sensor_freeze usbl at 3 s",
        "USBL frozen", "warn (WARNING text), not fused", "varying again: INFO text", 3.0),
    "ekf_compass_bias": Failsafe(
        "FS_EKF_ACTION 2 (default 0; 1 warn only), FS_EKF_THRESH 0.8",
        "faults: sensor_bias compass 60 deg at 3 s (beyond the 5-sigma innovation gate)",
        "EKF bad", "FS_EKF_ACTION 2: disarm (WARNING text, system_status CRITICAL, SYS_STATUS "
        "AHRS unhealthy)", "both test ratios under FS_EKF_THRESH", 3.0,
        (("FS_EKF_ACTION", 2),)),
    "crash_yaw_torque": Failsafe(
        "FS_CRASH_CHECK 2 (default 0; 1 warn only)",
        "faults: disturbance_step N = 80 N m at 3 s (the thrusters give about 36)",
        "Crash detected", "FS_CRASH_CHECK 2: disarm (WARNING text)",
        "heading error back under 30 deg, or disarmed", 3.0, (("FS_CRASH_CHECK", 2),)),
    "position_lost": Failsafe(
        "none (position_valid_sigma_m 5 m, config/estimator/default.yaml; ArduSub: POSHOLD "
        "without position_ok())", "faults: sensor_dropout usbl and dvl at 3 s",
        "Position estimate lost", "ALT_HOLD (CRITICAL text, SYS_STATUS XY position control "
        "unhealthy)", "a position fix accepted: INFO text, the mode stays ALT_HOLD", 3.0),
    "depth_limit": Failsafe(
        "FENCE_ALT_MIN -0.5 (default -100)", "the helix descending past 0.5 m at 5 s",
        "Depth limit", "SURFACE (CRITICAL text, system_status CRITICAL)",
        "back above the limit", 5.0, (("FENCE_ALT_MIN", -0.5),)),
    # faults no ArduSub failsafe covers: what the vehicle does (tests/test_failsafe_scenarios.py)
    "thruster_stuck": Failsafe(
        "none (ArduSub has none; HIL gives no ESC feedback)",
        "thruster_faults: front_right stuck at +0.5 (17 N) from 3 s", "(no text: SATURATN)",
        "none: the others saturate, depth and heading held, pushed off the track, armed in AUTO",
        "-", 3.0),
    "current_beyond_thrust": Failsafe(
        "none", "faults: current_step 3 m/s across the helix at 3 s for 4 s (holds ~1.5)",
        "(no text: SATURATN)", "none: pushed off the track, heading and depth held, armed in AUTO",
        "the current back on its schedule: the track regained", 3.0),
    "esc_silent": Failsafe(
        "none (the ESC status timeout 0.5 s, thruster_health.py)",
        "thruster_faults: front_right silent at 3 s (CAN)", "Thruster 1 (front_right) ESC silent",
        "re-allocate over the five others (CRITICAL text, SYS_STATUS motor outputs unhealthy)",
        "status heard again: NOTICE text, back in the allocation", 3.0, thrusters="can"),
    "esc_fault": Failsafe(
        "none (the ESC's own fault report, thruster_health.py)",
        "thruster_faults: rear_left fault at 3 s (serial board)", "Thruster 4 (rear_left) ESC fault",
        "re-allocate over the five others (CRITICAL text)", "latched until disarmed", 3.0,
        thrusters="serial"),
    "gcs_silent": Failsafe(
        "FS_GCS_ENABLE 2 (ArduSub's default: disarm; 1 warn, 3 depth hold, 4 surface), "
        "FS_GCS_TIMEOUT 5 (wall s)",
        "faults: gcs_silent at 3 s for 8 s (the launcher's scripted GCS stops its HEARTBEAT; "
        "real time)", "GCS heartbeat lost", "FS_GCS_ENABLE 2: disarm (CRITICAL text)",
        "a heartbeat again: 'GCS heartbeat regained' (INFO), stays disarmed", 3.0),
    "pilot_silent": Failsafe(
        "FS_PILOT_INPUT 2 (ArduSub's default: disarm; 1 warn only, 0 disabled), FS_PILOT_TIMEOUT 3",
        "faults: pilot_silent at 3 s for 5 s (the launcher's scripted GCS stops its "
        "MANUAL_CONTROL, its HEARTBEAT goes on; real time)", "Lost manual control",
        "FS_PILOT_INPUT 2: disarm (CRITICAL text)",
        "MANUAL_CONTROL again: cleared at once, stays disarmed", 3.0,
        (("FS_PILOT_INPUT", 2),)),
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
        if not (self.log_dir / "gcs.tlog").exists():      # a run that never got going
            return []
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


def run_fault(name: str, log_dir: Path, timeout_s: float | None = None) -> FaultRun:
    """``rov-sitl --scenario faults/<name> --json --log log_dir`` to completion, its stderr
    lines timed as they arrive. The process group is killed on the way out; a run past
    ``timeout_s`` (default: 60 s plus twice the scenario's simulated time, a loaded machine's
    pace) is a FaultRun with code -1 and what it printed."""
    if timeout_s is None:
        timeout_s = 60.0 + 2.0 * load_scenario(f"faults/{name}").duration_s
    cmd = [sys.executable, "-m", "sitl.launcher", "--scenario", f"faults/{name}", "--json",
           "--log", str(log_dir), "--state", str(_state(name, log_dir)),
           "--thrusters", FAILSAFES[name].thrusters]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)
    run = FaultRun(name, -1, {}, log_dir)
    try:
        out, run.stderr = proc.communicate(timeout=timeout_s)
        run.code = proc.returncode
        run.result = json.loads(out) if run.code == 0 else {}
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        _, run.stderr = proc.communicate()
        run.stderr += f"\n[failsafes] killed after {timeout_s:g} s"
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    return run


def _state(name: str, log_dir: Path) -> Path:
    """A --state folder holding the failsafe's parameters (as a GCS would have set them)."""
    state = log_dir.parent / f"{log_dir.name}-state"
    state.mkdir(parents=True, exist_ok=True)
    gains = load_scenario(f"faults/{name}").gains
    (state / f"params-{gains}.json").write_text(json.dumps(
        {"format": PERSIST_FORMAT, "version": PERSIST_VERSION,
         "params": dict(FAILSAFES[name].params)}))
    return state


def sim_time_s(msgs: list, msg) -> float:
    """Simulated time of a tlog message: the tlog stamps sim time from a base that the
    messages with time_boot_ms give."""
    ref = next(m for m in msgs if hasattr(m, "time_boot_ms"))
    return msg._timestamp - (ref._timestamp - ref.time_boot_ms / 1000.0)


def row(run: FaultRun) -> dict:
    f = FAILSAFES[run.name]
    msgs = run.tlog()
    texts = [m for m in msgs if m.get_type() == "STATUSTEXT"]
    since = -1.0 if f.fault_at_s is None else f.fault_at_s - 0.5     # not a text from before
    hit = next((m for m in texts if m.text.startswith(f.text)
                and sim_time_s(msgs, m) >= since), None)
    if f.fault_at_s is None:
        after = run.detected_after_s(f.text)
    else:
        after = None if hit is None else round(sim_time_s(msgs, hit) - f.fault_at_s, 3)
    return {"failsafe": run.name, "parameters": f.parameters, "injected_by": f.injected_by,
            "detected_after_s": after, "action": f.action, "cleared_by": f.cleared_by,
            "exit": run.code, "text": None if hit is None else hit.text,
            "texts": [f"{m.text} ({m.severity})" for m in texts
                      if not m.text.startswith(("Mission", "Arm"))]}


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
