"""ArduSub's command set in a full ``rov-sitl`` run, sent as a ground station sends it, as
COMMAND_LONG and as COMMAND_INT: DO_REPOSITION (ALT_HOLD -> GUIDED with the change-mode flag),
SET_POSITION_TARGET_GLOBAL_INT with only latitude, longitude and altitude, CONDITION_YAW absolute
and relative at the given rate, NAV_LOITER_UNLIM (POSHOLD), NAV_LAND (SURFACE), MISSION_START
(AUTO from MANUAL), DO_CHANGE_SPEED mid-mission (the ground speed follows),
NAV_RETURN_TO_LAUNCH (SURFACE: ArduSub has no RTL). The outcomes on the vehicle's clock: the
position within 1 m of the target, the depth within 0.3 m, the heading within 2 deg, the ground
speed within 0.2 m/s."""
from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot.geodesy import HomeFrame
from autopilot.settings import settings_from_scenario
from sub_gcs import (ALT_HOLD, AUTO, GUIDED, MANUAL, POSHOLD, SURFACE, C, SubGcs, wrap_deg)

SPEEDUP = 4
SETTINGS = settings_from_scenario("default")
HOME = HomeFrame(SETTINGS.home_lat_deg, SETTINGS.home_lon_deg)
ACCEPTED = C.MAV_RESULT_ACCEPTED


def _latlon(north: float, east: float, as_float32: bool):
    lat, lon, _ = HOME.to_geodetic(north, east)
    if as_float32:                       # COMMAND_LONG's params are float32 degrees
        return float(np.float32(lat)), float(np.float32(lon))
    return int(round(lat * 1e7)) * 1e-7, int(round(lon * 1e7)) * 1e-7


def _target_ned(lat: float, lon: float):
    north, east, _ = HOME.to_ned(lat, lon)
    return north, east


def _held(samples, north, east, depth):
    pos = max(math.hypot(s.north - north, s.east - east) for s in samples)
    dep = max(abs(s.depth - depth) for s in samples)
    return pos, dep


@pytest.fixture
def gcs():
    g = SubGcs(SPEEDUP)
    yield g
    g.close()


@pytest.mark.parametrize("use_int", [False, True], ids=["long", "int"])
def test_guided_reposition_target_yaw_loiter_land(gcs, use_int):
    cmd = lambda *a: gcs.command(*a, use_int=use_int)          # noqa: E731
    gcs.connect_and_arm(ALT_HOLD)
    # DO_REPOSITION outside GUIDED: DENIED without the change-mode flag, GUIDED with it
    lat, lon = _latlon(3.0, 0.0, not use_int)
    p56 = (lat * 1e7, lon * 1e7) if use_int else (lat, lon)
    assert cmd(C.MAV_CMD_DO_REPOSITION, -1, 0, 0, math.nan, *p56, -1.5) == C.MAV_RESULT_DENIED
    assert cmd(C.MAV_CMD_DO_REPOSITION, -1, 1, 0, math.nan, *p56, -1.5) == ACCEPTED
    n, e = _target_ned(lat, lon)
    gcs.reach(n, e, 1.5)
    assert gcs.mode == GUIDED
    pos, dep = _held(gcs.run_for(5.0), n, e, 1.5)
    assert pos < 1.0 and dep < 0.3, (pos, dep)
    print(f"\nreposition: position error {pos:.2f} m, depth error {dep:.3f} m")

    # SET_POSITION_TARGET_GLOBAL_INT: latitude, longitude, altitude only
    lat, lon = _latlon(3.0, 3.0, False)
    mask = 0xDF8                         # ignore velocity, acceleration, yaw, yaw rate
    gcs.conn.mav.set_position_target_global_int_send(
        0, 1, 1, C.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mask, int(round(lat * 1e7)),
        int(round(lon * 1e7)), -2.0, 0, 0, 0, 0, 0, 0, 0, 0)
    n, e = _target_ned(lat, lon)
    gcs.reach(n, e, 2.0)
    held = gcs.run_for(5.0)
    pos, dep = _held(held, n, e, 2.0)
    assert pos < 1.0 and dep < 0.3, (pos, dep, (n, e), held[-1])
    print(f"global target: position error {pos:.2f} m, depth error {dep:.3f} m")

    # CONDITION_YAW absolute at 20 deg/s, then relative -60 (counter-clockwise) at 10 deg/s
    start = gcs.samples[-1].yaw_deg
    goal = (start + 90.0) % 360.0
    assert cmd(C.MAV_CMD_CONDITION_YAW, goal, 20.0, 0, 0) == ACCEPTED
    turn = gcs.run_for(4.5)
    rate = _rate(turn)
    gcs.run_for(3.0)
    yaw_err = max(abs(wrap_deg(s.yaw_deg - goal)) for s in gcs.run_for(5.0))
    assert abs(rate - 20.0) < 4.0 and yaw_err < 2.0, (rate, yaw_err)
    print(f"condition yaw absolute: rate {rate:.1f} deg/s (20), heading error {yaw_err:.2f} deg")
    assert cmd(C.MAV_CMD_CONDITION_YAW, 60.0, 10.0, -1, 1) == ACCEPTED
    goal2 = (goal - 60.0) % 360.0
    turn = gcs.run_for(5.0)
    rate = _rate(turn)
    gcs.run_for(3.0)
    yaw_err = max(abs(wrap_deg(s.yaw_deg - goal2)) for s in gcs.run_for(5.0))
    assert abs(rate + 10.0) < 2.5 and yaw_err < 2.0, (rate, yaw_err)
    print(f"condition yaw relative: rate {rate:.1f} deg/s (-10), heading error {yaw_err:.2f} deg")
    assert all(abs(math.hypot(s.north - n, s.east - e)) < 1.0 for s in turn)   # turned in place

    # NAV_LOITER_UNLIM: POSHOLD where it is
    here = gcs.samples[-1]
    assert cmd(C.MAV_CMD_NAV_LOITER_UNLIM) == ACCEPTED
    gcs.until("POSHOLD", lambda: gcs.mode == POSHOLD)      # HEARTBEAT at 1 Hz
    held = gcs.run_for(5.0)
    assert all(s.mode == POSHOLD for s in held)
    pos, dep = _held(held, here.north, here.east, here.depth)
    assert pos < 1.0 and dep < 0.3, (pos, dep)
    print(f"loiter unlim: position error {pos:.2f} m, depth error {dep:.3f} m")

    # NAV_LAND: SURFACE
    assert cmd(C.MAV_CMD_NAV_LAND, 0, 0, 0, math.nan, 0, 0, 0) == ACCEPTED
    gcs.until("SURFACE", lambda: gcs.mode == SURFACE)
    up = gcs.run_for(8.0)
    assert all(s.mode == SURFACE for s in up) and up[-1].depth < 0.3, up[-1]
    print(f"land: SURFACE, depth {up[0].depth:.2f} -> {up[-1].depth:.2f} m")


def _rate(samples) -> float:
    """The heading rate (deg/s) over the middle half of ``samples``."""
    k = len(samples) // 4
    a, b = samples[k], samples[-k - 1]
    return wrap_deg(b.yaw_deg - a.yaw_deg) / (b.t - a.t)


@pytest.mark.parametrize("use_int", [False, True], ids=["long", "int"])
def test_mission_start_change_speed_rtl(gcs, use_int):
    cmd = lambda *a: gcs.command(*a, use_int=use_int)          # noqa: E731
    lat, lon, _ = HOME.to_geodetic(0.0, 0.0)
    lat2, lon2, _ = HOME.to_geodetic(30.0, 0.0)
    wp = C.MAV_CMD_NAV_WAYPOINT
    gcs.until("HEARTBEAT", lambda: gcs.mode is not None and gcs.samples, 60.0)
    gcs.upload([(int(lat * 1e7), int(lon * 1e7), 0.0, wp, (0, 0, 0, 0)),
                (int(lat2 * 1e7), int(lon2 * 1e7), -2.0, wp, (0, 0, 0, math.nan))])
    gcs.connect_and_arm(MANUAL)
    assert cmd(C.MAV_CMD_MISSION_START, 0, 0) == ACCEPTED
    gcs.until("AUTO", lambda: gcs.mode == AUTO)
    gcs.run_for(9.0)
    before = gcs.run_for(3.0)
    v0 = np.mean([s.groundspeed for s in before])
    assert abs(v0 - 0.5) < 0.2, v0                    # WPNAV_SPEED 50 cm/s
    assert cmd(C.MAV_CMD_DO_CHANGE_SPEED, 1, 0.9, -1) == ACCEPTED
    gcs.run_for(4.0)
    after = gcs.run_for(5.0)
    err = max(abs(s.groundspeed - 0.9) for s in after)
    assert err < 0.2 and all(s.mode == AUTO for s in after), err
    print(f"\nchange speed: {v0:.2f} -> 0.9 m/s, max ground-speed error {err:.3f} m/s")
    assert cmd(C.MAV_CMD_NAV_RETURN_TO_LAUNCH) == ACCEPTED
    gcs.until("SURFACE", lambda: gcs.mode == SURFACE)
