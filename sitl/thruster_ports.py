"""Where the SITL's thrusters take their commands from (``rov-sitl --thrusters hil|can|serial``).

- ``hil``: the values in the autopilot's HIL_ACTUATOR_CONTROLS (the default).
- ``can``: simulated DroneCAN ESCs (sitl/esc_nodes.py) on a bus the SITL serves as a socketcand
  hub (sitl/socketcand_hub.py) on 127.0.0.1; the autopilot's CAN output connects to it.
- ``serial``: the simulated thruster board (sitl/thruster_board.py) on a Unix-domain socket
  (``--serial-link local``, the default: the autopilot opens its ``unix://@NAME`` URL with
  pyserial) or on a pty whose slave the autopilot opens (``--serial-link pty``).

Matching a command to its lockstep tick (docs/sitl_protocol.md): the autopilot still answers
each tick with HIL_ACTUATOR_CONTROLS echoing the tick's time, but with ``flags`` bit 1 set
(the commands travel on the thruster bus) and bits 8-15 holding the sequence number of that
tick's command on the bus: the RawCommand transfer id (0..31) or the serial COMMAND sequence
(0..255). The SITL advances only once its ESCs (or board) have taken the command with that
number, or after ``MATCH_TIMEOUT_S`` of wall time without it: then they drive what they hold,
and their 250 ms watchdog, on simulated time, zeroes the thrusters if the bus stays silent.
"""
from __future__ import annotations

import select
import time
from typing import Sequence

from autopilot.protocol.thruster_bus import CanConfig, load_output_config
from config.loader import ConfigError
from sitl.battery import BatteryConfig
from sitl.socketcand_hub import SocketcandHub
from sitl.esc_nodes import EscBus
from sitl.hil_port import HilPort
from sitl.metrics import RecentSamples
from sitl.power import PowerModule
from sitl.thruster_board import (SERIAL_LINK, SERIAL_LINKS, BoardSocket, SimThrusterBoard,
                                 open_pty)

MATCH_TIMEOUT_S = 0.25           # wall time to wait for a tick's command after its echo


class _BusPort:
    """What the CAN and serial stand-ins share: the battery, the wait for a tick's command and
    the electrical feedback from the simulated thrusters."""

    external = True

    def __init__(self, thrusters, battery: BatteryConfig | None = None):
        self.thrusters = thrusters                      # sitl.thrusters.ThrusterArray
        self.power = PowerModule(thrusters, battery)
        self.battery = self.power.battery
        self.unmatched = 0                              # ticks advanced without their command
        self.late_s = RecentSamples()                   # echo -> command, per tick (wall)

    def wait_for(self, seq: int, now_s: float, spin_s: float) -> bool:
        """Service the bus until the command numbered ``seq`` has arrived (True) or the match
        timeout passed (False)."""
        start = time.perf_counter()
        while not self.has(seq):        # usually there already: the bus woke the exchange first
            self.service(now_s)
            if self.has(seq):
                break
            waited = time.perf_counter() - start
            if waited > MATCH_TIMEOUT_S:
                self.unmatched += 1
                return False
            if waited > spin_s:
                select.select(self.fds(), [], [], 0.002)
        self.late_s.append(time.perf_counter() - start)
        return True

    def currents_a(self) -> list[float]:
        return self.power.currents_a()

    # what each bus provides
    def fds(self) -> list:
        """What wakes a wait for the bus's input."""
        raise NotImplementedError

    def service(self, now_s: float) -> None:
        """Take what the bus holds, at ``now_s`` (simulation time)."""
        raise NotImplementedError

    def has(self, seq: int) -> bool:
        """Whether the command numbered ``seq`` is the last one taken."""
        raise NotImplementedError

    def publish(self, now_s: float, rpm: Sequence[float], currents: Sequence[float]) -> None:
        """Send the feedback due at ``now_s``."""
        raise NotImplementedError

    def after_tick(self, now_s: float, dt_s: float) -> None:
        """Draw the tick's current from the battery and send the feedback that is due."""
        currents = self.power.step(dt_s)
        self.publish(now_s, self.thrusters.rpm, currents)


class CanPort(_BusPort):
    """DroneCAN ESC stand-ins behind a socketcand hub on 127.0.0.1 (``port`` 0: a free one)."""

    def __init__(self, thrusters, config: CanConfig, port: int = 0,
                 battery: BatteryConfig | None = None):
        super().__init__(thrusters, battery)
        if len(config.esc_map) != thrusters.count:
            raise ValueError(f"CAN config maps {len(config.esc_map)} ESCs, the frame has "
                             f"{thrusters.count} thrusters")
        self.config = config
        self._direction = [float(d) for d in config.direction]    # typed, for every tick
        self.hub = SocketcandHub("127.0.0.1", port, config.channel)
        self.escs = EscBus(self.hub.attach(), config.esc_map,
                           autopilot_node_id=config.node_id)

    @property
    def address(self) -> str:
        return f"127.0.0.1:{self.hub.port}"

    def fds(self) -> list:
        return self.hub.fds()

    def service(self, now_s: float) -> None:
        self.hub.service(0.0)
        self.escs.service(now_s)

    def has(self, seq: int) -> bool:
        return self.escs.last_command_tid == (seq & 0x1F)

    def commands(self, now_s: float) -> list[float]:
        """Thruster i turns as ESC esc_map[i] drives it, reversed if wired so."""
        return [d * c for d, c in zip(self._direction, self.escs.outputs(now_s))]

    def publish(self, now_s: float, rpm: Sequence[float], currents: Sequence[float]) -> None:
        self.escs.publish_status(now_s, rpm, currents, self.power.voltage_v)
        self.hub.pump()

    def fail(self, thruster: int, kind: str | None) -> None:
        self.escs.fail(self.config.esc_map[thruster], kind)

    def close(self) -> None:
        self.escs.bus.shutdown()
        self.hub.close()


class SerialPort(_BusPort):
    """The thruster board stand-in on a Unix-domain socket (``link`` "local") or a pty ("pty");
    ``address``: what the autopilot opens (the socket's URL, the pty's slave device)."""

    def __init__(self, thrusters, battery: BatteryConfig | None = None,
                 link: str = SERIAL_LINK):
        super().__init__(thrusters, battery)
        if link not in SERIAL_LINKS:
            raise ValueError(f"serial link {link!r}: one of {', '.join(SERIAL_LINKS)}")
        self.socket = BoardSocket() if link == "local" else None
        if self.socket is not None:
            fd, self.address = -1, self.socket.url
        else:
            fd, self.address = open_pty()
        self.board = SimThrusterBoard(fd, thrusters.count)

    def fds(self) -> list:
        return self.socket.fds() if self.socket is not None else [self.board.fd]

    def service(self, now_s: float) -> None:
        if self.socket is not None:
            self.socket.connect(self.board)
        self.board.service(now_s)

    def has(self, seq: int) -> bool:
        return self.board.last_command_seq == (seq & 0xFF)

    def commands(self, now_s: float) -> list[float]:
        return self.board.commands(now_s)

    def publish(self, now_s: float, rpm: Sequence[float], currents: Sequence[float]) -> None:
        self.board.publish_status(now_s, rpm, currents, self.power.voltage_v)

    def fail(self, thruster: int, kind: str | None) -> None:
        self.board.fail(thruster, kind)

    def close(self) -> None:
        if self.socket is not None:
            self.socket.close(self.board)
        else:
            self.board.close()


# The registry by the outputs' type names (autopilot/outputs/__init__.py: OUTPUTS): each opener
# takes the simulated thrusters, the scenario's battery and the command-line options.
def _hil_port(thrusters, battery: BatteryConfig | None, options) -> HilPort:
    return HilPort(thrusters, battery)


def _can_port(thrusters, battery: BatteryConfig | None, options) -> CanPort:
    """The ESC wiring from ``--can-config`` (the file the autopilot reads), on ``--can-port``."""
    config = load_output_config(options.can_config, thrusters.count)
    if not isinstance(config, CanConfig):
        raise ConfigError(f"--can-config {options.can_config}: not a CAN output config")
    return CanPort(thrusters, config, options.can_port, battery)


def _serial_port(thrusters, battery: BatteryConfig | None, options) -> SerialPort:
    return SerialPort(thrusters, battery, options.serial_link)


PORTS = {"hil": _hil_port, "can": _can_port, "serial": _serial_port}
THRUSTER_TYPES = tuple(PORTS)
