"""MAVLink 2 signing on the ground-station link (autopilot/mavlink/signing.py), over real UDP
sockets on 127.0.0.1: a pymavlink ground station with the key is heard, unsigned, wrongly
signed and replayed messages are not, the key and the timestamp survive a restart, and what
the vehicle sends is signed."""
import json
import stat
import time

import pytest

import autopilot.protocol.mavlink_dialect  # noqa: F401  (MAVLink 2)
from pymavlink import mavutil  # noqa: E402

from autopilot.mavlink.gcs_link import GcsLink
from autopilot.mavlink.signing import (KEY_FILE_NAME, MAX_STREAMS, REFUSED_WHEN_ARMED,
                                       RESTART_ADVANCE, StreamTable, VehicleSigning)
from autopilot.protocol import signing as wire

KEY = wire.key_from_passphrase("correct horse battery staple")
OTHER_KEY = wire.key_from_passphrase("not the key")


class Clock:
    def __init__(self, t: float = 1.75e9):
        self.t = t

    def __call__(self) -> float:
        return self.t


def _client(gcs: GcsLink):
    port = gcs.sock.getsockname()[1]
    conn = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=255,
                                      source_component=190)
    conn.target_system, conn.target_component = 1, 1
    return conn


def _packet(conn, msg) -> bytes:
    return msg.pack(conn.mav)


def _arm(conn) -> bytes:
    return _packet(conn, conn.mav.command_long_encode(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0))


def _read(gcs: GcsLink, settle_s: float = 0.05) -> list:
    time.sleep(settle_s)
    return [m for m in gcs.read() if m.get_type() != "HEARTBEAT"]


def _setup(gcs: GcsLink, key=KEY, armed=False) -> tuple[str, int]:
    msg = gcs.mav.setup_signing_encode(1, 1, list(key), wire.timestamp_at(gcs.signing.clock()))
    return gcs.signing.handle_setup(msg, armed)


@pytest.fixture()
def link(tmp_path):
    clock = Clock()
    gcs = GcsLink(peers=[], state_dir=tmp_path, clock=clock)
    conn = _client(gcs)
    yield gcs, conn, clock
    conn.close()
    gcs.close()


def test_without_a_key_everything_is_taken_and_nothing_signed(link):
    gcs, conn, _ = link
    conn.write(_arm(conn))
    (msg,) = _read(gcs)
    assert msg.get_type() == "COMMAND_LONG" and msg.source_addr[0] == "127.0.0.1"
    assert not gcs.signing.active
    assert wire.frame_signature(gcs.mav.heartbeat_encode(6, 12, 0, 0, 0).pack(gcs.mav)) is None


def test_a_key_set_refuses_unsigned_and_wrong_keys_and_takes_signed(link, tmp_path):
    gcs, conn, clock = link
    text, _ = _setup(gcs)
    assert text.startswith("Signing on (key ")
    conn.write(_arm(conn))                                  # unsigned
    assert _read(gcs) == []
    wire.setup_signing(conn, OTHER_KEY, clock())
    conn.write(_arm(conn))                                  # signed with another key
    assert _read(gcs) == []
    wire.setup_signing(conn, KEY, clock())
    conn.write(_arm(conn))
    (msg,) = _read(gcs)
    assert msg.get_type() == "COMMAND_LONG"
    c = gcs.signing.counts
    assert (c["unsigned_refused"], c["bad_signature"], c["accepted"]) == (1, 1, 1)
    saved = json.loads((tmp_path / KEY_FILE_NAME).read_text())
    assert bytes.fromhex(saved["key"]) == KEY
    assert stat.S_IMODE((tmp_path / KEY_FILE_NAME).stat().st_mode) == 0o600


def test_replayed_and_mavlink1_packets_are_refused_radio_status_is_let_through(link):
    gcs, conn, clock = link
    _setup(gcs)
    wire.setup_signing(conn, KEY, clock())
    packet = _arm(conn)
    conn.write(packet)
    assert len(_read(gcs)) == 1
    conn.write(packet)                                      # the same bytes again
    assert _read(gcs) == []
    assert gcs.signing.counts["replay_refused"] == 1
    conn.disable_signing()
    conn.write(conn.mav.command_long_encode(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
               .pack(conn.mav, force_mavlink1=True))
    conn.write(_packet(conn, conn.mav.radio_status_encode(200, 190, 100, 90, 10, 0, 0)))
    assert [m.get_type() for m in _read(gcs)] == ["RADIO_STATUS"]


def test_what_the_vehicle_sends_is_signed_with_the_key(link):
    gcs, conn, clock = link
    _setup(gcs)
    packet = gcs.mav.heartbeat_encode(6, 12, 0, 0, 0).pack(gcs.mav)
    link_id, stamp = wire.frame_signature(packet)
    assert wire.signature_matches(KEY, packet) and not wire.signature_matches(OTHER_KEY, packet)
    assert stamp >= wire.timestamp_at(clock())


def test_a_forged_far_future_timestamp_does_not_lock_the_real_station_out(link):
    """pymavlink's own check records a stream's timestamp before checking the hash; ours not."""
    gcs, conn, clock = link
    _setup(gcs)
    wire.setup_signing(conn, OTHER_KEY, clock(), link_id=0)
    conn.mav.signing.timestamp = 2 ** 48 - 10
    conn.write(_arm(conn))
    wire.setup_signing(conn, KEY, clock(), link_id=0)
    conn.write(_arm(conn))
    assert [m.get_type() for m in _read(gcs)] == ["COMMAND_LONG"]


def test_setup_signing_is_refused_while_armed_and_a_zero_key_switches_signing_off(link, tmp_path):
    gcs, conn, clock = link
    assert _setup(gcs, armed=True)[0] == REFUSED_WHEN_ARMED and not gcs.signing.active
    _setup(gcs)
    assert _setup(gcs, key=bytes(32))[0].startswith("Signing off")
    assert not gcs.signing.active
    assert json.loads((tmp_path / KEY_FILE_NAME).read_text())["key"] is None
    conn.write(_arm(conn))
    assert len(_read(gcs)) == 1


def test_a_restart_keeps_the_key_and_refuses_what_was_heard_before_it(tmp_path):
    clock = Clock()
    gcs = GcsLink(peers=[], state_dir=tmp_path, clock=clock)
    _setup(gcs)
    conn = _client(gcs)
    wire.setup_signing(conn, KEY, clock())
    heard = [_arm(conn) for _ in range(3)]
    for p in heard[:1]:
        conn.write(p)
    assert len(_read(gcs)) == 1
    clock.t += 20.0                         # a crash 20 s after the last save: no flush
    gcs.sock.close()
    before = json.loads((tmp_path / KEY_FILE_NAME).read_text())["timestamp"]
    again = GcsLink(peers=[], state_dir=tmp_path, clock=clock)
    try:
        assert again.signing.active and again.signing.key == KEY
        assert again.signing.timestamp >= before + RESTART_ADVANCE
        conn2 = _client(again)
        for p in heard[1:]:                 # signed with the key, never heard, but old
            conn2.write(p)
        assert _read(again) == []
        wire.setup_signing(conn2, KEY, clock())
        conn2.mav.signing.timestamp = again.signing.timestamp   # as after its first HEARTBEAT
        conn2.write(_arm(conn2))
        assert len(_read(again)) == 1
        conn2.close()
    finally:
        again.close()
        conn.close()


def test_the_timestamp_follows_the_clock_and_is_saved_periodically(link, tmp_path):
    gcs, conn, clock = link
    _setup(gcs)
    first = json.loads((tmp_path / KEY_FILE_NAME).read_text())["timestamp"]
    clock.t += 31.0
    gcs.read()
    saved = json.loads((tmp_path / KEY_FILE_NAME).read_text())["timestamp"]
    assert saved >= first + 31 * wire.TICKS_PER_S
    clock.t -= 3600.0                       # the wall clock stepped back: never go back
    gcs.read()
    assert gcs.signing.timestamp >= saved


def test_a_broken_key_file_is_an_error_naming_it(tmp_path):
    (tmp_path / KEY_FILE_NAME).write_text('{"key": "abc"}')
    with pytest.raises(ValueError, match=KEY_FILE_NAME):
        GcsLink(peers=[], state_dir=tmp_path)


def test_the_stream_table_is_bounded_and_refuses_replays():
    table = StreamTable()
    own = 10 ** 12
    for i in range(MAX_STREAMS):
        assert table.admit((0, i, 1), own, own)
    assert not table.admit((0, 99, 1), own, own)            # full of live streams
    assert not table.admit((0, 1, 1), own, own)             # not newer
    assert not table.admit((0, 200, 1), own - wire.NEW_STREAM_WINDOW - 1, own - 100)
    later = own + 2 * wire.NEW_STREAM_WINDOW
    assert table.admit((0, 99, 1), later, later)            # the stalest made room


def test_client_helpers_read_keys_as_the_ground_stations_make_them(tmp_path):
    assert wire.read_key(KEY.hex()) == KEY
    (tmp_path / "k.json").write_text(json.dumps({"key": KEY.hex(), "timestamp": 5}))
    assert wire.read_key(str(tmp_path / "k.json")) == KEY
    (tmp_path / "k.hex").write_text(KEY.hex() + "\n")
    assert wire.read_key(str(tmp_path / "k.hex")) == KEY
    with pytest.raises(ValueError):
        wire.read_key("abcd")
    # MAVProxy / QGroundControl: SHA-256 of the passphrase
    assert wire.key_from_passphrase("abc").hex().startswith("ba7816bf")
    assert wire.timestamp_at(wire.EPOCH_2015_UNIX_S + 1.0) == wire.TICKS_PER_S
    assert wire.timestamp_at(0.0) == 0


def test_no_state_folder_keeps_the_key_in_memory_and_says_so():
    gcs = GcsLink(peers=[])
    try:
        text, _ = _setup(gcs)
        assert "not saved" in text and gcs.signing.active
    finally:
        gcs.close()


def test_vehicle_signing_alone_counts_what_it_refuses():
    s = VehicleSigning(autopilot.protocol.mavlink_dialect.mavlink.MAVLink(None, 1, 1))
    assert not s.active and s.counts["accepted"] == 0
