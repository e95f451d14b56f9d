"""The ground-station side of the MAVLink mission and command protocols, with pymavlink only.

Written from the specifications alone (mavlink.io "Mission Protocol", "Command Protocol",
common.xml) and nothing from ``autopilot/``: it shows that a GCS reading only the specs can
drive the vehicle. The functions take a pymavlink connection (``connect``) and raise
``MavlinkError`` subclasses with a readable message on refusal or timeout.

Protocol choices (mavlink.io unless said otherwise):

- Identity: system 255, component 190 (MAV_COMP_ID_MISSIONPLANNER), the usual GCS ids. A GCS
  HEARTBEAT (MAV_TYPE_GCS) goes out every second while any function waits, so the vehicle's
  GCS failsafe (FS_GCS_ENABLE) sees a live ground station.
- ``connect`` waits for a HEARTBEAT of MAV_TYPE_SUBMARINE and targets its sender; messages from
  other systems, and mission messages addressed to another GCS, are ignored.
- Upload: MISSION_COUNT -> for each MISSION_REQUEST_INT (or legacy MISSION_REQUEST) the
  requested item as MISSION_ITEM_INT (or legacy MISSION_ITEM) -> MISSION_ACK. Items are sent
  in whatever order the vehicle asks. Timeout 1500 ms ("Timeout (default)") for each answer;
  on a timeout the last message is sent again, MISSION_COUNT before the first request (the
  spec's retry of the count), the last item afterwards (it makes the vehicle re-request or
  re-send its final ACK), up to 5 retries ("Retries (max)"), then the upload is cancelled
  with MISSION_ACK(MAV_MISSION_OPERATION_CANCELLED). A MISSION_ACK with an error ends it with
  ``MissionRefused`` naming the MAV_MISSION_RESULT. An ACCEPTED ack before the last item was
  requested is stale (an earlier transaction's) and is ignored.
- MISSION_ITEM_INT: x, y are degE7 for global frames, metres x 1e4 for local frames, the
  integer of the value otherwise (MAV_FRAME_MISSION items, whose params 5/6 carry no position);
  the frame is sent as written in the file (3, MAV_FRAME_GLOBAL_RELATIVE_ALT, as QGroundControl
  sends it; the _INT frame numbers are deprecated in common.xml).
- Download: MISSION_REQUEST_LIST -> MISSION_COUNT -> MISSION_REQUEST_INT(i) ->
  MISSION_ITEM_INT(i) ... -> MISSION_ACK(ACCEPTED); each request is retried on timeout. Frames
  that come back as the deprecated _INT twins (5, 6, 11) are written as 0, 3, 10, since a WPL
  file holds float degrees.
- Clear: MISSION_CLEAR_ALL -> MISSION_ACK. Set current: MISSION_SET_CURRENT -> MISSION_CURRENT.
- Commands: COMMAND_LONG, retried on timeout with ``confirmation`` incremented (the Command
  Protocol); IN_PROGRESS extends the wait; any other result than ACCEPTED raises
  ``CommandRefused`` with the STATUSTEXT the vehicle sent with it ("Arm: ...").
- Follow: MISSION_CURRENT and MISSION_ITEM_REACHED until the last item is reached (or
  MISSION_CURRENT reports MISSION_STATE_COMPLETE), the vehicle disarms, or it leaves AUTO.
"""
from __future__ import annotations

import math
import struct
import time
from collections import deque
from dataclasses import dataclass

import autopilot.protocol.mavlink_dialect  # noqa: F401  (MAVLink 2, before mavutil)
from pymavlink import mavutil  # noqa: E402

from gcs_scripts.mission_files import (  # noqa: E402
    GLOBAL_FRAMES, INT_TO_FLOAT_FRAME, LOCAL_FRAMES, MissionItem)

mavlink = mavutil.mavlink

DEFAULT_URL = "udpin:127.0.0.1:14540"
TIMEOUT_S = 1.5              # mavlink.io mission protocol: "Timeout (default): 1500 ms"
RETRIES = 5                  # "Retries (max): 5"
GCS_SYSTEM, GCS_COMPONENT = 255, mavlink.MAV_COMP_ID_MISSIONPLANNER
HEARTBEAT_PERIOD_S = 1.0
MISSION_TYPE_MISSION = mavlink.MAV_MISSION_TYPE_MISSION
SAFETY_ARMED = mavlink.MAV_MODE_FLAG_SAFETY_ARMED
CUSTOM_MODE_ENABLED = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
MAGIC_FORCE_ARM = 21196.0
SUB_MODES = dict(mavutil.mode_mapping_sub)              # number -> name (ArduSub)
SUB_MODE_NUMBERS = {v: k for k, v in SUB_MODES.items()}
AUTO = SUB_MODE_NUMBERS["AUTO"]                         # 3
END_OF_MISSION_MODES = (SUB_MODE_NUMBERS["SURFACE"], SUB_MODE_NUMBERS["POSHOLD"])


class MavlinkError(RuntimeError):
    """A protocol step failed; the message says which and why."""


class ProtocolTimeout(MavlinkError):
    pass


class MissionRefused(MavlinkError):
    def __init__(self, operation: str, result: int, detail: str = ""):
        self.result = result
        self.result_name = mission_result_name(result)
        super().__init__(f"{operation} refused by the vehicle: {self.result_name}"
                         + (f" ({detail})" if detail else ""))


class CommandRefused(MavlinkError):
    def __init__(self, command: int, result: int, reason: str = ""):
        self.command, self.result, self.reason = command, result, reason
        self.result_name = enum_name("MAV_RESULT", result)
        super().__init__(f"{enum_name('MAV_CMD', command)} refused: {self.result_name}"
                         + (f": {reason}" if reason else ""))


def enum_name(enum: str, value: int) -> str:
    e = mavlink.enums.get(enum, {})
    return e[value].name if value in e else f"{enum} {value}"


def mission_result_name(result: int) -> str:
    return enum_name("MAV_MISSION_RESULT", result)


def mode_number(mode) -> int:
    """ArduSub custom mode number of ``mode`` (a name such as 'AUTO', or a number)."""
    if isinstance(mode, str):
        if mode.strip().lstrip("-").isdigit():
            return int(mode)
        key = mode.strip().upper()
        if key not in SUB_MODE_NUMBERS:
            raise ValueError(f"unknown ArduSub mode {mode!r} (one of "
                             f"{', '.join(sorted(SUB_MODE_NUMBERS))})")
        return SUB_MODE_NUMBERS[key]
    return int(mode)


# ------------------------------------------------------------------------ connection

@dataclass
class _State:
    """What the helpers keep on a connection (``conn.gcs``)."""

    next_heartbeat: float = 0.0
    heartbeat: object = None                     # the vehicle's last HEARTBEAT
    texts: deque = None                          # (monotonic time, severity, text)
    on_text: object = None                       # callable(severity, text) or None
    chunks: dict = None

    def __post_init__(self):
        self.texts = deque(maxlen=50)
        self.chunks = {}


def _state(conn) -> _State:
    st = getattr(conn, "gcs", None)
    if st is None:
        st = conn.gcs = _State()
    return st


def _pump(conn) -> None:
    """Our HEARTBEAT, once a second."""
    st = _state(conn)
    now = time.monotonic()
    if now >= st.next_heartbeat:
        st.next_heartbeat = now + HEARTBEAT_PERIOD_S
        try:
            conn.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0,
                                    mavlink.MAV_STATE_ACTIVE)
        except OSError:
            pass


def _from_vehicle(conn, m) -> bool:
    return (m.get_srcSystem() == conn.target_system
            and (m.get_type() != "HEARTBEAT" or m.get_srcComponent() == conn.target_component))


def _for_us(conn, m) -> bool:
    ts = getattr(m, "target_system", 0)
    tc = getattr(m, "target_component", 0)
    return ts in (0, conn.mav.srcSystem) and tc in (0, conn.mav.srcComponent)


def _text(conn, m) -> None:
    st = _state(conn)
    raw = m.text
    text = raw.decode(errors="replace") if isinstance(raw, (bytes, bytearray)) else str(raw)
    text = text.rstrip("\x00")
    cid = getattr(m, "id", 0)
    if cid:          # MAVLink 2 chunked STATUSTEXT: a chunk shorter than 50 bytes ends it
        st.chunks[cid] = st.chunks.get(cid, "") + text
        if len(text) >= 50:
            return
        text = st.chunks.pop(cid)
    st.texts.append((time.monotonic(), m.severity, text))
    if st.on_text is not None:
        st.on_text(m.severity, text)


def _recv(conn, types, timeout_s: float):
    """The next message of one of ``types`` from the vehicle within ``timeout_s`` (None on
    timeout). HEARTBEAT and STATUSTEXT are always read (and kept on ``conn.gcs``)."""
    st = _state(conn)
    want = set(types)
    match = list(want | {"HEARTBEAT", "STATUSTEXT"})
    deadline = time.monotonic() + timeout_s
    while True:
        _pump(conn)
        left = deadline - time.monotonic()
        if left <= 0:
            return None
        m = conn.recv_match(type=match, blocking=True, timeout=min(left, 0.1))
        if m is None or not _from_vehicle(conn, m):
            continue
        t = m.get_type()
        if t == "HEARTBEAT":
            st.heartbeat = m
        elif t == "STATUSTEXT":
            _text(conn, m)
        if t in want:
            return m


def connect(url: str = DEFAULT_URL, timeout: float = 10.0, source_system: int = GCS_SYSTEM,
            source_component: int = GCS_COMPONENT, on_text=None):
    """Open ``url`` (pymavlink syntax: udpin:HOST:PORT, udpout:..., tcp:...) and wait for a
    submarine's HEARTBEAT; the connection then targets that vehicle."""
    try:
        conn = mavutil.mavlink_connection(url, source_system=source_system,
                                          source_component=source_component)
    except OSError as e:
        raise MavlinkError(f"cannot open {url}: {e.strerror or e} (another ground station on "
                           "that port? choose another with --connect)") from None
    conn.target_system, conn.target_component = 0, 0
    st = _state(conn)
    st.on_text = on_text
    seen = set()
    deadline = time.monotonic() + timeout
    while True:
        _pump(conn)
        left = deadline - time.monotonic()
        if left <= 0:
            conn.close()
            other = (f"; heard only {', '.join(sorted(seen))}" if seen else "")
            raise ProtocolTimeout(f"no HEARTBEAT from a submarine on {url} within {timeout:g} s"
                                  f"{other} (is rov-sitl / rov-autopilot running?)")
        m = conn.recv_match(type="HEARTBEAT", blocking=True, timeout=min(left, 0.2))
        if m is None:
            continue
        if m.type != mavlink.MAV_TYPE_SUBMARINE:
            seen.add(enum_name("MAV_TYPE", m.type))
            continue
        conn.target_system, conn.target_component = m.get_srcSystem(), m.get_srcComponent()
        st.heartbeat = m
        return conn


def vehicle_state(conn) -> tuple[bool, int | None]:
    """(armed, custom mode or None) from the vehicle's last HEARTBEAT."""
    hb = _state(conn).heartbeat
    if hb is None:
        return False, None
    mode = hb.custom_mode if hb.base_mode & CUSTOM_MODE_ENABLED else None
    return bool(hb.base_mode & SAFETY_ARMED), mode


# ------------------------------------------------------------------------ mission items

def _wire_xy(it: MissionItem) -> tuple[int, int]:
    if it.frame in GLOBAL_FRAMES:
        if not (math.isfinite(it.x) and math.isfinite(it.y)):
            raise ValueError(f"item {it.seq}: latitude/longitude must be finite")
        return int(round(it.x * 1e7)), int(round(it.y * 1e7))
    scale = 1e4 if it.frame in LOCAL_FRAMES else 1.0
    return tuple(int(round(v * scale)) if math.isfinite(v) else 0 for v in (it.x, it.y))


def item_int_message(conn, it: MissionItem, seq: int, mission_type: int = MISSION_TYPE_MISSION):
    x, y = _wire_xy(it)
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


def _cancel(conn, mission_type: int) -> None:
    try:
        conn.mav.mission_ack_send(conn.target_system, conn.target_component,
                                  mavlink.MAV_MISSION_OPERATION_CANCELLED, mission_type)
    except OSError:
        pass


# ------------------------------------------------------------------------ mission protocol

def upload(conn, items, progress=None, timeout_s: float = TIMEOUT_S, retries: int = RETRIES,
           mission_type: int = MISSION_TYPE_MISSION) -> str:
    """Upload ``items`` (item 0 = home; sent with seq = position in the list). ``progress``
    (sent, total) is called as items go out. Returns the ACK's result name
    ('MAV_MISSION_ACCEPTED'); raises MissionRefused or ProtocolTimeout."""
    items = list(items)
    n = len(items)
    tgt = (conn.target_system, conn.target_component)

    def send_count():
        conn.mav.mission_count_send(*tgt, n, mission_type)

    resend, tries, highest = send_count, 0, -1
    resend()
    while True:
        m = _recv(conn, ("MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"), timeout_s)
        if m is None:
            tries += 1
            if tries > retries:
                _cancel(conn, mission_type)
                what = ("MISSION_REQUEST for item 0 after MISSION_COUNT" if highest < 0 else
                        f"MISSION_REQUEST after item {highest}" if highest < n - 1 else
                        "MISSION_ACK after the last item")
                raise ProtocolTimeout(f"upload: no {what} within {timeout_s:g} s, "
                                      f"{retries} retries")
            resend()
            continue
        if not _for_us(conn, m) or getattr(m, "mission_type", 0) != mission_type:
            continue
        if m.get_type() == "MISSION_ACK":
            if m.type != mavlink.MAV_MISSION_ACCEPTED:
                detail = f"at item {highest}" if highest >= 0 else "the count"
                raise MissionRefused("upload", m.type, detail + _reason(conn))
            if n == 0 or highest == n - 1:
                return mission_result_name(m.type)
            continue                        # stale ACCEPTED from an earlier transaction
        seq = m.seq
        if not 0 <= seq < n:
            _cancel(conn, mission_type)
            raise MavlinkError(f"upload: the vehicle requested item {seq} of a {n}-item "
                               "mission")
        legacy = m.get_type() == "MISSION_REQUEST"
        msg = (item_message if legacy else item_int_message)(conn, items[seq], seq,
                                                             mission_type)

        def resend(msg=msg):
            conn.mav.send(msg)

        resend()
        tries = 0
        if seq > highest:
            highest = seq
            if progress is not None:
                progress(seq + 1, n)


def download(conn, progress=None, timeout_s: float = TIMEOUT_S, retries: int = RETRIES,
             mission_type: int = MISSION_TYPE_MISSION, normalise_frames: bool = True):
    """The vehicle's mission as a list of MissionItem (item 0 = home)."""
    tgt = (conn.target_system, conn.target_component)

    def ask(send, types, what, seq=None):
        for _ in range(retries + 1):
            send()
            deadline = time.monotonic() + timeout_s
            while True:
                m = _recv(conn, types + ("MISSION_ACK",), max(0.0, deadline - time.monotonic()))
                if m is None:
                    break
                if not _for_us(conn, m) or getattr(m, "mission_type", 0) != mission_type:
                    continue
                if m.get_type() == "MISSION_ACK":
                    if m.type != mavlink.MAV_MISSION_ACCEPTED:
                        raise MissionRefused("download", m.type, what + _reason(conn))
                    continue
                if seq is not None and m.seq != seq:
                    continue                # a late answer to an earlier request
                return m
        _cancel(conn, mission_type)
        raise ProtocolTimeout(f"download: no answer to the request for {what} within "
                              f"{timeout_s:g} s, {retries} retries")

    m = ask(lambda: conn.mav.mission_request_list_send(*tgt, mission_type), ("MISSION_COUNT",),
            "the count")
    count = m.count
    items = []
    for seq in range(count):
        m = ask(lambda s=seq: conn.mav.mission_request_int_send(*tgt, s, mission_type),
                ("MISSION_ITEM_INT", "MISSION_ITEM"), f"item {seq}", seq)
        items.append(item_from_message(m, normalise_frames))
        if progress is not None:
            progress(seq + 1, count)
    conn.mav.mission_ack_send(*tgt, mavlink.MAV_MISSION_ACCEPTED, mission_type)
    return items


def clear(conn, timeout_s: float = TIMEOUT_S, retries: int = RETRIES,
          mission_type: int = MISSION_TYPE_MISSION) -> str:
    """MISSION_CLEAR_ALL -> MISSION_ACK."""
    tgt = (conn.target_system, conn.target_component)
    for _ in range(retries + 1):
        conn.mav.mission_clear_all_send(*tgt, mission_type)
        deadline = time.monotonic() + timeout_s
        while True:
            m = _recv(conn, ("MISSION_ACK",), max(0.0, deadline - time.monotonic()))
            if m is None:
                break
            if not _for_us(conn, m) or getattr(m, "mission_type", 0) != mission_type:
                continue
            if m.type != mavlink.MAV_MISSION_ACCEPTED:
                raise MissionRefused("clear", m.type, _reason(conn).lstrip("; "))
            return mission_result_name(m.type)
    raise ProtocolTimeout(f"clear: no MISSION_ACK within {timeout_s:g} s, {retries} retries")


def set_current(conn, seq: int, timeout_s: float = TIMEOUT_S, retries: int = RETRIES) -> int:
    """MISSION_SET_CURRENT -> MISSION_CURRENT(seq). Returns the seq the vehicle reports."""
    tgt = (conn.target_system, conn.target_component)
    for _ in range(retries + 1):
        t0 = time.monotonic()
        conn.mav.mission_set_current_send(*tgt, seq)
        deadline = t0 + timeout_s
        while True:
            m = _recv(conn, ("MISSION_CURRENT",), max(0.0, deadline - time.monotonic()))
            if m is None:
                break
            if m.seq == seq:
                return m.seq
            refusal = _reason(conn, since=t0)
            if refusal:
                raise MavlinkError(f"set current {seq} refused{refusal}")
    raise ProtocolTimeout(f"set current: no MISSION_CURRENT({seq}) within {timeout_s:g} s, "
                          f"{retries} retries")


# ------------------------------------------------------------------------ commands

def _reason(conn, since: float | None = None) -> str:
    """'; text' of the STATUSTEXTs at WARNING or worse (since ``since``), or ''."""
    texts = [t for (ts, sev, t) in _state(conn).texts
             if sev <= mavlink.MAV_SEVERITY_WARNING and (since is None or ts >= since)]
    return ("; " + " / ".join(texts[-3:])) if texts else ""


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
            m = _recv(conn, ("COMMAND_ACK",), max(0.0, deadline - time.monotonic()))
            if m is None:
                break
            if m.command != cmd or not _for_us(conn, m):
                continue
            if m.result == mavlink.MAV_RESULT_IN_PROGRESS:
                deadline = time.monotonic() + timeout_s
                continue
            if m.result == mavlink.MAV_RESULT_ACCEPTED:
                return enum_name("MAV_RESULT", m.result)
            # the reason travels in a STATUSTEXT, sent just before or after the ACK
            if not _reason(conn, since=t0):
                _recv(conn, ("STATUSTEXT",), 0.3)
            raise CommandRefused(cmd, m.result, _reason(conn, since=t0).lstrip("; "))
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
        _recv(conn, (), 0.5)                # keep the link (and our HEARTBEAT) alive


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


# ------------------------------------------------------------------------ follow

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
        m = _recv(conn, ("MISSION_CURRENT", "MISSION_ITEM_REACHED", "HEARTBEAT"), 0.5)
        elapsed = time.monotonic() - t0
        if m is not None:
            t = m.get_type()
            if t == "HEARTBEAT":
                armed, mode = vehicle_state(conn)
                if armed:
                    seen_armed = True
                elif seen_armed:
                    return done("disarmed", _reason(conn, since=t0).lstrip("; "))
                if mode == AUTO:
                    seen_auto = True
                elif seen_auto:
                    name = SUB_MODES.get(mode, mode)
                    if last is not None and max(current, reached + 1) >= last \
                            and mode in END_OF_MISSION_MODES:
                        # the vehicle ended the mission itself on its last item: ArduSub
                        # surfaces for NAV_LAND and holds position after the last waypoint
                        return done("completed", f"the vehicle ended the mission in {name}")
                    return done("left AUTO", f"now {name}" + _reason(conn, since=t0))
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
