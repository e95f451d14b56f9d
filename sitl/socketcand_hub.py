"""A CAN bus across processes on 127.0.0.1: a small socketcand server (alone: `python -m
sitl.can_hub`).

This machine's kernel has no ``vcan`` module, so SocketCAN cannot carry frames between the
autopilot and the simulated ESCs. socketcand (github.com/linux-can/socketcand) is the
standard way to serve a CAN bus over TCP, and python-can ships its client
(``interface="socketcand"``), so the autopilot opens this bus exactly as it would open a real
socketcand daemon in front of a vehicle's ``can0`` (the autopilot's own client,
autopilot/outputs/socketcand.py, writes a tick's frames at once, and on this machine connects
to the Unix-domain name the hub also listens at, ``socketcand_local_address(port)``: a quarter
of loopback TCP's cost a write; python-can's client works too). Chosen over python-can's
``serial`` interface on ``socket://`` (point to point, one peer) and python-can-remote (another package
and a websocket stack); ``udp_multicast`` is never used (it leaves the loopback).

What is written here by hand is the server side of the protocol's raw mode, which no package
provides in Python (doc/protocol.md of socketcand):

    server: < hi >                  client: < open can0 >      server: < ok >
    client: < rawmode >             server: < ok >
    client: < send 1A2B3C4D 8 1 2 3 4 5 6 7 8 >     (id hex, length, bytes hex)
    server: < frame 1A2B3C4D 1702000000.123456 0102030405060708 >

Every client gets what a ``service`` (or ``pump``) has for it in one write. A frame one client
sends reaches every other raw-mode client (SocketCAN does not loop a
socket's own frames back to it) and every in-process node (the SITL's ESC stand-ins), each on a
python-can bus of its own from ``attach``; their frames reach every client and the other nodes.
Nothing here runs in a thread: the owner calls ``service`` from its loop (the SITL does it
while it waits for the autopilot), or ``serve_forever`` for a stand-alone hub.
"""
from __future__ import annotations

import binascii
import select
import socket
import time
from collections import deque
from typing import Final, Optional, Sequence

import can

from autopilot.protocol.transport import READ_CHUNK, local_listener, socketcand_local_address

DEFAULT_PORT = 29536          # socketcand's port
RAW_GRACE_S: Final = 0.02     # after "< ok >" to rawmode, before frames: python-can's client
                              # reads that "< ok >" with one recv and fails if a frame is glued on
MAX_LINE: Final = 200         # longest legal message is ~60 characters
MAX_BACKLOG: Final = 1 << 20  # bytes queued for a client that does not read: beyond, dropped
MAX_HEADS: Final = 256        # ids whose text frame_text and the fast send parse keep
_frame_heads: Final[dict[int, bytes]] = {}              # id << 1 | extended -> "< frame ID "
_send_heads: Final[dict[bytes, tuple[int, int]]] = {}   # "< send ID LEN " -> (id, length)
_SPACES: Final = [b" " * n for n in range(9)]


# A frame on the hub: (id, extended, data, timestamp s, the can.Message a node sent or None).
# Frames from TCP clients and the ESC nodes' transfers stay bytes end to end (NodeBus.recv_raw,
# send_transfer): a can.Message costs more to build than the rest of a frame's way.
HubFrame = tuple[int, bool, bytes, float, Optional[can.Message]]


def frame_text(ident: int, extended: bool, data: bytes, timestamp_s: float) -> bytes:
    """``< frame ID SEC.USEC DATA >`` as socketcand sends it (11-bit ids as 3 hex digits)."""
    key = ident << 1 | (1 if extended else 0)
    head = _frame_heads.get(key)         # kept per id: a tick's frames have a few ids
    if head is None:
        head = b"< frame %s " % (b"%08X" % ident if extended else b"%03X" % ident)
        if len(_frame_heads) < MAX_HEADS:
            _frame_heads[key] = head
    return b"%s%s %s >" % (head, stamp_text(timestamp_s), binascii.hexlify(data).upper())


def stamp_text(timestamp_s: float) -> bytes:
    """``SEC.USEC``, from integers (a float's ``%.6f`` cost more than the rest of the frame)."""
    usec = int(round(timestamp_s * 1e6))
    return b"%d.%06d" % (usec // 1_000_000, usec % 1_000_000)


def parse_send_frame(parts: list[bytes]) -> tuple[int, bool, bytes] | None:
    """The words of ``< send ID LEN B0 .. >`` -> (id, extended, data); None if malformed
    (ignored, as socketcand does). The data may also come as one word of its own,
    ``B0 B1 ..`` (what ``split(None, 3)`` leaves): two hex digits a byte, one space between, as
    the autopilot's client writes them, is read at once; any other spelling a word at a time."""
    if len(parts) < 3 or parts[0] != b"send":
        return None
    try:
        ident, length = int(parts[1], 16), int(parts[2], 16)
        data = _data_bytes(parts)
    except ValueError:
        return None
    extended = len(parts[1]) > 3
    if length != len(data) or length > 8 or ident > (0x1FFFFFFF if extended else 0x7FF):
        return None
    return ident, extended, data


def fast_send_frame(text: bytes) -> tuple[int, bytes] | None:
    """(id, data) of ``< send ID LEN B0 .. `` (up to its '>') spelled as the autopilot's
    client writes an extended frame, whose head ``parse_send_frame`` has read before
    (``keep_send_head``); None for anything else, which the general parse reads. The same
    frame as that parse's, with no split into words."""
    known = _send_heads.get(text[:18])
    if known is None:
        return None
    ident, length = known
    rest = text[18:]
    if len(rest) != 3 * length or rest[2::3] != _SPACES[length]:
        return None
    try:
        data = bytes.fromhex(rest.decode("ascii"))
    except (ValueError, UnicodeDecodeError):
        return None
    return (ident, data) if len(data) == length else None


def keep_send_head(text: bytes, ident: int, extended: bool, length: int) -> None:
    """Remember the head of a send message ``parse_send_frame`` read, if it is spelled as
    the autopilot's client spells an extended frame (for ``fast_send_frame``)."""
    if extended and 0 < length <= 8 and len(_send_heads) < MAX_HEADS:
        head = b"< send %08X %X " % (ident, length)
        if text.startswith(head):
            _send_heads[head] = (ident, length)


def _message(ident: int, extended: bool, data: bytes, timestamp_s: float,
             channel: str | None = None) -> can.Message:
    # as autopilot/outputs/socketcand.py's frame_message builds it: the SITL takes only the
    # protocol layer from the autopilot (tests/test_architecture.py), not its outputs
    # positional (timestamp, arbitration_id, is_extended_id, is_remote_frame, is_error_frame,
    # channel, dlc, data): python-can's constructor takes keywords ~40 % slower
    return can.Message(timestamp_s, ident, extended, False, False, channel, None, data)


def _data_bytes(parts: list[bytes]) -> bytes:
    """The data words of a send message (ValueError if one is not a byte in hex)."""
    if len(parts) == 4:
        text = parts[3].rstrip()
        if len(text) % 3 == 2 and text[2::3] == b" " * (len(text) // 3):
            try:
                return bytes.fromhex(text.decode("ascii"))
            except (ValueError, UnicodeDecodeError):   # "+1": int() takes it, as socketcand
                pass
    return bytes([int(b, 16) for b in b" ".join(parts[3:]).split()])


class _Client:
    def __init__(self, sock: socket.socket):
        self.sock = sock
        self.buffer = b""
        self.out: list[bytes] = []               # what a service call has for it: one write
        self.backlog = 0                         # bytes of it
        self.opened = False
        self.raw_since: float | None = None      # wall time rawmode was acknowledged


class SocketcandHub:
    """Serves one bus named ``channel`` on ``host:port`` (0: a free port, see ``port``)."""

    def __init__(self, host: str = "127.0.0.1", port: int = DEFAULT_PORT, channel: str = "can0"):
        self.channel = channel
        self.listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self.listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self.listener.bind((host, port))
        self.listener.listen(8)
        self.port = self.listener.getsockname()[1]
        self.listeners = [self.listener] + local_listener(socketcand_local_address(self.port),
                                                          backlog=8)
        self.nodes: list[NodeBus] = []
        self.from_nodes: deque[tuple[HubFrame, NodeBus]] = deque()
        self.clients: list[_Client] = []
        self._poller = select.poll()     # a look with no wait, every tick: half a select's cost
        self._readers: dict[int, socket.socket] = {}     # fd -> a listener or a client's socket
        for listener in self.listeners:
            self._watch(listener)
        self.frames_in = 0            # from TCP clients
        self.malformed = 0
        self.dropped = 0              # messages for clients that stopped reading

    def attach(self) -> can.BusABC:
        """A python-can bus for an in-process node: sees every frame on the hub but its own."""
        node = NodeBus(self)
        self.nodes.append(node)
        return node

    def fds(self) -> list:
        return self.listeners + [c.sock for c in self.clients]

    def service(self, timeout_s: float = 0.0) -> int:
        """Accept, read and forward what is waiting (up to ``timeout_s`` for it); the frames
        forwarded from TCP clients."""
        before = self.frames_in
        for sock in self._ready(timeout_s):
            if sock in self.listeners:
                self._accept(sock)
            else:
                client = next((c for c in self.clients if c.sock is sock), None)
                if client is not None:
                    self._read(client)
        self.pump()
        return self.frames_in - before

    def _ready(self, timeout_s: float) -> list:
        """The sockets with input (or a connection) waiting, within ``timeout_s``."""
        waiting = [c.sock for c in self.clients if c.out]
        if waiting and timeout_s > 0.0:          # a backlog: wake when it fits as well
            return select.select(self.fds(), waiting, [], timeout_s)[0]
        readers = self._readers
        return [readers[fd] for fd, _ in self._poller.poll(timeout_s * 1000.0) if fd in readers]

    def _watch(self, sock: socket.socket) -> None:
        self._poller.register(sock, select.POLLIN)
        self._readers[sock.fileno()] = sock

    def pump(self) -> int:
        """Forward the in-process nodes' frames to the TCP clients and the other nodes; how
        many. Each client gets what is due to it in one write (a write wakes its process)."""
        n = 0
        to = self._receivers(None) if self.from_nodes else []
        while self.from_nodes:
            frame, sender = self.from_nodes.popleft()
            for node in self.nodes:
                if node is not sender:
                    node.rx.append(frame)
            if to:                                # stamped when the node sent it
                text = frame_text(frame[0], frame[1], frame[2], frame[3])
                for c in to:
                    self._write(c, text)
            n += 1
        for client in list(self.clients):
            if client.out:
                self._flush(client)
        return n

    def serve_forever(self) -> None:
        while True:
            self.service(0.5)

    def close(self) -> None:
        for c in self.clients:
            c.sock.close()
        self.clients.clear()
        for listener in self.listeners:
            listener.close()
        for node in list(self.nodes):
            node.shutdown()

    # -- internals ---------------------------------------------------------------------------
    def _accept(self, listener: socket.socket) -> None:
        sock, _ = listener.accept()
        if sock.family != socket.AF_UNIX:
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        sock.setblocking(False)
        client = _Client(sock)
        self.clients.append(client)
        self._watch(sock)
        self._write(client, b"< hi >")

    def _drop(self, client: _Client) -> None:
        fd = client.sock.fileno()
        if self._readers.pop(fd, None) is not None:
            self._poller.unregister(fd)
        client.sock.close()
        if client in self.clients:
            self.clients.remove(client)

    def _read(self, client: _Client) -> None:
        try:
            data = client.sock.recv(READ_CHUNK)
        except BlockingIOError:
            return
        except OSError:
            data = b""
        if not data:
            self._drop(client)
            return
        *messages, client.buffer = (client.buffer + data).split(b">")
        if len(client.buffer) > MAX_LINE:           # no message can be this long: noise
            self.malformed += 1
            client.buffer = b""
        raw = client.raw_since is not None
        for text in messages:
            fast = fast_send_frame(text) if raw else None
            if fast is not None:                    # the usual message: a frame
                self._take(client, fast[0], True, fast[1])
                continue
            start = text.rfind(b"<")
            if start < 0:
                continue                            # noise between messages
            if text.find(b"<") < start:  # no message holds a '<': what precedes the last is a
                self.malformed += 1      # message cut short (a client interrupted mid-write)
            self._command(client, text, start)

    def _command(self, client: _Client, text: bytes, start: int) -> None:
        """One message, its '<' at ``start``, up to (not with) its '>'."""
        words = text[start + 1:].split(None, 3)
        verb = words[0] if words else b""
        if verb == b"send" and client.raw_since is not None:
            sent = parse_send_frame(words)
            if sent is None:
                self.malformed += 1
                return
            if start == 0:
                keep_send_head(text, sent[0], sent[1], len(sent[2]))
            self._take(client, sent[0], sent[1], sent[2])
        elif verb == b"open":
            if len(words) == 2 and words[1] == self.channel.encode():
                client.opened = True
                self._write(client, b"< ok >")
            else:
                self._write(client, b"< error no bus %s >" % b" ".join(words[1:]).strip())
        elif verb == b"rawmode" and client.opened:
            self._write(client, b"< ok >")
            client.raw_since = time.monotonic()
        elif verb == b"echo":
            self._write(client, b"< echo >")
        else:
            self.malformed += 1
            self._write(client, b"< error unsupported >")

    def _take(self, client: _Client, ident: int, extended: bool, data: bytes) -> None:
        """A frame ``client`` sent: to every node, and to the other clients."""
        self.frames_in += 1
        frame: HubFrame = (ident, extended, data, 0.0, None)
        for node in self.nodes:
            node.rx.append(frame)
        if len(self.clients) > 1:
            self._broadcast(frame, client)

    def _broadcast(self, frame: HubFrame, sender: _Client) -> None:
        to = self._receivers(sender)
        if to:
            text = frame_text(frame[0], frame[1], frame[2], time.time())
            for c in to:
                self._write(c, text)

    def _receivers(self, sender: _Client | None) -> list[_Client]:
        """The raw-mode clients a frame from ``sender`` reaches (a node's: None)."""
        now = time.monotonic()
        return [c for c in self.clients
                if c is not sender and c.raw_since is not None and now - c.raw_since >= RAW_GRACE_S]

    def _write(self, client: _Client, data: bytes) -> None:
        if client.backlog > MAX_BACKLOG:
            # a client that stopped reading loses frames, as a full SocketCAN receive queue
            # does: the bus must not stall for one slow listener
            self.dropped += 1
            return
        client.out.append(data)
        client.backlog += len(data)

    def _flush(self, client: _Client) -> None:
        """Write what is queued for ``client`` at once; what the socket takes not (its buffer
        full) waits for the next call, so no message is ever cut."""
        data = b"".join(client.out)
        try:
            sent = client.sock.send(data)
        except BlockingIOError:
            sent = 0
        except OSError:                 # gone
            self._drop(client)
            return
        client.out = [data[sent:]] if sent < len(data) else []
        client.backlog = len(data) - sent


class NodeBus(can.BusABC):
    """An in-process node's bus on the hub: frames in a deque, read and written in the hub's
    own thread. Written here rather than python-can's ``virtual`` bus, which serves threads:
    a Queue with its lock and a deepcopy of every frame for every receiver (~12 us a frame,
    several frames every lockstep tick); a frame handed out here is shared, and no node
    changes a frame it received. Beside python-can's ``recv`` and ``send``, ``recv_raw`` and
    ``send_transfer`` move a frame's bytes with no can.Message (sitl/esc_nodes.py)."""

    def __init__(self, hub: SocketcandHub):
        super().__init__(channel=hub.channel)
        self.channel = hub.channel
        self.hub: SocketcandHub | None = hub
        self.rx: deque[HubFrame] = deque()

    def recv(self, timeout: float | None = None) -> can.Message | None:
        """The next frame that passes the filters, or None: never waits, since the hub's owner
        fills ``rx`` in this thread and nothing arrives meanwhile (BusABC.recv's wait loop
        and its log call cost more than the read, every frame of every tick)."""
        rx = self.rx
        while rx:
            ident, extended, data, stamp, sent = rx.popleft()
            msg = sent if sent is not None else _message(ident, extended, data, stamp,
                                                         self.channel)
            if self._filters is None or self._matches_filters(msg):
                return msg
        if timeout is None:
            raise can.CanOperationError("recv() without a timeout on a hub node: nothing can "
                                        "arrive until the hub's owner services the hub")
        return None

    def recv_raw(self) -> tuple[int, bool, bytes] | None:
        """The next data frame as (id, extended, data), never waiting; None when there is none.
        Remote and error frames are passed over (they carry no data); with filters set, the
        frames ``recv`` would give."""
        while True:
            if self._filters is not None:
                msg = self.recv(0.0)
                if msg is None:
                    return None
            elif self.rx:
                ident, extended, data, _, msg = self.rx.popleft()
                if msg is None:
                    return ident, extended, data
            else:
                return None
            if not (msg.is_remote_frame or msg.is_error_frame):
                return msg.arbitration_id, msg.is_extended_id, bytes(msg.data)

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        return self.recv(timeout), True

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        hub = self._hub()
        msg.timestamp = time.time()
        hub.from_nodes.append(((msg.arbitration_id, msg.is_extended_id, bytes(msg.data),
                                msg.timestamp, msg), self))

    def send_transfer(self, can_id: int, frames: Sequence[bytes]) -> None:
        """A DroneCAN transfer's frames (extended id ``can_id``, each frame's data), as ``send``
        would put each on the hub."""
        hub = self._hub()
        now = time.time()
        for data in frames:
            hub.from_nodes.append(((can_id, True, data, now, None), self))

    def _hub(self) -> SocketcandHub:
        if self.hub is None:
            raise can.CanOperationError("the bus is shut down")
        return self.hub

    def shutdown(self) -> None:
        super().shutdown()
        if self.hub is not None and self in self.hub.nodes:
            self.hub.nodes.remove(self)
        self.hub = None
