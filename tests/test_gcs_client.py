"""gcs_scripts: the GCS side of the mission / command protocols (mission_client and the modules
on it, and rov-mission's vehicle commands) against a tiny pymavlink vehicle over real UDP on
127.0.0.1.

The in-test vehicle (``FakeSub``) only answers what these tests need; the integration test
against the real autopilot lives elsewhere (test_gcs_interop.py).
"""
import json
import math
import os
import socket
import threading
import time

import numpy as np
import pytest

os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil  # noqa: E402

from gcs_scripts import mission as cli  # noqa: E402
from gcs_scripts import mission_client as mc  # noqa: E402
from gcs_scripts import mission_follow, mission_transfer, vehicle_commands  # noqa: E402
from gcs_scripts import survey as sv  # noqa: E402
from gcs_scripts.mission_files import read_mission  # noqa: E402

mavlink = mavutil.mavlink
NAN = float("nan")


@pytest.fixture(autouse=True, scope="module")
def _mavlink2():
    """pymavlink's dialect is per process, chosen when mavutil is first imported: a module
    imported before MAVLINK20 is set (dronecan, by test_can_monitor) leaves it at MAVLink 1,
    which has no mission_type. A MAVLink 2 packet received switches it (pymavlink's
    auto_mavlink_version), which test_gcs_interop's real vehicle used to do before these tests
    ran; these tests' vehicle is pymavlink too, so select MAVLink 2 here."""
    os.environ["MAVLINK20"] = "1"
    mavutil.set_dialect(mavutil.current_dialect)


def same(a, b):
    return (isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b)) \
        or a == b


def _free_port():
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class FakeSub(threading.Thread):
    """A minimal vehicle: HEARTBEAT (submarine) at 20 Hz; answers MISSION_COUNT / items (INT or
    legacy requests), MISSION_REQUEST_LIST / MISSION_REQUEST_INT, MISSION_CLEAR_ALL and three
    commands. ``drop_counts`` MISSION_COUNTs are ignored (to test the retry); ``refuse`` =
    (seq, MAV_MISSION_RESULT) refuses that item."""

    def __init__(self, port, legacy=False, drop_counts=0, refuse=None, mission=(),
                 arm_reason=None, reach_period_s=0.005, end_mode=None):
        super().__init__(daemon=True)
        self.conn = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=1,
                                               source_component=1)
        self.legacy, self.drop_counts, self.refuse = legacy, drop_counts, refuse
        self.mission = list(mission)
        self.arm_reason, self.reach_period_s = arm_reason, reach_period_s
        self.stop_event = threading.Event()
        self.counts, self.uploaded, self.acks, self.commands = [], None, [], []
        self.armed, self.mode, self.running, self.next_reach = False, 19, False, 0.0
        self.reached, self.end_mode, self.set_current = 0, end_mode, []
        self._pending = {}

    def run(self):
        next_hb = 0.0
        while not self.stop_event.is_set():
            now = time.monotonic()
            if now >= next_hb:
                next_hb = now + 0.05
                base = 1 | (128 if self.armed else 0)
                self.conn.mav.heartbeat_send(mavlink.MAV_TYPE_SUBMARINE,
                                             mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, base,
                                             self.mode, 4)
            if self.running and now >= self.next_reach:
                self.next_reach = now + self.reach_period_s
                last = len(self.mission) - 1
                self.conn.mav.mission_current_send(min(self.reached + 1, last), last, 3, 0)
                if self.end_mode is not None and self.reached == last - 1:
                    # the real autopilot: NAV_LAND switches to SURFACE, no REACHED for it
                    self.mode, self.running, next_hb = self.end_mode, False, 0.0
                    continue
                self.reached += 1
                self.conn.mav.mission_item_reached_send(self.reached)
                if self.reached >= last:
                    self.running = False
            m = self.conn.recv_match(blocking=True, timeout=0.01)
            if m is not None:
                self.handle(m)

    def request(self, seq):
        if self.legacy:
            self.conn.mav.mission_request_send(255, 190, seq, 0)
        else:
            self.conn.mav.mission_request_int_send(255, 190, seq, 0)

    def handle(self, m):
        t, mav = m.get_type(), self.conn.mav
        if t == "MISSION_COUNT":
            self.counts.append(m.count)
            if self.drop_counts > 0:
                self.drop_counts -= 1
                return
            self.n, self._pending = m.count, {}
            if m.count == 0:
                mav.mission_ack_send(255, 190, 0, 0)
            else:
                self.request(0)
        elif t in ("MISSION_ITEM_INT", "MISSION_ITEM"):
            assert (t == "MISSION_ITEM") == self.legacy
            self._pending[m.seq] = m
            if self.refuse and self.refuse[0] == m.seq:
                mav.mission_ack_send(255, 190, self.refuse[1], 0)
            elif m.seq == self.n - 1:
                self.uploaded = [self._pending[i] for i in range(self.n)]
                mav.mission_ack_send(255, 190, 0, 0)
            else:
                self.request(m.seq + 1)
        elif t == "MISSION_REQUEST_LIST":
            mav.mission_count_send(255, 190, len(self.mission), 0)
        elif t == "MISSION_REQUEST_INT":
            it = self.mission[m.seq]
            frame = {0: 5, 3: 6}.get(it.frame, it.frame)       # INT twins, as stored
            mav.mission_item_int_send(255, 190, m.seq, frame, it.command, it.current,
                                      it.autocontinue, it.param1, it.param2, it.param3,
                                      it.param4, round(it.x * 1e7), round(it.y * 1e7), it.z, 0)
        elif t == "MISSION_ACK":
            self.acks.append(m.type)
        elif t == "MISSION_SET_CURRENT":
            self.set_current.append(m.seq)
            mav.mission_current_send(m.seq, len(self.mission) - 1, 2, 0)
        elif t == "MISSION_CLEAR_ALL":
            self.mission = []
            mav.mission_ack_send(255, 190, 0, 0)
        elif t == "COMMAND_LONG":
            self.commands.append((m.command, m.param1, m.param2))
            result = mavlink.MAV_RESULT_ACCEPTED
            if m.command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
                if self.arm_reason:
                    mav.statustext_send(mavlink.MAV_SEVERITY_CRITICAL, self.arm_reason.encode())
                    result = mavlink.MAV_RESULT_FAILED
                else:
                    self.armed = m.param1 == 1
            elif m.command == mavlink.MAV_CMD_DO_SET_MODE:
                self.mode = int(m.param2)
            elif m.command == mavlink.MAV_CMD_MISSION_START:
                self.running, self.reached = True, 0
            else:
                result = mavlink.MAV_RESULT_UNSUPPORTED
            mav.command_ack_send(m.command, result, 0, 0, 255, 190)


@pytest.fixture
def vehicle_link():
    made = []

    def make(connect=True, **kw):
        """The vehicle, and our connection to it (None with connect=False: the CLI tests
        open their own, and two sockets on one UDP port would share its datagrams)."""
        port = _free_port()
        sub = FakeSub(port, **kw)
        sub.start()
        url = f"udpin:127.0.0.1:{port}"
        conn = mc.connect(url, timeout=3.0) if connect else None
        made.append((sub, conn))
        return sub, conn, url

    yield make
    for sub, conn in made:
        sub.stop_event.set()
        sub.join(1.0)
        if conn is not None:
            conn.close()
        sub.conn.close()


def _comb_items():
    return sv.comb_preset().items()


def test_connect_targets_the_submarine(vehicle_link):
    sub, conn, _ = vehicle_link()
    assert (conn.target_system, conn.target_component) == (1, 1)
    assert mc.vehicle_state(conn) == (False, 19)


def test_connect_times_out_clearly():
    with pytest.raises(mc.ProtocolTimeout, match="no HEARTBEAT from a submarine"):
        mc.connect(f"udpin:127.0.0.1:{_free_port()}", timeout=0.2)


def test_upload_mission_item_int(vehicle_link):
    sub, conn, _ = vehicle_link()
    items = _comb_items()
    seen = []
    assert mission_transfer.upload(conn, items, progress=lambda k, n: seen.append((k, n))) \
        == "MAV_MISSION_ACCEPTED"
    assert seen[-1] == (len(items), len(items)) and len(seen) == len(items)
    up = sub.uploaded
    assert [m.seq for m in up] == list(range(len(items)))
    for it, m in zip(items, up):
        assert m.get_type() == "MISSION_ITEM_INT"
        assert (m.frame, m.command) == (it.frame, it.command)
        assert (m.target_system, m.target_component) == (1, 1)
        if it.frame in (0, 3):
            assert (m.x, m.y) == (round(it.x * 1e7), round(it.y * 1e7))
        assert m.z == pytest.approx(it.z, abs=1e-5)
        assert same(float(np.float32(it.param4)), m.param4)
    assert up[0].current == 1 and all(m.current == 0 for m in up[1:])


def test_upload_legacy_request_gets_mission_item(vehicle_link):
    sub, conn, _ = vehicle_link(legacy=True)
    items = _comb_items()[:6]
    assert mission_transfer.upload(conn, items) == "MAV_MISSION_ACCEPTED"
    assert all(m.get_type() == "MISSION_ITEM" for m in sub.uploaded)
    assert sub.uploaded[3].x == pytest.approx(items[3].x, abs=1e-5)      # float degrees


def test_upload_retries_the_count(vehicle_link):
    sub, conn, _ = vehicle_link(drop_counts=2)
    assert mission_transfer.upload(conn, _comb_items()[:4], timeout_s=0.1) == "MAV_MISSION_ACCEPTED"
    assert sub.counts[:3] == [4, 4, 4]


def test_upload_gives_up_after_the_retries(vehicle_link):
    sub, conn, _ = vehicle_link(drop_counts=100)
    with pytest.raises(mc.ProtocolTimeout, match="MISSION_REQUEST for item 0.*2 retries"):
        mission_transfer.upload(conn, _comb_items()[:4], timeout_s=0.05, retries=2)
    assert sub.counts == [4, 4, 4]
    time.sleep(0.05)
    assert mavlink.MAV_MISSION_OPERATION_CANCELLED in sub.acks           # the cancel


def test_upload_refusal_is_named(vehicle_link):
    sub, conn, _ = vehicle_link(refuse=(3, mavlink.MAV_MISSION_INVALID_PARAM7))
    with pytest.raises(mc.MissionRefused, match="MAV_MISSION_INVALID_PARAM7.*item 3") as e:
        mission_transfer.upload(conn, _comb_items())
    assert e.value.result == mavlink.MAV_MISSION_INVALID_PARAM7


def test_download_and_clear(vehicle_link, tmp_path):
    items = _comb_items()
    sub, conn, _ = vehicle_link(mission=items)
    got = mission_transfer.download(conn)
    assert len(got) == len(items)
    for a, b in zip(items, got):
        assert (a.seq, a.frame, a.command) == (b.seq, b.frame, b.command)   # 6 -> 3, 5 -> 0
        assert (a.x, a.y) == (b.x, b.y)                                     # exact at 1e-7 deg
        assert b.z == pytest.approx(a.z, abs=1e-5)
    time.sleep(0.05)
    assert sub.acks[-1] == mavlink.MAV_MISSION_ACCEPTED
    assert mission_transfer.clear(conn) == "MAV_MISSION_ACCEPTED" and sub.mission == []
    assert mission_transfer.download(conn) == []


def test_cli_download_writes_wpl_or_plan(vehicle_link, tmp_path):
    items = _comb_items()
    sub, _, url = vehicle_link(connect=False, mission=items)
    for name in ("back.waypoints", "back.plan"):
        out = tmp_path / name
        assert cli.main(["download", str(out), "--connect", url, "--timeout", "3"]) == 0
        back = read_mission(out)
        assert len(back) == len(items) and back[5].x == items[5].x
    assert json.loads((tmp_path / "back.plan").read_text())["fileType"] == "Plan"


def test_cli_upload(vehicle_link, tmp_path, capsys):
    sub, _, url = vehicle_link(connect=False)
    f = tmp_path / "c.plan"
    assert cli.main(["build", "--preset", "comb", "--plan", str(f)]) == 0
    assert cli.main(["upload", str(f), "--connect", url, "--timeout", "3"]) == 0
    err = capsys.readouterr().err
    assert f"uploaded {len(sub.uploaded)}/{len(sub.uploaded)}" in err
    assert "MAV_MISSION_ACCEPTED" in err


def test_arm_refusal_carries_the_statustext(vehicle_link):
    sub, conn, _ = vehicle_link(arm_reason="Arm: no position estimate")
    with pytest.raises(mc.CommandRefused, match="MAV_RESULT_FAILED: Arm: no position estimate"):
        vehicle_commands.arm(conn)
    assert sub.commands[-1] == (mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1.0, 0.0)


def test_start_arms_sets_auto_and_follows(vehicle_link):
    items = _comb_items()
    sub, _, url = vehicle_link(connect=False, mission=items)
    assert cli.main(["start", "--connect", url, "--timeout", "3", "--follow-timeout", "8"]) == 0
    cmds = [c for c, _, _ in sub.commands]
    assert cmds == [mavlink.MAV_CMD_COMPONENT_ARM_DISARM, mavlink.MAV_CMD_DO_SET_MODE,
                    mavlink.MAV_CMD_MISSION_START]
    assert sub.commands[1][1:] == (1.0, 3.0)                             # custom mode AUTO
    assert sub.set_current == [1]                                        # from the start
    assert sub.reached == len(items) - 1


def test_follow_ends_when_the_vehicle_surfaces_on_the_last_item(vehicle_link):
    items = _comb_items()
    sub, conn, _ = vehicle_link(mission=items, end_mode=9)
    vehicle_commands.arm(conn)
    vehicle_commands.set_mode(conn, "AUTO")
    vehicle_commands.start(conn)
    seen = []
    res = mission_follow.follow(conn, len(items) - 1, lambda c, r, n: seen.append((c, r, n)),
                    timeout_s=8)
    assert res.completed and "SURFACE" in res.detail
    assert res.reached == len(items) - 2 and seen[-1][2] == len(items) - 1
    assert "#" in mission_follow.progress_bar(*seen[-1])
