"""STATUSTEXT rate limits, and thrust saturation as a number instead of texts.

Fighting a current, the allocator saturates and recovers several times a second; each change
was a STATUSTEXT ("Thrust saturated ..." / "Thrust back within limits"), which buried every
other message in the ground station's log. Here, on the vehicle's clock (the sensor time):

- ``TextGate``: a text identical to one sent within the last ``window_s`` = 5 s is not sent
  again. CRITICAL and above (failsafes) always pass; only an identical one within
  ``critical_merge_s`` = 1 s is merged into the first.
- ``StateNotice``: a two-state condition announced on a change, at most once per window: a
  change within the window of the last announcement waits for the window's end and is
  announced then only if it still holds (a change that reverts within the window is never
  announced).
- ``SaturationMeter``: the fraction of the last second's ticks that saturated, streamed at
  1 Hz as NAMED_VALUE_FLOAT "SATURATN" (EXTENDED_STATUS, beside CUR_SPD / CUR_DIR). Not
  SYS_STATUS.load: that is the main loop's load (ArduPilot's meaning, which QGC and MAVProxy
  display as CPU load), not the thrusters'.
"""
from __future__ import annotations

import math
from collections import deque

SEVERITY_CRITICAL = 2          # MAV_SEVERITY_CRITICAL: this and below (more severe) always pass


class TextGate:
    def __init__(self, window_s: float = 5.0, critical_merge_s: float = 1.0,
                 max_remembered: int = 64):
        self.window_s = window_s
        self.critical_merge_s = critical_merge_s
        self.max_remembered = max_remembered
        self._sent: dict[tuple[str, int], float] = {}     # (text, severity) -> time sent

    def allow(self, text: str, severity: int, now_s: float) -> bool:
        """Send ``text`` now? (Remembers it as sent when it may be.)"""
        window = self.critical_merge_s if severity <= SEVERITY_CRITICAL else self.window_s
        key = (text, int(severity))
        last = self._sent.get(key)
        if last is not None and math.isfinite(now_s) and 0.0 <= now_s - last < window:
            return False
        self._sent.pop(key, None)
        self._sent[key] = now_s
        while len(self._sent) > self.max_remembered:
            self._sent.pop(next(iter(self._sent)))
        return True


class StateNotice:
    def __init__(self, window_s: float = 5.0, initial: bool = False):
        self.window_s = window_s
        self.announced = initial
        self._last_s: float | None = None

    def update(self, state: bool, now_s: float) -> bool | None:
        """The state to announce now, or None."""
        state = bool(state)
        if state == self.announced:
            return None
        last = self._last_s
        if last is not None and 0.0 <= now_s - last < self.window_s:
            return None                   # within the window: wait, it may revert
        self.announced, self._last_s = state, now_s
        return state


class SaturationMeter:
    def __init__(self, span_s: float = 1.0):
        self.span_s = span_s
        self._ticks: deque = deque()      # (time, saturated)
        self._saturated = 0

    def add(self, now_s: float, saturated: bool) -> None:
        ticks = self._ticks
        if ticks and now_s < ticks[-1][0]:          # the clock restarted (a new SITL run)
            ticks.clear()
            self._saturated = 0
        ticks.append((now_s, bool(saturated)))
        self._saturated += bool(saturated)
        while ticks and now_s - ticks[0][0] >= self.span_s:
            self._saturated -= ticks.popleft()[1]

    @property
    def fraction(self) -> float | None:
        """Saturated ticks over ticks in the last ``span_s``; None before the first tick."""
        return self._saturated / len(self._ticks) if self._ticks else None
