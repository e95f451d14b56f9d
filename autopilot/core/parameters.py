"""The vehicle's parameters (DESIGN 3): their definitions and the store that holds their values.

``ParameterStore`` holds the ordered, invariant parameter table (ArduSub names where ArduSub has
one, ``OSMC_`` / ``OBS_`` / ``SMC_`` / ``PID_`` / ``WP_`` for our own), validates every write
and persists the values atomically. ``build_parameters`` makes the table from the active gain
set (the layout in autopilot/control/parameters.py) and ``config/autopilot.yaml``. The MAVLink
PARAM protocol (autopilot/mavlink/params.py) is one view of this store; nothing here knows it.

- Values are stored as Python floats; what goes on the wire is float32. A written float32 that
  equals the float32 of the current value, the default or a bound snaps to that exact value,
  so writing back what was read changes nothing and a bound is always reachable.
- Persistence: the JSON file holds the values that differ from their defaults (a default
  changed in YAML takes effect for every parameter never changed). Writes are atomic (temp
  file in the same directory, fsync, os.replace) and debounced by ``ParamProtocol.poll``
  (``save_delay_s`` after the first unsaved change). A corrupt file is ignored and, before
  the next write, moved aside to ``<name>.corrupt`` for inspection.
"""
from __future__ import annotations

import json
import logging
import math
import os
import struct
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping

from config import CONFIG_DIR
from config.loader import ConfigError, Section, load_yaml

from autopilot.control.gains import GainSet
from autopilot.core.persist import write_atomic
from autopilot.control.parameters import AXES, AXIS_NAMES, GAIN_LAYOUT, POSITIVE_GAINS

log = logging.getLogger(__name__)

MAV_PARAM_TYPE_INT32 = 6          # MAV_PARAM_TYPE (common.xml): the table's types are MAVLink's
MAV_PARAM_TYPE_REAL32 = 9
PARAM_TYPES = {"INT32": MAV_PARAM_TYPE_INT32, "REAL32": MAV_PARAM_TYPE_REAL32}
PARAM_ID_LEN = 16
INT_EXACT = 2 ** 24               # integers a float32 holds exactly (C-cast encoding)
PERSIST_FORMAT = "osmc-rov-params"
PERSIST_VERSION = 1


def _f32(x: float) -> float:
    """``x`` as the float32 that PARAM_VALUE / PARAM_SET carry (OverflowError beyond 3.4e38)."""
    return struct.unpack("<f", struct.pack("<f", x))[0]


def format_value(x: float) -> str:
    return f"{x:.6g}"



@dataclass(frozen=True)
class Param:
    """One parameter's definition; ``value`` is its default."""

    name: str
    value: float
    type: int = MAV_PARAM_TYPE_REAL32
    min: float = -math.inf
    max: float = math.inf
    description: str = ""
    units: str = ""
    values: tuple[int, ...] | None = None    # INT32 only: the allowed values, if not all
    reboot_required: bool = False            # read at start only (SYSID_THISMAV, FRAME_CONFIG)

    def __post_init__(self):
        n = self.name
        if not (isinstance(n, str) and 0 < len(n) <= PARAM_ID_LEN and n.isascii()
                and n.isprintable() and " " not in n):
            raise ValueError(f"parameter name {n!r}: 1 to {PARAM_ID_LEN} printable ASCII "
                             "characters without spaces")
        if self.type not in (MAV_PARAM_TYPE_REAL32, MAV_PARAM_TYPE_INT32):
            raise ValueError(f"{n}: type must be MAV_PARAM_TYPE_REAL32 or INT32")
        if math.isnan(self.min) or math.isnan(self.max) or self.min > self.max:
            raise ValueError(f"{n}: bad range [{self.min}, {self.max}]")
        for attr in ("value", "min", "max"):
            object.__setattr__(self, attr, float(getattr(self, attr)))
        if self.type == MAV_PARAM_TYPE_INT32:
            for what, x in (("default", self.value), ("min", self.min), ("max", self.max)):
                if not (float(x).is_integer() and abs(x) <= INT_EXACT):
                    raise ValueError(f"{n}: INT32 {what} must be an integer within +-2^24, "
                                     f"got {x}")
            if self.values is not None:
                vals = tuple(int(v) for v in self.values)
                if not vals or any(not self.min <= v <= self.max for v in vals):
                    raise ValueError(f"{n}: allowed values {vals} must lie in the range")
                object.__setattr__(self, "values", vals)
        elif self.values is not None:
            raise ValueError(f"{n}: 'values' is for INT32 parameters")
        problem = self.refusal(self.value)
        if problem:
            raise ValueError(f"{n}: default {problem}")

    @property
    def is_int(self) -> bool:
        return self.type == MAV_PARAM_TYPE_INT32

    def refusal(self, value: float) -> str | None:
        """Why ``value`` cannot be this parameter's value, or None if it can."""
        value = float(value)
        if not math.isfinite(value):
            return "is not finite"
        if not self.min <= value <= self.max:
            return f"outside {format_value(self.min)}..{format_value(self.max)}"
        if self.is_int:
            if not value.is_integer():
                return "is not an integer"
            if self.values is not None and int(value) not in self.values:
                return f"not one of {','.join(map(str, self.values))}"
        return None


class ParameterStore:
    """The parameter table: an ordered, fixed list of ``Param`` with their current values.

    ``on_change(name, value)`` is called after every accepted change (not by
    ``load_persisted``); listeners added with ``add_listener`` too (ParamProtocol uses one to
    announce changes made outside PARAM_SET). ``get`` returns floats, INT32 ones integral."""

    def __init__(self, params: Iterable[Param], persist_path: Path | str | None = None,
                 on_change: Callable[[str, float], None] | None = None):
        self._defs: list[Param] = list(params)
        self._index: dict[str, int] = {}
        for i, p in enumerate(self._defs):
            if not isinstance(p, Param):
                raise TypeError(f"parameter {i} is not a Param: {p!r}")
            if p.name in self._index:
                raise ValueError(f"duplicate parameter name {p.name}")
            self._index[p.name] = i
        self._values: list[float] = [p.value for p in self._defs]
        self.persist_path = Path(persist_path) if persist_path is not None else None
        self.on_change = on_change
        self._listeners: list[Callable[[str, float], None]] = []
        self.dirty = False
        self._corrupt_file = False

    # ------------------------------------------------------------------ table
    def __len__(self) -> int:
        return len(self._defs)

    def __contains__(self, name: object) -> bool:
        return name in self._index

    def names(self) -> list[str]:
        return [p.name for p in self._defs]

    def index_of(self, name: str) -> int:
        """The parameter's index (its ``param_index``); KeyError if unknown."""
        return self._index[name]

    def param(self, key: str | int) -> Param:
        """The definition, by name or by index (KeyError / IndexError if unknown)."""
        return self._defs[key if isinstance(key, int) else self._index[key]]

    def get(self, name: str) -> float:
        return self._values[self._index[name]]

    def value_at(self, index: int) -> float:
        return self._values[index]

    def items(self) -> list[tuple[str, float]]:
        return [(p.name, v) for p, v in zip(self._defs, self._values)]

    def add_listener(self, callback: Callable[[str, float], None]) -> None:
        self._listeners.append(callback)

    # ------------------------------------------------------------------ writes
    def check(self, name: str, value: Any) -> tuple[float | None, str | None]:
        """(the value that ``set`` would store, None) or (None, why it would refuse)."""
        i = self._index.get(name)
        if i is None:
            return None, "unknown parameter"
        p = self._defs[i]
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return None, f"needs a number, got {type(value).__name__}"
        try:
            value = float(value)
        except OverflowError:
            return None, "is not finite"
        if not math.isfinite(value):
            return None, "is not finite"
        value = self._snap(p, value, self._values[i])
        problem = p.refusal(value)
        return (None, problem) if problem else (value, None)

    @staticmethod
    def _snap(p: Param, value: float, current: float) -> float:
        """The current value, the default or a bound if ``value`` is the same float32."""
        try:
            w = _f32(value)
            for c in (current, p.value, p.min, p.max):
                if math.isfinite(c) and _f32(c) == w:
                    return c
        except OverflowError:
            pass
        return value

    def set(self, name: str, value: Any) -> bool:
        """Write ``value``; False (and nothing changes) if the name is unknown or the value out
        of range, not finite, not a number, or not integral / not allowed for an INT32."""
        new, problem = self.check(name, value)
        if problem is not None:
            return False
        i = self._index[name]
        if new == self._values[i]:
            return True
        self._values[i] = new
        self.dirty = True
        if self.on_change is not None:
            self.on_change(name, new)
        for callback in self._listeners:
            callback(name, new)
        return True

    # ------------------------------------------------------------------ persistence
    def load_persisted(self) -> list[str]:
        """Restore the values saved in ``persist_path``; the warnings, one per problem.

        A missing file is the first start (no warning). Unknown names and invalid values are
        skipped; an unreadable or corrupt file is ignored entirely (the defaults stay) and left
        in place; ``save`` moves it to ``<name>.corrupt`` before writing a new one."""
        path = self.persist_path
        if path is None or not path.exists():
            return []
        warnings: list[str] = []

        def warn(text: str) -> None:
            warnings.append(text)
            log.warning("%s", text)

        try:
            data = json.loads(path.read_text())
        except (OSError, UnicodeDecodeError, ValueError) as exc:
            self._corrupt_file = True
            warn(f"{path}: unreadable or corrupt ({exc}); using the defaults")
            return warnings
        saved = data.get("params") if isinstance(data, dict) else None
        if (not isinstance(saved, dict) or data.get("format") != PERSIST_FORMAT
                or data.get("version") != PERSIST_VERSION):
            self._corrupt_file = True
            warn(f"{path}: not a version-{PERSIST_VERSION} {PERSIST_FORMAT} file; "
                 "using the defaults")
            return warnings
        for name, value in saved.items():
            if name not in self._index:
                warn(f"{path}: unknown parameter {name!r} ignored")
                continue
            new, problem = self.check(name, value)
            if problem is not None:
                warn(f"{path}: {name} = {value!r} {problem}; keeping {format_value(self.get(name))}")
                continue
            self._values[self._index[name]] = new
        return warnings

    def snapshot(self) -> dict[str, float | int]:
        """The values that differ from their defaults, as saved (INT32 as int)."""
        return {p.name: (int(v) if p.is_int else v)
                for p, v in zip(self._defs, self._values) if v != p.value}

    def save(self) -> None:
        """Write the non-default values atomically: temp file + fsync + os.replace (no-op
        without ``persist_path``). OSError propagates; the store stays dirty then."""
        path = self.persist_path
        if path is None:
            self.dirty = False
            return
        path.parent.mkdir(parents=True, exist_ok=True)
        if self._corrupt_file and path.exists():
            os.replace(path, path.with_name(path.name + ".corrupt"))
        self._corrupt_file = False
        text = json.dumps({"format": PERSIST_FORMAT, "version": PERSIST_VERSION,
                           "params": self.snapshot()}, indent=1, allow_nan=False)
        write_atomic(path, text + "\n")
        self.dirty = False


# ---------------------------------------------------------------------- the parameter table
@dataclass(frozen=True)
class GainLimit:
    min: float
    max: float
    units: str
    description: str


@dataclass(frozen=True)
class AutopilotConfig:
    """config/autopilot.yaml: the settings (complete Params) and the gains' limits."""

    path: Path
    settings: tuple[Param, ...]
    gain_limits: Mapping[tuple[str, str], GainLimit] = field(default_factory=dict)


def load_autopilot_config(path: str | Path | None = None) -> AutopilotConfig:
    """Load and check ``config/autopilot.yaml`` (or ``path``): errors name the file and key."""
    path = Path(path) if path is not None else CONFIG_DIR / "autopilot.yaml"
    top = Section(load_yaml(path), path)
    settings = []
    sec = top.section("settings")
    for name in sec.data:
        settings.append(_setting(sec, str(name)))
    limits: dict[tuple[str, str], GainLimit] = {}
    gsec = top.section("gain_limits")
    for group, key, _stem, _vec in GAIN_LAYOUT:
        entry = gsec.section(group).section(key)
        lo = entry.number("min", positive=(group, key) in POSITIVE_GAINS, minimum=0.0)
        hi = entry.number("max", minimum=lo)
        limits[(group, key)] = GainLimit(lo, hi, entry.string("units", ""),
                                         entry.string("description"))
    return AutopilotConfig(path, tuple(settings), limits)


def _setting(parent: Section, name: str) -> Param:
    sec = parent.section(name)
    if len(name) > PARAM_ID_LEN:
        raise parent.fail(name, f"is longer than {PARAM_ID_LEN} characters")
    kind = sec.string("type", choices=tuple(PARAM_TYPES))
    if kind == "INT32":
        lo, hi = sec.integer("min"), sec.integer("max")
        default = sec.integer("default")
        raw_values = sec.raw("values", None)
        if raw_values is not None and (not isinstance(raw_values, list) or not all(
                isinstance(v, int) and not isinstance(v, bool) for v in raw_values)):
            raise sec.fail("values", f"must be a list of integers, got {raw_values!r}")
        values = tuple(raw_values) if raw_values is not None else None
    else:
        lo, hi = sec.number("min"), sec.number("max")
        default = sec.number("default")
        if sec.has("values"):
            raise sec.fail("values", "is only for INT32 settings")
        values = None
    reboot = sec.boolean("reboot_required", False)
    try:
        return Param(name, default, PARAM_TYPES[kind], lo, hi, sec.string("description"),
                     sec.string("units", ""), values, reboot)
    except ValueError as exc:
        raise ConfigError(f"{parent.path}: key '{parent.prefix}{name}': {exc}") from exc



def build_parameters(gains: GainSet, autopilot_cfg: AutopilotConfig | None = None,
                     overrides: Mapping[str, float] | None = None) -> list[Param]:
    """The parameter table, in a stable order: the gains (OSMC_*, OBS_ALPHA, SMC_*, PID_*, one
    per axis X/Y/Z/N for vector gains) with the gain set's values as defaults, then the
    settings of config/autopilot.yaml in file order. ``overrides`` replaces defaults (e.g.
    CTRL_TYPE and FRAME_CONFIG from the scenario) and must pass the same checks as a write."""
    cfg = autopilot_cfg if autopilot_cfg is not None else load_autopilot_config()
    params: list[Param] = []
    for group, key, stem, vec in GAIN_LAYOUT:
        lim = cfg.gain_limits[(group, key)]
        value = getattr(getattr(gains, group), key)
        values = tuple(value) if vec else (value,)
        if vec and len(values) != len(AXES):
            raise ConfigError(f"gain set '{gains.name}': {group}.{key} needs {len(AXES)} values")
        for i, v in enumerate(values):
            name = f"{stem}_{AXES[i]}" if vec else stem
            if not lim.min <= v <= lim.max:
                raise ConfigError(
                    f"gain set '{gains.name}': {group}.{key}{f'[{i}]' if vec else ''} = {v} is "
                    f"outside {name}'s range [{lim.min}, {lim.max}] "
                    f"({cfg.path}: gain_limits.{group}.{key})")
            axis = f" ({AXIS_NAMES[i]})" if vec else ""
            params.append(Param(name, v, MAV_PARAM_TYPE_REAL32, lim.min, lim.max,
                                lim.description + axis, lim.units))
    params.extend(cfg.settings)
    names = [p.name for p in params]
    assert all(len(n) <= PARAM_ID_LEN for n in names), "a parameter name exceeds 16 characters"
    dup = {n for n in names if names.count(n) > 1}
    if dup:
        raise ConfigError(f"{cfg.path}: settings repeat gain parameter names: {sorted(dup)}")
    if overrides:
        by_name = {p.name: i for i, p in enumerate(params)}
        for name, value in overrides.items():
            if name not in by_name:
                raise ConfigError(f"override for unknown parameter {name!r}")
            p = params[by_name[name]]
            problem = (p.refusal(float(value)) if isinstance(value, (int, float))
                       and not isinstance(value, bool) else "is not a number")
            if problem:
                raise ConfigError(f"override {name} = {value!r} {problem}")
            params[by_name[name]] = replace(p, value=float(value))
    return params

