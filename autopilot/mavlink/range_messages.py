"""The DVL's range to the bottom as ArduSub shows a downward rangefinder (a Water Linked or
Nortek DVL driver feeds ArduSub one): DISTANCE_SENSOR as received (id 0, orientation
PITCH_270) and ardupilotmega's RANGEFINDER (distance, voltage 0), both only while the range is
healthy (ArduSub's ``rangefinder.has_data_orient(ROTATION_PITCH_270)`` in GCS_Common.cpp
``send_distance_sensor`` / ``send_rangefinder``), and SYS_STATUS LASER_POSITION. Not
WATER_DEPTH: that is Rover's (its sonar's depth under a boat); DISTANCE_SENSOR + RANGEFINDER
is ArduSub's answer for the altitude over the bottom, so what every Sub ground station reads.
"""
from __future__ import annotations

from autopilot.protocol.mavlink_dialect import MAVLink_rangefinder_message
from autopilot.protocol.sitl_link import distance_sensor_fields


# Builders of telemetry_messages.MessageBuilder (called as its methods, with a Snapshot).

def distance_sensor(builder, snap):
    r = snap.rangefinder
    if r is None:
        return None
    return builder.mav.distance_sensor_encode(builder._boot_ms(snap), *distance_sensor_fields(r))


def rangefinder(builder, snap):
    r = snap.rangefinder
    return None if r is None else MAVLink_rangefinder_message(r.distance_m, 0.0)  # no voltage
