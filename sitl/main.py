"""The simulator process: plant + current + disturbance + thrusters + sensors, in lockstep.

    rov-sitl-sim --scenario helix [--port 4560] [--speedup max|X] [--log DIR]
                 [--thrusters hil|can|serial] [--can-port N]
                 [--serial-link local|pty]

Each tick (1 / control rate) the SITL sends the sensor samples that came due, then HIL_SENSOR
stamped with the tick time, and waits for the autopilot's HIL_ACTUATOR_CONTROLS echoing that
time; only then does it integrate the physics over the tick (DESIGN 1). A run is therefore
deterministic for a seed, as fast as the two processes allow (``--speedup max``) or paced to
the wall clock. A silent autopilot is waited for (and reported); a new connection re-syncs at
the current tick; after ``--give-up`` seconds without an autopilot the SITL exits (code 3).
With ``--thrusters can`` or ``serial`` the commands come from simulated ESCs on a CAN bus or a
thruster board on a pty, matched to the tick by the sequence number the echo names
(sitl/thruster_ports.py, docs/sitl_protocol.md).
"""
from __future__ import annotations

if __name__ == "__main__":        # started by rov-sitl: tie this process to it before the imports
    from autopilot.protocol.lifeline import attach_early
    attach_early()

import argparse
import json
import sys
import time
from pathlib import Path

from sitl.link import LockstepServer
from sitl.lockstep import Lockstep
from sitl.scenario import load_scenario
from sitl.thruster_board import SERIAL_LINK, SERIAL_LINK_HELP, SERIAL_LINKS
from sitl.thruster_ports import PORTS, THRUSTER_TYPES
from sitl.world import TickLog, World, log
from autopilot.protocol.lifeline import Lifeline, ignore_interrupts, run_child, write_line
from config import arguments
from config.loader import ConfigError

OWN_FILES = ("sitl.rows", "sitl.npz", "sitl.npz.part")   # what this process writes in --log


def parse_speedup(text: str) -> float | None:
    if text == "max":
        return None
    value = float(text)
    if not value > 0:
        raise argparse.ArgumentTypeError("speedup must be > 0 or 'max'")
    return value


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="osmc-rov simulator (lockstep MAVLink over TCP)")
    ap.add_argument("--scenario", default="helix")
    ap.add_argument("--port", type=arguments.port, default=4560,
                    help="TCP port to listen on (127.0.0.1)")
    ap.add_argument("--speedup", type=parse_speedup, default=None, help="X or max (default)")
    ap.add_argument("--duration", type=arguments.positive, default=None,
                    help="seconds of simulated time")
    ap.add_argument("--rate", type=arguments.positive, default=None,
                    help="control (lockstep) rate, Hz")
    ap.add_argument("--log", type=Path, default=None, help="folder for sitl.npz")
    ap.add_argument("--give-up", type=float, default=30.0,
                    help="exit after this many seconds without an autopilot (0: wait forever)")
    ap.add_argument("--thrusters", choices=THRUSTER_TYPES, default="hil",
                    help="hil: commands in HIL_ACTUATOR_CONTROLS; can: DroneCAN ESCs on a "
                         "socketcand bus on 127.0.0.1; serial: a thruster board (--serial-link)")
    ap.add_argument("--serial-link", choices=SERIAL_LINKS, default=SERIAL_LINK,
                    help=SERIAL_LINK_HELP)
    ap.add_argument("--can-config", default="can", help="config/outputs/NAME.yaml (ESC wiring)")
    ap.add_argument("--can-port", type=arguments.port, default=0,
                    help="TCP port of the CAN bus (0: a free one)")
    args = ap.parse_args(argv)
    return run_child(lambda lifeline: _serve(args, lifeline), OWN_FILES, log)


def _serve(args, lifeline: Lifeline) -> int:
    try:
        scenario = load_scenario(args.scenario)
        rate = args.rate or scenario.control_rate_hz
        world = World(scenario, rate)
        port = make_port(args, world)
    except (ConfigError, ValueError, OSError) as exc:
        log(f"configuration error: {exc}")
        return 2
    try:
        server = LockstepServer(port=args.port)
    except OSError as exc:                      # busy, or not ours to bind
        log(f"cannot listen on tcp 127.0.0.1:{args.port}: {exc.strerror or exc}")
        return 1
    # the launcher reads this line: the lockstep port, then where the thrusters listen
    tell_launcher(f"SITL_PORT {server.port} {args.thrusters} {getattr(port, 'address', '-')}")
    duration = args.duration or scenario.duration_s
    loop = Lockstep(world, server, args.speedup, args.give_up, duration, port,
                    TickLog(len(world.thrusters.thrust_n), args.log and args.log / "sitl.npz"))
    loop.watch = lifeline.check
    wall0 = time.monotonic()
    code = 130
    try:
        code = loop.run()
    except KeyboardInterrupt:
        log("launcher gone" if lifeline.gone else "interrupted")
    finally:
        ignore_interrupts()               # a second signal must not cut the cleanup short
        server.close()
        port.close()
        wall = time.monotonic() - (loop.first_reply or wall0)
        loop.log.finish(args.log and args.log / "sitl.npz",
                        keep=not (lifeline.gone_after_signal() and lifeline.owns(args.log)))
        log(f"{loop.ticks} ticks, {world.time_s:.2f} s simulated in {wall:.2f} s wall "
            f"(x{world.time_s / max(wall, 1e-9):.1f})")
        done = {"ticks": loop.ticks, "sim_time_s": world.time_s, "loop_wall_s": wall,
                "stalls": loop.stalls, "connections": server.connections, "exit": code,
                "thrusters": args.thrusters, **loop.link_figures()}
        tell_launcher("SITL_DONE " + json.dumps(done))
    return code


def tell_launcher(line: str) -> None:
    """A line on stdout for the launcher (nowhere once it is gone)."""
    write_line(sys.stdout, line)


def make_port(args, world: World):
    """The thrusters' command source for ``--thrusters``."""
    for f in world.scenario.thruster_faults:
        if f.thruster >= world.thrusters.count:
            raise ConfigError(f"thruster_faults: thruster {f.thruster} is not in the frame "
                              f"({world.thrusters.count} thrusters)")
    return PORTS[args.thrusters](world.thrusters, world.scenario.battery, args)


if __name__ == "__main__":
    sys.exit(main())
