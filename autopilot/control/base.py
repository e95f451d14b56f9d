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

    def limited(self, tau_achieved: Vec4) -> None:
        """What the thrusters could actually give of the last demand: axes where it fell short
        hold their integrators next step (conditional-integration anti-windup)."""
        ...


def short_axes(tau: Vec4, tau_achieved: Vec4) -> tuple[bool, bool, bool, bool]:
    """Per axis: did allocation fall short of the demand? (Written out: once a tick.)"""
    (d0, d1, d2, d3), (a0, a1, a2, a3) = tau, tau_achieved
    return (abs(a0 - d0) > 1e-6 * (1.0 + abs(d0)), abs(a1 - d1) > 1e-6 * (1.0 + abs(d1)),
            abs(a2 - d2) > 1e-6 * (1.0 + abs(d2)), abs(a3 - d3) > 1e-6 * (1.0 + abs(d3)))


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
