"""The autopilot process.

    rov-autopilot --scenario helix [--sitl 127.0.0.1:4560] [--controller OSMC] [--log DIR]

Connects to the SITL's lockstep link, serves ground stations on UDP 14550/14540, and flies the
scenario's reference with the chosen controller. SIGINT or SIGTERM: zero thrust, logs written,
exit 0.
"""
from __future__ import annotations

import argparse
import signal
import sys
from pathlib import Path

from autopilot.control import CONTROLLERS
from autopilot.mavlink.gcs_link import DEFAULT_PEERS, GcsLink
from autopilot.mavlink.sim_link import SimLink
from autopilot.outputs.hil import HilOutput
from autopilot.runtime import Runtime, Settings, log
from config.loader import ConfigError, open_config


def settings_from_scenario(name: str, controller: str | None = None) -> Settings:
    cfg = open_config("scenarios", name)
    sensors = cfg.string("sensors", "ideal")
    home = cfg.section("home", {})
    chosen = controller or cfg.string("controller", "OSMC")
    if chosen.upper() not in {c.upper() for c in CONTROLLERS}:
        raise ConfigError(f"unknown controller '{chosen}' (choose from {', '.join(CONTROLLERS)})")
    reference = cfg.string("reference", "none", choices=("helix", "comb", "hold", "none"))
    return Settings(
        vehicle=cfg.string("vehicle"), frame=cfg.string("frame", "direct4"),
        gains=cfg.string("gains"), controller=chosen,
        reference=None if reference == "none" else reference,
        hold_eta=cfg.vector("hold", 4) if cfg.has("hold") else None,
        estimator=cfg.string("estimator", "passthrough" if sensors == "ideal" else "ekf",
                             choices=("ekf", "passthrough")),
        home_lat_deg=home.number("lat_deg", 0.0), home_lon_deg=home.number("lon_deg", 0.0),
        start_armed=bool(cfg.raw("start_armed", reference != "none")))


def _address(text: str) -> tuple[str, int]:
    host, _, port = text.rpartition(":")
    return host or "127.0.0.1", int(port)


def _interrupt(*_args) -> None:
    raise KeyboardInterrupt


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="osmc-rov autopilot")
    ap.add_argument("--scenario", default="helix")
    ap.add_argument("--sitl", type=_address, default=("127.0.0.1", 4560),
                    help="SITL lockstep address host:port")
    ap.add_argument("--controller", default=None, help="SMC, DSMC, OSMC or PID")
    ap.add_argument("--log", type=Path, default=None, help="folder for autopilot.npz and gcs.tlog")
    ap.add_argument("--no-gcs", action="store_true", help="no ground-station link")
    ap.add_argument("--gcs-peer", action="append", type=_address, metavar="HOST:PORT",
                    help="send telemetry there (repeatable; default 127.0.0.1:14550 and :14540)")
    ap.add_argument("--state", type=Path, default=None,
                    help="folder where parameters persist across runs (params-<gains>.json)")
    ap.add_argument("--connect-timeout", type=float, default=30.0)
    ap.add_argument("--spin-ms", type=float, default=0.0,
                    help="poll the SITL link this long before sleeping (faster-than-real-time "
                         "SITL; 0 on the vehicle)")
    args = ap.parse_args(argv)
    try:
        settings = settings_from_scenario(args.scenario, args.controller)
    except (ConfigError, ValueError) as exc:
        log(f"configuration error: {exc}")
        return 2
    if args.log is not None:
        args.log.mkdir(parents=True, exist_ok=True)
    link = SimLink(*args.sitl)
    gcs = None if args.no_gcs else GcsLink(peers=args.gcs_peer or DEFAULT_PEERS,
                                           tlog=args.log / "gcs.tlog" if args.log else None)
    if args.state is not None:
        args.state.mkdir(parents=True, exist_ok=True)
    try:
        runtime = Runtime(settings, link, None, gcs, args.state)
    except (ConfigError, ValueError) as exc:
        log(f"configuration error: {exc}")
        return 2
    runtime.output = HilOutput(link, len(runtime.pipeline.frame.thrusters))
    for warning in runtime.services.warnings:
        log(f"parameters: {warning}")
    signal.signal(signal.SIGTERM, _interrupt)
    signal.signal(signal.SIGINT, signal.default_int_handler)   # even if started with it ignored
    if not link.connect(args.connect_timeout):
        log(f"no SITL at {args.sitl[0]}:{args.sitl[1]} after {args.connect_timeout:g} s")
        return 1
    if settings.start_armed:
        log(f"flying '{args.scenario}' with {settings.controller}, estimator {settings.estimator}")
    else:
        log(f"ready: '{args.scenario}' with {settings.controller}, estimator "
            f"{settings.estimator}; disarmed, waiting for a ground station")
    try:
        runtime.run(spin_s=args.spin_ms / 1000.0)
    except KeyboardInterrupt:
        pass
    finally:
        runtime.shutdown()
        if args.log is not None and runtime.log.rows:
            runtime.log.save(args.log / "autopilot.npz", len(runtime.pipeline.frame.thrusters))
        if gcs is not None:
            gcs.close()
        link.close()
        log(f"stopped after {runtime.iterations} iterations "
            f"({runtime.decoder.rejected} samples rejected, {link.bad_bytes} bad bytes)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
