"""Thruster output drivers behind one interface (DESIGN 4.6): HIL to the SITL, CAN, serial."""
from __future__ import annotations

from typing import Protocol, Sequence


class ThrusterOutput(Protocol):
    def send(self, time_s: float, commands: Sequence[float], armed: bool) -> None:
        """Emit normalised thruster commands (-1..1) for the sample at ``time_s``."""
        ...

    def stop(self) -> None:
        """Command zero thrust on every thruster (disarm, exit)."""
        ...
