"""The vehicle's own configuration (``/etc/osmc-rov/autopilot.yaml`` on the Pi, shipped as
``config/pi/autopilot.yaml``): what the autopilot flies, where its sensors, thrusters and ground
stations are, and where it keeps its state. The SITL's counterpart is a scenario file.

Every key is checked at load, and an unknown key is an error (a misspelt key must not fall back
to a default on a vehicle). Relative paths (``output: can.yaml``, ``state_dir``, ``log_dir``)
are relative to the config file's folder. Addresses are ``"IPv4:port"`` literals: no name
lookups at boot, when the tether may not be up.
"""
from __future__ import annotations

import ipaddress
from dataclasses import dataclass
from pathlib import Path

from autopilot.control import CONTROLLERS
from autopilot.links.serial_sensor_link import DEFAULT_BAUDRATE
from autopilot.model import load_frame
from autopilot.protocol.thruster_bus import OutputConfig, output_from_section
from autopilot.settings import Settings
from config.loader import ConfigError, Section, config_path, load_yaml

TOP_KEYS = ("vehicle", "frame", "gains", "controller", "estimator", "home", "sensor_board",
            "output", "gcs", "state_dir", "log_dir")
HOME_KEYS = ("lat_deg", "lon_deg")
SENSOR_KEYS = ("device", "baudrate")
GCS_KEYS = ("bind", "peers")
DEFAULT_GCS_BIND = "0.0.0.0:14555"


@dataclass(frozen=True)
class VehicleConfig:
    settings: Settings
    sensor_device: str
    sensor_baudrate: int
    output: OutputConfig
    n_thrusters: int               # of the frame: what the output was validated for
    gcs_bind: tuple[str, int]
    gcs_peers: list[tuple[str, int]]
    state_dir: Path
    log_dir: Path | None
    path: Path                     # the file this came from, for log messages


def load_vehicle_config(path: str | Path) -> VehicleConfig:
    """Read and validate a vehicle config; ConfigError names the file and the key."""
    path = Path(path)
    cfg = Section(load_yaml(path), path)
    cfg.only(TOP_KEYS)
    frame = cfg.string("frame")
    try:
        n_thrusters = len(load_frame(frame).thrusters)
    except ConfigError as exc:
        raise cfg.fail("frame", f"names no usable frame: {exc}") from exc
    sensor = cfg.section("sensor_board")
    sensor.only(SENSOR_KEYS)
    gcs = cfg.section("gcs")
    gcs.only(GCS_KEYS)
    return VehicleConfig(
        settings=_settings(cfg, frame),
        sensor_device=_nonempty(sensor, "device"),
        sensor_baudrate=sensor.integer("baudrate", DEFAULT_BAUDRATE, minimum=9600),
        output=_output(cfg, n_thrusters),
        n_thrusters=n_thrusters,
        gcs_bind=_address(gcs, "bind", gcs.string("bind", DEFAULT_GCS_BIND), bind=True),
        gcs_peers=_peers(gcs),
        state_dir=_path(cfg, "state_dir", cfg.string("state_dir")),
        log_dir=_path(cfg, "log_dir", cfg.string("log_dir")) if cfg.has("log_dir") else None,
        path=path)


def _settings(cfg: Section, frame: str) -> Settings:
    """What the runtime flies: no scripted reference, and disarmed until a pilot arms."""
    home = cfg.section("home")
    home.only(HOME_KEYS)
    return Settings(
        vehicle=_named(cfg, "vehicle", "vehicles"), frame=frame,
        gains=_named(cfg, "gains", "gains"), controller=_controller(cfg),
        reference=None, hold_eta=None,
        # real sensors: the pass-through estimator is for the SITL's exact ones
        estimator=cfg.string("estimator", "ekf", choices=("ekf",)),
        home_lat_deg=home.number("lat_deg", minimum=-90.0, maximum=90.0),
        home_lon_deg=home.number("lon_deg", minimum=-180.0, maximum=180.0),
        start_armed=False)


def _nonempty(section: Section, key: str) -> str:
    value = section.string(key)
    if not value.strip():
        raise section.fail(key, "must not be empty")
    return value


def _named(cfg: Section, key: str, kind: str) -> str:
    """A config name under config/<kind>/ that must exist."""
    name = _nonempty(cfg, key)
    try:
        config_path(kind, name)
    except ConfigError as exc:
        raise cfg.fail(key, f"names no {kind} config: {exc}") from exc
    return name


def _controller(cfg: Section) -> str:
    name = cfg.string("controller")
    for known in CONTROLLERS:
        if known.upper() == name.upper():
            return known
    raise cfg.fail("controller", f"must be one of {', '.join(CONTROLLERS)}, got {name!r}")


def _output(cfg: Section, n_thrusters: int) -> OutputConfig:
    """The ``output`` mapping, or the file it names; a thruster driver, never HIL."""
    value = cfg.raw("output")
    if isinstance(value, str):
        file = _path(cfg, "output", value)
        try:
            section = Section(load_yaml(file), file)
        except ConfigError as exc:
            raise cfg.fail("output", f"names a file that does not load: {exc}") from exc
    elif isinstance(value, dict):
        section = cfg.section("output")
    else:
        raise cfg.fail("output", f"must be a mapping or the name of a YAML file, got {value!r}")
    out = output_from_section(section, n_thrusters)
    if not out.on_vehicle:
        raise section.fail("type", f"is {out.type}, which drives the SITL's thrusters: on a "
                                   "vehicle use can or serial")
    return out


def _address(section: Section, key: str, text: str, bind: bool = False) -> tuple[str, int]:
    """``"192.168.2.1:14550"`` -> ("192.168.2.1", 14550). A bind may take port 0 (any) and
    0.0.0.0 (every interface); a peer needs a real host and port."""
    host, _, port = text.rpartition(":")
    try:
        addr = ipaddress.IPv4Address(host)
    except ValueError:
        addr = None
    if addr is None or not (port.isascii() and port.isdigit()):
        raise section.fail(key, f"must be \"IPv4:port\" such as 192.168.2.1:14550, got {text!r}")
    number = int(port)
    if not (0 if bind else 1) <= number <= 65535:
        raise section.fail(key, f"has a port out of range in {text!r}")
    if not bind and (addr.is_unspecified or addr.is_multicast):
        raise section.fail(key, f"must name one host to send to, got {text!r}")
    return str(addr), number


def _peers(gcs: Section) -> list[tuple[str, int]]:
    """Where telemetry goes from the start (others are answered once they speak)."""
    value = gcs.raw("peers")
    if not isinstance(value, list):
        raise gcs.fail("peers", f"must be a list of \"IPv4:port\" strings, got {value!r}")
    peers = []
    for i, item in enumerate(value):
        if not isinstance(item, str):
            raise gcs.fail(f"peers[{i}]", f"must be a \"IPv4:port\" string, got {item!r}")
        peers.append(_address(gcs, f"peers[{i}]", item))
    return peers


def _path(cfg: Section, key: str, text: str) -> Path:
    """A path as written, relative to the config file's folder unless absolute."""
    if not text.strip():
        raise cfg.fail(key, "must not be an empty path")
    return Path(cfg.path).parent / text
