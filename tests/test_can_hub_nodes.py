"""The hub's in-process nodes (sitl.socketcand_hub.NodeBus): what python-can's virtual bus gave them,
without its threads: every frame but their own, filters, frames to and from a real socketcand
client over 127.0.0.1."""
import threading
import time

import can
import pytest

from sitl.socketcand_hub import RAW_GRACE_S, SocketcandHub


@pytest.fixture
def hub():
    h = SocketcandHub("127.0.0.1", 0, "can0")
    yield h
    h.close()


def _frame(ident: int, *data: int) -> can.Message:
    return can.Message(arbitration_id=ident, data=bytes(data), is_extended_id=True)


def test_a_node_gets_the_other_nodes_frames_not_its_own(hub):
    a, b = hub.attach(), hub.attach()
    a.send(_frame(0x100, 1, 2))
    assert b.recv(timeout=0) is None          # nothing moves until the owner pumps
    assert hub.pump() == 1
    got = b.recv(timeout=0)
    assert (got.arbitration_id, bytes(got.data)) == (0x100, b"\x01\x02")
    assert a.recv(timeout=0) is None


def test_filters_are_honoured(hub):
    a, b = hub.attach(), hub.attach()
    b.set_filters([{"can_id": 0x200, "can_mask": 0x1FFFFFFF, "extended": True}])
    a.send(_frame(0x100))
    a.send(_frame(0x200, 7))
    hub.pump()
    assert b.recv(timeout=0).arbitration_id == 0x200
    assert b.recv(timeout=0) is None


def test_recv_without_a_timeout_says_why_instead_of_spinning(hub):
    node = hub.attach()
    with pytest.raises(can.CanOperationError, match="services the hub"):
        node.recv()


def test_a_shut_down_node_leaves_the_hub(hub):
    a, b = hub.attach(), hub.attach()
    b.shutdown()
    a.send(_frame(0x100))
    hub.pump()
    assert hub.nodes == [a]
    with pytest.raises(can.CanOperationError):
        b.send(_frame(0x100))


def test_frames_cross_between_a_socketcand_client_and_the_nodes(hub):
    node = hub.attach()
    # python-can's client shakes hands in its constructor: the hub answers from a thread
    # meanwhile, then goes back to this one
    connected = threading.Event()

    def answer():
        while not connected.is_set():
            hub.service(0.01)
    helper = threading.Thread(target=answer)
    helper.start()
    try:
        client = can.Bus(interface="socketcand", channel="can0", host="127.0.0.1", port=hub.port)
    finally:
        connected.set()
        helper.join()
    try:
        deadline = time.monotonic() + 5.0
        assert hub.clients and hub.clients[0].raw_since is not None
        time.sleep(RAW_GRACE_S * 2)
        client.send(_frame(0x1ABCDE, 9, 8, 7))
        got = None
        while got is None and time.monotonic() < deadline:
            hub.service(0.01)
            got = node.recv(timeout=0)
        assert (got.arbitration_id, bytes(got.data)) == (0x1ABCDE, b"\x09\x08\x07")
        node.send(_frame(0x42, 5))
        hub.pump()
        back = client.recv(timeout=2.0)
        assert (back.arbitration_id, bytes(back.data)) == (0x42, b"\x05")
    finally:
        client.shutdown()


def test_a_message_cut_short_costs_only_itself(hub):
    """A client interrupted mid-write (the autopilot's SIGINT inside python-can's sendall)
    leaves half a message on the stream: the whole one after it still gets through (a RawCommand
    of zeros on the way out was lost with it)."""
    import socket
    node = hub.attach()
    sock = socket.create_connection(("127.0.0.1", hub.port), timeout=2.0)
    try:
        for line in (b"< open can0 >", b"< rawmode >"):
            sock.sendall(line)
            for _ in range(20):
                hub.service(0.01)
        time.sleep(RAW_GRACE_S * 2)
        sock.sendall(b"< send 1ABCDE 3 09 08< send 00000042 1 05 >")
        got = None
        deadline = time.monotonic() + 5.0
        while got is None and time.monotonic() < deadline:
            hub.service(0.01)
            got = node.recv(timeout=0)
        assert got is not None and (got.arbitration_id, bytes(got.data)) == (0x42, b"\x05")
        assert hub.malformed == 1
    finally:
        sock.close()
