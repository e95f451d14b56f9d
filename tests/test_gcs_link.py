"""The ground-station socket (autopilot/mavlink/gcs_link.py) against garbage and crowds, over
real UDP sockets on 127.0.0.1: a datagram's garbage swallows nothing after it, one sender's
flood does not crowd out another, the telemetry peers stay few and expire, and what goes out
leaves a loop in few datagrams of whole packets numbered in sequence."""
import random
import socket
import time

from pymavlink import mavutil

import autopilot.protocol.mavlink_dialect  # noqa: F401  (MAVLink 2)
from autopilot.mavlink import inbox
from autopilot.mavlink.gcs_link import MAX_DATAGRAM_BYTES, GcsLink, parse_datagram
from autopilot.mavlink.peers import EXPIRE_S, MAX_LEARNED, PeerTable
from autopilot.protocol.mavlink_dialect import mavlink
from benchmarks.link_attacks import hostile_datagrams

GCS = mavlink.MAVLink(None, 255, 190)


def _command(seq: int) -> bytes:
    return mavlink.MAVLink_command_long_message(1, 1, 400, seq, 1, 0, 0, 0, 0, 0, 0).pack(GCS)


def _sock() -> socket.socket:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    return s


def _drain(gcs: GcsLink, want: int, timeout_s: float = 5.0) -> list:
    got, deadline = [], time.monotonic() + timeout_s
    while len(got) < want and time.monotonic() < deadline:
        got += gcs.read()
        time.sleep(0.002)
    return got


def test_fd_ff_from_anyone_swallows_no_real_datagram():
    gcs = GcsLink(peers=[])
    jam, real = _sock(), _sock()
    target = gcs.sock.getsockname()
    try:
        got = []
        for seq in range(200):
            jam.sendto(b"\xfd\xff", target)
            real.sendto(_command(seq % 250), target)
            if seq % 20 == 19:              # the loop reads meanwhile (the kernel's buffer)
                got += gcs.read()
        got += _drain(gcs, 200 - len(got))
        assert [m.confirmation for m in got] == [seq % 250 for seq in range(200)]
        assert {m.source_addr for m in got} == {real.getsockname()}
    finally:
        jam.close(), real.close(), gcs.close()


def test_every_kind_of_garbage_is_dropped_and_the_real_messages_all_come_through():
    gcs = GcsLink(peers=[])
    jam, real = _sock(), _sock()
    target = gcs.sock.getsockname()
    garbage = hostile_datagrams(random.Random(1))
    try:
        got = []
        for seq in range(300):
            for _ in range(3):
                jam.sendto(next(garbage), target)
            real.sendto(_command(seq % 250), target)
            if seq % 20 == 19:
                got += gcs.read()
        got += _drain(gcs, 300 - len(got))
        real_ones = [m for m in got if m.source_addr == real.getsockname()]
        assert [m.confirmation for m in real_ones] == [seq % 250 for seq in range(300)]
    finally:
        jam.close(), real.close(), gcs.close()


def test_a_datagram_with_several_frames_and_a_truncated_tail_gives_the_whole_frames():
    frames = _command(1) + _command(2) + _command(3)[:9]
    assert [m.confirmation for m in parse_datagram(frames)] == [1, 2]


def test_one_senders_burst_is_served_in_shares_and_the_other_sender_is_heard_first():
    gcs = GcsLink(peers=[])
    flood, real = _sock(), _sock()
    target = gcs.sock.getsockname()
    try:
        for seq in range(inbox.PER_SENDER * 3):
            flood.sendto(_command(seq % 250), target)
        real.sendto(_command(7), target)
        time.sleep(0.1)
        got = gcs.read()
        assert len([m for m in got if m.source_addr == flood.getsockname()]) == inbox.PER_SENDER
        assert [m.confirmation for m in got if m.source_addr == real.getsockname()] == [7]
        assert gcs.pending()
        rest = gcs.read() + gcs.read()
        assert [m.confirmation for m in got + rest if m.source_addr == flood.getsockname()] \
            == list(range(inbox.PER_SENDER * 3))
        assert gcs.dropped == 0 and not gcs.pending()
    finally:
        flood.close(), real.close(), gcs.close()


def test_a_loop_whose_select_found_the_socket_empty_serves_the_queue_and_reads_nothing():
    gcs = GcsLink(peers=[])
    sender = _sock()
    target = gcs.sock.getsockname()
    try:
        for seq in range(inbox.PER_SENDER + 2):
            sender.sendto(_command(seq), target)
        time.sleep(0.1)
        assert len(gcs.read()) == inbox.PER_SENDER and gcs.pending()
        sender.sendto(_command(200), target)            # arrives after that loop's select
        time.sleep(0.1)
        queued = [inbox.PER_SENDER, inbox.PER_SENDER + 1]
        assert [m.confirmation for m in gcs.read(readable=False)] == queued
        assert not gcs.pending() and gcs.read(readable=False) == []
        assert [m.confirmation for m in gcs.read()] == [200]    # the next select sees it
    finally:
        sender.close(), gcs.close()


def test_a_flood_beyond_its_backlog_is_dropped_and_memory_stays_bounded():
    box = inbox.Inbox()
    for i in range(inbox.BACKLOG_PER_SENDER + 10):
        box.put(("10.0.0.1", 1), b"x" * 100)
    assert box.dropped == 10 and len(box) == inbox.BACKLOG_PER_SENDER
    for port in range(20_000):
        box.put(("10.0.0.2", port), b"y" * 1000)
    assert box.bytes <= inbox.BACKLOG_BYTES and len(box.queues) < 2000
    assert len(box.take()) == inbox.PER_READ


def test_many_senders_learn_at_most_max_learned_peers_and_configured_peers_stay():
    configured = ("127.0.0.1", 9)
    gcs = GcsLink(peers=[configured])
    target = gcs.sock.getsockname()
    try:
        for seq in range(3 * MAX_LEARNED):
            s = _sock()
            s.sendto(_command(seq), target)
            s.close()
        _drain(gcs, 3 * MAX_LEARNED)
        peers = list(gcs.peers)
        assert len(peers) == 1 + MAX_LEARNED and peers[0] == configured
    finally:
        gcs.close()


def test_learned_peers_expire_when_silent_garbage_senders_are_never_learned():
    table = PeerTable([("127.0.0.1", 14550)])
    table.heard(("10.0.0.1", 1000), 0.0)
    table.heard(("10.0.0.2", 1000), EXPIRE_S - 1.0)
    table.expire(EXPIRE_S + 0.5)
    assert list(table) == [("127.0.0.1", 14550), ("10.0.0.2", 1000)]
    table.expire(2 * EXPIRE_S)
    assert list(table) == [("127.0.0.1", 14550)]
    gcs = GcsLink(peers=[])
    jam = _sock()
    try:
        jam.sendto(b"\xfd\xff", gcs.sock.getsockname())
        time.sleep(0.05)
        assert gcs.read() == [] and len(gcs.peers) == 0
    finally:
        jam.close(), gcs.close()


def _gcs_sending_to(*listeners: socket.socket, **kwargs) -> GcsLink:
    """A GcsLink whose only peers are ``listeners``."""
    gcs = GcsLink(peers=[], **kwargs)
    gcs.peers = PeerTable([s.getsockname() for s in listeners])
    return gcs


def test_a_message_its_fields_cannot_hold_is_counted_not_raised():
    listener = _sock()
    gcs = _gcs_sending_to(listener)
    try:
        gcs.send(gcs.mav.attitude_encode(0, 0.0, 0.0, 0.0, 0.0, 0.0, 1e39))  # beyond float32
        gcs.send(gcs.mav.attitude_encode(0, 0.0, 0.0, 0.5, 0.0, 0.0, 0.1))
        listener.settimeout(2.0)
        got = mavlink.MAVLink(None, 255, 190).parse_buffer(listener.recv(65536))
        assert gcs.unpackable == 1 and [m.yaw for m in got] == [0.5]
    finally:
        listener.close(), gcs.close()


def _datagrams_at(listener: socket.socket, settle_s: float = 0.2) -> list[bytes]:
    listener.settimeout(settle_s)
    out = []
    try:
        while True:
            out.append(listener.recv(65536))
    except socket.timeout:
        return out


def test_a_loops_messages_leave_in_few_datagrams_of_whole_packets_in_order(tmp_path):
    qgc, api = _sock(), _sock()
    gcs = _gcs_sending_to(qgc, api, tlog=tmp_path / "gcs.tlog")
    burst = [gcs.mav.named_value_float_encode(k, b"N%d" % k, float(k)) for k in range(100)]
    try:
        gcs.send_all(burst, 1.0)
        for listener in (qgc, api):
            datagrams = _datagrams_at(listener)
            assert 1 < len(datagrams) < 100 and all(len(d) <= MAX_DATAGRAM_BYTES
                                                    for d in datagrams)
            got = [parse_datagram(d) for d in datagrams]      # each datagram whole frames
            assert [m.value for ms in got for m in ms] == [float(k) for k in range(100)]
        gcs.close()
        tlog = mavutil.mavlink_connection(str(tmp_path / "gcs.tlog"))
        assert [tlog.recv_match().value for _ in range(100)] == [float(k) for k in range(100)]
    finally:
        qgc.close(), api.close()


def test_the_packets_sequence_numbers_count_up_as_a_ground_station_counts_losses_by_them():
    listener = _sock()
    gcs = _gcs_sending_to(listener)
    try:
        datagrams = []
        for k in range(300):
            gcs.send(gcs.mav.heartbeat_encode(12, 3, 0, 0, 0))
            if k % 50 == 49:                # read meanwhile: the kernel's buffer is small
                datagrams += _datagrams_at(listener, 0.05)
        seqs = [m.get_seq() for d in datagrams for m in parse_datagram(d)]
        assert seqs == [k % 256 for k in range(300)]
        assert gcs.mav.total_packets_sent == 300
    finally:
        listener.close(), gcs.close()
