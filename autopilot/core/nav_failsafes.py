"""The navigation failsafes (issue 11): sensor health, EKF and crash check, as ArduSub has them
(ArduSub/failsafe.cpp). Pure: each check takes the tick's readings and returns its texts and
the action for the vehicle (autopilot/core/vehicle.py) to take.

- Sensors (autopilot/estimation/sensor_health.py says which are lost or frozen):
  depth: ArduSub ``failsafe_sensors_check``: "Depth sensor error!" CRITICAL once, and MANUAL
  if the mode holds depth (ALT_HOLD, SURFACE or one that needs a position); cleared when the
  sensor is healthy again, the mode staying as it is.
  IMU: ArduSub's loop is timed by the IMU, so a lost IMU is its main-loop failsafe: disarm
  (here a frozen IMU too: the estimate runs on it); back: the vehicle stays disarmed.
  Compass, DVL, USBL: ArduSub reports them through SYS_STATUS health and the EKF; here also a
  WARNING text when one goes and an INFO when it returns (the estimator stops fusing it).
  GPS: health bit only (it stops on every dive).
- EKF: ``failsafe_ekf_check``: the velocity or compass innovation test ratio at or above
  FS_EKF_THRESH for 2 s: "EKF bad" WARNING (at most every 20 s), disarm if FS_EKF_ACTION 2;
  cleared when both are below.
- Crash: ``failsafe_crash_check``: armed, not MANUAL, the attitude error over 30 deg for 2 s
  (here the heading error: roll and pitch are not controlled on this 4-DOF vehicle): "Crash
  detected" WARNING (at most every 20 s), disarm if FS_CRASH_CHECK 2; cleared when it passes.
"""
from __future__ import annotations

import math
from typing import Final

from autopilot.core.vehicle_settings import (FS_CRASH_DISABLED, FS_CRASH_DISARM, FS_EKF_DISABLED,
                                             FS_EKF_DISARM, SEVERITY_CRITICAL, SEVERITY_INFO,
                                             SEVERITY_NOTICE, SEVERITY_WARNING)

TRIGGER_S: Final = 2.0                    # ArduSub: 2 s bad EKF, 2 s over the crash angle
WARN_PERIOD_S: Final = 20.0
CRASH_ANGLE_DEG: Final = 30.0             # CRASH_CHECK_ANGLE_DEVIATION_DEG
DISARM: Final = "disarm"
MANUAL: Final = "manual"

# name: (what the operator reads, severity when it goes, action when it goes)
SENSOR_TEXTS: Final = {"imu": ("IMU", SEVERITY_CRITICAL, DISARM),
                       "depth": ("Depth sensor", SEVERITY_CRITICAL, MANUAL),
                       "compass": ("Compass", SEVERITY_WARNING, None),
                       "dvl_bottom": ("DVL bottom track", SEVERITY_WARNING, None),
                       "dvl_water": ("DVL water track", SEVERITY_WARNING, None),
                       "usbl": ("USBL", SEVERITY_WARNING, None)}


class SensorFailsafes:
    """Texts and actions on each sensor's transitions between ok and lost / frozen."""

    def __init__(self) -> None:
        self.bad: dict[str, str] = {}      # sensor -> "lost" | "frozen", while it is

    def update(self, states: dict[str, str], armed: bool) -> list[tuple[str, int, str | None]]:
        """(text, severity, action) for each sensor that went bad or came back this tick."""
        out = []
        for name, (label, severity, action) in SENSOR_TEXTS.items():
            state = states.get(name, "absent")
            was = self.bad.get(name)
            if state in ("lost", "frozen") and was is None:
                self.bad[name] = state
                out.append(_went(name, label, state, severity, action, armed))
            elif state == "ok" and was is not None:
                del self.bad[name]
                out.append(_back(name, label))
        return out


def _went(name, label, state, severity, action, armed) -> tuple[str, int, str | None]:
    if name == "depth":
        return ("Depth sensor error!", severity, action)      # ArduSub's text
    if name == "dvl_bottom" and state == "lost":
        return ("DVL bottom lock lost", severity, action)
    what = "data lost" if state == "lost" else "frozen"
    if action == DISARM and armed:
        return (f"{label} {what}: disarmed", severity, action)
    return (f"{label} {what}", severity, action)


def _back(name, label) -> tuple[str, int, None]:
    if name == "imu":
        return ("IMU data back: disarmed until armed", SEVERITY_NOTICE, None)
    return (f"{label} back", SEVERITY_INFO, None)


class _Persistent:
    """A condition that must hold ``TRIGGER_S`` before it counts, warned about at most every
    ``WARN_PERIOD_S``, acted on once per episode (ArduSub's pattern for the EKF and crash
    checks)."""

    def __init__(self, text: str):
        self.text = text
        self.active = False
        self._good_s: float | None = None
        self._warned_s: float | None = None

    def update(self, now_s: float, bad: bool) -> tuple[list[str], bool]:
        """(texts to send, act now)."""
        if not bad or self._good_s is None:
            self._good_s = now_s
            self.active = False
            return [], False
        if now_s - self._good_s < TRIGGER_S:
            return [], False
        texts = []
        w = self._warned_s
        if w is None or now_s < w or now_s - w >= WARN_PERIOD_S:
            self._warned_s = now_s
            texts.append(self.text)
        act = not self.active
        self.active = True
        return texts, act


class EkfCheck(_Persistent):
    def __init__(self) -> None:
        super().__init__("EKF bad")

    def check(self, now_s: float, estimate, action: int, thresh: float) -> tuple[list, bool]:
        """(texts, disarm now)."""
        if action == FS_EKF_DISABLED or estimate is None:
            return self.update(now_s, False)
        bad = not (estimate.velocity_ratio < thresh and estimate.compass_ratio < thresh)
        texts, act = self.update(now_s, bad)
        return texts, act and action == FS_EKF_DISARM


class CrashCheck(_Persistent):
    def __init__(self) -> None:
        super().__init__("Crash detected")

    def check(self, now_s: float, heading_error_rad: float | None, armed: bool, manual: bool,
              action: int) -> tuple[list, bool]:
        """(texts, disarm now)."""
        if action == FS_CRASH_DISABLED or not armed or manual or heading_error_rad is None:
            return self.update(now_s, False)
        bad = abs(math.degrees(heading_error_rad)) > CRASH_ANGLE_DEG
        texts, act = self.update(now_s, bad)
        return texts, act and action == FS_CRASH_DISARM
