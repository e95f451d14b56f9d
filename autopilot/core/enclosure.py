"""The enclosure failsafes: internal temperature and pressure of the electronics housing
(ArduSub/failsafe.cpp ``failsafe_internal_temperature_check`` / ``_pressure_check``; on the
vehicle the sensor board's own barometer, here the SITL's SCALED_PRESSURE).

FS_TEMP_ENABLE / FS_PRESS_ENABLE: 0 disabled (ArduSub's default), 1 warn only. A reading at or
above FS_TEMP_MAX (deg C, default 62) / FS_PRESS_MAX (Pa, default 105000) for 2 s sets the
failsafe (HEARTBEAT CRITICAL); a reading below clears it at once. The WARNING text repeats every
30 s; ArduSub sends its first one 30 s after the last good reading (its warning timer is reset
while good), this sends the first when the failsafe sets, so that it is seen at all.
"""
from __future__ import annotations

from typing import Final

TRIGGER_S: Final = 2.0
WARN_PERIOD_S: Final = 30.0


class OverLimit:
    """One reading against its limit: ``update`` -> the text to send now, or None."""

    def __init__(self, text: str):
        self.text = text
        self.active = False
        self._good_s: float | None = None
        self._warned_s: float | None = None

    def update(self, now_s: float, value: float | None, limit: float,
               enabled: bool) -> str | None:
        if not enabled or value is None or not value >= limit:
            self.active = False
            self._good_s = now_s
            self._warned_s = None
            return None
        if self._good_s is None:
            self._good_s = now_s
        if now_s - self._good_s < TRIGGER_S:
            return None
        self.active = True
        w = self._warned_s
        if w is None or now_s < w or now_s - w >= WARN_PERIOD_S:
            self._warned_s = now_s
            return self.text
        return None
