"""The thruster links the autopilot drives: one-way latency per frame, and three whole SITL runs.

    python -m benchmarks.thruster_links [--json] [--quick] [--duration S]

1. One-way latency, process to process. A receiver process and a sender process (multiprocessing,
   spawn) exchange frames; every time stamp is ``time.monotonic_ns()``, CLOCK_MONOTONIC, which
   on Linux is one clock for the whole machine, so a stamp taken in the sender compares with one
   taken in the receiver. The sender paces its frames on a fixed grid, as a control loop would
   (never a flood); latency is the receiver's arrival time minus the sender's send time.

   - CAN frame: both open python-can ``socketcand`` buses (``tcp_tune=True``) on a
     ``sitl.can_hub`` in its own process; each frame (extended id, 8 bytes) carries its send
     time in its data; one every 1 ms (a 1 kHz loop).
   - CAN RawCommand: a whole 6-ESC ``uavcan.equipment.esc.RawCommand`` transfer (2 frames), from
     sending its first frame to the receiver's ``Reassembler`` completing it; one every 5 ms
     (200 Hz). The sender keeps its send times, matched afterwards by the 5-bit transfer id.
   - Serial COMMAND: the framed 6-thruster COMMAND written with pyserial to a pty's slave, read
     from the master and decoded with ``FrameParser``; one every 5 ms, matched by the 8-bit
     sequence number. A pty has no baud rate: on the vehicle add the wire time, printed too.

2. Three whole runs, one after the other: ``rov-sitl --scenario helix --speedup max`` with the
   thrusters on HIL_ACTUATOR_CONTROLS, DroneCAN ESCs on the hub and the thruster board on a pty;
   tracking RMSE, real-time factor, the lockstep round trip and the wait for the command on the
   bus, and each RMSE against the HIL run's: acceptance is ``rmse_m <= 1.1 * hil rmse_m``.

Every process started here is stopped on the way out, Ctrl-C and errors included.
"""
from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import select
import signal
import struct
import subprocess
import sys
import time
from dataclasses import dataclass
from typing import Callable

import can
import numpy as np

from autopilot.protocol import dronecan_codec as codec
from autopilot.protocol import serial_frames as serial_link
from autopilot.protocol.thruster_bus import SerialConfig
from sitl.socketcand_hub import RAW_GRACE_S
from sitl.thruster_board import close_pty, open_pty

FRAME_ID = 0x1ABCDE00            # extended id of the time-stamped test frames
NODE_ID = 10                     # the RawCommand sender's DroneCAN node id
ESC_COMMANDS = (0.1, -0.2, 0.3, -0.4, 0.5, -0.6)     # 6 ESCs: a 2-frame RawCommand transfer
THRUSTER_RUNS = ("hil", "can", "serial")
RMSE_BOUND = 1.1                 # acceptance: rmse_m <= 1.1 * the HIL run's
BITS_PER_BYTE = 10               # 8N1: start + 8 data + stop
POLL_S = 0.05                    # receivers' wait for input before checking the stop flag
DRAIN_S = 0.5                    # after the sender's last frame, before the receiver stops
START_TIMEOUT_S = 30.0
HUB_STOP_S = 2.0                 # SIGINT to SIGKILL, the hub
LAUNCHER_STOP_S = 25.0           # the launcher gives each of its two processes 10 s


@dataclass(frozen=True)
class Link:
    """One latency measurement: who sends, who receives, how many, how fast, how to match.

    ``receiver(hub_port, stop, conn)`` sends on ``conn`` first the sender's endpoint (the hub
    port, or the pty's slave path), then, once ``stop`` is set, its (key, arrival ns) pairs;
    ``sender(endpoint, count, period_ns, conn)`` sends its send times (ns) when done.
    """
    name: str
    sender: Callable
    receiver: Callable
    count: int
    period_ms: float
    modulus: int | None          # received keys are this wide; None: a key is the send time


# ----------------------------------------------------------------------- in the child processes

def _child(target: Callable, *args) -> None:
    """Run ``target`` in a child that leaves Ctrl-C to the parent (which stops it)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    target(*args)


def _paced(count: int, period_ns: int):
    """0 .. count-1, each yielded at its slot of a fixed grid (late slots do not shift it)."""
    start = time.monotonic_ns() + period_ns
    for i in range(count):
        delay_ns = start + i * period_ns - time.monotonic_ns()
        if delay_ns > 0:
            time.sleep(delay_ns * 1e-9)
        yield i


def _socketcand(port: int) -> can.BusABC:
    return can.Bus(interface="socketcand", channel="can0", host="127.0.0.1", port=port,
                   tcp_tune=True)


def _can_arrivals(bus: can.BusABC, stop):
    """(frame, arrival ns) until ``stop`` is set."""
    while not stop.is_set():
        msg = bus.recv(timeout=POLL_S)
        if msg is not None:
            yield msg, time.monotonic_ns()


def send_can_frames(port: int, count: int, period_ns: int, conn) -> None:
    with _socketcand(port) as bus:
        for _ in _paced(count, period_ns):
            bus.send(can.Message(arbitration_id=FRAME_ID, is_extended_id=True,
                                 data=struct.pack("<Q", time.monotonic_ns())))
    conn.send([])                          # the frames carry their send times


def receive_can_frames(port: int, stop, conn) -> None:
    with _socketcand(port) as bus:
        conn.send(port)
        conn.send([(struct.unpack("<Q", bytes(msg.data))[0], now)
                   for msg, now in _can_arrivals(bus, stop) if msg.arbitration_id == FRAME_ID])


def send_can_transfers(port: int, count: int, period_ns: int, conn) -> None:
    transfers = [codec.encode_raw_command(ESC_COMMANDS, NODE_ID, tid) for tid in range(32)]
    sent = []
    with _socketcand(port) as bus:
        for i in _paced(count, period_ns):
            sent.append(time.monotonic_ns())
            for msg in transfers[i % 32]:
                bus.send(msg)
    conn.send(sent)


def receive_can_transfers(port: int, stop, conn) -> None:
    reassembler = codec.Reassembler(fast=True)        # as the SITL's ESC nodes decode
    received = []
    with _socketcand(port) as bus:
        conn.send(port)
        for msg, now in _can_arrivals(bus, stop):
            done = reassembler.push(msg)
            if done is not None and done.name == codec.RAW_COMMAND:
                received.append((done.transfer_id, now))
    conn.send(received)


def send_serial(path: str, count: int, period_ns: int, conn) -> None:
    import serial       # pyserial, as on the vehicle

    frames = [serial_link.encode_command(seq, ESC_COMMANDS, armed=True) for seq in range(256)]
    sent = []
    with serial.Serial(path, timeout=0) as port:
        for i in _paced(count, period_ns):
            sent.append(time.monotonic_ns())
            port.write(frames[i % 256])
    conn.send(sent)


def receive_serial(_port: int, stop, conn) -> None:
    master, path = open_pty()
    parser = serial_link.FrameParser()
    received = []
    try:
        conn.send(path)
        while not stop.is_set():
            if not select.select([master], [], [], POLL_S)[0]:
                continue
            try:
                data = os.read(master, 4096)
            except BlockingIOError:
                continue
            now = time.monotonic_ns()
            received += [(f.seq, now) for f in parser.feed(data)
                         if isinstance(f, serial_link.CommandFrame)]
        conn.send(received)
    finally:
        close_pty(master)


# ----------------------------------------------------------------------- in the parent

def _stop_popen(proc: subprocess.Popen, wait_s: float) -> None:
    """SIGINT (the hub and the launcher clean up on it), then SIGKILL after ``wait_s``."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(wait_s)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def _stop_process(proc: mp.Process) -> None:
    if proc.is_alive():
        proc.terminate()
        proc.join(2.0)
    if proc.is_alive():
        proc.kill()
        proc.join()


def _recv(conn, timeout_s: float, what: str):
    if not conn.poll(timeout_s):
        raise RuntimeError(f"no answer from the {what} within {timeout_s:.0f} s")
    return conn.recv()


def _run_pair(link: Link, hub_port: int) -> tuple[list, list]:
    """Start the receiver, then the sender; their (send times, (key, arrival) pairs)."""
    ctx = mp.get_context("spawn")
    stop = ctx.Event()
    rx_conn, rx_child = ctx.Pipe(duplex=False)
    tx_conn, tx_child = ctx.Pipe(duplex=False)
    period_ns = int(link.period_ms * 1e6)
    procs = []
    try:
        procs.append(ctx.Process(target=_child, args=(link.receiver, hub_port, stop, rx_child),
                                 daemon=True))
        procs[-1].start()
        endpoint = _recv(rx_conn, START_TIMEOUT_S, f"{link.name} receiver")
        time.sleep(2 * RAW_GRACE_S)            # the hub forwards to a new client after this
        procs.append(ctx.Process(target=_child, daemon=True,
                                 args=(link.sender, endpoint, link.count, period_ns, tx_child)))
        procs[-1].start()
        run_s = link.count * link.period_ms * 1e-3
        sent = _recv(tx_conn, START_TIMEOUT_S + 2 * run_s, f"{link.name} sender")
        time.sleep(DRAIN_S)
        stop.set()
        received = _recv(rx_conn, START_TIMEOUT_S, f"{link.name} receiver")
    finally:
        for proc in reversed(procs):
            _stop_process(proc)
    return sent, received


def latencies_ns(sent_ns: list, received: list, modulus: int | None) -> list:
    """Arrival minus send time per received item. ``modulus`` None: a key is the send time;
    else a key is the send index modulo ``modulus``, unwrapped (a gap skips the lost ones)."""
    if modulus is None:
        return [arrival - key for key, arrival in received]
    out, index = [], -1
    for key, arrival in received:
        index += 1 + (key - index - 1) % modulus
        if index >= len(sent_ns):
            break
        out.append(arrival - sent_ns[index])
    return out


def latency_figures(link: Link, lat_ns: list) -> dict:
    us = np.asarray(lat_ns, dtype=np.float64) * 1e-3
    out = {"sent": link.count, "received": len(lat_ns), "period_ms": link.period_ms}
    if len(us):
        figures = {"median_us": np.median(us), "p90_us": np.percentile(us, 90),
                   "p99_us": np.percentile(us, 99), "max_us": us.max()}
        out.update({k: round(float(v), 1) for k, v in figures.items()})
    return out


def start_hub() -> tuple[subprocess.Popen, int]:
    hub = subprocess.Popen([sys.executable, "-m", "sitl.can_hub", "--port", "0"],
                           stdout=subprocess.PIPE, text=True)
    line = hub.stdout.readline()
    if not line.startswith("CAN_HUB_PORT "):
        _stop_popen(hub, HUB_STOP_S)
        raise RuntimeError("the CAN hub did not start")
    return hub, int(line.split()[1])


def measure_latencies(quick: bool) -> dict:
    frames, commands = (300, 200) if quick else (2000, 1000)
    links = (Link("can_frame", send_can_frames, receive_can_frames, frames, 1.0, None),
             Link("can_raw_command", send_can_transfers, receive_can_transfers, commands, 5.0, 32),
             Link("serial_command", send_serial, receive_serial, commands, 5.0, 256))
    hub, port = start_hub()
    try:
        out = {}
        for link in links:
            sent, received = _run_pair(link, port)
            out[link.name] = latency_figures(link, latencies_ns(sent, received, link.modulus))
    finally:
        _stop_popen(hub, HUB_STOP_S)
    return out


def serial_wire_time() -> dict:
    """How long the vehicle's UART takes to carry one 6-thruster COMMAND (8N1)."""
    baud = SerialConfig().baudrate
    size = len(serial_link.encode_command(0, ESC_COMMANDS, armed=True))
    return {"command_bytes": size, "baudrate": baud,
            "wire_us": size * BITS_PER_BYTE / baud * 1e6}


def run_sitl(thrusters: str, duration_s: float) -> dict:
    proc = subprocess.Popen([sys.executable, "-m", "sitl.launcher", "--scenario", "helix",
                             "--thrusters", thrusters, "--speedup", "max", "--json",
                             "--duration", str(duration_s)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        out, err = proc.communicate()
    finally:
        _stop_popen(proc, LAUNCHER_STOP_S)
    try:
        run = json.loads(out)
    except json.JSONDecodeError:
        raise RuntimeError(f"rov-sitl --thrusters {thrusters} failed:\n{err[-2000:]}") from None
    link = run.get("sitl") or {}
    return {"rmse_m": run["rmse_m"], "rmse_after_5s_m": run["rmse_after_5s_m"],
            "real_time_factor": run["real_time_factor"], "sim_time_s": run["sim_time_s"],
            "sitl_exit": run["sitl_exit"],
            **{k: link.get(k) for k in ("round_trip_us_median", "round_trip_us_p99",
                                        "bus_wait_us_median", "bus_wait_us_p99",
                                        "unmatched_ticks")}}


def measure_runs(duration_s: float) -> dict:
    runs = {name: run_sitl(name, duration_s) for name in THRUSTER_RUNS}
    hil = runs["hil"]["rmse_m"]
    for run in runs.values():
        rmse = run["rmse_m"]
        ok = rmse is not None and hil is not None
        run["rmse_ratio_to_hil"] = rmse / hil if ok and hil > 0 else None
        run["within_10pct_of_hil"] = ok and rmse <= RMSE_BOUND * hil
    return runs


# ----------------------------------------------------------------------- output

def _fmt(value, spec: str = ".0f") -> str:
    return "-" if value is None else format(value, spec)


def print_table(result: dict) -> None:
    print("one-way latency, process to process (us, CLOCK_MONOTONIC)")
    print(f"{'link':<18}{'period ms':>10}{'sent':>6}{'recv':>6}"
          f"{'median':>8}{'p90':>8}{'p99':>8}{'max':>8}")
    for name, r in result["latency"].items():
        print(f"{name:<18}{r['period_ms']:>10.0f}{r['sent']:>6}{r['received']:>6}"
              + "".join(f"{_fmt(r.get(k)):>8}" for k in ("median_us", "p90_us", "p99_us",
                                                        "max_us")))
    w = result["serial_wire"]
    print(f"a pty has no baud rate: on the vehicle add {w['wire_us']:.0f} us of wire time "
          f"({w['command_bytes']}-byte COMMAND at {w['baudrate']} baud, 8N1)")
    print(f"\nhelix, {result['duration_s']:.0f} s, --speedup max")
    print(f"{'thrusters':<10}{'RMSE m':>9}{'after 5 s':>10}{'RTF':>6}{'rt med':>8}"
          f"{'rt p99':>8}{'bus med':>8}{'bus p99':>8}{'/HIL':>7}  <=1.1")
    for name, r in result["runs"].items():
        print(f"{name:<10}{_fmt(r['rmse_m'], '.4f'):>9}{_fmt(r['rmse_after_5s_m'], '.4f'):>10}"
              f"{_fmt(r['real_time_factor'], '.1f'):>6}"
              + "".join(f"{_fmt(r[k]):>8}" for k in ("round_trip_us_median", "round_trip_us_p99",
                                                      "bus_wait_us_median", "bus_wait_us_p99"))
              + f"{_fmt(r['rmse_ratio_to_hil'], '.3f'):>7}  "
              + ("pass" if r["within_10pct_of_hil"] else "FAIL"))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--quick", action="store_true",
                    help="fewer frames and 10 s runs (a check that it works)")
    ap.add_argument("--duration", type=float, default=None,
                    help="simulated seconds per run (default 60, quick 10)")
    args = ap.parse_args(argv)
    duration = args.duration or (10.0 if args.quick else 60.0)
    try:
        result = {"quick": args.quick, "duration_s": duration,
                  "latency": measure_latencies(args.quick), "serial_wire": serial_wire_time(),
                  "runs": measure_runs(duration)}
    except KeyboardInterrupt:
        print("[thruster_links] interrupted: every process stopped", file=sys.stderr)
        return 130
    if args.json:
        print(json.dumps(result, indent=1))
    else:
        print_table(result)
    return 0


if __name__ == "__main__":
    sys.exit(main())
