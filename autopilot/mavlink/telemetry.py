"""Telemetry to the ground station: HEARTBEAT and the message streams, with their rates.

Pure: the caller passes the time (seconds, one time base for every rate) and a ``Snapshot`` of
the vehicle; ``due`` returns the pymavlink message objects to send now, the caller packs them.

Default rates (Hz) and the REQUEST_DATA_STREAM group of each message (ArduPilot's GCS_MAVLink
stream tables; ArduSub adds NAMED_VALUE_FLOAT to EXTENDED_STATUS):

    HEARTBEAT 1, HOME_POSITION 0.2                             in no group
    SYS_STATUS 1, MISSION_CURRENT 1, NAV_CONTROLLER_OUTPUT 4, GPS_RAW_INT 1,
      EXTENDED_SYS_STATE 1,
      NAMED_VALUE_FLOAT "CUR_SPD"/"CUR_DIR"/"SATURATN" 1      EXTENDED_STATUS
    GLOBAL_POSITION_INT 5, LOCAL_POSITION_NED 5                POSITION
    ATTITUDE 10, ATTITUDE_QUATERNION 10                        EXTRA1

GPS_RAW_INT is in EXTENDED_STATUS as ArduPilot's MSG_GPS_RAW (GCS_Common.cpp, ArduSub's
GCS_MAVLink_Sub.cpp). ArduPilot streams ATTITUDE_QUATERNION and EXTENDED_SYS_STATE in no group
(only on SET_MESSAGE_INTERVAL / REQUEST_MESSAGE): here they go with EXTRA1 (beside ATTITUDE)
and EXTENDED_STATUS so MAVSDK's attitude_quaternion and in_air and QGC's landed state work
without a request; SET_MESSAGE_INTERVAL -1 turns either off.
    VFR_HUD 4                                                  EXTRA2
    BATTERY_STATUS 1                                           EXTRA3
    SCALED_PRESSURE 2, SCALED_PRESSURE2 2                      RAW_SENSORS
    SERVO_OUTPUT_RAW 4, RC_CHANNELS 4                          RC_CHANNELS
    ESC_STATUS 10, ESC_INFO 1                                  EXTRA3
    DISTANCE_SENSOR 1, RANGEFINDER 1                           EXTRA3

DISTANCE_SENSOR and RANGEFINDER are in ArduSub's STREAM_EXTRA3 (ArduSub/GCS_Mavlink.cpp,
MSG_RANGEFINDER and MSG_DISTANCE_SENSOR beside MSG_BATTERY_STATUS), so at that group's rate;
sent only while the DVL's range to the bottom is healthy (telemetry_messages.py).

SCALED_PRESSURE2 is the external pressure sensor, the depth sensor (ArduSub's second barometer,
a Bar30: MSG_SCALED_PRESSURE2 in ArduPilot's STREAM_RAW_SENSORS beside SCALED_PRESSURE, at its
rate): the absolute pressure it reads and the water temperature, both from HIL_SENSOR (or the
sensor board). No SCALED_PRESSURE3: ArduSub sends it for a third barometer or its temperature
sensor (GCS_MAVLink_Sub.cpp ``send_scaled_pressure3``, a TSYS01), and this vehicle has neither.

Each message is encoded by autopilot/mavlink/telemetry_messages.py (ESC_STATUS and ESC_INFO,
BATTERY_STATUS and the other choices are described there).

Rate changes (mavlink.io "Message Interval" / "Message Rates"): MAV_CMD_SET_MESSAGE_INTERVAL
(``set_interval``: interval_us -1 disables, 0 restores the default, which is the group's rate:
the table's until a REQUEST_DATA_STREAM sets it, as ArduPilot's SRn_ rates) and the legacy
REQUEST_DATA_STREAM (``handle``: start_stop 0 or rate 0 stops a group, ALL means every group;
as in ArduPilot, a stream request replaces the per-message intervals of its group). HEARTBEAT
belongs to no group and cannot be disabled. A clock that jumps back (a new SITL run) restarts
the schedule.
"""
from __future__ import annotations

import hashlib
import math
from typing import Callable

from autopilot.mavlink.gcs_link import addressed_to
from autopilot.mavlink.telemetry_messages import (  # noqa: F401  (re-exported for the surface)
    ATTITUDE, ATTITUDE_QUATERNION, AUTOPILOT_VERSION, BATTERY_STATUS, GPS_RAW_INT, DEFAULT_CAPABILITIES, ESC_INFO, ESC_STATUS,
    DISTANCE_SENSOR, RANGEFINDER,
    EXTENDED_SYS_STATE, GLOBAL_POSITION_INT, HEARTBEAT, HOME_POSITION, LOCAL_POSITION_NED,
    MISSION_CURRENT, NAMED_VALUE_FLOAT, NAV_CONTROLLER_OUTPUT, SCALED_PRESSURE, SCALED_PRESSURE2,
    RC_CHANNELS, SERVO_OUTPUT_RAW, SYS_STATUS, VFR_HUD, MessageBuilder, NavOutput, SensorStatus,
    Snapshot, statustext)
from autopilot.model import finite
from autopilot.protocol.mavlink_dialect import mavlink

# message id -> (default rate Hz or None for off, REQUEST_DATA_STREAM group or None)
STREAMS: dict[int, tuple[float | None, int | None]] = {
    HEARTBEAT: (1.0, None),
    SYS_STATUS: (1.0, mavlink.MAV_DATA_STREAM_EXTENDED_STATUS),
    ATTITUDE: (10.0, mavlink.MAV_DATA_STREAM_EXTRA1),
    ATTITUDE_QUATERNION: (10.0, mavlink.MAV_DATA_STREAM_EXTRA1),
    GPS_RAW_INT: (1.0, mavlink.MAV_DATA_STREAM_EXTENDED_STATUS),
    GLOBAL_POSITION_INT: (5.0, mavlink.MAV_DATA_STREAM_POSITION),
    LOCAL_POSITION_NED: (5.0, mavlink.MAV_DATA_STREAM_POSITION),
    VFR_HUD: (4.0, mavlink.MAV_DATA_STREAM_EXTRA2),
    SCALED_PRESSURE: (2.0, mavlink.MAV_DATA_STREAM_RAW_SENSORS),
    SCALED_PRESSURE2: (2.0, mavlink.MAV_DATA_STREAM_RAW_SENSORS),
    SERVO_OUTPUT_RAW: (4.0, mavlink.MAV_DATA_STREAM_RC_CHANNELS),
    RC_CHANNELS: (4.0, mavlink.MAV_DATA_STREAM_RC_CHANNELS),
    MISSION_CURRENT: (1.0, mavlink.MAV_DATA_STREAM_EXTENDED_STATUS),
    NAV_CONTROLLER_OUTPUT: (4.0, mavlink.MAV_DATA_STREAM_EXTENDED_STATUS),
    NAMED_VALUE_FLOAT: (1.0, mavlink.MAV_DATA_STREAM_EXTENDED_STATUS),
    BATTERY_STATUS: (1.0, mavlink.MAV_DATA_STREAM_EXTRA3),
    HOME_POSITION: (0.2, None),
    EXTENDED_SYS_STATE: (1.0, mavlink.MAV_DATA_STREAM_EXTENDED_STATUS),
    ESC_STATUS: (10.0, mavlink.MAV_DATA_STREAM_EXTRA3),
    ESC_INFO: (1.0, mavlink.MAV_DATA_STREAM_EXTRA3),
    DISTANCE_SENSOR: (1.0, mavlink.MAV_DATA_STREAM_EXTRA3),
    RANGEFINDER: (1.0, mavlink.MAV_DATA_STREAM_EXTRA3),
}
DATA_STREAM_GROUPS = (mavlink.MAV_DATA_STREAM_RAW_SENSORS, mavlink.MAV_DATA_STREAM_EXTENDED_STATUS,
                      mavlink.MAV_DATA_STREAM_RC_CHANNELS, mavlink.MAV_DATA_STREAM_RAW_CONTROLLER,
                      mavlink.MAV_DATA_STREAM_POSITION, mavlink.MAV_DATA_STREAM_EXTRA1,
                      mavlink.MAV_DATA_STREAM_EXTRA2, mavlink.MAV_DATA_STREAM_EXTRA3)
REQUESTABLE = frozenset(STREAMS) | {AUTOPILOT_VERSION}

_EPS = 1e-9


def stable_uid(name: str = "osmc-rov", sysid: int = 1) -> int:
    """A 64-bit id that stays the same across runs for one vehicle name and system id."""
    return int.from_bytes(hashlib.sha256(f"{name}:{sysid}".encode()).digest()[:8], "big") or 1


def sw_version(version: str = "0.1.0", kind: int = mavlink.FIRMWARE_VERSION_TYPE_DEV) -> int:
    """AUTOPILOT_VERSION.flight_sw_version: major<<24 | minor<<16 | patch<<8 | type (the
    encoding QGroundControl decodes in InitialConnectStateMachine)."""
    parts = [int(p) if p.isdigit() else 0 for p in version.split(".")[:3]]
    parts += [0] * (3 - len(parts))
    return (parts[0] & 0xFF) << 24 | (parts[1] & 0xFF) << 16 | (parts[2] & 0xFF) << 8 | kind


def _package_version() -> str:
    try:
        from importlib.metadata import version
        return version("osmc-rov")
    except Exception:       # not installed: a source checkout
        return "0.0.0"


class Telemetry:
    def __init__(self, mav, sysid: int = 1, compid: int = 1,
                 capabilities: int = DEFAULT_CAPABILITIES, version: str | None = None,
                 uid: int | None = None, git_hash: str = ""):
        self.mav = mav
        self.sysid, self.compid = sysid, compid
        self.capabilities = capabilities
        self.flight_sw_version = sw_version(version or _package_version())
        self.uid = uid if uid is not None else stable_uid(sysid=sysid)
        self.git_hash = git_hash
        # per message: the group's interval (the table's, then REQUEST_DATA_STREAM's) and the
        # SET_MESSAGE_INTERVAL override, None meaning disabled
        self._stream = {m: (None if hz is None else 1.0 / hz) for m, (hz, _) in STREAMS.items()}
        self._override: dict[int, float | None] = {}   # set by SET_MESSAGE_INTERVAL
        self._next: dict[int, float | None] = {m: None for m in STREAMS}
        self._earliest = -math.inf
        self._last_now = -math.inf
        self._oneshot: list[int] = []
        self._snapshot: Snapshot | None = None
        self._snapshot_of: Callable[[], Snapshot] | None = None   # a quiet tick's, unbuilt
        self._statustext_id = 0
        self.messages = MessageBuilder(mav)
    # ------------------------------------------------------------------ rates
    def interval_s(self, msg_id: int) -> float | None:
        """The interval in force (s), None when disabled. KeyError if not a stream."""
        if msg_id in self._override:
            return self._override[msg_id]
        return self._stream[msg_id]

    def interval_us(self, msg_id: int) -> int:
        """MESSAGE_INTERVAL.interval_us: -1 disabled, 0 not available, > 0 the interval."""
        if msg_id not in STREAMS:
            return 0
        iv = self.interval_s(msg_id)
        return -1 if iv is None else max(1, int(round(iv * 1e6)))

    def set_interval(self, msg_id: int, interval_us: float) -> bool:
        """MAV_CMD_SET_MESSAGE_INTERVAL: -1 disable, 0 default, > 0 interval (us). False if
        the message cannot be streamed or the interval is invalid (HEARTBEAT cannot be
        disabled: the connection depends on it)."""
        if msg_id not in STREAMS or not finite(interval_us):
            return False
        if interval_us == 0:
            self._override.pop(msg_id, None)
        elif interval_us == -1:
            if msg_id == HEARTBEAT:
                return False
            self._override[msg_id] = None
        elif interval_us > 0:
            self._override[msg_id] = interval_us * 1e-6
        else:
            return False
        self._reschedule(msg_id)
        return True

    def set_stream_rate(self, stream_id: int, rate_hz: float) -> None:
        """REQUEST_DATA_STREAM for one group (or MAV_DATA_STREAM_ALL): 0 stops it."""
        groups = DATA_STREAM_GROUPS if stream_id == mavlink.MAV_DATA_STREAM_ALL else (stream_id,)
        interval = 1.0 / rate_hz if rate_hz > 0 else None
        for msg_id, (_, group) in STREAMS.items():
            if group in groups:
                self._stream[msg_id] = interval
                self._override.pop(msg_id, None)
                self._reschedule(msg_id)

    def request(self, msg_id: int) -> None:
        """Send ``msg_id`` once on the next ``due`` (e.g. HOME_POSITION after a new home)."""
        if msg_id in REQUESTABLE and msg_id not in self._oneshot:
            self._oneshot.append(msg_id)
            self._earliest = -math.inf

    def _reschedule(self, msg_id: int) -> None:
        self._next[msg_id] = None       # due at the next call
        self._earliest = -math.inf

    # ------------------------------------------------------------------ protocol interface
    def handle(self, msg, now_s: float) -> list:
        """REQUEST_DATA_STREAM (legacy; no answer is defined)."""
        if msg.get_type() != "REQUEST_DATA_STREAM":
            return []
        if not addressed_to(msg, self.sysid, self.compid):
            return []
        if msg.start_stop == 0:
            self.set_stream_rate(msg.req_stream_id, 0)
        elif msg.start_stop == 1:
            self.set_stream_rate(msg.req_stream_id, msg.req_message_rate)
        return []

    @property
    def last_snapshot(self) -> Snapshot | None:
        """The last tick's snapshot (a quiet tick's is built here, when first asked for)."""
        if self._snapshot_of is not None:
            self._snapshot, self._snapshot_of = self._snapshot_of(), None
        return self._snapshot

    def quiet(self, now_s: float, snapshot_of: Callable[[], Snapshot]) -> bool:
        """True when nothing is due at ``now_s`` (what ``due`` would find): the tick's snapshot
        is then built only if asked for. Most ticks are quiet: the streams run at a few Hz."""
        if self._oneshot or not self._last_now - _EPS <= now_s < self._earliest - _EPS:
            return False
        self._last_now = now_s
        self._snapshot_of = snapshot_of
        return True

    def due(self, now_s: float, snapshot: Snapshot) -> list:
        """The messages due at ``now_s`` (each stream on its own interval, one time base)."""
        self._snapshot, self._snapshot_of = snapshot, None
        if now_s < self._last_now - _EPS:        # the clock restarted (a new SITL run)
            self._next = dict.fromkeys(STREAMS)
            self._earliest = -math.inf
        self._last_now = now_s
        if now_s < self._earliest - _EPS:
            return []
        out: list = []
        for msg_id in self._oneshot:
            out.extend(self.build_all(msg_id, snapshot))
        self._oneshot = []
        earliest = math.inf
        for msg_id in STREAMS:
            iv = self.interval_s(msg_id)
            if iv is None:
                continue
            nxt = self._next[msg_id]
            if nxt is None or now_s >= nxt - _EPS:
                out.extend(self.build_all(msg_id, snapshot))
                if nxt is None or now_s - nxt > iv:
                    nxt = now_s                 # late by more than an interval: no bursts
                nxt += iv
                self._next[msg_id] = nxt
            earliest = min(earliest, nxt)
        self._earliest = earliest
        return out

    # ------------------------------------------------------------------ builders
    def build(self, msg_id: int, snapshot: Snapshot | None = None):
        """One message (the first, for NAMED_VALUE_FLOAT) or None if it cannot be built."""
        msgs = self.build_all(msg_id, snapshot)
        return msgs[0] if msgs else None

    def build_all(self, msg_id: int, snapshot: Snapshot | None = None) -> list:
        """Every message for ``msg_id`` (NAMED_VALUE_FLOAT is CUR_SPD and CUR_DIR); [] when it
        cannot be built now (no estimate, no home, ...) or is not known."""
        if msg_id == AUTOPILOT_VERSION:
            return [self.autopilot_version()]
        snap = snapshot if snapshot is not None else self.last_snapshot
        if snap is None:
            return []
        msg = self.messages.build(msg_id, snap)
        if msg is None:
            return []
        return msg if isinstance(msg, list) else [msg]

    def statustext(self, text: str, severity: int = mavlink.MAV_SEVERITY_INFO) -> list:
        if len(text.encode("utf-8", "replace")) > 50:
            self._statustext_id = self._statustext_id % 0xFFFF + 1
        return statustext(self.mav, text, severity, self._statustext_id)

    def autopilot_version(self):
        custom = list(self.git_hash.encode("ascii", "replace")[:8].ljust(8, b"\0"))
        return self.mav.autopilot_version_encode(
            self.capabilities, self.flight_sw_version, 0, 0, 0, custom, [0] * 8, [0] * 8,
            0, 0, self.uid, [0] * 18)


class GcsHeartbeatMonitor:
    """Age of the last HEARTBEAT from the ground station, for the GCS failsafe. ``gcs_sysid``
    names it (ArduSub's SYSID_MYGCS: its heartbeat counts, whatever its MAV_TYPE, as in
    ArduPilot's ``handle_heartbeat``); None accepts any MAV_TYPE_GCS heartbeat. ``seen``: other
    traffic from that GCS that counts as a heartbeat (ArduSub: MANUAL_CONTROL)."""

    def __init__(self, gcs_sysid: int | None = None):
        self.gcs_sysid = gcs_sysid
        self.last_s: float | None = None

    def handle(self, msg, now_s: float) -> list:
        if msg.get_type() != "HEARTBEAT":
            return []
        if (msg.get_srcSystem() == self.gcs_sysid if self.gcs_sysid is not None
                else msg.type == mavlink.MAV_TYPE_GCS):
            self.seen(now_s)
        return []

    def seen(self, now_s: float) -> None:
        self.last_s = now_s

    def age(self, now_s: float) -> float | None:
        return None if self.last_s is None else max(0.0, now_s - self.last_s)
