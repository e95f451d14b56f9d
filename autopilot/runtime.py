"""The autopilot loop (DESIGN 4): sensor input -> estimator -> guidance -> controller ->
allocation -> output. It owns all I/O; the stages are pure.

Time is the sensor time: one iteration runs on each HIL_SENSOR (the IMU sample that closes a
lockstep tick), after the fixes and DVL samples that came with it. The wall clock is read only
to measure the iteration's cost, for the ground-station protocols' timeouts, and to notice
that no sensor data comes at all (then: zero thrust, and a HEARTBEAT kept going without ticks).
Each tick also reads the thruster output's ESC feedback (after its command is sent, off the
path from sensor to command; the next tick acts on it) and re-allocates around a thruster that
went silent or faulted.
"""
from __future__ import annotations

import math
import select
import sys
import time
from pathlib import Path
from typing import Any, Final

from autopilot.allocation import Allocator
from autopilot.control import load_gains, make_controller
from autopilot.estimation import make_estimator
from autopilot.estimation.sensor_health import SensorHealth
from autopilot.guidance.trajectory import make_reference
from autopilot.messages import (DepthSample, DvlVelocity, EnclosureSample, ImuSample,
                                LeakSample, PositionFix, PowerSample, RangeSample)
from autopilot.protocol.transport import wait_readable
from autopilot.scalars import isfinite
from autopilot.core.vehicle import Vehicle
from autopilot.core.vehicle_core import GroundInput, Setpoint, Text, VehicleCore
from autopilot.mavlink.surface import GcsSurface
from autopilot.model import load_frame, load_vehicle
from autopilot.protocol.lifeline import write_line
from autopilot.protocol.row_log import RowWriter, stream_path
from autopilot.protocol.sitl_link import SensorDecoder
from autopilot.settings import Settings


SENSOR_SILENT_S: Final = 1.0     # wall time without a tick before the sensor link is called silent
NO_GROUND: Final = GroundInput()  # no ground station: no sticks, no GCS heartbeat (frozen: shared)
LOAD_SPAN_S: Final = 1.0          # vehicle time over which SYS_STATUS.load is averaged


def _nothing() -> None:
    pass


def log(msg: str) -> None:
    write_line(sys.stderr, f"[autopilot] {msg}")   # /dev/null once a launcher's pipe is gone


class Pipeline:
    """The pure stages wired together: estimate, then control on a reference, then allocate."""

    def __init__(self, settings: Settings) -> None:
        self.vehicle_params = load_vehicle(settings.vehicle)
        self.frame = load_frame(settings.frame)
        self.estimator = make_estimator(settings.estimator)
        self.sensor_health = SensorHealth()
        self.controller = make_controller(settings.controller, self.vehicle_params,
                                          load_gains(settings.gains))
        self.reference = (make_reference(settings.reference, settings.hold_eta)
                          if settings.reference else None)
        self.allocator = Allocator(self.frame)
        self.estimate: Any = None          # the last Estimate (None before the first tick)
        self.ref: Any = None               # the last Reference (None in MANUAL)
        self.tau: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0)
        self.allocation: Any = None        # the last Allocation

    def measure(self, sample) -> None:
        est = self.estimator
        if isinstance(sample, DepthSample):
            est.update_depth(sample)
        elif isinstance(sample, PositionFix):
            est.update_position(sample)
        elif isinstance(sample, DvlVelocity):
            est.update_dvl(sample)

    def estimate_step(self, imu: ImuSample, pending: list):
        """Screen the samples (what is lost or frozen is not fused), predict to the IMU time,
        then apply the measurements that came with it."""
        imu, pending = self.sensor_health.screen(imu, pending)
        self.estimator.predict(imu)
        for sample in pending:
            self.measure(sample)
        self.estimate = self.estimator.estimate()
        return self.estimate

    def control_step(self, t: float, setpoint: Setpoint):
        """tau from the controller (and the pilot's axes), then thruster commands."""
        guidance = setpoint.guidance
        ref = guidance.reference
        tau: tuple[float, ...]
        if ref is not None:
            tau = self.controller.step(t, ref, self.estimate.state)
        else:
            tau = (0.0, 0.0, 0.0, 0.0)
        if any(guidance.pilot_axes):
            tau = tuple(p if own else c for p, own, c in
                        zip(guidance.pilot_tau, guidance.pilot_axes, tau))
        if not setpoint.thrust_allowed:
            tau = (0.0, 0.0, 0.0, 0.0)
        self.ref, self.tau = ref, tau     # None in MANUAL: logged as no reference
        self.allocation = self.allocator.allocate(tau)
        self.controller.limited(self.allocation.tau_achieved)
        return self.allocation


class LoopLoad:
    """The main loop's load for SYS_STATUS.load (ArduPilot's: the scheduler's busy share of its
    loop period): the wall time spent on the ticks over the vehicle time they cover, per
    ``span_s`` of vehicle time. On the vehicle, the share of the CPU the loop takes; in a SITL
    faster than real time, the share it would take running in real time at the same rate."""

    def __init__(self, span_s: float = LOAD_SPAN_S) -> None:
        self.span_s = span_s
        self.load = 0.0                # 0..: the last complete span's
        self._start_s = math.nan       # vehicle time of the span's first tick
        self._busy_s = 0.0             # wall time of the span's ticks so far

    def add(self, t: float, busy_s: float) -> None:
        """A tick at vehicle time ``t`` that took ``busy_s`` of wall time."""
        start = self._start_s
        if not t >= start:             # the first tick, or the clock restarted (a new run)
            self._start_s, self._busy_s = t, 0.0
        elif t - start >= self.span_s:
            self.load = self._busy_s / (t - start)
            self._start_s, self._busy_s = t, 0.0
        self._busy_s += busy_s


class RunLog:
    """Per-iteration estimate, reference, tau, thrusts, current estimate, cost: streamed to
    ``DIR/autopilot.rows`` during the run, assembled into ``autopilot.npz`` at the end
    (autopilot/protocol/row_log.py). Without a path nothing is kept: the rows would grow by
    ~1 GB an hour at 200 Hz on a vehicle without a log folder."""

    def __init__(self, n_thrusters: int = 0, path: Path | None = None) -> None:
        self.n = n_thrusters
        self.count = 0
        self.writer = RowWriter(stream_path(path), self.names()) if path is not None else None

    def names(self) -> list[str]:
        return (["t", "x", "y", "z", "psi", "u", "v", "w", "r", "u_r", "v_r", "w_r", "r_r",
                 "x_d", "y_d", "z_d", "psi_d", "X", "Y", "Z", "N", "Xa", "Ya", "Za", "Na",
                 "vch_n", "vch_e", "vch_d", "pos_sigma", "saturated", "iter_us", "answer_us"]
                + [f"f{i}" for i in range(self.n)])

    def add(self, t: float, p: Pipeline, cost_us: float, answer_us: float = math.nan) -> None:
        """``cost_us``: the iteration; ``answer_us``: the tick's input read -> its answer sent
        (NaN without a link: the in-process runner)."""
        self.count += 1
        if self.writer is None:
            return
        e, a = p.estimate, p.allocation
        st = e.state
        eta_d = p.ref.eta_d if p.ref is not None else (math.nan,) * 4   # no reference: MANUAL
        self.writer.add((t, *st.eta, *st.nu, *st.nu_r, *eta_d, *p.tau, *a.tau_achieved,
                         *e.current_ned, e.position_sigma_m, float(a.saturated), cost_us,
                         answer_us, *a.thrust_n))

    def finish(self, path: Path | None, keep: bool = True) -> None:
        """Assemble the stream into ``path`` (when it holds rows and ``keep``), else drop it."""
        if self.writer is not None:
            self.writer.finish(path, keep)


class Runtime:
    def __init__(self, settings, sim_link, output, gcs=None, state_dir=None,
                 status_timeout_s: float = 0.5, esc_bus: str = "can", log: RunLog | None = None):
        self.pipeline = Pipeline(settings)
        self.core = VehicleCore(self.pipeline, settings, state_dir, status_timeout_s)
        self.decoder = SensorDecoder(settings.home_lat_deg, settings.home_lon_deg)
        self.link = sim_link
        self.output = output
        self.gcs = gcs
        self.surface = (GcsSurface(gcs.mav, self.core, esc_bus, getattr(gcs, "signing", None))
                        if gcs is not None else None)
        self.pending: list = []
        self.log = log or RunLog()             # default: keeps no row
        self.watch = _nothing                  # called once a loop (the launcher's lifeline)
        self.clock = time.monotonic            # a tick's wall time (campaign/runner.py: none)
        self.iterations = 0
        self.last_tick_s: float | None = None
        self.last_commands: tuple = ()
        self.last_tick_wall: float | None = None
        self.sensors_silent = False
        self.last_idle_heartbeat = 0.0
        self.read_at = math.nan                # perf_counter when the link's input was read
        self.loop_load = LoopLoad()

    @property
    def vehicle(self) -> Vehicle:
        return self.core.vehicle

    def handle(self, msg) -> None:
        imu = None
        for sample in self.decoder.decode(msg):
            if isinstance(sample, ImuSample):
                imu = sample
            elif isinstance(sample, (PowerSample, LeakSample, EnclosureSample)):
                self.core.board_sample(sample)   # power module, leak: the core's failsafes
            elif isinstance(sample, (DepthSample, RangeSample)):
                self.core.board_sample(sample)   # SCALED_PRESSURE2's, DISTANCE_SENSOR's reading
                self.pending.append(sample)      # screened by the sensor health too
            else:
                self.pending.append(sample)   # the pressure inside HIL_SENSOR too: before the tick
        if imu is None:
            return
        if imu.time_s == self.last_tick_s:    # the SITL asking again: answer, do not step
            self.pending = []
            self.output.send(imu.time_s, self.last_commands, self.vehicle.armed)
            return
        self._tick(imu)

    def _tick(self, imu: ImuSample) -> None:
        """Estimate, one step of the vehicle core on the ESCs' last reports, control and
        allocate, command the thrusters, read the ESCs, log, report."""
        t = imu.time_s
        wall = self.clock()
        self._sensors_back(wall)
        start = time.perf_counter()
        est = self.pipeline.estimate_step(imu, self.pending)
        self.pending = []
        escs = self.output.reports(t)          # as read after the last tick's command
        step = self.core.step(t, est, escs, self._ground_input(wall),
                              self.pipeline.sensor_health.states())
        if step.setpoint.reset_faults:         # disarmed: faulted ESCs may be tried again
            self.output.reset_faults()
        alloc = self.pipeline.control_step(t, step.setpoint)
        commands = step.setpoint.output_commands(alloc.commands)
        cost_us = (time.perf_counter() - start) * 1e6
        self.last_tick_s, self.last_commands = t, commands
        self.output.send(t, commands, self.vehicle.armed)
        answer_us = (time.perf_counter() - self.read_at) * 1e6
        self.output.poll(t)   # the ESCs' feedback, read off the sensor-to-command path
        self.iterations += 1
        self.log.add(t, self.pipeline, cost_us, answer_us)
        self._report(t, step.events, commands, alloc.saturated, escs)
        began = self.read_at if isfinite(self.read_at) else start   # no link: the runner
        self.loop_load.add(t, time.perf_counter() - began)

    def _ground_input(self, wall: float) -> GroundInput:
        return self.surface.ground_input(wall) if self.surface is not None else NO_GROUND

    def _report(self, t: float, events: list, commands, saturated: bool, escs) -> None:
        """Events and telemetry of this tick (protocol polling is in _serve_gcs, once a loop)."""
        for ev in events:
            if isinstance(ev, Text) and ev.logged:
                log(ev.text)
        if self.surface is None:
            return
        self.gcs.send_all(self.surface.report(t, events, commands, saturated, escs,
                                              self.core.health.timeout_s,
                                              self.loop_load.load), t)

    def _serve_gcs(self, readable: bool = True) -> None:
        """``readable`` False: a select has just found the GCS socket empty."""
        surface = self.surface
        if surface is None:
            return
        wall = time.monotonic()
        t = self.last_tick_s or 0.0
        gcs = self.gcs
        for msg in gcs.read(readable):
            for reply in surface.handle(msg, wall, t):
                gcs.queue(reply, t)     # packed as it is made: signed as of this message
        gcs.send_all(surface.poll(wall), t)     # the loop's answers in as few datagrams as fit

    def run(self, reconnect_s: float = 5.0, spin_s: float = 0.0) -> None:
        """Serve the SITL link (and the GCS) until interrupted; reconnect when the SITL goes.

        ``spin_s`` > 0 polls the link that long before sleeping in select (a faster-than-real-
        time SITL; see sitl.link.LockstepServer.receive). Leave it 0 on the vehicle."""
        lost = False
        while True:
            self.watch()
            if not self.link.connected:
                if not lost:
                    log("sensor link lost: zero thrust, reconnecting")
                    self.output_stop_safe()
                    self._sensor_link(False)
                    lost = True
                if not self.link.connect(0.0 if self.gcs is not None else reconnect_s):
                    if self.gcs is not None:      # keep the ground station served meanwhile
                        select.select([self.gcs], [], [], 0.0 if self.gcs.pending() else 0.1)
                        self._serve_gcs()
                        self._idle_heartbeat()
                    continue
                log("sensor link up")
                lost = False
            link_fd = self.link.fileno()       # descriptors: select asks an object each poll
            gcs_fd = self.gcs.fileno() if self.gcs is not None else -1
            fds = [link_fd] if gcs_fd < 0 else [link_fd, gcs_fd]
            queued = self.gcs is not None and self.gcs.pending()   # datagrams left to serve
            ready = wait_readable(fds, 0.0 if queued else 0.2, spin_s)
            if link_fd in ready:               # the tick first: the SITL waits for its answer
                self.read_at = time.perf_counter()
                msgs = self.link.read()
                for m in msgs or []:
                    self.handle(m)
            if self.gcs is not None:           # while the SITL steps its world
                self._serve_gcs(gcs_fd in ready)
            self._watch_sensors()
            if self.gcs is not None:
                self._idle_heartbeat()

    def _idle_heartbeat(self) -> None:
        """Telemetry rides on the ticks; without them (sensor link down or silent) keep a 1 Hz
        HEARTBEAT going on the wall clock, so the ground station still sees the vehicle."""
        wall = time.monotonic()
        ticking = self.last_tick_wall is not None and wall - self.last_tick_wall < SENSOR_SILENT_S
        surface = self.surface
        if ticking or wall - self.last_idle_heartbeat < 1.0 or surface is None:
            return
        self.last_idle_heartbeat = wall
        t = self.last_tick_s or 0.0
        self.gcs.send_all(surface.idle_status(t), t)

    def _watch_sensors(self) -> None:
        """A link that stays up but stops delivering (a hung sensor board): no tick runs, so
        nothing is commanded; say so once and command zero (the ESCs' watchdog would too)."""
        if self.last_tick_wall is None or self.sensors_silent:
            return
        if time.monotonic() - self.last_tick_wall > SENSOR_SILENT_S:
            self.sensors_silent = True
            self.output_stop_safe()
            self._sensor_link(False)

    def _sensors_back(self, wall: float) -> None:
        self.last_tick_wall = wall
        if self.sensors_silent or self.vehicle.failsafe_sensors:
            self.sensors_silent = False
            self._sensor_link(True)

    def _sensor_link(self, up: bool) -> None:
        """Tell the core (it decides: the sensor-loss failsafe); report what it says. Not
        before the first tick: waiting for the link at start is no loss."""
        if self.last_tick_wall is None:
            return
        t = self.last_tick_s or 0.0
        since = "" if up else f" ({time.monotonic() - self.last_tick_wall:.2f} s since a tick)"
        for ev in self.core.sensor_link(t, up):
            log(ev.text + since)
            if self.surface is not None:
                self.gcs.send_all(self.surface.statustext(ev.text, ev.severity), t)

    def output_stop_safe(self) -> None:
        try:
            self.output.stop()
        except OSError:
            pass

    def shutdown(self) -> None:
        self.output_stop_safe()
        if self.surface is not None:            # parameters change only through it
            self.surface.flush(time.monotonic())

