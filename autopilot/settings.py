"""What the autopilot runs: ``Settings``, from a scenario file (SITL) or the vehicle's own config
(the Pi, autopilot/vehicle_config.py)."""
from __future__ import annotations

from dataclasses import dataclass

from autopilot.control import CONTROLLERS
from autopilot.messages import REFERENCE_NAMES
from config.loader import ConfigError
from config.scenario_keys import open_scenario


@dataclass
class Settings:
    """What the autopilot runs, from the scenario file (or the vehicle's own config on the Pi)."""

    vehicle: str
    frame: str
    gains: str
    controller: str
    reference: str | None        # a scenario trajectory flown in AUTO when no mission is held
    hold_eta: tuple | None
    estimator: str               # "ekf" | "passthrough" (exact sensors)
    home_lat_deg: float
    home_lon_deg: float
    start_armed: bool = True     # scripted runs: arm in AUTO at the first position estimate


def settings_from_scenario(name: str, controller: str | None = None,
                           overrides: dict | None = None) -> Settings:
    cfg = open_scenario(name, overrides)
    sensors = cfg.string("sensors", "ideal")
    home = cfg.section("home", {})
    chosen = controller or cfg.string("controller", "OSMC")
    if chosen.upper() not in {c.upper() for c in CONTROLLERS}:
        raise ConfigError(f"unknown controller '{chosen}' (choose from {', '.join(CONTROLLERS)})")
    reference = cfg.string("reference", "none", choices=REFERENCE_NAMES + ("none",))
    return Settings(
        vehicle=cfg.string("vehicle"), frame=cfg.string("frame", "direct4"),
        gains=cfg.string("gains"), controller=chosen,
        reference=None if reference == "none" else reference,
        hold_eta=cfg.vector("hold", 4) if cfg.has("hold") else None,
        estimator=cfg.string("estimator", "passthrough" if sensors == "ideal" else "ekf",
                             choices=("ekf", "passthrough")),
        home_lat_deg=home.number("lat_deg", 0.0), home_lon_deg=home.number("lon_deg", 0.0),
        start_armed=cfg.boolean("start_armed", reference != "none"))
