"""The ground-station side of the MAVLink link to the vehicle, with pymavlink only: the
connection, its HEARTBEAT, receiving, the vehicle's STATUSTEXTs, and the errors.

Written from the specifications alone (mavlink.io "Mission Protocol", "Command Protocol",
common.xml) and nothing from ``autopilot/``, like the modules built on it
(``mission_wire``: items on the wire; ``mission_transfer``: upload, download, clear, set
current; ``vehicle_commands``: COMMAND_LONG, arm, modes, start; ``mission_follow``: watching a
mission fly): it shows that a GCS reading only the specs can drive the vehicle. The functions
take a pymavlink connection (``connect``) and raise ``MavlinkError`` subclasses with a
readable message on refusal or timeout.

Protocol choices (mavlink.io unless said otherwise):

- Identity: system 255, component 190 (MAV_COMP_ID_MISSIONPLANNER), the usual GCS ids. A GCS
  HEARTBEAT (MAV_TYPE_GCS) goes out every second while any function waits, so the vehicle's
  GCS failsafe (FS_GCS_ENABLE) sees a live ground station.
- ``connect`` waits for a HEARTBEAT of MAV_TYPE_SUBMARINE and targets its sender; messages from
  other systems, and mission messages addressed to another GCS, are ignored.
- The reason of a refusal is the vehicle's STATUSTEXT at WARNING or worse (``refusal_reason``);
  MAVLink 2 chunked STATUSTEXTs are joined.
"""
from __future__ import annotations

import time
from collections import deque
from dataclasses import dataclass

import autopilot.protocol.mavlink_dialect  # noqa: F401  (MAVLink 2, before mavutil)
from pymavlink import mavutil  # noqa: E402

from autopilot.protocol.signing import setup_signing  # noqa: E402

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


def for_us(conn, m) -> bool:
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


def receive(conn, types, timeout_s: float):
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


def wait_text(conn, prefixes: tuple[str, ...], timeout_s: float) -> str | None:
    """The first STATUSTEXT from the vehicle that starts with one of ``prefixes`` within
    ``timeout_s`` (None: none came)."""
    st = _state(conn)
    seen = len(st.texts)
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        receive(conn, ("STATUSTEXT",), min(0.2, max(0.0, deadline - time.monotonic())))
        for _, _, text in list(st.texts)[seen:]:
            if text.startswith(prefixes):
                return text
        seen = len(st.texts)
    return None


def connect(url: str = DEFAULT_URL, timeout: float = 10.0, source_system: int = GCS_SYSTEM,
            source_component: int = GCS_COMPONENT, on_text=None, signing_key: bytes | None = None):
    """Open ``url`` (pymavlink syntax: udpin:HOST:PORT, udpout:..., tcp:...) and wait for a
    submarine's HEARTBEAT; the connection then targets that vehicle. With ``signing_key``
    everything sent is signed and unsigned input refused (MAVLink 2 signing)."""
    try:
        conn = mavutil.mavlink_connection(url, source_system=source_system,
                                          source_component=source_component)
    except OSError as e:
        raise MavlinkError(f"cannot open {url}: {e.strerror or e} (another ground station on "
                           "that port? choose another with --connect)") from None
    if signing_key is not None:
        setup_signing(conn, signing_key, time.time())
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


def refusal_reason(conn, since: float | None = None) -> str:
    """'; text' of the STATUSTEXTs at WARNING or worse (since ``since``), or ''."""
    texts = [t for (ts, sev, t) in _state(conn).texts
             if sev <= mavlink.MAV_SEVERITY_WARNING and (since is None or ts >= since)]
    return ("; " + " / ".join(texts[-3:])) if texts else ""
