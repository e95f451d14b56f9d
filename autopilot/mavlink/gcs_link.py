"""The autopilot's ground-station transport: MAVLink 2 over UDP to 127.0.0.1:14550
(QGroundControl) and :14540 (APIs), answering whoever speaks to it (autopilot/mavlink/peers.py),
signed once a key is set (autopilot/mavlink/signing.py), with a .tlog of both directions. What
is said over it lives in the protocol modules beside this one.

Garbage cannot jam it: a MAVLink frame never spans UDP datagrams, so each datagram is parsed on
its own (a truncated frame or a stray ``fd ff`` swallows nothing after it); each ``read`` takes
at most ``MAX_DATAGRAMS_PER_READ`` from the socket and parses a bounded, per-sender fair share
of them (autopilot/mavlink/inbox.py), so one sender starves neither the loop nor the others.

What goes out is packed message by message and sent a datagram per peer for what a loop has to
say (``queue`` then ``flush``; ``send_all``), several MAVLink packets in a datagram of at most
``MAX_DATAGRAM_BYTES``, as PX4 and ArduPilot send them: a packet never spans two datagrams, and
every ground station parses a datagram as a byte stream (QGroundControl's MAVLinkProtocol,
MAVSDK's MavlinkReceiver, pymavlink's parse_buffer). A loopback ``sendto`` costs ~8 us, more
than packing the message: a tick's telemetry burst now takes one per peer, not one per message
and peer.
"""
from __future__ import annotations

import socket
import struct
import time
from pathlib import Path

from autopilot.mavlink.inbox import Inbox
from autopilot.mavlink.peers import PeerTable
from autopilot.mavlink.signing import KEY_FILE_NAME, KeyFile, VehicleSigning
from autopilot.protocol.frames import pack_message
from autopilot.protocol.mavlink_dialect import mavlink


DEFAULT_PEERS = (("127.0.0.1", 14550), ("127.0.0.1", 14540))
MAX_DATAGRAMS_PER_READ = 1024   # read off the socket per loop (cheap; parsing is in Inbox)
MAX_DATAGRAM_BYTES = 1400       # a datagram sent: under a 1500-byte Ethernet MTU less the IP
                                # and UDP headers, so never fragmented on the tether
HOUSEKEEPING_S = 0.01           # wall s between the signing clock's and the peers' upkeep
                                # while nothing arrives (a loop can turn every 100 us)


def parse_datagram(data: bytes) -> list:
    """The MAVLink messages of one datagram, without state carried to the next one."""
    parser = mavlink.MAVLink(None)
    parser.robust_parsing = True
    return [m for m in parser.parse_buffer(data) or [] if m.get_type() != "BAD_DATA"]


def addressed_to(msg, sysid: int, compid: int) -> bool:
    """Is ``msg`` for component ``compid`` of system ``sysid``? (mavlink.io "Routing":
    target_system ours or 0, broadcast, and target_component ours or 0.) A target field the
    message does not have counts as 0: SET_MODE has no target_component."""
    return (getattr(msg, "target_system", 0) in (0, sysid)
            and getattr(msg, "target_component", 0) in (0, compid))


def _datagrams(packets: list[bytes], limit: int) -> list[bytes]:
    """``packets`` joined, in order, into datagrams of at most ``limit`` bytes each."""
    out: list[bytes] = []
    held: list[bytes] = []
    size = 0
    for packet in packets:
        if held and size + len(packet) > limit:
            out.append(b"".join(held))
            held, size = [], 0
        held.append(packet)
        size += len(packet)
    out.append(b"".join(held))
    return out


class TlogWriter:
    """MAVLink telemetry log: each record an 8-byte big-endian microsecond time + the packet."""

    def __init__(self, path: Path):
        self.file = open(path, "wb")

    def write(self, time_us: int, packet: bytes) -> None:
        self.file.write(struct.pack(">Q", time_us) + packet)

    def close(self) -> None:
        self.file.close()


class GcsLink:
    def __init__(self, peers=DEFAULT_PEERS, tlog: Path | None = None, sysid: int = 1,
                 compid: int = 1, bind: tuple[str, int] = ("127.0.0.1", 0),
                 state_dir: Path | None = None, clock=time.time):
        """``bind``: the local address; on the vehicle ("0.0.0.0", 14555) so that a ground
        station on the tether can also reach it first (config/pi/autopilot.yaml).
        ``state_dir``: where the signing key persists (None: a key lives until exit). A
        broken key file raises ValueError."""
        self.mav = mavlink.MAVLink(None, sysid, compid)      # packs (and signs) what is sent
        self.signing = VehicleSigning(
            self.mav, KeyFile(state_dir / KEY_FILE_NAME) if state_dir is not None else None,
            clock)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(bind)
        self.sock.setblocking(False)
        self.peers = PeerTable(peers)
        self.inbox = Inbox()
        self.tlog = TlogWriter(tlog) if tlog is not None else None
        self.wall0_us = int(time.time() * 1e6)
        self.sim_time_s = 0.0
        self.kept_s = -HOUSEKEEPING_S     # wall time of the last upkeep
        self.unpackable = 0        # messages not sent: a field beyond its wire type
        self._queued: list[bytes] = []     # packed, for the next flush

    @property
    def dropped(self) -> int:
        """Datagrams dropped unparsed: their sender's backlog was full."""
        return self.inbox.dropped

    def pending(self) -> bool:
        """Datagrams read but not parsed yet (the next ``read`` serves them)."""
        return bool(self.inbox)

    def fileno(self) -> int:
        return self.sock.fileno()

    def _stamp(self) -> int:
        return self.wall0_us + int(self.sim_time_s * 1e6)

    def send(self, msg, time_s: float | None = None) -> None:
        """Send one message to every peer now (and to the tlog); ``time_s`` stamps the tlog
        record."""
        self.send_all((msg,), time_s)

    def send_all(self, msgs, time_s: float | None = None) -> None:
        """Send ``msgs``, in order, in as few datagrams per peer as they fit in."""
        for msg in msgs:
            self.queue(msg, time_s)
        self.flush()

    def queue(self, msg, time_s: float | None = None) -> None:
        """Pack ``msg`` now (its sequence number and signature are of this moment) and log it;
        it leaves with the next ``flush``."""
        if time_s is not None:
            self.sim_time_s = time_s
        mav = self.mav
        try:
            packet = pack_message(mav, msg)
        except (OverflowError, struct.error):
            self.unpackable += 1   # a runaway estimate (a float beyond float32): not this one
            return
        # What pymavlink's MAVLink.send does after packing: the next packet's sequence number
        # (a ground station counts the link's losses by its gaps: QGroundControl's
        # MAVLinkProtocol, pymavlink's mavutil).
        mav.seq = (mav.seq + 1) % 256
        mav.total_packets_sent += 1
        mav.total_bytes_sent += len(packet)
        self._queued.append(packet)
        if self.tlog is not None:
            self.tlog.write(self._stamp(), packet)

    def flush(self) -> None:
        """Send what is queued to every peer, whole packets of at most MAX_DATAGRAM_BYTES a
        datagram (a larger packet alone)."""
        if not self._queued:
            return
        datagrams = _datagrams(self._queued, MAX_DATAGRAM_BYTES)
        self._queued = []
        for peer in self.peers:
            for datagram in datagrams:
                try:
                    self.sock.sendto(datagram, peer)
                except OSError:
                    pass     # nobody listening on that port: UDP, fine

    def read(self, readable: bool = True) -> list:
        """What the socket holds (a bounded share of it), each accepted message with
        ``source_addr`` = (host, port) of its sender; a sender of an accepted message becomes
        a peer (it is answered from now on). ``readable`` False: a select has just found the
        socket empty, so only the datagrams already queued are served, and the upkeep runs
        at most every ``HOUSEKEEPING_S`` (an empty read is a failed system call)."""
        now = time.monotonic()
        if not readable and not self.inbox:
            if now - self.kept_s >= HOUSEKEEPING_S:
                self._upkeep(now)
            return []
        self._upkeep(now)
        if readable:
            self._receive()
        out: list = []
        for addr, data in self.inbox.take():
            out += self._accept(data, addr, now)
        return out

    def _receive(self) -> None:
        """Queue what the socket holds (at most MAX_DATAGRAMS_PER_READ)."""
        for _ in range(MAX_DATAGRAMS_PER_READ):
            try:
                data, addr = self.sock.recvfrom(65536)
            except (BlockingIOError, OSError):
                break
            self.inbox.put(addr, data)

    def _upkeep(self, now: float) -> None:
        """The signing timestamp follows the wall clock; silent peers expire."""
        self.kept_s = now
        self.signing.poll()
        self.peers.expire(now)

    def _accept(self, data: bytes, addr, now: float) -> list:
        """One datagram's messages that pass signing (the rest dropped and counted there)."""
        out = []
        for m in parse_datagram(data):
            if not self.signing.accept(m):
                continue
            m.source_addr = addr
            if self.tlog is not None:
                self.tlog.write(self._stamp(), m.get_msgbuf())
            out.append(m)
        if out:
            self.peers.heard(addr, now)
        return out

    def close(self) -> None:
        self.signing.flush()
        if self.tlog is not None:
            self.tlog.close()
        self.sock.close()
