"""MAVLink 2 message signing, the wire side (mavlink.io "Message Signing"): the 32-byte secret
key, the 48-bit timestamp in 10 us steps since 2015-01-01 00:00 UTC, the 13-byte signature
(link id, timestamp, the first 6 bytes of SHA-256(key + header + payload + CRC + link id +
timestamp)), and the keys ground stations make from a passphrase. No clock (the caller passes
the time) and no vehicle logic: the vehicle's side is autopilot/mavlink/signing.py; this module
is also what a ground-station script imports to sign (``setup_signing``, ``read_key``).

Keys as ground stations hold them:
- MAVProxy ``signing setup PASSPHRASE`` / ``signing key PASSPHRASE``: SHA-256 of the passphrase.
- QGroundControl: SHA-256 of the UTF-8 passphrase typed in (its MAVLink signing key field),
  or, in the builds with a signing-keys page, also the raw key as 64 hex characters.
- this project's key file (``signing.json`` in the autopilot's ``--state`` folder, written by
  the vehicle or by deploy/install.sh): ``{"key": "<64 hex>", "timestamp": <int>}``.
"""
from __future__ import annotations

import hashlib
import json
from pathlib import Path

EPOCH_2015_UNIX_S = 1420070400          # 2015-01-01 00:00:00 UTC
TICKS_PER_S = 100_000                   # the timestamp counts 10 us steps
KEY_BYTES = 32
SIGNATURE_LEN = 13                      # link id (1) + timestamp (6) + hash (6)
IFLAG_SIGNED = 0x01                     # MAVLINK_IFLAG_SIGNED in incompat_flags
MAGIC_V2 = 0xFD
NEW_STREAM_WINDOW = 60 * TICKS_PER_S    # a new stream may be at most 1 min behind us
MSG_ID_RADIO_STATUS = 109
MSG_ID_RADIO = 166
# What ArduPilot takes unsigned on a signed link (GCS_Signing.cpp, accept_unsigned_callback):
# the telemetry radio's own reports, which the radio cannot sign.
UNSIGNED_ALLOWED = frozenset({MSG_ID_RADIO_STATUS, MSG_ID_RADIO})


def timestamp_at(unix_s: float) -> int:
    """The signing timestamp of a wall-clock time (0 before 2015: a clock never set)."""
    return max(0, int((unix_s - EPOCH_2015_UNIX_S) * TICKS_PER_S))


def key_from_passphrase(passphrase: str) -> bytes:
    """The key MAVProxy's ``signing setup`` and QGroundControl make from a passphrase."""
    return hashlib.sha256(passphrase.encode("utf-8")).digest()


def key_from_hex(text: str) -> bytes:
    key = bytes.fromhex(text.strip())
    if len(key) != KEY_BYTES:
        raise ValueError(f"a signing key is {KEY_BYTES} bytes ({2 * KEY_BYTES} hex digits), "
                         f"not {len(key)}")
    return key


def key_from_file(path: Path) -> bytes | None:
    """The key in a key file: this project's JSON (``key`` null: signing switched off, None)
    or a file holding just the 64 hex digits."""
    text = Path(path).read_text()
    if text.lstrip().startswith("{"):
        data = json.loads(text)
        return None if data.get("key") is None else key_from_hex(data["key"])
    return key_from_hex(text)


def read_key(spec: str) -> bytes:
    """``FILE`` (a key file, above) or ``HEX`` (64 hex digits): what ``--signing-key`` takes."""
    path = Path(spec)
    key = key_from_file(path) if path.is_file() else key_from_hex(spec)
    if key is None:
        raise ValueError(f"{spec}: the key file says signing is off")
    return key


def is_zero_key(key) -> bool:
    """An all-zero key: SETUP_SIGNING's "switch signing off"."""
    return not any(key)


def frame_signature(frame: bytes) -> tuple[int, int] | None:
    """(link id, timestamp) of a signed MAVLink 2 frame; None for an unsigned one (MAVLink 1
    or the flag clear)."""
    if len(frame) < 10 + 2 + SIGNATURE_LEN or frame[0] != MAGIC_V2:
        return None
    if not frame[2] & IFLAG_SIGNED:
        return None
    sig = frame[-SIGNATURE_LEN:]
    return sig[0], int.from_bytes(sig[1:7], "little")


def signature_matches(key: bytes, frame: bytes) -> bool:
    """Is the frame's 6-byte hash the one ``key`` gives? (Check ``frame_signature`` first.)"""
    return hashlib.sha256(bytes(key) + bytes(frame[:-6])).digest()[:6] == bytes(frame[-6:])


def setup_signing(conn, key: bytes, unix_s: float, link_id: int = 0,
                  allowed=UNSIGNED_ALLOWED) -> None:
    """Sign everything a pymavlink connection (``mavutil.mavlink_connection``) sends with
    ``key``, and refuse what it receives unsigned or wrongly signed except ``allowed``."""
    conn.setup_signing(bytes(key), sign_outgoing=True,
                       allow_unsigned_callback=lambda _mav, msg_id: msg_id in allowed,
                       initial_timestamp=timestamp_at(unix_s), link_id=link_id)


def send_key(conn, key: bytes | None, unix_s: float) -> None:
    """SETUP_SIGNING to the connection's target: install ``key`` (None: all zeros, switch
    signing off), as MAVProxy's ``signing setup`` / ``signing remove`` do. The vehicle takes it
    only while disarmed and, once it signs, only signed with the key it holds."""
    secret = list(bytes(KEY_BYTES) if key is None else bytes(key))
    stamp = 0 if key is None else timestamp_at(unix_s)
    conn.mav.setup_signing_send(conn.target_system, conn.target_component, secret, stamp)
