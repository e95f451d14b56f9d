"""The mission the vehicle holds (no pymavlink: the MAVLink numbers it needs are below).

``MissionItem`` is one validated item as the mission protocol stored it (autopilot/mavlink/
mission.py decodes and checks them); ``MissionStore`` is the held mission, item 0 home, and
its current seq. Guidance (autopilot/guidance/mission.py) flies what the store holds.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Iterable

from autopilot.geodesy import HomeFrame

# --- MAVLink numbers (common.xml) the held items are written in -------------------------------
FRAME_MISSION = 2                   # MAV_FRAME_MISSION: an item without a position
FRAME_GLOBAL_INT = 5                # MAV_FRAME_GLOBAL_INT: altitude above mean sea level
FRAME_GLOBAL_RELATIVE_ALT_INT = 6   # MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: above home (the surface)
MISSION_TYPE_MISSION = 0            # MAV_MISSION_TYPE_MISSION
MISSION_STATE_NO_MISSION = 1        # MISSION_STATE
MISSION_STATE_NOT_STARTED = 2
MISSION_STATE_ACTIVE = 3
MISSION_STATE_PAUSED = 4
MISSION_STATE_COMPLETE = 5
MISSION_MODE_UNKNOWN = 0            # MISSION_CURRENT.mission_mode: not in mission mode
MISSION_MODE_MISSION = 1            # in mission mode (AUTO)
MISSION_MODE_SUSPENDED = 2          # left mid-mission
NAV_LAST = 95                       # MAV_CMD_NAV_LAST: commands below it are NAV commands
CMD_NAV_WAYPOINT = 16               # MAV_CMD
CMD_NAV_LOITER_UNLIM = 17
CMD_NAV_LOITER_TIME = 19
CMD_NAV_LAND = 21                   # surface, for a sub
CMD_DO_SET_HOME = 179
DEG_E7 = 1e7

RELATIVE_FRAMES = frozenset({FRAME_GLOBAL_RELATIVE_ALT_INT})
ABSOLUTE_FRAMES = frozenset({FRAME_GLOBAL_INT})
POSITION_FRAMES = RELATIVE_FRAMES | ABSOLUTE_FRAMES          # after canonicalisation
# Commands whose x, y, z are a position (common.xml hasLocation).
POSITIONAL_COMMANDS = frozenset({CMD_NAV_WAYPOINT, CMD_NAV_LOITER_UNLIM, CMD_NAV_LOITER_TIME,
                                 CMD_NAV_LAND, CMD_DO_SET_HOME})


@dataclass(frozen=True)
class MissionItem:
    """One held mission item, validated. Global frames are stored as their INT twins with x, y
    in degE7; z in metres (relative frame: above home, so <= 0 under water; absolute: AMSL).
    `current` is as uploaded (informational): the store's `current` is what downloads report."""
    seq: int
    frame: int
    command: int
    current: int
    autocontinue: int
    param1: float
    param2: float
    param3: float
    param4: float
    x: int
    y: int
    z: float
    mission_type: int = MISSION_TYPE_MISSION

    @property
    def has_position(self) -> bool:
        return self.command in POSITIONAL_COMMANDS and self.frame in POSITION_FRAMES

    @property
    def lat_deg(self) -> float:
        return self.x / DEG_E7

    @property
    def lon_deg(self) -> float:
        return self.y / DEG_E7

    def depth_m(self, surface_alt_m: float = 0.0) -> float:
        """Depth below the surface (positive down) of a positional item."""
        if self.frame in ABSOLUTE_FRAMES:
            return surface_alt_m - self.z
        return -self.z

    def ned(self, home: HomeFrame) -> tuple[float, float, float]:
        """(north, east, down) m of a positional item around home (DESIGN 2)."""
        n, e, _ = home.to_ned(self.lat_deg, self.lon_deg)
        return n, e, self.depth_m(home.alt0)

    def params(self) -> tuple[float, float, float, float]:
        return (self.param1, self.param2, self.param3, self.param4)


class MissionStore:
    """The held mission: item 0 is home (not flown), then the items to fly; and the current seq.

    `items` is a tuple replaced whole (never edited in place), so a reader holding it sees one
    mission. `state` (a MISSION_STATE) and `mission_mode` (0 unknown, 1 in mission mode,
    2 suspended) are set by the vehicle core as it flies (VehicleCore._mission_status); with
    `state` None it is derived (NO_MISSION / NOT_STARTED); NO_MISSION whenever only home is
    held."""

    def __init__(self, home: HomeFrame | None = None, items: Iterable[MissionItem] = ()):
        self.home = home
        self.items: tuple[MissionItem, ...] = tuple(items)
        self.current = self._first_current()
        self.state: int | None = None
        self.mission_mode = 0
        self.on_save: Callable[..., None] | None = None   # persists items, OSError if not

    @property
    def count(self) -> int:
        return len(self.items)

    @property
    def surface_alt_m(self) -> float:
        return self.home.alt0 if self.home is not None else 0.0

    def home_item(self) -> MissionItem | None:
        """Item 0 as downloads report it: the vehicle's home, absolute altitude."""
        if self.home is None:
            return None
        return MissionItem(seq=0, frame=FRAME_GLOBAL_INT, command=CMD_NAV_WAYPOINT, current=0,
                           autocontinue=1, param1=0.0, param2=0.0, param3=0.0, param4=0.0,
                           x=int(round(self.home.lat0 * DEG_E7)),
                           y=int(round(self.home.lon0 * DEG_E7)), z=float(self.home.alt0))

    def replace(self, items: Iterable[MissionItem], save: bool = True) -> None:
        """Hold ``items`` (item 0 becomes home). With ``on_save`` set (and ``save``) they are
        saved first: an OSError from it propagates and the held mission stays as it was."""
        items = tuple(items)
        home = self.home_item()
        if items and home is not None:
            items = (home,) + items[1:]
        if self.on_save is not None and save:
            self.on_save(items)
        self.items = items
        self.current = self._first_current()

    def can_set_current(self, seq: int) -> bool:
        return self.count > 1 and 0 <= seq < self.count

    def set_current(self, seq: int) -> bool:
        """Make ``seq`` the current item (0, home, restarts at item 1); False, and nothing
        changes, without a mission or for a seq the mission does not hold."""
        if not self.can_set_current(seq):
            return False
        self.current = max(int(seq), 1)
        return True

    def _first_current(self) -> int:
        return 1 if len(self.items) > 1 else 0

    def nav_seq(self, seq: int) -> int:
        """The NAV command flown at ``seq``: ``seq`` if it is one, else the next NAV item (a DO
        or CONDITION item is done on the way to it, as ArduPilot's current nav index), else
        the last NAV item before it; ``seq`` when the mission has none."""
        navs = [it.seq for it in self.items[1:] if it.command < NAV_LAST]
        later = [s for s in navs if s >= seq]
        if later:
            return later[0]
        return navs[-1] if navs else seq

    def mission_state(self) -> int:
        if len(self.items) <= 1:
            return MISSION_STATE_NO_MISSION
        if self.state is not None:
            return self.state
        return MISSION_STATE_NOT_STARTED
