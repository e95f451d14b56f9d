"""``rov-run``: the world and the autopilot's real pipeline stepped in one process, no sockets.

    rov-run SCENARIO [--duration S] [--controller OSMC] [--json]
    python -m campaign.runner SCENARIO ...

The same run as ``rov-sitl --scenario SCENARIO --thrusters hil``, tick for tick: the SITL's
side (``sitl.world.WorldTicks``: sensors, faults, the tick's bundle encoded by
``SensorEncoder``) hands its bytes to pymavlink's parser on the autopilot's side, each message
goes to ``autopilot.runtime.Runtime.handle`` (the decoder, sensor health, estimator, vehicle
core, guidance, controller, allocation: the real classes), whose ``HilOutput`` answers with a
HIL_ACTUATOR_CONTROLS parsed on the SITL's side again; its commands advance the world. No
ground station, no clock in the stepping (the Runtime's tick clock is the simulated time; the
wall clock only measures the run's cost), no sleep. The figures are ``rov-sitl --json``'s
(``sitl.launcher.joined_figures``). Fault kinds that need the wall clock or a second process
(``sensor_link_silent``, ``gcs_silent``, ``pilot_silent``) are refused: run them with rov-sitl.
"""
from __future__ import annotations

import argparse
import json
import sys
import time

from autopilot.links.sim_link import AUTOPILOT_COMPID, AUTOPILOT_SYSID
from autopilot.model import load_frame
from autopilot.outputs.hil import HilOutput
from autopilot.protocol.sitl_link import SITL_COMPID, SITL_SYSID
from autopilot.protocol.thruster_bus import load_output_config
from autopilot.protocol.transport import new_parser
from autopilot.runtime import Runtime
from autopilot.settings import settings_from_scenario
from campaign.lockstep import FigureRows, MemoryLink, MemoryLockstep, SimClock, TruthRows
from config import arguments
from config.loader import ConfigError
from sitl.hil_port import HilPort
from sitl.launcher import joined_figures, run_times
from sitl.scenario import Scenario, load_scenario
from sitl.world import World, WorldTicks

REFUSED_KINDS = {
    "sensor_link_silent": "a sensor link silent for wall seconds",
    "gcs_silent": "a scripted ground station in the launcher",
    "pilot_silent": "a scripted ground station in the launcher"}


class Refused(ValueError):
    """A scenario the in-process runner cannot fly (its message says why, in one line)."""


def check_scenario(scenario: Scenario) -> None:
    """Raise ``Refused`` for a fault this runner cannot apply."""
    for f in scenario.faults:
        if f.kind in REFUSED_KINDS:
            raise Refused(f"{scenario.name}: the in-process runner refuses the {f.kind} fault "
                          f"(it needs {REFUSED_KINDS[f.kind]}): run it with rov-sitl")


class InProcessRun:
    """One run: the world, the autopilot's Runtime and the bytes between them."""

    def __init__(self, name: str, duration_s: float | None = None,
                 controller: str | None = None, overrides: dict | None = None):
        self.scenario = load_scenario(name, overrides)
        check_scenario(self.scenario)
        self.name = name
        self.duration_s = duration_s or self.scenario.duration_s
        rate = self.scenario.control_rate_hz
        self.world = World(self.scenario, rate)
        self.port = HilPort(self.world.thrusters, self.scenario.battery)
        self.truth_log = TruthRows(self.world.thrusters.count)
        self.sitl_mav = new_parser(SITL_SYSID, SITL_COMPID)
        self.ticker = WorldTicks(self.world, self.sitl_mav, self.port, self.truth_log)
        self.settings = settings_from_scenario(name, controller, overrides)
        n = len(load_frame(self.settings.frame).thrusters)
        out_cfg = load_output_config("hil", n)
        self.link = MemoryLink(AUTOPILOT_SYSID, AUTOPILOT_COMPID)
        self.ap_log = FigureRows(n)
        self.runtime = Runtime(self.settings, self.link, HilOutput(self.link, n), None, None,
                               out_cfg.status_timeout_s, out_cfg.esc_bus, log=self.ap_log)
        self.runtime.clock = SimClock(self.world)      # no wall clock in the stepping
        self.lockstep = MemoryLockstep(self.ticker, self.runtime, self.port, self.link,
                                       new_parser(AUTOPILOT_SYSID, AUTOPILOT_COMPID),
                                       self.sitl_mav)

    @property
    def ticks(self) -> int:
        return self.lockstep.ticks

    @property
    def bad_bytes(self) -> int:
        return self.lockstep.bad_bytes

    def tick(self) -> None:
        """One lockstep tick (campaign/lockstep.py)."""
        self.lockstep.tick()

    def run(self) -> dict:
        """Fly to the end; the run's figures (``rov-sitl --json``'s keys)."""
        start = time.perf_counter()
        self.lockstep.run_until(self.duration_s)
        wall = time.perf_counter() - start
        self.runtime.shutdown()
        truth = self.truth_log.columns()
        ap = self.ap_log.columns()
        out = {"scenario": self.name, "thrusters": "hil", "runner": "in-process",
               "controller": self.settings.controller,
               "control_rate_hz": self.scenario.control_rate_hz,
               **run_times(truth, self.scenario.control_rate_hz, wall),
               "ticks": self.ticks, "bad_bytes": self.bad_bytes,
               "samples_rejected": self.runtime.decoder.rejected}
        if self.ticker.enc.clipped:
            out["wire_clipped"] = self.ticker.enc.clipped
        out.update(joined_figures(truth, ap))
        return out


def run(name: str, duration_s: float | None = None, controller: str | None = None,
        overrides: dict | None = None) -> dict:
    """The figures of ``name`` (``overrides``: dotted scenario keys, as a campaign varies them)
    flown in process (raises ``Refused``, ``ConfigError``)."""
    return InProcessRun(name, duration_s, controller, overrides).run()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="osmc-rov: world and autopilot in one process")
    ap.add_argument("scenario", help="config/scenarios/NAME.yaml (faults/NAME for a fault)")
    ap.add_argument("--duration", type=arguments.positive, default=None,
                    help="simulated seconds (default: the scenario's)")
    ap.add_argument("--controller", default=None, help="SMC, DSMC, OSMC or PID")
    ap.add_argument("--json", action="store_true", help="print the run's figures as JSON")
    args = ap.parse_args(argv)
    try:
        result = run(args.scenario, args.duration, args.controller)
    except (Refused, ConfigError, ValueError) as exc:
        print(f"[rov-run] error: {exc}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(result, indent=1))
    else:
        print(f"[rov-run] {result['scenario']} with {result['controller']}: RMSE "
              f"{result['rmse_m']} m, {result['real_time_factor']:.1f}x real time",
              file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
