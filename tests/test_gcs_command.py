"""One GCS in command (SYSID_MYGCS / SYSID_ENFORCE), commands validated by common.xml, and the
mission transfer bound to its sender: a real vehicle core behind its surface, real MAVLink 2
frames from pymavlink packers (tests/gcs_rig.py)."""
from __future__ import annotations

import math
import random

import pytest

from autopilot.mavlink.command_params import SPECS, valid
from autopilot.mavlink.commands import CommandProtocol
from autopilot.mavlink.gcs_filter import GcsFilter
from autopilot.core.vehicle import Vehicle
from autopilot.messages import Mode
from autopilot.protocol.mavlink_dialect import mavlink as C
from gcs_rig import Rig, Station, mission_items

INF, NAN = math.inf, math.nan
CUSTOM = C.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
TRIES = 1000


def acks(out):
    return [(m.command, m.result) for m in out if m.get_type() == "COMMAND_ACK"]


def stranger_attempts(rig: Rig, s: Station, rng: random.Random) -> list:
    """Every way a ground station changes the vehicle, once, with random values."""
    mav = s.mav
    name = rng.choice([b"FS_GCS_ENABLE", b"MOT_6_DIRECTION", b"SYSID_ENFORCE", b"SYSID_MYGCS",
                       b"WPNAV_SPEED"])
    mode = rng.choice([Mode.MANUAL, Mode.SURFACE, Mode.POSHOLD, Mode.GUIDED, Mode.STABILIZE])
    return [
        mav.command_long_encode(1, 1, C.MAV_CMD_COMPONENT_ARM_DISARM, 0,
                                rng.choice([0.0, 1.0]), rng.choice([0.0, 21196.0]), 0, 0, 0, 0, 0),
        mav.command_long_encode(1, 1, C.MAV_CMD_DO_SET_MODE, 0, CUSTOM, mode, 0, 0, 0, 0, 0),
        mav.command_int_encode(1, 0, 0, C.MAV_CMD_NAV_LAND, 0, 0, 0, 0, 0, 0, 0, 0, 0),
        mav.command_long_encode(0, 0, C.MAV_CMD_NAV_RETURN_TO_LAUNCH, 0, 0, 0, 0, 0, 0, 0, 0),
        mav.command_long_encode(1, 1, C.MAV_CMD_DO_CHANGE_SPEED, 0, 1, rng.uniform(0.1, 2), -1,
                                0, 0, 0, 0),
        mav.command_long_encode(1, 1, C.MAV_CMD_DO_SET_HOME, 0, 1, 0, 0, 0, 0, 0, 0),
        mav.command_long_encode(1, 1, C.MAV_CMD_MISSION_START, 0, 0, 0, 0, 0, 0, 0, 0),
        mav.command_long_encode(1, 1, C.MAV_CMD_SET_MESSAGE_INTERVAL, 0, 30, -1, 0, 0, 0, 0, 0),
        mav.set_mode_encode(1, CUSTOM, mode),
        mav.param_set_encode(1, 1, name, rng.choice([0.0, -1.0, 1.0, 3.0, 77.0]),
                             C.MAV_PARAM_TYPE_INT32),
        mav.mission_count_encode(1, 1, rng.randint(0, 3), 0),
        mav.mission_item_int_encode(1, 1, 0, 0, 16, 0, 1, 0, 0, 0, 0, 0, 0, 0, 0),
        mav.mission_clear_all_encode(1, 1, 0),
        mav.mission_set_current_encode(1, 1, rng.randint(0, 4)),
        mav.manual_control_encode(1, 1000, -1000, 1000, 500, 0),
        mav.set_position_target_local_ned_encode(0, 1, 1, 1, 0, 50.0, 50.0, 10.0, 0, 0, 0, 0,
                                                 0, 0, 0, 0),
        mav.request_data_stream_encode(1, 1, 0, 0, 0),
        mav.heartbeat_encode(C.MAV_TYPE_GCS, C.MAV_AUTOPILOT_INVALID, 0, 0, 0),
    ]


# ------------------------------------------------------------------------ SYSID_ENFORCE = 1
@pytest.fixture
def flying():
    rig = Rig(enforce=1)
    rig.fly_auto(mission_items(rig.core.home))
    return rig


def test_nothing_from_another_sysid_changes_the_vehicle(flying):
    rig, rng = flying, random.Random(5)
    before = rig.state()
    for k in range(TRIES):
        s = Station(rng.choice([1, 2, 77, 245, 254]), rng.randint(0, 255),
                    ("127.0.0.1", 20000 + k % 50))
        for msg in stranger_attempts(rig, s, rng):
            rig.send(s, msg)
        if k % 50 == 0:
            rig.step()
    rig.step(n=20)
    assert rig.state() == before
    assert rig.surface.pilot.x == 0.0 and rig.surface.pilot.z == 0.0    # no stranger's sticks
    assert rig.surface.heartbeats.last_s is None             # no stranger fed the failsafe
    refused = rig.surface.gate.refused
    assert refused["COMMAND_LONG"] >= 7 * TRIES and refused["PARAM_SET"] == TRIES
    assert rig.surface.telemetry.interval_s(30) is not None  # ATTITUDE still streams


def test_refusals_are_answered_as_the_protocol_refuses(flying):
    rig, s = flying, Station(77)
    assert acks(rig.command(s, C.MAV_CMD_COMPONENT_ARM_DISARM, 0)) == [
        (C.MAV_CMD_COMPONENT_ARM_DISARM, C.MAV_RESULT_DENIED)]
    assert acks(rig.send(s, s.mav.set_mode_encode(1, CUSTOM, Mode.MANUAL))) == [
        (C.MAVLINK_MSG_ID_SET_MODE, C.MAV_RESULT_DENIED)]
    pv = rig.send(s, s.mav.param_set_encode(1, 1, b"FS_GCS_ENABLE", 0, C.MAV_PARAM_TYPE_INT32))
    assert [(m.get_type(), m.param_id, m.param_value) for m in pv] == [
        ("PARAM_VALUE", "FS_GCS_ENABLE", 2.0)]
    assert rig.send(s, s.mav.param_set_encode(1, 1, b"NOPE", 0, 6)) == []
    ack = rig.send(s, s.mav.mission_count_encode(1, 1, 3, 0))
    assert [(m.get_type(), m.type, m.target_system) for m in ack] == [
        ("MISSION_ACK", C.MAV_MISSION_DENIED, 77)]
    cur = rig.send(s, s.mav.mission_set_current_encode(1, 1, 3))
    assert [(m.get_type(), m.seq) for m in cur] == [("MISSION_CURRENT", 1)]
    assert rig.command(Station(77), C.MAV_CMD_NAV_LAND, 0) and rig.core.vehicle.mode == Mode.AUTO
    other = s.mav.command_long_encode(9, 1, C.MAV_CMD_NAV_LAND, 0, 0, 0, 0, 0, 0, 0, 0)
    assert rig.send(s, other) == []                           # not for us: no answer


def test_a_read_only_gcs_still_reads(flying):
    rig, s = flying, Station(77)
    caps = rig.command(s, C.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 1)
    assert "AUTOPILOT_VERSION" in [m.get_type() for m in caps]
    assert acks(rig.command(s, C.MAV_CMD_REQUEST_MESSAGE, C.MAVLINK_MSG_ID_HOME_POSITION))[0][1] \
        != C.MAV_RESULT_DENIED                    # taken (no telemetry snapshot yet: TEMPORARILY)
    one = rig.send(s, s.mav.param_request_read_encode(1, 1, b"FS_GCS_ENABLE", -1))
    assert [m.param_id for m in one] == ["FS_GCS_ENABLE"]
    rig.send(s, s.mav.param_request_list_encode(1, 1))
    assert rig.surface.params.streaming
    count = rig.send(s, s.mav.mission_request_list_encode(1, 1, 0))
    assert [m.count for m in count] == [5]
    got = [rig.send(s, s.mav.mission_request_int_encode(1, 1, i, 0))[0] for i in range(5)]
    assert [m.seq for m in got] == list(range(5))
    rig.send(s, s.mav.mission_ack_encode(1, 1, 0, 0))


def test_my_gcs_still_commands_and_can_lift_enforcement(flying):
    rig = flying
    assert acks(rig.command(rig.gcs, C.MAV_CMD_DO_SET_MODE, CUSTOM, Mode.POSHOLD))[0][1] == 0
    assert rig.core.vehicle.mode == Mode.POSHOLD
    rig.send(rig.gcs, rig.gcs.mav.param_set_encode(1, 1, b"SYSID_ENFORCE", 0, 6))
    assert not rig.surface.gate.enforced()
    s = Station(77)
    assert acks(rig.command(s, C.MAV_CMD_DO_SET_MODE, CUSTOM, Mode.MANUAL))[0][1] == 0


def test_sysid_mygcs_moves_the_command(flying):
    rig = flying
    rig.send(rig.gcs, rig.gcs.mav.param_set_encode(1, 1, b"SYSID_MYGCS", 245, 6))
    mavsdk = Station(245, 190, ("127.0.0.1", 14540))
    assert acks(rig.command(rig.gcs, C.MAV_CMD_DO_SET_MODE, CUSTOM, Mode.MANUAL))[0][1] == \
        C.MAV_RESULT_DENIED
    assert acks(rig.command(mavsdk, C.MAV_CMD_DO_SET_MODE, CUSTOM, Mode.MANUAL))[0][1] == 0


# ------------------------------------------------------------------ always: the GCS failsafe
def test_failsafe_heartbeat_and_manual_control_only_from_my_gcs():
    rig = Rig(enforce=0)
    rig.step(n=3)
    s = Station(77)
    rig.send(s, s.mav.heartbeat_encode(C.MAV_TYPE_GCS, C.MAV_AUTOPILOT_INVALID, 0, 0, 0))
    rig.send(s, s.mav.manual_control_encode(1, 1000, 0, 500, 0, 0))
    assert rig.surface.ground_input(rig.t).gcs_age_s is None
    assert rig.surface.pilot.x == 0.0
    rig.t += 1.0
    rig.send(rig.gcs, rig.gcs.mav.manual_control_encode(1, 1000, 0, 500, 0, 0))
    assert rig.surface.ground_input(rig.t + 0.5).gcs_age_s == pytest.approx(0.5)
    assert rig.surface.pilot.x == 0.5       # full stick x JS_GAIN_DEFAULT (ArduSub)
    rig.t += 1.0      # ArduPilot: the sysid decides, not the MAV_TYPE
    rig.send(rig.gcs, rig.gcs.mav.heartbeat_encode(C.MAV_TYPE_SUBMARINE, 0, 0, 0, 0))
    assert rig.surface.ground_input(rig.t).gcs_age_s == 0.0


def test_enforcement_off_keeps_everyone_commanding():
    rig = Rig(enforce=0)
    rig.fly_auto(mission_items(rig.core.home))
    s = Station(77)
    pv = rig.send(s, s.mav.param_set_encode(1, 1, b"WPNAV_SPEED", 60.0, C.MAV_PARAM_TYPE_REAL32))
    assert pv[0].param_value == 60.0
    assert acks(rig.command(s, C.MAV_CMD_DO_SET_MODE, CUSTOM, Mode.POSHOLD))[0][1] == 0


# ------------------------------------------------------------------ filter table
@pytest.mark.parametrize("enforce", [0, 1])
def test_filter_table(enforce):
    class Params(dict):
        get = dict.__getitem__
    gate = GcsFilter(Params(SYSID_MYGCS=255, SYSID_ENFORCE=enforce))
    other, mine = Station(77).mav, Station(255).mav
    parser = C.MAVLink(None, 1, 1)

    def take(mav, msg):
        return gate.allows(parser.parse_buffer(msg.pack(mav))[0])
    reads = [lambda m: m.param_request_list_encode(1, 1),
             lambda m: m.mission_request_list_encode(1, 1, 0),
             lambda m: m.heartbeat_encode(6, 8, 0, 0, 0),
             lambda m: m.command_long_encode(1, 1, C.MAV_CMD_REQUEST_MESSAGE, 0, 148, 0, 0, 0, 0,
                                             0, 0)]
    writes = [lambda m: m.param_set_encode(1, 1, b"X", 0, 9),
              lambda m: m.mission_clear_all_encode(1, 1, 0),
              lambda m: m.request_data_stream_encode(1, 1, 0, 0, 0),
              lambda m: m.command_long_encode(1, 1, C.MAV_CMD_NAV_LAND, 0, 0, 0, 0, 0, 0, 0, 0),
              lambda m: m.set_position_target_global_int_encode(0, 1, 1, 6, 0, 0, 0, 0, 0, 0, 0,
                                                                0, 0, 0, 0, 0)]
    assert all(take(other, f(other)) for f in reads)
    assert all(take(other, f(other)) != bool(enforce) for f in writes)
    assert all(take(mine, f(mine)) for f in reads + writes)
    assert not take(other, other.manual_control_encode(1, 0, 0, 0, 0, 0))   # ArduSub: always


# ------------------------------------------------------------------ command parameters
def test_every_handled_command_has_a_spec():
    assert set(CommandProtocol(C.MAVLink(None, 1, 1), Vehicle())._handlers) == set(SPECS)


def test_spec_kinds():
    land = C.MAV_CMD_NAV_LAND
    assert valid(land, [0, 0, NAN, NAN, NAN, NAN, NAN])           # NaN: current heading etc.
    assert all(not valid(land, [INF if i == k else 0.0 for i in range(7)]) for k in range(7))
    arm = C.MAV_CMD_COMPONENT_ARM_DISARM
    assert valid(arm, [1, 0, NAN, NAN, 0, 0, 0]) and not valid(arm, [NAN, 0, 0, 0, 0, 0, 0])
    assert not valid(arm, [1, NAN, 0, 0, 0, 0, 0]) and not valid(arm, [1, 0, -INF, 0, 0, 0, 0])
    assert valid(12345, [INF] * 7)                                 # unknown: UNSUPPORTED later


@pytest.mark.parametrize("command", sorted(SPECS))
def test_inf_in_any_param_is_denied_before_anything_acts(command):
    rig = Rig(enforce=0)
    rig.fly_auto(mission_items(rig.core.home))
    before = rig.state()
    for k in range(7):
        p = [0.0] * 7
        p[k] = random.Random(k).choice([INF, -INF])
        out = rig.command(Station(77), command, *p)
        assert acks(out) == [(command, C.MAV_RESULT_DENIED)], k
    rig.step(n=5)
    assert rig.state() == before


def test_nav_land_with_inf_from_a_random_sysid_leaves_auto():
    rig, rng = Rig(enforce=0), random.Random(3)
    rig.fly_auto(mission_items(rig.core.home))
    for _ in range(TRIES):
        p = [rng.choice([INF, -INF, NAN, 0.0]) for _ in range(7)]
        p[rng.randrange(7)] = rng.choice([INF, -INF])
        rig.command(Station(rng.randint(1, 254)), C.MAV_CMD_NAV_LAND, *p)
    rig.step(n=5)
    assert rig.core.vehicle.mode == Mode.AUTO and rig.core.vehicle.armed
    assert acks(rig.command(Station(12), C.MAV_CMD_NAV_LAND, 0, 0, 0, NAN, NAN, NAN, NAN)) == [
        (C.MAV_CMD_NAV_LAND, C.MAV_RESULT_ACCEPTED)]                # NaN where the spec allows
    assert rig.core.vehicle.mode == Mode.SURFACE


def test_unknown_commands_stay_unsupported():
    rig = Rig()
    out = rig.command(Station(77), C.MAV_CMD_DO_PARACHUTE, INF, INF)
    assert acks(out) == [(C.MAV_CMD_DO_PARACHUTE, C.MAV_RESULT_UNSUPPORTED)]
    out = rig.command(Station(77), C.MAV_CMD_DO_REPOSITION, INF, INF)   # handled now: DENIED
    assert acks(out) == [(C.MAV_CMD_DO_REPOSITION, C.MAV_RESULT_DENIED)]

