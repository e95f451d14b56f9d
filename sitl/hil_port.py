"""The ``hil`` thruster port (sitl/thruster_ports.py): the commands are the values in the
autopilot's HIL_ACTUATOR_CONTROLS echo itself. Compiled (config/compiled.py): every hil tick of
rov-sitl and of the in-process runner goes through it."""
from __future__ import annotations

from typing import Sequence

from autopilot.scalars import isfinite
from sitl.battery import BatteryConfig
from sitl.power import PowerModule


class HilPort:
    """Commands in the echo itself: nothing to wait for, no feedback. A failed thruster just
    stops (the autopilot cannot tell: there is no ESC status on this path)."""

    def __init__(self, thrusters=None, battery: BatteryConfig | None = None) -> None:
        self.external = False
        self.dead: set[int] = set()
        self.power = PowerModule(thrusters, battery) if thrusters is not None else None

    def after_tick(self, now_s: float, dt_s: float) -> None:
        if self.power is not None:
            self.power.step(dt_s)

    def fds(self) -> list:
        return []

    def commands(self, controls: Sequence[float]) -> list[float]:
        dead = self.dead
        return [0.0 if i in dead else c for i, c in enumerate(finite(controls))]

    def fail(self, thruster: int, kind: str | None) -> None:
        if kind is None:
            self.dead.discard(thruster)
        else:
            self.dead.add(thruster)

    def close(self) -> None:
        pass


def finite(commands: Sequence[float]) -> list[float]:
    """The commands with a NaN or inf as 0 (stopped)."""
    return [c if isfinite(c) else 0.0 for c in commands]
