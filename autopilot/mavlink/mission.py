"""The vehicle side of the MAVLink mission protocol (mavlink.io "Mission Protocol"), DESIGN 3.

A pure state machine: no socket, no clock. `MissionProtocol.handle(msg, now_s)` takes a parsed
pymavlink message and returns the messages to send (encoded, not packed); `poll(now_s)` runs
the timeouts. The runtime packs and sends them through the ground-station link.

Protocol choices (sources: mavlink.io/en/services/mission.html, "the spec"; ArduPilot
libraries/GCS_MAVLink/MissionItemProtocol.cpp and GCS_Common.cpp, "ArduPilot"; QGroundControl
src/MissionManager/PlanManager.cc, "QGC"):

- Upload: MISSION_COUNT -> MISSION_REQUEST_INT(0) -> MISSION_ITEM_INT(0) -> ... ->
  MISSION_ACK(ACCEPTED). The vehicle always requests with MISSION_REQUEST_INT (the spec; QGC
  answers both kinds with MISSION_ITEM_INT). A legacy MISSION_ITEM (float lat/lon) is accepted
  and converted (the spec: "implementations must also support MISSION_ITEM").
- The new mission is built on the side and swapped in only when the last item is accepted:
  a refusal, a cancel or a timeout leaves the held mission untouched (the spec: "A new mission
  should be fully uploaded and accepted before the old mission is replaced"; ArduPilot is not
  atomic here, this module is).
- Timeouts: the vehicle waits `item_timeout_s` = 0.25 s for each item (the spec's "Timeout
  (mission items): 250 ms"), re-requests it up to `max_retries` = 5 times (the spec's
  "Retries (max): 5"), then gives up with MISSION_ACK(MAV_MISSION_OPERATION_CANCELLED), as
  ArduPilot does on its upload timeout, plus a STATUSTEXT. The item timeout must stay below
  QGC's 1500 ms wait for the next request: QGC never resends an item, it relies on the
  vehicle re-requesting, and fails the upload when no request comes within 1.5 s.
- Out-of-order item: dropped and the expected item re-requested (the spec). A stale duplicate
  (seq below the expected one) is the echo of our own duplicate request; it triggers a
  re-request only if the outstanding request is older than half the item timeout, which keeps
  one duplicated request from doubling every later item.
- Lost final ACK: a repeat of the last item from the same sender right after completion is
  answered with ACCEPTED again (the sender resends because it never saw the ACK).
- Another sender during an upload: MAV_MISSION_DENIED for its MISSION_COUNT, items and clear
  (ArduPilot: the uploader holds a mutex over the mission). The same sender's new
  MISSION_COUNT restarts the upload (ArduPilot; it is also a GCS's retry when our
  MISSION_REQUEST_INT(0) was lost). A MISSION_ACK with an error from the uploader cancels
  the upload (the spec, "Canceling Operations"); no reply.
- Download: MISSION_REQUEST_LIST -> MISSION_COUNT (item 0, home, included; 0 for an empty
  mission); MISSION_REQUEST_INT(n) -> MISSION_ITEM_INT(n); a seq out of range ->
  MISSION_ACK(INVALID_SEQUENCE) (ArduPilot). Each requester is served from the mission as it
  was at its MISSION_REQUEST_LIST, so a download never mixes two missions. Downloads are
  served during an upload (the new mission is on the side; ArduPilot denies them instead).
- Legacy MISSION_REQUEST is answered with a legacy MISSION_ITEM (float lat/lon, the non-INT
  frame), as ArduPilot does and as clients that still send MISSION_REQUEST (dronekit, old
  pymavlink scripts) expect. The current spec text says to answer with MISSION_ITEM_INT;
  `legacy_request_reply="MISSION_ITEM_INT"` does that.
- Item 0 is home and is not flown (ArduPilot). On upload it is stored without validation,
  whatever it says; on completion it is replaced by the vehicle's home (the store's
  HomeFrame) when one is known, so a download reports the real home in item 0 (ArduPilot;
  QGC reads item 0 as the home position of an ArduPilot vehicle).
- mission_type: only MAV_MISSION_TYPE_MISSION is held. MISSION_COUNT, MISSION_REQUEST_LIST,
  MISSION_REQUEST(_INT), items and MISSION_CLEAR_ALL for FENCE or RALLY get
  MISSION_ACK(MAV_MISSION_UNSUPPORTED) with the mission_type echoed (ArduPilot's answer when it
  has no handler for a type; the spec keeps the types independent, so nothing else changes).
  MISSION_CLEAR_ALL with MAV_MISSION_TYPE_ALL clears the mission.
- Clear: MISSION_CLEAR_ALL -> MISSION_ACK(ACCEPTED), mission emptied, `on_new_mission([])`.
  MISSION_COUNT 0 is the same (the spec: "Uploading an empty mission ... has the same effect
  as clearing").
- Set current: MISSION_SET_CURRENT(seq) -> MISSION_CURRENT. seq 0 (home) restarts the mission
  at item 1 and the reply carries the requested seq (ArduPilot: GCSs use the echoed seq as the
  acknowledgement). An out-of-range seq, or a mission holding only home, is refused with a
  STATUSTEXT (the spec: "On failure, the Drone must broadcast a STATUSTEXT") followed by the
  unchanged MISSION_CURRENT.
- MISSION_CURRENT.total excludes home; UINT16_MAX when no mission is held (common.xml).
- Guided-mode items (MISSION_ITEM_INT with current = 2 or 3, ArduPilot's "fly to" extension)
  get MAV_MISSION_UNSUPPORTED: reposition goes through the command protocol.
- Partial lists (MISSION_WRITE_PARTIAL_LIST, MISSION_REQUEST_PARTIAL_LIST), not part of the
  standard service, get MAV_MISSION_UNSUPPORTED.
- pymavlink 2.4.50's common dialect has no opaque_id / mission_id fields, so plan-change
  detection ids are not sent.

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
- x, y: legacy float NaN/inf -> INVALID_PARAM5_X / INVALID_PARAM6_Y; for a position,
  |lat| <= 90 deg and |lon| <= 180 deg, else the same codes.
- z: NaN/inf -> INVALID_PARAM7. For a position (not NAV_LAND, whose target is the surface
  whatever z says): above the surface (z > 0 relative, z > home altitude absolute) or deeper
  than `max_depth_m` -> MAV_MISSION_INVALID_PARAM7.
- MISSION_COUNT > `max_items` (item 0 included) -> MAV_MISSION_NO_SPACE.
"""
from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from typing import Callable, Iterable

from autopilot.protocol.mavlink_dialect import mavlink

from autopilot.geodesy import HomeFrame  # noqa: E402
from autopilot.mavlink.gcs_link import addressed_to  # noqa: E402

log = logging.getLogger(__name__)

# --- MAVLink numbers used here -------------------------------------------------------------
FRAME_GLOBAL = mavlink.MAV_FRAME_GLOBAL                            # 0
FRAME_MISSION = mavlink.MAV_FRAME_MISSION                          # 2
FRAME_GLOBAL_RELATIVE_ALT = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT  # 3
FRAME_GLOBAL_INT = mavlink.MAV_FRAME_GLOBAL_INT                    # 5
FRAME_GLOBAL_RELATIVE_ALT_INT = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT  # 6
FRAME_GLOBAL_TERRAIN_ALT = mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT    # 10
FRAME_GLOBAL_TERRAIN_ALT_INT = mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT  # 11

MISSION_TYPE_MISSION = mavlink.MAV_MISSION_TYPE_MISSION  # 0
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

CMD_NAV_WAYPOINT = mavlink.MAV_CMD_NAV_WAYPOINT                # 16
CMD_NAV_LOITER_UNLIM = mavlink.MAV_CMD_NAV_LOITER_UNLIM        # 17
CMD_NAV_LOITER_TIME = mavlink.MAV_CMD_NAV_LOITER_TIME          # 19
CMD_NAV_RETURN_TO_LAUNCH = mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH  # 20
CMD_NAV_LAND = mavlink.MAV_CMD_NAV_LAND                        # 21: surface, for a sub
CMD_CONDITION_DELAY = mavlink.MAV_CMD_CONDITION_DELAY          # 112
CMD_CONDITION_YAW = mavlink.MAV_CMD_CONDITION_YAW              # 115
CMD_DO_CHANGE_SPEED = mavlink.MAV_CMD_DO_CHANGE_SPEED          # 178
CMD_DO_SET_HOME = mavlink.MAV_CMD_DO_SET_HOME                  # 179

DEFAULT_COMMANDS = frozenset({CMD_NAV_WAYPOINT, CMD_NAV_LOITER_UNLIM, CMD_NAV_LOITER_TIME,
                              CMD_NAV_RETURN_TO_LAUNCH, CMD_NAV_LAND, CMD_CONDITION_DELAY,
                              CMD_CONDITION_YAW, CMD_DO_CHANGE_SPEED})

UINT16_MAX = 65535
DEG_E7 = 1e7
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
RELATIVE_FRAMES = frozenset({FRAME_GLOBAL_RELATIVE_ALT_INT})
ABSOLUTE_FRAMES = frozenset({FRAME_GLOBAL_INT})
POSITION_FRAMES = RELATIVE_FRAMES | ABSOLUTE_FRAMES          # after canonicalisation
NO_POSITION_FRAMES = POSITION_FRAMES | {FRAME_MISSION}        # MAVProxy writes 0/3 for DO items

# Commands whose x, y, z are a position (common.xml hasLocation), and which param (1-based)
# may be NaN by their MAV_CMD definition.
POSITIONAL_COMMANDS = frozenset({CMD_NAV_WAYPOINT, CMD_NAV_LOITER_UNLIM, CMD_NAV_LOITER_TIME,
                                 CMD_NAV_LAND, CMD_DO_SET_HOME})
NAN_ALLOWED = {CMD_NAV_WAYPOINT: {4}, CMD_NAV_LOITER_UNLIM: {4}, CMD_NAV_LOITER_TIME: {4},
               CMD_NAV_LAND: {4}}


def _at_least(lo):
    return lambda v: v >= lo


def _between(lo, hi):
    return lambda v: lo <= v <= hi


def _one_of(*values):
    return lambda v: v in values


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
    2 suspended) are for the runtime to set; with `state` None it is derived."""

    def __init__(self, home: HomeFrame | None = None, items: Iterable[MissionItem] = ()):
        self.home = home
        self.items: tuple[MissionItem, ...] = tuple(items)
        self.current = self._first_current()
        self.state: int | None = None
        self.mission_mode = 0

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

    def replace(self, items: Iterable[MissionItem]) -> None:
        items = tuple(items)
        home = self.home_item()
        if items and home is not None:
            items = (home,) + items[1:]
        self.items = items
        self.current = self._first_current()

    def _first_current(self) -> int:
        return 1 if len(self.items) > 1 else 0

    def mission_state(self) -> int:
        if self.state is not None:
            return self.state
        if len(self.items) <= 1:
            return mavlink.MISSION_STATE_NO_MISSION
        return mavlink.MISSION_STATE_NOT_STARTED


class Refused(Exception):
    """An item the vehicle will not hold: `result` is the MAV_MISSION_RESULT for the ACK."""

    def __init__(self, result: int, reason: str):
        super().__init__(reason)
        self.result = result
        self.reason = reason


def _finite(v: float) -> bool:
    return isinstance(v, (int, float)) and math.isfinite(v)


def _check_params(command: int, params) -> None:
    nan_ok = NAN_ALLOWED.get(command, ())
    ranges = PARAM_RANGES.get(command, {})
    for i, v in enumerate(params, start=1):
        if isinstance(v, float) and math.isnan(v):
            if i in nan_ok:
                continue
            raise Refused(INVALID_PARAM[i], f"param{i} is NaN")
        if not _finite(v):
            raise Refused(INVALID_PARAM[i], f"param{i} is {v}")
        check = ranges.get(i)
        if check is not None and not check(v):
            raise Refused(INVALID_PARAM[i], f"param{i} {v:g} out of range")


def _coordinate(value, legacy: bool, global_frame: bool, index: int) -> int:
    """x or y of an incoming item as the int the store holds (degE7 for global frames)."""
    if legacy:
        if not _finite(value):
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
    _check_params(command, params)
    x = _coordinate(msg.x, legacy, global_frame, 5)
    y = _coordinate(msg.y, legacy, global_frame, 6)
    z = msg.z
    if not _finite(z):
        raise Refused(INVALID_PARAM[7], f"param7 is {z}")
    item = MissionItem(seq, canonical, command, int(msg.current), int(msg.autocontinue),
                       *(float(p) for p in params), x, y, float(z), mission_type)
    if positional:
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


@dataclass
class _Upload:
    partner: tuple[int, int]
    count: int
    items: list = field(default_factory=list)
    last_request_s: float = 0.0
    retries: int = 0

    @property
    def expected(self) -> int:
        return len(self.items)


class MissionProtocol:
    """The vehicle's mission service. See the module docstring for the protocol choices.

    `on_new_mission(items)` is called with the whole new mission (item 0 = home included, so
    indices are seqs) when an upload completes, on MISSION_CLEAR_ALL and on an upload of 0
    items (with []). `internal_errors` counts exceptions caught in handle(): it should stay 0.
    """

    MAX_DOWNLOAD_SNAPSHOTS = 8

    def __init__(self, mav=None, store: MissionStore | None = None, sysid: int = 1,
                 compid: int = 1, max_items: int = 1000, max_depth_m: float = 100.0,
                 supported_commands=DEFAULT_COMMANDS, item_timeout_s: float = 0.25,
                 max_retries: int = 5,
                 on_new_mission: Callable[[list], None] | None = None,
                 legacy_request_reply: str = "MISSION_ITEM"):
        if legacy_request_reply not in ("MISSION_ITEM", "MISSION_ITEM_INT"):
            raise ValueError("legacy_request_reply: MISSION_ITEM or MISSION_ITEM_INT")
        self.mav = mav if mav is not None else mavlink.MAVLink(None, sysid, compid)
        self.store = store if store is not None else MissionStore()
        self.sysid, self.compid = sysid, compid
        self.max_items = max_items
        self.max_depth_m = max_depth_m
        self.supported_commands = frozenset(supported_commands)
        self.item_timeout_s = item_timeout_s
        self.max_retries = max_retries
        self.on_new_mission = on_new_mission
        self.legacy_request_reply = legacy_request_reply
        self.upload: _Upload | None = None
        self._completed: tuple[tuple[int, int], int] | None = None   # (partner, last seq)
        self._snapshots: dict[tuple[int, int], tuple] = {}
        self.internal_errors = 0
        self.last_error: Exception | None = None
        self._handlers = {
            "MISSION_COUNT": self._on_count,
            "MISSION_ITEM_INT": lambda m, t: self._on_item(m, t, legacy=False),
            "MISSION_ITEM": lambda m, t: self._on_item(m, t, legacy=True),
            "MISSION_REQUEST_LIST": self._on_request_list,
            "MISSION_REQUEST_INT": lambda m, t: self._on_request(m, legacy=False),
            "MISSION_REQUEST": lambda m, t: self._on_request(m, legacy=True),
            "MISSION_ACK": self._on_ack,
            "MISSION_CLEAR_ALL": self._on_clear,
            "MISSION_SET_CURRENT": lambda m, t: self.set_current(m.seq),
            "MISSION_WRITE_PARTIAL_LIST": self._on_partial,
            "MISSION_REQUEST_PARTIAL_LIST": self._on_partial,
        }

    # --- entry points ---------------------------------------------------------------------
    def handle(self, msg, now_s: float) -> list:
        """Outgoing messages (encoded, not packed) in answer to one incoming message."""
        try:
            handler = self._handlers.get(msg.get_type())
            if handler is None or not self._for_us(msg):
                return []
            return handler(msg, now_s)
        except Exception as exc:    # a malformed message must never stop the vehicle loop
            self.internal_errors += 1
            self.last_error = exc
            log.exception("mission protocol: %s", exc)
            return []

    def poll(self, now_s: float) -> list:
        """Upload timeouts: re-request the missing item; after max_retries, cancel."""
        up = self.upload
        if up is None or now_s - up.last_request_s < self.item_timeout_s:
            return []
        if up.retries < self.max_retries:
            up.retries += 1
            up.last_request_s = now_s
            return [self._request(up)]
        self.upload = None
        return [self._ack(up.partner, CANCELLED),
                self._text(mavlink.MAV_SEVERITY_WARNING,
                           f"Mission upload timeout at item {up.expected}")]

    def can_set_current(self, seq: int) -> bool:
        return self.store.count > 1 and 0 <= seq < self.store.count

    def set_current(self, seq: int) -> list:
        """MISSION_SET_CURRENT / MAV_CMD_DO_SET_MISSION_CURRENT: -> MISSION_CURRENT."""
        if not self.can_set_current(seq):
            n = self.store.count
            why = "no mission" if n <= 1 else f"seq {seq} not in 0..{n - 1}"
            return [self._text(mavlink.MAV_SEVERITY_WARNING, f"Set current refused: {why}"),
                    self.mission_current()]
        self.store.current = max(int(seq), 1)     # 0 is home: restart at the first item
        reply = self.mission_current()
        reply.seq = int(seq)                      # echo the request (ArduPilot)
        return [reply]

    def reached(self, seq: int) -> list:
        if not 0 <= seq < self.store.count:
            return []
        return [self.mav.mission_item_reached_encode(int(seq))]

    def mission_current(self):
        n = self.store.count
        total = n - 1 if n > 1 else UINT16_MAX
        return self.mav.mission_current_encode(self.store.current, total,
                                               self.store.mission_state(),
                                               self.store.mission_mode)

    # --- helpers --------------------------------------------------------------------------
    def _for_us(self, msg) -> bool:
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        if src == (self.sysid, self.compid):
            return False                           # our own message looped back
        return addressed_to(msg, self.sysid, self.compid)

    @staticmethod
    def _sender(msg) -> tuple[int, int]:
        return (msg.get_srcSystem(), msg.get_srcComponent())

    def _ack(self, to, result: int, mission_type: int = MISSION_TYPE_MISSION):
        return self.mav.mission_ack_encode(to[0], to[1], result, mission_type)

    def _text(self, severity: int, text: str):
        return self.mav.statustext_encode(severity, text.encode()[:50])

    def _request(self, up: _Upload):
        return self.mav.mission_request_int_encode(up.partner[0], up.partner[1], up.expected,
                                                   MISSION_TYPE_MISSION)

    def _publish(self, items: list) -> None:
        if self.on_new_mission is None:
            return
        try:
            self.on_new_mission(items)
        except Exception as exc:
            self.internal_errors += 1
            self.last_error = exc
            log.exception("on_new_mission: %s", exc)

    def _swap(self, items: list) -> None:
        self.store.replace(items)
        self._publish(list(self.store.items))

    # --- upload ---------------------------------------------------------------------------
    def _on_count(self, msg, now_s: float) -> list:
        sender = self._sender(msg)
        mission_type = msg.mission_type
        if mission_type != MISSION_TYPE_MISSION:
            return [self._ack(sender, UNSUPPORTED, mission_type)]
        if self.upload is not None and self.upload.partner != sender:
            return [self._ack(sender, DENIED)]
        self.upload = None                         # the uploader restarts, or a new upload
        self._completed = None
        if msg.count > self.max_items:
            return [self._ack(sender, NO_SPACE),
                    self._text(mavlink.MAV_SEVERITY_WARNING,
                               f"Only {self.max_items} mission items are supported")]
        if msg.count == 0:
            self._swap([])
            return [self._ack(sender, ACCEPTED)]
        self.upload = _Upload(sender, int(msg.count), last_request_s=now_s)
        return [self._request(self.upload)]

    def _on_item(self, msg, now_s: float, legacy: bool) -> list:
        sender = self._sender(msg)
        mission_type = msg.mission_type
        if mission_type != MISSION_TYPE_MISSION:
            return [self._ack(sender, UNSUPPORTED, mission_type)]
        if msg.current in (2, 3):                  # ArduPilot guided / change-alt item
            return [self._ack(sender, UNSUPPORTED)]
        up = self.upload
        if up is None:
            if self._completed == (sender, msg.seq):
                return [self._ack(sender, ACCEPTED)]   # our final ACK was lost
            return [self._ack(sender, ERROR)]      # not receiving (ArduPilot)
        if sender != up.partner:
            return [self._ack(sender, DENIED)]
        if msg.seq != up.expected:
            stale = msg.seq < up.expected
            if stale and now_s - up.last_request_s < 0.5 * self.item_timeout_s:
                return []
            up.last_request_s = now_s
            return [self._request(up)]
        try:
            item = build_item(msg, legacy, supported_commands=self.supported_commands,
                              max_depth_m=self.max_depth_m,
                              surface_alt_m=self.store.surface_alt_m)
        except Refused as refusal:
            self.upload = None
            return [self._ack(sender, refusal.result),
                    self._text(mavlink.MAV_SEVERITY_WARNING,
                               f"Item {msg.seq}: {refusal.reason}")]
        up.items.append(item)
        if up.expected < up.count:
            up.retries = 0
            up.last_request_s = now_s
            return [self._request(up)]
        self.upload = None
        self._completed = (sender, up.count - 1)
        self._swap(up.items)
        return [self._ack(sender, ACCEPTED)]

    def _on_ack(self, msg, now_s: float) -> list:
        sender = self._sender(msg)
        self._snapshots.pop(sender, None)          # end of that sender's download
        up = self.upload
        if (up is not None and up.partner == sender and msg.type != ACCEPTED
                and msg.mission_type == MISSION_TYPE_MISSION):
            self.upload = None                     # the uploader cancelled
        return []

    def _on_partial(self, msg, now_s: float) -> list:
        return [self._ack(self._sender(msg), UNSUPPORTED, msg.mission_type)]

    # --- download -------------------------------------------------------------------------
    def _on_request_list(self, msg, now_s: float) -> list:
        sender = self._sender(msg)
        if msg.mission_type != MISSION_TYPE_MISSION:
            return [self._ack(sender, UNSUPPORTED, msg.mission_type)]
        if sender not in self._snapshots and len(self._snapshots) >= self.MAX_DOWNLOAD_SNAPSHOTS:
            self._snapshots.pop(next(iter(self._snapshots)))
        self._snapshots[sender] = self.store.items
        return [self.mav.mission_count_encode(sender[0], sender[1], len(self.store.items),
                                              MISSION_TYPE_MISSION)]

    def _on_request(self, msg, legacy: bool) -> list:
        sender = self._sender(msg)
        if msg.mission_type != MISSION_TYPE_MISSION:
            return [self._ack(sender, UNSUPPORTED, msg.mission_type)]
        items = self._snapshots.get(sender, self.store.items)
        seq = msg.seq
        if not 0 <= seq < len(items):
            return [self._ack(sender, INVALID_SEQUENCE)]
        item = items[seq]
        current = int(items is self.store.items and seq == self.store.current)
        if legacy and self.legacy_request_reply == "MISSION_ITEM":
            return [self._legacy_item(item, sender, current)]
        return [self.mav.mission_item_int_encode(
            sender[0], sender[1], item.seq, item.frame, item.command, current,
            item.autocontinue, item.param1, item.param2, item.param3, item.param4,
            item.x, item.y, item.z, MISSION_TYPE_MISSION)]

    def _legacy_item(self, item: MissionItem, to, current: int):
        if item.frame in GLOBAL_FRAMES:
            x, y = item.x / DEG_E7, item.y / DEG_E7
        else:
            x, y = float(item.x), float(item.y)
        return self.mav.mission_item_encode(
            to[0], to[1], item.seq, TO_LEGACY_FRAME.get(item.frame, item.frame), item.command,
            current, item.autocontinue, item.param1, item.param2, item.param3, item.param4,
            x, y, item.z, MISSION_TYPE_MISSION)

    # --- clear ----------------------------------------------------------------------------
    def _on_clear(self, msg, now_s: float) -> list:
        sender = self._sender(msg)
        mission_type = msg.mission_type
        if mission_type not in (MISSION_TYPE_MISSION, MISSION_TYPE_ALL):
            return [self._ack(sender, UNSUPPORTED, mission_type)]
        if self.upload is not None:
            if self.upload.partner != sender:
                return [self._ack(sender, DENIED, mission_type)]
            self.upload = None                     # the uploader gave up and clears
        self._completed = None
        self._swap([])
        return [self._ack(sender, ACCEPTED, mission_type)]


__all__ = ["MissionItem", "MissionStore", "MissionProtocol", "Refused", "build_item",
           "DEFAULT_COMMANDS"]
