"""``rov-mission signing setup | remove``: install a MAVLink 2 signing key on the vehicle and in a
key file, or take it off, as MAVProxy's ``signing setup`` / ``signing remove`` do.

The vehicle takes SETUP_SIGNING only while disarmed and, once it signs, only signed with the
key it holds (autopilot/mavlink/signing.py): ``remove`` and a key change therefore connect with
``--signing-key`` (the key in force). The key file is this project's JSON (``{"key": HEX}``),
written atomically with mode 0600; every ``rov-mission`` command then takes it as
``--signing-key FILE``. A passphrase makes the key MAVProxy and QGroundControl make from it
(SHA-256 of the text), so the same passphrase typed there signs the same way.
"""
from __future__ import annotations

import json
import os
import tempfile
import time
from pathlib import Path

from autopilot.protocol.signing import key_from_passphrase, send_key
from gcs_scripts import mission_client as mc

KEY_BYTES = 32
ANSWER_S = 3.0            # the vehicle answers SETUP_SIGNING with a STATUSTEXT at once


def write_key_file(path: Path, key: bytes | None) -> None:
    """``{"key": HEX}`` (None: ``null``, signing off) at ``path``: temp file, fsync, rename;
    readable by its owner only (it is a secret)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        os.fchmod(fd, 0o600)
        with os.fdopen(fd, "w") as f:
            json.dump({"key": None if key is None else key.hex()}, f)
            f.write("\n")
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _answer(conn, expected: str) -> None:
    """The vehicle's STATUSTEXT for our SETUP_SIGNING: ``expected`` or its refusal."""
    text = mc.wait_text(conn, (expected, "ERROR"), ANSWER_S)
    if text is None:
        raise mc.MavlinkError(f"no answer to SETUP_SIGNING within {ANSWER_S:g} s (is the "
                              "vehicle signing with another key? pass it with --signing-key)")
    if not text.startswith(expected):
        raise mc.MavlinkError(f"SETUP_SIGNING refused: {text}")


def setup(conn, key_file: Path, passphrase: str | None) -> str:
    """A new key (from ``passphrase``, else random) on the vehicle, then in ``key_file``."""
    key = key_from_passphrase(passphrase) if passphrase is not None else os.urandom(KEY_BYTES)
    send_key(conn, key, time.time())
    _answer(conn, "Signing on")
    write_key_file(key_file, key)
    return key.hex()


def remove(conn, key_file: Path | None) -> None:
    """Signing off on the vehicle (all-zero key); the key file, if named, says so too."""
    send_key(conn, None, time.time())
    conn.disable_signing()         # its answer comes unsigned (as MAVProxy's signing remove)
    _answer(conn, "Signing off")
    if key_file is not None:
        write_key_file(key_file, None)
