"""Issue 12, the vehicle side of third-party ground stations (MAVSDK, QGroundControl, MAVProxy):
mission items with unused fields, MISSION_CURRENT's state, the telemetry they expect, MAVLink FTP
answered with a NAK, and state texts that do not flap. In-process, over the rig's real frames."""
from __future__ import annotations


import math
import struct

import pytest

from autopilot.core.vehicle_core import CurrentItem, ItemReached, Text
from autopilot.messages import Mode
from autopilot.protocol.mavlink_dialect import mavlink
from tests.gcs_rig import MY_GCS, Rig, estimate, mission_items

NAN = float("nan")
R = mavlink


def _download(rig: Rig) -> list:
    station = rig.gcs
    count = rig.send(station, station.mav.mission_request_list_encode(1, 1, 0))[-1].count
    items = []
    for seq in range(count):
        items += rig.send(station, station.mav.mission_request_int_encode(1, 1, seq, 0))
    rig.send(station, station.mav.mission_ack_encode(1, 1, 0, 0))
    return items


def _mavsdk_mission(rig: Rig) -> list:
    """Home, a waypoint, MAVSDK's DO_CHANGE_SPEED (frame MISSION, x = y = 0, z = NaN), a
    CONDITION_YAW and a CONDITION_DELAY with NaN in their unused fields, a last waypoint."""
    items = mission_items(rig.core.home, 2)
    last = mission_items(rig.core.home, 3)[2]
    items.append([2, 2, R.MAV_CMD_DO_CHANGE_SPEED, 0, 1, 1.0, 0.8, -1.0, NAN, 0, 0, NAN, 0])
    items.append([3, 2, R.MAV_CMD_CONDITION_YAW, 0, 1, 90.0, 10.0, 1.0, 0.0, 0, 0, NAN, 0])
    items.append([4, 2, R.MAV_CMD_CONDITION_DELAY, 0, 1, 1.0, NAN, NAN, NAN, 7, 9, NAN, 0])
    items.append([5] + last[1:])
    return items


# --- 1. mission items: x, y, z and reserved params only checked where they mean something ----
def test_mavsdk_do_change_speed_with_nan_z_is_accepted_and_downloads_as_zero():
    rig = Rig()
    ack = rig.upload(rig.gcs, _mavsdk_mission(rig))[-1]
    assert ack.get_type() == "MISSION_ACK" and ack.type == R.MAV_MISSION_ACCEPTED
    got = {m.seq: m for m in _download(rig) if m.get_type() == "MISSION_ITEM_INT"}
    assert len(got) == 6
    for seq in (2, 3, 4):
        m = got[seq]
        assert (m.x, m.y, m.z) == (0, 0, 0.0), seq        # canonical, stable on download
    assert (got[2].param1, got[2].param2, got[2].param3, got[2].param4) == \
        (1.0, pytest.approx(0.8), -1.0, 0.0)
    assert (got[4].param1, got[4].param2, got[4].param3, got[4].param4) == (1.0, 0.0, 0.0, 0.0)
    assert got[5].z == -5.0 and got[5].x != 0          # a location is kept as sent


def test_a_location_still_needs_a_finite_z_and_used_params_are_still_checked():
    rig = Rig()
    bad_wp = mission_items(rig.core.home, 2)
    bad_wp[1][11] = NAN
    assert rig.upload(rig.gcs, bad_wp)[-2].type == R.MAV_MISSION_INVALID_PARAM7
    bad_speed = mission_items(rig.core.home, 2) + [
        [2, 2, R.MAV_CMD_DO_CHANGE_SPEED, 0, 1, 1.0, NAN, -1.0, 0.0, 0, 0, 0.0, 0]]
    acks = [m for m in rig.upload(rig.gcs, bad_speed) if m.get_type() == "MISSION_ACK"]
    assert acks[-1].type == R.MAV_MISSION_INVALID_PARAM2



# --- 2. MISSION_CURRENT: the state ArduPilot reports, the NAV item flown ---------------------
def _current(rig: Rig):
    m = rig.surface.mission.mission_current()
    return m.seq, m.mission_state, m.mission_mode


def _set_mode(rig: Rig, mode) -> None:
    rig.command(rig.gcs, R.MAV_CMD_DO_SET_MODE, R.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, mode)
    rig.step(n=2)


def _fly_to_end(rig: Rig, limit_s: float = 400.0) -> list:
    events = []
    while rig.core.vehicle.mode == Mode.AUTO and rig.t < limit_s:
        events += rig.step(dt=0.05, n=20)
    return events


def test_mission_state_from_no_mission_to_complete_and_the_nav_item_as_current():
    rig = Rig()
    assert _current(rig)[1:] == (R.MISSION_STATE_NO_MISSION, 0)
    items = _mavsdk_mission(rig)
    rig.upload(rig.gcs, items)
    assert _current(rig)[1:] == (R.MISSION_STATE_NOT_STARTED, 0)
    rig.fly_auto(items)
    assert _current(rig) == (1, R.MISSION_STATE_ACTIVE, 1)
    events = _fly_to_end(rig)
    assert rig.core.vehicle.mode != Mode.AUTO, "the mission should end"
    currents = [e.seq for e in events if isinstance(e, CurrentItem)]
    assert currents and set(currents) <= {1, 5}, currents   # never a DO / CONDITION item
    reached = [e.seq for e in events if isinstance(e, ItemReached)]
    assert reached[-1] == len(items) - 1                    # MAVSDK: last reached + 1 == count
    assert _current(rig) == (len(items) - 1, R.MISSION_STATE_COMPLETE, 0)
    rig.step(n=5)
    assert _current(rig)[1] == R.MISSION_STATE_COMPLETE


def test_leaving_auto_mid_mission_pauses_it_and_auto_makes_it_active_again():
    rig = Rig()
    items = _mavsdk_mission(rig)
    rig.fly_auto(items)
    rig.step(dt=0.05, n=40)
    _set_mode(rig, Mode.POSHOLD if rig.core.vehicle.mode != Mode.POSHOLD else Mode.ALT_HOLD)
    assert rig.core.vehicle.mode != Mode.AUTO
    assert _current(rig)[1:] == (R.MISSION_STATE_PAUSED, 2)
    _set_mode(rig, Mode.AUTO)
    assert _current(rig)[1:] == (R.MISSION_STATE_ACTIVE, 1)
    rig.upload(rig.gcs, [])                                 # cleared: no mission
    _set_mode(rig, Mode.ALT_HOLD)
    assert _current(rig)[1:] == (R.MISSION_STATE_NO_MISSION, 0)


# --- 3. telemetry: ATTITUDE_QUATERNION, GPS_RAW_INT, EXTENDED_SYS_STATE, the fence bit ---------
def _telemetry(rig: Rig, seconds: float = 2.0, est=None) -> dict:
    """The messages the vehicle streams over ``seconds`` of vehicle time, by type."""
    got: dict = {}
    for _ in range(int(seconds / 0.05)):
        rig.t += 0.05
        rig.core.pipeline.estimate = est if est is not None else estimate(rig.t)
        for m in rig._deliver(rig.gcs, rig.surface.report(rig.t, [], (0.0,) * 8, False, None,
                                                          0.5)):
            got.setdefault(m.get_type(), []).append(m)
    return got


def test_attitude_quaternion_gps_raw_int_and_extended_sys_state_are_streamed():
    rig = Rig()
    rig.step(n=5)
    got = _telemetry(rig)
    q = got["ATTITUDE_QUATERNION"][-1]
    att = got["ATTITUDE"][-1]
    yaw = math.atan2(2 * (q.q1 * q.q4 + q.q2 * q.q3), 1 - 2 * (q.q3 ** 2 + q.q4 ** 2))
    assert yaw == pytest.approx(att.yaw, abs=1e-6) and len(got["ATTITUDE_QUATERNION"]) >= 15
    gps = got["GPS_RAW_INT"][-1]
    assert 1 <= len(got["GPS_RAW_INT"]) <= 3                          # EXTENDED_STATUS, 1 Hz
    pos = got["GLOBAL_POSITION_INT"][-1]
    assert gps.fix_type == R.GPS_FIX_TYPE_3D_FIX and gps.satellites_visible > 0
    assert (gps.lat, gps.lon) == (pos.lat, pos.lon)
    assert gps.alt == -2000                                           # 2 m deep: alt = -depth
    assert gps.eph < 65535 and gps.epv < 65535
    landed = got["EXTENDED_SYS_STATE"][-1].landed_state
    assert landed == R.MAV_LANDED_STATE_ON_GROUND                      # disarmed
    rig.core.vehicle.armed = True
    assert _telemetry(rig)["EXTENDED_SYS_STATE"][-1].landed_state == R.MAV_LANDED_STATE_IN_AIR


def test_gps_raw_int_without_a_valid_position_has_no_fix():
    rig = Rig()
    rig.step(n=5)
    est = estimate(rig.t)
    lost = type(est)(est.time_s, est.state, est.current_ned, est.position_sigma_m,
                     est.heading_sigma_rad, False)
    gps = _telemetry(rig, est=lost)["GPS_RAW_INT"][-1]
    assert gps.fix_type in (R.GPS_FIX_TYPE_NO_GPS, R.GPS_FIX_TYPE_NO_FIX)
    assert gps.satellites_visible == 0 and gps.eph == 65535


def test_the_depth_fence_is_present_enabled_and_healthy_unless_breached():
    rig = Rig()
    rig.step(n=5)
    assert rig.core.vehicle.settings.depth_max_m > 0.0
    bit = R.MAV_SYS_STATUS_GEOFENCE
    st = _telemetry(rig)["SYS_STATUS"][-1]
    assert st.onboard_control_sensors_present & bit and st.onboard_control_sensors_enabled & bit
    assert st.onboard_control_sensors_health & bit                   # MAVProxy: no "fence breach"
    rig.core.vehicle.failsafe_depth = True
    st = _telemetry(rig)["SYS_STATUS"][-1]
    assert st.onboard_control_sensors_enabled & bit and not st.onboard_control_sensors_health & bit


# --- 4. MAVLink FTP: a NAK at once, so MAVProxy / QGC fall back to PARAM_REQUEST_LIST ----------
def _ftp_request(seq: int, opcode: int, path: bytes = b"", session: int = 0) -> list:
    head = struct.pack("<HBBBBBBI", seq, session, opcode, len(path), 0, 0, 0, 0)
    return list((head + path).ljust(251, b"\0"))


def _ftp_reply(rig: Rig, payload: list, target=(1, 1)):
    replies = rig.send(rig.gcs, rig.gcs.mav.file_transfer_protocol_encode(0, *target, payload))
    ftp = [m for m in replies if m.get_type() == "FILE_TRANSFER_PROTOCOL"]
    assert len(ftp) <= 1
    if not ftp:
        return None
    m = ftp[0]
    assert (m.target_system, m.target_component) == MY_GCS
    return struct.unpack_from("<HBBBBBBI", bytes(m.payload)) + (bytes(m.payload)[12],)


def test_ftp_open_param_file_and_list_directory_are_nakked_at_once():
    rig = Rig()
    open_params = _ftp_request(7, 4, b"@PARAM/param.pck")
    seq, _, opcode, size, req, _, _, _, err = _ftp_reply(rig, open_params)
    assert (seq, opcode, size, req, err) == (8, 129, 1, 4, 10)         # NAK FileNotFound
    seq, _, opcode, size, req, _, _, _, err = _ftp_reply(rig, _ftp_request(8, 3, b"/"))
    assert (seq, opcode, req, err) == (9, 129, 3, 10)
    seq, _, opcode, _, req, _, _, _, err = _ftp_reply(rig, _ftp_request(9, 5, session=3))
    assert (seq, opcode, req, err) == (10, 129, 5, 4)                  # ReadFile: InvalidSession
    assert _ftp_reply(rig, _ftp_request(10, 200))[2:] == (129, 1, 200, 0, 0, 0, 7)   # unknown
    assert _ftp_reply(rig, _ftp_request(65535, 2))[:3] == (0, 0, 128)  # ResetSessions: ACK
    assert _ftp_reply(rig, _ftp_request(11, 129)) is None             # a NAK is not answered
    assert _ftp_reply(rig, _ftp_request(12, 4, b"x"), target=(2, 1)) is None   # another system
    version = rig.surface.telemetry.autopilot_version()
    assert not version.capabilities & R.MAV_PROTOCOL_CAPABILITY_FTP


# --- 5. STATUSTEXT debounce: no flapping texts, saturation as NAMED_VALUE_FLOAT SATURATN ------
def _report(rig: Rig, seconds: float, saturated, events=()) -> dict:
    """``surface.report`` every 5 ms tick; saturated(k) for tick k. Messages by type."""
    got: dict = {}
    for k in range(int(round(seconds / 0.005))):
        rig.t += 0.005
        rig.core.pipeline.estimate = estimate(rig.t)
        out = rig.surface.report(rig.t, list(events) if k == 0 else [], (0.0,) * 8,
                                 saturated(k), None, 0.5)
        for m in rig._deliver(rig.gcs, out):
            got.setdefault(m.get_type(), []).append((rig.t, m))
    return got


def _texts(got: dict) -> list:
    return [(t, m.text) for t, m in got.get("STATUSTEXT", [])]


def test_thrust_saturation_flapping_is_not_a_stream_of_texts_but_a_number():
    rig = Rig()
    flap = lambda k: (k // 20) % 2 == 0           # noqa: E731  saturated 0.1 s in every 0.2 s
    got = _report(rig, 20.0, flap)
    texts = _texts(got)
    last: dict = {}
    for t, text in texts:
        assert text not in last or t - last[text] >= 5.0, (text, t, last[text])
        last[text] = t
    assert texts[0][1].startswith("Thrust saturated") and len(texts) <= 4
    sat = [m.value for _, m in got["NAMED_VALUE_FLOAT"] if m.name == "SATURATN"]
    assert 15 <= len(sat) <= 25                                      # 1 Hz
    assert all(v == pytest.approx(0.5, abs=0.05) for v in sat[1:])
    calm = _report(rig, 6.0, lambda k: False)           # it ends: the last word is "back"
    assert [text for _, text in texts + _texts(calm)][-1] == "Thrust back within limits"
    assert len(_texts(calm)) <= 1
    assert [m.value for _, m in calm["NAMED_VALUE_FLOAT"] if m.name == "SATURATN"][-1] == 0.0


def test_a_change_that_reverts_within_the_window_is_not_announced():
    rig = Rig()
    first = _report(rig, 12.0, lambda k: k < 10)   # saturated, back 5 s later (the window)
    assert [text for _, text in _texts(first)] == [
        "Thrust saturated: demand beyond thruster limits", "Thrust back within limits"]
    blip = _report(rig, 2.0, lambda k: k < 10)     # 7 s after the last notice: announced
    assert [text for _, text in _texts(blip)] == [
        "Thrust saturated: demand beyond thruster limits"]
    rest = _report(rig, 8.0, lambda k: k % 400 == 0)   # blips, each reverted within 5 s
    assert [text for _, text in _texts(rest)] == ["Thrust back within limits"]


def test_identical_state_texts_are_merged_but_failsafes_always_pass():
    rig = Rig()
    info = Text("Position estimate regained", R.MAV_SEVERITY_INFO)
    crit = Text("Depth limit 100.0 m exceeded: SURFACE", R.MAV_SEVERITY_CRITICAL)
    got = []
    for k in range(40):                            # one every 0.25 s for 10 s
        rig.t += 0.25
        rig.surface.report(rig.t, [], (0.0,) * 8, False, None, 0.5)
        got += [(rig.t, m.text) for m in rig._deliver(rig.gcs, rig.surface.encode_events(
            [info, crit])) if m.get_type() == "STATUSTEXT"]
    assert len([1 for _, t in got if t == info.text]) == 2         # t = 0.25 and 5.25
    crits = [t for t, text in got if text == crit.text]
    assert len(crits) == 10 and all(b - a >= 1.0 for a, b in zip(crits, crits[1:]))


def _param_value(rig: Rig, name: str):
    station = rig.gcs
    got = rig.send(station, station.mav.param_request_read_encode(1, 1, name.encode(), -1))
    return [m for m in got if m.get_type() == "PARAM_VALUE"]


def test_arming_check_says_every_check_runs_as_ardusub_default():
    """MAVProxy's arm module says "Arming checks disabled" at every arming unless ARMING_CHECK
    is 1 (or has every bit): a vehicle without the parameter got the warning."""
    rig = Rig()
    got = _param_value(rig, "ARMING_CHECK")
    assert got and got[0].param_id == "ARMING_CHECK" and got[0].param_value == 1.0
    station = rig.gcs
    rig.send(station, station.mav.param_set_encode(1, 1, b"ARMING_CHECK", 0.0,
                                                   R.MAV_PARAM_TYPE_INT32))
    assert _param_value(rig, "ARMING_CHECK")[0].param_value == 1.0   # no way to skip them
