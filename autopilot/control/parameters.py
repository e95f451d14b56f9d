"""The controllers' gains as parameters: which gain of which gain set is which parameter, and
the binding back (parameters -> ``GainSet`` -> the running controller).

Declared here, beside the controllers they tune, as PX4 and ArduPilot declare a parameter beside
its owner; the vehicle core builds the parameter table from this layout
(autopilot/core/parameters.py) and the MAVLink surface knows none of it. ``params`` below is
anything with ``get(name) -> float`` (the core's ParameterStore).
"""
from __future__ import annotations

from dataclasses import replace
from typing import Any

from autopilot.control.dsmc import DSMC
from autopilot.control.gains import GainSet
from autopilot.control.pid import CascadedPID
from autopilot.control.smc import SMC

AXES = ("X", "Y", "Z", "N")       # surge, sway, heave, yaw: the model's order (messages.py)
CTRL_TYPES = ("SMC", "DSMC", "OSMC", "PID")   # CTRL_TYPE 0..3

# (GainSet field, dataclass field, parameter stem, one value per axis). DSMC and OSMC share
# GainSet.dsmc, so the OSMC_ gains tune both; OBS_ALPHA is the observer that makes DSMC OSMC.
GAIN_LAYOUT: tuple[tuple[str, str, str, bool], ...] = (
    ("dsmc", "K_eta", "OSMC_KETA", True),
    ("dsmc", "rho", "OSMC_RHO", True),
    ("dsmc", "sigma", "OSMC_SIGMA", False),
    ("dsmc", "K_v", "OSMC_KV", True),
    ("dsmc", "Psi", "OSMC_PSI", True),
    ("dsmc", "Gamma", "OSMC_GAMMA", True),
    ("dsmc", "theta", "OSMC_THETA", False),
    ("observer", "alpha", "OBS_ALPHA", False),
    ("smc", "K", "SMC_K", True),
    ("smc", "rho", "SMC_RHO", True),
    ("smc", "sigma", "SMC_SIGMA", False),
    ("pid", "pos_P", "PID_POS_P", True),
    ("pid", "vel_P", "PID_VEL_P", True),
    ("pid", "vel_I", "PID_VEL_I", True),
    ("pid", "vel_D", "PID_VEL_D", True),
    ("pid", "vel_IMAX", "PID_VEL_IMAX", True),
)
# Gains that load_gains requires > 0 (the others only >= 0): their lower limit must be > 0
# Gains that load_gains requires > 0 (the others only >= 0): their lower limit must be > 0
# so that no live change makes a gain set the loader would refuse.
POSITIVE_GAINS = {(g, k) for g, k, _, _ in GAIN_LAYOUT} - {("pid", "vel_I"), ("pid", "vel_D"),
                                                           ("pid", "vel_IMAX")}
AXIS_NAMES = ("surge", "sway", "heave", "yaw")


def gain_parameter_names() -> list[str]:
    """The gain parameters' names, in table order."""
    return [f"{stem}_{a}" if vec else stem for _, _, stem, vec in GAIN_LAYOUT
            for a in (AXES if vec else ("",))]



def gains_from_parameters(params, base: GainSet) -> GainSet:
    """``base`` with every gain taken from ``params`` (the frozen dataclasses are replaced;
    ``smc.eta_dot`` and ``observer.zero_omega_start`` are not parameters and stay)."""
    fields: dict[str, dict[str, Any]] = {}
    for group, key, stem, vec in GAIN_LAYOUT:
        value = (tuple(params.get(f"{stem}_{a}") for a in AXES) if vec else params.get(stem))
        fields.setdefault(group, {})[key] = value
    return replace(base, **{group: replace(getattr(base, group), **kv)
                            for group, kv in fields.items()})


def apply_gains(controller, gains: GainSet) -> None:
    """Swap the controller's gains for ``gains`` (a live change; integrators are kept)."""
    if isinstance(controller, DSMC):
        controller.gains = gains.dsmc
        if controller.observer is not None:
            controller.observer.alpha = gains.observer.alpha
    elif isinstance(controller, SMC):
        controller.gains = replace(gains.smc, eta_dot=controller.gains.eta_dot)
    elif isinstance(controller, CascadedPID):
        controller.gains = gains.pid
    else:
        raise TypeError(f"no gains to apply to {type(controller).__name__}")


def controller_name(params) -> str:
    """CTRL_TYPE as the controller name make_controller takes."""
    return CTRL_TYPES[int(params.get("CTRL_TYPE"))]
