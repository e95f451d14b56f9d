"""QGroundControl's connect sequence for an ArduPilot Sub, replayed with pymavlink against a
real rov-sitl at real time, message for message, with QGC's timeouts and retries.

From QGroundControl (mavlink/qgroundcontrol, master):

- Vehicle creation: APMFirmwarePlugin::initializeVehicle -> initializeStreamRates: seven
  REQUEST_DATA_STREAM (the APMMavlinkStreamRateSettings defaults: RAW_SENSORS 2 Hz,
  EXTENDED_STATUS 2, RC_CHANNELS 2, POSITION 3, EXTRA1 10, EXTRA2 10, EXTRA3 3; no answer is
  defined), then SET_MESSAGE_INTERVAL HOME_POSITION and EXTENDED_SYS_STATE at 1 s
  (showError false: any COMMAND_ACK will do).
- InitialConnectStateMachine: AUTOPILOT_VERSION (REQUEST_MESSAGE; on failure QGC assumes
  capabilities), PROTOCOL_VERSION (skipped for ArduPilot), StandardModes (REQUEST_MESSAGE
  AVAILABLE_MODES; a failure falls back to the firmware plugin's table), CompInfo
  (REQUEST_MESSAGE COMPONENT_METADATA, then COMPONENT_INFORMATION; an ACK that is not
  ACCEPTED ends it), parameters, mission, geofence, rally.
- Commands (Vehicle::sendMavCommand / requestMessage): _mavCommandMaxRetryCount 3 tries,
  _mavCommandAckTimeoutMSecs 3000 ms each for the COMMAND_ACK; after ACCEPTED the requested
  message must come within 1000 ms (RequestMessageCoordinator).
- Parameters (ParameterManager): ArduPilot first tries MAVLink FTP (`_tryftp =
  apmFirmware()`): OpenFileRO "@PARAM/param.pck", FTPManager's 1000 ms ack/nak timeout and
  3 retries. A NAK "File Not Found" (kErrFileNotExist, 10) on the first try falls back to
  PARAM_REQUEST_LIST at once; anything else (no answer) restarts the 5000 ms initial-request
  timer, FTP once more, then the conventional list after another 5000 ms. PARAM_REQUEST_LIST:
  5000 ms for the first PARAM_VALUE (4 retries); after 3000 ms without a PARAM_VALUE the
  missing indices are re-requested with PARAM_REQUEST_READ in batches of up to 11, at most 5
  times each.
- Plans (PlanManager): MISSION_REQUEST_LIST, 1500 ms for MISSION_COUNT (5 retries),
  MISSION_REQUEST_INT per item, 250 ms each (5 retries), then MISSION_ACK. A MISSION_ACK
  error instead of MISSION_COUNT ends the transaction (QGC shows "Vehicle returned error").
  GeoFenceManager / RallyPointManager only load when AUTOPILOT_VERSION has
  MISSION_FENCE / MISSION_RALLY; both are replayed here anyway.
"""
from __future__ import annotations

import struct
import subprocess
import sys
import time

import pytest

import autopilot.protocol.mavlink_dialect  # noqa: F401  (MAVLink 2)
from pymavlink import mavutil

from test_gcs_interop import _stop
from tests.sitl_helpers import free_udp_port

M = mavutil.mavlink
CMD_ACK_S, CMD_TRIES, MSG_WAIT_S = 3.0, 3, 1.0
FTP_ACK_S, FTP_TRIES, FTP_FILE_NOT_FOUND = 1.0, 4, 10
PARAM_INITIAL_S, PARAM_LIST_RETRIES, PARAM_WAIT_S, PARAM_BATCH, PARAM_READ_TRIES = \
    5.0, 4, 3.0, 11, 5
PLAN_ACK_S, PLAN_ITEM_S, PLAN_RETRIES = 1.5, 0.25, 5
CONNECT_BUDGET_S = 5.0
STREAMS = [(M.MAV_DATA_STREAM_RAW_SENSORS, 2), (M.MAV_DATA_STREAM_EXTENDED_STATUS, 2),
           (M.MAV_DATA_STREAM_RC_CHANNELS, 2), (M.MAV_DATA_STREAM_POSITION, 3),
           (M.MAV_DATA_STREAM_EXTRA1, 10), (M.MAV_DATA_STREAM_EXTRA2, 10),
           (M.MAV_DATA_STREAM_EXTRA3, 3)]
# ArduSubFirmwarePlugin's mode table (custom_mode -> the name QGC shows).
QGC_SUB_MODES = {0: "Stabilize", 1: "Acro", 2: "Depth Hold", 3: "Auto", 4: "Guided",
                 7: "Circle", 9: "Surface", 16: "Position Hold", 19: "Manual",
                 20: "Motor Detect", 21: "Surftrak"}
OPEN_FILE_RO, FTP_ACK, FTP_NAK = 4, 128, 129


class Qgc:
    """A pymavlink link with QGC's identity (255/190), its 1 Hz HEARTBEAT and a log of every
    request: (what, answer, latency in s)."""

    def __init__(self, conn):
        self.conn, self.log, self._beat = conn, [], 0.0

    def beat(self):
        if time.monotonic() - self._beat >= 1.0:
            self._beat = time.monotonic()
            self.conn.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)

    def wait(self, kinds, timeout, cond=lambda m: True):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self.beat()
            m = self.conn.recv_match(type=kinds, blocking=True,
                                     timeout=min(0.05, max(0.0, deadline - time.monotonic())))
            if m is not None and m.get_srcSystem() == 1 and cond(m):
                return m
        return None

    def record(self, what, answer, t0):
        self.log.append((what, answer, time.monotonic() - t0))

    def command(self, what, command, *params, message=None, msg_cond=lambda m: True):
        """sendMavCommand / requestMessage: the ACK result and the message (or None)."""
        t0 = time.monotonic()
        p = (list(params) + [0.0] * 7)[:7]
        for _ in range(CMD_TRIES):
            self.conn.mav.command_long_send(1, 1, command, 0, *p)
            ack = self.wait("COMMAND_ACK", CMD_ACK_S, lambda m: m.command == command)
            if ack is not None:
                break
        else:
            self.record(what, "no COMMAND_ACK", t0)
            return None, None
        got = None
        if message and ack.result == M.MAV_RESULT_ACCEPTED:
            got = self.wait(message, MSG_WAIT_S, msg_cond)
        name = mavutil.mavlink.enums["MAV_RESULT"][ack.result].name
        self.record(what, name + (f" + {message}" if got is not None else
                                  (f", no {message}" if message and ack.result == 0 else "")),
                    t0)
        return ack.result, got


@pytest.fixture
def qgc(tmp_path):
    port = free_udp_port()
    conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255,
                                      source_component=M.MAV_COMP_ID_MISSIONPLANNER)
    proc = subprocess.Popen([sys.executable, "-m", "sitl.launcher", "--scenario", "default",
                             "--speedup", "1", "--duration", "300", "--log", str(tmp_path),
                             "--gcs-peer", f"127.0.0.1:{port}"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            stdin=subprocess.DEVNULL, start_new_session=True)
    try:
        yield Qgc(conn)
    finally:
        _stop(proc)
        conn.close()


def _ftp_payload(seq, opcode, data=b""):
    head = struct.pack("<HBBBBBBI", seq, 0, opcode, len(data), 0, 0, 0, 0)
    return list((head + data).ljust(251, b"\0"))


def _ftp_open_params(q: Qgc) -> str:
    """FTPManager: OpenFileRO @PARAM/param.pck, 1 + 3 retries of 1000 ms. 'nak N' / 'ack' /
    'none'."""
    t0 = time.monotonic()
    for seq in range(FTP_TRIES):
        q.conn.mav.file_transfer_protocol_send(0, 1, 1, _ftp_payload(
            seq, OPEN_FILE_RO, b"@PARAM/param.pck"))
        m = q.wait("FILE_TRANSFER_PROTOCOL", FTP_ACK_S)
        if m is not None:
            payload = bytes(m.payload)
            opcode, data = payload[3], payload[12:]
            answer = f"nak {data[0]}" if opcode == FTP_NAK else "ack"
            q.record("FTP OpenFileRO @PARAM/param.pck", answer, t0)
            return answer
    q.record("FTP OpenFileRO @PARAM/param.pck", "no answer", t0)
    return "none"


def _ftp_then_fallback(q: Qgc) -> str:
    """ParameterManager with _tryftp: how the FTP attempt ends, replaying QGC's timers."""
    first = _ftp_open_params(q)
    if first == f"nak {FTP_FILE_NOT_FOUND}":
        return "FTP NAK File Not Found: PARAM_REQUEST_LIST at once"
    if first == "ack":
        return "FTP ACK (param.pck download not replayed)"
    q.wait([], PARAM_INITIAL_S)             # _initialRequestTimeoutTimer restarted
    _ftp_open_params(q)                     # _initialRequestTimeout: FTP once more
    q.wait([], PARAM_INITIAL_S)             # "Too many retries": conventional after 5 s
    return f"FTP {first}: fell back to PARAM_REQUEST_LIST after QGC's timeouts"


def _param_list(q: Qgc) -> int:
    """PARAM_REQUEST_LIST with QGC's retry rules; the parameter count."""
    t0 = time.monotonic()
    first = None
    for _ in range(1 + PARAM_LIST_RETRIES):
        q.conn.mav.param_request_list_send(1, M.MAV_COMP_ID_ALL)
        first = q.wait("PARAM_VALUE", PARAM_INITIAL_S, lambda m: m.param_index != 65535)
        if first is not None:
            break
    assert first is not None, "no PARAM_VALUE for PARAM_REQUEST_LIST"
    count, missing = first.param_count, set(range(first.param_count)) - {first.param_index}
    tries = {i: 0 for i in missing}
    while missing:
        m = q.wait("PARAM_VALUE", PARAM_WAIT_S, lambda m: m.param_index in missing)
        if m is not None:
            missing.discard(m.param_index)
            continue
        batch = sorted(missing)[:PARAM_BATCH]       # _waitingParamTimeout: re-request
        for i in batch:
            tries[i] += 1
            assert tries[i] <= PARAM_READ_TRIES, f"parameter index {i} never came"
            q.conn.mav.param_request_read_send(1, 1, b"", i)
    q.record(f"PARAM_REQUEST_LIST ({count} parameters)",
             f"all {count} PARAM_VALUE" + (f", {sum(tries.values())} re-read"
                                           if any(tries.values()) else ""), t0)
    return count


def _plan_download(q: Qgc, mission_type: int, name: str) -> str:
    """PlanManager's read: MISSION_COUNT or a MISSION_ACK error; the items; MISSION_ACK."""
    t0 = time.monotonic()
    for _ in range(1 + PLAN_RETRIES):
        q.conn.mav.mission_request_list_send(1, 1, mission_type)
        m = q.wait(["MISSION_COUNT", "MISSION_ACK"], PLAN_ACK_S,
                   lambda m: getattr(m, "mission_type", 0) == mission_type)
        if m is not None:
            break
    else:
        q.record(f"MISSION_REQUEST_LIST {name}", "no answer", t0)
        return "none"
    if m.get_type() == "MISSION_ACK":
        answer = "MISSION_ACK " + M.enums["MAV_MISSION_RESULT"][m.type].name
        q.record(f"MISSION_REQUEST_LIST {name}", answer, t0)
        return answer
    for seq in range(m.count):
        for _ in range(1 + PLAN_RETRIES):
            q.conn.mav.mission_request_int_send(1, 1, seq, mission_type)
            item = q.wait("MISSION_ITEM_INT", PLAN_ITEM_S, lambda i: i.seq == seq)
            if item is not None:
                break
        else:
            q.record(f"MISSION_REQUEST_LIST {name}", f"item {seq} never came", t0)
            return "none"
    q.conn.mav.mission_ack_send(1, 1, M.MAV_MISSION_ACCEPTED, mission_type)
    q.record(f"MISSION_REQUEST_LIST {name}", f"MISSION_COUNT {m.count} + items", t0)
    return f"count {m.count}"


def _capabilities(q: Qgc) -> int:
    result, version = q.command("REQUEST_MESSAGE AUTOPILOT_VERSION",
                                M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION,
                                message="AUTOPILOT_VERSION")
    if result == M.MAV_RESULT_UNSUPPORTED:      # the legacy request, as MAVSDK falls back
        result, version = q.command("REQUEST_AUTOPILOT_CAPABILITIES",
                                    M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 1,
                                    message="AUTOPILOT_VERSION")
    assert version is not None, f"no AUTOPILOT_VERSION (ACK {result})"
    caps = version.capabilities
    for bit in ("MAVLINK2", "MISSION_INT", "COMMAND_INT"):
        assert caps & getattr(M, f"MAV_PROTOCOL_CAPABILITY_{bit}"), f"capability {bit} missing"
    assert caps & (M.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
                   | M.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST)
    assert not caps & M.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE   # APM: C cast
    return caps


def _vehicle_init(q: Qgc) -> None:
    for stream, rate in STREAMS:
        q.conn.mav.request_data_stream_send(1, 1, stream, rate, 1)
    for msg_id, name in ((M.MAVLINK_MSG_ID_HOME_POSITION, "HOME_POSITION"),
                         (M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, "EXTENDED_SYS_STATE")):
        result, _ = q.command(f"SET_MESSAGE_INTERVAL {name} 1 s",
                              M.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, 1_000_000)
        assert result is not None, f"no COMMAND_ACK for SET_MESSAGE_INTERVAL {name}"


def _modes_and_metadata(q: Qgc) -> list:
    result, modes = q.command("REQUEST_MESSAGE AVAILABLE_MODES", M.MAV_CMD_REQUEST_MESSAGE,
                              435, 0, message="AVAILABLE_MODES")
    assert result is not None, "no COMMAND_ACK for REQUEST_MESSAGE AVAILABLE_MODES"
    for msg_id, name in ((397, "COMPONENT_METADATA"), (395, "COMPONENT_INFORMATION")):
        result, got = q.command(f"REQUEST_MESSAGE {name}", M.MAV_CMD_REQUEST_MESSAGE, msg_id,
                                message=name)
        assert result is not None, f"no COMMAND_ACK for REQUEST_MESSAGE {name}"
        if got is not None:
            break
    return [] if modes is None else [modes]


def _report(q: Qgc, caps: int, params: str, plans: dict, total: float, mode: int) -> None:
    print("\nQGroundControl connect sequence (request | answer | latency):")
    for what, answer, dt in q.log:
        print(f"  {what:45s} | {answer:55s} | {dt * 1000:7.0f} ms")
    print(f"  capabilities 0x{caps:x}; parameters: {params}; plans: {plans}")
    print(f"  heartbeat mode {mode} shown by QGC as {QGC_SUB_MODES.get(mode)!r}")
    print(f"  full connect (heartbeat -> params + mission + fence + rally): {total:.2f} s")


def test_qgc_connect_sequence(qgc):
    q = qgc
    hb = q.wait("HEARTBEAT", 60, lambda m: m.get_srcComponent() == 1)
    assert hb is not None, "no HEARTBEAT from the vehicle"
    start = time.monotonic()
    assert hb.type == M.MAV_TYPE_SUBMARINE and hb.autopilot == M.MAV_AUTOPILOT_ARDUPILOTMEGA
    _vehicle_init(q)
    caps = _capabilities(q)
    _modes_and_metadata(q)
    params = _ftp_then_fallback(q)
    count = _param_list(q)
    plans = {name: _plan_download(q, t, name) for t, name in
             ((M.MAV_MISSION_TYPE_MISSION, "mission"), (M.MAV_MISSION_TYPE_FENCE, "fence"),
              (M.MAV_MISSION_TYPE_RALLY, "rally"))}
    total = time.monotonic() - start
    result, home = q.command("REQUEST_MESSAGE HOME_POSITION", M.MAV_CMD_REQUEST_MESSAGE,
                             M.MAVLINK_MSG_ID_HOME_POSITION, message="HOME_POSITION")
    _report(q, caps, params + f" ({count})", plans, total, hb.custom_mode)
    assert hb.custom_mode in QGC_SUB_MODES
    assert plans["mission"].startswith("count"), plans
    for name in ("fence", "rally"):             # QGC accepts either; an ACK shows an error
        assert plans[name] != "none", f"{name}: no answer"
    assert result == M.MAV_RESULT_ACCEPTED and home is not None, "HOME_POSITION"
    assert total < CONNECT_BUDGET_S, f"connect took {total:.2f} s (budget {CONNECT_BUDGET_S} s)"
