"""Which thruster output the autopilot drives, from ``config/outputs/<name>.yaml`` (or the
``output`` section of a vehicle config): ``type: hil | can | serial`` and that driver's keys.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Union

from autopilot.outputs.can import CanConfig
from config.loader import Section, open_config

OUTPUT_TYPES = ("hil", "can", "serial")


@dataclass(frozen=True)
class HilConfig:
    """Thrusters in the SITL through HIL_ACTUATOR_CONTROLS: no keys (and no ESC feedback, so
    the status timeout never applies)."""

    status_timeout_s: float = 0.5


@dataclass(frozen=True)
class SerialConfig:
    device: str = "/dev/ttyAMA1"
    baudrate: int = 460800
    status_timeout_s: float = 0.5

    @classmethod
    def from_section(cls, section: Section) -> "SerialConfig":
        device = section.string("device")
        if not device:
            raise section.fail("device", "must name a serial device or a pyserial URL")
        baudrate = section.integer("baudrate", 460800, minimum=9600)
        return cls(device, baudrate, section.number("status_timeout_s", 0.5, positive=True))


OutputConfig = Union[HilConfig, CanConfig, SerialConfig]


def output_from_section(section: Section, n_thrusters: int) -> OutputConfig:
    kind = section.string("type", choices=OUTPUT_TYPES)
    if kind == "hil":
        return HilConfig()
    if kind == "can":
        return CanConfig.from_section(section, n_thrusters)
    return SerialConfig.from_section(section)


def load_output_config(name: str, n_thrusters: int) -> OutputConfig:
    """``config/outputs/<name>.yaml`` (or a YAML path), validated for ``n_thrusters``."""
    return output_from_section(open_config("outputs", name), n_thrusters)
