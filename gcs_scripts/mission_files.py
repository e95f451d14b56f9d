"""Mission files: the QGC WPL 110 plain-text format and the QGroundControl .plan JSON format.

Standard library only (no pymavlink, nothing from ``autopilot/``): the protocol client and the
mission builder share it.

QGC WPL 110 (mavlink.io "File Formats", MAVProxy ``wp load`` / ``wp save``)
--------------------------------------------------------------------------
The first line is ``QGC WPL 110``; every further line is one mission item, 12 fields separated
by tabs::

    INDEX CURRENT_WP COORD_FRAME COMMAND PARAM1 PARAM2 PARAM3 PARAM4 LAT LON ALT AUTOCONTINUE

Item 0 is the home position (ArduPilot: stored with the mission, never flown). Floats are
written with Python's shortest round-trip repr (``nan`` for NaN, which MAVProxy and
QGroundControl read back), so write -> read is exact. Reading accepts tabs or runs of spaces
(older files), blank lines and ``#`` comments, and versions 110 and 120.

QGroundControl .plan (docs.qgroundcontrol.com, "Plan File Format")
------------------------------------------------------------------
``{"fileType": "Plan", "version": 1, "groundStation": "QGroundControl", "mission": {...},
"geoFence": {...}, "rallyPoints": {...}}``; the mission object holds ``version`` 2,
``firmwareType`` (MAV_AUTOPILOT: 3 ArduPilot), ``vehicleType`` (MAV_TYPE: 12 submarine),
``cruiseSpeed``, ``hoverSpeed``, ``plannedHomePosition`` [lat, lon, alt] and ``items``.
Home is not an item in a .plan (it is ``plannedHomePosition``); the items are WPL items 1..N,
each a ``SimpleItem`` with ``autoContinue``, ``command``, ``doJumpId`` (1-based), ``frame``,
``params`` [p1, p2, p3, p4, lat, lon, alt] (NaN as ``null``, as QGroundControl writes it) and,
for items with a position (QGC's SimpleMissionItem::save writes them only for those),
``Altitude``, ``AltitudeMode`` (QGC's AltMode: 1 relative for frame 3, 2 absolute for frame 0,
4 terrain frame for frame 10) and ``AMSLAltAboveTerrain`` (null: not computed).
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, replace
from pathlib import Path

WPL_HEADER = "QGC WPL 110"

FRAME_GLOBAL = 0
FRAME_MISSION = 2
FRAME_GLOBAL_RELATIVE_ALT = 3
FRAME_GLOBAL_INT = 5
FRAME_GLOBAL_RELATIVE_ALT_INT = 6
FRAME_GLOBAL_TERRAIN_ALT = 10
FRAME_GLOBAL_TERRAIN_ALT_INT = 11
GLOBAL_FRAMES = frozenset((0, 3, 5, 6, 10, 11))
LOCAL_FRAMES = frozenset((1, 4, 7, 8, 9, 12, 20, 21))   # x, y in metres (1e4 on the INT wire)
INT_TO_FLOAT_FRAME = {FRAME_GLOBAL_INT: FRAME_GLOBAL,
                      FRAME_GLOBAL_RELATIVE_ALT_INT: FRAME_GLOBAL_RELATIVE_ALT,
                      FRAME_GLOBAL_TERRAIN_ALT_INT: FRAME_GLOBAL_TERRAIN_ALT}

# MAV_CMD numbers used by the builder and the preview (common.xml)
CMD_NAV_WAYPOINT = 16
CMD_NAV_LOITER_UNLIM = 17
CMD_NAV_LOITER_TIME = 19
CMD_NAV_RETURN_TO_LAUNCH = 20
CMD_NAV_LAND = 21
CMD_CONDITION_DELAY = 112
CMD_CONDITION_YAW = 115
CMD_DO_CHANGE_SPEED = 178
# commands whose item carries no position (QGC: specifiesCoordinate false)
CMD_DO_JUMP = 177
NO_POSITION_COMMANDS = frozenset((CMD_NAV_RETURN_TO_LAUNCH, CMD_CONDITION_DELAY,
                                  CMD_CONDITION_YAW, CMD_DO_JUMP, CMD_DO_CHANGE_SPEED))

MAV_AUTOPILOT_ARDUPILOTMEGA = 3
MAV_TYPE_SUBMARINE = 12
QGC_ALT_MODE = {FRAME_GLOBAL_RELATIVE_ALT: 1, FRAME_GLOBAL_RELATIVE_ALT_INT: 1,
                FRAME_GLOBAL: 2, FRAME_GLOBAL_INT: 2,
                FRAME_GLOBAL_TERRAIN_ALT: 4, FRAME_GLOBAL_TERRAIN_ALT_INT: 4}


class MissionFileError(ValueError):
    """A mission file that cannot be read: the message names the file and the line or key."""


@dataclass(frozen=True)
class MissionItem:
    """One mission item, the fields of a WPL line (MAVLink MISSION_ITEM's).

    ``seq`` is INDEX, ``current`` CURRENT_WP, ``frame`` COORD_FRAME (MAV_FRAME), ``command``
    (MAV_CMD), ``param1``..``param4``, ``x`` latitude (deg) for global frames, ``y`` longitude
    (deg), ``z`` altitude (m; in MAV_FRAME_GLOBAL_RELATIVE_ALT this is -depth, <= 0 under water),
    ``autocontinue``.
    """

    seq: int
    current: int
    frame: int
    command: int
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    x: float = 0.0
    y: float = 0.0
    z: float = 0.0
    autocontinue: int = 1

    @property
    def has_position(self) -> bool:
        return self.command not in NO_POSITION_COMMANDS and self.frame != FRAME_MISSION


def renumber(items) -> list[MissionItem]:
    """The items with seq = their index, item 0 current (home, as MAVProxy writes it)."""
    return [replace(it, seq=i, current=1 if i == 0 else 0) for i, it in enumerate(items)]


def home_item(lat_deg: float, lon_deg: float, alt_m: float = 0.0) -> MissionItem:
    """Item 0: the home position, MAV_FRAME_GLOBAL, NAV_WAYPOINT (what ArduPilot stores)."""
    return MissionItem(0, 1, FRAME_GLOBAL, CMD_NAV_WAYPOINT, 0.0, 0.0, 0.0, 0.0,
                       float(lat_deg), float(lon_deg), float(alt_m), 1)


# ------------------------------------------------------------------------------------ WPL

def _num(v) -> str:
    if isinstance(v, bool):
        return str(int(v))
    if isinstance(v, int):
        return str(v)
    v = float(v)
    if math.isnan(v):
        return "nan"
    if v == int(v) and abs(v) < 1e15:
        return str(int(v))            # "0", "16", "-5": what MAVProxy and QGC files show
    return repr(v)


def format_wpl(items) -> str:
    lines = [WPL_HEADER]
    for it in items:
        lines.append("\t".join(_num(v) for v in (
            it.seq, it.current, it.frame, it.command, it.param1, it.param2, it.param3,
            it.param4, it.x, it.y, it.z, it.autocontinue)))
    return "\n".join(lines) + "\n"


def write_wpl(path, items) -> None:
    Path(path).write_text(format_wpl(items))


def parse_wpl(text: str, source: str = "<text>") -> list[MissionItem]:
    lines = text.splitlines()
    first = next((i for i, ln in enumerate(lines) if ln.strip()), None)
    if first is None:
        raise MissionFileError(f"{source}: empty file (expected the header '{WPL_HEADER}')")
    head = lines[first].split()
    if len(head) != 3 or head[0] != "QGC" or head[1] != "WPL" or head[2] not in ("110", "120"):
        raise MissionFileError(f"{source}: line {first + 1}: expected the header "
                               f"'{WPL_HEADER}', got {lines[first].strip()!r}")
    items = []
    for n, line in enumerate(lines[first + 1:], start=first + 2):
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        f = s.split("\t") if "\t" in s else s.split()
        f = [v.strip() for v in f]
        if len(f) != 12:
            raise MissionFileError(f"{source}: line {n}: {len(f)} fields, a WPL item has 12 "
                                   "(INDEX CURRENT_WP COORD_FRAME COMMAND PARAM1..4 LAT LON "
                                   "ALT AUTOCONTINUE)")
        try:
            ints = [int(float(v)) for v in (f[0], f[1], f[2], f[3], f[11])]
            floats = [float(v) for v in f[4:11]]
        except ValueError as e:
            raise MissionFileError(f"{source}: line {n}: {e}") from None
        items.append(MissionItem(ints[0], ints[1], ints[2], ints[3], *floats, ints[4]))
    for i, it in enumerate(items):
        if it.seq != i:
            raise MissionFileError(f"{source}: item {i} has INDEX {it.seq}: indices must run "
                                   "0, 1, 2, ... (item 0 is home)")
    return items


def _read_text(p: Path) -> str:
    try:
        return p.read_text()
    except OSError as e:
        raise MissionFileError(f"{p}: cannot read: {e.strerror}") from None
    except UnicodeDecodeError:
        raise MissionFileError(f"{p}: not a text file (a .waypoints or .plan file is "
                               "text)") from None


MAX_ITEMS = 65535                   # MISSION_COUNT.count is a uint16


def check_items(items, source: str = "mission") -> list[MissionItem]:
    """The items, refused (MissionFileError naming the item) when no vehicle could hold them:
    more than MISSION_COUNT can count, or a global position that is not a latitude and
    longitude (NaN, 999)."""
    items = list(items)
    if len(items) > MAX_ITEMS:
        raise MissionFileError(f"{source}: {len(items)} items, a mission holds at most "
                               f"{MAX_ITEMS}")
    for it in items:
        if it.frame in GLOBAL_FRAMES and not (
                abs(it.x) <= 90.0 and abs(it.y) <= 180.0):      # NaN fails too
            raise MissionFileError(f"{source}: item {it.seq}: latitude {it.x:g}, longitude "
                                   f"{it.y:g} is not a position on Earth")
    return items


def read_wpl(path) -> list[MissionItem]:
    p = Path(path)
    return parse_wpl(_read_text(p), str(p))


# ------------------------------------------------------------------------------------ .plan

def _json_num(v):
    v = float(v)
    return None if not math.isfinite(v) else (int(v) if v == int(v) and abs(v) < 1e15 else v)


def plan_dict(items, cruise_speed_mps: float = 0.5, hover_speed_mps: float | None = None,
              firmware_type: int = MAV_AUTOPILOT_ARDUPILOTMEGA,
              vehicle_type: int = MAV_TYPE_SUBMARINE) -> dict:
    """The .plan object of ``items`` (item 0 = home -> plannedHomePosition)."""
    items = list(items)
    if not items:
        raise ValueError("a .plan needs at least the home item")
    home = items[0]
    out = []
    for k, it in enumerate(items[1:], start=1):
        d = {"autoContinue": bool(it.autocontinue), "command": int(it.command),
             "doJumpId": k, "frame": int(it.frame),
             "params": [_json_num(v) for v in (it.param1, it.param2, it.param3, it.param4,
                                               it.x, it.y, it.z)],
             "type": "SimpleItem"}
        if it.has_position:
            d["AMSLAltAboveTerrain"] = None
            d["Altitude"] = _json_num(it.z)
            d["AltitudeMode"] = QGC_ALT_MODE.get(it.frame, 1)
        out.append(d)
    hover = cruise_speed_mps if hover_speed_mps is None else hover_speed_mps
    return {
        "fileType": "Plan",
        "version": 1,
        "groundStation": "QGroundControl",
        "mission": {
            "version": 2,
            "firmwareType": firmware_type,
            "vehicleType": vehicle_type,
            "cruiseSpeed": cruise_speed_mps,
            "hoverSpeed": hover,
            "globalPlanAltitudeMode": 1,
            "plannedHomePosition": [home.x, home.y, home.z],
            "items": out,
        },
        "geoFence": {"circles": [], "polygons": [], "version": 2},
        "rallyPoints": {"points": [], "version": 2},
    }


def write_plan(path, items, cruise_speed_mps: float = 0.5, **kw) -> None:
    Path(path).write_text(json.dumps(plan_dict(items, cruise_speed_mps, **kw), indent=4) + "\n")


def parse_plan(obj: dict, source: str = "<plan>") -> list[MissionItem]:
    """Items of a .plan object: home from plannedHomePosition, then the SimpleItems.
    ComplexItems (surveys, structure scans: QGC expands them itself) are refused by name."""
    def need(d, key, where):
        if key not in d:
            raise MissionFileError(f"{source}: {where}: missing key '{key}'")
        return d[key]

    if need(obj, "fileType", "top level") != "Plan":
        raise MissionFileError(f"{source}: fileType is {obj['fileType']!r}, expected 'Plan'")
    mission = need(obj, "mission", "top level")
    home = need(mission, "plannedHomePosition", "mission")
    if not (isinstance(home, list) and len(home) == 3):
        raise MissionFileError(f"{source}: mission.plannedHomePosition must be [lat, lon, alt]")
    items = [home_item(*(float(v) for v in home))]
    for k, d in enumerate(need(mission, "items", "mission")):
        where = f"mission.items[{k}]"
        kind = need(d, "type", where)
        if kind != "SimpleItem":
            raise MissionFileError(f"{source}: {where}: type {kind!r} is not supported "
                                   "(only SimpleItem; open the plan in QGroundControl and save "
                                   "it as a .waypoints file to flatten complex items)")
        params = need(d, "params", where)
        if not (isinstance(params, list) and len(params) == 7):
            raise MissionFileError(f"{source}: {where}: params must hold 7 values")
        p = [math.nan if v is None else float(v) for v in params]
        items.append(MissionItem(len(items), 0, int(need(d, "frame", where)),
                                 int(need(d, "command", where)), *p,
                                 int(bool(d.get("autoContinue", True)))))
    return items


def _plan_from_text(text: str, source: str) -> list[MissionItem]:
    try:
        obj = json.loads(text)
    except json.JSONDecodeError as e:
        raise MissionFileError(f"{source}: not JSON: {e}") from None
    try:
        return parse_plan(obj, source)
    except MissionFileError:
        raise
    except (TypeError, ValueError, AttributeError) as e:     # a value of the wrong kind
        raise MissionFileError(f"{source}: not a QGroundControl plan ({e})") from None


def read_plan(path) -> list[MissionItem]:
    p = Path(path)
    return _plan_from_text(_read_text(p), str(p))


def read_mission(path) -> list[MissionItem]:
    """A WPL or .plan file, told apart by its content (a .plan is JSON)."""
    p = Path(path)
    text = _read_text(p)
    if text.lstrip().startswith("{"):
        return check_items(_plan_from_text(text, str(p)), str(p))
    return check_items(parse_wpl(text, str(p)), str(p))


def write_mission(path, items, cruise_speed_mps: float = 0.5) -> None:
    """A .plan when the name ends in .plan, else WPL."""
    if str(path).lower().endswith(".plan"):
        write_plan(path, items, cruise_speed_mps)
    else:
        write_wpl(path, items)
