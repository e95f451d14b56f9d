"""The autopilot's sensor input on the vehicle: MAVLink 2 from the sensor board over a UART.

The sensor board sends what the SITL sends (docs/sitl_protocol.md): HIL_GPS and ODOMETRY
(USBL fix, DVL tracks) as they come due, then HIL_SENSOR, which closes each control tick. This
link has SimLink's interface (autopilot/links/sim_link.py), so the runtime serves either one
unchanged: ``connect``, ``connected``, ``fileno`` (for select), ``read``, ``close``,
``send_actuators``, ``bad_bytes`` and ``mav``.

The port is pyserial's (``serial.serial_for_url``: a device path such as /dev/ttyAMA0, or a
URL whose port has a file descriptor to select on, such as ``socket://HOST:PORT`` for a
serial-to-TCP bridge), opened non-blocking and with an exclusive lock, so that a second
autopilot started by hand on the bench fails to open it instead of stealing half the bytes.
"""
from __future__ import annotations

import serial

from autopilot.links.sim_link import AUTOPILOT_COMPID, AUTOPILOT_SYSID
from autopilot.protocol.sitl_link import TICK_MESSAGES
from autopilot.protocol.transport import READ_CHUNK, MavlinkStream

DEFAULT_BAUDRATE = 921600
RETRY_S = 0.1             # between attempts to open a port that is not there (yet)


class SerialSensorLink(MavlinkStream):
    """MAVLink 2 sensor messages from a serial port, with SimLink's interface.

    ``connect``: a USB adapter that is still enumerating, or a port held by another process, is
    retried every RETRY_S; ``last_error`` says why the last attempt failed (permission denied,
    the lock). Each connection starts a fresh parser: a half message from before the loss must
    not swallow the first good one."""

    retry_s = RETRY_S

    def __init__(self, device: str, baudrate: int = DEFAULT_BAUDRATE):
        super().__init__(AUTOPILOT_SYSID, AUTOPILOT_COMPID, TICK_MESSAGES)
        self.device = device
        self.baudrate = baudrate
        self.last_error: str | None = None   # why the port failed to open or went away

    def _open(self) -> serial.SerialBase:
        return serial.serial_for_url(self.device, baudrate=self.baudrate, timeout=0,
                                     exclusive=True)

    def _failed(self, exc: OSError) -> None:     # SerialException is an OSError
        self.last_error = str(exc)

    def attach(self, stream) -> None:
        super().attach(stream)
        self.last_error = None

    def read(self) -> list | None:
        """Messages from what the port holds now (possibly none); None when the port has gone.

        A vanished device (USB unplugged, the pty's other end closed) makes pyserial raise: the
        link closes and ``connected`` turns False, and the runtime reconnects. An empty read is
        not a loss here, unlike a TCP EOF: a UART has no end of stream."""
        if self.stream is None:
            return None
        try:
            data = self.stream.read(READ_CHUNK)
        except OSError as exc:
            self.last_error = str(exc)
            self.close()
            return None
        if not data:
            return []
        return self.messages(data)

    def send_actuators(self, time_usec: int, controls, mode: int, flags: int) -> None:
        """Writes nothing: the sensor board does not want HIL_ACTUATOR_CONTROLS echoes.

        On the vehicle the thrusters are driven by the CAN or serial output; this exists only
        so that anything written for SimLink (HilOutput) runs against this link harmlessly."""
