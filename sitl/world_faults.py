"""Scenario faults (issue 11) on the simulated environment: ``current_step`` and
``disturbance_step``, each holding while ``Fault.active`` at the physics time (pure, no clock).

The World wraps its current and disturbance in these only when the scenario has such a fault,
so a run without one integrates exactly the same numbers as before.
"""
from __future__ import annotations

import math

from sitl.environment import Disturbance, OceanCurrent
from sitl.sensor_faults import KINDS as SENSOR_FAULT_KINDS


class SteppedCurrent:
    """The ocean current with ``current_step`` faults: while one holds, its speed towards its
    direction (NED, horizontal) replaces the scheduled part; the Gauss-Markov part goes on as
    over a scheduled step, and the schedule resumes after. Same interface as OceanCurrent."""

    def __init__(self, current: OceanCurrent, steps):
        self.current = current
        self.steps = tuple(steps)
        self.velocity_ned = self._velocity(0.0)

    def _velocity(self, t: float) -> tuple[float, float, float]:
        held = [f for f in self.steps if f.active(t)]
        if not held:
            return self.current.velocity_ned
        f = held[-1]                                  # the latest step that holds wins
        speed_mps = f.speed_mps + self.current.b
        direction_rad = math.radians(f.direction_deg)
        return speed_mps * math.cos(direction_rad), speed_mps * math.sin(direction_rad), 0.0

    def advance(self, t: float) -> tuple[float, float, float]:
        self.current.advance(t)
        self.velocity_ned = self._velocity(t)
        return self.velocity_ned


class SteppedDisturbance:
    """tau_d with ``disturbance_step`` faults: each one's tau [X, Y, Z, N] added while it holds."""

    def __init__(self, base: Disturbance, steps):
        self.base = base
        self.steps = tuple(steps)

    def __call__(self, t: float) -> tuple[float, float, float, float]:
        tau = list(self.base(t))
        for f in self.steps:
            if f.active(t):
                tau = [a + b for a, b in zip(tau, f.tau)]
        return tau[0], tau[1], tau[2], tau[3]


def environment_with_faults(current: OceanCurrent, disturbance: Disturbance, faults):
    """The current and disturbance the World integrates: wrapped only for the faults present."""
    current_steps = [f for f in faults if f.kind == "current_step"]
    tau_steps = [f for f in faults if f.kind == "disturbance_step"]
    return (SteppedCurrent(current, current_steps) if current_steps else current,
            SteppedDisturbance(disturbance, tau_steps) if tau_steps else disturbance)


WORLD_FAULT_KINDS = SENSOR_FAULT_KINDS + ("current_step", "disturbance_step")


def describe(f) -> str:
    """A log line's account of a fault the World applies."""
    what = {"sensor_dropout": f"{f.sensor} drops out", "sensor_freeze": f"{f.sensor} freezes",
            "sensor_bias": f"{f.sensor} biased by {f.value:g}",
            "dvl_bottom_lock_loss": "DVL loses bottom lock",
            "current_step": f"current {f.speed_mps:g} m/s towards {f.direction_deg:g} deg",
            "disturbance_step": f"disturbance step {list(f.tau)}"}[f.kind]
    return what + (f" for {f.for_s:g} s" if f.for_s > 0 else " to the end")
