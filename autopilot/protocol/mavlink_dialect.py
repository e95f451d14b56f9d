"""MAVLink 2 and the common dialect, for the whole project: the one place that sets
``MAVLINK20`` (pymavlink reads it when a dialect or ``mavutil`` is first imported, so this module
is imported before either), and the ESC messages the bundled dialect lacks, and RANGEFINDER.

ESC_STATUS (291) and ESC_INFO (290) are common.xml's ESC messages. The pymavlink common dialect
in use (2.4.50: its bundled common.xml leaves both messages out) has neither, so their classes
are defined below from mavlink's common.xml (wire order, CRC_EXTRA 251 and 10) and registered
with the dialect so that its parser decodes them. RANGEFINDER (173) is ardupilotmega.xml's
(CRC_EXTRA 83): ArduSub streams it beside DISTANCE_SENSOR for its downward rangefinder, and
ground stations written for ArduPilot (MAVProxy, QGroundControl's APM plugin) read it.
"""
from __future__ import annotations

import os
import struct

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

# ESC_INFO / ESC_STATUS (common.xml; not in this pymavlink: see the module docstring)
ESC_INFO = 290
ESC_STATUS = 291
ESC_CONNECTION_TYPE_SERIAL = 1
ESC_CONNECTION_TYPE_CAN = 4
ESC_FAILURE_NONE = 0
ESC_FAILURE_GENERIC = 64
ESCS_PER_MESSAGE = 4
MAX_ESCS = 64                   # ESC_INFO.index: 0..60 in steps of 4
INT16_MAX = 32767               # ESC_INFO.temperature: not supplied
RANGEFINDER = 173               # ardupilotmega.xml


class _CommonXmlMessage(mavlink.MAVLink_message):
    """What mavgen's class for a message does: the constructor takes the fields in
    ``fieldnames`` order, ``pack`` writes them in wire order (``ordered_fieldnames``, arrays
    flattened) through ``unpacker``."""

    def __init__(self, *values):
        super().__init__(self.id, self.msgname)
        self._fieldnames = self.fieldnames
        self._instance_field = self.instance_field
        self._instance_offset = self.instance_offset
        if len(values) != len(self.fieldnames):
            raise TypeError(f"{self.msgname} takes {len(self.fieldnames)} fields")
        for name, value in zip(self.fieldnames, values):
            setattr(self, name, value)

    def pack(self, mav, force_mavlink1: bool = False) -> bytes:
        wire: list = []
        for name, length in zip(self.ordered_fieldnames, self.array_lengths):
            value = getattr(self, name)
            if length:
                wire.extend(value)
            else:
                wire.append(value)
        return self._pack(mav, self.crc_extra, self.unpacker.pack(*wire),
                          force_mavlink1=force_mavlink1)


class MAVLink_esc_info_message(_CommonXmlMessage):
    """ESC_INFO (290), the class mavgen makes from common.xml: slow-changing data of 4 ESCs."""

    id = ESC_INFO
    msgname = "ESC_INFO"
    fieldnames = ["index", "time_usec", "counter", "count", "connection_type", "info",
                  "failure_flags", "error_count", "temperature"]
    ordered_fieldnames = ["time_usec", "error_count", "counter", "failure_flags", "temperature",
                          "index", "count", "connection_type", "info"]
    fieldtypes = ["uint8_t", "uint64_t", "uint16_t", "uint8_t", "uint8_t", "uint8_t", "uint16_t",
                  "uint32_t", "int16_t"]
    fielddisplays_by_name = {"info": "bitmask", "failure_flags": "bitmask"}
    fieldenums_by_name = {"connection_type": "ESC_CONNECTION_TYPE",
                          "failure_flags": "ESC_FAILURE_FLAGS"}
    fieldunits_by_name = {"time_usec": "us", "temperature": "cdegC"}
    native_format = bytearray(b"<QIHHhBBBB")
    orders = [5, 0, 2, 6, 7, 8, 3, 1, 4]
    lengths = [1, 4, 1, 4, 4, 1, 1, 1, 1]
    array_lengths = [0, 4, 0, 4, 4, 0, 0, 0, 0]
    crc_extra = 251
    unpacker = struct.Struct("<Q4IH4H4hBBBB")
    instance_field = "index"
    instance_offset = 42


class MAVLink_esc_status_message(_CommonXmlMessage):
    """ESC_STATUS (291), the class mavgen makes from common.xml: rpm, V, A of 4 ESCs."""

    id = ESC_STATUS
    msgname = "ESC_STATUS"
    fieldnames = ["index", "time_usec", "rpm", "voltage", "current"]
    ordered_fieldnames = ["time_usec", "rpm", "voltage", "current", "index"]
    fieldtypes = ["uint8_t", "uint64_t", "int32_t", "float", "float"]
    fielddisplays_by_name: dict[str, str] = {}
    fieldenums_by_name: dict[str, str] = {}
    fieldunits_by_name = {"time_usec": "us", "rpm": "rpm", "voltage": "V", "current": "A"}
    native_format = bytearray(b"<QiffB")
    orders = [4, 0, 1, 2, 3]
    lengths = [1, 4, 4, 4, 1]
    array_lengths = [0, 4, 4, 4, 0]
    crc_extra = 10
    unpacker = struct.Struct("<Q4i4f4fB")
    instance_field = "index"
    instance_offset = 56


class MAVLink_rangefinder_message(_CommonXmlMessage):
    """RANGEFINDER (173), the class mavgen makes from ardupilotmega.xml: the downward range."""

    id = RANGEFINDER
    msgname = "RANGEFINDER"
    fieldnames = ["distance", "voltage"]
    ordered_fieldnames = ["distance", "voltage"]
    fieldtypes = ["float", "float"]
    fielddisplays_by_name: dict[str, str] = {}
    fieldenums_by_name: dict[str, str] = {}
    fieldunits_by_name = {"distance": "m", "voltage": "V"}
    native_format = bytearray(b"<ff")
    orders = [0, 1]
    lengths = [1, 1]
    array_lengths = [0, 0]
    crc_extra = 83
    unpacker = struct.Struct("<ff")
    instance_field = None
    instance_offset = -1


# the dialect's parser decodes by this table; a pymavlink that has the messages keeps its own
mavlink.mavlink_map.setdefault(ESC_INFO, MAVLink_esc_info_message)
mavlink.mavlink_map.setdefault(ESC_STATUS, MAVLink_esc_status_message)
mavlink.mavlink_map.setdefault(RANGEFINDER, MAVLink_rangefinder_message)
