"""The MAVLink command protocol (mavlink.io "Command Protocol"): COMMAND_LONG / COMMAND_INT in,
COMMAND_ACK out, plus the legacy SET_MODE message (11). Pure: ``handle(msg, now_s)`` returns
the messages to send; nothing here reads a clock or a socket.

Choices, with their sources:

- Addressing (mavlink.io "Routing"): a command is processed when target_system is ours or 0
  (broadcast) and target_component is ours or 0; anything else is ignored, without an ACK.
- Every processed command gets exactly one COMMAND_ACK addressed to its sender, ``progress`` 0
  and ``result_param2`` 0 (none of these commands is long-running, so never IN_PROGRESS).
- Parameters: every handled command's seven are checked against common.xml first
  (autopilot/mavlink/command_params.py: inf never, NaN only where the spec gives it a meaning
  or the parameter is empty); a failure is DENIED before any handler runs.
- MAV_RESULT (common.xml): UNSUPPORTED for unknown commands; DENIED for invalid parameter
  values (NaN, out of range, an unknown mode, param1 of ARM_DISARM not 0/1, ...);
  TEMPORARILY_REJECTED when waiting can fix it ("can't arm because have not got GPS lock": no
  estimate yet, no position); FAILED when the operator must change something (AUTO without a
  mission, MISSION_START while disarmed; ArduPilot answers FAILED to every refused arm).
  A refusal also sends a STATUSTEXT with the reason (ArduPilot's "Arm: ..." at CRITICAL,
  "Mode change to X failed: ..." at WARNING). Nothing raises: an exception inside a hook
  becomes FAILED (and is kept in ``last_error``).
- Retransmissions: a COMMAND_LONG with confirmation > 0 that repeats the last command from the
  same sender (same id and parameters, within ``DUPLICATE_WINDOW_S``) is not executed again:
  the answer that was sent is sent again.
- MAV_CMD_REQUEST_MESSAGE: ACK, then the message (AUTOPILOT_VERSION, HOME_POSITION, any stream
  the telemetry module builds; MESSAGE_INTERVAL with param2 the message id).
  MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES (520) is kept: MAVSDK sends it first and falls back to
  512 only on UNSUPPORTED (SystemImpl::send_autopilot_version_request).
- MAV_CMD_DO_SET_MODE and SET_MODE: only custom modes (MAV_MODE_FLAG_CUSTOM_MODE_ENABLED set,
  else DENIED), as ArduPilot's ``_set_mode_common``; the other base_mode flags are ignored
  (MAVSDK sets SAFETY_ARMED in param1 when armed: that is no request to arm). SET_MODE is
  ACKed with command = 11, as ArduPilot does.
- MISSION_START: first/last item must be 0 (ArduSub: DENIED otherwise), armed, AUTO enterable.
- NAV_LAND and NAV_RETURN_TO_LAUNCH: SURFACE (ArduSub maps NAV_LAND to SURFACE and has no RTL).
- NAV_LOITER_UNLIM: POSHOLD (ArduSub's handle_MAV_CMD_NAV_LOITER_UNLIM; the location ignored).
- CONDITION_YAW: param1 0-360, param4 0 or 1 (else DENIED, as ArduSub), param3 -1 / 0 / 1,
  param2 >= 0 deg/s; GUIDED only here (autopilot/core/ground_commands.py).
- DO_REPOSITION: outside GUIDED DENIED unless param2 has MAV_DO_REPOSITION_FLAGS_CHANGE_MODE
  (ArduSub's handle_command_int_do_reposition); a location that is not a valid latitude /
  longitude DENIED; COMMAND_INT needs a global frame. COMMAND_LONG carries degrees in params 5,
  6 (ArduPilot converts it to COMMAND_INT).
- DO_SET_HOME: param1 1 (or lat = lon = 0) uses the current position (ArduPilot); the altitude
  is ignored, home lies on the surface (DESIGN 2). COMMAND_INT needs a global frame.
- DO_CHANGE_SPEED: ground or air speed type (ArduSub treats air as ground), speed > 0,
  -1 no change, -2 back to the default (``change_speed(None)``).
- DO_SET_MISSION_CURRENT: seq >= 0 through the hook (FAILED when out of range), -1 keeps the
  item; MISSION_CURRENT is emitted in either case (common.xml).
- DO_MOTOR_TEST: ArduSub's (autopilot/core/motor_test.py): ACCEPTED or FAILED, with ArduSub's
  texts. A stream command (QGroundControl repeats it as a keep-alive), so a repeat is executed
  again, never answered from the retransmission cache.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

from autopilot.protocol.mavlink_dialect import mavlink

from autopilot.mavlink import command_params
from autopilot.mavlink import telemetry as tm
from autopilot.mavlink.gcs_link import addressed_to
from autopilot.mavlink.telemetry import statustext
from autopilot.messages import Mode
from autopilot.model import finite

MAGIC_FORCE_ARM = 21196.0
DUPLICATE_WINDOW_S = 10.0     # > QGC's and MAVSDK's full retry span

ACCEPTED = mavlink.MAV_RESULT_ACCEPTED
TEMPORARILY_REJECTED = mavlink.MAV_RESULT_TEMPORARILY_REJECTED
DENIED = mavlink.MAV_RESULT_DENIED
UNSUPPORTED = mavlink.MAV_RESULT_UNSUPPORTED
FAILED = mavlink.MAV_RESULT_FAILED
UNSUPPORTED_FRAME = getattr(mavlink, "MAV_RESULT_COMMAND_UNSUPPORTED_MAV_FRAME", DENIED)
_KIND_RESULT = {"ok": ACCEPTED, "temporary": TEMPORARILY_REJECTED, "failed": FAILED,
                "invalid": DENIED}
GLOBAL_FRAMES = frozenset((mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                           mavlink.MAV_FRAME_GLOBAL_INT, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT))
SPEED_TYPE_AIRSPEED, SPEED_TYPE_GROUNDSPEED = 0, 1
REPOSITION_CHANGE_MODE = 1            # MAV_DO_REPOSITION_FLAGS_CHANGE_MODE


@dataclass
class CommandHooks:
    """What the runtime provides (None: the command is UNSUPPORTED). A hook returns True/None
    (done), False (FAILED) or ``(ok, reason)``."""

    has_mission: Callable[[], bool] | None = None
    mission_start: Callable[[], object] | None = None
    set_mission_current: Callable[[int], object] | None = None
    set_home: Callable[[float | None, float | None, bool], object] | None = None
    change_speed: Callable[[float | None], object] | None = None   # m/s, None: default
    motor_test: Callable[..., object] | None = None   # (now, motor, type, throttle, order)
    reposition: Callable[[float, float, float], object] | None = None   # lat, lon, alt (m)
    condition_yaw: Callable[..., object] | None = None   # (angle deg, rate deg/s, dir, relative)


@dataclass(frozen=True)
class _Cmd:
    command: int
    p: tuple          # p[1] .. p[7]; p[0] unused; COMMAND_INT x, y as ints in p[5], p[6]
    frame: int | None  # None for COMMAND_LONG
    src: tuple
    confirmation: int


def _is_int(v) -> bool:
    return finite(v) and float(v).is_integer()


class _Result:
    __slots__ = ("result", "text", "severity", "extra")

    def __init__(self, result: int, text: str = "", severity: int = mavlink.MAV_SEVERITY_WARNING,
                 extra: list | None = None):
        self.result, self.text, self.severity, self.extra = result, text, severity, extra or []


class CommandProtocol:
    def __init__(self, mav, vehicle, hooks: CommandHooks | None = None, sysid: int = 1,
                 compid: int = 1, telemetry: tm.Telemetry | None = None):
        self.mav = mav
        self.vehicle = vehicle
        self.hooks = hooks if hooks is not None else CommandHooks()
        self.sysid, self.compid = sysid, compid
        self.telemetry = telemetry if telemetry is not None else tm.Telemetry(mav, sysid, compid)
        if getattr(vehicle, "has_mission", None) is None and self.hooks.has_mission is not None:
            vehicle.has_mission = self.hooks.has_mission
        self._last: tuple | None = None       # (key, time, outgoing messages)
        self.last_error: BaseException | None = None
        self._handlers = {
            mavlink.MAV_CMD_COMPONENT_ARM_DISARM: self._arm_disarm,
            mavlink.MAV_CMD_DO_SET_MODE: self._do_set_mode,
            mavlink.MAV_CMD_MISSION_START: self._mission_start,
            mavlink.MAV_CMD_REQUEST_MESSAGE: self._request_message,
            mavlink.MAV_CMD_SET_MESSAGE_INTERVAL: self._set_message_interval,
            mavlink.MAV_CMD_GET_MESSAGE_INTERVAL: self._get_message_interval,
            mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: self._autopilot_capabilities,
            mavlink.MAV_CMD_DO_SET_HOME: self._set_home,
            mavlink.MAV_CMD_DO_CHANGE_SPEED: self._change_speed,
            mavlink.MAV_CMD_DO_SET_MISSION_CURRENT: self._set_mission_current,
            mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH: self._surface,
            mavlink.MAV_CMD_NAV_LAND: self._surface,
            mavlink.MAV_CMD_DO_MOTOR_TEST: self._motor_test,
            mavlink.MAV_CMD_NAV_LOITER_UNLIM: self._loiter_unlim,
            mavlink.MAV_CMD_CONDITION_YAW: self._condition_yaw,
            mavlink.MAV_CMD_DO_REPOSITION: self._reposition,
        }

    # ------------------------------------------------------------------ protocol interface
    def handle(self, msg, now_s: float) -> list:
        kind = msg.get_type()
        if kind == "COMMAND_LONG":
            cmd = _Cmd(msg.command, (None, msg.param1, msg.param2, msg.param3, msg.param4,
                                     msg.param5, msg.param6, msg.param7), None,
                       (msg.get_srcSystem(), msg.get_srcComponent()), msg.confirmation)
        elif kind == "COMMAND_INT":
            cmd = _Cmd(msg.command, (None, msg.param1, msg.param2, msg.param3, msg.param4,
                                     msg.x, msg.y, msg.z), msg.frame,
                       (msg.get_srcSystem(), msg.get_srcComponent()), 0)
        elif kind == "SET_MODE":
            if not addressed_to(msg, self.sysid, self.compid):   # has no target_component
                return []
            res = self._guard(lambda: self._mode_change(msg.base_mode, msg.custom_mode, now_s))
            return self._answer(mavlink.MAVLINK_MSG_ID_SET_MODE, res,
                                (msg.get_srcSystem(), msg.get_srcComponent()))
        else:
            return []
        if not addressed_to(msg, self.sysid, self.compid):
            return []
        key = (cmd.src, cmd.command, cmd.frame, tuple(_key(v) for v in cmd.p[1:]))
        if (cmd.confirmation > 0 and self._last is not None and self._last[0] == key
                and cmd.command != mavlink.MAV_CMD_DO_MOTOR_TEST
                and 0.0 <= now_s - self._last[1] <= DUPLICATE_WINDOW_S):
            return list(self._last[2])          # a retransmission: answer again, do not redo
        handler = self._handlers.get(cmd.command)
        if handler is None:
            res = _Result(UNSUPPORTED)
        elif not command_params.valid(cmd.command, cmd.p[1:]):
            res = _Result(DENIED)                # common.xml: invalid parameters, nothing done
        else:
            res = self._guard(lambda: handler(cmd, now_s))
        out = self._answer(cmd.command, res, cmd.src)
        self._last = (key, now_s, out)
        return out

    def poll(self, now_s: float) -> list:
        return []            # no timers: every command is answered at once

    # ------------------------------------------------------------------ plumbing
    def _guard(self, fn) -> _Result:
        try:
            return fn()
        except Exception as exc:     # a command must never take the autopilot down
            self.last_error = exc
            return _Result(FAILED, f"Command failed: {type(exc).__name__}",
                           mavlink.MAV_SEVERITY_ERROR)

    def _answer(self, command: int, res: _Result, src: tuple) -> list:
        out = []
        if res.text:
            out.extend(statustext(self.mav, res.text, res.severity))
        out.append(self.mav.command_ack_encode(command, res.result, 0, 0, src[0], src[1]))
        out.extend(res.extra)
        return out

    @staticmethod
    def _from_outcome(outcome, severity=mavlink.MAV_SEVERITY_WARNING) -> _Result:
        if outcome.ok:
            return _Result(ACCEPTED)
        return _Result(_KIND_RESULT.get(getattr(outcome, "kind", "failed"), FAILED),
                       outcome.reason, severity)

    @staticmethod
    def _hook_result(value) -> _Result:
        if value is None or value is True:
            return _Result(ACCEPTED)
        if value is False:
            return _Result(FAILED)
        ok, reason = value
        return _Result(ACCEPTED) if ok else _Result(FAILED, reason or "")

    # ------------------------------------------------------------------ handlers
    def _arm_disarm(self, cmd: _Cmd, now_s: float) -> _Result:
        p1, p2 = cmd.p[1], cmd.p[2]
        if not finite(p1, p2) or p1 not in (0.0, 1.0):
            return _Result(DENIED)
        if p1 == 0.0:
            return self._from_outcome(self.vehicle.disarm(now_s))
        outcome = self.vehicle.arm(now_s, force=(p2 == MAGIC_FORCE_ARM))
        if outcome.ok:
            return _Result(ACCEPTED, outcome.reason if "forced" in outcome.reason else "",
                           mavlink.MAV_SEVERITY_WARNING)
        return self._from_outcome(outcome, mavlink.MAV_SEVERITY_CRITICAL)

    def _mode_change(self, base_mode, custom_mode, now_s: float) -> _Result:
        if not (_is_int(base_mode) and _is_int(custom_mode)):
            return _Result(DENIED)
        if not int(base_mode) & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return _Result(DENIED, "Only custom modes are supported")
        return self._from_outcome(self.vehicle.set_mode(int(custom_mode), now_s))

    def _do_set_mode(self, cmd: _Cmd, now_s: float) -> _Result:
        return self._mode_change(cmd.p[1], cmd.p[2], now_s)

    def _mission_start(self, cmd: _Cmd, now_s: float) -> _Result:
        if self.hooks.mission_start is None:
            return _Result(UNSUPPORTED)
        if not finite(cmd.p[1], cmd.p[2]):
            return _Result(DENIED)
        if cmd.p[1] != 0 or cmd.p[2] != 0:
            return _Result(DENIED, "Mission start: first/last item not supported")
        if not self.vehicle.armed:
            return _Result(FAILED, "Mission start: vehicle not armed")
        check = self.vehicle.mode_check(Mode.AUTO)
        if not check.ok:
            return self._from_outcome(check)
        res = self._hook_result(self.hooks.mission_start())
        if res.result != ACCEPTED:
            return res
        return self._from_outcome(self.vehicle.set_mode(Mode.AUTO, now_s))

    def _motor_test(self, cmd: _Cmd, now_s: float) -> _Result:
        if self.hooks.motor_test is None:
            return _Result(UNSUPPORTED)
        return self._hook_result(self.hooks.motor_test(now_s, cmd.p[1], cmd.p[2], cmd.p[3],
                                                       cmd.p[6]))

    def _surface(self, cmd: _Cmd, now_s: float) -> _Result:
        return self._from_outcome(self.vehicle.set_mode(Mode.SURFACE, now_s))

    def _loiter_unlim(self, cmd: _Cmd, now_s: float) -> _Result:
        return self._from_outcome(self.vehicle.set_mode(Mode.POSHOLD, now_s))

    def _condition_yaw(self, cmd: _Cmd, now_s: float) -> _Result:
        if self.hooks.condition_yaw is None:
            return _Result(UNSUPPORTED)
        angle, rate, direction, relative = cmd.p[1:5]
        if not (0.0 <= angle <= 360.0 and relative in (0.0, 1.0) and rate >= 0.0
                and direction in (-1.0, 0.0, 1.0)):
            return _Result(DENIED)
        return self._hook_result(self.hooks.condition_yaw(angle, rate, int(direction),
                                                          relative == 1.0))

    def _reposition(self, cmd: _Cmd, now_s: float) -> _Result:
        if self.hooks.reposition is None:
            return _Result(UNSUPPORTED)
        flags = cmd.p[2]
        change_mode = _is_int(flags) and int(flags) & REPOSITION_CHANGE_MODE
        if self.vehicle.mode != Mode.GUIDED and not change_mode:
            return _Result(DENIED, "Reposition: not in GUIDED")
        if cmd.frame is not None:                   # COMMAND_INT: degE7 in x, y
            if cmd.frame not in GLOBAL_FRAMES:
                return _Result(UNSUPPORTED_FRAME)
            lat, lon = cmd.p[5] * 1e-7, cmd.p[6] * 1e-7
        else:
            lat, lon = cmd.p[5], cmd.p[6]
        if not (finite(lat, lon) and -90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0) \
                or (lat == 0 and lon == 0):
            return _Result(DENIED)
        return self._hook_result(self.hooks.reposition(lat, lon, float(cmd.p[7])))

    def _request_message(self, cmd: _Cmd, now_s: float) -> _Result:
        msg_id = cmd.p[1]
        if not _is_int(msg_id) or msg_id < 0:
            return _Result(DENIED)
        msg_id = int(msg_id)
        if msg_id == mavlink.MAVLINK_MSG_ID_MESSAGE_INTERVAL:
            return self._interval_report(cmd.p[2])
        if msg_id not in tm.REQUESTABLE:
            return _Result(DENIED)
        msgs = self.telemetry.build_all(msg_id)
        if not msgs:
            return _Result(TEMPORARILY_REJECTED)      # known, but nothing to report yet
        return _Result(ACCEPTED, extra=msgs)

    def _autopilot_capabilities(self, cmd: _Cmd, now_s: float) -> _Result:
        p1 = cmd.p[1]
        if not finite(p1) or p1 not in (0.0, 1.0):
            return _Result(DENIED)
        return _Result(ACCEPTED, extra=[self.telemetry.autopilot_version()] if p1 == 1.0 else [])

    def _interval_report(self, msg_id) -> _Result:
        if not _is_int(msg_id) or not 0 <= msg_id <= 0xFFFF:
            return _Result(DENIED)
        msg_id = int(msg_id)
        return _Result(ACCEPTED, extra=[self.mav.message_interval_encode(
            msg_id, self.telemetry.interval_us(msg_id))])

    def _get_message_interval(self, cmd: _Cmd, now_s: float) -> _Result:
        return self._interval_report(cmd.p[1])

    def _set_message_interval(self, cmd: _Cmd, now_s: float) -> _Result:
        msg_id, interval = cmd.p[1], cmd.p[2]
        if not _is_int(msg_id) or not finite(interval):
            return _Result(DENIED)
        if not self.telemetry.set_interval(int(msg_id), interval):
            return _Result(DENIED)
        return _Result(ACCEPTED)

    def _set_home(self, cmd: _Cmd, now_s: float) -> _Result:
        if self.hooks.set_home is None:
            return _Result(UNSUPPORTED)
        use_current = cmd.p[1]
        if not finite(use_current) or use_current not in (0.0, 1.0):
            return _Result(DENIED)
        lat = lon = None
        if cmd.frame is not None:                   # COMMAND_INT: degE7 in x, y
            if cmd.frame not in GLOBAL_FRAMES:
                return _Result(UNSUPPORTED_FRAME)
            x, y = cmd.p[5], cmd.p[6]
            if use_current == 0.0 and not (x == 0 and y == 0):
                lat, lon = x * 1e-7, y * 1e-7
        else:
            x, y = cmd.p[5], cmd.p[6]
            if use_current == 0.0:
                if not finite(x, y):
                    return _Result(DENIED)
                if not (x == 0 and y == 0):
                    lat, lon = x, y
        current = lat is None
        if not current and not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
            return _Result(DENIED)
        if current and not (self.vehicle.estimate is not None
                            and self.vehicle.estimate.position_valid):
            return _Result(TEMPORARILY_REJECTED, "Set home: no position estimate")
        res = self._hook_result(self.hooks.set_home(lat, lon, current))
        if res.result == ACCEPTED:
            self.telemetry.request(tm.HOME_POSITION)
        return res

    def _change_speed(self, cmd: _Cmd, now_s: float) -> _Result:
        if self.hooks.change_speed is None:
            return _Result(UNSUPPORTED)
        kind, speed = cmd.p[1], cmd.p[2]
        if not finite(kind, speed) or kind not in (SPEED_TYPE_AIRSPEED, SPEED_TYPE_GROUNDSPEED):
            return _Result(DENIED)
        if speed == -1.0:
            return _Result(ACCEPTED)               # no change
        if speed == -2.0:
            return self._hook_result(self.hooks.change_speed(None))
        if speed <= 0.0:
            return _Result(DENIED)
        return self._hook_result(self.hooks.change_speed(float(speed)))

    def _set_mission_current(self, cmd: _Cmd, now_s: float) -> _Result:
        if self.hooks.set_mission_current is None:
            return _Result(UNSUPPORTED)
        seq, reset = cmd.p[1], cmd.p[2]
        if not _is_int(seq) or seq < -1 or not finite(reset) or reset not in (0.0, 1.0):
            return _Result(DENIED)
        res = _Result(ACCEPTED) if seq == -1 else self._hook_result(
            self.hooks.set_mission_current(int(seq)))
        if res.result == ACCEPTED:
            self.telemetry.request(tm.MISSION_CURRENT)
        elif not res.text:
            res.text = f"Mission item {int(seq)} does not exist"
        return res


def _key(v):
    """Parameters as a comparable key (NaN != NaN would defeat the duplicate check)."""
    return "nan" if isinstance(v, float) and math.isnan(v) else v

