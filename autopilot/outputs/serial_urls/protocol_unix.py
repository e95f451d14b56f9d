"""``unix://`` for pySerial's ``serial_for_url``: a serial port that is a Unix-domain stream
socket, ``unix://@NAME`` (Linux's abstract namespace) or ``unix:///path/to/socket``.

What the SITL's thruster board serves on this machine (sitl/thruster_board.py, ``BoardSocket``),
as ArduPilot's SITL serves its serial ports on sockets (``--serial1=tcp:5762``): a pty hands
every write to a kernel worker thread before the reader sees it (3.7 context switches a
lockstep tick on this 2-core machine, against 0.4 over a socket), a socket hands it straight to
the reader. pySerial's own ``socket://`` is TCP, and its ``in_waiting`` says only 0 or 1;
this is that handler over AF_UNIX with the real count (FIONREAD); a read that does not wait
(``timeout`` 0, as SerialOutput opens its port) is a poll(2), and the read only when there is
something (an empty read's EAGAIN costs twice the poll), and a write the socket takes whole (a
frame, the usual case) one system call: pySerial's socket port selects before each read and
after each write. Waiting reads and writes are pySerial's.
"""
from __future__ import annotations

import fcntl
import select
import socket
import sys
import termios

from serial.serialutil import PortNotOpenError, SerialException, to_bytes
from serial.urlhandler import protocol_socket

SCHEME = "unix://"
_INT = bytes(4)                 # FIONREAD's answer: a C int


def socket_address(url: str) -> str:
    """The AF_UNIX address of ``url``: ``@NAME`` is the abstract name NAME."""
    if not url.lower().startswith(SCHEME) or len(url) == len(SCHEME):
        raise SerialException(f"expected unix://@NAME or unix:///PATH, got {url!r}")
    path = url[len(SCHEME):]
    return "\0" + path[1:] if path.startswith("@") else path


class Serial(protocol_socket.Serial):
    """pySerial's socket port, connected over AF_UNIX."""

    def open(self) -> None:
        self.logger = None
        if self._port is None:
            raise SerialException("Port must be configured before it can be used.")
        if self.is_open:
            raise SerialException("Port is already open.")
        sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        try:
            sock.connect(self.from_url(self.portstr))
        except OSError as exc:
            sock.close()
            raise SerialException(f"Could not open port {self.portstr}: {exc}") from exc
        sock.setblocking(False)
        self._socket = sock
        self._poller = select.poll()
        self._poller.register(sock, select.POLLIN)
        self.is_open = True
        self.reset_input_buffer()

    def from_url(self, url: str) -> str:
        return socket_address(url)

    @property
    def in_waiting(self) -> int:
        if not self.is_open:
            raise PortNotOpenError()
        return int.from_bytes(fcntl.ioctl(self._socket, termios.FIONREAD, _INT), sys.byteorder)

    def read(self, size: int = 1) -> bytes:
        if not self.is_open:
            raise PortNotOpenError()
        if self._timeout != 0:
            return super().read(size)
        if not self._poller.poll(0):          # nothing waiting (cheaper than recv's EAGAIN)
            return b""
        try:
            data = self._socket.recv(size)
        except BlockingIOError:
            return b""
        except OSError as exc:
            raise SerialException(f"read failed: {exc}") from exc
        if not data:
            raise SerialException("socket disconnected")
        return data

    def write(self, data) -> int:
        if not self.is_open:
            raise PortNotOpenError()
        d = to_bytes(data)
        try:
            sent = self._socket.send(d)
        except BlockingIOError:
            sent = 0
        except OSError as exc:
            raise SerialException(f"write failed: {exc}") from exc
        return sent if sent == len(d) else sent + super().write(d[sent:])

    def close(self) -> None:
        """Close at once (pySerial's TCP port waits 0.3 s for servers that reconnect slowly)."""
        if self.is_open:
            if self._socket is not None:
                self._socket.close()
                self._socket = None
            self.is_open = False
