"""Mission items on the wire: ``MissionItem`` (a WPL line's fields) <-> MISSION_ITEM_INT and
the legacy MISSION_ITEM (mavlink.io "Mission Protocol", common.xml).

- MISSION_ITEM_INT: x, y are degE7 for global frames, metres x 1e4 for local frames, the
  integer of the value otherwise (MAV_FRAME_MISSION items, whose params 5/6 carry no position);
  the frame is sent as written in the file (3, MAV_FRAME_GLOBAL_RELATIVE_ALT, as QGroundControl
  sends it; the _INT frame numbers are deprecated in common.xml).
- Received items: frames that come back as the deprecated _INT twins (5, 6, 11) are written as
  0, 3, 10, since a WPL file holds float degrees; params and altitude travel as float32 and
  are read back as the shortest decimal of the same float32.
"""
from __future__ import annotations

import math
import struct

from gcs_scripts.mission_client import MISSION_TYPE_MISSION
from gcs_scripts.mission_files import GLOBAL_FRAMES, INT_TO_FLOAT_FRAME, LOCAL_FRAMES, MissionItem


def wire_xy(it: MissionItem) -> tuple[int, int]:
    if it.frame in GLOBAL_FRAMES:
        if not (math.isfinite(it.x) and math.isfinite(it.y)):
            raise ValueError(f"item {it.seq}: latitude/longitude must be finite")
        return int(round(it.x * 1e7)), int(round(it.y * 1e7))
    scale = 1e4 if it.frame in LOCAL_FRAMES else 1.0
    return tuple(int(round(v * scale)) if math.isfinite(v) else 0 for v in (it.x, it.y))


def item_int_message(conn, it: MissionItem, seq: int, mission_type: int = MISSION_TYPE_MISSION):
    x, y = wire_xy(it)
    return conn.mav.mission_item_int_encode(
        conn.target_system, conn.target_component, seq, it.frame, it.command,
        1 if it.current == 1 else 0, 1 if it.autocontinue else 0, it.param1, it.param2,
        it.param3, it.param4, x, y, it.z, mission_type)


def item_message(conn, it: MissionItem, seq: int, mission_type: int = MISSION_TYPE_MISSION):
    """Legacy MISSION_ITEM (float x, y), the answer to a legacy MISSION_REQUEST."""
    return conn.mav.mission_item_encode(
        conn.target_system, conn.target_component, seq, it.frame, it.command,
        1 if it.current == 1 else 0, 1 if it.autocontinue else 0, it.param1, it.param2,
        it.param3, it.param4, it.x, it.y, it.z, mission_type)


def _f32(v: float) -> float:
    """The shortest decimal that is the same float32 as ``v`` (0.2, not 0.20000000298...):
    params and altitude travel as float32."""
    v = float(v)
    if not math.isfinite(v):
        return v
    packed = struct.pack("<f", v)
    for digits in range(1, 10):
        c = float(f"{v:.{digits}g}")
        if struct.pack("<f", c) == packed:
            return c
    return v


def item_from_message(m, normalise_frames: bool = True) -> MissionItem:
    """A MissionItem from a received MISSION_ITEM_INT or MISSION_ITEM."""
    frame = m.frame
    if m.get_type() == "MISSION_ITEM_INT":
        scale = 1e-7 if frame in GLOBAL_FRAMES else (1e-4 if frame in LOCAL_FRAMES else 1.0)
        x, y = m.x * scale, m.y * scale
        if scale == 1e-7:      # degE7 -> degrees, without binary noise in the file
            x, y = round(x, 7), round(y, 7)
    else:
        x, y = float(m.x), float(m.y)
    if normalise_frames:
        frame = INT_TO_FLOAT_FRAME.get(frame, frame)
    if m.get_type() == "MISSION_ITEM":
        x, y = _f32(x), _f32(y)
    return MissionItem(m.seq, m.current, frame, m.command, _f32(m.param1), _f32(m.param2),
                       _f32(m.param3), _f32(m.param4), x, y, _f32(m.z), m.autocontinue)
