"""Following a mission from the ground station: MISSION_CURRENT and MISSION_ITEM_REACHED until
the last item is reached (or MISSION_CURRENT reports MISSION_STATE_COMPLETE), the vehicle
disarms, or it leaves AUTO; and the progress bar ``rov-mission start`` draws.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

from gcs_scripts.mission_client import (AUTO, END_OF_MISSION_MODES, SUB_MODES, mavlink, receive,
                                        refusal_reason, vehicle_state)


@dataclass
class FollowResult:
    outcome: str                 # "completed", "disarmed", "left AUTO", "not armed", ...
    reached: int                 # highest item reached (-1: none)
    current: int                 # last MISSION_CURRENT seq (-1: none)
    last: int | None             # the last item's seq
    detail: str = ""

    @property
    def completed(self) -> bool:
        return self.outcome == "completed"


def follow(conn, last_seq: int | None = None, progress=None, timeout_s: float | None = None,
           grace_s: float = 3.0) -> FollowResult:
    """Watch the mission: MISSION_CURRENT / MISSION_ITEM_REACHED until item ``last_seq`` is
    reached (default: MISSION_CURRENT.total, which excludes home, so the last seq), or the
    vehicle disarms or leaves AUTO (after being seen armed / in AUTO; if it is not within
    ``grace_s`` the follow ends too). ``progress`` (current, reached, last) on each update."""
    t0 = time.monotonic()
    reached, current, last = -1, -1, last_seq
    seen_armed = seen_auto = False
    complete_state = mavlink.MISSION_STATE_COMPLETE

    def done(outcome, detail=""):
        return FollowResult(outcome, reached, current, last, detail)

    while True:
        if timeout_s is not None and time.monotonic() - t0 > timeout_s:
            return done("timeout", f"after {timeout_s:g} s")
        m = receive(conn, ("MISSION_CURRENT", "MISSION_ITEM_REACHED", "HEARTBEAT"), 0.5)
        elapsed = time.monotonic() - t0
        if m is not None:
            t = m.get_type()
            if t == "HEARTBEAT":
                armed, mode = vehicle_state(conn)
                if armed:
                    seen_armed = True
                elif seen_armed:
                    return done("disarmed", refusal_reason(conn, since=t0).lstrip("; "))
                if mode == AUTO:
                    seen_auto = True
                elif seen_auto:
                    name = SUB_MODES.get(mode, mode)
                    if last is not None and max(current, reached + 1) >= last \
                            and mode in END_OF_MISSION_MODES:
                        # the vehicle ended the mission itself on its last item: ArduSub
                        # surfaces for NAV_LAND and holds position after the last waypoint
                        return done("completed", f"the vehicle ended the mission in {name}")
                    return done("left AUTO", f"now {name}" + refusal_reason(conn, since=t0))
            elif t == "MISSION_CURRENT":
                current = m.seq
                total = getattr(m, "total", 0)
                if last is None and total not in (0, 65535):
                    last = total
                if getattr(m, "mission_state", 0) == complete_state and seen_auto:
                    reached = max(reached, last if last is not None else current)
                    return done("completed")
            elif t == "MISSION_ITEM_REACHED":
                reached = max(reached, m.seq)
            if progress is not None:
                progress(current, reached, last)
            if last is not None and reached >= last:
                return done("completed")
        if elapsed > grace_s:
            if not seen_armed:
                return done("not armed", "the vehicle never reported SAFETY_ARMED")
            if not seen_auto:
                armed, mode = vehicle_state(conn)
                return done("not in AUTO", f"mode {SUB_MODES.get(mode, mode)}")


def progress_bar(current: int, reached: int, last: int | None, width: int = 30) -> str:
    """'[#########.........] item 12/37 (reached 11)'."""
    if not last:
        return f"item {max(current, 0)} (reached {max(reached, 0)})"
    frac = min(1.0, max(0, reached) / last)
    n = int(round(frac * width))
    return (f"[{'#' * n}{'.' * (width - n)}] item {max(current, 0)}/{last} "
            f"(reached {max(reached, 0)})")
