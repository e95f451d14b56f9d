"""The vehicle core's events for the operator (autopilot/core/vehicle_core.py returns them with
each tick; the MAVLink surface encodes them): texts, items reached, the current item, named
values; and the vehicle state machine's own (autopilot/core/vehicle.py): an ``Event`` text, an
``Outcome`` of a request. Re-exported by vehicle_core and vehicle (which mypyc compiles: it
cannot compile these str and tuple subclasses, so they live here)."""
from __future__ import annotations

from dataclasses import dataclass

from autopilot.core.vehicle_settings import SEVERITY_INFO, SEVERITY_WARNING


@dataclass(frozen=True)
class Text:
    """An operator message (a STATUSTEXT): MAV_SEVERITY numbers."""

    text: str
    severity: int = SEVERITY_INFO
    logged: bool = False          # also for the autopilot's own log (stderr): thruster health


@dataclass(frozen=True)
class ItemReached:
    seq: int


@dataclass(frozen=True)
class CurrentItem:
    """The mission item now flown (the store's current is set already)."""

    seq: int


@dataclass(frozen=True)
class NamedValue:
    """A NAMED_VALUE_FLOAT (ArduSub's "PilotGain")."""

    name: str
    value: float
    time_s: float


class Event(str):
    """A failsafe or state event for the operator (a STATUSTEXT): a string with a severity."""

    severity: int

    def __new__(cls, text: str, severity: int = SEVERITY_WARNING):
        obj = super().__new__(cls, text)
        obj.severity = severity
        return obj


class Outcome(tuple):
    """``(ok, reason)`` that also says what kind of refusal it is, for the MAV_RESULT:
    ``kind`` is "ok", "temporary" (retrying later can work: no estimate yet, no position fix),
    "failed" (the operator must change something: no mission, not armed) or "invalid"
    (the request itself is not supported, e.g. an unknown mode number)."""

    kind: str

    def __new__(cls, ok: bool, reason: str = "", kind: str | None = None):
        obj = super().__new__(cls, (bool(ok), reason))
        obj.kind = kind if kind is not None else ("ok" if ok else "failed")
        return obj

    @property
    def ok(self) -> bool:
        return self[0]

    @property
    def reason(self) -> str:
        return self[1]
