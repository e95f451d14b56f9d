"""A socketcand client for python-can with a tick's frames in one write (issue 14, item 4).

python-can's own client (``interface="socketcand"``) writes each frame with its own
``sendall`` and a TCP_QUICKACK ``setsockopt``, reads a frame at a time through a growing
``str``, and speaks TCP only. A lockstep tick sends a two-frame RawCommand and, every tenth of
a second, takes six ESCs' Status (three frames each) and their NodeStatus; each write is a
system call that wakes the other process, and over loopback TCP one costs about four times what
it costs over a Unix-domain socket (benchmarks/sitl_speed.py). ``SocketcandBus`` is a python-can
bus (``can.BusABC``: the same ``send``, ``recv``, filters and ``can.Message``) that

- ``send_frames``: writes frames in one ``sendall`` (python-can's API has no batch send), and
  ``send_transfer`` a DroneCAN transfer's frames from their bytes (autopilot/outputs/can.py);
- ``local``: connects to the SITL hub's Unix-domain name for the port instead of TCP (a hub on
  this machine; sitl/socketcand_hub.py listens at both), TCP otherwise (a socketcand daemon in
  front of a vehicle's ``can0``, or a hub on another machine);
- parses every message of a read at once, from bytes, and ``recv_raw`` hands out a frame's bytes
  with no ``can.Message`` built (python-can's constructor costs more than the parse);
- closes gracefully: its write side shut (a FIN behind the frames written), its input read
  until the server closes too (``CLOSE_LINGER_S`` at most). A TCP socket closed with input
  unread (the ESCs' Status keeps coming) sends a reset instead, and frames still queued on
  either side, the final zero command among them, can be lost.

The text on the wire is socketcand's raw mode (doc/protocol.md of socketcand), as python-can
writes it; TCP_NODELAY is set (a frame must not wait for the previous one's ACK); QUICKACK is not
(with Nagle off no write waits for an ACK).
"""
from __future__ import annotations

import binascii
import select
import socket
import time
from collections import deque
from typing import Final, Iterable, Sequence

import can

from autopilot.protocol.transport import READ_CHUNK, socketcand_local_address

CONNECT_TIMEOUT_S = 10.0   # as python-can's client: the server may still be starting
HANDSHAKE_TIMEOUT_S = 5.0
CLOSE_LINGER_S = 0.5       # the server's goodbye awaited this long at most
MAX_PENDING: Final = 200      # bytes without a '>': no message is this long, the rest is noise
MAX_SEND_HEADS: Final = 256   # ids whose text send_text keeps (a monitor may send many)


_send_heads: Final[dict[int, bytes]] = {}  # id << 8 | dlc << 1 | extended -> b"< send ID LEN "


def send_text(msg: can.Message) -> bytes:
    """``< send ID LEN B0 B1 .. >`` (extended ids as 8 hex digits, standard as 3)."""
    dlc = msg.dlc
    return data_text(msg.arbitration_id, msg.is_extended_id, dlc, bytes(msg.data[:dlc]))


def data_text(ident: int, extended: bool, dlc: int, data: bytes) -> bytes:
    """``send_text`` of a frame's parts. The text up to the data is kept per id and length: a
    tick's frames have two or three ids (RawCommand, NodeStatus), and formatting them each time
    cost half the function."""
    key = ident << 8 | dlc << 1 | (1 if extended else 0)    # an int: no tuple made a frame
    head = _send_heads.get(key)
    if head is None:
        ident_text = b"%08X" % (ident & 0x1FFFFFFF) if extended else b"%03X" % (ident & 0x7FF)
        head = b"< send %s %X " % (ident_text, dlc)
        if len(_send_heads) < MAX_SEND_HEADS:
            _send_heads[key] = head
    return head + binascii.hexlify(data, b" ") + b" >"


# A frame as read: (id, extended, data, timestamp s, error frame); a can.Message is built from
# it only for ``recv`` (``recv_raw`` hands out the bytes: CanOutput's poll).
ServerFrame = tuple[int, bool, bytes, float, bool]


def parse_frame(text: bytes) -> ServerFrame | None:
    """One server message up to (not with) its '>' -> a received frame's parts; None if it is
    not a frame (as python-can reads them: ``< frame ID SEC.USEC DATA >``,
    ``< error ID SEC.USEC >``)."""
    ident = _frame_heads.get(text[:17])
    if ident is not None:                        # "< frame ID " of an extended id read before
        frame = _known_frame(text, ident)
        if frame is not None:
            return frame
    start = text.rfind(b"<")
    words = text[start + 1:].split() if start >= 0 else []
    if len(words) < 3 or words[0] not in (b"frame", b"error"):
        return None
    try:
        ident, timestamp = int(words[1], 16), float(words[2])
        data = binascii.unhexlify(words[3]) if len(words) > 3 and words[0] == b"frame" else b""
    except (ValueError, binascii.Error):
        return None
    if words[0] == b"error":            # socketcand sends no details: one zero byte, as python-can
        return ident & 0x1FFFFFFF, True, b"\x00", timestamp, True
    if start == 0 and len(words[1]) == 8 and len(_frame_heads) < MAX_SEND_HEADS:
        head = b"< frame %s " % words[1]
        if text.startswith(head):
            _frame_heads[head] = ident
    return ident, len(words[1]) != 3, data, timestamp, False


_frame_heads: Final[dict[bytes, int]] = {}  # "< frame ID " (8 hex digits) -> the id


def _known_frame(text: bytes, ident: int) -> ServerFrame | None:
    """``parse_frame`` of ``< frame ID SEC.USEC DATA `` spelled as socketcand (and the SITL's
    hub) writes it, the head's id known: no split into words; None for any other spelling,
    left to the general parse."""
    stamp, _, rest = text[17:].partition(b" ")
    if rest[-1:] != b" " or b" " in rest[:-1]:
        return None
    try:
        return ident, True, binascii.unhexlify(rest[:-1]), float(stamp), False
    except (ValueError, binascii.Error):
        return None


def frame_message(frame: ServerFrame, channel) -> can.Message:
    """A frame from ``parse_frame`` as the can.Message ``recv`` gives."""
    ident, extended, data, timestamp, error = frame
    if error:
        return can.Message(timestamp=timestamp, arbitration_id=ident, is_error_frame=True,
                           data=data, is_extended_id=True, is_rx=True, channel=channel)
    # positional (timestamp, arbitration_id, is_extended_id, is_remote_frame, is_error_frame,
    # channel, dlc, data): python-can's constructor takes keywords ~40 % slower
    return can.Message(timestamp, ident, extended, False, False, channel, None, data)


def split_frames(stream: bytes) -> tuple[list[ServerFrame], bytes]:
    """The frames of the whole messages in ``stream``, and what follows the last one (a
    message still arriving; dropped as noise beyond ``MAX_PENDING`` bytes)."""
    *whole, rest = stream.split(b">")
    frames = []
    for text in whole:
        frame = parse_frame(text)
        if frame is not None:
            frames.append(frame)
    return frames, (rest if len(rest) <= MAX_PENDING else b"")


def _connect(host: str, port: int, local: bool, timeout_s: float) -> socket.socket:
    deadline = time.monotonic() + timeout_s
    while True:
        if local:
            sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
            address: str | tuple[str, int] = socketcand_local_address(port)
        else:
            sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            address = (host, port)
        try:
            sock.connect(address)
            return sock
        except OSError as exc:
            sock.close()
            if time.monotonic() > deadline:
                where = f"@{socketcand_local_address(port)[1:]}" if local else f"{host}:{port}"
                raise can.CanInitializationError(f"socketcand at {where}: {exc}") from exc
            time.sleep(0.05)


class SocketcandBus(can.BusABC):
    """The bus ``channel`` of the socketcand server at ``host:port`` (``local``: at the SITL
    hub's Unix-domain name for ``port``). A server that closes raises CanOperationError on the
    next read, and OSError on the next write."""

    def __init__(self, channel: str, host: str = "127.0.0.1", port: int = 29536,
                 local: bool = False, connect_timeout_s: float = CONNECT_TIMEOUT_S, **kwargs):
        self._rx: deque[ServerFrame] = deque()
        self._pending = b""
        self.channel = channel
        self.sock = _connect(host, port, local, connect_timeout_s)
        self._poller = select.poll()          # a look costs half a select's, once a tick
        self._poller.register(self.sock, select.POLLIN)
        try:
            self._handshake(channel)
        except (OSError, can.CanError):
            self.sock.close()
            raise
        self.channel_info = f"socketcand on {channel}@{host}:{port}" + \
            (" (local)" if local else "")
        super().__init__(channel=channel, **kwargs)

    def _handshake(self, channel: str) -> None:
        self._expect(b"< hi >")
        self.sock.sendall(b"< open %s >" % channel.encode())
        self._expect(b"< ok >")
        self.sock.sendall(b"< rawmode >")
        self._expect(b"< ok >")

    def _expect(self, reply: bytes) -> None:
        """Read the server's next message; CanInitializationError unless it is ``reply``.
        What follows it in the same read (frames) is kept for ``recv``."""
        deadline = time.monotonic() + HANDSHAKE_TIMEOUT_S
        while b">" not in self._pending:
            left = deadline - time.monotonic()
            if left <= 0 or not select.select([self.sock], [], [], left)[0]:
                raise can.CanInitializationError(f"socketcand: no {reply.decode()} in time")
            chunk = self.sock.recv(4096)
            if not chunk:
                raise can.CanInitializationError("socketcand: the server closed the connection")
            self._pending += chunk
        message, _, self._pending = self._pending.partition(b">")
        if b" ".join(message.split()) + b" >" != reply:
            got = (message + b">").decode(errors="replace")
            raise can.CanInitializationError(f"socketcand: expected {reply.decode()}, got {got}")

    # -- sending ------------------------------------------------------------------------------
    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        self.sock.sendall(send_text(msg))

    def send_frames(self, msgs: Iterable[can.Message]) -> None:
        self.sock.sendall(b"".join([send_text(m) for m in msgs]))

    def send_transfer(self, can_id: int, frames: Sequence[bytes]) -> None:
        """A DroneCAN transfer's frames (extended id ``can_id``, each frame's data) in one write,
        as ``send_frames`` writes them, with no ``can.Message`` built for them."""
        self.sock.sendall(b"".join([data_text(can_id, True, len(data), data) for data in frames]))

    # -- receiving ----------------------------------------------------------------------------
    def recv(self, timeout: float | None = None) -> can.Message | None:
        if timeout != 0 or self._filters is not None:
            return super().recv(timeout)
        return self._recv_internal(0.0)[0]      # a poll: BusABC's wait loop is for waiting

    def recv_raw(self) -> tuple[int, bool, bytes] | None:
        """The next data frame waiting as (id, extended, data), never waiting; None when there
        is none. Error frames are passed over; with filters set, the frames ``recv`` gives."""
        while True:
            if self._filters is not None:
                msg = self.recv(0.0)
                if msg is None:
                    return None
                if not msg.is_error_frame:
                    return msg.arbitration_id, msg.is_extended_id, bytes(msg.data)
                continue
            if not self._rx and not self._fill(0.0):
                return None
            ident, extended, data, _, error = self._rx.popleft()
            if not error:
                return ident, extended, data

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        if not self._rx and not self._fill(timeout):
            return None, False
        return (frame_message(self._rx.popleft(), self.channel) if self._rx else None), False

    def _fill(self, timeout: float | None) -> bool:
        """Read what the server sent (waiting up to ``timeout``); whether a frame came."""
        try:
            if not self._poller.poll(None if timeout is None else timeout * 1000.0):
                return False
            chunk = self.sock.recv(READ_CHUNK)
        except OSError as exc:
            raise can.CanOperationError(f"socketcand: {exc}") from exc
        if not chunk:
            raise can.CanOperationError("socketcand: the server closed the connection")
        frames, self._pending = split_frames(self._pending + chunk)
        self._rx.extend(frames)
        return bool(self._rx)

    def fileno(self) -> int:
        return self.sock.fileno()

    def shutdown(self) -> None:
        """Close gracefully (the module's docstring says why)."""
        if self.sock.fileno() >= 0:
            try:
                self.sock.shutdown(socket.SHUT_WR)
                deadline = time.monotonic() + CLOSE_LINGER_S
                while (left := deadline - time.monotonic()) > 0:
                    if select.select([self.sock], [], [], left)[0] and not self.sock.recv(65536):
                        break                           # the server's EOF: all delivered
            except OSError:
                pass
            self.sock.close()
        super().shutdown()
