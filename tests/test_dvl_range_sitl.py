"""The DVL's range to the bottom in a full ``rov-sitl`` run (config/scenarios/seabed_altitude.yaml:
the helix over a seabed at 20 m, DVL max altitude 50 m), seen by a pymavlink ground station as
ArduSub's downward rangefinder: DISTANCE_SENSOR (orientation PITCH_270) within 0.3 m of seabed
less the depth the vehicle reports, RANGEFINDER beside it, SYS_STATUS LASER_POSITION present,
enabled and healthy."""
from __future__ import annotations

import numpy as np

from sub_gcs import C, SubGcs

SEABED_M = 20.0
LASER = C.MAV_SYS_STATUS_SENSOR_LASER_POSITION


class _RangeGcs(SubGcs):
    def __init__(self):
        super().__init__(4, 60, extra=("--scenario", "seabed_altitude"))
        self.distances: list = []
        self.rangefinders: list = []

    def _take(self, m) -> None:
        super()._take(m)
        if m.get_type() == "DISTANCE_SENSOR":
            self.distances.append(m)
        elif m.get_type() == "RANGEFINDER":
            self.rangefinders.append(m)


def test_distance_sensor_is_the_altitude_over_the_seabed():
    gcs = _RangeGcs()
    try:
        gcs.until("HEARTBEAT", lambda: gcs.samples, 60.0)
        gcs.run_for(15.0)
        status = gcs._last["SYS_STATUS"]
    finally:
        gcs.close()
    late = [m for m in gcs.distances if m.time_boot_ms > 3000]
    assert len(late) >= 8, len(gcs.distances)
    assert gcs.rangefinders
    t = np.array([s.t for s in gcs.samples])
    depth = np.array([s.depth for s in gcs.samples])
    errors = []
    for m in late:
        assert (m.orientation, m.id) == (C.MAV_SENSOR_ROTATION_PITCH_270, 0)
        expected = SEABED_M - np.interp(m.time_boot_ms / 1000.0, t, depth)
        errors.append(m.current_distance / 100.0 - expected)
    assert max(abs(e) for e in errors) < 0.3, errors
    assert abs(gcs.rangefinders[-1].distance - late[-1].current_distance / 100.0) < 0.3
    for field in ("present", "enabled", "health"):
        assert getattr(status, f"onboard_control_sensors_{field}") & LASER, field
    print(f"\nDISTANCE_SENSOR x{len(late)}: altitude {late[-1].current_distance / 100:.2f} m, "
          f"error max {max(abs(e) for e in errors):.3f} m")
