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


def test_send_messages_read_as_python_cans_client_and_ours_write_them():
    """Random frames in python-can's spelling (``{x:x}``, one digit for a small byte) and in the
    autopilot client's (two digits, one space): the same frame from both, read whole or word by
    word; what is not a byte in hex is refused, as before the one-word reading."""
    import random

    from can.interfaces.socketcand.socketcand import convert_can_message_to_ascii_message

    from autopilot.outputs.socketcand import send_text
    from sitl.socketcand_hub import parse_send_frame
    rng = random.Random(11)
    for _ in range(2000):
        extended = rng.random() < 0.7
        msg = can.Message(arbitration_id=rng.randrange(1 << 29 if extended else 1 << 11),
                          data=bytes(rng.randrange(256) for _ in range(rng.randrange(9))),
                          is_extended_id=extended)
        for text in (convert_can_message_to_ascii_message(msg).encode(), send_text(msg)):
            body = text[text.index(b"<") + 1:text.rindex(b">")]
            for words in (body.split(None, 3), body.split()):
                assert parse_send_frame(words) == \
                    (msg.arbitration_id, msg.is_extended_id, bytes(msg.data))
    assert parse_send_frame(b"send 123 2 +1 02".split(None, 3))[2] == b"\x01\x02"
    for bad in (b"send 123 2 0102", b"send 123 1 zz", b"send 123 2 01", b"send 123 1 \xff1"):
        assert parse_send_frame(bad.split(None, 3)) is None, bad


def _mutated(rng, text: bytes, alphabet: bytes) -> bytes:
    """``text`` with one byte changed, dropped or put in."""
    k = rng.randrange(len(text))
    c = bytes([rng.choice(alphabet)])
    return rng.choice([text[:k] + c + text[k + 1:], text[:k] + text[k + 1:],
                       text[:k] + c + text[k:]])


def test_a_send_message_read_fast_is_the_general_parse():
    """Once a head has been read, a message spelled as the autopilot's client writes its
    frames is read with no split into words: the frame the general parse reads, over random
    frames, and nothing (the general parse then) for any spelling it does not read the same."""
    import random

    from autopilot.outputs.socketcand import data_text
    from sitl.socketcand_hub import fast_send_frame, keep_send_head, parse_send_frame
    rng = random.Random(13)
    alphabet = b"0123456789abcdefABCDEF <>\t\nxg+-"
    read_fast = 0
    idents = [rng.randrange(1 << 29) for _ in range(20)]     # 160 heads: the hub keeps 256
    for _ in range(3000):
        ident = rng.choice(idents)
        data = bytes(rng.randrange(256) for _ in range(rng.randrange(1, 9)))
        text = data_text(ident, True, len(data), data)[:-1]          # up to its '>'
        sent = parse_send_frame(text[1:].split(None, 3))
        keep_send_head(text, sent[0], sent[1], len(sent[2]))
        assert sent == (ident, True, data) and fast_send_frame(text) == (ident, data)
        for _ in range(5):
            other = _mutated(rng, text, alphabet)
            fast = fast_send_frame(other)
            if fast is not None:
                read_fast += 1
                general = parse_send_frame(other[other.rfind(b"<") + 1:].split(None, 3))
                assert general is not None and general == (fast[0], True, fast[1])
    assert read_fast > 1000            # changed data digits and cases still come this way
