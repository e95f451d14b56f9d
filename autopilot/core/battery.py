"""The battery failsafe (AP_BattMonitor as ArduSub uses it), on the power module's samples.

- low: the voltage below BATT_LOW_VOLT for BATT_LOW_TIMER s, or the remaining charge
  (BATT_CAPACITY - consumed) below BATT_LOW_MAH; critical: below BATT_CRT_VOLT for the same
  time, or the remaining below BATT_CRT_MAH. A threshold of 0 is disabled (ArduPilot).
- checked only while armed (AP_BattMonitor::check_failsafes runs when soft-armed); the level
  only rises and is latched until restart (ArduPilot clears it only on a battery reset).
- each rise: STATUSTEXT CRITICAL "Battery 1 is low 10.40V used 1234 mAh" (AP_BattMonitor's
  text), then the action of BATT_FS_LOW_ACT / BATT_FS_CRT_ACT with ArduSub's values
  (ArduSub/failsafe.cpp handle_battery_failsafe): 0 none, 1 warn, 2 disarm, 3 surface.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from autopilot.messages import PowerSample

FS_BATT_NONE, FS_BATT_WARN, FS_BATT_DISARM, FS_BATT_SURFACE = 0, 1, 2, 3
LEVELS = ("none", "low", "critical")


@dataclass(frozen=True)
class BatterySettings:
    capacity_mah: float = 18000.0     # BATT_CAPACITY (this vehicle's 18 Ah pack)
    low_volt: float = 10.5            # BATT_LOW_VOLT (ArduPilot's default)
    crt_volt: float = 0.0             # BATT_CRT_VOLT
    low_mah: float = 0.0              # BATT_LOW_MAH
    crt_mah: float = 0.0              # BATT_CRT_MAH
    low_timer_s: float = 10.0         # BATT_LOW_TIMER
    low_action: int = FS_BATT_NONE    # BATT_FS_LOW_ACT
    crt_action: int = FS_BATT_NONE    # BATT_FS_CRT_ACT

    @classmethod
    def from_params(cls, value) -> "BatterySettings":
        """``value(name, default)`` -> float (vehicle.VehicleSettings' reader)."""
        d = cls()
        return cls(value("BATT_CAPACITY", d.capacity_mah), value("BATT_LOW_VOLT", d.low_volt),
                   value("BATT_CRT_VOLT", d.crt_volt), value("BATT_LOW_MAH", d.low_mah),
                   value("BATT_CRT_MAH", d.crt_mah), value("BATT_LOW_TIMER", d.low_timer_s),
                   int(value("BATT_FS_LOW_ACT", d.low_action)),
                   int(value("BATT_FS_CRT_ACT", d.crt_action)))


class BatteryMonitor:
    """``update(now_s, sample, armed, settings)`` -> the new level (1 low, 2 critical) when it
    rises, else None. ``level`` is latched."""

    def __init__(self) -> None:
        self.level = 0
        self._below_since: list[float | None] = [None, None, None]   # by level

    def update(self, now_s: float, sample: PowerSample | None, armed: bool,
               s: BatterySettings) -> int | None:
        if sample is None or not armed:
            self._below_since = [None, None, None]
            return None
        level = max(self._level(2, now_s, sample, s.crt_volt, s.crt_mah, s),
                    self._level(1, now_s, sample, s.low_volt, s.low_mah, s))
        if level <= self.level:
            return None
        self.level = level
        return level

    def _level(self, level: int, now_s: float, sample: PowerSample, volt: float, mah: float,
               s: BatterySettings) -> int:
        remaining = s.capacity_mah - sample.consumed_mah
        if mah > 0.0 and remaining < mah:
            return level
        if not (volt > 0.0 and sample.voltage_v < volt):
            self._below_since[level] = None
            return 0
        since = self._below_since[level]
        if since is None:
            self._below_since[level] = since = now_s
        return level if now_s - since >= s.low_timer_s else 0


def remaining_pct(sample: PowerSample | None, capacity_mah: float) -> int:
    """SYS_STATUS battery_remaining: -1 unknown."""
    if sample is None or not capacity_mah > 0.0 or not math.isfinite(sample.consumed_mah):
        return -1
    return int(round(max(0.0, min(100.0, 100.0 * (1.0 - sample.consumed_mah / capacity_mah)))))


def text(level: int, sample: PowerSample) -> str:
    return (f"Battery 1 is {LEVELS[level]} {sample.voltage_v:.2f}V used "
            f"{sample.consumed_mah:.0f} mAh")
