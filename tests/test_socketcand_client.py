"""The autopilot's socketcand client (autopilot/outputs/socketcand.py) against the hub in another
process, over TCP and over the hub's Unix-domain name, beside python-can's own client: the same
frames both ways, a tick's frames in one write, the handshake's failures named, and a graceful
close that delivers the last frames."""
from __future__ import annotations

import random
import socket
import threading
import time

import can
import pytest

from autopilot.outputs.can import CanOutput, open_bus
from autopilot.outputs.socketcand import (SocketcandBus, frame_message, parse_frame, send_text,
                                          split_frames)
from autopilot.protocol.thruster_bus import CanConfig
from sitl.esc_nodes import EscBus
from test_thruster_links import _client as _stock, _hub


def _random_frame(rng: random.Random) -> can.Message:
    extended = rng.random() < 0.7
    ident = rng.randrange(1 << 29) if extended else rng.randrange(1 << 11)
    data = bytes(rng.randrange(256) for _ in range(rng.randrange(9)))
    return can.Message(arbitration_id=ident, data=data, is_extended_id=extended)


def _receive(bus: can.BusABC, n: int, timeout_s: float = 10.0) -> list[can.Message]:
    got: list[can.Message] = []
    deadline = time.monotonic() + timeout_s
    while len(got) < n and time.monotonic() < deadline:
        msg = bus.recv(timeout=0.05)
        if msg is not None:
            got.append(msg)
    return got


def _same(a: can.Message, b: can.Message) -> bool:
    return (a.arbitration_id, a.is_extended_id, bytes(a.data)) == \
        (b.arbitration_id, b.is_extended_id, bytes(b.data))


@pytest.mark.parametrize("local", [False, True], ids=["tcp", "unix"])
def test_frames_cross_both_ways_with_python_cans_client(procs, local):
    port = _hub(procs)
    ours = SocketcandBus("can0", "127.0.0.1", port, local=local)
    stock = _stock(port)
    try:
        time.sleep(0.1)      # the hub forwards to a client from shortly after its rawmode
        rng = random.Random(7)
        sent = [_random_frame(rng) for _ in range(200)]
        for k in range(0, 200, 4):
            ours.send_frames(sent[k:k + 3])      # three at once, then one alone
            ours.send(sent[k + 3])
        got = _receive(stock, 200)
        assert len(got) == 200 and all(_same(a, b) for a, b in zip(sent, got))
        back = [_random_frame(rng) for _ in range(100)]
        for msg in back:
            stock.send(msg)
        got = _receive(ours, 100)
        assert len(got) == 100 and all(_same(a, b) for a, b in zip(back, got))
        assert all(m.is_rx and m.channel == "can0" and m.timestamp > 0 for m in got)
    finally:
        ours.shutdown()
        stock.shutdown()


def test_the_text_is_what_python_cans_client_writes_and_reads():
    """Byte for byte the same frames as python-can's own conversion (hex case and padding
    aside, which socketcand's parser ignores)."""
    from can.interfaces.socketcand.socketcand import (convert_ascii_message_to_can_message,
                                                      convert_can_message_to_ascii_message)
    rng = random.Random(3)
    frames = [_random_frame(rng) for _ in range(1000)]
    for msg in frames + frames:          # the second time from send_text's kept heads
        ours, theirs = send_text(msg).decode().split(), convert_can_message_to_ascii_message(msg).split()
        assert len(ours) == len(theirs) and ours[:2] == theirs[:2]
        assert [int(w, 16) for w in ours[2:-1]] == [int(w, 16) for w in theirs[2:-1]]
        text = f"< frame {theirs[2]} 1702000000.{rng.randrange(10**6):06d} " \
               f"{bytes(msg.data).hex().upper()} >"
        a = frame_message(parse_frame(text[:-1].encode()), "can0")
        b = convert_ascii_message_to_can_message(text)
        assert _same(a, b) and a.timestamp == b.timestamp and a.dlc == b.dlc


def test_a_read_split_anywhere_gives_the_same_frames():
    """A stream cut at every byte boundary: each whole message once, noise dropped."""
    msgs = [b"< frame 0C01020A 1702000000.000001 0102030405060708 >",
            b"garbage", b"< frame 123 1702000000.5 >", b"< frame 1FFFFFFF 1.0 FF >"]
    stream = b"".join(msgs)
    want = [(0x0C01020A, bytes(range(1, 9))), (0x123, b""), (0x1FFFFFFF, b"\xff")]
    for cut in range(1, len(stream)):
        first, pending = split_frames(stream[:cut])
        second, rest = split_frames(pending + stream[cut:])
        assert [(f[0], f[2]) for f in first + second] == want
        assert rest == b""
    assert split_frames(b"x" * 300) == ([], b"")     # no '>' for that long: noise


def test_a_wrong_channel_is_refused_with_the_servers_words(procs):
    port = _hub(procs)
    with pytest.raises(can.CanInitializationError, match="error no bus can7"):
        SocketcandBus("can7", "127.0.0.1", port)


def test_nobody_listening_is_an_initialisation_error():
    with pytest.raises(can.CanInitializationError, match="socketcand at"):
        SocketcandBus("can0", "127.0.0.1", 1, local=True, connect_timeout_s=0.2)


def test_a_server_that_closes_is_an_error_on_read_and_write():
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(1)

    def serve():
        conn, _ = srv.accept()
        conn.sendall(b"< hi >")
        for _ in range(2):
            conn.recv(64)
            conn.sendall(b"< ok >")
        conn.close()
    th = threading.Thread(target=serve)
    th.start()
    bus = SocketcandBus("can0", "127.0.0.1", srv.getsockname()[1])
    th.join()
    srv.close()
    try:
        with pytest.raises(can.CanOperationError, match="closed"):
            bus.recv(timeout=1.0)
        out = CanOutput(bus, esc_map=[0, 1])
        for k in range(20):                  # the control loop goes on, counting the errors
            out.send(k * 0.005, [0.2, 0.2], armed=True)
            out.poll(k * 0.005)
        assert out.tx_errors > 0
    finally:
        bus.shutdown()


@pytest.mark.parametrize("local", [False, True], ids=["tcp", "unix"])
def test_the_last_command_arrives_though_the_escs_keep_talking(procs, local):
    """The autopilot's final zero command, then its close, while the ESCs' Status still
    streams towards it: the command reaches the ESCs (a reset would lose it)."""
    port = _hub(procs)
    bus = open_bus(CanConfig(interface="socketcand", port=port, local=local))
    esc_bus = _stock(port)
    escs = EscBus(esc_bus, range(6))
    out = CanOutput(bus, esc_map=range(6))
    time.sleep(0.1)
    for k in range(50):
        escs.publish_status(k * 0.1, [100.0] * 6, [1.0] * 6, 16.0)
        out.send(k * 0.1, [0.5] * 6, armed=True)
    out.stop()
    bus.shutdown()
    deadline = time.monotonic() + 10.0
    while escs.commands_received < 51 and time.monotonic() < deadline:
        escs.service(5.0)
        time.sleep(0.001)
    try:
        assert escs.commands_received == 51 and escs.outputs(5.0) == [0.0] * 6
    finally:
        esc_bus.shutdown()


def test_a_transfer_sent_from_its_bytes_is_the_text_of_its_frames():
    """``send_transfer``'s text (CanOutput's path: no can.Message) is ``send_frames``' for the
    codec's frames of the same transfer, RawCommand and NodeStatus, every ESC count and id."""
    from autopilot.outputs.socketcand import data_text
    from autopilot.protocol import dronecan_codec as codec
    rng = random.Random(5)
    for _ in range(500):
        raw = [rng.randrange(-8191, 8192) for _ in range(rng.randrange(1, 21))]
        node, tid = rng.randrange(1, 128), rng.randrange(64)
        uptime, health = rng.uniform(0, 1e6), rng.randrange(4)
        pairs = ((codec.raw_values_transfer(raw, node, tid), codec.encode_raw_values(raw, node, tid)),
                 (codec.node_status_transfer(uptime, health, codec.MODE_OPERATIONAL, node, tid),
                  codec.encode_node_status(uptime, health, codec.MODE_OPERATIONAL, node, tid)))
        for (can_id, frames), msgs in pairs:
            assert b"".join(data_text(can_id, True, len(d), d) for d in frames) == \
                b"".join(send_text(m) for m in msgs)
            assert all(_same(a, b) for a, b in zip(codec.transfer_messages(can_id, frames), msgs))
            assert len(frames) == len(msgs)


def test_a_frame_read_fast_is_the_general_parse():
    """A frame whose head was read before is read with no split into words: the same parts
    as the general parse (what a message led by a space goes through) over the hub's frames,
    and over the same with one byte changed, dropped or put in."""
    from sitl.socketcand_hub import frame_text
    rng = random.Random(17)
    alphabet = b"0123456789abcdefABCDEF. <>\t\nxg+-"
    idents = [rng.randrange(1 << 29) for _ in range(40)]     # the client keeps 256 heads
    for _ in range(3000):
        ident = rng.choice(idents)
        data = bytes(rng.randrange(256) for _ in range(rng.randrange(9)))
        text = frame_text(ident, True, data, rng.uniform(0, 2e9))[:-1]
        assert parse_frame(text) == parse_frame(b" " + text)
        assert parse_frame(text)[:3] == (ident, True, data)
        for _ in range(5):
            k = rng.randrange(len(text))
            c = bytes([rng.choice(alphabet)])
            other = rng.choice([text[:k] + c + text[k + 1:], text[:k] + text[k + 1:],
                                text[:k] + c + text[k:]])
            assert parse_frame(other) == parse_frame(b" " + other)
