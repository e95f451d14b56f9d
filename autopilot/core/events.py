"""The vehicle core's events for the operator (autopilot/core/vehicle_core.py returns them with
each tick; the MAVLink surface encodes them): texts, items reached, the current item, named
values. Re-exported by vehicle_core."""
from __future__ import annotations

from dataclasses import dataclass

from autopilot.core.vehicle import SEVERITY_INFO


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
