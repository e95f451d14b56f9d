"""Paper reproduction: case 1 (helix, Table 3) and case 2 (comb, current sweep, Figure 9).

    python -m benchmarks.paper [--quick] [--json] [--out DIR] [--jobs N]

Runs SMC, DSMC, OSMC, the cascaded PID baseline and the water-relative SMC variant (erratum
8.5) on the in-process closed loop at dt = 1 ms with perfect measurements and unlimited thrust,
prints the figures beside the paper's, writes the Figure 4/5/6/8/9 equivalents as PNG files,
and with --json prints one JSON object. Progress goes to stderr.
"""
from __future__ import annotations

import argparse
import json
import math
import multiprocessing
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

import numpy as np

from autopilot.control import load_gains, make_controller
from autopilot.guidance.trajectory import make_reference
from autopilot.messages import Reference, VehicleState
from autopilot.model import load_vehicle
from benchmarks.closed_loop import RunLog, simulate
from sitl.environment import OceanCurrent
from sitl.metrics import position_error_m, rmse_m
from sitl.plant import Plant
from sitl.scenario import Scenario, load_scenario

CASE1_CONTROLLERS = ("SMC", "DSMC", "OSMC", "PID", "SMC-water")
CASE2_CONTROLLERS = ("SMC", "DSMC", "OSMC", "PID")
CASE2_VARIANTS = ("SMC-water",)       # swept only with --variants (the sweep's cost is time)
PAPER_CONTROLLERS = ("SMC", "DSMC", "OSMC")
FIG8_CURRENTS = (2.0, 3.0, 4.0)       # the paper's Figure 7/8 cases
TIMING_REPEATS = 3
METRICS = ("overshoot_m", "transient_s", "mae_m", "rmse_m")

# Paper Table 3 (helix, 1 m/s); columns read as SMC, DSMC, OSMC (erratum 8.11).
PAPER_TABLE3 = {
    "SMC": {"overshoot_m": 0.2038, "transient_s": 16.30, "mae_m": 0.0139, "rmse_m": 0.0315},
    "DSMC": {"overshoot_m": 0.0128, "transient_s": 0.007, "mae_m": 0.0005, "rmse_m": 0.0060},
    "OSMC": {"overshoot_m": 0.0127, "transient_s": 0.006, "mae_m": 0.0004, "rmse_m": 0.0059},
}


# ---------------------------------------------------------------- runs (in worker processes)

def run_case1(scenario: Scenario, name: str) -> tuple[str, dict, RunLog]:
    log = simulate(scenario, name)
    return name, log.metrics(scenario.current_on_s).as_dict(), log


def run_case2(scenario: Scenario, name: str, speed: float) -> tuple[str, float, float, RunLog | None]:
    log = simulate(scenario.with_current_step(0, speed), name)
    rmse = log.metrics(scenario.current_on_s).rmse_m
    keep = log.decimated(20) if name == "OSMC" and speed in FIG8_CURRENTS else None
    return name, speed, rmse, keep


# ---------------------------------------------------------------- timing (main process)

def _replay_inputs(log: RunLog, scenario: Scenario) -> list[tuple[float, Reference, VehicleState]]:
    """(t, reference, state) per logged step as plain floats, to time a controller alone."""
    reference = make_reference(scenario.reference)
    out = []
    for row in log.data.tolist():
        t, x, y, z, psi, ur, vr, wr, r = row[0:9]
        vcn, vce = row[17], row[18]
        c, s = math.cos(psi), math.sin(psi)
        nu = (ur + c * vcn + s * vce, vr - s * vcn + c * vce, wr, r)
        out.append((t, reference(t), VehicleState((x, y, z, psi), nu, (ur, vr, wr, r))))
    return out


def time_controller_step_us(log: RunLog, scenario: Scenario, name: str = "OSMC") -> float:
    inputs = _replay_inputs(log, scenario)
    ctrl = make_controller(name, load_vehicle(scenario.vehicle), load_gains(scenario.gains))
    step = ctrl.step
    t0 = time.perf_counter()
    for t, ref, state in inputs:
        step(t, ref, state)
    return (time.perf_counter() - t0) / len(inputs) * 1e6


def time_plant_step_us(log: RunLog, scenario: Scenario) -> float:
    plant = Plant(load_vehicle(scenario.vehicle), scenario.dt_s, scenario.eta0, scenario.nu_r0)
    current = OceanCurrent(scenario.current, scenario.seed)
    tau_d = scenario.disturbance
    rows = log.data[:, [0, 13, 14, 15, 16]].tolist()
    t0 = time.perf_counter()
    for t, X, Y, Z, N in rows:
        plant.step((X, Y, Z, N), tau_d(t), current.advance(t))
    return (time.perf_counter() - t0) / len(rows) * 1e6


# ---------------------------------------------------------------- report

def _fmt(value: float | None, digits: int = 4) -> str:
    if value is None:
        return "never"
    return f"{value:.{digits}f}"


def departure_notes(case1: dict, logs: dict[str, RunLog], t_step: float) -> list[str]:
    """Why our Table 3 rows differ from the paper's, with the figures that show it."""
    notes = []
    ours, paper = case1["OSMC"], PAPER_TABLE3["OSMC"]
    osmc = logs["OSMC"]
    e = position_error_m(osmc.cols("x_d", "y_d", "z_d"), osmc.cols("x", "y", "z"))
    t = osmc["t"]
    late = rmse_m(e[t >= 1.0])
    early_share = 1.0 - (late ** 2 * np.count_nonzero(t >= 1.0)) / (ours["rmse_m"] ** 2 * len(e))
    notes.append(
        f"RMSE/MAE, DSMC and OSMC ({_fmt(ours['rmse_m'])} vs {paper['rmse_m']} m): "
        f"{100 * early_share:.0f}% of the squared error is the first second, where the vehicle "
        f"closes the initial 0.28 m offset at the outer loop's rho = 3 m/s; from 1 s on the "
        f"OSMC RMSE is {_fmt(late, 5)} m. The paper's smaller figure needs a faster initial "
        "convergence than Eq. 25 with rho = 3 allows, or a shorter averaging window.")
    notes.append(
        f"Overshoot, DSMC and OSMC ({_fmt(case1['DSMC']['overshoot_m'])} / "
        f"{_fmt(ours['overshoot_m'])} vs 0.0128 / 0.0127 m): ours is the maximum after the "
        f"current step at {t_step:g} s only (erratum 8.11); the paper's figure is of the same "
        "order but its exact window and step shape are not given. The acceptance bound is the "
        "paper's figure.")
    notes.append(
        "Transient, DSMC and OSMC (0 vs 0.007 / 0.006 s): the error never leaves the 0.01 m band "
        "after the step, so the settling time is 0 by the definition of erratum 8.11; the "
        "paper's few milliseconds say the same.")
    smc, smc_w = case1["SMC"], case1["SMC-water"]
    notes.append(
        f"SMC ({_fmt(smc['overshoot_m'])} m overshoot, {_fmt(smc['transient_s'], 2)} s transient "
        f"vs 0.2038 m, 16.3 s): the ground-rate reading (erratum 8.5) sees the current through "
        f"eta' and recovers; the water-relative reading never does ({_fmt(smc_w['overshoot_m'])}"
        f" m, transient {_fmt(smc_w['transient_s'], 2)}): the paper's SMC lies between the two.")
    notes.append(
        "Thrust (Fig. 6): with the paper's Gamma = 1000 N and theta = 0.01 the 1 ms inner loop "
        "is only marginally stable (erratum 8.12: dt Gamma/(theta M_ii) = 2.7 in surge, 16 in "
        "yaw), so tau chatters by up to +-Gamma while positions barely move; the current step "
        "is instantaneous over ground and thrust is unlimited, hence kN peaks at the step.")
    return notes


def case2_notes(case2: dict) -> list[str]:
    speeds = case2["currents_mps"]
    rm = case2["rmse_m"]
    worst_osmc = max(rm["OSMC"])
    i4 = speeds.index(4.0) if 4.0 in speeds else None
    notes = [f"OSMC stays at or below {worst_osmc:.4f} m RMSE up to {max(speeds):g} m/s "
             "(paper Fig. 9: always small)."]
    if i4 is not None:
        notes.append(f"DSMC at 4 m/s: {rm['DSMC'][i4]:.4f} m, {rm['DSMC'][i4] / rm['OSMC'][i4]:.0f}x "
                     "OSMC: it breaks once the current exceeds its outer switching gain "
                     "rho = 3 m/s, the largest velocity the outer loop can add (paper: DSMC fails "
                     "second, from a steady-state error).")
    notes.append("SMC (ground-rate reading) degrades gradually; the water-relative reading "
                 "(SMC-water, swept with --variants; case 1 shows its 1 m steady error) fails at "
                 "once, which is the paper's 'SMC fails first' (erratum 8.5).")
    notes.append("PID (not in the paper) degrades with the current: its integrator, bounded at "
                 "vel_IMAX, must carry the whole current drag.")
    return notes


def print_report(result: dict) -> None:
    c1 = result["case1"]
    names = [n for n in CASE1_CONTROLLERS if n in c1]
    print("Case 1: helix (Eq. 41), 1.0 m/s current along +x from 30 s, dt = 1 ms, perfect "
          "measurements, unlimited thrust")
    header = f"{'metric':<15}" + "".join(f"{'paper ' + n:>12}" for n in PAPER_CONTROLLERS)
    header += " |" + "".join(f"{n:>11}" for n in names)
    print(header)
    labels = {"overshoot_m": "overshoot (m)", "transient_s": "transient (s)",
              "mae_m": "MAE (m)", "rmse_m": "RMSE (m)"}
    for key in METRICS:
        line = f"{labels[key]:<15}" + "".join(f"{PAPER_TABLE3[n][key]:>12.4f}"
                                              for n in PAPER_CONTROLLERS)
        line += " |" + "".join(f"{_fmt(c1[n][key]):>11}" for n in names)
        print(line)
    for note in result["notes"]["case1"]:
        print("  - " + note)
    c2 = result.get("case2")
    if c2:
        print()
        print("Case 2: comb (Eq. 45), current along +x during the comb (30-130 s), RMSE (m)")
        cols = list(c2["rmse_m"])
        print(f"{'current m/s':<12}" + "".join(f"{n:>11}" for n in cols))
        for i, speed in enumerate(c2["currents_mps"]):
            print(f"{speed:<12.1f}" + "".join(f"{c2['rmse_m'][n][i]:>11.4f}" for n in cols))
        for note in result["notes"]["case2"]:
            print("  - " + note)
    tm = result["timing"]
    print()
    print(f"Timing: 60 s helix with OSMC at 1 kHz {tm['helix_60s_wall_s']:.3f} s wall; OSMC step "
          f"{tm['osmc_step_us']:.2f} us; plant RK4 step {tm['plant_step_us']:.2f} us; whole "
          f"benchmark {tm['total_wall_s']:.1f} s on {tm['jobs']} process(es)")


# ---------------------------------------------------------------- driver

class Progress:
    def __init__(self, total: int, label: str):
        self.total, self.done, self.label = total, 0, label
        self.tty = sys.stderr.isatty()

    def tick(self, what: str) -> None:
        self.done += 1
        line = f"{self.label}: {self.done}/{self.total} runs ({what})"
        if self.tty:
            print("\r" + line.ljust(70), end="", file=sys.stderr, flush=True)
            if self.done == self.total:
                print(file=sys.stderr)
        elif self.done == self.total or self.done % max(1, self.total // 10) == 0:
            print(line, file=sys.stderr, flush=True)


def run(quick: bool, jobs: int, out: Path | None, variants: bool = False) -> dict:
    t_start = time.perf_counter()
    helix = load_scenario("paper_helix")
    comb = load_scenario("paper_comb")

    # Timed first, before the worker pool loads the cores: the 60 s helix with OSMC (plant,
    # controller, reference, logging), then the controller and the plant alone. Best of
    # TIMING_REPEATS, as timeit does: this VM's scheduler adds stalls that are not our cost.
    walls = []
    for _ in range(TIMING_REPEATS):
        t0 = time.perf_counter()
        _, osmc_metrics, osmc_log = run_case1(helix, "OSMC")
        walls.append(time.perf_counter() - t0)
    timing = {"helix_60s_wall_s": min(walls),
              "osmc_step_us": min(time_controller_step_us(osmc_log, helix)
                                  for _ in range(TIMING_REPEATS)),
              "plant_step_us": min(time_plant_step_us(osmc_log, helix)
                                   for _ in range(TIMING_REPEATS)),
              "repeats": TIMING_REPEATS}

    case1 = {"OSMC": osmc_metrics}
    logs = {"OSMC": osmc_log}
    swept = CASE2_CONTROLLERS + (CASE2_VARIANTS if variants else ())
    case2_rmse: dict[str, dict[float, float]] = {n: {} for n in swept}
    fig8: dict[float, RunLog] = {}
    ctx = multiprocessing.get_context("fork" if os.name == "posix" else "spawn")
    with ProcessPoolExecutor(max_workers=jobs, mp_context=ctx) as pool:
        futures = {pool.submit(run_case1, helix, n): 1 for n in CASE1_CONTROLLERS if n != "OSMC"}
        if not quick:
            futures.update({pool.submit(run_case2, comb, n, u): 2
                            for u in comb.sweep_mps for n in swept})
        progress = Progress(len(futures), "case 1" if quick else "case 1+2")
        for fut in as_completed(futures):
            res = fut.result()
            if futures[fut] == 1:
                name, metrics, log = res
                case1[name], logs[name] = metrics, log
                progress.tick(f"case 1 {name}")
            else:
                name, speed, rmse, keep = res
                case2_rmse[name][speed] = rmse
                if keep is not None:
                    fig8[speed] = keep
                progress.tick(f"case 2 {name} {speed:g} m/s")

    result: dict = {"case1": {n: case1[n] for n in CASE1_CONTROLLERS}}
    if not quick:
        speeds = list(comb.sweep_mps)
        result["case2"] = {"currents_mps": speeds,
                           "rmse_m": {n: [case2_rmse[n][u] for u in speeds]
                                      for n in swept}}
    if out is not None:
        from benchmarks import paper_figures
        result["figures"] = [str(p) for p in paper_figures.write_all(
            out, logs, result.get("case2"), fig8)]
    timing["jobs"] = jobs
    timing["total_wall_s"] = time.perf_counter() - t_start
    result["timing"] = timing
    result["notes"] = {"case1": departure_notes(result["case1"], logs, helix.current_on_s),
                       "case2": case2_notes(result["case2"]) if not quick else []}
    result["settings"] = {"dt_s": helix.dt_s, "gains": helix.gains, "thrust_limits": None,
                          "measurements": "perfect (true state)"}
    return result


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="case 1 only")
    ap.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    ap.add_argument("--out", type=Path, default=None, help="write the PNG figures to this folder")
    ap.add_argument("--variants", action="store_true",
                    help="also sweep the water-relative SMC variant in case 2")
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1,
                    help="worker processes (default: all cores)")
    args = ap.parse_args(argv)
    result = run(args.quick, max(1, args.jobs), args.out, args.variants)
    if args.json:
        print(json.dumps(result, indent=1))
    else:
        print_report(result)
        if args.out is not None:
            print("figures: " + ", ".join(result["figures"]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
