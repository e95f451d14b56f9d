"""The ground-station link of a real `rov-sitl` run under attack (issue 10's acceptance, in CI
size; benchmarks/link_attacks.py has the long forms and the figures): commands get through a
jammed link, and a signed vehicle takes only its key's messages, before and after a restart."""
import stat
import time

import pytest

from benchmarks.link_attacks import (ARM, Gcs, Jammer, Vehicle, _effects, _flood, acked_commands,
                                     free_udp_port, install_key, survey)
from autopilot.protocol import signing as wire
from gcs_scripts import mission_transfer

KEY = wire.key_from_passphrase("test_link_attacks")


@pytest.fixture()
def session(tmp_path):
    made = []

    def start(gcs=None):
        gcs = gcs or Gcs(free_udp_port())
        vehicle = Vehicle(tmp_path / "state", gcs.conn.port.getsockname()[1],
                          tmp_path / f"log{len(made)}")
        made.append((vehicle, gcs))
        return vehicle, gcs
    yield start
    for vehicle, gcs in made:
        vehicle.stop()
        gcs.close()


def test_a_jammed_link_delivers_every_command_and_a_mission(session):
    vehicle, gcs = session()
    jammer = Jammer(gcs.connect())
    jammer.start()
    try:
        burst = lambda: [jammer.send_one() for _ in range(3)]    # noqa: E731
        assert acked_commands(gcs, 200, burst) == 200
        assert mission_transfer.upload(gcs.conn, survey(50), timeout_s=0.5, retries=10) == \
            "MAV_MISSION_ACCEPTED"
    finally:
        jammer.stop()
    assert jammer.sent >= 600


def test_signed_vehicle_refuses_strangers_and_keeps_its_key_across_a_restart(session, tmp_path):
    vehicle, gcs = session()
    address = gcs.connect()
    said = install_key(gcs, KEY)
    assert said is not None and said.text.startswith("Signing on")
    assert gcs.wait("HEARTBEAT", 10.0) is not None       # signed: this connection checks
    _flood(address, None, 400)
    _flood(address, wire.key_from_passphrase("wrong"), 400)
    assert _effects(gcs, 2.0) == 0
    assert gcs.set_param(b"WPNAV_SPEED", 55.0) is not None
    key_file = tmp_path / "state" / "signing.json"
    assert stat.S_IMODE(key_file.stat().st_mode) == 0o600
    stale = gcs.conn.mav.param_set_encode(1, 1, b"WPNAV_SPEED", 77.0, 9).pack(gcs.conn.mav)
    vehicle.stop()

    vehicle, gcs2 = session()
    wire.setup_signing(gcs2.conn, KEY, time.time())
    address = gcs2.connect()                             # only a signed HEARTBEAT gets here
    gcs2.conn.port.sendto(stale, address)                # signed with the key, but from before
    assert gcs2.wait("PARAM_VALUE", 2.0, lambda m: m.param_id == "WPNAV_SPEED") is None
    assert gcs2.command(ARM, 0.0) is not None            # a fresh signed command is heard


def test_rov_mission_installs_a_key_signs_with_it_and_removes_it(tmp_path):
    """`rov-mission signing setup` puts a passphrase's key on the vehicle and in a 0600 key
    file; then only `--signing-key` uploads get through, until `signing remove`."""
    from gcs_scripts import mission as cli
    port = free_udp_port()
    vehicle = Vehicle(tmp_path / "state", port, tmp_path / "log")
    url = f"udpin:127.0.0.1:{port}"
    link = ["--connect", url, "--timeout", "60"]
    quick = ["--msg-timeout", "0.3", "--retries", "1"]
    key_file, plan = tmp_path / "gcs.key", tmp_path / "comb.waypoints"
    try:
        assert cli.main(["build", "--preset", "comb", "--wpl", str(plan)]) == 0
        assert cli.main(["signing", "setup", "--key-file", str(key_file), "--passphrase", "pw",
                         *link]) == 0
        assert stat.S_IMODE(key_file.stat().st_mode) == 0o600
        assert wire.key_from_file(key_file) == wire.key_from_passphrase("pw")
        assert cli.main(["upload", str(plan), *link, *quick]) != 0          # unsigned: unheard
        assert cli.main(["upload", str(plan), *link, "--signing-key", str(key_file)]) == 0
        assert cli.main(["signing", "remove", "--signing-key", str(key_file),
                         "--key-file", str(key_file), *link]) == 0
        assert wire.key_from_file(key_file) is None
        assert cli.main(["upload", str(plan), *link]) == 0                  # signing off again
    finally:
        vehicle.stop()


def test_enforced_vehicle_obeys_its_gcs_only_and_still_informs_another(session):
    """SYSID_ENFORCE=1 over real UDP: a second ground station (sysid 200, its own port) gets
    the telemetry and its answers, but its arming and parameter writes change nothing."""
    from pymavlink import mavutil
    vehicle, gcs = session()
    host, port = gcs.connect()
    assert gcs.set_param(b"SYSID_ENFORCE", 1.0) is not None
    other = mavutil.mavlink_connection(f"udpout:{host}:{port}", source_system=200,
                                       source_component=190)
    seen, acks = set(), []
    try:
        deadline = time.monotonic() + 20.0
        while time.monotonic() < deadline and not ({"HEARTBEAT", "ATTITUDE"} <= seen and acks):
            mav = other.mav
            mav.heartbeat_send(6, 8, 0, 0, 4)                            # MAV_TYPE_GCS
            mav.command_long_send(1, 1, ARM, 0, 1.0, 0, 0, 0, 0, 0, 0)
            mav.param_set_send(1, 1, b"WPNAV_SPEED", 77.0, 9)
            for _ in range(20):
                m = other.recv_match(blocking=True, timeout=0.02)
                if m is not None and m.get_srcSystem() == 1:
                    seen.add(m.get_type())
                    if m.get_type() == "COMMAND_ACK" and m.command == ARM:
                        acks.append(m.result)
    finally:
        other.close()
    assert {"HEARTBEAT", "ATTITUDE"} <= seen                  # telemetry reaches it
    assert acks and set(acks) == {mavutil.mavlink.MAV_RESULT_DENIED}
    hb = gcs.wait("HEARTBEAT", 5.0)
    assert hb is not None and not hb.base_mode & mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    gcs.conn.mav.param_request_read_send(1, 1, b"WPNAV_SPEED", -1)
    pv = gcs.wait("PARAM_VALUE", 5.0, lambda m: m.param_id == "WPNAV_SPEED")
    assert pv is not None and pv.param_value != 77.0
