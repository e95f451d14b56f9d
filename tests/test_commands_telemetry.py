"""Command protocol and telemetry, through MAVLink 2 pack/parse round trips (no sockets)."""
import math

import pytest

from autopilot.protocol.mavlink_dialect import mavlink  # noqa: E402

from autopilot.mavlink.commands import CommandHooks, CommandProtocol  # noqa: E402
from autopilot.mavlink.telemetry import (DEFAULT_CAPABILITIES, GcsHeartbeatMonitor,  # noqa: E402
                                         NavOutput, SensorStatus, Snapshot, Telemetry,
                                         statustext)
from autopilot.messages import Estimate, VehicleState  # noqa: E402
from autopilot.core.vehicle import Mode, Vehicle  # noqa: E402

HOME = (43.0, 5.0)
GCS_SYS, GCS_COMP = 255, 190
C = mavlink


def est(valid=True, depth=5.25, psi=math.radians(30.0), nu=(1.0, 0.0, 0.1, 0.05)):
    return Estimate(0.0, VehicleState((3.0, 4.0, depth, psi), nu, (0.8, 0.0, 0.1, 0.05)),
                    (0.0, 1.0, 0.0), 0.2, 0.01, valid)


def roundtrip(msg, sender, receiver):
    got = receiver.parse_buffer(msg.pack(sender)) or []
    assert len(got) == 1 and got[0].get_type() == msg.get_type()
    return got[0]


class Rig:
    """A GCS-side and a vehicle-side MAVLink endpoint around the modules under test."""

    def __init__(self, mission=True):
        self.gcs = mavlink.MAVLink(None, GCS_SYS, GCS_COMP)
        self.ap = mavlink.MAVLink(None, 1, 1)
        self.calls = []
        self.mission = mission
        self.vehicle = Vehicle()
        self.telemetry = Telemetry(self.ap, git_hash="abcdef12")
        hooks = CommandHooks(
            has_mission=lambda: self.mission,
            mission_start=lambda: self.calls.append(("start",)),
            set_mission_current=lambda seq: self.calls.append(("current", seq)) or seq < 5,
            set_home=lambda lat, lon, cur: self.calls.append(("home", lat, lon, cur)),
            change_speed=lambda v: self.calls.append(("speed", v)))
        self.commands = CommandProtocol(self.ap, self.vehicle, hooks, telemetry=self.telemetry)

    def feed(self, estimate, t=0.0):
        self.vehicle.update(t, estimate, None)
        return self.snapshot(t, estimate)

    def snapshot(self, t=0.0, estimate=None, **kw):
        kw.setdefault("home_lat_deg", HOME[0])
        kw.setdefault("home_lon_deg", HOME[1])
        return Snapshot(t, estimate, self.vehicle, **kw)

    def send(self, msg, t=0.0):
        inbound = roundtrip(msg, self.gcs, self.ap)
        return [roundtrip(m, self.ap, self.gcs) for m in self.commands.handle(inbound, t)]

    def long(self, command, *params, confirmation=0, target=(1, 1)):
        p = list(params) + [0.0] * (7 - len(params))
        return self.send(self.gcs.command_long_encode(target[0], target[1], command,
                                                      confirmation, *p))

    def int_(self, command, p1=0.0, p2=0.0, x=0, y=0, z=0.0, frame=C.MAV_FRAME_GLOBAL_INT):
        return self.send(self.gcs.command_int_encode(1, 1, frame, command, 0, 0, p1, p2, 0.0,
                                                     0.0, x, y, z))


def ack(out, command):
    acks = [m for m in out if m.get_type() == "COMMAND_ACK"]
    assert len(acks) == 1 and acks[0].command == command
    a = acks[0]
    assert (a.target_system, a.target_component) == (GCS_SYS, GCS_COMP) and a.progress == 0
    return a.result


def texts(out):
    return [m.text for m in out if m.get_type() == "STATUSTEXT"]


@pytest.fixture
def rig():
    return Rig()


# ---------------------------------------------------------------- commands
def test_arm_disarm(rig):
    out = rig.long(C.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert ack(out, C.MAV_CMD_COMPONENT_ARM_DISARM) == C.MAV_RESULT_TEMPORARILY_REJECTED
    assert texts(out)[0].startswith("Arm:") and not rig.vehicle.armed
    rig.feed(est())
    assert ack(rig.long(C.MAV_CMD_COMPONENT_ARM_DISARM, 1), 400) == C.MAV_RESULT_ACCEPTED
    assert rig.vehicle.armed
    assert ack(rig.long(C.MAV_CMD_COMPONENT_ARM_DISARM, 0), 400) == C.MAV_RESULT_ACCEPTED
    assert not rig.vehicle.armed and not rig.vehicle.thrust_allowed
    assert ack(rig.long(C.MAV_CMD_COMPONENT_ARM_DISARM, 2), 400) == C.MAV_RESULT_DENIED


def test_force_arm_with_21196():
    r = Rig()
    out = r.long(C.MAV_CMD_COMPONENT_ARM_DISARM, 1, 21196)
    assert ack(out, 400) == C.MAV_RESULT_ACCEPTED and r.vehicle.armed
    assert any("forced" in t for t in texts(out))


def test_arm_in_auto_without_position_is_refused():
    r = Rig()
    r.feed(est(valid=True))
    assert ack(r.long(C.MAV_CMD_DO_SET_MODE, 1, Mode.AUTO), 176) == C.MAV_RESULT_ACCEPTED
    r.feed(est(valid=False))
    out = r.long(C.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert ack(out, 400) == C.MAV_RESULT_TEMPORARILY_REJECTED and "position" in texts(out)[0]


def test_set_mode(rig):
    rig.feed(est(valid=False))
    assert ack(rig.long(C.MAV_CMD_DO_SET_MODE, 1, Mode.STABILIZE), 176) == C.MAV_RESULT_ACCEPTED
    assert rig.vehicle.mode is Mode.STABILIZE
    out = rig.long(C.MAV_CMD_DO_SET_MODE, 1, Mode.POSHOLD)
    assert ack(out, 176) == C.MAV_RESULT_TEMPORARILY_REJECTED
    assert texts(out) == ["Mode change to POSHOLD failed: requires position"]
    assert ack(rig.long(C.MAV_CMD_DO_SET_MODE, 1, 42), 176) == C.MAV_RESULT_DENIED
    assert ack(rig.long(C.MAV_CMD_DO_SET_MODE, 0, Mode.MANUAL), 176) == C.MAV_RESULT_DENIED
    # MAVSDK puts SAFETY_ARMED in param1 when it believes the vehicle armed: not an arm request
    assert ack(rig.long(C.MAV_CMD_DO_SET_MODE, 129, Mode.MANUAL), 176) == C.MAV_RESULT_ACCEPTED
    assert rig.vehicle.mode is Mode.MANUAL and not rig.vehicle.armed
    rig.mission = False
    rig.feed(est(valid=True))
    assert ack(rig.long(C.MAV_CMD_DO_SET_MODE, 1, Mode.AUTO), 176) == C.MAV_RESULT_FAILED


def test_legacy_set_mode_message(rig):
    rig.feed(est())
    out = rig.send(rig.gcs.set_mode_encode(1, C.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, Mode.ALT_HOLD))
    assert ack(out, C.MAVLINK_MSG_ID_SET_MODE) == C.MAV_RESULT_ACCEPTED
    assert rig.vehicle.mode is Mode.ALT_HOLD
    assert rig.send(rig.gcs.set_mode_encode(7, 1, Mode.MANUAL)) == []      # another system


def test_mission_start(rig):
    rig.feed(est())
    out = rig.long(C.MAV_CMD_MISSION_START)
    assert ack(out, 300) == C.MAV_RESULT_FAILED and "armed" in texts(out)[0]
    rig.vehicle.arm(0.0)
    assert ack(rig.long(C.MAV_CMD_MISSION_START, 1, 3), 300) == C.MAV_RESULT_DENIED
    assert rig.calls == []
    assert ack(rig.long(C.MAV_CMD_MISSION_START), 300) == C.MAV_RESULT_ACCEPTED
    assert rig.calls == [("start",)] and rig.vehicle.mode is Mode.AUTO
    r = Rig(mission=False)
    r.feed(est())
    r.vehicle.arm(0.0)
    assert ack(r.long(C.MAV_CMD_MISSION_START), 300) == C.MAV_RESULT_FAILED and r.calls == []


def test_request_message_autopilot_version(rig):
    for out in (rig.long(C.MAV_CMD_REQUEST_MESSAGE, C.MAVLINK_MSG_ID_AUTOPILOT_VERSION),
                rig.long(C.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 1)):
        assert out[0].get_type() == "COMMAND_ACK" and out[0].result == C.MAV_RESULT_ACCEPTED
        av = out[1]
        assert av.get_type() == "AUTOPILOT_VERSION"
        for bit in (C.MAV_PROTOCOL_CAPABILITY_MISSION_INT, C.MAV_PROTOCOL_CAPABILITY_COMMAND_INT,
                    C.MAV_PROTOCOL_CAPABILITY_MAVLINK2, C.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT,
                    C.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST):
            assert av.capabilities & bit
        assert av.capabilities == DEFAULT_CAPABILITIES
        for bit in (C.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT,
                    C.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE,
                    C.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED):
            assert not av.capabilities & bit
        assert av.flight_sw_version >> 8 == 0x000100             # 0.1.0 from pyproject
        assert av.uid == Telemetry(rig.ap).uid != 0               # stable across instances
        assert bytes(av.flight_custom_version) == b"abcdef12"


def test_request_message_streams_and_home(rig):
    out = rig.long(C.MAV_CMD_REQUEST_MESSAGE, C.MAVLINK_MSG_ID_HOME_POSITION)
    assert ack(out, 512) == C.MAV_RESULT_TEMPORARILY_REJECTED and len(out) == 1
    snap = rig.feed(est())
    rig.telemetry.due(0.0, snap)
    out = rig.long(C.MAV_CMD_REQUEST_MESSAGE, C.MAVLINK_MSG_ID_HOME_POSITION)
    assert ack(out, 512) == C.MAV_RESULT_ACCEPTED
    home = out[1]
    assert home.get_type() == "HOME_POSITION"
    assert (home.latitude, home.longitude, home.altitude) == (430000000, 50000000, 0)
    out = rig.long(C.MAV_CMD_REQUEST_MESSAGE, C.MAVLINK_MSG_ID_ATTITUDE)
    assert [m.get_type() for m in out] == ["COMMAND_ACK", "ATTITUDE"]
    out = rig.long(C.MAV_CMD_REQUEST_MESSAGE, C.MAVLINK_MSG_ID_MESSAGE_INTERVAL,
                   C.MAVLINK_MSG_ID_ATTITUDE)
    assert (out[1].message_id, out[1].interval_us) == (30, 100000)
    assert ack(rig.long(C.MAV_CMD_REQUEST_MESSAGE, 9999), 512) == C.MAV_RESULT_DENIED


def test_message_interval_commands(rig):
    out = rig.long(C.MAV_CMD_GET_MESSAGE_INTERVAL, C.MAVLINK_MSG_ID_GLOBAL_POSITION_INT)
    assert ack(out, 510) == C.MAV_RESULT_ACCEPTED and out[1].interval_us == 200000
    assert ack(rig.long(C.MAV_CMD_SET_MESSAGE_INTERVAL, 33, 50000), 511) == C.MAV_RESULT_ACCEPTED
    assert rig.long(C.MAV_CMD_GET_MESSAGE_INTERVAL, 33)[1].interval_us == 50000
    assert ack(rig.long(C.MAV_CMD_SET_MESSAGE_INTERVAL, 33, -1), 511) == C.MAV_RESULT_ACCEPTED
    assert rig.long(C.MAV_CMD_GET_MESSAGE_INTERVAL, 33)[1].interval_us == -1
    assert ack(rig.long(C.MAV_CMD_SET_MESSAGE_INTERVAL, 33, 0), 511) == C.MAV_RESULT_ACCEPTED
    assert rig.long(C.MAV_CMD_GET_MESSAGE_INTERVAL, 33)[1].interval_us == 200000
    assert rig.long(C.MAV_CMD_GET_MESSAGE_INTERVAL, 9999)[1].interval_us == 0   # not available
    assert ack(rig.long(C.MAV_CMD_SET_MESSAGE_INTERVAL, 9999, 1000), 511) == C.MAV_RESULT_DENIED
    assert ack(rig.long(C.MAV_CMD_SET_MESSAGE_INTERVAL, 0, -1), 511) == C.MAV_RESULT_DENIED
    assert ack(rig.long(C.MAV_CMD_SET_MESSAGE_INTERVAL, 33, -7), 511) == C.MAV_RESULT_DENIED


def test_set_home(rig):
    assert ack(rig.long(C.MAV_CMD_DO_SET_HOME, 0, 0, 0, 0, 43.5, 5.5, -3), 179) == 0
    assert rig.calls[-1] == ("home", pytest.approx(43.5), pytest.approx(5.5), False)
    out = rig.long(C.MAV_CMD_DO_SET_HOME, 1)
    assert ack(out, 179) == C.MAV_RESULT_TEMPORARILY_REJECTED and len(rig.calls) == 1
    rig.feed(est())
    assert ack(rig.long(C.MAV_CMD_DO_SET_HOME, 1), 179) == C.MAV_RESULT_ACCEPTED
    assert rig.calls[-1] == ("home", None, None, True)
    assert ack(rig.int_(C.MAV_CMD_DO_SET_HOME, 0, x=435000001, y=55000001), 179) == 0
    assert rig.calls[-1][1:3] == (pytest.approx(43.5000001, abs=1e-9),
                                  pytest.approx(5.5000001, abs=1e-9))
    assert ack(rig.int_(C.MAV_CMD_DO_SET_HOME, 0, x=1, y=1, frame=C.MAV_FRAME_LOCAL_NED),
               179) in (C.MAV_RESULT_DENIED, 9)
    assert ack(rig.long(C.MAV_CMD_DO_SET_HOME, 0, 0, 0, 0, 95.0, 5.0), 179) == C.MAV_RESULT_DENIED
    snap = rig.snapshot(1.0, est())
    assert any(m.get_type() == "HOME_POSITION" for m in rig.telemetry.due(1.0, snap))


def test_change_speed_and_mission_current(rig):
    assert ack(rig.long(C.MAV_CMD_DO_CHANGE_SPEED, 1, 0.8), 178) == C.MAV_RESULT_ACCEPTED
    assert ack(rig.long(C.MAV_CMD_DO_CHANGE_SPEED, 1, -2), 178) == C.MAV_RESULT_ACCEPTED
    assert ack(rig.long(C.MAV_CMD_DO_CHANGE_SPEED, 1, -1), 178) == C.MAV_RESULT_ACCEPTED
    assert rig.calls == [("speed", pytest.approx(0.8)), ("speed", None)]
    assert ack(rig.long(C.MAV_CMD_DO_CHANGE_SPEED, 1, 0), 178) == C.MAV_RESULT_DENIED
    assert ack(rig.long(C.MAV_CMD_DO_CHANGE_SPEED, 2, 0.5), 178) == C.MAV_RESULT_DENIED
    rig.calls.clear()
    assert ack(rig.long(C.MAV_CMD_DO_SET_MISSION_CURRENT, 3), 224) == C.MAV_RESULT_ACCEPTED
    assert rig.calls == [("current", 3)]
    snap = rig.snapshot(0.0, est(), mission_current=lambda: rig.ap.mission_current_encode(3, 6))
    rig.telemetry.due(0.0, snap)
    assert ack(rig.long(C.MAV_CMD_DO_SET_MISSION_CURRENT, 4), 224) == C.MAV_RESULT_ACCEPTED
    sent = [m for m in rig.telemetry.due(0.01, snap) if m.get_type() == "MISSION_CURRENT"]
    assert len(sent) == 1                        # emitted after the command (common.xml)
    assert ack(rig.long(C.MAV_CMD_DO_SET_MISSION_CURRENT, 9), 224) == C.MAV_RESULT_FAILED
    assert ack(rig.long(C.MAV_CMD_DO_SET_MISSION_CURRENT, 1.5), 224) == C.MAV_RESULT_DENIED


def test_land_and_rtl_surface(rig):
    assert ack(rig.long(C.MAV_CMD_NAV_LAND), 21) == C.MAV_RESULT_TEMPORARILY_REJECTED  # no depth
    rig.feed(est())
    assert ack(rig.long(C.MAV_CMD_NAV_RETURN_TO_LAUNCH), 20) == C.MAV_RESULT_ACCEPTED
    assert rig.vehicle.mode is Mode.SURFACE
    rig.vehicle.set_mode(Mode.MANUAL, 0.0)
    assert ack(rig.int_(C.MAV_CMD_NAV_LAND), 21) == C.MAV_RESULT_ACCEPTED
    assert rig.vehicle.mode is Mode.SURFACE


def test_unsupported_and_hookless_commands(rig):
    assert ack(rig.long(C.MAV_CMD_DO_SET_SERVO, 1, 1500), 183) == C.MAV_RESULT_UNSUPPORTED
    assert ack(rig.long(C.MAV_CMD_NAV_TAKEOFF), 22) == C.MAV_RESULT_UNSUPPORTED
    bare = CommandProtocol(rig.ap, Vehicle())
    inbound = roundtrip(rig.gcs.command_long_encode(1, 1, 179, 0, 1, 0, 0, 0, 0, 0, 0),
                        rig.gcs, rig.ap)
    assert bare.handle(inbound, 0.0)[-1].result == C.MAV_RESULT_UNSUPPORTED


NAN_CASES = [
    (C.MAV_CMD_COMPONENT_ARM_DISARM, (math.nan,)),
    (C.MAV_CMD_COMPONENT_ARM_DISARM, (1.0, math.nan)),
    (C.MAV_CMD_DO_SET_MODE, (1.0, math.nan)),
    (C.MAV_CMD_DO_SET_MODE, (math.nan, 19.0)),
    (C.MAV_CMD_MISSION_START, (math.nan,)),
    (C.MAV_CMD_REQUEST_MESSAGE, (math.nan,)),
    (C.MAV_CMD_SET_MESSAGE_INTERVAL, (30.0, math.nan)),
    (C.MAV_CMD_SET_MESSAGE_INTERVAL, (math.nan, 1000.0)),
    (C.MAV_CMD_GET_MESSAGE_INTERVAL, (math.nan,)),
    (C.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, (math.nan,)),
    (C.MAV_CMD_DO_SET_HOME, (math.nan,)),
    (C.MAV_CMD_DO_SET_HOME, (0.0, 0.0, 0.0, 0.0, math.nan, 5.0)),
    (C.MAV_CMD_DO_CHANGE_SPEED, (1.0, math.nan)),
    (C.MAV_CMD_DO_SET_MISSION_CURRENT, (math.nan,)),
]


@pytest.mark.parametrize("command,params", NAN_CASES)
def test_nan_parameters_are_denied(rig, command, params):
    rig.feed(est())
    out = rig.long(command, *params)
    assert ack(out, command) == C.MAV_RESULT_DENIED
    assert rig.commands.last_error is None and rig.calls == []


def test_addressing(rig):
    rig.feed(est())
    assert rig.long(400, 1, target=(2, 1)) == [] and not rig.vehicle.armed
    assert rig.long(400, 1, target=(1, 154)) == []
    assert ack(rig.long(400, 1, target=(0, 0)), 400) == C.MAV_RESULT_ACCEPTED    # broadcast


def test_retransmission_is_answered_not_executed(rig):
    rig.feed(est())
    assert ack(rig.long(400, 1), 400) == C.MAV_RESULT_ACCEPTED
    rig.vehicle.disarm(0.0)
    out = rig.long(400, 1, confirmation=1)          # its ACK was lost: the GCS resends
    assert ack(out, 400) == C.MAV_RESULT_ACCEPTED and not rig.vehicle.armed
    assert ack(rig.long(400, 1), 400) == C.MAV_RESULT_ACCEPTED and rig.vehicle.armed  # new one


def test_hook_exception_is_failed_not_raised():
    r = Rig()

    def broken(v):
        raise RuntimeError("boom")

    r.commands.hooks.change_speed = broken
    out = r.long(C.MAV_CMD_DO_CHANGE_SPEED, 1, 1.0)
    assert ack(out, 178) == C.MAV_RESULT_FAILED and isinstance(r.commands.last_error, RuntimeError)


# ---------------------------------------------------------------- telemetry
def run(tel, snap_fn, seconds=10.0, dt=0.005):
    """Counts of each message type over ``seconds`` of calls every ``dt`` (one time base)."""
    counts = {}
    for k in range(int(round(seconds / dt))):
        t = k * dt
        for m in tel.due(t, snap_fn(t)):
            counts[m.get_type()] = counts.get(m.get_type(), 0) + 1
    return counts


def test_default_rates(rig):
    e = est()
    rig.feed(e)
    counts = run(rig.telemetry, lambda t: rig.snapshot(t, e, nav=NavOutput(),
                                                       mission_current=lambda:
                                                       rig.ap.mission_current_encode(1)))
    expected = {"HEARTBEAT": 10, "ATTITUDE": 100, "GLOBAL_POSITION_INT": 50,
                "LOCAL_POSITION_NED": 50, "VFR_HUD": 40, "SYS_STATUS": 10,
                "SCALED_PRESSURE": 20, "SERVO_OUTPUT_RAW": 40, "MISSION_CURRENT": 10,
                "NAV_CONTROLLER_OUTPUT": 40, "HOME_POSITION": 2, "NAMED_VALUE_FLOAT": 20,
                "BATTERY_STATUS": 10}
    for name, n in expected.items():
        assert abs(counts.get(name, 0) - n) <= 1, (name, counts.get(name))
    assert abs(counts.get("EXTENDED_SYS_STATE", 0) - 10) <= 1   # issue 12: EXTENDED_STATUS


def test_set_message_interval_changes_the_rate(rig):
    e = est()
    rig.feed(e)
    snap = lambda t: rig.snapshot(t, e)      # noqa: E731
    tel = rig.telemetry
    assert tel.set_interval(C.MAVLINK_MSG_ID_ATTITUDE, 50000)
    assert abs(run(tel, snap)["ATTITUDE"] - 200) <= 1
    assert tel.set_interval(C.MAVLINK_MSG_ID_ATTITUDE, -1)
    assert "ATTITUDE" not in run(tel, snap)
    assert tel.set_interval(C.MAVLINK_MSG_ID_ATTITUDE, 0)
    assert abs(run(tel, snap)["ATTITUDE"] - 100) <= 1
    assert tel.set_interval(C.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, 1e6)
    assert abs(run(tel, snap)["EXTENDED_SYS_STATE"] - 10) <= 1


def test_request_data_stream(rig):
    e = est()
    rig.feed(e)
    snap = lambda t: rig.snapshot(t, e)      # noqa: E731
    tel = rig.telemetry

    def request(stream, rate, start):
        msg = roundtrip(rig.gcs.request_data_stream_encode(1, 1, stream, rate, start),
                        rig.gcs, rig.ap)
        assert tel.handle(msg, 0.0) == []

    request(C.MAV_DATA_STREAM_EXTRA1, 20, 1)                   # QGC's ArduSub request
    request(C.MAV_DATA_STREAM_POSITION, 3, 0)                  # start_stop 0: stop
    counts = run(tel, snap)
    assert abs(counts["ATTITUDE"] - 200) <= 1
    assert "GLOBAL_POSITION_INT" not in counts and "LOCAL_POSITION_NED" not in counts
    assert abs(counts["VFR_HUD"] - 40) <= 1                    # other groups untouched
    request(C.MAV_DATA_STREAM_ALL, 0, 1)                       # rate 0 stops every group
    counts = run(tel, snap)
    assert set(counts) == {"HEARTBEAT", "HOME_POSITION"}       # in no group, as in ArduPilot
    request(C.MAV_DATA_STREAM_ALL, 2, 1)
    counts = run(tel, snap)
    assert abs(counts["GLOBAL_POSITION_INT"] - 20) <= 1 and abs(counts["ATTITUDE"] - 20) <= 1
    tel.set_interval(C.MAVLINK_MSG_ID_ATTITUDE, 100000)
    request(C.MAV_DATA_STREAM_EXTRA1, 5, 1)                    # a stream request replaces it
    assert abs(run(tel, snap)["ATTITUDE"] - 50) <= 1
    other = roundtrip(rig.gcs.request_data_stream_encode(3, 1, 10, 50, 1), rig.gcs, rig.ap)
    tel.handle(other, 0.0)                                     # for another system: ignored
    assert tel.interval_us(C.MAVLINK_MSG_ID_ATTITUDE) == 200000


def sent(rig, snap, msg_type):
    msgs = [roundtrip(m, rig.ap, rig.gcs) for m in rig.telemetry.build_all(
        getattr(C, "MAVLINK_MSG_ID_" + msg_type), snap)]
    assert msgs and all(m.get_type() == msg_type for m in msgs)
    return msgs


def test_heartbeat_fields(rig):
    e = est()
    rig.feed(e)
    hb = sent(rig, rig.snapshot(0.0, e), "HEARTBEAT")[0]
    assert (hb.type, hb.autopilot, hb.mavlink_version) == (12, 3, 3)
    assert (hb.base_mode, hb.custom_mode, hb.system_status) == (81, 19, C.MAV_STATE_STANDBY)
    rig.vehicle.set_mode(Mode.POSHOLD, 0.0)
    rig.vehicle.arm(0.0)
    hb = sent(rig, rig.snapshot(0.0, e), "HEARTBEAT")[0]
    assert hb.base_mode == 81 | C.MAV_MODE_FLAG_GUIDED_ENABLED | C.MAV_MODE_FLAG_SAFETY_ARMED
    assert (hb.custom_mode, hb.system_status) == (16, C.MAV_STATE_ACTIVE)
    assert hb.get_srcSystem() == 1 and hb.get_srcComponent() == 1


def test_position_messages_follow_ardusub_depth(rig):
    e = est(depth=5.25)
    rig.feed(e)
    snap = rig.snapshot(12.345, e)
    gp = sent(rig, snap, "GLOBAL_POSITION_INT")[0]
    assert gp.relative_alt == -5250 and gp.alt == -5250            # DESIGN 2
    assert gp.time_boot_ms == 12345 and gp.hdg == 3000
    assert gp.lat == pytest.approx(43.0e7 + 3.0 / 111_132.0 * 1e7, abs=20)
    assert gp.lon > 5.0e7
    vn, ve = math.cos(math.radians(30)), math.sin(math.radians(30))
    assert (gp.vx, gp.vy, gp.vz) == (round(vn * 100), round(ve * 100), 10)
    lp = sent(rig, snap, "LOCAL_POSITION_NED")[0]
    assert (lp.x, lp.y, lp.z) == pytest.approx((3.0, 4.0, 5.25))
    hud = sent(rig, snap, "VFR_HUD")[0]
    assert hud.alt == pytest.approx(-5.25) and hud.heading == 30
    assert hud.groundspeed == pytest.approx(1.0) and hud.climb == pytest.approx(-0.1)
    att = sent(rig, snap, "ATTITUDE")[0]
    assert att.yaw == pytest.approx(math.radians(30)) and att.yawspeed == pytest.approx(0.05)
    pr = sent(rig, snap, "SCALED_PRESSURE")[0]
    assert pr.press_abs == pytest.approx((101325 + 1025 * 9.81 * 5.25) / 100)
    nogps = sent(rig, Snapshot(0.0, e, rig.vehicle), "GLOBAL_POSITION_INT")[0]   # no home
    assert (nogps.lat, nogps.lon, nogps.relative_alt) == (0, 0, -5250)


def test_servo_output_sys_status_and_current(rig):
    e = est()
    rig.feed(e)
    snap = rig.snapshot(0.0, e, commands=(1.0, -1.0, 0.0, 0.5, 2.0, -0.25))
    servo = sent(rig, snap, "SERVO_OUTPUT_RAW")[0]
    assert servo.servo1_raw == 1500                                 # disarmed: neutral
    rig.vehicle.arm(0.0)
    servo = sent(rig, snap, "SERVO_OUTPUT_RAW")[0]
    assert [getattr(servo, f"servo{k}_raw") for k in range(1, 8)] == [
        1900, 1100, 1500, 1700, 1900, 1400, 0]
    status = sent(rig, rig.snapshot(0.0, e, sensors=SensorStatus(mag=False)), "SYS_STATUS")[0]
    gyro, mag, gps = (C.MAV_SYS_STATUS_SENSOR_3D_GYRO, C.MAV_SYS_STATUS_SENSOR_3D_MAG,
                      C.MAV_SYS_STATUS_SENSOR_GPS)
    assert status.onboard_control_sensors_present & gyro
    assert status.onboard_control_sensors_enabled & gyro
    assert status.onboard_control_sensors_health & gyro
    assert status.onboard_control_sensors_present & mag
    assert not status.onboard_control_sensors_health & mag
    assert not status.onboard_control_sensors_present & gps
    assert status.onboard_control_sensors_enabled & C.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    assert status.onboard_control_sensors_health & C.MAV_SYS_STATUS_PREARM_CHECK
    assert status.voltage_battery == 65535 and status.battery_remaining == -1
    cur = {m.name: m.value for m in sent(rig, snap, "NAMED_VALUE_FLOAT")}
    assert cur["CUR_SPD"] == pytest.approx(1.0) and cur["CUR_DIR"] == pytest.approx(90.0)


def test_not_ready_without_estimate_and_nan_safe(rig):
    snap = rig.snapshot(0.0, None)
    status = sent(rig, snap, "SYS_STATUS")[0]
    assert not status.onboard_control_sensors_health & C.MAV_SYS_STATUS_PREARM_CHECK
    assert rig.telemetry.build(C.MAVLINK_MSG_ID_ATTITUDE, snap) is None
    bad = est(depth=math.nan, psi=math.nan, nu=(math.nan,) * 4)
    out = rig.telemetry.due(0.0, rig.snapshot(0.0, bad, commands=(math.nan,)))
    for m in out:                                  # every message still packs and parses
        roundtrip(m, rig.ap, rig.gcs)
    assert len(out) >= 10


def test_statustext_chunks():
    mav = mavlink.MAVLink(None, 1, 1)
    gcs = mavlink.MAVLink(None, 255, 190)
    one = statustext(mav, "Arm: Waiting for state estimate", C.MAV_SEVERITY_CRITICAL)
    assert len(one) == 1 and roundtrip(one[0], mav, gcs).id == 0
    text = "x" * 100
    parts = [roundtrip(m, mav, gcs) for m in statustext(mav, text, chunk_id=7)]
    assert [(p.id, p.chunk_seq) for p in parts] == [(7, 0), (7, 1), (7, 2)]
    assert "".join(p.text for p in parts) == text


def test_gcs_heartbeat_monitor():
    gcs = mavlink.MAVLink(None, 245, 190)                       # MAVSDK's default system id
    ap = mavlink.MAVLink(None, 1, 1)
    mon = GcsHeartbeatMonitor()
    assert mon.age(3.0) is None
    hb = roundtrip(gcs.heartbeat_encode(C.MAV_TYPE_GCS, C.MAV_AUTOPILOT_INVALID, 0, 0, 0), gcs, ap)
    mon.handle(hb, 1.0)
    assert mon.age(3.5) == pytest.approx(2.5)
    other = roundtrip(gcs.heartbeat_encode(C.MAV_TYPE_SUBMARINE, 3, 0, 0, 0), gcs, ap)
    mon.handle(other, 3.0)
    assert mon.age(3.5) == pytest.approx(2.5)                   # a vehicle is no GCS
    assert GcsHeartbeatMonitor(gcs_sysid=255).handle(hb, 1.0) == []


def test_clock_restart_keeps_the_heartbeat(rig):
    e = est()
    rig.feed(e)
    for k in range(200):
        rig.telemetry.due(k * 0.5, rig.snapshot(k * 0.5, e))
    out = rig.telemetry.due(0.0, rig.snapshot(0.0, e))       # a new SITL run: time from 0
    assert "HEARTBEAT" in [m.get_type() for m in out]
