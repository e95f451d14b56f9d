"""The keys a scenario file (``config/scenarios/*.yaml``) may hold, in one place for the two
processes that read it (the SITL: sitl/scenario.py; the autopilot: autopilot/settings.py): a
misspelt key is refused, the nearest valid one suggested, instead of silently falling back to a
default. A new block is one more name here."""
from __future__ import annotations

import copy
from typing import Any, Mapping

from config.loader import ConfigError, Section, merged, open_config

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


def open_scenario(name: str, overrides: Mapping[str, Any] | None = None) -> Section:
    """``config/scenarios/<name>.yaml`` (or a YAML path) as a checked Section, with ``overrides``
    applied first: dotted key paths to values (``current.speed_mps``, ``current.steps.0.t_s``),
    as a campaign varies them. The two processes read a scenario through this one function."""
    cfg = open_config("scenarios", name)
    if overrides:
        cfg = Section(with_overrides(cfg.data, overrides, str(cfg.path)), cfg.path)
    check_keys(cfg)
    return cfg


def with_overrides(data: Mapping[str, Any], overrides: Mapping[str, Any],
                   where: str = "scenario") -> dict:
    """A deep copy of ``data`` with each dotted path set to its value; a mapping value is merged
    into a mapping already there (``sensor_overrides.usbl: {sigma_m: 0.1}`` keeps its rate)."""
    out = copy.deepcopy(dict(data))
    for path, value in overrides.items():
        _set_path(out, path, copy.deepcopy(value), where)
    return out


def _set_path(data: dict, path: str, value: Any, where: str) -> None:
    *parents, last = path.split(".")
    node: Any = data
    for part in parents:
        node = _child(node, part, path, where, create=True)
    if isinstance(node, list):
        _child(node, last, path, where, create=False)       # the index must exist
        node[int(last)] = value
    elif isinstance(node, dict):
        old = node.get(last)
        node[last] = merged(old, value) if isinstance(old, dict) and isinstance(value, dict) \
            else value
    else:
        raise ConfigError(f"{where}: override '{path}': '{last}' is under a "
                          f"{type(node).__name__}, not a mapping or a list")


def _child(node: Any, part: str, path: str, where: str, create: bool) -> Any:
    if isinstance(node, list):
        if not part.isdigit() or int(part) >= len(node):
            raise ConfigError(f"{where}: override '{path}': '{part}' is not an index of a list "
                              f"of {len(node)}")
        return node[int(part)]
    if not isinstance(node, dict):
        raise ConfigError(f"{where}: override '{path}': '{part}' is under a "
                          f"{type(node).__name__}, not a mapping or a list")
    if node.get(part) is None and create:
        node[part] = {}
    return node[part]

