"""YAML configuration (shared by autopilot/ and sitl/): loading and validation with errors that name the file and the key.

Every gain, limit and geometry is data under ``config/``. Loaders call the ``number`` /
``vec4`` / ``section`` helpers so that a missing, non-numeric or out-of-range value fails at
load with a message such as ``config/vehicles/lingrui.yaml: key 'mass_kg' is missing``.
"""
from __future__ import annotations

import copy
import difflib
import math
import re
from pathlib import Path
from typing import Any, Mapping

import yaml

from config import CONFIG_DIR


class ConfigError(ValueError):
    """A configuration file is missing, malformed, or holds an invalid value."""


class Yaml12Loader(yaml.SafeLoader):
    """PyYAML's safe loader (YAML 1.1) with YAML 1.2's floats: ``1.0e9`` and ``1e9`` are
    numbers (1.1 wants a sign in the exponent and reads them as strings)."""


Yaml12Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
                 |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
                 |[-+]?\.[0-9_]+(?:[eE][-+]?[0-9]+)?
                 |[-+]?\.(?:inf|Inf|INF)
                 |\.(?:nan|NaN|NAN))$""", re.X),
    list("-+0123456789."))


_PARSED: dict[tuple, dict] = {}      # (path, mtime, size) -> mapping: a campaign worker's
                                     # runs re-read the same dozen files (0.3 s of parsing a run)


def load_yaml(path: str | Path) -> dict:
    """Read one YAML mapping; a missing file or a non-mapping document is a ConfigError. A file
    unchanged since it was last read is not parsed again (the caller gets its own copy)."""
    path = Path(path)
    try:
        st = path.stat()
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read ({exc.strerror})") from exc
    stamp = (str(path.resolve()), st.st_mtime_ns, st.st_size)
    if stamp not in _PARSED:
        _PARSED[stamp] = _parse_yaml(path)
    return copy.deepcopy(_PARSED[stamp])


def _parse_yaml(path: Path) -> dict:
    try:
        text = path.read_text()
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read ({exc.strerror})") from exc
    try:
        data = yaml.load(text, Loader=Yaml12Loader)
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML ({exc})") from exc
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping at the top level")
    return data


def merged(base: dict, overrides: dict) -> dict:
    """``base`` with ``overrides`` applied key by key, nested mappings merged (not replaced)."""
    out = dict(base)
    for key, value in overrides.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = merged(out[key], value)
        else:
            out[key] = value
    return out


def config_path(kind: str, name: str) -> Path:
    """``config_path('vehicles', 'lingrui')`` -> config/vehicles/lingrui.yaml; a path passes through."""
    candidate = Path(name)
    if candidate.suffix in (".yaml", ".yml") and candidate.exists():
        return candidate
    path = CONFIG_DIR / kind / f"{name}.yaml"
    if not path.exists():
        known = sorted(p.stem for p in (CONFIG_DIR / kind).glob("*.yaml"))
        raise ConfigError(f"{path}: no {kind} config named '{name}' (known: {', '.join(known)})")
    return path


class Section:
    """A mapping read from ``path`` at ``prefix``: typed getters raise ConfigError naming the key."""

    def __init__(self, data: Mapping[str, Any], path: str | Path, prefix: str = ""):
        self.data = data
        self.path = path
        self.prefix = prefix

    def _key(self, key: str) -> str:
        return f"{self.prefix}{key}"

    def fail(self, key: str, problem: str) -> ConfigError:
        return ConfigError(f"{self.path}: key '{self._key(key)}' {problem}")

    def has(self, key: str) -> bool:
        return key in self.data and self.data[key] is not None

    def raw(self, key: str, default: Any = ...) -> Any:
        if key not in self.data:
            if default is ...:
                raise self.fail(key, "is missing")
            return default
        return self.data[key]

    def section(self, key: str, default: Any = ...) -> "Section":
        value = self.raw(key, default)
        if value is None:
            value = {}
        if not isinstance(value, Mapping):
            raise self.fail(key, f"must be a mapping, got {type(value).__name__}")
        return Section(value, self.path, self._key(key) + ".")

    def mappings(self, key: str, what: str) -> list["Section"]:
        """The list of mappings under ``key`` (none when absent), each as a Section whose
        errors name ``key[i]``; ``what`` describes one entry, e.g. "{t_s, speed_mps}"."""
        items = self.raw(key, [])
        if not isinstance(items, list):
            raise self.fail(key, f"must be a list of {what}")
        out = []
        for i, item in enumerate(items):
            if not isinstance(item, dict):
                raise self.fail(f"{key}[{i}]", f"must be a mapping {what}")
            out.append(Section(item, self.path, f"{self.prefix}{key}[{i}]."))
        return out

    def number(self, key: str, default: Any = ..., *, minimum: float | None = None,
               maximum: float | None = None, positive: bool = False) -> float:
        return self._check_number(key, self.raw(key, default), minimum, maximum, positive)

    def _check_number(self, key: str, value: Any, minimum, maximum, positive) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.fail(key, f"must be a number, got {value!r}")
        value = float(value)
        if not math.isfinite(value):
            raise self.fail(key, f"must be finite, got {value!r}")
        if positive and value <= 0.0:
            raise self.fail(key, f"must be > 0, got {value!r}")
        if minimum is not None and value < minimum:
            raise self.fail(key, f"must be >= {minimum}, got {value!r}")
        if maximum is not None and value > maximum:
            raise self.fail(key, f"must be <= {maximum}, got {value!r}")
        return value

    def vector(self, key: str, length: int, default: Any = ..., *, positive: bool = False,
               minimum: float | None = None) -> tuple[float, ...]:
        """A list of ``length`` numbers; a scalar is broadcast to every axis."""
        value = self.raw(key, default)
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            value = [value] * length
        if not isinstance(value, (list, tuple)) or len(value) != length:
            raise self.fail(key, f"must be a number or a list of {length} numbers, got {value!r}")
        return tuple(self._check_number(f"{key}[{i}]", v, minimum, None, positive)
                     for i, v in enumerate(value))

    def string(self, key: str, default: Any = ..., choices: tuple[str, ...] | None = None) -> str:
        value = self.raw(key, default)
        if not isinstance(value, str):
            raise self.fail(key, f"must be a string, got {value!r}")
        if choices is not None and value not in choices:
            raise self.fail(key, f"must be one of {', '.join(choices)}, got {value!r}")
        return value

    def only(self, allowed: tuple[str, ...], what: str = "a known key") -> None:
        """Refuse a key not in ``allowed`` (a misspelt key must not fall back to a default)."""
        for key in self.data:
            if key not in allowed:
                near = difflib.get_close_matches(str(key), allowed, n=1)
                hint = f"did you mean '{self._key(near[0])}'? " if near else ""
                raise self.fail(str(key), f"is not {what} ({hint}known: {', '.join(allowed)})")

    def boolean(self, key: str, default: Any = ...) -> bool:
        value = self.raw(key, default)
        if not isinstance(value, bool):
            raise self.fail(key, f"must be true or false, got {value!r}")
        return value

    def integer(self, key: str, default: Any = ..., *, minimum: int | None = None) -> int:
        value = self.raw(key, default)
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.fail(key, f"must be an integer, got {value!r}")
        if minimum is not None and value < minimum:
            raise self.fail(key, f"must be >= {minimum}, got {value!r}")
        return value


def open_config(kind: str, name: str) -> Section:
    """Load ``config/<kind>/<name>.yaml`` (or a YAML path) as a top-level Section."""
    path = config_path(kind, name)
    return Section(load_yaml(path), path)
