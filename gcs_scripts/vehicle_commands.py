"""Vehicle commands from the ground station (mavlink.io "Command Protocol"): COMMAND_LONG,
arm and disarm, the flight mode, MISSION_START.

COMMAND_LONG is retried on timeout with ``confirmation`` incremented; IN_PROGRESS extends the
wait; any other result than ACCEPTED raises ``CommandRefused`` with the STATUSTEXT the vehicle
sent with it ("Arm: ...").
"""
from __future__ import annotations

import time

from gcs_scripts.mission_client import (AUTO, CUSTOM_MODE_ENABLED, MAGIC_FORCE_ARM, RETRIES,
                                        TIMEOUT_S, CommandRefused, ProtocolTimeout, enum_name,
                                        for_us, mavlink, mode_number, receive, refusal_reason)


def command(conn, cmd: int, params=(), timeout_s: float = TIMEOUT_S,
            retries: int = RETRIES) -> str:
    """COMMAND_LONG ``cmd`` with up to 7 params -> COMMAND_ACK. Returns the result name;
    raises CommandRefused (with the vehicle's STATUSTEXT) or ProtocolTimeout."""
    p = [float(v) for v in params] + [0.0] * (7 - len(params))
    tgt = (conn.target_system, conn.target_component)
    t0 = time.monotonic()
    for confirmation in range(retries + 1):
        conn.mav.command_long_send(*tgt, cmd, confirmation, *p)
        deadline = time.monotonic() + timeout_s
        while True:
            m = receive(conn, ("COMMAND_ACK",), max(0.0, deadline - time.monotonic()))
            if m is None:
                break
            if m.command != cmd or not for_us(conn, m):
                continue
            if m.result == mavlink.MAV_RESULT_IN_PROGRESS:
                deadline = time.monotonic() + timeout_s
                continue
            if m.result == mavlink.MAV_RESULT_ACCEPTED:
                return enum_name("MAV_RESULT", m.result)
            # the reason travels in a STATUSTEXT, sent just before or after the ACK
            if not refusal_reason(conn, since=t0):
                receive(conn, ("STATUSTEXT",), 0.3)
            raise CommandRefused(cmd, m.result, refusal_reason(conn, since=t0).lstrip("; "))
    raise ProtocolTimeout(f"{enum_name('MAV_CMD', cmd)}: no COMMAND_ACK within "
                          f"{timeout_s:g} s, {retries} retries")


def arm(conn, force: bool = False, timeout_s: float = TIMEOUT_S, retries: int = RETRIES,
        wait_s: float = 0.0) -> str:
    """MAV_CMD_COMPONENT_ARM_DISARM(1); ``force`` skips the vehicle's pre-arm checks. A
    TEMPORARILY_REJECTED answer ("try later": e.g. no position estimate yet) is retried every
    0.5 s for up to ``wait_s`` seconds."""
    deadline = time.monotonic() + wait_s
    while True:
        try:
            return command(conn, mavlink.MAV_CMD_COMPONENT_ARM_DISARM,
                           (1, MAGIC_FORCE_ARM if force else 0), timeout_s, retries)
        except CommandRefused as e:
            if e.result != mavlink.MAV_RESULT_TEMPORARILY_REJECTED \
                    or time.monotonic() >= deadline:
                raise
        receive(conn, (), 0.5)                # keep the link (and our HEARTBEAT) alive


def disarm(conn, timeout_s: float = TIMEOUT_S, retries: int = RETRIES) -> str:
    return command(conn, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (0, 0), timeout_s, retries)


def set_mode(conn, custom_mode=AUTO, timeout_s: float = TIMEOUT_S,
             retries: int = RETRIES) -> str:
    """MAV_CMD_DO_SET_MODE(MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, custom_mode): ArduSub numbers
    (AUTO 3) or a name."""
    return command(conn, mavlink.MAV_CMD_DO_SET_MODE,
                   (CUSTOM_MODE_ENABLED, mode_number(custom_mode)), timeout_s, retries)


def start(conn, first: int = 0, last: int = 0, timeout_s: float = TIMEOUT_S,
          retries: int = RETRIES) -> str:
    """MAV_CMD_MISSION_START (first, last item; 0, 0 = the whole mission)."""
    return command(conn, mavlink.MAV_CMD_MISSION_START, (first, last), timeout_s, retries)
