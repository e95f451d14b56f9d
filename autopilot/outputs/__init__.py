"""Thruster output drivers behind one interface (DESIGN 4.6): HIL to the SITL, CAN, serial;
and the registry that opens one by its type name (``OUTPUTS``)."""
from __future__ import annotations

from typing import Callable, Optional, Protocol, Sequence

from autopilot.messages import ThrusterReport


class ThrusterOutput(Protocol):
    def send(self, time_s: float, commands: Sequence[float], armed: bool) -> None:
        """Emit normalised thruster commands (-1..1) for the sample at ``time_s``."""
        ...

    def stop(self) -> None:
        """Command zero thrust on every thruster (disarm, exit)."""
        ...

    def poll(self, now_s: float) -> None:
        """Read the feedback waiting (ESC status), never blocking."""
        ...

    def reports(self, now_s: float) -> Sequence[ThrusterReport] | None:
        """Per thruster, what its ESC last said; None when the path has no feedback (HIL)."""
        ...

    def reset_faults(self) -> None:
        """Accept faulted ESCs back (the runtime calls it on disarm)."""
        ...


# The registry, as python-can's ``can.interfaces`` (a name -> how to open it): each opener takes
# the output's config (autopilot/protocol/thruster_bus.py), the sensor link (for the lockstep
# echo) and the thruster count, and returns the driver and what to close after its final zero
# command (a CAN bus, a serial port; None).
from autopilot.outputs.can import make_output, open_bus  # noqa: E402
from autopilot.outputs.hil import EchoedOutput, HilOutput  # noqa: E402
from autopilot.outputs.serial_link import SerialOutput, open_port  # noqa: E402

Opened = tuple[ThrusterOutput, Optional[Callable[[], None]]]


def _open_hil(config, link, n_thrusters: int) -> Opened:
    return HilOutput(link, n_thrusters), None


def _open_can(config, link, n_thrusters: int) -> Opened:
    bus = open_bus(config)
    return EchoedOutput(make_output(config, bus), link), bus.shutdown   # graceful: socketcand.py


def _open_serial(config, link, n_thrusters: int) -> Opened:
    port = open_port(config.device, config.baudrate)
    return EchoedOutput(SerialOutput(port, n_thrusters), link), port.close


OUTPUTS: dict[str, Callable[..., Opened]] = {"hil": _open_hil, "can": _open_can,
                                             "serial": _open_serial}
