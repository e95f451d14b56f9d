"""MAVLink 2 signing on the vehicle's ground-station link, as ArduPilot does it
(libraries/GCS_MAVLink/GCS_Signing.cpp): SETUP_SIGNING sets the secret key and the initial
timestamp, only while disarmed; an all-zero key switches signing off. Once a key is set, every
message received unsigned, wrongly signed or replayed is dropped (counted) except RADIO_STATUS
and RADIO, which a telemetry radio sends unsigned; and everything the vehicle sends is signed.

Key and timestamp persist in the autopilot's ``--state`` folder (``signing.json``, 0600,
written atomically). The timestamp is saved every ``SAVE_PERIOD_S`` and at shutdown, and on
start the vehicle's timestamp is the saved one plus ``RESTART_ADVANCE`` (ArduPilot adds one
minute; we add the save period too, so that nothing heard between the last save and a crash
can be replayed after it), and never below the wall clock's.

Replay protection follows the MAVLink C library (mavlink_signature_check), not pymavlink's
``check_signature``: the hash is checked before the stream's timestamp is touched, so a forged
packet cannot push a stream's timestamp ahead and lock its real sender out. A stream is
(link id, sysid, compid); its timestamps must increase; a new stream may be at most one minute
behind the vehicle's timestamp; at most ``MAX_STREAMS`` streams are kept.
"""
from __future__ import annotations

import hashlib
import json
import time
from pathlib import Path

from autopilot.core.persist import write_atomic
from autopilot.protocol.signing import (KEY_BYTES, NEW_STREAM_WINDOW, TICKS_PER_S,
                                        UNSIGNED_ALLOWED, frame_signature, is_zero_key,
                                        key_from_hex, signature_matches, timestamp_at)

KEY_FILE_NAME = "signing.json"
KEY_FILE_FORMAT = "osmc-rov signing key"
SAVE_PERIOD_S = 30.0                              # ArduPilot's save_signing_timestamp period
RESTART_ADVANCE = int((60 + SAVE_PERIOD_S) * TICKS_PER_S)
MAX_STREAMS = 16                                  # MAVLINK_MAX_SIGNING_STREAMS
SEVERITY_WARNING = 4
SEVERITY_INFO = 6
REFUSED_WHEN_ARMED = "ERROR: Won't setup signing when armed"     # ArduPilot's words
FAILED_TO_SAVE = "ERROR: Failed to save signing key"


class KeyFile:
    """``signing.json``: {"format", "version", "key": 64 hex digits or null (signing switched
    off on purpose: deploy/install.sh then leaves it alone), "timestamp": 10 us since 2015}."""

    def __init__(self, path: Path):
        self.path = Path(path)

    def load(self) -> tuple[bytes | None, int] | None:
        """(key or None, timestamp); None without a file. ValueError names a broken file."""
        if not self.path.exists():
            return None
        try:
            data = json.loads(self.path.read_text())
            key = None if data["key"] is None else key_from_hex(data["key"])
            stamp = int(data.get("timestamp", 0))
        except (OSError, ValueError, KeyError, TypeError, AttributeError) as exc:
            raise ValueError(f"{self.path}: not a signing key file ({exc}); fix it, or delete "
                             "it and send the vehicle a key again") from None
        return key, max(0, stamp)

    def save(self, key: bytes | None, stamp: int) -> None:
        write_atomic(self.path, json.dumps({
            "format": KEY_FILE_FORMAT, "version": 1,
            "key": None if key is None else bytes(key).hex(), "timestamp": int(stamp)}) + "\n")


class StreamTable:
    """The last timestamp of each signing stream (link id, sysid, compid), bounded."""

    def __init__(self, size: int = MAX_STREAMS):
        self.size = size
        self.last: dict[tuple[int, int, int], int] = {}

    def admit(self, stream: tuple[int, int, int], stamp: int, own: int) -> bool:
        """Take ``stamp`` for ``stream`` (a correctly signed packet) if it is not a replay."""
        last = self.last.get(stream)
        if last is not None:
            if stamp <= last:
                return False
        elif stamp + NEW_STREAM_WINDOW < own:
            return False
        elif len(self.last) >= self.size and not self._evict(own):
            return False
        self.last[stream] = stamp
        return True

    def _evict(self, own: int) -> bool:
        """Forget the stalest stream if a replay of it would be refused anyway (older than
        the new-stream window): then a table full of live streams refuses, as the C library."""
        stream = min(self.last, key=self.last.get)
        if self.last[stream] + NEW_STREAM_WINDOW >= own:
            return False
        del self.last[stream]
        return True


def key_id(key: bytes) -> str:
    """A short name of a key (not the key): the first 8 hex digits of its SHA-256."""
    return hashlib.sha256(bytes(key)).hexdigest()[:8]


class VehicleSigning:
    """The signing state of the ground-station link. ``mav`` is the pymavlink object the link
    packs with: its ``signing`` holds the key and the vehicle's timestamp, which pymavlink
    advances by one per packet sent and ``poll`` keeps at or above the wall clock."""

    def __init__(self, mav, key_file: KeyFile | None = None, clock=time.time):
        self.mav = mav
        self.key_file = key_file
        self.clock = clock
        self.key: bytes | None = None
        self.streams = StreamTable()
        self.counts = {"accepted": 0, "unsigned_allowed": 0, "unsigned_refused": 0,
                       "bad_signature": 0, "replay_refused": 0, "save_errors": 0}
        self.saved_at = clock()
        loaded = key_file.load() if key_file is not None else None
        if loaded is not None and loaded[0] is not None:
            self._apply(loaded[0], loaded[1] + RESTART_ADVANCE)
            self.flush()            # a second crash must not reuse this run's timestamps

    @property
    def active(self) -> bool:
        return self.key is not None

    @property
    def timestamp(self) -> int:
        return self.mav.signing.timestamp

    def _apply(self, key: bytes | None, stamp: int) -> None:
        sig = self.mav.signing
        self.key = key
        self.streams = StreamTable()
        sig.secret_key = key
        sig.sign_outgoing = key is not None
        sig.link_id = 0
        sig.timestamp = max(stamp, timestamp_at(self.clock()))

    # ------------------------------------------------------------------ messages in
    def accept(self, msg) -> bool:
        """May ``msg`` (decoded, not BAD_DATA) go on to the vehicle? Always without a key."""
        if self.key is None:
            return True
        frame = msg.get_msgbuf()
        sig = frame_signature(frame)
        if sig is None:
            allowed = msg.get_msgId() in UNSIGNED_ALLOWED
            self._count("unsigned_allowed" if allowed else "unsigned_refused")
            return allowed
        if not signature_matches(self.key, frame):
            return self._count("bad_signature")
        link_id, stamp = sig
        stream = (link_id, msg.get_srcSystem(), msg.get_srcComponent())
        if not self.streams.admit(stream, stamp, self.timestamp):
            return self._count("replay_refused")
        self.mav.signing.timestamp = max(self.timestamp, stamp)
        self.counts["accepted"] += 1
        return True

    def _count(self, what: str) -> bool:
        self.counts[what] += 1
        return False

    def handle_setup(self, msg, armed: bool) -> tuple[str, int]:
        """SETUP_SIGNING addressed to us: (text, severity) for the STATUSTEXT that answers
        (at most 50 characters: one STATUSTEXT).
        It arrived through ``accept``: once signing is on, only signed with the current key."""
        if armed:
            return REFUSED_WHEN_ARMED, SEVERITY_WARNING
        key = bytes(msg.secret_key)[:KEY_BYTES]
        new = None if len(key) < KEY_BYTES or is_zero_key(key) else key
        stamp = max(int(msg.initial_timestamp), timestamp_at(self.clock()))
        if self.key_file is not None:
            try:
                self.key_file.save(new, stamp)
            except OSError:
                self.counts["save_errors"] += 1
                return FAILED_TO_SAVE, SEVERITY_WARNING
        self._apply(new, stamp)
        self.saved_at = self.clock()
        where = "" if self.key_file is not None else ", not saved: no --state"
        if new is None:
            return f"Signing off{where}", SEVERITY_INFO
        return f"Signing on (key {key_id(new)}){where}", SEVERITY_INFO

    # ------------------------------------------------------------------ the clock and saving
    def poll(self) -> None:
        """Once a loop: the timestamp follows the wall clock (never back), saved every
        ``SAVE_PERIOD_S``."""
        if self.key is None:
            return
        now = self.clock()
        self.mav.signing.timestamp = max(self.timestamp, timestamp_at(now))
        if abs(now - self.saved_at) >= SAVE_PERIOD_S:
            self.flush()

    def flush(self) -> None:
        """Save the timestamp now (periodically and at shutdown)."""
        self.saved_at = self.clock()
        if self.key is None or self.key_file is None:
            return
        try:
            self.key_file.save(self.key, self.timestamp)
        except OSError:
            self.counts["save_errors"] += 1
