"""Thruster output drivers behind one interface (DESIGN 4.6): HIL to the SITL, CAN, serial."""
from __future__ import annotations

from typing import Protocol, Sequence

from autopilot.messages import ThrusterReport


class ThrusterOutput(Protocol):
    def send(self, time_s: float, commands: Sequence[float], armed: bool) -> None:
        """Emit normalised thruster commands (-1..1) for the sample at ``time_s``."""
        ...

    def stop(self) -> None:
        """Command zero thrust on every thruster (disarm, exit)."""
        ...

    def poll(self, now_s: float) -> None:
        """Read the feedback waiting (ESC status), never blocking."""
        ...

    def reports(self, now_s: float) -> Sequence[ThrusterReport] | None:
        """Per thruster, what its ESC last said; None when the path has no feedback (HIL)."""
        ...

    def reset_faults(self) -> None:
        """Accept faulted ESCs back (the runtime calls it on disarm)."""
        ...
