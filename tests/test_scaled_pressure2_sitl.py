"""SCALED_PRESSURE2 in a full ``rov-sitl`` run: the external pressure sensor (the depth sensor,
ArduSub's second barometer) on the RAW_SENSORS stream at 2 Hz of vehicle time, its absolute
pressure matching the depth, the water temperature (config/sensors/realistic.yaml 15 C). The
vehicle dives by SET_POSITION_TARGET_GLOBAL_INT in ALT_HOLD (ArduSub: only the depth target
moves), and holds that depth within 0.3 m for 5 s. No SCALED_PRESSURE3: no third sensor."""
from __future__ import annotations

import numpy as np

from autopilot.hydrostatics import pressure_from_depth
from sub_gcs import ALT_HOLD, C, SubGcs

Z_ONLY = 0xDFB                 # ignore x, y, velocity, acceleration, yaw, yaw rate


def test_scaled_pressure2_is_the_depth_sensor():
    gcs = SubGcs(4)
    try:
        gcs.connect_and_arm(ALT_HOLD)
        gcs.conn.mav.set_position_target_global_int_send(
            0, 1, 1, C.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, Z_ONLY, 0, 0, -1.5, 0, 0, 0, 0, 0, 0,
            0, 0)
        gcs.run_for(10.0)
        first = len(gcs.pressure2)
        held = gcs.run_for(5.0)
        msgs = gcs.pressure2[first:]
    finally:
        gcs.close()
    dep = max(abs(s.depth - 1.5) for s in held)
    assert dep < 0.3, dep
    span = (msgs[-1].time_boot_ms - msgs[0].time_boot_ms) / 1000.0
    rate = (len(msgs) - 1) / span
    assert abs(rate - 2.0) < 0.5, rate
    depth = np.mean([s.depth for s in held])
    p_hpa = np.mean([m.press_abs for m in msgs])
    assert abs(p_hpa - pressure_from_depth(depth) / 100.0) < 3.0, (p_hpa, depth)   # 3 cm
    assert all(m.temperature == 1500 for m in msgs)
    assert "SCALED_PRESSURE3" not in gcs._last
    print(f"\nSCALED_PRESSURE2 {rate:.2f} Hz, {p_hpa:.1f} hPa at {depth:.2f} m, 15.00 C; "
          f"depth error {dep:.3f} m")
