"""The autopilot loop (DESIGN 4): sensor input -> estimator -> guidance -> controller ->
allocation -> output. It owns all I/O; the stages are pure.

Time is the sensor time: one iteration runs on each HIL_SENSOR (the IMU sample that closes a
lockstep tick), after the fixes and DVL samples that came with it. The wall clock is read only
to measure the iteration's cost.
"""
from __future__ import annotations

import select
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from autopilot.allocation import Allocator
from autopilot.control import load_gains, make_controller
from autopilot.estimation import make_estimator
from autopilot.guidance.trajectory import make_reference
from autopilot.messages import DepthSample, DvlVelocity, ImuSample, PositionFix
from autopilot.model import load_frame, load_vehicle
from autopilot.sensor_input import SensorDecoder


def log(msg: str) -> None:
    print(f"[autopilot] {msg}", file=sys.stderr, flush=True)


@dataclass
class Settings:
    """What the autopilot runs, from the scenario file (or the vehicle's own config on the Pi)."""

    vehicle: str
    frame: str
    gains: str
    controller: str
    reference: str
    hold_eta: tuple | None
    estimator: str               # "ekf" | "passthrough" (exact sensors)
    home_lat_deg: float
    home_lon_deg: float


class Pipeline:
    """The pure stages wired together; ``iterate`` is one control step."""

    def __init__(self, settings: Settings):
        vehicle = load_vehicle(settings.vehicle)
        self.frame = load_frame(settings.frame)
        self.estimator = make_estimator(settings.estimator)
        self.controller = make_controller(settings.controller, vehicle, load_gains(settings.gains))
        self.reference = make_reference(settings.reference, settings.hold_eta)
        self.allocator = Allocator(self.frame)
        self.estimate = None
        self.ref = None
        self.tau = (0.0, 0.0, 0.0, 0.0)
        self.allocation = None

    def measure(self, sample) -> None:
        est = self.estimator
        if isinstance(sample, DepthSample):
            est.update_depth(sample)
        elif isinstance(sample, PositionFix):
            est.update_position(sample)
        elif isinstance(sample, DvlVelocity):
            est.update_dvl(sample)

    def iterate(self, imu: ImuSample, pending: list):
        """Predict to the IMU time, apply the pending measurements, control, allocate."""
        self.estimator.predict(imu)
        for sample in pending:
            self.measure(sample)
        est = self.estimator.estimate()
        t = imu.time_s
        ref = self.reference(t)
        tau = self.controller.step(t, ref, est.state)
        self.estimate, self.ref, self.tau = est, ref, tau
        self.allocation = self.allocator.allocate(tau)
        self.controller.limited(self.allocation.tau_achieved)
        return self.allocation


class RunLog:
    """Per-iteration estimate, reference, tau, thrusts, current estimate, cost: autopilot.npz."""

    def __init__(self) -> None:
        self.rows: list[tuple] = []

    def add(self, t: float, p: Pipeline, cost_us: float) -> None:
        e, a = p.estimate, p.allocation
        st = e.state
        self.rows.append((t,) + tuple(st.eta) + tuple(st.nu) + tuple(st.nu_r)
                         + tuple(p.ref.eta_d) + tuple(p.tau) + tuple(a.tau_achieved)
                         + tuple(e.current_ned) + (e.position_sigma_m, float(a.saturated),
                                                   cost_us) + tuple(a.thrust_n))

    def save(self, path: Path, n_thrusters: int) -> None:
        names = (["t", "x", "y", "z", "psi", "u", "v", "w", "r", "u_r", "v_r", "w_r", "r_r",
                  "x_d", "y_d", "z_d", "psi_d", "X", "Y", "Z", "N", "Xa", "Ya", "Za", "Na",
                  "vch_n", "vch_e", "vch_d", "pos_sigma", "saturated", "iter_us"]
                 + [f"f{i}" for i in range(n_thrusters)])
        data = np.array(self.rows, dtype=float).reshape(len(self.rows), len(names))
        np.savez_compressed(path, data=data, columns=np.array(names))


def _poll(fds: list, spin_s: float) -> list:
    deadline = time.perf_counter() + spin_s
    while time.perf_counter() < deadline:
        ready = select.select(fds, [], [], 0.0)[0]
        if ready:
            return ready
    return []


class Runtime:
    def __init__(self, settings: Settings, sim_link, output, gcs=None, armed: bool = True):
        self.pipeline = Pipeline(settings)
        self.decoder = SensorDecoder(settings.home_lat_deg, settings.home_lon_deg)
        self.link = sim_link
        self.output = output
        self.gcs = gcs
        self.armed = armed
        self.pending: list = []
        self.log = RunLog()
        self.iterations = 0
        self.saturated_last = False

    def handle(self, msg) -> None:
        imu = None
        for sample in self.decoder.decode(msg):
            if isinstance(sample, ImuSample):
                imu = sample
            else:
                self.pending.append(sample)   # the pressure inside HIL_SENSOR too: before the tick
        if imu is not None:
            self._tick(imu)

    def _tick(self, imu: ImuSample) -> None:
        start = time.perf_counter()
        alloc = self.pipeline.iterate(imu, self.pending)
        cost_us = (time.perf_counter() - start) * 1e6
        self.pending = []
        self.output.send(imu.time_s, alloc.commands, self.armed)
        self.iterations += 1
        self.log.add(imu.time_s, self.pipeline, cost_us)
        if self.gcs is not None:
            self._report(imu.time_s, alloc.saturated)

    def _report(self, t: float, saturated: bool) -> None:
        if saturated != self.saturated_last:
            self.saturated_last = saturated
            self.gcs.statustext("Thrust saturated: demand beyond thruster limits" if saturated
                                else "Thrust back within limits")
        self.gcs.service(t, self.pipeline.estimate, self.armed,
                         self.pipeline.estimate.current_ned)

    def run(self, reconnect_s: float = 5.0, spin_s: float = 0.0) -> None:
        """Serve the SITL link (and the GCS) until interrupted; reconnect when the SITL goes.

        ``spin_s`` > 0 polls the link that long before sleeping in select (a faster-than-real-
        time SITL; see sitl.link.LockstepServer.receive). Leave it 0 on the vehicle."""
        while True:
            if not self.link.connected:
                log("SITL link lost: reconnecting")
                self.output_stop_safe()
                if not self.link.connect(reconnect_s):
                    continue
                log("SITL link up")
            fds = [self.link] + ([self.gcs] if self.gcs is not None else [])
            ready = _poll(fds, spin_s) or select.select(fds, [], [], 0.5)[0]
            if self.gcs is not None and self.gcs in ready:
                self.gcs.read()
            if self.link in ready:
                msgs = self.link.read()
                for m in msgs or []:
                    self.handle(m)

    def output_stop_safe(self) -> None:
        try:
            self.output.stop()
        except OSError:
            pass
