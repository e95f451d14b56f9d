"""A thruster's steady response, command <-> thrust: the frame's part that runs every tick on
both sides (the allocator's inverse, the simulated thrusters' forward curve); its own module so
that it is compiled with them (config/compiled.py). Part of the shared model (autopilot/model.py
re-exports it)."""
from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class ThrusterCurve:
    """Normalised command in [-1, 1] -> steady thrust (N), T200-class shape:
    |F| = F_max ((|cmd| - deadband) / (1 - deadband))^exponent beyond the deadband, with
    separate forward (cmd > 0) and reverse limits. exponent 1 and deadband 0 is a linear,
    ideal thruster (the paper's "nonlinear response of the thruster is not considered")."""

    max_forward_n: float
    max_reverse_n: float
    deadband: float = 0.0
    exponent: float = 1.0
    time_constant_s: float = 0.0      # first-order lag of the thrust response (0: none)

    def thrust_n(self, command: float) -> float:
        mag = abs(command)
        if mag <= self.deadband:
            return 0.0
        # math.pow: native when compiled; the bases are in [0, 1], where it is float ** exactly
        x = math.pow(min(1.0, (mag - self.deadband) / (1.0 - self.deadband)), self.exponent)
        return x * self.max_forward_n if command > 0.0 else -x * self.max_reverse_n

    def command(self, thrust_n: float) -> float:
        """Inverse of thrust_n (clipped to the limits): the command that gives ``thrust_n``."""
        if thrust_n == 0.0:
            return 0.0
        limit = self.max_forward_n if thrust_n > 0.0 else self.max_reverse_n
        x = math.pow(min(1.0, abs(thrust_n) / limit), 1.0 / self.exponent)
        mag = self.deadband + (1.0 - self.deadband) * x
        return mag if thrust_n > 0.0 else -mag
