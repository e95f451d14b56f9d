"""Which thruster output the autopilot drives, from ``config/outputs/<name>.yaml`` (or the
``output`` section of a vehicle config): ``type: hil | can | serial`` and that driver's keys.
The SITL reads the same files to wire its stand-ins (the CAN ESC map).

Each configuration class says what differs by type, so that no caller picks by hand: ``type``
(its name in ``CONFIGS`` and in the outputs and SITL ports registries), ``esc_bus`` (ESC_INFO's
connection type), ``on_vehicle`` (drives real thrusters) and ``overrides`` (command-line option
-> field, applied by ``with_overrides``).
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import ClassVar, Union

from autopilot.protocol.dronecan_codec import RAW_COMMAND_MAX_ESCS
from config.loader import Section, open_config


@dataclass(frozen=True)
class HilConfig:
    """Thrusters in the SITL through HIL_ACTUATOR_CONTROLS: no keys (and no ESC feedback, so
    the status timeout never applies)."""

    type: ClassVar[str] = "hil"
    esc_bus: ClassVar[str] = "can"          # never used: no ESC feedback, no ESC_INFO
    on_vehicle: ClassVar[bool] = False
    overrides: ClassVar[tuple] = ()

    status_timeout_s: float = 0.5

    @classmethod
    def from_section(cls, section: Section, n_thrusters: int | None = None) -> "HilConfig":
        return cls()


# python-can backends a vehicle or a bench uses (udp_multicast is left out on purpose: it
# sends to a multicast group, off this machine's loopback).
_INTERFACES = ("socketcan", "virtual", "slcan", "pcan", "kvaser", "vector", "gs_usb", "serial",
               "socketcand")


@dataclass(frozen=True)
class CanConfig:
    """DroneCAN ESCs on a python-can bus (autopilot/outputs/can.py opens it)."""

    type: ClassVar[str] = "can"
    esc_bus: ClassVar[str] = "can"
    on_vehicle: ClassVar[bool] = True
    # the launcher's hub: its socketcand port, and its Unix-domain name beside it
    overrides: ClassVar[tuple] = (("can_port", "port"), ("can_local", "local"))

    interface: str = "socketcan"
    channel: str = "can0"
    bitrate: int = 1_000_000
    node_id: int = 10
    esc_map: tuple[int, ...] = ()
    direction: tuple[int, ...] = ()
    scale: tuple[float, ...] = ()
    host: str = "127.0.0.1"          # socketcand only
    port: int = 29536                # socketcand only
    status_timeout_s: float = 0.5
    max_new_errors: int = 1
    require_status: bool = True      # False: ESCs without telemetry (or none, on a bench bus)
    local: bool = False              # socketcand only: the SITL hub's Unix-domain name for port

    @classmethod
    def from_section(cls, section: Section, n_thrusters: int | None = None) -> "CanConfig":
        """Keys: interface, channel, bitrate, node_id, esc_map (required unless ``n_thrusters``
        is given: then 0..n-1), direction (+1/-1 each, default all +1), scale (> 0 each or one
        number for all, default 1); host, port and local (socketcand; local: the SITL hub's
        Unix-domain name for the port, a hub on this machine), status_timeout_s,
        max_new_errors, require_status (false: the ESCs' Status is not used, so no thruster is
        ever taken out and no ESC telemetry is sent: ESCs without telemetry, a bench bus)."""
        interface = section.string("interface", "socketcan", choices=_INTERFACES)
        channel = section.raw("channel", "can0")
        if isinstance(channel, bool) or not isinstance(channel, (str, int)):
            raise section.fail("channel", f"must be a string or an integer, got {channel!r}")
        bitrate = section.integer("bitrate", 1_000_000, minimum=10_000)
        if bitrate > 1_000_000:
            raise section.fail("bitrate", f"must be <= 1000000 (classic CAN), got {bitrate}")
        node_id = section.integer("node_id", 10, minimum=1)
        if node_id > 127:
            raise section.fail("node_id", f"must be <= 127, got {node_id}")

        default_map = list(range(n_thrusters)) if n_thrusters is not None else ...
        esc_map = section.raw("esc_map", default_map)
        if not isinstance(esc_map, (list, tuple)) or not esc_map:
            raise section.fail("esc_map", f"must be a non-empty list of ESC indices, got {esc_map!r}")
        for i, e in enumerate(esc_map):
            if isinstance(e, bool) or not isinstance(e, int) or not 0 <= e < RAW_COMMAND_MAX_ESCS:
                raise section.fail(f"esc_map[{i}]", f"must be an integer 0..19, got {e!r}")
        if len(set(esc_map)) != len(esc_map):
            raise section.fail("esc_map", f"must not repeat an ESC index, got {esc_map!r}")
        n = len(esc_map)
        if n_thrusters is not None and n != n_thrusters:
            raise section.fail("esc_map", f"must have one entry per thruster ({n_thrusters}), got {n}")

        direction = section.vector("direction", n, [1] * n)
        for i, d in enumerate(direction):
            if d not in (1.0, -1.0):
                raise section.fail(f"direction[{i}]", f"must be 1 or -1, got {d!r}")
        scale = section.vector("scale", n, [1.0] * n, positive=True)
        host = section.string("host", "127.0.0.1")
        port = section.integer("port", 29536, minimum=0)
        if port > 65535:
            raise section.fail("port", f"must be <= 65535, got {port}")
        return cls(interface, str(channel), bitrate, node_id, tuple(esc_map),
                   tuple(int(d) for d in direction), tuple(scale), host, port,
                   section.number("status_timeout_s", 0.5, positive=True),
                   section.integer("max_new_errors", 1, minimum=1),
                   section.boolean("require_status", True), section.boolean("local", False))


@dataclass(frozen=True)
class SerialConfig:
    """The thruster board on a UART (docs/serial_protocol.md)."""

    type: ClassVar[str] = "serial"
    esc_bus: ClassVar[str] = "serial"
    on_vehicle: ClassVar[bool] = True
    overrides: ClassVar[tuple] = (("serial_device", "device"),)   # the SITL's pty

    device: str = "/dev/ttyAMA1"
    baudrate: int = 460800
    status_timeout_s: float = 0.5

    @classmethod
    def from_section(cls, section: Section, n_thrusters: int | None = None) -> "SerialConfig":
        device = section.string("device")
        if not device:
            raise section.fail("device", "must name a serial device or a pyserial URL")
        baudrate = section.integer("baudrate", 460800, minimum=9600)
        return cls(device, baudrate, section.number("status_timeout_s", 0.5, positive=True))


OutputConfig = Union[HilConfig, CanConfig, SerialConfig]
CONFIGS: dict[str, type] = {c.type: c for c in (HilConfig, CanConfig, SerialConfig)}
OUTPUT_TYPES = tuple(CONFIGS)


def output_from_section(section: Section, n_thrusters: int) -> OutputConfig:
    kind = section.string("type", choices=OUTPUT_TYPES)
    return CONFIGS[kind].from_section(section, n_thrusters)


def load_output_config(name: str, n_thrusters: int) -> OutputConfig:
    """``config/outputs/<name>.yaml`` (or a YAML path), validated for ``n_thrusters``."""
    return output_from_section(open_config("outputs", name), n_thrusters)


def with_overrides(config: OutputConfig, options) -> OutputConfig:
    """``config`` with those of its type's ``overrides`` that ``options`` (argparse) sets."""
    changes = {name: getattr(options, option) for option, name in config.overrides
               if getattr(options, option, None) is not None}
    return dataclasses.replace(config, **changes) if changes else config
