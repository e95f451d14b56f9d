"""Issue 11: one scenario per failsafe (config/scenarios/faults/), each run in the full
two-process SITL (``rov-sitl``, by benchmarks/failsafes.py) and its expected outcome asserted:
the texts and their severities, the HEARTBEAT, the thrusters, and when it happened."""
from __future__ import annotations

import numpy as np

from benchmarks.failsafes import row, run_fault

MAV_STATE_CRITICAL = 5
ARMED_BIT = 128


def index_of(msgs, prefix: str) -> int:
    found = [i for i, m in enumerate(msgs)
             if m.get_type() == "STATUSTEXT" and m.text.startswith(prefix)]
    assert found, f"no STATUSTEXT {prefix!r}"
    return found[0]


def test_sensor_link_silent_disarms_and_no_mission_resumes(tmp_path):
    run = run_fault("sensor_link_silent", tmp_path / "logs")
    assert run.code == 0 and run.result["sitl_exit"] == 0, run.stderr[-3000:]
    assert 0.9 < row(run)["detected_after_s"] < 1.5        # SENSOR_SILENT_S 1.0 + a loop pass
    msgs = run.tlog()
    lost, back = index_of(msgs, "Sensor data lost"), index_of(msgs, "Sensor data back")
    assert msgs[lost].text == "Sensor data lost: disarmed" and msgs[lost].severity == 2
    assert msgs[back].text == "Sensor data back: disarmed until armed"
    assert msgs[back].severity == 5 and lost < back
    beats = [(i, m) for i, m in enumerate(msgs) if m.get_type() == "HEARTBEAT"]
    assert [m for i, m in beats if i < lost][-1].base_mode & ARMED_BIT, "armed in AUTO first"
    during = [m for i, m in beats if lost < i < back]
    assert during and all(m.system_status == MAV_STATE_CRITICAL for m in during)
    after = [m for i, m in beats if i > lost]
    assert after and not any(m.base_mode & ARMED_BIT for m in after), "re-armed by itself"
    sitl, cols = run.sitl_log()
    t = sitl[:, cols.index("t")]
    cmds = sitl[:, [i for i, c in enumerate(cols) if c.startswith("cmd")]]
    assert np.abs(cmds[t < 4.0]).max() > 0.0, "the thrusters flew before the fault"
    assert np.all(cmds[t > 4.1] == 0.0), "thrust after the sensor loss: a mission resumed"
    assert "Traceback" not in run.stderr
