"""CAN output: DroneCAN codec and CanOutput over python-can's in-process 'virtual' bus."""
from __future__ import annotations

import itertools
import math
import re
import uuid

import can
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from autopilot.protocol import dronecan_codec as codec
from autopilot.outputs.can import CanOutput, make_output, open_bus
from autopilot.protocol.thruster_bus import CanConfig
from config.loader import ConfigError, Section



def drain(bus) -> list[can.Message]:
    out = []
    while (msg := bus.recv(timeout=0)) is not None:
        out.append(msg)
    return out


def decode_all(frames, reassembler=None):
    r = reassembler or codec.Reassembler()
    return list(r.feed(frames)), r


def raw_commands(frames):
    decoded, _ = decode_all(frames)
    return [list(d.payload.cmd) for d in decoded if d.name == codec.RAW_COMMAND]


# -- codec ----------------------------------------------------------------------------------

def test_raw_command_scaling_clip_and_nan():
    frames = codec.encode_raw_command([0.0, 1.0, -1.0, 0.5, 2.0, -7.0, math.nan], 10, 3)
    assert all(f.is_extended_id for f in frames)
    (d,), _ = decode_all(frames)
    assert d.name == codec.RAW_COMMAND and d.source_node_id == 10
    assert list(d.payload.cmd) == [0, 8191, -8191, 4096, 8191, -8191, 0]
    # the CAN id: priority, data type id 1030, source node
    assert (frames[0].arbitration_id >> 8) & 0xFFFF == 1030
    assert frames[0].arbitration_id & 0x7F == 10
    assert frames[0].data[-1] & 0x1F == 3


def test_four_escs_fit_one_frame_six_need_several():
    assert len(codec.encode_raw_command([0.1] * 4, 10, 0)) == 1
    frames = codec.encode_raw_command([0.1, -0.2, 0.3, -0.4, 0.5, -0.6], 10, 7)
    assert len(frames) >= 2
    assert frames[0].data[-1] & 0x80 and not frames[0].data[-1] & 0x40      # start, not end
    assert frames[-1].data[-1] & 0x40                                       # end
    assert [bool(f.data[-1] & 0x20) for f in frames] == [i % 2 == 1 for i in range(len(frames))]
    assert raw_commands(frames) == [[819, -1638, 2457, -3276, 4096, -4915]]


def test_corrupted_middle_frame_rejected_by_crc():
    frames = codec.encode_raw_command([0.9] * 12, 10, 1)       # 168 bits: 21 + 2 CRC bytes
    assert len(frames) >= 3
    middle = frames[len(frames) // 2]
    data = bytearray(middle.data)
    data[0] ^= 0x10
    frames[len(frames) // 2] = can.Message(arbitration_id=middle.arbitration_id, data=data,
                                           is_extended_id=True)
    decoded, r = decode_all(frames)
    assert decoded == []
    assert r.stats.crc_errors == 1 and r.stats.transfers == 0
    # the next good transfer on the same CAN id still decodes
    decoded, _ = decode_all(codec.encode_raw_command([0.9] * 12, 10, 2), r)
    assert len(decoded) == 1 and r.stats.transfers == 1


def test_lost_frame_is_a_toggle_error():
    frames = codec.encode_raw_command([0.5] * 12, 10, 4)
    del frames[1]
    decoded, r = decode_all(frames)
    assert decoded == [] and r.stats.toggle_errors == 1


def test_interleaved_transfers_from_two_nodes():
    a = codec.encode_raw_command([0.1] * 8, 10, 5)
    b = codec.encode_raw_command([-0.2] * 8, 11, 5)
    c = codec.encode_esc_status(2, 21, 0, rpm=1500, voltage=15.5)
    assert len(a) == len(b) >= 2 and len(c) >= 2          # Status is 14 bytes: multi-frame too
    mixed = [f for trio in itertools.zip_longest(a, b, c) for f in trio if f is not None]
    decoded, r = decode_all(mixed)
    got = {(d.name, d.source_node_id): d.payload for d in decoded}
    assert list(got[(codec.RAW_COMMAND, 10)].cmd) == [819] * 8
    assert list(got[(codec.RAW_COMMAND, 11)].cmd) == [-1638] * 8
    assert got[(codec.ESC_STATUS, 21)].rpm == 1500
    assert r.stats.dropped == 0 and r.stats.transfers == 3


def test_node_status_and_esc_status_round_trip():
    (ns,), _ = decode_all(codec.encode_node_status(12.7, codec.HEALTH_WARNING,
                                                   codec.MODE_OPERATIONAL, 10, 9))
    assert ns.name == codec.NODE_STATUS
    assert (ns.payload.uptime_sec, ns.payload.health, ns.payload.mode) == (12, 1, 0)
    (st,), _ = decode_all(codec.encode_esc_status(3, 22, 0, rpm=-2400, voltage=16.0, current=2.5,
                                                  temperature_k=300.0, error_count=4,
                                                  power_rating_pct=40))
    p = st.payload
    assert (p.esc_index, p.rpm, p.error_count, p.power_rating_pct) == (3, -2400, 4, 40)
    assert (p.voltage, p.current, p.temperature) == (16.0, 2.5, 300.0)   # exact in float16


def test_orphan_and_non_dronecan_frames_ignored():
    frames = codec.encode_raw_command([0.3] * 8, 10, 0)
    junk = [can.Message(arbitration_id=0x123, data=b"\x01\x02", is_extended_id=False),
            can.Message(arbitration_id=frames[0].arbitration_id, data=b"", is_extended_id=True)]
    decoded, r = decode_all(junk + frames[1:] + frames)
    assert len(decoded) == 1
    assert r.stats.ignored == 2 and r.stats.orphans == len(frames) - 1


# -- CanOutput ------------------------------------------------------------------------------

def test_send_maps_direction_scale_and_esc_order(buses):
    ap, esc = buses
    out = CanOutput(ap, node_id=10, esc_map=[3, 0, 2, 1], direction=[1, -1, 1, -1],
                    scale=[1.0, 0.5, 2.0, 1.0])
    out.send(0.0, [0.5, 0.5, 0.75, math.nan], armed=True)
    (cmd,) = raw_commands(drain(esc))
    # ESC 0 <- thruster 1 (-0.25), ESC 1 <- thruster 3 (NaN -> 0), ESC 2 <- thruster 2 (1.5
    # clipped), ESC 3 <- thruster 0 (0.5)
    assert cmd == [-2048, 0, 8191, 4096]
    assert out.last_raw == cmd


def test_six_thrusters_multi_frame_through_the_bus(buses):
    ap, esc = buses
    out = CanOutput(ap, node_id=10, n_thrusters=6)
    cmds = [0.1, -0.2, 0.3, -0.4, 0.5, -1.0]
    out.send(0.0, cmds, armed=True)
    frames = drain(esc)
    raw = [f for f in frames if (f.arbitration_id >> 8) & 0xFFFF == 1030]
    assert len(raw) >= 2
    assert raw_commands(frames) == [[codec.command_to_raw(c) for c in cmds]]


def test_disarmed_and_stop_send_zeros(buses):
    ap, esc = buses
    out = CanOutput(ap, esc_map=[0, 1, 2, 3])
    out.send(0.0, [0.8, -0.8, 0.8, -0.8], armed=False)
    out.send(0.005, [0.8, -0.8, 0.8, -0.8], armed=True)
    out.stop()
    assert raw_commands(drain(esc)) == [[0] * 4, [6553, -6553, 6553, -6553], [0] * 4]


def test_transfer_id_wraps_and_node_status_at_1hz(buses):
    ap, esc = buses
    out = CanOutput(ap, node_id=12, n_thrusters=4)
    for k in range(40):                          # 40 sends at 5 Hz: 0 .. 7.8 s
        out.send(k * 0.2, [0.0] * 4, armed=True)
    frames = drain(esc)
    raw_tids = [f.data[-1] & 0x1F for f in frames if (f.arbitration_id >> 8) & 0xFFFF == 1030]
    assert raw_tids == [k % 32 for k in range(40)]
    decoded, _ = decode_all(frames)
    status = [d.payload for d in decoded if d.name == codec.NODE_STATUS]
    assert [s.uptime_sec for s in status] == list(range(8))
    assert all(d.source_node_id == 12 for d in decoded)


def test_poll_fills_the_esc_table_and_detects_silence_and_faults(buses):
    ap, esc = buses
    out = CanOutput(ap, node_id=10, esc_map=[0, 1, 2])
    out.send(0.0, [0.0] * 3, armed=True)
    for i in range(3):
        for f in codec.encode_esc_status(i, 20 + i, 0, rpm=1000 * (i + 1), voltage=15.0,
                                         current=1.0 + i, temperature_k=295.0, error_count=2):
            esc.send(f)
    for f in codec.encode_node_status(5, codec.HEALTH_OK, codec.MODE_OPERATIONAL, 21, 0):
        esc.send(f)
    assert out.poll(0.1) == 4
    assert out.poll(0.1) == 0                                   # nothing left, no blocking
    assert [out.escs[i].rpm for i in range(3)] == [1000, 2000, 3000]
    assert out.escs[2].current == 3.0 and out.escs[1].source_node_id == 21
    assert out.escs[0].last_seen_s == 0.1 and out.nodes[21].uptime_s == 5
    assert out.silent_escs(0.5) == [] and out.faulted_escs() == []

    # ESCs 0 and 2 keep talking; ESC 2 reports a new error; ESC 1 goes quiet
    for t in (0.4, 0.7):
        for i, errors in ((0, 2), (2, 3)):
            for f in codec.encode_esc_status(i, 20 + i, int(t * 10), error_count=errors):
                esc.send(f)
        out.poll(t)
    assert out.silent_escs(0.7, timeout_s=0.5) == [1]
    assert out.silent_escs(0.5, timeout_s=0.5) == []
    assert out.faulted_escs() == [2]
    drain(esc)


def test_never_heard_esc_is_silent_after_timeout(buses):
    ap, _ = buses
    out = CanOutput(ap, esc_map=[4, 5])
    out.send(10.0, [0.0, 0.0], armed=False)
    assert out.silent_escs(10.4) == []
    assert out.silent_escs(10.6) == [4, 5]


def test_error_limit(buses):
    ap, esc = buses
    out = CanOutput(ap, esc_map=[0], max_new_errors=None, error_limit=100)
    for k, errors in enumerate((50, 99, 100)):
        for f in codec.encode_esc_status(0, 20, k, error_count=errors):
            esc.send(f)
        out.poll(k * 0.1)
        assert out.faulted_escs() == ([0] if errors >= 100 else [])


# -- config ---------------------------------------------------------------------------------

def section(**data):
    return Section(data, "config/test.yaml", "can.")


def test_config_from_section():
    cfg = CanConfig.from_section(section(interface="virtual", channel="x", node_id=11,
                                         esc_map=[1, 0, 3, 2], direction=[1, -1, 1, -1],
                                         scale=0.8))
    assert cfg.esc_map == (1, 0, 3, 2) and cfg.direction == (1, -1, 1, -1)
    assert cfg.scale == (0.8,) * 4 and cfg.bitrate == 1_000_000
    bus = open_bus(cfg)
    try:
        out = make_output(cfg, bus)
        assert out.node_id == 11 and out.esc_map == (1, 0, 3, 2)
    finally:
        bus.shutdown()
    assert CanConfig.from_section(section(), n_thrusters=3).esc_map == (0, 1, 2)


@pytest.mark.parametrize("data, key", [
    ({}, "can.esc_map"),
    ({"esc_map": [0, 0]}, "can.esc_map"),
    ({"esc_map": [0, 25]}, "can.esc_map[1]"),
    ({"esc_map": [0, 1], "direction": [1, 0.5]}, "can.direction[1]"),
    ({"esc_map": [0, 1], "scale": [1, -1]}, "can.scale[1]"),
    ({"esc_map": [0, 1], "scale": [1, 1, 1]}, "can.scale"),
    ({"esc_map": [0], "node_id": 200}, "can.node_id"),
    ({"esc_map": [0], "interface": "bogus"}, "can.interface"),
    ({"esc_map": [0], "bitrate": "fast"}, "can.bitrate"),
    ({"esc_map": [0], "require_status": "yes"}, "can.require_status"),
])
def test_config_errors_name_the_key(data, key):
    with pytest.raises(ConfigError, match=re.escape(f"key '{key}'")):
        CanConfig.from_section(section(**data))


def test_status_not_required_gives_no_reports(buses):
    a, _ = buses
    out = CanOutput(a, esc_map=[0, 1], require_status=False)
    out.send(0.0, [0.5, 0.5], armed=True)
    assert out.reports(10.0) is None          # never heard, yet nothing is declared silent
    assert CanOutput(a, esc_map=[0, 1]).reports(10.0)[0].last_seen_s is None


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 0x1FFFFFFF), st.binary(min_size=0, max_size=8),
                          st.booleans()), max_size=40))
def test_hostile_bus_traffic_never_raises(frames):
    """Random frames (any id, any tail byte, standard or extended) are dropped or counted;
    the ESC table holds only what decoded, and sending still works."""
    channel = f"hostile-{uuid.uuid4().hex}"
    a, b = can.Bus(interface="virtual", channel=channel), can.Bus(interface="virtual", channel=channel)
    try:
        out = CanOutput(a, esc_map=[0, 1, 2, 3, 4, 5])
        for ident, data, ext in frames:
            b.send(can.Message(arbitration_id=ident if ext else ident & 0x7FF, data=data,
                               is_extended_id=ext))
        out.poll(1.0)
        assert all(0 <= k < 256 for k in out.escs)
        out.send(1.0, [0.1] * 6, armed=True)
        assert out.tx_errors == 0
        reports = out.reports(1.0)
        assert len(reports) == 6
    finally:
        a.shutdown()
        b.shutdown()


def test_bus_server_gone_does_not_stop_the_loop():
    """A socketcand server that went away: sends are counted as errors, polls read nothing."""
    import socket
    import threading
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(1)
    port = srv.getsockname()[1]

    def serve():
        conn, _ = srv.accept()
        conn.sendall(b"< hi >")
        conn.recv(64)
        conn.sendall(b"< ok >")
        conn.recv(64)
        conn.sendall(b"< ok >")
        conn.close()                                   # then the server dies
    th = threading.Thread(target=serve)
    th.start()
    bus = open_bus(CanConfig(interface="socketcand", channel="can0", port=port))
    th.join()
    srv.close()
    try:
        out = CanOutput(bus, esc_map=[0, 1])
        for k in range(20):
            out.send(k * 0.005, [0.2, 0.2], armed=True)
            out.poll(k * 0.005)
        assert out.tx_errors > 0
        out.stop()
    finally:
        bus.shutdown()
