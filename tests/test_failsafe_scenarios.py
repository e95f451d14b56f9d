"""Issue 11: one scenario per failsafe (config/scenarios/faults/), each run in the full
two-process SITL (``rov-sitl``, by benchmarks/failsafes.py) and its expected outcome asserted:
the texts and their severities, the HEARTBEAT, the thrusters, and when it happened."""
from __future__ import annotations

import numpy as np
import pytest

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


def test_battery_low_after_its_timer_reported_and_latched(tmp_path):
    run = run_fault("battery_low", tmp_path / "logs")
    assert run.code == 0 and run.result["sitl_exit"] == 0, run.stderr[-3000:]
    r = row(run)
    assert 10.0 <= r["detected_after_s"] <= 10.6, r            # BATT_LOW_TIMER, 10 Hz samples
    msgs = run.tlog()
    low = index_of(msgs, "Battery 1 is low")
    assert msgs[low].severity == 2 and msgs[low].text.endswith("mAh")
    assert sum(1 for m in msgs if m.get_type() == "STATUSTEXT"
               and m.text.startswith("Battery")) == 1            # reported once, latched
    beats = [(i, m) for i, m in enumerate(msgs) if m.get_type() == "HEARTBEAT"]
    after = [m for i, m in beats if i > low]
    assert after and all(m.system_status == MAV_STATE_CRITICAL for m in after[:-1])
    assert all(m.base_mode & ARMED_BIT for m in after[:-1])
    assert after[0].custom_mode == 3 or after[1].custom_mode == 9  # AUTO, then SURFACE
    assert all(m.custom_mode == 9 for m in after[2:-1])           # BATT_FS_LOW_ACT 3: SURFACE
    status = [(i, m) for i, m in enumerate(msgs) if m.get_type() == "SYS_STATUS"]
    battery_bit = 1 << 25                                         # MAV_SYS_STATUS_SENSOR_BATTERY
    early = [m for i, m in status if i < low]
    assert early[0].voltage_battery > 15000                       # a full 4S pack
    assert max(m.current_battery for m in early) > 0             # the thrusters' draw
    assert all(m.onboard_control_sensors_health & battery_bit for m in early)
    late = [m for i, m in status if i > low]
    assert late and not late[0].onboard_control_sensors_health & battery_bit
    assert late[0].voltage_battery < 10500 and 0 <= late[0].battery_remaining <= 100
    batt = [m for m in msgs if m.get_type() == "BATTERY_STATUS"]
    assert batt[-1].current_consumed > 0 and batt[-1].voltages[0] < 10500


def test_leak_warns_while_wet_and_clears_when_dry(tmp_path):
    from benchmarks.failsafes import sim_time_s
    run = run_fault("leak", tmp_path / "logs")
    assert run.code == 0 and run.result["sitl_exit"] == 0, run.stderr[-3000:]
    assert 0.0 <= row(run)["detected_after_s"] <= 0.15          # read at 10 Hz
    msgs = run.tlog()
    wet = index_of(msgs, "Leak Detected")
    assert msgs[wet].severity == 2
    beats = [m for m in msgs if m.get_type() == "HEARTBEAT"]
    during = [m for m in beats if 3.2 < sim_time_s(msgs, m) < 5.9]
    assert during and all(m.system_status == MAV_STATE_CRITICAL for m in during)
    assert all(m.base_mode & ARMED_BIT and m.custom_mode == 3 for m in during)   # AUTO flies on
    dry = [m for m in beats if 6.3 < sim_time_s(msgs, m) < 9.9]
    assert dry and all(m.system_status == 4 for m in dry)       # MAV_STATE_ACTIVE: cleared


@pytest.mark.parametrize("name, text", [("over_temperature", "Internal temperature critical!"),
                                        ("over_pressure", "Internal pressure critical!")])
def test_enclosure_failsafe_after_2_s_warns_and_flies_on(tmp_path, name, text):
    from benchmarks.failsafes import sim_time_s
    run = run_fault(name, tmp_path / "logs")
    assert run.code == 0 and run.result["sitl_exit"] == 0, run.stderr[-3000:]
    assert 2.0 <= row(run)["detected_after_s"] <= 2.15, row(run)    # 2 s above, 10 Hz reading
    msgs = run.tlog()
    hit = index_of(msgs, text)
    assert msgs[hit].severity == 4                                  # MAV_SEVERITY_WARNING
    beats = [m for m in msgs if m.get_type() == "HEARTBEAT"]
    before = [m for m in beats if 1.0 < sim_time_s(msgs, m) < 4.9]
    assert before and all(m.system_status == 4 for m in before)     # ACTIVE until 2 s above
    after = [m for m in beats if 5.3 < sim_time_s(msgs, m) < 9.9]
    assert after and all(m.system_status == MAV_STATE_CRITICAL and m.base_mode & ARMED_BIT
                         for m in after)


# ------------------------------------------------------------------ navigation failsafes
MANUAL, AUTO = 19, 3
BITS = {"gyro": 1 << 0, "mag": 1 << 2, "pressure": 1 << 3, "gps": 1 << 5, "dvl": 1 << 7}

# scenario: (text, severity, detected after the fault (s, sim; a dropout counts from the last
#            sample before it), armed after, mode after,
#            the SYS_STATUS bit that goes unhealthy, the text when it clears or None)
NAV = {
    "imu_dropout": ("IMU data lost: disarmed", 2, (0.45, 0.65), False, None, "gyro",
                    "IMU data back: disarmed until armed"),
    "imu_freeze": ("IMU frozen: disarmed", 2, (0.45, 0.65), False, None, "gyro", None),
    "depth_dropout": ("Depth sensor error!", 2, (0.45, 0.65), True, MANUAL, "pressure",
                      "Depth sensor back"),
    "depth_freeze": ("Depth sensor error!", 2, (0.45, 0.65), True, MANUAL, "pressure", None),
    "compass_dropout": ("Compass data lost", 4, (0.45, 0.65), True, AUTO, "mag",
                        "Compass back"),
    "compass_freeze": ("Compass frozen", 4, (0.45, 0.65), True, AUTO, "mag", None),
    "dvl_dropout": ("DVL bottom lock lost", 4, (0.35, 0.65), True, AUTO, "dvl",
                    "DVL bottom track back"),
    "dvl_freeze": ("DVL bottom track frozen", 4, (0.9, 1.15), True, AUTO, None, None),
    "dvl_bottom_lock_loss": ("DVL bottom lock lost", 4, (0.35, 0.65), True, AUTO, None,
                             "DVL bottom track back"),
    "usbl_dropout": ("USBL data lost", 4, (0.75, 1.15), True, AUTO, "gps", None),
    "usbl_freeze": ("USBL frozen", 4, (1.8, 2.25), True, AUTO, "gps", None),
    "ekf_compass_bias": ("EKF bad", 4, (1.9, 2.3), False, None, None, None),
    "crash_yaw_torque": ("Crash detected", 4, (2.0, 6.0), False, None, None, None),
    "esc_silent": ("Thruster 1 (front_right) ESC silent: re-allocating", 2, (0.3, 0.8), True,
                   AUTO, None, None),
    "esc_fault": ("Thruster 4 (rear_left) ESC fault", 2, (0.0, 0.3), True, AUTO, None, None),
    "position_lost": ("Position estimate lost: ALT_HOLD", 2, (60.0, 146.0), True, 2, None,
                      None),
    "depth_limit": ("Depth limit 0.5 m exceeded: SURFACE", 2, (-0.5, 1.0), True, 9, None,
                    None),
}


@pytest.mark.parametrize("name", list(NAV))
def test_navigation_failsafe(tmp_path, name):
    from benchmarks.failsafes import sim_time_s
    text, severity, (lo, hi), armed, mode, bit, cleared = NAV[name]
    run = run_fault(name, tmp_path / "logs")
    assert run.code == 0 and run.result["sitl_exit"] == 0, run.stderr[-3000:]
    assert "Traceback" not in run.stderr
    r = row(run)
    assert r["text"] == text and lo <= r["detected_after_s"] <= hi, r
    msgs = run.tlog()
    hit = index_of(msgs, text)
    assert msgs[hit].severity == severity
    t_hit = sim_time_s(msgs, msgs[hit])
    beats = [m for m in msgs[hit + 1:] if m.get_type() == "HEARTBEAT"][:-1]   # not the last
    assert beats and all(bool(m.base_mode & ARMED_BIT) == armed for m in beats), name
    if mode is not None:
        assert all(m.custom_mode == mode for m in beats[1:]), [m.custom_mode for m in beats]
    if not armed:
        sitl, cols = run.sitl_log()
        t = sitl[:, cols.index("t")]
        cmds = sitl[:, [i for i, c in enumerate(cols) if c.startswith("cmd")]]
        assert np.all(cmds[t > t_hit + 0.1] == 0.0), "thrust after the disarm"
    if bit is not None:
        status = [m for m in msgs if m.get_type() == "SYS_STATUS"]
        before = [m for m in status if 1.0 < sim_time_s(msgs, m) < 2.9]
        # the bit is any of its sensors: DVL bottom and water track, GPS and USBL fixes
        start = t_hit + (1.0 if bit in ("dvl", "gps") else 0.1)
        during = [m for m in status if start < sim_time_s(msgs, m) < start + 1.0]
        assert before and all(m.onboard_control_sensors_health & BITS[bit] for m in before)
        assert during and not any(m.onboard_control_sensors_health & BITS[bit] for m in during)
    if cleared is not None:
        back = index_of(msgs, cleared)
        assert back > hit


def saturation_after(msgs, t0: float) -> list:
    """SATURATN (the share of the last second's ticks saturated) after sim time ``t0``."""
    from benchmarks.failsafes import sim_time_s
    return [m.value for m in msgs if m.get_type() == "NAMED_VALUE_FLOAT"
            and m.name == "SATURATN" and sim_time_s(msgs, m) > t0] or [0.0]


def test_a_stuck_thruster_saturates_the_others_but_depth_and_heading_hold(tmp_path):
    """thruster_stuck: front_right at +0.5 from 3 s, whatever it is sent. No failsafe fires;
    the vehicle stays armed in AUTO, holds its depth and its heading within 45 deg."""
    run = run_fault("thruster_stuck", tmp_path / "logs")
    assert run.code == 0 and run.result["sitl_exit"] == 0, run.stderr[-3000:]
    sitl, cols = run.sitl_log()
    t = sitl[:, cols.index("t")]
    f0 = sitl[t > 4.0, cols.index("f0")]                        # after its 0.1 s lag
    assert np.allclose(f0, 16.9, atol=0.3), "not stuck at half forward (16.9 N)"
    assert sitl[t > 4.0, cols.index("cmd0")].min() < 0.0      # the autopilot pulls against it
    msgs = run.tlog()
    beats = [m for m in msgs if m.get_type() == "HEARTBEAT"][:-1]
    assert all(m.base_mode & ARMED_BIT and m.custom_mode == AUTO for m in beats[3:])
    texts = [m.text for m in msgs if m.get_type() == "STATUSTEXT"]
    assert not any(tx.startswith("Crash") for tx in texts)
    assert max(saturation_after(msgs, 4.0)) > 0.5               # NAMED_VALUE_FLOAT SATURATN
    with np.load(run.log_dir / "run.npz") as f:
        tt, truth, ref = f["t"], f["truth"], f["reference"]
    assert np.abs(truth[tt > 3.0, 2] - ref[tt > 3.0, 2]).max() < 0.1
    with np.load(run.log_dir / "autopilot.npz") as f:
        ap, names = f["data"], [str(c) for c in f["columns"]]
    late = ap[:, names.index("t")] > 3.0
    dpsi = np.angle(np.exp(1j * (ap[late, names.index("psi_d")] - ap[late, names.index("psi")])))
    assert np.nanmax(np.abs(np.degrees(dpsi))) < 45.0


def test_a_current_beyond_the_thrust_limit_pushes_but_does_not_upset(tmp_path):
    """current_beyond_thrust: 3 m/s across the helix for 4 s; thrust saturates, the vehicle is
    pushed off the track but keeps its heading, stays armed, and comes back afterwards."""
    run = run_fault("current_beyond_thrust", tmp_path / "logs")
    assert run.code == 0 and run.result["sitl_exit"] == 0, run.stderr[-3000:]
    msgs = run.tlog()
    texts = [m.text for m in msgs if m.get_type() == "STATUSTEXT"]
    assert not any(tx.startswith("Crash") for tx in texts)
    assert max(saturation_after(msgs, 4.0)) > 0.5               # NAMED_VALUE_FLOAT SATURATN
    beats = [m for m in msgs if m.get_type() == "HEARTBEAT"][:-1]
    assert all(m.base_mode & ARMED_BIT and m.custom_mode == AUTO for m in beats[3:])
    with np.load(run.log_dir / "run.npz") as f:
        t, truth, ref = f["t"], f["truth"], f["reference"]
    err = np.hypot(*(truth[:, :2] - ref[:, :2]).T)
    pushed = err[(t > 6.0) & (t < 7.0)].max()
    assert pushed > 0.5, pushed                               # the current won for a while
    assert err[t > 13.0].max() < 0.5 * pushed, (pushed, err[t > 13.0].max())
