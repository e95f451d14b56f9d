"""A ground station that knows only the MAVLink specs drives the vehicle in SITL: pymavlink
only, nothing from autopilot/. Connect, list parameters, set one, upload a mission, arm,
AUTO, watch it finish."""
import os
import socket
import subprocess
import sys
import time

import pytest

os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil  # noqa: E402

HOME = (36.07, 120.38)                 # config/scenarios/default.yaml
M_PER_DEG_LAT = 111_000.0


def _free_udp_port() -> int:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def _wait(conn, kind, timeout_s, cond=lambda m: True, beat=None):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if beat:
            beat()
        m = conn.recv_match(type=kind, blocking=True, timeout=0.2)
        if m is not None and cond(m):
            return m
    raise AssertionError(f"no {kind} within {timeout_s} s")


@pytest.fixture()
def vehicle(tmp_path):
    port = _free_udp_port()
    conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255,
                                      source_component=190)
    proc = subprocess.Popen([sys.executable, "-m", "sitl.launcher", "--scenario", "default",
                             "--speedup", "8", "--duration", "600", "--log", str(tmp_path),
                             "--gcs-peer", f"127.0.0.1:{port}"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    last = [0.0]

    def beat():
        if time.monotonic() - last[0] > 0.5:
            last[0] = time.monotonic()
            conn.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS,
                                    mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
    try:
        yield conn, beat
    finally:
        os.killpg(proc.pid, 2)
        try:
            proc.wait(20)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, 9)
            proc.wait()
        conn.close()


def _item(conn, seq, north, east, depth, command=16):
    lat = int(round((HOME[0] + north / M_PER_DEG_LAT) * 1e7))
    lon = int(round((HOME[1] + east / (M_PER_DEG_LAT * 0.80853)) * 1e7))   # cos(36.07 deg)
    return conn.mav.mission_item_int_encode(
        1, 1, seq, mavutil.mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, command, 0, 1,
        0, 0, 0, float("nan"), lat, lon, -depth, 0)


def test_spec_only_gcs_flies_a_mission(vehicle):
    conn, beat = vehicle
    hb = _wait(conn, "HEARTBEAT", 60, lambda m: m.get_srcSystem() == 1, beat)
    assert hb.type == mavutil.mavlink.MAV_TYPE_SUBMARINE
    assert hb.autopilot == mavutil.mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA
    conn.target_system, conn.target_component = 1, 1

    # Parameters: the whole list, then a set answered by PARAM_VALUE.
    conn.mav.param_request_list_send(1, 1)
    seen, count = {}, None
    deadline = time.monotonic() + 20
    while (count is None or len(seen) < count) and time.monotonic() < deadline:
        beat()
        m = conn.recv_match(type="PARAM_VALUE", blocking=True, timeout=0.2)
        if m is not None:
            count = m.param_count
            seen[m.param_index] = m.param_id
    assert count and len(seen) == count
    conn.mav.param_set_send(1, 1, b"WPNAV_SPEED", 60.0, mavutil.mavlink.MAV_PARAM_TYPE_REAL32)
    pv = _wait(conn, "PARAM_VALUE", 10, lambda m: m.param_id == "WPNAV_SPEED", beat)
    assert pv.param_value == pytest.approx(60.0)

    # Mission upload: home + three waypoints 2 m deep.
    items = [_item(conn, 0, 0, 0, 0), _item(conn, 1, 3, 0, 2), _item(conn, 2, 3, 3, 2),
             _item(conn, 3, 0, 3, 2)]
    conn.mav.mission_count_send(1, 1, len(items), 0)
    while True:
        m = _wait(conn, ["MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"], 10,
                  beat=beat)
        if m.get_type() == "MISSION_ACK":
            assert m.type == mavutil.mavlink.MAV_MISSION_ACCEPTED
            break
        conn.mav.send(items[m.seq])

    # Arm (waiting for the estimator's first fix), AUTO, start; watch it to the last item.
    deadline = time.monotonic() + 30
    while True:
        beat()
        conn.mav.command_long_send(1, 1, mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0,
                                   1, 0, 0, 0, 0, 0, 0)
        ack = _wait(conn, "COMMAND_ACK", 5, lambda m: m.command == 400, beat)
        if ack.result == mavutil.mavlink.MAV_RESULT_ACCEPTED:
            break
        assert time.monotonic() < deadline, f"arming refused: {ack.result}"
        time.sleep(0.5)
    conn.mav.command_long_send(1, 1, mavutil.mavlink.MAV_CMD_DO_SET_MODE, 0,
                               mavutil.mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 3, 0, 0, 0,
                               0, 0)
    ack = _wait(conn, "COMMAND_ACK", 5, lambda m: m.command == 176, beat)
    assert ack.result == mavutil.mavlink.MAV_RESULT_ACCEPTED
    conn.mav.command_long_send(1, 1, mavutil.mavlink.MAV_CMD_MISSION_START, 0, 0, 0, 0, 0, 0,
                               0, 0)
    ack = _wait(conn, "COMMAND_ACK", 5, lambda m: m.command == 300, beat)
    assert ack.result == mavutil.mavlink.MAV_RESULT_ACCEPTED
    reached = set()
    deadline = time.monotonic() + 120
    while 3 not in reached and time.monotonic() < deadline:
        beat()
        m = conn.recv_match(type="MISSION_ITEM_REACHED", blocking=True, timeout=0.2)
        if m is not None:
            reached.add(m.seq)
    assert reached >= {1, 2, 3}
    # At the end of the mission the vehicle holds position (ArduSub POSHOLD = 16).
    _wait(conn, "HEARTBEAT", 20, lambda m: m.get_srcSystem() == 1 and m.custom_mode == 16,
          beat)
