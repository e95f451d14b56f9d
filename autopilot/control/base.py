"""The interface every controller shares: step(t, reference, state) -> tau = [X, Y, Z, N]."""
from __future__ import annotations

from typing import Protocol

from autopilot.messages import Reference, Vec4, VehicleState


class Controller(Protocol):
    name: str

    def step(self, t: float, ref: Reference, state: VehicleState) -> Vec4:
        """Force and moment demand tau (N, N m) for sample time ``t`` (s).

        The step length is taken from successive ``t``: no clock is read, so the same code runs
        lockstep in the SITL and in real time on the vehicle."""
        ...

    def reset(self) -> None:
        """Clear integrators and adaptive state (on arming, mode change, or a new run)."""
        ...


class StepClock:
    """dt from successive sample times; the first sample (and a repeated or older one) gives 0."""

    __slots__ = ("t_last",)

    def __init__(self) -> None:
        self.t_last: float | None = None

    def dt(self, t: float) -> float:
        last, self.t_last = self.t_last, t
        if last is None or t <= last:
            return 0.0
        return t - last
