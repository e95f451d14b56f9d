"""A ground station that knows only the MAVLink specs drives the vehicle in SITL: pymavlink
only, nothing from autopilot/ (but the vehicle's key file, for the signed run). Connect, list
parameters, set one, upload a mission, arm, AUTO, watch it finish; unsigned and signed."""
import hashlib
import os
import socket
import subprocess
import sys
import time

import pytest

import autopilot.protocol.mavlink_dialect  # noqa: F401,E402  (MAVLink 2)
from pymavlink import mavutil  # noqa: E402

from autopilot.mavlink.signing import KeyFile  # noqa: E402  (the vehicle's key file, as installed)
from tests.sitl_helpers import free_udp_port  # noqa: E402

HOME = (36.07, 120.38)                 # config/scenarios/default.yaml
M_PER_DEG_LAT = 111_000.0


def _wait(conn, kind, timeout_s, cond=lambda m: True, beat=None):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if beat:
            beat()
        m = conn.recv_match(type=kind, blocking=True, timeout=0.2)
        if m is not None and cond(m):
            return m
    raise AssertionError(f"no {kind} within {timeout_s} s")


def _stop(proc: subprocess.Popen) -> None:
    """Ctrl-C the launcher's process group; kill it if it does not go."""
    os.killpg(proc.pid, 2)
    try:
        proc.wait(20)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, 9)
        proc.wait()


@pytest.fixture(params=["unsigned", "signed"])
def vehicle(tmp_path, request):
    """The launcher's vehicle and a pymavlink GCS; "signed": the vehicle starts with a signing
    key in its --state (as deploy/install.sh leaves one) and the GCS signs with it."""
    port = free_udp_port()
    conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255,
                                      source_component=190)
    state = []
    if request.param == "signed":
        key = hashlib.sha256(b"test_gcs_interop").digest()     # MAVProxy's passphrase -> key
        KeyFile(tmp_path / "state" / "signing.json").save(key, 0)   # the vehicle's side
        conn.setup_signing(key, sign_outgoing=True)             # pymavlink's own signing
        state = ["--state", str(tmp_path / "state")]
    conn.expect_signed = request.param == "signed"
    proc = subprocess.Popen([sys.executable, "-m", "sitl.launcher", "--scenario", "default",
                             "--speedup", "8", "--duration", "600", "--log", str(tmp_path),
                             "--gcs-peer", f"127.0.0.1:{port}", *state],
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
        _stop(proc)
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
    assert hb._signed == conn.expect_signed           # the vehicle signs once it holds a key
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
    # The link's loss as pymavlink (MAVProxy's link line) counts it, by the packets' sequence
    # numbers: none over loopback (a vehicle that numbers nothing shows 99.6 % lost).
    assert conn.mav_count > 1000 and conn.mav_loss <= conn.mav_count // 100


# ------------------------------------------------------------------------------------------
# A lossy link and hostile input, against the running autopilot.

import random  # noqa: E402
import threading  # noqa: E402

from gcs_scripts import mission_client, mission_transfer  # noqa: E402  (pymavlink-only client)
from gcs_scripts.mission_files import MissionItem  # noqa: E402


class LossyProxy(threading.Thread):
    """UDP relay between the autopilot and a client, dropping ``loss`` of the datagrams in
    each direction (seeded)."""

    def __init__(self, client_port: int, loss: float, seed: int = 7):
        super().__init__(daemon=True)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.2)
        self.port = self.sock.getsockname()[1]
        self.client = ("127.0.0.1", client_port)
        self.vehicle = None
        self.loss, self.rng = loss, random.Random(seed)
        self.dropped = self.passed = 0
        self.running = True

    def run(self):
        while self.running:
            try:
                data, addr = self.sock.recvfrom(65536)
            except socket.timeout:
                continue
            except OSError:
                return
            if addr != self.client:
                self.vehicle = addr
            if self.rng.random() < self.loss:
                self.dropped += 1
                continue
            self.passed += 1
            target = self.client if addr != self.client else self.vehicle
            if target is not None:
                self.sock.sendto(data, target)


def _survey(n: int):
    items = [MissionItem(0, 0, 0, 16, x=HOME[0], y=HOME[1], z=0.0)]
    for k in range(1, n):
        north, east = 2.0 * (k % 10), 2.0 * (k // 10)
        items.append(MissionItem(k, 0, 3, 16, param4=float("nan"),
                                 x=round(HOME[0] + north / M_PER_DEG_LAT, 7),
                                 y=round(HOME[1] + east / (M_PER_DEG_LAT * 0.80853), 7),
                                 z=-2.0 - 0.01 * k))
    return items


def _same_items(a, b):
    assert len(a) == len(b)
    for x, y in zip(a[1:], b[1:]):           # item 0 is the vehicle's home
        assert (x.command, x.frame % 3 if x.frame else 0) == (y.command, y.frame % 3 if y.frame
                                                               else 0)
        assert (x.x, x.y) == pytest.approx((y.x, y.y), abs=2e-7)
        assert x.z == pytest.approx(y.z, abs=1e-4)


@pytest.fixture()
def lossy_vehicle(tmp_path):
    client_port = free_udp_port()
    proxy = LossyProxy(client_port, 0.2)
    proxy.start()
    proc = subprocess.Popen([sys.executable, "-m", "sitl.launcher", "--scenario", "default",
                             "--speedup", "4", "--duration", "600", "--log", str(tmp_path),
                             "--gcs-peer", f"127.0.0.1:{proxy.port}"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    conn = None
    try:
        # Through the proxy: we listen on client_port; our replies go back to the proxy.
        conn = mission_client.connect(f"udpin:127.0.0.1:{client_port}", timeout=60)
        yield conn, proxy
    finally:
        proxy.running = False
        _stop(proc)
        if conn is not None:
            conn.close()


def test_200_item_mission_survives_20_percent_loss_both_ways(lossy_vehicle):
    conn, proxy = lossy_vehicle
    items = _survey(200)
    assert mission_transfer.upload(conn, items, timeout_s=0.3, retries=12) == \
        "MAV_MISSION_ACCEPTED"
    back = mission_transfer.download(conn, timeout_s=0.2, retries=12)
    _same_items(items, back)
    assert proxy.dropped > 50        # the loss really happened


def test_hostile_input_leaves_mission_and_parameters_intact(vehicle):
    conn, beat = vehicle
    _wait(conn, "HEARTBEAT", 60, lambda m: m.get_srcSystem() == 1, beat)
    conn.target_system, conn.target_component = 1, 1
    items = _survey(5)
    assert mission_transfer.upload(conn, items) == "MAV_MISSION_ACCEPTED"
    conn.mav.param_set_send(1, 1, b"WPNAV_SPEED", 55.0, mavutil.mavlink.MAV_PARAM_TYPE_REAL32)
    _wait(conn, "PARAM_VALUE", 10, lambda m: m.param_id == "WPNAV_SPEED", beat)

    rng = random.Random(3)
    nan = float("nan")
    for _ in range(300):                                  # random bytes
        conn.write(bytes(rng.randrange(256) for _ in range(rng.randrange(1, 300))))
    hostile = [
        conn.mav.mission_count_encode(1, 1, 65535, 0),    # more than any vehicle holds
        conn.mav.mission_item_int_encode(1, 1, 7, 6, 16, 0, 1, nan, nan, nan, nan,
                                         0, 0, nan, 0),   # wrong sequence, NaN everywhere
        conn.mav.mission_request_int_encode(1, 1, 4000, 0),
        conn.mav.param_set_encode(1, 1, b"NO_SUCH_PARAM", 1.0, 9),
        conn.mav.param_set_encode(1, 1, b"WPNAV_SPEED", nan, 9),
        conn.mav.param_set_encode(1, 1, b"WPNAV_SPEED", 1e9, 9),
        conn.mav.param_request_read_encode(1, 1, b"", 30000),
        conn.mav.command_long_encode(1, 1, 400, 0, nan, nan, nan, nan, nan, nan, nan),
        conn.mav.command_long_encode(1, 1, 176, 0, 1, 12345, 0, 0, 0, 0, 0),
        conn.mav.command_long_encode(1, 1, 9999, 0, 0, 0, 0, 0, 0, 0, 0),
        conn.mav.manual_control_encode(1, 32767, -32768, 32767, -32768, 0),
        conn.mav.set_position_target_local_ned_encode(0, 1, 1, 1, 0, nan, nan, nan, 0, 0, 0,
                                                      0, 0, 0, nan, 0),
        conn.mav.mission_set_current_encode(1, 1, 999),
    ]
    for msg in hostile * 3:
        conn.mav.send(msg)
        beat()
    # Still alive, still the same parameter and mission. The parameter first: the vehicle
    # answers in order, so its PARAM_VALUE comes after every answer to the burst (a late
    # MISSION_ACK to the hostile MISSION_COUNT would read as the download's refusal).
    _wait(conn, "HEARTBEAT", 20, lambda m: m.get_srcSystem() == 1, beat)
    conn.mav.param_request_read_send(1, 1, b"WPNAV_SPEED", -1)
    pv = _wait(conn, "PARAM_VALUE", 10, lambda m: m.param_id == "WPNAV_SPEED", beat)
    assert pv.param_value == pytest.approx(55.0)
    back = mission_transfer.download(conn)
    _same_items(items, back)
