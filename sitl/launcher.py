"""``rov-sitl``: the simulator and the autopilot as two processes in MAVLink lockstep, one command.

    rov-sitl [--scenario helix] [--duration S] [--speedup X|max] [--controller OSMC]
             [--thrusters hil|can|serial] [--serial-link local|pty] [--log DIR] [--json]

Starts ``sitl.main`` (listening on TCP 127.0.0.1, a free port) and ``autopilot.main`` (connecting
to it, serving ground stations on UDP 14550), forwards Ctrl-C to both and leaves no process
behind. A scenario with a ``gcs_silent`` or ``pilot_silent`` fault also gets a scripted ground
station (sitl/scripted_gcs.py), a thread of the launcher. With ``--json`` it prints one object
with the run's figures, computed from the two processes' logs: errors of the true 3-D position
(the SITL's exact state) against the reference the autopilot flew, and of the autopilot's
estimate against the truth.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from autopilot.protocol.lifeline import child_env, make_scratch, sweep_scratch
from autopilot.protocol.row_log import npz_chunks
from config import arguments
from sitl.metrics import mae_m, rmse_m
from sitl.scenario import load_scenario
from sitl.scripted_gcs import ScriptedGcs
from sitl.thruster_board import SERIAL_LINK, SERIAL_LINK_HELP, SERIAL_LINKS

AUTOPILOT_GCS_PEERS = ("127.0.0.1:14550", "127.0.0.1:14540")   # its default (gcs_link.py)
LOCAL_LINK = sys.platform.startswith("linux")   # the lockstep's Unix-domain name is Linux's
GCS_HELP = ("ground station: QGroundControl listens on UDP 14550 and connects by itself; "
            "MAVProxy: mavproxy.py --master=udpin:127.0.0.1:14550; "
            "pymavlink/MAVSDK: udpin:127.0.0.1:14540")


def say(msg: str) -> None:
    print(f"[rov-sitl] {msg}", file=sys.stderr, flush=True)


TRUTH_COLUMNS = ("t", "x", "y", "z")
AP_COLUMNS = ("t", "x_d", "y_d", "z_d", "x", "y", "z", "saturated", "iter_us")
RUN_TRUTH_COLUMNS = ("vc_n", "vc_e")                        # only for run.npz
RUN_AP_COLUMNS = ("vch_n", "vch_e", "X", "Y", "Z", "N")


def _load(path: Path, names) -> dict[str, np.ndarray]:
    """The columns ``names`` of a log, read chunk by chunk: the whole table (~300 bytes a
    tick) is never in memory, only the columns the figures need."""
    columns, total, chunks = npz_chunks(path)
    index = [columns.index(n) for n in names]
    out = {n: np.empty(total) for n in names}
    done = 0
    for chunk in chunks:
        k = len(chunk)
        for n, i in zip(names, index):
            out[n][done:done + k] = chunk[:, i]
        done += k
    return out


def run_figures(log_dir: Path, truth: dict[str, np.ndarray], keep: bool = True) -> dict:
    """Join the SITL's truth (columns of its sitl.npz) with the autopilot's reference and
    estimate, tick by tick; ``keep``: also write run.npz."""
    ap = _load(log_dir / "autopilot.npz", AP_COLUMNS + (RUN_AP_COLUMNS if keep else ()))
    return joined_figures(truth, ap, log_dir / "run.npz" if keep else None)


def joined_figures(truth: dict[str, np.ndarray], ap: dict[str, np.ndarray],
                   run_npz: Path | None = None) -> dict:
    """The run's errors from the SITL's truth (``TRUTH_COLUMNS``) and the autopilot's log
    (``AP_COLUMNS``), joined on the tick time; with ``run_npz`` (and the ``RUN_*`` columns)
    the joined table is saved there. The in-process runner (campaign/runner.py) calls this
    with the same columns kept in memory."""
    keep = run_npz is not None
    t_truth = np.round(truth["t"] * 1e6).astype(np.int64)
    t_ap = np.round(ap["t"] * 1e6).astype(np.int64)
    common, i_truth, i_ap = np.intersect1d(t_truth, t_ap, return_indices=True)
    del t_truth, t_ap
    flying = np.isfinite(ap["x_d"][i_ap])     # ticks with a reference (not MANUAL)
    common, i_truth, i_ap = common[flying], i_truth[flying], i_ap[flying]
    t = common * 1e-6
    p = np.column_stack([truth[k][i_truth] for k in ("x", "y", "z")])
    p_d = np.column_stack([ap[k][i_ap] for k in ("x_d", "y_d", "z_d")])
    p_est = np.column_stack([ap[k][i_ap] for k in ("x", "y", "z")])
    if len(t) == 0:     # never flew a reference (MANUAL only, or never armed)
        return {"rmse_m": None, "rmse_after_5s_m": None, "mae_m": None, "max_err_m": None,
                "est_rmse_m": None, "saturated_fraction": None, "matched_ticks": 0,
                "iteration_us_median": float(np.median(ap["iter_us"])) if len(ap["t"]) else None,
                "iteration_us_p99": None}
    e = np.linalg.norm(p_d - p, axis=1)
    late = t >= 5.0
    if keep:
        np.savez_compressed(
            run_npz, t=t, truth=p, reference=p_d, estimate=p_est,
            current=np.column_stack([truth["vc_n"][i_truth], truth["vc_e"][i_truth]]),
            current_estimate=np.column_stack([ap["vch_n"][i_ap], ap["vch_e"][i_ap]]),
            tau=np.column_stack([ap[k][i_ap] for k in ("X", "Y", "Z", "N")]))
    return {"rmse_m": rmse_m(e), "rmse_after_5s_m": rmse_m(e[late]) if late.any() else None,
            "mae_m": mae_m(e), "max_err_m": float(e.max()),
            "est_rmse_m": rmse_m(np.linalg.norm(p_est - p, axis=1)),
            "saturated_fraction": float(np.mean(ap["saturated"][i_ap])),
            "iteration_us_median": float(np.median(ap["iter_us"])),
            "iteration_us_p99": float(np.percentile(ap["iter_us"], 99)),
            "matched_ticks": int(len(common))}


def _stop(proc: subprocess.Popen, sig=signal.SIGINT, wait_s: float = 5.0) -> None:
    if proc.poll() is None:
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            return
        try:
            proc.wait(wait_s)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


def _grace_s(stream: Path) -> float:
    """How long a child may take to stop: 10 s, plus the time to assemble its log stream into
    its .npz (zlib: 5 MB/s or more on a loaded 2-core machine; a 2 h helix: ~400 MB, 80 s)."""
    try:
        size = stream.stat().st_size
    except OSError:
        size = 0
    return 10.0 + size / 5e6


def _sitl_port_line(line: str) -> tuple[int, str, str]:
    """``SITL_PORT <lockstep port> <hil|can|serial> <bus address or ->``."""
    words = line.split()
    return int(words[1]), words[2], words[3]


def _bus_args(thrusters: str, bus: str, local: bool) -> list[str]:
    """The autopilot's flags that point its thruster output at the SITL's stand-ins."""
    if thrusters == "can":
        return ["--can-port", bus.rpartition(":")[2]] + (["--can-local"] if local else [])
    if thrusters == "serial":
        return ["--serial-device", bus]
    return []


def _sim_command(args, speedup: str, log_dir: Path) -> list[str]:
    cmd = [sys.executable, "-m", "sitl.main", "--scenario", args.scenario,
           "--port", str(args.port), "--speedup", speedup, "--log", str(log_dir),
           "--give-up", str(args.give_up), "--thrusters", args.thrusters,
           "--can-port", str(args.can_port), "--serial-link", args.serial_link]
    if args.duration:
        cmd += ["--duration", str(args.duration)]
    return cmd


def _autopilot_command(args, speedup: str, log_dir: Path, port: int, thrusters: str,
                       bus: str, gcs: ScriptedGcs | None = None) -> list[str]:
    local = args.link == "local" and LOCAL_LINK
    cmd = [sys.executable, "-m", "autopilot.main", "--scenario", args.scenario,
           "--sitl", f"127.0.0.1:{port}", "--log", str(log_dir),
           "--thrusters", thrusters] + _bus_args(thrusters, bus, local)
    if local:
        cmd.append("--sitl-local")
    if args.controller:
        cmd += ["--controller", args.controller]
    if speedup == "max":
        cmd += ["--spin-ms", "5"]
    for peer in _gcs_peers(args, gcs):
        cmd += ["--gcs-peer", peer]
    if args.state is not None:
        cmd += ["--state", str(args.state)]
    return cmd


def _gcs_peers(args, gcs: ScriptedGcs | None) -> list[str]:
    """The autopilot's --gcs-peer list; the scripted GCS joins it, and then the defaults
    must be spelled out (one --gcs-peer replaces them)."""
    if gcs is None:
        return list(args.gcs_peer or [])
    return list(args.gcs_peer or AUTOPILOT_GCS_PEERS) + [gcs.peer]


def _say_bus(thrusters: str, bus: str) -> None:
    if thrusters == "can":
        say(f"thrusters on a CAN bus at {bus} (socketcand): watch it with "
            f"rov-can-monitor --interface socketcand --port {bus.rpartition(':')[2]}")
    elif thrusters == "serial":
        say(f"thrusters on a serial board at {bus}")


class _Signals:
    """SIGINT and SIGTERM while the launcher runs: set a flag while the children run (the loop
    stops them with SIGINT and a grace period), raise KeyboardInterrupt afterwards (the
    figures are abandoned, the temporary folder still removed)."""

    def __init__(self):
        self.interrupted = False
        self.old = {}

    def __enter__(self):
        self.old = {s: signal.signal(s, self._flag) for s in (signal.SIGINT, signal.SIGTERM)}
        return self

    def _flag(self, _signum, _frame):
        self.interrupted = True

    def children_stopped(self) -> None:
        for s in self.old:
            signal.signal(s, _raise_interrupt)
        if self.interrupted:
            raise KeyboardInterrupt

    def __exit__(self, *_exc):
        for s, handler in self.old.items():
            signal.signal(s, handler)


def _raise_interrupt(*_args) -> None:
    raise KeyboardInterrupt


def _run_children(args, speedup: str, log_dir: Path, env: dict, signals: _Signals,
                  gcs: ScriptedGcs | None = None):
    """Start the SITL, then the autopilot on its port (and ``gcs`` talking to it); wait for
    the run's end (or a signal); stop both. (SITL exit code, autopilot exit code, the SITL's
    SITL_DONE figures, wall s)."""
    sim = subprocess.Popen(_sim_command(args, speedup, log_dir), stdout=subprocess.PIPE,
                           text=True, start_new_session=True, env=env)
    procs = [sim]
    done: dict = {}
    try:
        line = sim.stdout.readline()
        if not line.startswith("SITL_PORT"):
            raise RuntimeError("the simulator did not start (see its messages above)")
        port, thrusters, bus = _sitl_port_line(line)
        ap = subprocess.Popen(_autopilot_command(args, speedup, log_dir, port, thrusters, bus,
                                                 gcs), start_new_session=True, env=env)
        procs.append(ap)
        if gcs is not None:
            gcs.start()
            say(f"scripted ground station on udp {gcs.peer}")
        say(f"simulator on tcp 127.0.0.1:{port}, autopilot pid {ap.pid}; {GCS_HELP}")
        _say_bus(thrusters, bus)
        wall0 = time.monotonic()
        while sim.poll() is None and not signals.interrupted:
            if ap.poll() is not None and ap.returncode not in (0, None):
                say(f"autopilot exited with code {ap.returncode}")
                break
            time.sleep(0.05)
        if sim.poll() is None:
            _stop(sim, signal.SIGINT, _grace_s(log_dir / "sitl.rows"))
        for rest in sim.stdout.read().splitlines():
            if rest.startswith("SITL_DONE "):
                done = json.loads(rest[len("SITL_DONE "):])
        wall = done.get("loop_wall_s", time.monotonic() - wall0)
        _stop(ap, signal.SIGINT, _grace_s(log_dir / "autopilot.rows"))
    finally:
        for p in procs:
            _stop(p, signal.SIGKILL, 1.0)
    return sim.returncode, procs[-1].returncode, done, wall


def launch(args) -> dict:
    """Run the two processes; their figures. Logs go to ``--log``, or to a temporary folder
    (``$TMPDIR/rov-sitl-<pid>-*``) removed on every way out of this function."""
    scenario = load_scenario(args.scenario)
    sweep_scratch()                        # folders of launchers killed with SIGKILL
    scratch = None if args.log is not None else make_scratch()
    log_dir = args.log or scratch
    gcs = None
    try:
        log_dir.mkdir(parents=True, exist_ok=True)
        gcs = ScriptedGcs.for_scenario(scenario)   # None unless a gcs_silent / pilot_silent fault
        speedup = args.speedup or scenario.speedup
        with _Signals() as signals:
            sim_exit, ap_exit, done, wall = _run_children(args, speedup, log_dir,
                                                          child_env(scratch), signals, gcs)
            signals.children_stopped()
            _check_exits(sim_exit, ap_exit)
            result = {"scenario": args.scenario, "thrusters": args.thrusters,
                      "controller": args.controller or scenario.controller,
                      "control_rate_hz": scenario.control_rate_hz, "sitl_exit": sim_exit,
                      "autopilot_exit": ap_exit, "log_dir": str(args.log) if args.log else None}
            result.update(_figures(log_dir, scenario, done, wall, keep=args.log is not None))
    finally:
        if gcs is not None:
            gcs.stop()
        if scratch is not None:
            shutil.rmtree(scratch, ignore_errors=True)
    return result


def _figures(log_dir: Path, scenario, done: dict, wall: float, keep: bool) -> dict:
    try:
        truth = _load(log_dir / "sitl.npz", TRUTH_COLUMNS + (RUN_TRUTH_COLUMNS if keep else ()))
        figures = run_figures(log_dir, truth, keep)
    except (OSError, KeyError, ValueError) as exc:
        raise RuntimeError(f"no usable logs in {log_dir}: {exc}") from exc
    return {**run_times(truth, scenario.control_rate_hz, wall), "sitl": done, **figures}


def run_times(truth: dict[str, np.ndarray], control_rate_hz: float, wall: float) -> dict:
    """Simulated time, wall time, their ratio and the tick count, from the SITL's truth."""
    sim_time = float(truth["t"][-1] + 1.0 / control_rate_hz) if len(truth["t"]) else 0.0
    return {"sim_time_s": sim_time, "wall_s": wall,
            "real_time_factor": sim_time / wall if wall > 0 else None,
            "steps": int(len(truth["t"]))}


def _check_exits(sim_exit: int | None, ap_exit: int | None) -> None:
    """What happened, when a process died (not "no usable logs" after the fact)."""
    for name, code in (("simulator", sim_exit), ("autopilot", ap_exit)):
        if code is not None and code < 0:
            raise RuntimeError(f"the {name} was killed by {signal.Signals(-code).name}")
    if ap_exit not in (0, 130, None):                # 130: stopped by us while connecting
        raise RuntimeError(f"the autopilot exited with code {ap_exit} "
                           "(see its messages above)")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="osmc-rov: SITL plus autopilot in MAVLink lockstep")
    ap.add_argument("--scenario", default="default",
                    help="config/scenarios/NAME.yaml (default: disarmed at the surface, real "
                         "time, waiting for ground stations)")
    ap.add_argument("--duration", type=arguments.positive, default=None,
                    help="simulated seconds")
    ap.add_argument("--speedup", default=None,
                    help="X (1 = real time) or max (default: the scenario's, max for scripted "
                         "runs)")
    ap.add_argument("--gcs-peer", action="append", metavar="HOST:PORT", type=arguments.peer,
                    help="where the autopilot sends telemetry (default 127.0.0.1:14550 and "
                         ":14540)")
    ap.add_argument("--state", type=Path, default=None,
                    help="folder where the autopilot keeps its parameters between runs")
    ap.add_argument("--controller", default=None, help="SMC, DSMC, OSMC (default) or PID")
    ap.add_argument("--log", type=Path, default=None,
                    help="keep sitl.npz, autopilot.npz, run.npz and gcs.tlog here")
    ap.add_argument("--json", action="store_true", help="print the run's figures as JSON")
    ap.add_argument("--port", type=arguments.port, default=0,
                    help="lockstep TCP port (0: a free one)")
    ap.add_argument("--link", choices=("local", "tcp"), default="local",
                    help="the lockstep link and the CAN bus: local (Unix-domain sockets, the "
                         "default: both processes are on this machine; Linux only, TCP "
                         "elsewhere) or tcp (the --port and the hub's socketcand port, as "
                         "between two machines)")
    ap.add_argument("--thrusters", choices=("hil", "can", "serial"), default="hil",
                    help="how the autopilot drives the simulated thrusters: hil "
                         "(HIL_ACTUATOR_CONTROLS), can (DroneCAN ESCs on a socketcand bus on "
                         "127.0.0.1), serial (a thruster board: --serial-link)")
    ap.add_argument("--serial-link", choices=SERIAL_LINKS, default=SERIAL_LINK,
                    help=SERIAL_LINK_HELP)
    ap.add_argument("--can-port", type=arguments.port, default=0,
                    help="TCP port of the simulated CAN bus (0: a free one)")
    ap.add_argument("--give-up", type=float, default=30.0,
                    help="the SITL exits after this long without an autopilot")
    args = ap.parse_args(argv)
    try:
        result = launch(args)
    except KeyboardInterrupt:
        say("interrupted: both processes stopped")
        return 130
    except Exception as exc:   # a clear message, not a traceback, for a user at the terminal
        say(f"error: {exc}")
        return 1
    if args.json:
        print(json.dumps(result, indent=1))
    else:
        say(f"{result['scenario']} with {result['controller']}: RMSE {result['rmse_m']:.4f} m "
            f"(after 5 s: {result['rmse_after_5s_m']}), {result['real_time_factor']:.1f}x "
            "real time")
    return 0 if result["sitl_exit"] == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
