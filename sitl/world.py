"""The simulated world and its side of a lockstep tick, without a link.

``World``: plant, current, disturbance, thrusters and sensors (with the scenario's fault
wrappers) stepped at the physics rate. ``WorldTicks``: what the SITL does each control tick
around the exchange with the autopilot: the tick's bundle of sensor messages (the truth and the
sensor board's status at 10 Hz, the scenario's faults applied at their times), then the world
advanced under the tick's commands; ``TickLog`` keeps each tick's truth. ``sitl.lockstep.Lockstep``
sends the bundle over TCP and waits for the answer; ``campaign.runner`` hands the same bytes to
the autopilot in one process. No clock here, and no I/O but ``TickLog``'s row file when it is
given one: a fault that needs the wall clock (``sensor_link_silent``) is handed to
``on_link_silent``, the caller's.
"""
from __future__ import annotations

import math
import sys
from pathlib import Path
from typing import Any, Final, Sequence

from autopilot.messages import EnclosureSample
from autopilot.model import load_frame, load_vehicle
from autopilot.protocol.lifeline import write_line
from autopilot.protocol.row_log import RowWriter, stream_path
from autopilot.protocol.sitl_link import SensorEncoder, encode_bundle
from config.loader import Section, merged, open_config
from sitl.environment import OceanCurrent
from sitl.plant import Plant
from sitl.scenario import HOUSING_C, HOUSING_PA, Scenario, steps_per_tick
from sitl.sensor_faults import SensorFaults
from sitl.sensors import SensorSuite, Truth
from sitl.thrusters import ThrusterArray
from sitl.world_faults import WORLD_FAULT_KINDS, describe, environment_with_faults

POWER_RATE_HZ: Final = 10.0          # BATTERY_STATUS: the power module (sitl/power.py)
TRUTH_RATE_HZ: Final = 10.0   # HIL_STATE_QUATERNION for GCS and the tlog (pymap3d: ~0.2 ms each)


def log(msg: str) -> None:
    write_line(sys.stderr, f"[sitl] {msg}")


class World:
    """Plant, environment, thrusters and sensors stepped at the physics rate (no I/O)."""

    def __init__(self, scenario: Scenario, control_rate_hz: float):
        vehicle = load_vehicle(scenario.vehicle)
        self.scenario = scenario
        self.dt = scenario.dt_s
        self.plant = Plant(vehicle.scaled(scenario.mismatch) if scenario.mismatch else vehicle,
                           scenario.dt_s, scenario.eta0, scenario.nu_r0, scenario.tau_limit,
                           surface=scenario.surface)
        self.current, self.tau_d = environment_with_faults(
            OceanCurrent(scenario.current, scenario.seed), scenario.disturbance, scenario.faults)
        self.thrusters = ThrusterArray(load_frame(scenario.frame))
        base = open_config("sensors", scenario.sensors)
        sensor_cfg = Section(merged(dict(base.data), scenario.sensor_overrides), base.path)
        self.sensors = SensorSuite.from_config(sensor_cfg, scenario.seed + 1,
                                               imu_rate_hz=control_rate_hz)
        env = self.sensors.cfg.environment
        self.sensor_faults = SensorFaults(scenario.faults,
                                          env.water_density_kgm3 * env.gravity_mps2)
        self.steps_per_tick = steps_per_tick(control_rate_hz, scenario.dt_s)
        self.step_count = 0
        self.time_s = 0.0
        self.current.advance(0.0)
        self.tau = (0.0, 0.0, 0.0, 0.0)

    def _accel_ned(self) -> tuple[float, float, float]:
        """d/dt (J(psi) nu_r + v_c) with the plant's mean nu_r' over the last step (the current's
        own rate, a few mm/s^2 of Gauss-Markov, is left out)."""
        x, (du, dv, dw, _) = self.plant.x, self.plant.nu_r_dot
        c, s, r = math.cos(x[3]), math.sin(x[3]), x[7]
        return (r * (-s * x[4] - c * x[5]) + c * du - s * dv,
                r * (c * x[4] - s * x[5]) + s * du + c * dv, dw)

    def truth(self) -> Truth:
        vc = self.current.velocity_ned
        x = self.plant.x
        return Truth(self.time_s, x[0:4], self.plant.nu(vc), x[4:8], self._accel_ned(), vc)

    def sample(self) -> list:
        samples = self.sensors.sample(self.truth())
        return self.sensor_faults.apply(samples) if self.sensor_faults else samples

    def advance(self, commands) -> list:
        """Integrate one tick under ``commands``; the sensor samples that came due, in order."""
        samples: list = []
        dt = self.dt
        commands = tuple(commands)          # held over the tick: converted once, not per step
        thrusters, plant, tau_d, current = self.thrusters, self.plant, self.tau_d, self.current
        sensors = self.sensors
        for _ in range(self.steps_per_tick):
            self.tau = tau = thrusters.step(commands, dt)
            plant.step(tau, tau_d(self.time_s), current.velocity_ned)
            self.step_count += 1
            self.time_s = self.step_count * dt
            current.advance(self.time_s)
            if self.time_s >= sensors.next_due_s:   # build the truth only when sampled
                samples.extend(self.sample())
        return samples


def _refuse_link_silence(t: float, for_s: float) -> None:
    raise RuntimeError(f"sensor_link_silent at t = {t:g} s needs a link to fall silent")


class TickLog:
    """Per-tick truth and actuation, streamed to ``DIR/sitl.rows`` while the run goes and
    assembled into ``sitl.npz`` at the end (autopilot/protocol/row_log.py); with no folder
    nothing is kept (memory stays flat either way)."""

    def __init__(self, n_thrusters: int, path: Path | None = None) -> None:
        self.n = n_thrusters
        self.count = 0
        self.writer: Any = (RowWriter(stream_path(path), self.names()) if path is not None
                            else None)

    def names(self) -> list[str]:
        return (["t", "x", "y", "z", "psi", "u", "v", "w", "r", "u_r", "v_r", "w_r", "r_r",
                 "vc_n", "vc_e", "vc_d", "X", "Y", "Z", "N"]
                + [f"f{i}" for i in range(self.n)] + [f"cmd{i}" for i in range(self.n)])

    def state(self, world: World) -> tuple | None:
        """The tick's row but its commands: the truth and the actuation as the tick starts
        (None when nothing is kept)."""
        if self.writer is None:
            return None
        p = world.plant
        vc = world.current.velocity_ned
        x = p.x
        return (world.time_s, *x[0:4], *p.nu(vc), *x[4:8], *vc, *world.tau,
                *world.thrusters.thrust_n)

    def add(self, world: World, commands: Sequence[float], state: tuple | None = None) -> None:
        """The tick's row: ``state`` (``state(world)`` taken earlier in the tick, else now)
        and ``commands``."""
        self.count += 1
        if self.writer is None:
            return
        row = state if state is not None else self.state(world)
        assert row is not None          # a writer: state() gives the row
        self.writer.add((*row, *commands))

    def finish(self, path: Path | None, keep: bool = True) -> None:
        """Assemble the stream into ``path`` (when it holds rows and ``keep``), else drop it."""
        if self.writer is not None:
            self.writer.finish(path, keep)


class WorldTicks:
    """The SITL's side of each lockstep tick: ``bundle()`` (the bytes to send, the tick's time
    in us), then ``advance(commands)``. ``mav`` encodes (pymavlink's MAVLink object), ``port``
    is the thrusters' command source (sitl/thruster_ports.py), ``tick_log`` gets each tick's
    truth and commands (``add(world, commands)``)."""

    def __init__(self, world: World, mav, port, tick_log: TickLog,
                 on_link_silent=_refuse_link_silence) -> None:
        self.world = world
        self.port = port
        self.log = tick_log
        self.on_link_silent = on_link_silent
        self.enc = SensorEncoder(mav, world.scenario.home_lat_deg, world.scenario.home_lon_deg)
        self.faults = list(world.scenario.thruster_faults)
        self.scenario_faults = list(world.scenario.faults)
        self.wet_until = -math.inf                 # the leak detector reads wet before this
        self.enclosure = EnclosureSample(HOUSING_PA, HOUSING_C)   # the electronics housing
        self.samples: list | None = None           # the first tick's: sampled when it is sent
        self._row: tuple | None = None             # this tick's log row but its commands
        self.next_truth = self.next_power = 0.0

    def bundle(self) -> tuple[bytes, int]:
        """The tick's messages (board status, truth, fixes and DVL, HIL_SENSOR last) and its
        time in us; the faults due at the tick applied after it is encoded."""
        world = self.world
        t = world.time_s
        if self.samples is None:
            self.samples = world.sample()
        bundle, imu = encode_bundle(self.enc, self.samples, world.plant.x[2])
        if t >= self.next_truth - 1e-9:
            x = world.plant.x
            bundle = self.enc.truth(t, x[0:4], world.plant.nu(world.current.velocity_ned)) + bundle
            self.next_truth += 1.0 / TRUTH_RATE_HZ
        if t >= self.next_power - 1e-9:
            bundle = self.board_status(t) + bundle
            self.next_power += 1.0 / POWER_RATE_HZ
        self.apply_faults(t)
        return bundle, int(round(imu.time_s * 1e6))

    def while_waiting(self) -> None:
        """What the tick needs no commands for, done while the autopilot computes them: the
        state part of the tick's log row (the world stands still until ``advance``)."""
        self._row = self.log.state(self.world)

    def advance(self, commands) -> None:
        """Log the tick, integrate it under ``commands``, keep the samples that came due."""
        world = self.world
        t = world.time_s
        row, self._row = self._row, None
        self.log.add(world, commands, row)
        self.samples = world.advance(commands)
        self.port.after_tick(world.time_s, world.time_s - t)

    def apply_faults(self, t: float) -> None:
        while self.faults and self.faults[0].at_s <= t + 1e-9:
            self._thruster_fault(t, self.faults.pop(0))
        while self.scenario_faults and self.scenario_faults[0].at_s <= t + 1e-9:
            f = self.scenario_faults.pop(0)
            if f.kind == "sensor_link_silent":
                self.on_link_silent(t, f.for_s)
            elif f.kind in ("over_temperature", "over_pressure"):
                self._enclosure_fault(t, f)
            elif f.kind == "leak":
                self.wet_until = t + f.for_s if f.for_s > 0 else math.inf
                log(f"t = {t:.3f} s: leak ({f.for_s:g} s)")
            elif f.kind == "battery_sag":
                if getattr(self.port, "power", None) is not None:
                    self.port.power.sag_v += f.volts
                    log(f"t = {t:.3f} s: battery sags by {f.volts:g} V")
            elif f.kind in WORLD_FAULT_KINDS:         # the World applies them by sample time
                log(f"t = {t:.3f} s: {describe(f)}")
            # gcs_silent, pilot_silent: the launcher's ground station (sitl/launcher.py)

    def _thruster_fault(self, t: float, f) -> None:
        name = self.world.thrusters.frame.thrusters[f.thruster].name
        if f.kind == "stuck":                      # in the plant: the same on every path
            self.world.thrusters.stick(f.thruster, f.command)
            log(f"t = {t:.3f} s: thruster index {f.thruster} ({name}) stuck at {f.command:g}")
        else:
            self.port.fail(f.thruster, f.kind)
            log(f"t = {t:.3f} s: thruster index {f.thruster} ({name}) ESC {f.kind}")

    def _enclosure_fault(self, t: float, f) -> None:
        e = self.enclosure
        if f.kind == "over_temperature":
            self.enclosure = EnclosureSample(e.pressure_pa, f.celsius)
        else:
            self.enclosure = EnclosureSample(f.pascal, e.temperature_c)
        log(f"t = {t:.3f} s: housing at {self.enclosure.temperature_c:g} C, "
            f"{self.enclosure.pressure_pa:g} Pa")

    def board_status(self, t: float) -> bytes:
        """The sensor board's power module, leak detector and housing barometer
        (docs/sitl_protocol.md)."""
        out = self.enc.leak(t < self.wet_until, t) + self.enc.enclosure(self.enclosure, t)
        if getattr(self.port, "power", None) is not None:
            out = self.enc.power(self.port.power.sample()) + out
        return out
