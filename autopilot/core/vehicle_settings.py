"""The vehicle's failsafe settings (ArduSub's FS_* / BATT_* / FENCE_* parameters) and the
MAVLink numbers the vehicle state machine reports in, written out to keep the core free of
pymavlink (tests/test_architecture.py). Values and defaults: ArduSub/defines.h and
ArduSub/Parameters.cpp."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

from autopilot.core.battery import BatterySettings

# FS_LEAK_ENABLE values (ArduSub/defines.h)
FS_LEAK_DISABLED = 0
FS_LEAK_WARN_ONLY = 1
FS_LEAK_SURFACE = 2
LEAK_WARN_PERIOD_S = 20.0         # ArduSub repeats "Leak Detected" every 20 s

# FS_PILOT_INPUT values (ArduSub/defines.h)
FS_PILOT_INPUT_DISABLED = 0
FS_PILOT_INPUT_WARN_ONLY = 1
FS_PILOT_INPUT_DISARM = 2

# FS_EKF_ACTION and FS_CRASH_CHECK values (ArduSub/defines.h): 0 disabled, 1 warn only, 2 disarm
FS_EKF_DISABLED = FS_CRASH_DISABLED = 0
FS_EKF_WARN_ONLY = FS_CRASH_WARN_ONLY = 1
FS_EKF_DISARM = FS_CRASH_DISARM = 2

# FS_GCS_ENABLE values (ArduSub/defines.h)
FS_GCS_DISABLED = 0
FS_GCS_WARN_ONLY = 1
FS_GCS_DISARM = 2
FS_GCS_HOLD = 3
FS_GCS_SURFACE = 4

# MAV_MODE_FLAG / MAV_STATE / MAV_SEVERITY values (common.xml), here to keep this module free of
# pymavlink.
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1
MAV_MODE_FLAG_GUIDED_ENABLED = 8
MAV_MODE_FLAG_STABILIZE_ENABLED = 16
MAV_MODE_FLAG_MANUAL_INPUT_ENABLED = 64
MAV_MODE_FLAG_SAFETY_ARMED = 128
MAV_STATE_STANDBY = 3
MAV_STATE_ACTIVE = 4
MAV_STATE_CRITICAL = 5
SEVERITY_CRITICAL = 2
SEVERITY_WARNING = 4
SEVERITY_NOTICE = 5
SEVERITY_INFO = 6

GCS_WARN_PERIOD_S = 30.0          # ArduSub repeats "heartbeat lost" every 30 s


@dataclass(frozen=True)
class VehicleSettings:
    fs_gcs_enable: int = FS_GCS_DISARM        # FS_GCS_ENABLE (ArduSub default: disarm)
    fs_gcs_timeout_s: float = 5.0             # FS_GCS_TIMEOUT (ArduSub FS_GCS_TIMEOUT_S)
    depth_max_m: float = 0.0                  # 0: no depth limit; else SURFACE beyond it
    battery: BatterySettings = BatterySettings()   # BATT_* (autopilot/core/battery.py)
    fs_leak_enable: int = FS_LEAK_WARN_ONLY   # FS_LEAK_ENABLE (ArduSub default: warn only)
    fs_temp_enable: int = 0                   # FS_TEMP_ENABLE (0 disabled, 1 warn only)
    fs_pilot_input: int = FS_PILOT_INPUT_DISARM      # FS_PILOT_INPUT (ArduSub default)
    fs_pilot_timeout_s: float = 3.0           # FS_PILOT_TIMEOUT (ArduSub default)
    fs_temp_max_c: float = 62.0               # FS_TEMP_MAX
    fs_press_enable: int = 0                  # FS_PRESS_ENABLE (0 disabled, 1 warn only)
    fs_press_max_pa: float = 105000.0         # FS_PRESS_MAX
    fs_ekf_action: int = FS_EKF_DISABLED      # FS_EKF_ACTION (ArduSub default: disabled)
    fs_ekf_thresh: float = 0.8                # FS_EKF_THRESH (innovation test ratio)
    fs_crash_check: int = FS_CRASH_DISABLED   # FS_CRASH_CHECK (ArduSub default: disabled)

    @classmethod
    def from_params(cls, get: Callable[[str], object]) -> "VehicleSettings":
        """From a parameter getter (``get(name)`` -> value, None or KeyError when absent):
        FS_GCS_ENABLE, FS_GCS_TIMEOUT, and the depth limit FENCE_ALT_MIN (ArduSub's sign:
        metres, negative below the surface; config/autopilot.yaml enforces it always, so it
        applies unless a FENCE_ENABLE parameter exists and is not 1)."""
        def value(name, default):
            try:
                v = get(name)
            except (KeyError, LookupError):
                return default
            if v is None:
                return default
            v = float(v)
            return v if math.isfinite(v) else default

        d = cls()
        depth_max = 0.0
        if value("FENCE_ENABLE", 1.0) == 1.0:
            depth_max = max(0.0, -value("FENCE_ALT_MIN", 0.0))
        return cls(fs_gcs_enable=int(value("FS_GCS_ENABLE", d.fs_gcs_enable)),
                   fs_gcs_timeout_s=value("FS_GCS_TIMEOUT", d.fs_gcs_timeout_s),
                   depth_max_m=depth_max, battery=BatterySettings.from_params(value),
                   fs_leak_enable=int(value("FS_LEAK_ENABLE", d.fs_leak_enable)),
                   fs_temp_enable=int(value("FS_TEMP_ENABLE", d.fs_temp_enable)),
                   fs_pilot_input=int(value("FS_PILOT_INPUT", d.fs_pilot_input)),
                   fs_pilot_timeout_s=value("FS_PILOT_TIMEOUT", d.fs_pilot_timeout_s),
                   fs_temp_max_c=value("FS_TEMP_MAX", d.fs_temp_max_c),
                   fs_press_enable=int(value("FS_PRESS_ENABLE", d.fs_press_enable)),
                   fs_press_max_pa=value("FS_PRESS_MAX", d.fs_press_max_pa),
                   fs_ekf_action=int(value("FS_EKF_ACTION", d.fs_ekf_action)),
                   fs_ekf_thresh=value("FS_EKF_THRESH", d.fs_ekf_thresh),
                   fs_crash_check=int(value("FS_CRASH_CHECK", d.fs_crash_check)))
