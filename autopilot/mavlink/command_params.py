"""Every handled command's parameters checked against common.xml before anything acts on them
(autopilot/mavlink/commands.py calls ``valid`` first; a failure is MAV_RESULT_DENIED, which
common.xml defines as "Command is invalid (is supported but has invalid parameters)", the
answer ArduPilot gives to parameters it cannot use, e.g. a location that is not finite).

Three kinds of parameter, per common.xml's text for each:

- ``V`` (a value): must be finite. The handler then checks its range or allowed values.
- ``N`` (a value, or NaN meaning "unchanged" / "use the default" where common.xml says so, or a
  value this vehicle ignores): finite or NaN.
- ``E`` (Empty / Reserved: common.xml asks senders for 0 or NaN, receivers ignore it): finite
  or NaN as well; ArduPilot and PX4 ignore them, and MAVSDK sends NaN, QGroundControl 0.

No common.xml parameter gives +-inf a meaning, so inf in any parameter is refused, whatever its
kind: a NAV_LAND with inf parameters is DENIED and leaves an AUTO mission alone. COMMAND_INT's
x and y are integers (always finite); its z is param 7.

The table, command by command (common.xml's parameter names):

- COMPONENT_ARM_DISARM (400): 1 arm V (0 or 1), 2 force V (0 or 21196), 3-7 E.
- DO_SET_MODE (176): 1 mode V (base mode flags), 2 custom mode V, 3 custom sub-mode N
  (ArduSub ignores it), 4-7 E.
- MISSION_START (300): 1 first item V, 2 last item V (both 0 here), 3-7 E.
- REQUEST_MESSAGE (512): 1 message id V, 2-6 request parameters N (p2 the message id of a
  MESSAGE_INTERVAL request), 7 response target N (0 default, 1 requester, 2 broadcast: every
  answer here is broadcast).
- SET_MESSAGE_INTERVAL (511): 1 message id V, 2 interval V (-1 off, 0 default, > 0 us),
  3-6 E, 7 response target N.
- GET_MESSAGE_INTERVAL (510): 1 message id V, 2-7 E.
- REQUEST_AUTOPILOT_CAPABILITIES (520): 1 version V (1 to ask), 2-7 E.
- DO_SET_HOME (179): 1 use current V (0 or 1), 2 roll N, 3 pitch N, 4 yaw N (NaN: the default
  heading), 5 latitude N, 6 longitude N, 7 altitude N (the handler requires finite 5 and 6 when
  param 1 is 0; with 1 they are ignored; the altitude is ignored: home lies on the surface).
- DO_CHANGE_SPEED (178): 1 speed type V, 2 speed V (-1 no change, -2 default), 3 throttle N
  (-1 / -2 likewise; ignored here), 4 E.
- DO_SET_MISSION_CURRENT (224): 1 sequence V (-1: keep), 2 reset mission V (0 or 1), 3-7 E.
- NAV_RETURN_TO_LAUNCH (20): 1-7 E.
- DO_MOTOR_TEST (209): 1 instance V, 2 throttle type V, 3 throttle V, 4 timeout N, 5 motor
  count N (ArduSub ignores both), 6 test order V, 7 E.
- NAV_LAND (21): 1 abort altitude N, 2 land mode N (PRECISION_LAND_MODE; ignored), 3 E, 4 yaw N
  (NaN: the current heading), 5 latitude N, 6 longitude N, 7 altitude N (ArduSub surfaces where
  it is: the location is ignored).
- NAV_LOITER_UNLIM (17): 1-2 E, 3 radius N, 4 yaw N, 5 latitude N, 6 longitude N, 7 altitude N
  (ArduSub holds where it is: POSHOLD).
- CONDITION_YAW (115): 1 angle V, 2 rate V, 3 direction V, 4 relative V, 5-7 E.
- DO_REPOSITION (192): 1 speed N (-1 default; ignored), 2 flags V, 3 radius N, 4 yaw N (NaN:
  unchanged; ArduSub ignores it), 5 latitude N, 6 longitude N (the handler requires valid
  ones), 7 altitude N (NaN: the current depth).
"""
from __future__ import annotations

import math

from autopilot.protocol.mavlink_dialect import mavlink

V, N, E = "V", "N", "E"

SPECS: dict[int, str] = {            # the kinds of params 1..7
    mavlink.MAV_CMD_COMPONENT_ARM_DISARM: "VVEEEEE",
    mavlink.MAV_CMD_DO_SET_MODE: "VVNEEEE",
    mavlink.MAV_CMD_MISSION_START: "VVEEEEE",
    mavlink.MAV_CMD_REQUEST_MESSAGE: "VNNNNNN",
    mavlink.MAV_CMD_SET_MESSAGE_INTERVAL: "VVEEEEN",
    mavlink.MAV_CMD_GET_MESSAGE_INTERVAL: "VEEEEEE",
    mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: "VEEEEEE",
    mavlink.MAV_CMD_DO_SET_HOME: "VNNNNNN",
    mavlink.MAV_CMD_DO_CHANGE_SPEED: "VVNEEEE",
    mavlink.MAV_CMD_DO_SET_MISSION_CURRENT: "VVEEEEE",
    mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH: "EEEEEEE",
    mavlink.MAV_CMD_DO_MOTOR_TEST: "VVVNNVE",
    mavlink.MAV_CMD_NAV_LAND: "NNENNNN",
    mavlink.MAV_CMD_NAV_LOITER_UNLIM: "EENNNNN",
    mavlink.MAV_CMD_CONDITION_YAW: "VVVVEEE",
    mavlink.MAV_CMD_DO_REPOSITION: "NVNNNNN",
}


def _ok(kind: str, value) -> bool:
    try:
        v = float(value)
    except (TypeError, ValueError):
        return False
    if math.isinf(v):
        return False
    return not math.isnan(v) or kind != V


def valid(command: int, params) -> bool:
    """Are ``params`` (param 1..7, in order) acceptable for ``command`` by common.xml? A command
    not in the table is not judged here (it is UNSUPPORTED)."""
    spec = SPECS.get(command)
    if spec is None:
        return True
    return len(params) == 7 and all(_ok(k, p) for k, p in zip(spec, params))
