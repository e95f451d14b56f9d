"""Thrusters over CAN and serial across real processes: the socketcand hub on 127.0.0.1, the
SITL's simulated DroneCAN ESCs and thruster board, and the autopilot's CAN and serial outputs
(docs/sitl_protocol.md, "Thrusters on a bus"). No assertion is on the wall clock."""
from __future__ import annotations

import json
import signal
import time

import can
import numpy as np
import pytest

from autopilot.protocol import dronecan_codec as codec
from autopilot.outputs.can import CanOutput
from sitl.esc_nodes import EscBus
from autopilot.protocol.sitl_link import echo_sequence
from sitl.thruster_ports import MATCH_TIMEOUT_S
from sitl_helpers import Procs
from pymavlink import mavutil

import autopilot.mavlink.telemetry  # noqa: F401  (registers ESC_INFO / ESC_STATUS for decoding)
from test_sitl_processes import run_launcher


def read_common_tlog(path) -> list:
    """The tlog's messages decoded with the common dialect (ESC_INFO is not in pymavlink's
    ardupilotmega tables)."""
    conn = mavutil.mavlink_connection(str(path), dialect="common")
    try:
        return list(iter(lambda: conn.recv_match(blocking=False), None))
    finally:
        conn.close()


def _hub(procs: Procs) -> int:
    hub = procs.start("sitl.can_hub", "--port", "0", name="hub")
    hub.wait_for("CAN_HUB_PORT", "stdout")
    return int(hub.stdout().split()[1])


def _client(port: int) -> can.BusABC:
    return can.Bus(interface="socketcand", channel="can0", host="127.0.0.1", port=port,
                   tcp_tune=True)


def _until(predicate, timeout_s: float = 10.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.001)
    return False


def test_raw_command_and_status_cross_processes_through_the_hub(procs):
    port = _hub(procs)
    ap_bus, esc_bus = _client(port), _client(port)
    try:
        out = CanOutput(ap_bus, node_id=10, esc_map=[0, 1, 2, 3, 4, 5],
                        direction=[1, -1, 1, 1, 1, 1])
        escs = EscBus(esc_bus, [0, 1, 2, 3, 4, 5])
        time.sleep(0.1)      # the hub forwards to a client from shortly after its rawmode
        wanted = [0.5, 0.25, -0.75, 0.0, 1.0, -1.0]
        out.send(1.0, wanted, armed=True)           # six ESCs: a multi-frame transfer
        assert _until(lambda: escs.service(1.0) > 0)
        assert escs.last_command_tid == out.last_sequence
        got = escs.outputs(1.0)
        assert got == pytest.approx([0.5, -0.25, -0.75, 0.0, 1.0, -1.0], abs=1e-3)
        for k in range(20):     # a period: the six ESCs' Status fall at their own phases
            escs.publish_status(1.0 + k * 0.005, [1000, -900, 0, 0, 3800, -3800], [3.0] * 6, 15.8)
        assert _until(lambda: (out.poll(1.1), len(out.escs))[1] == 6)
        reports = out.reports(1.0)
        assert reports[0].rpm == 1000 and reports[1].rpm == 900    # reversed ESC, thruster sense
        assert reports[4].voltage_v == pytest.approx(15.8, abs=0.01)
        assert reports[2].current_a == pytest.approx(3.0, abs=0.01)
        assert escs.reassembler.stats.crc_errors == 0
    finally:
        ap_bus.shutdown()
        esc_bus.shutdown()


def test_corrupted_frame_through_the_hub_is_rejected_by_crc(procs):
    port = _hub(procs)
    sender, esc_bus = _client(port), _client(port)
    try:
        escs = EscBus(esc_bus, [0, 1, 2, 3, 4, 5])
        time.sleep(0.1)
        frames = codec.encode_raw_command([0.9] * 6, node_id=10, transfer_id=3)
        assert len(frames) > 1
        bad = bytearray(frames[0].data)
        bad[2] ^= 0x40                                 # payload byte, under the transfer CRC
        frames[0] = can.Message(arbitration_id=frames[0].arbitration_id, data=bytes(bad),
                                is_extended_id=True)
        for f in frames:
            sender.send(f)
        good = codec.encode_raw_command([0.1] * 6, node_id=10, transfer_id=4)
        for f in good:
            sender.send(f)
        assert _until(lambda: (escs.service(0.0), escs.commands_received)[1] >= 1)
        assert escs.reassembler.stats.crc_errors == 1
        assert escs.commands_received == 1 and escs.last_command_tid == 4
        assert escs.outputs(0.0) == pytest.approx([0.1] * 6, abs=1e-3)
    finally:
        sender.shutdown()
        esc_bus.shutdown()


def test_hub_ignores_malformed_lines_and_serves_on(procs):
    import socket
    port = _hub(procs)
    rx = _client(port)
    raw = socket.create_connection(("127.0.0.1", port))
    try:
        assert raw.recv(64) == b"< hi >"
        raw.sendall(b"< open can0 >")
        assert raw.recv(64) == b"< ok >"
        raw.sendall(b"< rawmode >")
        assert raw.recv(64) == b"< ok >"
        time.sleep(0.1)
        raw.sendall(b"< send zz 1 1 >< send 123 9 1 2 3 4 5 6 7 8 9 >garbage<<< >"
                    b"< send 1ABCDEF0 2 a b >")
        msg = rx.recv(5.0)
        assert msg is not None and msg.arbitration_id == 0x1ABCDEF0 and msg.is_extended_id
        assert bytes(msg.data) == b"\x0a\x0b"
    finally:
        raw.close()
        rx.shutdown()


def test_echo_sequence_names_the_bus_command():
    assert echo_sequence(1) is None                    # plain HIL echo: values in controls
    assert echo_sequence(1 | 2 | (17 << 8)) == 17
    assert MATCH_TIMEOUT_S > 0


# -- whole runs --------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def helix_runs(tmp_path_factory):
    """The helix for 10 s with each thruster output (the acceptance compares their RMSE)."""
    root = tmp_path_factory.mktemp("links")
    p = Procs(root)
    try:
        out = {"root": root}
        for kind in ("hil", "can", "serial", "serial_pty"):
            thrusters, _, link = kind.partition("_")
            _, res, _ = run_launcher(p, root / kind, "--scenario", "helix", "--duration", "10",
                                     "--thrusters", thrusters, "--serial-link", link or "local")
            out[kind] = res
        yield out
    finally:
        p.cleanup()


@pytest.mark.parametrize("kind", ["can", "serial"])
def test_helix_over_a_thruster_bus_tracks_like_hil(helix_runs, kind):
    hil, res = helix_runs["hil"], helix_runs[kind]
    assert res["thrusters"] == kind and res["sitl"]["thrusters"] == kind
    assert res["matched_ticks"] == res["steps"] == 2000
    assert res["sitl"]["unmatched_ticks"] == 0 and res["sitl"]["wrong_echoes"] == 0
    assert res["rmse_after_5s_m"] <= 1.1 * hil["rmse_after_5s_m"]
    assert res["rmse_m"] <= 1.1 * hil["rmse_m"]
    assert 14.0 < res["sitl"]["battery_v"] < 16.8     # 4S pack, loaded by the thrusters


def test_the_thruster_board_flies_the_same_on_its_socket_and_on_a_pty(helix_runs):
    """The serial link's transport changes when bytes arrive, never which: the same commands
    at every tick, the same figures."""
    sock, pty = helix_runs["serial"], helix_runs["serial_pty"]
    assert pty["matched_ticks"] == pty["steps"] == 2000 and pty["sitl"]["unmatched_ticks"] == 0
    assert (pty["rmse_m"], pty["est_rmse_m"]) == (sock["rmse_m"], sock["est_rmse_m"])
    with np.load(helix_runs["root"] / "serial" / "sitl.npz") as a, \
            np.load(helix_runs["root"] / "serial_pty" / "sitl.npz") as b:
        assert np.array_equal(a["data"], b["data"])


def test_sitl_commands_come_from_the_bus_not_the_echo(helix_runs):
    """The SITL log's commands are what the ESCs drive: the quantised bus values (int14 on CAN),
    not the autopilot's floats."""
    def cmds(kind):
        with np.load(helix_runs["root"] / kind / "sitl.npz") as f:
            cols = [str(c) for c in f["columns"]]
            return f["data"][:, [i for i, c in enumerate(cols) if c.startswith("cmd")]]
    can_cmd = cmds("can")
    steps = np.round(can_cmd * codec.RAW_COMMAND_MAX)
    assert np.allclose(can_cmd * codec.RAW_COMMAND_MAX, steps, atol=1e-6)
    assert np.abs(can_cmd).max() > 0.1


def test_esc_loss_is_reported_and_allocated_around(procs, tmp_path):
    log_dir = tmp_path / "loss"
    _, res, proc = run_launcher(procs, log_dir, "--scenario", "helix_esc_loss", "--duration",
                                "35", "--thrusters", "can", timeout=180)
    assert "Thruster 1 (front_right) ESC silent" in proc.stderr()
    with np.load(log_dir / "autopilot.npz") as f:
        cols = [str(c) for c in f["columns"]]
        data = f["data"]
    t, f0 = data[:, cols.index("t")], data[:, cols.index("f0")]
    assert np.all(f0[t > 21.0] == 0.0)                 # the dead thruster gets no share
    assert np.abs(f0[t < 19.0]).max() > 1.0
    assert res["rmse_after_5s_m"] < 0.08              # HIL, blind to the loss: ~0.1
    msgs = read_common_tlog(log_dir / "gcs.tlog")
    texts = [m.text for m in msgs if m.get_type() == "STATUSTEXT"]
    assert any("ESC silent" in x for x in texts), texts
    info = [m for m in msgs if m.get_type() == "ESC_INFO" and m.index == 0]
    assert any(m.info & 1 for m in info) and not info[-1].info & 1  # ESC 0 online, then not
    motors = 0x8000                                   # MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    status = [m for m in msgs if m.get_type() == "SYS_STATUS"]
    assert not status[-1].onboard_control_sensors_health & motors


def test_autopilot_zeroes_the_escs_when_it_stops(procs, tmp_path):
    """A listener on the SITL's bus sees the autopilot's last RawCommand: all zeros."""
    sim = procs.start("sitl.main", "--scenario", "helix", "--port", "0", "--speedup", "1",
                      "--thrusters", "can", "--give-up", "20", name="sim")
    sim.wait_for("\n", "stdout")
    words = sim.stdout().split()
    lockstep, bus = int(words[1]), words[3]
    ap = procs.start("autopilot.main", "--scenario", "helix", "--sitl", f"127.0.0.1:{lockstep}",
                     "--no-gcs", "--thrusters", "can", "--can-port", bus.rpartition(":")[2],
                     name="ap")
    listener = _client(int(bus.rpartition(":")[2]))
    reassembler = codec.Reassembler()
    commands = []

    def drain():
        """What has arrived (the bus never falls quiet while the autopilot runs)."""
        deadline = time.monotonic() + 0.05
        while time.monotonic() < deadline and (msg := listener.recv(0.01)) is not None:
            d = reassembler.push(msg)
            if d is not None and d.name == codec.RAW_COMMAND and d.source_node_id == 10:
                commands.append(list(d.payload.cmd))
        return commands
    try:
        assert _until(lambda: any(any(c) for c in drain()), 30.0), ap.stderr()
        ap.popen.send_signal(signal.SIGINT)
        assert ap.wait(15) == 0
        # the SITL serves its bus between ticks and while it waits: give the last frames time
        assert _until(lambda: drain()[-1] == [0] * 6, 10.0), (commands[-3:], ap.stderr())
    finally:
        listener.shutdown()
        sim.popen.send_signal(signal.SIGINT)
        sim.wait(15)
    assert sim.sitl_done()["thrusters"] == "can"


def test_reversed_motor_parameter_flips_that_thruster_only(procs, tmp_path):
    """MOT_1_DIRECTION = -1 (ArduSub's reversal, persisted as a GCS would have set it): the
    first thruster's command leaves the autopilot with the sign opposite to its allocated
    thrust, the others unchanged."""
    from autopilot.core.parameters import PERSIST_FORMAT, PERSIST_VERSION
    state = tmp_path / "state"
    state.mkdir()
    (state / "params-sitl.json").write_text(json.dumps(
        {"format": PERSIST_FORMAT, "version": PERSIST_VERSION,
         "params": {"MOT_1_DIRECTION": -1}}))
    log_dir = tmp_path / "rev"
    run_launcher(procs, log_dir, "--scenario", "helix", "--duration", "3", "--state", state)
    with np.load(log_dir / "autopilot.npz") as f:
        ap = {str(c): f["data"][:, i] for i, c in enumerate(f["columns"])}
    with np.load(log_dir / "sitl.npz") as f:
        sim = {str(c): f["data"][:, i] for i, c in enumerate(f["columns"])}
    pushed = np.abs(ap["f0"]) > 1.0
    assert pushed.sum() > 50
    assert np.all(np.sign(sim["cmd0"][pushed]) == -np.sign(ap["f0"][pushed]))
    pushed1 = np.abs(ap["f1"]) > 1.0
    assert np.all(np.sign(sim["cmd1"][pushed1]) == np.sign(ap["f1"][pushed1]))
