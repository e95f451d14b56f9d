"""Bad input gets a clear error, never a traceback (issue 11, item 5): one test per item of
the issue's list, each an exit code 1 or 2 (or a ConfigError / MissionFileError for the
library calls) and one line naming what is wrong."""
from __future__ import annotations

import math
import signal
import socket
import subprocess
import sys
import time

import pytest
import yaml

from autopilot import main as autopilot_main
from autopilot.protocol.mavlink_dialect import mavlink
from autopilot.messages import ImuSample, PositionFix
from autopilot.protocol.sitl_link import FLT_MAX, SensorEncoder
from config import CONFIG_DIR
from config.loader import ConfigError
from gcs_scripts import mission_transfer
from gcs_scripts.mission_files import MissionFileError, MissionItem, home_item, read_mission
from sitl import launcher
from sitl import main as sitl_main
from sitl.scenario import load_scenario

HELIX = yaml.safe_load((CONFIG_DIR / "scenarios" / "helix.yaml").read_text())


def scenario_file(tmp_path, text: str | None = None, **changes):
    """helix.yaml with ``changes`` (``a__b`` is key b of block a), or ``text`` as written."""
    data = dict(HELIX)
    for key, value in changes.items():
        block, _, sub = key.partition("__")
        if sub:
            data[block] = {**data[block], sub: value}
        else:
            data[key] = value
    path = tmp_path / "s.yaml"
    path.write_text(text if text is not None else yaml.safe_dump(data))
    return str(path)


def refused(path: str) -> str:
    with pytest.raises(ConfigError) as err:
        load_scenario(path)
    text = str(err.value)
    assert "\n" not in text
    return text


def one_error_line(capsys, code, expected_code: int) -> str:
    err = capsys.readouterr().err
    assert code == expected_code and "Traceback" not in err
    return err.strip().splitlines()[-1]


def run_cli(capsys, main, argv) -> tuple[int, str]:
    try:
        code = main(argv)
    except SystemExit as exc:                       # argparse
        code = exc.code
    return code, capsys.readouterr().err


# ------------------------------------------------------------------ scenario values
def test_a_misspelt_key_is_refused_with_the_nearest_valid_one(tmp_path):
    data = dict(HELIX)
    data["contol_rate_hz"] = data.pop("control_rate_hz")
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(data))
    text = refused(str(path))
    assert "'contol_rate_hz'" in text and "did you mean 'control_rate_hz'" in text


def test_the_autopilot_refuses_a_misspelt_scenario_key_too(tmp_path, capsys):
    """``rov-autopilot --scenario`` reads the file on its own (the two processes may run on
    two machines): the same refusal, exit 2, one line."""
    data = dict(HELIX)
    data["contol_rate_hz"] = data.pop("control_rate_hz")
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(data))
    code, err = run_cli(capsys, autopilot_main.main, ["--scenario", str(path),
                                                      "--connect-timeout", "0.1"])
    assert code == 2 and "Traceback" not in err
    assert "did you mean 'control_rate_hz'" in err.strip().splitlines()[-1]


def test_a_misspelt_key_inside_a_block_is_refused(tmp_path):
    text = refused(scenario_file(tmp_path, current__sped_mps=1.0))
    assert "'current.sped_mps'" in text and "did you mean 'current.speed_mps'" in text


def test_yaml_reads_numbers_with_yaml_1_2_rules(tmp_path):
    raw = (CONFIG_DIR / "scenarios" / "helix.yaml").read_text()
    path = scenario_file(tmp_path, text=raw.replace("duration_s: 60.0", "duration_s: 1.0e2"))
    assert load_scenario(path).duration_s == 100.0


def test_a_current_the_plant_cannot_integrate_is_refused(tmp_path):
    assert "current" in refused(scenario_file(tmp_path, current__speed_mps=1e6))


def test_a_huge_disturbance_is_refused(tmp_path):
    assert "disturbance.amplitude" in refused(
        scenario_file(tmp_path, disturbance__amplitude=[1e9, 0.0, 0.0, 0.0]))


def test_a_start_above_the_surface_is_refused(tmp_path):
    text = refused(scenario_file(tmp_path, initial__eta=[0.0, 0.0, -50.0, 0.0]))
    assert "initial.eta" in text and "50 m above the surface" in text


def test_the_wire_clips_what_its_fields_cannot_hold_and_counts_it():
    enc = SensorEncoder(mavlink.MAVLink(None, 1, 1), 36.07, 120.38)
    enc.truth(1.0, (0.0, 0.0, 2.0, 0.0), (1e6, 0.0, -1e9, math.nan))
    enc.truth(1.0, (0.0, 0.0, math.nan, 0.0), (0.0, 0.0, 0.0, 0.0))
    assert enc.clipped == 3
    # float fields: a finite value beyond float32 (a runaway world, a start at 3e36 m) is
    # clipped to the largest float32 and counted; NaN and infinities pass as they are
    imu = ImuSample(1.0, (math.nan, 0.0, 0.0), (1e39, 0.0, math.inf), None)
    frame = enc.hil_sensor(imu, 1e41, 1e39, 15.0)
    odometry = enc.position(PositionFix(1.0, -1e39, 1.0, 1e20, "usbl"), 0.0)
    assert enc.clipped == 3 + 3 + 2
    mav = mavlink.MAVLink(None, 255, 190)
    sensor, odo = (mav.parse_buffer(b)[0] for b in (frame, odometry))
    assert (sensor.xacc, sensor.zacc, sensor.abs_pressure, sensor.pressure_alt) == (
        FLT_MAX, math.inf, FLT_MAX, -FLT_MAX) and math.isnan(sensor.xgyro)
    assert (odo.x, odo.y, odo.pose_covariance[0]) == (-FLT_MAX, 1.0, FLT_MAX)


# ------------------------------------------------------------------ command lines
@pytest.mark.parametrize("main, argv, named", [
    (sitl_main.main, ["--port", "99999"], "--port"),
    (sitl_main.main, ["--duration", "nan"], "--duration"),
    (sitl_main.main, ["--duration", "-5"], "--duration"),
    (sitl_main.main, ["--rate", "inf"], "--rate"),
    (launcher.main, ["--port", "99999"], "--port"),
    (launcher.main, ["--duration", "nan"], "--duration"),
    (launcher.main, ["--gcs-peer", "host:70000"], "--gcs-peer"),
    (autopilot_main.main, ["--gcs-peer", "host:70000"], "--gcs-peer"),
    (autopilot_main.main, ["--sitl", "127.0.0.1:99999"], "--sitl"),
])
def test_an_out_of_range_argument_is_a_usage_error(capsys, main, argv, named):
    code, err = run_cli(capsys, main, argv)
    assert code == 2 and "Traceback" not in err
    assert named in err.strip().splitlines()[-1]


def test_a_control_rate_below_one_hertz_is_a_configuration_error(capsys):
    code, err = run_cli(capsys, sitl_main.main, ["--rate", "1e-9"])
    assert code == 2 and "Traceback" not in err
    assert "control rate must be >= 1 Hz" in err.strip().splitlines()[-1]


def test_a_busy_port_is_said(capsys):
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen(1)
        code, err = run_cli(capsys, sitl_main.main,
                            ["--port", str(busy.getsockname()[1]), "--give-up", "0.1"])
    assert code == 1 and "Traceback" not in err
    assert "cannot listen on tcp 127.0.0.1:" in err.strip().splitlines()[-1]


@pytest.mark.parametrize("state", ["file", "/dev/null"])
def test_state_that_is_not_a_folder_is_a_configuration_error(capsys, tmp_path, state):
    if state == "file":
        state = tmp_path / "file"
        state.write_text("")
    code, err = run_cli(capsys, autopilot_main.main, ["--state", str(state), "--no-gcs"])
    assert code == 2 and "Traceback" not in err
    assert f"--state {state}: not a folder" in err.strip().splitlines()[-1]


def test_a_killed_autopilot_is_said_as_such():
    with pytest.raises(RuntimeError, match="the autopilot was killed by SIGKILL"):
        launcher._check_exits(0, -signal.SIGKILL)
    with pytest.raises(RuntimeError, match="the simulator was killed by SIGKILL"):
        launcher._check_exits(-signal.SIGKILL, 0)
    with pytest.raises(RuntimeError, match="exited with code 2"):
        launcher._check_exits(0, 2)
    launcher._check_exits(0, 0)


@pytest.mark.parametrize("when, then_s", [("autopilot.links", 0.0), ("autopilot.runtime", 0.0),
                                          ("autopilot.vehicle_config", 1.0)])
def test_ctrl_c_while_the_autopilot_starts_is_quiet(when, then_s):
    """SIGINT once the autopilot's own imports have begun (``-X importtime`` tells when), or
    while it waits for a SITL that is not there: exit 130, no traceback."""
    proc = subprocess.Popen([sys.executable, "-X", "importtime", "-m", "autopilot.main",
                             "--no-gcs", "--sitl", "127.0.0.1:1", "--connect-timeout", "30"],
                            stderr=subprocess.PIPE, text=True)
    seen = []
    for line in proc.stderr:
        seen.append(line)
        if when in line:
            break
    time.sleep(then_s)                     # 1 s after the last import: connecting, or close
    proc.send_signal(signal.SIGINT)
    rest = proc.stderr.read()
    proc.wait(timeout=60)
    err = "".join(seen) + rest
    assert "Traceback" not in err and proc.returncode == 130


# ------------------------------------------------------------------ ground-station scripts
def test_a_binary_mission_file_is_refused(tmp_path):
    path = tmp_path / "m.waypoints"
    path.write_bytes(bytes(range(256)) * 4)
    with pytest.raises(MissionFileError, match="not a text file"):
        read_mission(path)


def test_a_plan_with_values_of_the_wrong_kind_is_refused(tmp_path):
    path = tmp_path / "m.plan"
    path.write_text('{"fileType": "Plan", "mission": {"plannedHomePosition": ["a", 0, 0], '
                    '"items": []}}')
    with pytest.raises(MissionFileError, match="not a QGroundControl plan"):
        read_mission(path)


def _waypoint(seq: int, lat: float, lon: float = 120.38) -> MissionItem:
    return MissionItem(seq, 0, 3, 16, 0.0, 0.5, 0.0, math.nan, lat, lon, -5.0, 1)


@pytest.mark.parametrize("lat", [math.nan, 999.0])
def test_an_impossible_latitude_is_refused_before_anything_is_sent(lat):
    items = [home_item(36.07, 120.38), _waypoint(1, lat)]
    with pytest.raises(MissionFileError, match="item 1: latitude"):
        mission_transfer.upload(None, items)          # no link touched


def test_a_mission_longer_than_mission_count_can_say_is_refused():
    items = [home_item(36.07, 120.38)] + [_waypoint(i, 36.07) for i in range(1, 100_000)]
    with pytest.raises(MissionFileError, match="100000 items, a mission holds at most 65535"):
        mission_transfer.upload(None, items)


def test_a_bad_mission_file_through_rov_mission_is_one_line(capsys, tmp_path):
    from gcs_scripts import mission as cli
    path = tmp_path / "m.waypoints"
    path.write_text("QGC WPL 110\n0\t0\t0\t16\t0\t0\t0\t0\t36.07\t120.38\t0\t1\n"
                    "1\t0\t3\t16\t0\t0\t0\t0\t999\t120.38\t-5\t1\n")
    code, err = run_cli(capsys, cli.main, ["upload", str(path)])
    assert code == 2 and "Traceback" not in err and "item 1: latitude 999" in err
