"""The keys a scenario file (``config/scenarios/*.yaml``) may hold, in one place for the two
processes that read it (the SITL: sitl/scenario.py; the autopilot: autopilot/settings.py): a
misspelt key is refused, the nearest valid one suggested, instead of silently falling back to a
default. A new block is one more name here."""
from __future__ import annotations

from config.loader import Section

SCENARIO_KEYS = ("vehicle", "gains", "dt_s", "duration_s", "seed", "reference", "initial",
                 "current", "disturbance", "tau_limit", "mismatch", "sweep_mps", "frame",
                 "sensors", "control_rate_hz", "controller", "estimator", "start_armed",
                 "home", "hold", "sensor_overrides", "speedup", "surface", "thruster_faults",
                 "battery", "faults")
SECTION_KEYS = {"initial": ("eta", "nu_r"), "home": ("lat_deg", "lon_deg"),
                "current": ("speed_mps", "direction_deg", "steps", "gauss_markov"),
                "disturbance": ("amplitude", "omega_radps"),
                "battery": ("cells", "capacity_ah", "internal_ohm", "v_full_per_cell",
                            "v_empty_per_cell", "soc0")}


def check_keys(cfg: Section) -> None:
    """Refuse a key the scenario schema does not have, naming it and the nearest valid one."""
    cfg.only(SCENARIO_KEYS, "a scenario key")
    for name, keys in SECTION_KEYS.items():
        if isinstance(cfg.raw(name, None), dict):
            cfg.section(name).only(keys, f"a '{name}' key")
