"""Mission items on the wire: MISSION_ITEM_INT / MISSION_ITEM (legacy) decoded and checked into
the ``MissionItem`` the vehicle core holds (autopilot/core/mission_items.py). The protocol that
moves them is autopilot/mavlink/mission.py.

Validation (each refusal ends the upload with the MAV_MISSION_RESULT named):
- command not in `supported_commands` -> MAV_MISSION_UNSUPPORTED. Default: NAV_WAYPOINT 16,
  NAV_LOITER_UNLIM 17, NAV_LOITER_TIME 19, NAV_RETURN_TO_LAUNCH 20, NAV_LAND 21 (= surface,
  ArduSub), CONDITION_DELAY 112, CONDITION_YAW 115, DO_CHANGE_SPEED 178. DO_SET_HOME (179) is
  left out: home is the surface origin of the NED frame (DESIGN 2) and moving it mid-mission
  would move every target; a runtime that handles it can pass it in.
- frame -> MAV_MISSION_UNSUPPORTED_FRAME unless MAV_FRAME_GLOBAL(_INT) (altitude above mean
  sea level) or MAV_FRAME_GLOBAL_RELATIVE_ALT(_INT) (altitude relative to home, which is the
  surface: z <= 0 below it), plus MAV_FRAME_MISSION for the commands without a position. Local,
  body and terrain frames are refused (the spec: ArduPilot and PX4 take only global frames in
  missions). Non-INT global frames are stored as their INT twins (x, y in degE7 either way:
  QGC sends MISSION_ITEM_INT with frame 3 and degE7 values), so downloads use INT frames.
- param1..4: inf always invalid; NaN invalid except param4 of 16, 17, 19, 21 where MAV_CMD
  defines NaN as "use the current yaw / default" (ArduPilot's nan_mask for 16 and 21; common.xml
  for 17 and 19; QGC sends NaN yaw by default). Ranges from common.xml's minValue/maxValue:
  hold time, acceptance radius, loiter and delay times >= 0; CONDITION_YAW angle 0..360,
  rate >= 0, direction -1/0/1, relative 0/1; DO_CHANGE_SPEED type 0..3, speed and throttle
  >= -2. -> MAV_MISSION_INVALID_PARAMn.
- Reserved params (common.xml "Empty" / "Reserved"): CONDITION_DELAY 2-4, DO_CHANGE_SPEED 4,
  NAV_RETURN_TO_LAUNCH 1-4, NAV_LOITER_UNLIM 1-2, NAV_LAND 3: whatever comes (MAVSDK and QGC
  send 0 or NaN there) is accepted and stored as 0, so a download gives back a stable value.
- x, y, z are checked only for the commands that carry a location (ArduPilot's
  AP_Mission::mavlink_int_to_mission_cmd reads them only for those, `stored_in_location`):
  for the others (CONDITION_DELAY, CONDITION_YAW, DO_CHANGE_SPEED, NAV_RETURN_TO_LAUNCH) they
  are unused, anything is accepted (MAVSDK's DO_CHANGE_SPEED has z = NaN) and stored as 0.
- x, y: legacy float NaN/inf -> INVALID_PARAM5_X / INVALID_PARAM6_Y; for a position,
  |lat| <= 90 deg and |lon| <= 180 deg, else the same codes.
- z (a location's): NaN/inf -> INVALID_PARAM7. For a position (not NAV_LAND, whose target is the surface
  whatever z says): above the surface (z > 0 relative, z > home altitude absolute) or deeper
  than `max_depth_m` -> MAV_MISSION_INVALID_PARAM7.
- MISSION_COUNT > `max_items` (item 0 included) -> MAV_MISSION_NO_SPACE.
"""
from __future__ import annotations

import math

from autopilot.core.mission_items import (
    CMD_DO_SET_HOME, CMD_NAV_LAND, CMD_NAV_LOITER_TIME, CMD_NAV_LOITER_UNLIM,
    CMD_NAV_WAYPOINT, DEG_E7, FRAME_GLOBAL_INT, FRAME_GLOBAL_RELATIVE_ALT_INT, FRAME_MISSION,
    POSITION_FRAMES, POSITIONAL_COMMANDS, MissionItem)
from autopilot.model import finite
from autopilot.protocol.mavlink_dialect import mavlink

# --- MAVLink numbers used here -------------------------------------------------------------
FRAME_GLOBAL = mavlink.MAV_FRAME_GLOBAL                            # 0
FRAME_GLOBAL_RELATIVE_ALT = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT  # 3
FRAME_GLOBAL_TERRAIN_ALT = mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT    # 10
FRAME_GLOBAL_TERRAIN_ALT_INT = mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT  # 11

MISSION_TYPE_ALL = mavlink.MAV_MISSION_TYPE_ALL          # 255

ACCEPTED = mavlink.MAV_MISSION_ACCEPTED
ERROR = mavlink.MAV_MISSION_ERROR
UNSUPPORTED_FRAME = mavlink.MAV_MISSION_UNSUPPORTED_FRAME
UNSUPPORTED = mavlink.MAV_MISSION_UNSUPPORTED
NO_SPACE = mavlink.MAV_MISSION_NO_SPACE
INVALID_PARAM = {1: mavlink.MAV_MISSION_INVALID_PARAM1, 2: mavlink.MAV_MISSION_INVALID_PARAM2,
                 3: mavlink.MAV_MISSION_INVALID_PARAM3, 4: mavlink.MAV_MISSION_INVALID_PARAM4,
                 5: mavlink.MAV_MISSION_INVALID_PARAM5_X, 6: mavlink.MAV_MISSION_INVALID_PARAM6_Y,
                 7: mavlink.MAV_MISSION_INVALID_PARAM7}
INVALID_SEQUENCE = mavlink.MAV_MISSION_INVALID_SEQUENCE
DENIED = mavlink.MAV_MISSION_DENIED
CANCELLED = mavlink.MAV_MISSION_OPERATION_CANCELLED

CMD_NAV_RETURN_TO_LAUNCH = mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH  # 20
CMD_CONDITION_DELAY = mavlink.MAV_CMD_CONDITION_DELAY          # 112
CMD_CONDITION_YAW = mavlink.MAV_CMD_CONDITION_YAW              # 115
CMD_DO_CHANGE_SPEED = mavlink.MAV_CMD_DO_CHANGE_SPEED          # 178

DEFAULT_COMMANDS = frozenset({CMD_NAV_WAYPOINT, CMD_NAV_LOITER_UNLIM, CMD_NAV_LOITER_TIME,
                              CMD_NAV_RETURN_TO_LAUNCH, CMD_NAV_LAND, CMD_CONDITION_DELAY,
                              CMD_CONDITION_YAW, CMD_DO_CHANGE_SPEED})

UINT16_MAX = 65535
LAT_MAX_E7 = 900_000_000
LON_MAX_E7 = 1_800_000_000
INT32_LIMIT = 2 ** 31

# Frames whose x, y are latitude and longitude (degE7 inside the store), and their INT twins.
GLOBAL_FRAMES = frozenset({FRAME_GLOBAL, FRAME_GLOBAL_RELATIVE_ALT, FRAME_GLOBAL_INT,
                           FRAME_GLOBAL_RELATIVE_ALT_INT, FRAME_GLOBAL_TERRAIN_ALT,
                           FRAME_GLOBAL_TERRAIN_ALT_INT})
TO_INT_FRAME = {FRAME_GLOBAL: FRAME_GLOBAL_INT,
                FRAME_GLOBAL_RELATIVE_ALT: FRAME_GLOBAL_RELATIVE_ALT_INT,
                FRAME_GLOBAL_TERRAIN_ALT: FRAME_GLOBAL_TERRAIN_ALT_INT}
TO_LEGACY_FRAME = {v: k for k, v in TO_INT_FRAME.items()}
NO_POSITION_FRAMES = POSITION_FRAMES | {FRAME_MISSION}        # MAVProxy writes 0/3 for DO items

# Which param (1-based) may be NaN by the command's MAV_CMD definition.
NAN_ALLOWED = {CMD_NAV_WAYPOINT: {4}, CMD_NAV_LOITER_UNLIM: {4}, CMD_NAV_LOITER_TIME: {4},
               CMD_NAV_LAND: {4}}


def _at_least(lo):
    return lambda v: v >= lo


def _between(lo, hi):
    return lambda v: lo <= v <= hi


def _one_of(*values):
    return lambda v: v in values


# Params (1-based) common.xml leaves empty / reserved: accepted whatever they hold, stored as 0.
RESERVED_PARAMS = {CMD_CONDITION_DELAY: {2, 3, 4}, CMD_DO_CHANGE_SPEED: {4},
                   CMD_NAV_RETURN_TO_LAUNCH: {1, 2, 3, 4}, CMD_NAV_LOITER_UNLIM: {1, 2},
                   CMD_NAV_LAND: {3}}


# Parameter ranges from common.xml (minValue / maxValue / enum); NaN, where allowed, skips them.
PARAM_RANGES = {
    CMD_NAV_WAYPOINT: {1: _at_least(0.0), 2: _at_least(0.0)},
    CMD_NAV_LOITER_TIME: {1: _at_least(0.0)},
    CMD_CONDITION_DELAY: {1: _at_least(0.0)},
    CMD_CONDITION_YAW: {1: _between(0.0, 360.0), 2: _at_least(0.0), 3: _one_of(-1.0, 0.0, 1.0),
                        4: _one_of(0.0, 1.0)},
    CMD_DO_CHANGE_SPEED: {1: _one_of(0.0, 1.0, 2.0, 3.0), 2: _at_least(-2.0), 3: _at_least(-2.0)},
    CMD_DO_SET_HOME: {1: _one_of(0.0, 1.0)},
}


class Refused(Exception):
    """An item the vehicle will not hold: `result` is the MAV_MISSION_RESULT for the ACK."""

    def __init__(self, result: int, reason: str):
        super().__init__(reason)
        self.result = result
        self.reason = reason


def _check_params(command: int, params) -> tuple[float, ...]:
    """The params as held (reserved ones 0); raises Refused."""
    nan_ok = NAN_ALLOWED.get(command, ())
    reserved = RESERVED_PARAMS.get(command, ())
    ranges = PARAM_RANGES.get(command, {})
    for i, v in enumerate(params, start=1):
        if i in reserved:
            continue
        if isinstance(v, float) and math.isnan(v):
            if i in nan_ok:
                continue
            raise Refused(INVALID_PARAM[i], f"param{i} is NaN")
        if not finite(v):
            raise Refused(INVALID_PARAM[i], f"param{i} is {v}")
        check = ranges.get(i)
        if check is not None and not check(v):
            raise Refused(INVALID_PARAM[i], f"param{i} {v:g} out of range")
    return tuple(0.0 if i in reserved else float(v) for i, v in enumerate(params, start=1))


def _coordinate(value, legacy: bool, global_frame: bool, index: int) -> int:
    """x or y of an incoming item as the int the store holds (degE7 for global frames)."""
    if legacy:
        if not finite(value):
            raise Refused(INVALID_PARAM[index], f"param{index} is {value}")
        scaled = value * DEG_E7 if global_frame else value
        if abs(scaled) >= INT32_LIMIT:
            raise Refused(INVALID_PARAM[index], f"param{index} {value:g} out of range")
        return int(round(scaled))
    return int(value)


def build_item(msg, legacy: bool, *, supported_commands=DEFAULT_COMMANDS,
               max_depth_m: float = 100.0, surface_alt_m: float = 0.0) -> MissionItem:
    """Validate a MISSION_ITEM(_INT) into a MissionItem; raises Refused. Item 0 (home) is taken
    whatever it says (values that cannot be held become 0)."""
    seq, command, frame = int(msg.seq), int(msg.command), int(msg.frame)
    mission_type = int(getattr(msg, "mission_type", 0))
    params = (msg.param1, msg.param2, msg.param3, msg.param4)
    global_frame = frame in GLOBAL_FRAMES
    if seq == 0:
        def safe(v, i):
            try:
                return _coordinate(v, legacy, global_frame, i)
            except Refused:
                return 0
        return MissionItem(seq, TO_INT_FRAME.get(frame, frame), command, int(msg.current),
                           int(msg.autocontinue), *(float(p) for p in params),
                           safe(msg.x, 5), safe(msg.y, 6), float(msg.z), mission_type)

    if command not in supported_commands:
        raise Refused(UNSUPPORTED, f"command {command} not supported")
    canonical = TO_INT_FRAME.get(frame, frame)
    positional = command in POSITIONAL_COMMANDS
    if canonical not in (POSITION_FRAMES if positional else NO_POSITION_FRAMES):
        raise Refused(UNSUPPORTED_FRAME, f"frame {frame} not supported")
    held = _check_params(command, params)
    if not positional:                    # x, y, z unused: stored as 0 (ArduPilot)
        return MissionItem(seq, canonical, command, int(msg.current), int(msg.autocontinue),
                           *held, 0, 0, 0.0, mission_type)
    x = _coordinate(msg.x, legacy, global_frame, 5)
    y = _coordinate(msg.y, legacy, global_frame, 6)
    z = msg.z
    if not finite(z):
        raise Refused(INVALID_PARAM[7], f"param7 is {z}")
    item = MissionItem(seq, canonical, command, int(msg.current), int(msg.autocontinue),
                       *held, x, y, float(z), mission_type)
    if abs(x) > LAT_MAX_E7:
        raise Refused(INVALID_PARAM[5], f"latitude {x / DEG_E7:g} out of range")
    if abs(y) > LON_MAX_E7:
        raise Refused(INVALID_PARAM[6], f"longitude {y / DEG_E7:g} out of range")
    if command != CMD_NAV_LAND:       # the surface, whatever z says
        depth = item.depth_m(surface_alt_m)
        if depth < 0.0:
            raise Refused(INVALID_PARAM[7], f"{-depth:g} m above the surface")
        if depth > max_depth_m:
            raise Refused(INVALID_PARAM[7], f"depth {depth:g} m > {max_depth_m:g} m")
    return item
