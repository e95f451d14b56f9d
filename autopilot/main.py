"""The autopilot process.

    rov-autopilot --scenario helix [--sitl 127.0.0.1:4560] [--controller OSMC] [--log DIR]
                  [--thrusters hil|can|serial]
    rov-autopilot --vehicle-config /etc/osmc-rov/autopilot.yaml        (on the vehicle)

With a scenario it connects to the SITL's lockstep link, serves ground stations on UDP
14550/14540 and flies the scenario's reference with the chosen controller, its thrusters
driven through HIL_ACTUATOR_CONTROLS or through its real CAN / serial output against the SITL's
stand-ins. With a vehicle config (docs/deploy_pi.md) its sensors come from the sensor board's
UART and its thrusters are real. SIGINT or SIGTERM: zero thrust, logs written, exit 0. Exit 2 is
a configuration error, 1 a link or bus that cannot be opened.
"""
from __future__ import annotations

if __name__ == "__main__":        # started by rov-sitl: tie this process to it before the imports
    from autopilot.protocol.lifeline import attach_early
    attach_early()

import signal  # noqa: E402
import sys  # noqa: E402

if __name__ == "__main__":      # Ctrl-C (the launcher aborting) while still importing: quiet
    signal.signal(signal.SIGINT, lambda *_: sys.exit(130))

import argparse  # noqa: E402
import dataclasses  # noqa: E402
from pathlib import Path  # noqa: E402

import can  # noqa: E402

from autopilot.links.serial_sensor_link import SerialSensorLink
from autopilot.links.sim_link import SimLink
from autopilot.mavlink.gcs_link import DEFAULT_PEERS, GcsLink
from autopilot.model import load_frame
from autopilot.outputs import OUTPUTS
from autopilot.protocol.thruster_bus import OUTPUT_TYPES, load_output_config, with_overrides
from autopilot.protocol.lifeline import Lifeline, ignore_interrupts, run_child
from autopilot.runtime import RunLog, Runtime, log
from autopilot.settings import Settings, settings_from_scenario
from autopilot.vehicle_config import load_vehicle_config
from config import arguments
from config.loader import ConfigError


def output_config(args, n_thrusters: int):
    """The thruster output: config/outputs/<--output-config or --thrusters>.yaml, with the
    bus address the launcher passes (``--can-port``, ``--serial-device``) applied."""
    return with_overrides(load_output_config(args.output_config or args.thrusters, n_thrusters),
                          args)


class OpenedOutput:
    """The output driver and what it holds open (a CAN bus, a serial port), closed after the
    driver's final zero command."""

    def __init__(self, cfg, link, n_thrusters: int):
        self.driver, self.closer = OUTPUTS[cfg.type](cfg, link, n_thrusters)

    def close(self) -> None:
        if self.closer is not None:
            try:
                self.closer()
            except (OSError, ValueError):
                pass


OWN_FILES = ("autopilot.rows", "autopilot.npz", "autopilot.npz.part", "gcs.tlog")


@dataclasses.dataclass
class Plan:
    """What this run flies and where its links are: from a scenario (SITL) or the vehicle's
    own config file (the Pi)."""

    name: str
    settings: Settings
    link: object                   # SimLink (lockstep TCP) or SerialSensorLink (sensor board)
    where: str                     # the link's address, for messages
    output: object                 # HilConfig | CanConfig | SerialConfig
    n_thrusters: int
    gcs_peers: list
    gcs_bind: tuple = ("127.0.0.1", 0)
    state_dir: Path | None = None
    log_dir: Path | None = None


def plan_from_args(args) -> Plan:
    """Raises ConfigError (or ValueError) on a bad scenario, vehicle or output config."""
    peers = args.gcs_peer or DEFAULT_PEERS
    if args.vehicle_config is not None:
        vc = load_vehicle_config(args.vehicle_config)
        return Plan(str(vc.path), vc.settings,
                    SerialSensorLink(vc.sensor_device, vc.sensor_baudrate),
                    f"sensor board {vc.sensor_device}", vc.output, vc.n_thrusters,
                    args.gcs_peer or vc.gcs_peers, vc.gcs_bind,
                    args.state or vc.state_dir, args.log or vc.log_dir)
    settings = settings_from_scenario(args.scenario, args.controller)
    n_thrusters = len(load_frame(settings.frame).thrusters)
    link = SimLink(*args.sitl, local=args.sitl_local)
    return Plan(args.scenario, settings, link, link.where, output_config(args, n_thrusters),
                n_thrusters, peers, state_dir=args.state, log_dir=args.log)


def make_folders(plan: Plan) -> None:
    """Create --log and --state; ConfigError when one is a file (or /dev/null) or cannot be."""
    for option, folder in (("--log", plan.log_dir), ("--state", plan.state_dir)):
        if folder is None:
            continue
        if folder.exists() and not folder.is_dir():
            raise ConfigError(f"{option} {folder}: not a folder")
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise ConfigError(f"{option} {folder}: cannot create it ({exc.strerror})") from None


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description="osmc-rov autopilot")
    ap.add_argument("--scenario", default="helix")
    ap.add_argument("--vehicle-config", type=Path, default=None,
                    help="the vehicle's config (config/pi/autopilot.yaml): sensor board, "
                         "thrusters and ground station instead of a SITL scenario")
    ap.add_argument("--sitl", type=arguments.address, default=("127.0.0.1", 4560),
                    help="SITL lockstep address host:port")
    ap.add_argument("--sitl-local", action="store_true",
                    help="connect to the SITL's Unix-domain socket for the --sitl port (the "
                         "SITL on this machine: a faster link than TCP)")
    ap.add_argument("--controller", default=None, help="SMC, DSMC, OSMC or PID")
    ap.add_argument("--log", type=Path, default=None, help="folder for autopilot.npz and gcs.tlog")
    ap.add_argument("--no-gcs", action="store_true", help="no ground-station link")
    ap.add_argument("--gcs-peer", action="append", type=arguments.address, metavar="HOST:PORT",
                    help="send telemetry there (repeatable; default 127.0.0.1:14550 and :14540)")
    ap.add_argument("--state", type=Path, default=None,
                    help="folder where parameters, mission and home persist across runs "
                         "(params-<gains>.json, mission.json)")
    ap.add_argument("--connect-timeout", type=float, default=30.0)
    ap.add_argument("--thrusters", choices=OUTPUT_TYPES, default="hil",
                    help="thruster output: hil (HIL_ACTUATOR_CONTROLS to the SITL), can "
                         "(DroneCAN ESCs), serial (thruster board); config/outputs/NAME.yaml")
    ap.add_argument("--output-config", default=None,
                    help="config/outputs/NAME.yaml or a YAML path (default: --thrusters')")
    ap.add_argument("--can-port", type=arguments.port, default=None,
                    help="socketcand port override")
    ap.add_argument("--can-local", action="store_const", const=True, default=None,
                    help="connect to the SITL's CAN hub at its Unix-domain name for the "
                         "socketcand port (the SITL on this machine: a faster link than TCP)")
    ap.add_argument("--serial-device", default=None, help="thruster board device override")
    ap.add_argument("--spin-ms", type=float, default=0.0,
                    help="poll the SITL link this long before sleeping (faster-than-real-time "
                         "SITL; 0 on the vehicle)")
    return ap


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return run_child(lambda lifeline: _start(args, lifeline), OWN_FILES, log)


def _start(args, lifeline: Lifeline) -> int:
    try:
        plan = plan_from_args(args)
    except (ConfigError, ValueError) as exc:
        log(f"configuration error: {exc}")
        return 2
    try:
        make_folders(plan)
    except ConfigError as exc:
        log(f"configuration error: {exc}")
        return 2
    out_cfg = plan.output
    try:
        output = OpenedOutput(out_cfg, plan.link, plan.n_thrusters)
    except (OSError, ValueError, can.CanError) as exc:
        log(f"cannot open the thruster output ({type(out_cfg).__name__}): {exc}")
        return 1
    try:
        gcs = None if args.no_gcs else GcsLink(
            peers=plan.gcs_peers, bind=plan.gcs_bind, state_dir=plan.state_dir,
            tlog=plan.log_dir / "gcs.tlog" if plan.log_dir else None)
    except ValueError as exc:                   # a broken signing key file
        log(f"configuration error: {exc}")
        output.close()
        return 2
    npz = plan.log_dir / "autopilot.npz" if plan.log_dir else None
    try:
        runtime = Runtime(plan.settings, plan.link, output.driver, gcs, plan.state_dir,
                          out_cfg.status_timeout_s, out_cfg.esc_bus,
                          log=RunLog(plan.n_thrusters, npz))
    except (ConfigError, ValueError) as exc:
        log(f"configuration error: {exc}")
        output.close()
        return 2
    runtime.watch = lifeline.check
    try:
        return _fly(args, plan, runtime, output)
    finally:
        ignore_interrupts()             # a second signal must not cut the cleanup short
        runtime.log.finish(npz, keep=not (lifeline.gone_after_signal() and lifeline.owns(plan.log_dir)))
        if gcs is not None:
            gcs.close()


def _fly(args, plan: Plan, runtime: Runtime, output: OpenedOutput) -> int:
    """Connect, fly until interrupted (zero thrust on the way out)."""
    settings, link = plan.settings, plan.link
    for warning in runtime.core.warnings:
        log(f"state: {warning}")               # parameters, mission (--state)
    flying = False
    try:
        if not link.connect(args.connect_timeout):
            log(f"no {plan.where} after {args.connect_timeout:g} s")
            return 1
        flying = True
        if settings.start_armed:
            log(f"flying '{plan.name}' with {settings.controller}, estimator "
                f"{settings.estimator}")
        else:
            log(f"ready: '{plan.name}' with {settings.controller}, estimator "
                f"{settings.estimator}; disarmed, waiting for a ground station")
        runtime.run(spin_s=args.spin_ms / 1000.0)
    except KeyboardInterrupt:
        if not flying:
            return 130                          # stopped while waiting for the link
    finally:
        ignore_interrupts()
        runtime.shutdown()
        output.close()
        link.close()
        log(f"stopped after {runtime.iterations} iterations "
            f"({runtime.decoder.rejected} samples rejected, {link.bad_bytes} bad bytes)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
