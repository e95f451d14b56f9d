"""In-process closed loop: SITL plant and environment + a controller on perfect measurements.

This is the paper's set-up (Simulink at 1 kHz, the controller sees the true state), used by the
paper benchmark and the controller tests. The two-process SITL replaces the perfect measurement
with sensors and an estimator.
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from autopilot.control import Controller, load_gains, make_controller
from autopilot.guidance.trajectory import make_reference
from autopilot.messages import ZERO4, VehicleState
from autopilot.model import load_vehicle
from sitl.environment import OceanCurrent
from sitl.metrics import TrackingMetrics, tracking_metrics
from sitl.plant import Plant
from sitl.scenario import Scenario

# Columns of RunLog.data
COLUMNS = ("t", "x", "y", "z", "psi", "u_r", "v_r", "w_r", "r",
           "x_d", "y_d", "z_d", "psi_d", "X", "Y", "Z", "N",
           "vc_n", "vc_e", "vc_d", "vch_n", "vch_e", "vch_d")
COL = {name: i for i, name in enumerate(COLUMNS)}


@dataclass
class RunLog:
    scenario: str
    controller: str
    data: np.ndarray            # (n, len(COLUMNS)), one row per control step

    def __getitem__(self, name: str) -> np.ndarray:
        return self.data[:, COL[name]]

    def cols(self, *names: str) -> np.ndarray:
        return self.data[:, [COL[n] for n in names]]

    def metrics(self, t_step: float) -> TrackingMetrics:
        return tracking_metrics(self["t"], self.cols("x_d", "y_d", "z_d"),
                                self.cols("x", "y", "z"), t_step)

    def decimated(self, every: int) -> "RunLog":
        return RunLog(self.scenario, self.controller, self.data[::every].copy())


def simulate(scenario: Scenario, controller_name: str, controller: Controller | None = None) -> RunLog:
    """Run ``scenario`` with the named controller (or the given instance, to inspect its state
    afterwards); one logged row per 1-dt control step."""
    vehicle = load_vehicle(scenario.vehicle)
    plant_params = vehicle.scaled(scenario.mismatch) if scenario.mismatch else vehicle
    ctrl = controller or make_controller(controller_name, vehicle, load_gains(scenario.gains))
    plant = Plant(plant_params, scenario.dt_s, scenario.eta0, scenario.nu_r0, scenario.tau_limit)
    current = OceanCurrent(scenario.current, scenario.seed)
    tau_d = scenario.disturbance
    reference = make_reference(scenario.reference)
    dt = scenario.dt_s
    steps = int(round(scenario.duration_s / dt))
    rows = []
    append = rows.append
    for k in range(steps + 1):
        t = k * dt
        vc = current.advance(t)
        ref = reference(t)
        x = plant.x
        tau = ctrl.step(t, ref, VehicleState(x[0:4], plant.nu(vc), x[4:8]))
        vch = getattr(ctrl, "current_estimate", ZERO4)
        append((t,) + x + ref.eta_d + tau + vc + vch[0:3])
        plant.step(tau, tau_d(t), vc)
    flat = itertools.chain.from_iterable(rows)
    data = np.fromiter(flat, dtype=np.float64, count=len(rows) * len(COLUMNS))
    return RunLog(scenario.name, ctrl.name, data.reshape(len(rows), len(COLUMNS)))
