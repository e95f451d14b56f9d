"""Controllers: SMC, DSMC, OSMC (DSMC + current observer) and a cascaded PID baseline."""
from __future__ import annotations

from dataclasses import replace

from autopilot.control.base import Controller
from autopilot.control.dsmc import DSMC
from autopilot.control.gains import GainSet, load_gains
from autopilot.control.observer import CurrentObserver
from autopilot.control.pid import CascadedPID
from autopilot.control.smc import SMC
from autopilot.model import VehicleParams

CONTROLLERS = ("SMC", "DSMC", "OSMC", "PID", "SMC-water")


def make_controller(name: str, vehicle: VehicleParams, gains: GainSet) -> Controller:
    """Build a controller by name (``SMC-water``: SMC with eta' = J nu_r, erratum 8.5)."""
    key = name.upper()
    if key == "SMC":
        return SMC(vehicle, gains.smc)
    if key == "SMC-WATER":
        return SMC(vehicle, replace(gains.smc, eta_dot="water"))
    if key == "DSMC":
        return DSMC(vehicle, gains.dsmc)
    if key == "OSMC":
        obs = CurrentObserver(gains.observer.alpha, gains.observer.zero_omega_start)
        return DSMC(vehicle, gains.dsmc, obs)
    if key == "PID":
        return CascadedPID(vehicle, gains.pid)
    raise ValueError(f"unknown controller '{name}' (choose from {', '.join(CONTROLLERS)})")


__all__ = ["CONTROLLERS", "Controller", "CascadedPID", "CurrentObserver", "DSMC", "GainSet",
           "SMC", "load_gains", "make_controller"]
