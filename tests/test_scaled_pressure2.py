"""SCALED_PRESSURE2, the external pressure sensor (the depth sensor): HIL_SENSOR's absolute
pressure and temperature reach the DepthSample, and the telemetry encodes them on the
RAW_SENSORS stream (autopilot/mavlink/telemetry.py)."""
from __future__ import annotations

import pytest

from gcs_rig import Rig

def test_hil_sensor_carries_the_depth_sensors_pressure_and_temperature():
    from autopilot.messages import ImuSample
    from autopilot.protocol.mavlink_dialect import mavlink
    from autopilot.protocol.sitl_link import SensorDecoder, SensorEncoder
    mav = mavlink.MAVLink(None, 1, 1)
    data = SensorEncoder(mav, 36.07, 120.38).hil_sensor(
        ImuSample(1.0, (0.0,) * 3, (0.0, 0.0, -9.81), None), 116410.0, 1.5, 15.0)
    msgs = mavlink.MAVLink(None, 2, 1).parse_buffer(data)
    depth = [s for s in SensorDecoder(36.07, 120.38).decode(msgs[0])
             if type(s).__name__ == "DepthSample"][0]
    assert depth.abs_pressure_pa == pytest.approx(116410.0, abs=1.0)
    assert depth.temperature_c == pytest.approx(15.0)


def test_scaled_pressure2_from_the_depth_sensor():
    from autopilot.mavlink.telemetry import SCALED_PRESSURE2, STREAMS, Snapshot, Telemetry
    from autopilot.messages import DepthSample
    from autopilot.protocol.mavlink_dialect import mavlink
    tel = Telemetry(mavlink.MAVLink(None, 1, 1))
    rig = Rig()
    assert STREAMS[SCALED_PRESSURE2] == (2.0, mavlink.MAV_DATA_STREAM_RAW_SENSORS)
    snap = Snapshot(1.0, None, rig.core.vehicle)
    assert tel.build(SCALED_PRESSURE2, snap) is None            # no reading yet: not sent
    snap = Snapshot(1.0, None, rig.core.vehicle,
                    depth_sensor=DepthSample(1.0, 1.5, 116410.0, 15.25))
    m = tel.build(SCALED_PRESSURE2, snap)
    assert (m.press_abs, m.press_diff, m.temperature) == (pytest.approx(1164.1), 0.0, 1525)
