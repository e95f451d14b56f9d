"""Thruster health from the ESCs' reports: which thrusters the allocator may use (DESIGN 4.6).

Pure: no I/O and no clock. Each cycle the caller passes its time (the sensor time, s) and the
output driver's :class:`~autopilot.messages.ThrusterReport` list; when ``changed`` is set it
hands ``healthy`` to ``Allocator.set_healthy`` (a thruster out gets zero thrust and the others
take over its share), and it sends each returned event's ``text`` as a STATUSTEXT.

States, per thruster, in the frame's thruster order (indices are 0-based, as in the frame file):

``"silent"``
    No report for more than ``timeout_s`` (never heard: ``timeout_s`` after the first update).
    Back to ``"ok"`` as soon as it is heard again.
``"faulted"``
    Its report says ``faulted``. Latched until :meth:`ThrusterHealth.reset`, which the caller
    calls on disarm, even if the report stops being faulted: an ESC that faults under load
    (over-current, a propeller fouled by a line) faults again once it is given thrust, and
    re-admitting it by itself would toggle the allocation in mid-dive; a disarm is the pilot's
    deliberate retry. The update after a reset re-evaluates it ("ok" with an event if clear).
``"ok"``
    Neither; only these are ``healthy``. A faulted thruster is faulted even when also silent.

``reports=None`` is an output without feedback (HIL): nothing changes and there are no events.
An update with a non-finite time is skipped (no change, no event); a negative time is an
ordinary time, and a clock that jumps back makes every report look fresh, never stale.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

from autopilot.messages import ThrusterReport
from autopilot.scalars import isfinite

OK, SILENT, FAULTED = "ok", "silent", "faulted"

# MAV_SEVERITY values (common.xml), as numbers: this module stays free of pymavlink
MAV_SEVERITY_CRITICAL = 2
MAV_SEVERITY_NOTICE = 5
STATUSTEXT_MAX_BYTES = 50

_EVENT = {
    SILENT: ("ESC silent: re-allocating", MAV_SEVERITY_CRITICAL),
    FAULTED: ("ESC fault", MAV_SEVERITY_CRITICAL),
    OK: ("ESC back", MAV_SEVERITY_NOTICE),
}


@dataclass(frozen=True)
class HealthEvent:
    """One thruster's transition into ``state``; ``text`` fits one STATUSTEXT (<= 50 bytes)."""

    thruster: int
    state: str
    text: str
    severity: int


def event_text(thruster: int, name: str | None, what: str) -> str:
    """``"Thruster 4 (rear_left) <what>"`` for index 3: numbered from 1 as ArduSub's motors
    (MOT_4_DIRECTION) and QGroundControl's Motors page; the name shortened (or dropped) to
    fit 50 bytes."""
    label = f"Thruster {thruster + 1}"
    plain = f"{label} {what}"
    if not name:
        return plain
    room = STATUSTEXT_MAX_BYTES - len(plain.encode()) - len(" ()")
    short = name.encode()[:max(0, room)].decode(errors="ignore")
    return f"{label} ({short}) {what}" if short else plain


class ThrusterHealth:
    """Per-thruster "ok" / "silent" / "faulted" from the output's reports (see the module doc).

    ``timeout_s``: how long a thruster may go unheard (s); ``names``: one per thruster, for the
    event texts (the frame file's thruster names).
    """

    def __init__(self, n_thrusters: int, timeout_s: float = 0.5,
                 names: Sequence[str] | None = None) -> None:
        if n_thrusters < 1:
            raise ValueError(f"n_thrusters must be >= 1, got {n_thrusters}")
        if not (math.isfinite(timeout_s) and timeout_s > 0.0):
            raise ValueError(f"timeout_s must be a positive number, got {timeout_s!r}")
        if names is not None and len(names) != n_thrusters:
            raise ValueError(f"names has {len(names)} entries for {n_thrusters} thrusters")
        self.n = int(n_thrusters)
        self.timeout_s = float(timeout_s)
        self.names = tuple(names) if names is not None else (None,) * self.n
        self.changed = False            # healthy changed in the last update
        self._states = [OK] * self.n
        self._healthy = (True,) * self.n   # the mask, rebuilt only when a state changes
        self._latched = [False] * self.n
        self._t0: float | None = None   # time of the first update with reports

    @property
    def states(self) -> tuple[str, ...]:
        return tuple(self._states)

    @property
    def healthy(self) -> tuple[bool, ...]:
        """One per thruster, True only for "ok": the mask for ``Allocator.set_healthy``."""
        return self._healthy

    @property
    def all_healthy(self) -> bool:
        return all(s == OK for s in self._states)

    def update(self, now_s: float, reports: Sequence[ThrusterReport] | None) -> list[HealthEvent]:
        """New states from the latest reports at ``now_s`` (s); the transitions, as events."""
        self.changed = False
        if reports is None or not isfinite(now_s):
            return []
        if self._t0 is None:
            self._t0 = now_s
        by_thruster: list[ThrusterReport | None] = [None] * self.n   # the last one for each
        for r in reports:
            if 0 <= r.thruster < self.n:
                by_thruster[r.thruster] = r
        before = self.healthy
        events = []
        for i in range(self.n):
            state = self._state(i, now_s, by_thruster[i])
            if state != self._states[i]:
                self._states[i] = state
                self._healthy = tuple(s == OK for s in self._states)
                text, severity = _EVENT[state]
                events.append(HealthEvent(i, state, event_text(i, self.names[i], text), severity))
        self.changed = self.healthy != before
        return events

    def reset(self) -> None:
        """Unlatch the faults (call on disarm); the next update re-evaluates those thrusters."""
        self._latched = [False] * self.n

    def _state(self, i: int, now_s: float, report: ThrusterReport | None) -> str:
        if report is not None and report.faulted:
            self._latched[i] = True
        if self._latched[i]:
            return FAULTED
        return SILENT if self._silent(now_s, report) else OK

    def _silent(self, now_s: float, report: ThrusterReport | None) -> bool:
        last = report.last_seen_s if report is not None else None
        if last is None or not isfinite(last):
            # never heard: counted from the first update (which set _t0)
            last = self._t0 if self._t0 is not None else now_s
        return now_s - last > self.timeout_s
