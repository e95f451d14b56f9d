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
    """Per axis: did allocation fall short of the demand?"""
    return tuple(abs(a - d) > 1e-6 * (1.0 + abs(d))  # type: ignore[return-value]
                 for d, a in zip(tau, tau_achieved))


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
