"""The protocol layer's registries and helpers: one set of type names across the config
classes, the autopilot's outputs and the SITL's ports; the lockstep echo flags both ways."""
import argparse

from autopilot.outputs import OUTPUTS
from autopilot.protocol.sitl_link import FLAG_EXTERNAL, FLAG_LOCKSTEP, echo_flags, echo_sequence
from autopilot.protocol.thruster_bus import (CONFIGS, OUTPUT_TYPES, CanConfig, HilConfig,
                                             SerialConfig, with_overrides)
from sitl.thruster_ports import PORTS, THRUSTER_TYPES


def test_one_set_of_type_names():
    assert OUTPUT_TYPES == THRUSTER_TYPES == tuple(OUTPUTS) == tuple(PORTS) == \
        ("hil", "can", "serial")
    assert all(CONFIGS[name].type == name for name in OUTPUT_TYPES)


def test_overrides_come_from_the_config_class():
    args = argparse.Namespace(can_port=4242, serial_device="/dev/pts/9")
    assert with_overrides(CanConfig(), args).port == 4242
    assert with_overrides(SerialConfig(), args).device == "/dev/pts/9"
    assert with_overrides(HilConfig(), args) == HilConfig()
    unset = argparse.Namespace(can_port=None, serial_device=None)
    assert with_overrides(CanConfig(port=7), unset).port == 7
    assert (CanConfig.esc_bus, SerialConfig.esc_bus) == ("can", "serial")
    assert not HilConfig.on_vehicle and CanConfig.on_vehicle and SerialConfig.on_vehicle


def test_echo_flags_round_trip():
    assert echo_flags() == FLAG_LOCKSTEP and echo_sequence(echo_flags()) is None
    for seq in (0, 17, 31, 255, 256 + 3):
        flags = echo_flags(seq)
        assert flags & (FLAG_LOCKSTEP | FLAG_EXTERNAL) == FLAG_LOCKSTEP | FLAG_EXTERNAL
        assert echo_sequence(flags) == seq & 0xFF
