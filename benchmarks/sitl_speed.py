"""Speed of the lockstep SITL: where a tick's wall time goes, and the floor under it.

    python -m benchmarks.sitl_speed [--json] [--duration S] [--thrusters hil can serial]
                                    [--repeats N]

Three parts, in one run, and issue 14's ratios from them (``can_over_hil``,
``serial_over_hil``: real-time factors; ``hil_tick_over_compute``: the lockstep tick's wall time
over the same tick computed in one process), of the median runs and (``paired``) as the median
of each round's ratio:

- ``cases``: ``rov-sitl --speedup max`` on ``helix`` (realistic sensors, EKF, vectored6
  thrusters, 200 Hz control) with each of ``--thrusters`` (hil, can, serial; ``--repeats`` runs
  each, taken in turn with ``in_process``'s, the median reported with all the factors), and on
  ``paper_helix`` (ideal sensors, 1 kHz, hil): real-time factor, wall time per tick, and from
  the autopilot's log the cost of each iteration (estimator + guidance + controller +
  allocation, timed inside the autopilot; I/O excluded); ``phases_us``, the tick's wall time
  by part as the two processes time it, means that add up to the tick (``phases``).
- ``in_process``: ``helix`` in one process (campaign/runner.py, the same pipeline and the same
  MAVLink bytes) as this install runs it (``compiled_modules``: how many of config/compiled.py's
  modules are the compiled ones), each tick timed whole, a run in each round of the cases (the
  median run; ``hil_tick_over_compute`` is hil's tick over its mean tick); and its
  ``stages``, a perf_counter timer around each stage, per tick: SITL physics (plant,
  thrusters, current substeps), sensors, sensor encode, autopilot decode, estimator, vehicle
  core (modes, failsafes, guidance), controller, allocation, output encode (HIL_ACTUATOR_CONTROLS)
  and the rest (the MAVLink parse on both sides, logs); medians and p99 in us. The timers are
  put around the runner's objects here, in the benchmark: the code under test has none, so
  they cost nothing when it is not measured (each adds ~0.2 us to its stage). Compiled
  classes take no wrapper: with compiled modules the stages are timed in a child process that
  runs the sources (``OSMC_ROV_PURE_PYTHON=1``), the shares of the plain form.
- ``floor``: a bare two-process ping-pong over each link, ``local`` (the Unix-domain socket
  ``rov-sitl`` uses) and ``tcp`` (127.0.0.1, TCP_NODELAY), both ends busy-polling as
  ``--speedup max`` does, with the sizes of a helix tick's bundle and answer: the round trip
  no lockstep over that link can beat. The helix on hil also runs over TCP (``link``), the
  link two machines use.

``host``: a fixed pure-Python loop's seconds before and after (``host_probe``): the spell of a
shared machine the figures come from (this 2-core one's speed swings by 2x within minutes).

Targets (issue 14): autopilot iteration median <= 40 us at 200 Hz, p99 <= 120 us.
"""
from __future__ import annotations

import argparse
import json
import os
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from autopilot.protocol.transport import local_address
from config import compiled

THRUSTERS = ("hil", "can", "serial")
STAGES = ("sitl_physics", "sensors", "sensor_encode", "autopilot_decode", "estimator", "core",
          "controller", "allocation", "output_encode")      # in_process's timed stages
PONG_TRIPS = 5000
PONG_MAX_S = 5.0                  # a loaded machine: stop the ping-pong after this long


# ---------------------------------------------------------------- two processes (rov-sitl)

def measure(scenario: str, duration_s: float, thrusters: str = "hil",
            link: str = "local") -> dict:
    with tempfile.TemporaryDirectory(prefix="sitl-speed-") as tmp:
        proc = subprocess.run([sys.executable, "-m", "sitl.launcher", "--scenario", scenario,
                               "--duration", str(duration_s), "--json", "--log", tmp,
                               "--thrusters", thrusters, "--link", link],
                              capture_output=True, text=True, timeout=600)
        if proc.returncode != 0:
            raise RuntimeError(f"rov-sitl {scenario} --thrusters {thrusters} --link {link} "
                               f"failed:\n{proc.stderr}")
        run = json.loads(proc.stdout)
        with np.load(Path(tmp) / "autopilot.npz") as f:
            cols = [str(c) for c in f["columns"]]
            iter_us = f["data"][:, cols.index("iter_us")]
            answer_us = f["data"][:, cols.index("answer_us")]
    tick_us = run["wall_s"] / run["steps"] * 1e6 if run["steps"] else None
    return {"scenario": scenario, "thrusters": thrusters, "link": link,
            "control_rate_hz": run["control_rate_hz"],
            "sim_time_s": run["sim_time_s"], "wall_s": run["wall_s"],
            "real_time_factor": run["real_time_factor"], "tick_us": tick_us,
            "iteration_us_median": float(np.median(iter_us)),
            "iteration_us_p99": float(np.percentile(iter_us, 99)),
            "iterations": int(len(iter_us)), "rmse_m": run["rmse_m"],
            "phases_us": phases(run["sitl"], answer_us, tick_us)}


def phases(sitl: dict, answer_us: np.ndarray, tick_us: float) -> dict:
    """Where a two-process tick's wall time goes, means in us (they add up to ``tick_us``, the
    run's wall time over its ticks): the SITL's sampling and encoding (``sitl_bundle``), its
    world's advance (``sitl_advance``), the round trip from its bundle sent to the tick's
    command in hand (``round_trip``) and the rest of its loop (``sitl_other``). Of the round
    trip, the autopilot's part from reading the tick to its answer sent
    (``autopilot_answer``: decode, iteration, output encode and write) and the rest
    (``link``: the two hops, write, wake-up and read, the SITL's parse of the answer and, for
    a bus, the command's way over it)."""
    answer = float(np.mean(answer_us))
    bundle, advance = sitl["bundle_us_mean"], sitl["advance_us_mean"]
    trip = sitl["round_trip_us_mean"]
    return {"sitl_bundle": bundle, "sitl_advance": advance, "round_trip": trip,
            "sitl_other": tick_us - bundle - advance - trip, "autopilot_answer": answer,
            "link": trip - answer}


# ---------------------------------------------------------------- one process, per stage

class StageClock:
    """Per-tick sums of the wall time spent in wrapped calls, by stage name."""

    def __init__(self):
        self.tick: dict[str, float] = {}
        self.rows: list[dict[str, float]] = []

    def wrap(self, obj, attr: str, stage: str):
        """Time ``obj.attr``; returns the undo. On the instance where it can be; a class with
        ``__slots__`` gets a class-level wrapper of its function (every instance timed until
        the undo puts the function back: nothing stays patched after the measure)."""
        tick = self.tick
        pc = time.perf_counter

        def timer(inner):
            def timed(*args, **kwargs):
                t0 = pc()
                try:
                    return inner(*args, **kwargs)
                finally:
                    tick[stage] = tick.get(stage, 0.0) + pc() - t0
            return timed
        try:
            setattr(obj, attr, timer(getattr(obj, attr)))
            return lambda: delattr(obj, attr)
        except AttributeError:                      # __slots__
            cls = type(obj)
            own = cls.__dict__.get(attr)
            setattr(cls, attr, timer(getattr(cls, attr)))
            return lambda: setattr(cls, attr, own) if own is not None else delattr(cls, attr)

    def end_tick(self, total_s: float) -> None:
        row = dict(self.tick)
        row["tick"] = total_s
        self.rows.append(row)
        self.tick.clear()


def in_process(duration_s: float, runs: list[dict] | None = None) -> dict:
    """The helix in one process as this install runs it (compiled or not), each tick timed
    whole (``in_process_tick``; of ``runs``, the median one), and the stage breakdown
    (``in_process_stages``) beside it."""
    return {**median_run(runs or [in_process_tick(duration_s)]),
            "stages": in_process_stages(duration_s)}


def in_process_tick(duration_s: float) -> dict:
    """One run of the helix in one process, each tick timed whole: the two processes' own
    compute without the link between them."""
    from campaign.runner import InProcessRun

    run = InProcessRun("helix", duration_s)
    ticks: list[float] = []
    wall = _fly(run, ticks.append)
    return {"scenario": "helix", "compiled_modules": len(compiled.in_use()), "ticks": run.ticks,
            "wall_s": wall, "real_time_factor": run.world.time_s / wall,
            "tick_us_median": float(np.median(ticks)) * 1e6}


def median_run(runs: list[dict]) -> dict:
    """The median of ``runs`` by real-time factor, with all their factors beside it (in the
    runs' order: round by round)."""
    rs = sorted(runs, key=lambda r: r["real_time_factor"])
    return {**rs[len(rs) // 2], "runs": len(rs),
            "real_time_factors": [r["real_time_factor"] for r in runs]}


def in_process_stages(duration_s: float) -> dict:
    """Per-stage times of the helix in one process (see the module doc). The timers wrap
    methods, which compiled classes do not allow: with compiled modules in use the breakdown
    runs in a child process on the sources (``OSMC_ROV_PURE_PYTHON``), so it shows the shares
    of the plain form; the compiled form's whole tick is ``in_process``'s."""
    if compiled.in_use():
        env = {**os.environ, compiled.PURE_ENV: "1"}
        proc = subprocess.run([sys.executable, "-m", "benchmarks.sitl_speed", "--stages",
                               str(duration_s)], capture_output=True, text=True, env=env,
                              timeout=600, check=True)
        return json.loads(proc.stdout)
    from campaign.runner import InProcessRun

    run = InProcessRun("helix", duration_s)
    clock = StageClock()
    world, rt = run.world, run.runtime
    p = rt.pipeline
    targets = ((world, "advance"), (world, "sample"), (run.ticker, "bundle"),
               (rt.decoder, "decode"), (p, "estimate_step"), (rt.core, "step"),
               (p.controller, "step"), (p.allocator, "allocate"), (rt.output, "send"))
    undo = [clock.wrap(obj, attr, stage) for (obj, attr), stage in zip(targets, STAGES)]
    try:
        return _timed_run(run, clock)
    finally:
        for put_back in undo:
            put_back()


def _fly(run, each_tick) -> float:
    """Tick ``run`` to its end, ``each_tick(seconds)`` after each tick; the wall time (s)."""
    world, pc = run.world, time.perf_counter
    start = pc()
    while world.time_s < run.duration_s - 1e-9:
        t0 = pc()
        run.tick()
        each_tick(pc() - t0)
    return pc() - start


def _timed_run(run, clock: StageClock) -> dict:
    world = run.world
    sizes = {"bundle": [], "answer": []}
    take = run.link.take

    def take_sized():
        out = take()
        sizes["answer"].append(len(out))
        return out
    run.link.take = take_sized
    bundle = run.ticker.bundle

    def bundle_sized():
        out = bundle()
        sizes["bundle"].append(len(out[0]))
        return out
    run.ticker.bundle = bundle_sized
    wall = _fly(run, clock.end_tick)
    return {"form": "source", "ticks": run.ticks, "wall_s": wall,
            "real_time_factor": world.time_s / wall, "stages_us": _stage_figures(clock.rows),
            "bundle_bytes_median": int(np.median(sizes["bundle"])),
            "answer_bytes_median": int(np.median(sizes["answer"]))}


def _stage_figures(rows: list[dict[str, float]]) -> dict:
    """Median and p99 per stage (us per tick); physics without the sensors inside it, and
    ``other``: the tick less every timed stage (parsing on both sides, logs, the loop)."""
    names = list(STAGES)
    table = {n: np.array([r.get(n, 0.0) for r in rows]) * 1e6 for n in names + ["tick"]}
    table["sitl_physics"] = table["sitl_physics"] - table["sensors"]
    autopilot = ("estimator", "core", "controller", "allocation")
    table["autopilot_iteration"] = sum(table[n] for n in autopilot)
    table["other"] = table["tick"] - sum(table[n] for n in names)
    return {n: {"median": float(np.median(v)), "p99": float(np.percentile(v, 99))}
            for n, v in table.items()}


# ---------------------------------------------------------------- the floor: bare ping-pong

def _recv_exactly(sock: socket.socket, n: int) -> None:
    """Busy-poll until ``n`` bytes have come (what --speedup max does: no sleep)."""
    got = 0
    while got < n:
        try:
            data = sock.recv(n - got)
        except BlockingIOError:
            continue
        if not data:
            raise ConnectionError("the other end closed")
        got += len(data)


def _connect(link: str, port: int) -> socket.socket:
    if link == "local":
        sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        sock.connect(local_address(port))
    else:
        sock = socket.create_connection(("127.0.0.1", port))
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    sock.setblocking(False)
    return sock


def _listen(link: str) -> tuple[socket.socket, int]:
    """A listener for ``link`` and the port that names it (the local name takes a free TCP
    port's number, as the SITL's does)."""
    tcp = socket.create_server(("127.0.0.1", 0))
    port = tcp.getsockname()[1]
    if link == "tcp":
        return tcp, port
    local = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    local.bind(local_address(port))
    local.listen(1)
    tcp.close()
    return local, port


def pong(link: str, port: int, request: int, answer: int) -> None:
    """The far end: answer ``answer`` bytes to each ``request`` bytes, until EOF."""
    sock = _connect(link, port)
    reply = bytes(answer)
    try:
        while True:
            _recv_exactly(sock, request)
            sock.sendall(reply)
    except (ConnectionError, OSError):
        pass


def ping_pong(request: int, answer: int, link: str = "local", trips: int = PONG_TRIPS) -> dict:
    """Round trips of ``request`` bytes out and ``answer`` bytes back to a second process, over
    ``link`` (local: a Unix-domain socket; tcp: 127.0.0.1 with TCP_NODELAY)."""
    listener, port = _listen(link)
    child = subprocess.Popen([sys.executable, "-m", "benchmarks.sitl_speed", "--pong", link,
                              str(port), str(request), str(answer)])
    try:
        conn, _ = listener.accept()
        if link == "tcp":
            conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        conn.setblocking(False)
        out = bytes(request)
        rtt = []
        pc = time.perf_counter
        end = pc() + PONG_MAX_S
        while len(rtt) < trips and pc() < end:
            t0 = pc()
            conn.sendall(out)
            _recv_exactly(conn, answer)
            rtt.append(pc() - t0)
        conn.close()
    finally:
        listener.close()
        child.wait(timeout=10)
    rtt = np.array(rtt[len(rtt) // 10:]) * 1e6       # the first tenth: warm-up
    return {"link": link, "request_bytes": request, "answer_bytes": answer, "trips": len(rtt),
            "round_trip_us_median": float(np.median(rtt)),
            "round_trip_us_p99": float(np.percentile(rtt, 99))}


# ---------------------------------------------------------------- the host

PROBE_LOOPS = 3_000_000


def host_probe(loops: int = PROBE_LOOPS) -> float:
    """Seconds of a fixed pure-Python loop: how fast the host runs Python just now. A shared
    machine's speed swings (this 2-core one's by 2x within minutes); the probe before and after
    the cases says which spell the figures were taken in."""
    start = time.perf_counter()
    total = 0
    for i in range(loops):
        total += i * i
    return time.perf_counter() - start


# ---------------------------------------------------------------- report

def helix_cases(thrusters: list[str], duration_s: float,
                repeats: int) -> tuple[list[dict], list[dict]]:
    """Each thruster path's median run (by real-time factor) of ``repeats``, hil's over TCP
    beside its local link, and the helix in one process (``in_process_tick``, its runs): the
    paths taken in turn, round after round, so that a slow spell of a shared machine falls
    on all of them alike."""
    paths = [(t, "local") for t in thrusters] + ([("hil", "tcp")] if "hil" in thrusters else [])
    runs: dict[tuple[str, str], list[dict]] = {p: [] for p in paths}
    one: list[dict] = []
    for _ in range(max(1, repeats)):
        for t, link in paths:
            runs[t, link].append(measure("helix", duration_s, t, link))
        one.append(in_process_tick(duration_s))
    return [median_run(rs) for rs in runs.values()], one


def ratios(cases: list[dict], one: dict) -> dict:
    """Issue 14's ratios: can and serial RTF over hil's, and hil's lockstep tick over the same
    tick computed in one process (the two processes' own compute, without the link); of the
    median runs, and (``paired``) round by round, the median of each round's ratio: a swing
    of the host longer than a round then falls on both sides of a ratio."""
    helix = {c["thrusters"]: c for c in cases
             if c["scenario"] == "helix" and c["link"] == "local"}
    hil = helix.get("hil")
    compute_us = one["wall_s"] / one["ticks"] * 1e6
    out: dict = {f"{t}_over_hil": helix[t]["real_time_factor"] / hil["real_time_factor"]
                 if hil and t in helix else None for t in ("can", "serial")}
    out["hil_tick_over_compute"] = hil["tick_us"] / compute_us if hil else None
    out["paired"] = {f"{t}_over_hil": _paired(helix[t], hil) if hil and t in helix else None
                     for t in ("can", "serial")}
    # the same helix in both: the ticks' wall times are in the inverse ratio of the factors
    out["paired"]["hil_tick_over_compute"] = _paired(one, hil) if hil else None
    return out


def _paired(num: dict, den: dict) -> float:
    """The median over the rounds of ``num``'s real-time factor over ``den``'s."""
    return float(np.median([a / b for a, b in zip(num["real_time_factors"],
                                                  den["real_time_factors"])]))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--duration", type=float, default=60.0,
                    help="simulated seconds per case (60: issue 14's helix)")
    ap.add_argument("--thrusters", nargs="+", choices=THRUSTERS, default=list(THRUSTERS),
                    help="thruster paths for the helix (default: all three)")
    ap.add_argument("--repeats", type=int, default=5,
                    help="runs of each helix case and of the helix in one process, "
                         "interleaved; the median run is reported (5)")
    ap.add_argument("--pong", nargs=4, help=argparse.SUPPRESS)   # the floor's far end
    ap.add_argument("--stages", type=float, help=argparse.SUPPRESS)   # in_process_stages' child
    args = ap.parse_args(argv)
    if args.pong:
        link, *sizes = args.pong
        pong(link, *map(int, sizes))
        return 0
    if args.stages:
        print(json.dumps(in_process_stages(args.stages)))
        return 0
    probe_before = host_probe()
    cases, one_runs = helix_cases(args.thrusters, args.duration, args.repeats)
    cases.append(measure("paper_helix", args.duration))
    one = in_process(args.duration, one_runs)
    sizes = one["stages"]
    floor = {link: ping_pong(sizes["bundle_bytes_median"], sizes["answer_bytes_median"], link)
             for link in ("local", "tcp")}
    summary = ratios(cases, one)
    host = {"probe_s_before": probe_before, "probe_s_after": host_probe(),
            "probe_loops": PROBE_LOOPS}
    if args.json:
        print(json.dumps({"cases": cases, "in_process": one, "floor": floor, "host": host,
                          **summary}, indent=1))
        return 0
    print(f"{'scenario':<14}{'thrusters':>10}{'link':>6}{'rate Hz':>8}{'RTF':>8}{'tick us':>9}"
          f"{'iter median us':>16}{'iter p99 us':>13}")
    for r in cases:
        print(f"{r['scenario']:<14}{r['thrusters']:>10}{r['link']:>6}{r['control_rate_hz']:>8.0f}"
              f"{r['real_time_factor']:>8.1f}{r['tick_us']:>9.0f}"
              f"{r['iteration_us_median']:>16.1f}{r['iteration_us_p99']:>13.1f}")
    print("\nper tick, means (us): " + "; ".join(
        f"{r['scenario']} {r['thrusters']} {r['link']}: "
        + ", ".join(f"{k} {v:.1f}" for k, v in r["phases_us"].items()) for r in cases))
    print(f"\nin process, helix: {one['real_time_factor']:.1f}x real time "
          f"({one['compiled_modules']} modules compiled), {one['tick_us_median']:.1f} us a tick; "
          f"per tick from the sources (us):")
    for name, v in one["stages"]["stages_us"].items():
        print(f"  {name:<20}{v['median']:>9.1f} median{v['p99']:>9.1f} p99")
    paired = summary["paired"]
    print("\n" + ", ".join(f"{k} {v:.2f}" for k, v in summary.items()
                           if isinstance(v, float)))
    print("round by round (medians): " + ", ".join(f"{k} {v:.2f}" for k, v in paired.items()
                                                   if v is not None))
    for f in floor.values():
        print(f"floor ({f['link']}): ping-pong {f['request_bytes']} B / {f['answer_bytes']} B "
              f"between two processes: {f['round_trip_us_median']:.1f} us median, "
              f"{f['round_trip_us_p99']:.1f} us p99")
    print(f"host probe ({PROBE_LOOPS} pure-Python loops): {host['probe_s_before']:.3f} s before, "
          f"{host['probe_s_after']:.3f} s after")
    return 0


if __name__ == "__main__":
    sys.exit(main())
