"""The SITL and the autopilot as real processes over real TCP (docs/sitl_protocol.md).

Every test starts ``python -m sitl.launcher`` / ``sitl.main`` / ``autopilot.main`` with a free
port (``--port 0``; the SITL prints ``SITL_PORT <n>`` first), a few seconds of simulated time at
most, and the ``procs`` fixture kills whatever is left when the test ends, pass or fail. No
assertion is on the wall clock; the timeouts only stop a hung run.
"""
from __future__ import annotations

import dataclasses
import json
import math
import random
import signal
import socket
import time

import numpy as np
import pytest

from autopilot.protocol.mavlink_dialect import mavlink  # noqa: E402  (before mavutil)
from pymavlink import mavutil  # noqa: E402

from sitl_helpers import Procs, alive, pids_with, wait_gone  # noqa: E402

MAV_TYPE_SUBMARINE = 12
MAV_AUTOPILOT_ARDUPILOTMEGA = 3


def npz_data(path):
    with np.load(path) as f:
        return f["data"].copy(), [str(c) for c in f["columns"]]


def run_launcher(procs: Procs, log_dir, *args, timeout: float = 90.0):
    """``rov-sitl --json --log log_dir ...`` to completion: (exit code, parsed JSON, proc)."""
    procs.mark(str(log_dir))
    proc = procs.start("sitl.launcher", *args, "--json", "--log", log_dir, name="launcher")
    code = proc.wait(timeout)
    out = proc.stdout()
    assert code == 0, f"launcher exited {code}\n--- stdout\n{out}\n--- stderr\n{proc.stderr()}"
    return code, json.loads(out), proc


def read_tlog(path):
    conn = mavutil.mavlink_connection(str(path))
    msgs = []
    try:
        while True:
            m = conn.recv_match(blocking=False)
            if m is None:
                break
            msgs.append(m)
    finally:
        conn.close()
    return msgs


# 1 -----------------------------------------------------------------------------------------

def test_launcher_closes_the_loop_and_writes_logs(procs, tmp_path):
    log_dir = tmp_path / "logs"
    _, res, proc = run_launcher(procs, log_dir, "--scenario", "helix", "--duration", "3")
    assert res["scenario"] == "helix"
    assert res["controller"] == "OSMC"
    assert res["sitl_exit"] == 0
    assert res["sim_time_s"] == pytest.approx(3.0, abs=1e-6)
    assert res["steps"] == 600                          # 200 Hz x 3 s
    assert res["matched_ticks"] == res["steps"]         # every SITL tick has its autopilot row
    assert res["sitl"]["ticks"] == 600 and res["sitl"]["exit"] == 0
    assert math.isfinite(res["rmse_m"])
    assert res["est_rmse_m"] < 0.5                      # the EKF tracks the truth
    for name in ("sitl.npz", "autopilot.npz", "run.npz"):
        assert (log_dir / name).is_file(), name
    sitl, _ = npz_data(log_dir / "sitl.npz")
    ap, ap_columns = npz_data(log_dir / "autopilot.npz")
    assert len(sitl) == 600 and len(ap) == 600
    # the tick's wall time by part (benchmarks/sitl_speed.py): the SITL's phases, and the
    # autopilot's answer (tick read -> answer sent) holding its iteration
    for key in ("bundle_us_mean", "advance_us_mean", "round_trip_us_mean"):
        assert res["sitl"][key] > 0.0, key
    answer, iteration = (ap[:, ap_columns.index(k)] for k in ("answer_us", "iter_us"))
    assert np.all(answer > iteration) and np.all(iteration > 0.0)
    assert np.mean(answer) < res["sitl"]["round_trip_us_mean"]
    tlog = log_dir / "gcs.tlog"
    assert tlog.stat().st_size > 0
    heartbeats = [m for m in read_tlog(tlog) if m.get_type() == "HEARTBEAT"]
    assert heartbeats, "no HEARTBEAT in gcs.tlog"
    assert all(m.type == MAV_TYPE_SUBMARINE and m.autopilot == MAV_AUTOPILOT_ARDUPILOTMEGA
               for m in heartbeats), [(m.type, m.autopilot) for m in heartbeats]
    # the loop's busy share of its vehicle time, per mille, once its first second is done
    loads = [m.load for m in read_tlog(tlog) if m.get_type() == "SYS_STATUS"]
    assert loads and 0 < max(loads) <= 1000, loads
    assert wait_gone(str(log_dir)) == [], "the launcher left a process behind"


# 2 -----------------------------------------------------------------------------------------

def test_paper_helix_over_two_processes_matches_in_process_loop(procs, tmp_path):
    from benchmarks.closed_loop import simulate
    from sitl.scenario import load_scenario

    log_dir = tmp_path / "logs"
    _, res, _ = run_launcher(procs, log_dir, "--scenario", "paper_helix", "--duration", "2")
    assert res["steps"] == 2000 and res["matched_ticks"] == 2000      # 1 kHz x 2 s
    with np.load(log_dir / "run.npz") as run:
        t, truth = run["t"].copy(), run["truth"].copy()
    scenario = dataclasses.replace(load_scenario("paper_helix"), duration_s=2.0)
    ref = simulate(scenario, "OSMC")
    k = np.round(t / scenario.dt_s).astype(int)
    np.testing.assert_allclose(ref["t"][k], t, atol=1e-9)
    diff = np.abs(ref.cols("x", "y", "z")[k] - truth).max()
    assert diff < 1e-3, f"two-process truth departs from the in-process loop by {diff:.3g} m"
    # and the vehicle did move (the comparison is not between two resting vehicles)
    assert np.abs(truth - truth[0]).max() > 0.05


# 3 -----------------------------------------------------------------------------------------

def test_same_seed_gives_bit_identical_truth(procs, tmp_path):
    runs = []
    for i in range(2):
        log_dir = tmp_path / f"run{i}"
        run_launcher(procs, log_dir, "--scenario", "helix", "--duration", "2")
        runs.append(npz_data(log_dir / "sitl.npz"))
    (a, cols_a), (b, cols_b) = runs
    assert cols_a == cols_b
    assert a.shape == (400, len(cols_a))
    assert np.array_equal(a, b), "two runs with the same seed differ"


# 4 -----------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def ctrl_c_run(tmp_path_factory):
    """A long launcher run interrupted with SIGINT once the autopilot flies."""
    workdir = tmp_path_factory.mktemp("ctrl_c")
    procs = Procs(workdir)
    log_dir = workdir / "logs"
    procs.mark(str(log_dir))
    try:
        launcher = procs.start("sitl.launcher", "--scenario", "helix", "--duration", "600",
                               "--speedup", "1", "--log", log_dir, name="launcher")
        err = launcher.wait_for("[autopilot] flying")
        time.sleep(1.0)                                  # let the lockstep loop turn
        ap_pid = int(err.split("autopilot pid ")[1].split(";")[0])
        sitl_pids = [p for p in pids_with(str(log_dir))
                     if b"sitl.main" in open(f"/proc/{p}/cmdline", "rb").read()]
        assert len(sitl_pids) == 1, sitl_pids
        assert alive(ap_pid) and alive(sitl_pids[0])
        launcher.popen.send_signal(signal.SIGINT)
        code = launcher.wait(15.0)
        left = wait_gone(str(log_dir), 5.0)
        yield {"code": code, "stderr": launcher.stderr(), "children": [ap_pid, sitl_pids[0]],
               "left": left, "log_dir": log_dir}
    finally:
        procs.cleanup()


def test_ctrl_c_stops_launcher_and_both_children(ctrl_c_run):
    assert ctrl_c_run["code"] == 130, ctrl_c_run["stderr"]
    assert "interrupted" in ctrl_c_run["stderr"]
    assert "Traceback" not in ctrl_c_run["stderr"]
    assert [p for p in ctrl_c_run["children"] if alive(p)] == []
    assert ctrl_c_run["left"] == [], "a process of the run is still alive"


def test_ctrl_c_leaves_readable_logs(ctrl_c_run):
    for name in ("sitl.npz", "autopilot.npz"):
        data, _ = npz_data(ctrl_c_run["log_dir"] / name)
        assert len(data) > 0


# 5 -----------------------------------------------------------------------------------------

def test_killed_autopilot_does_not_hang_the_sitl(procs):
    # give-up 8 s: the wait also covers the autopilot's start, which takes seconds on a busy
    # machine (imports); the kill below must still end the SITL well within sitl.wait's 15 s
    sitl = procs.start("sitl.main", "--scenario", "helix", "--duration", "600", "--speedup",
                       "1", "--give-up", "8", "--port", "0", name="sitl")
    port = sitl.sitl_port()
    ap = procs.start("autopilot.main", "--scenario", "helix", "--sitl", f"127.0.0.1:{port}",
                     "--no-gcs", "--connect-timeout", "30", name="autopilot")
    ap.wait_for("flying")
    time.sleep(1.5)
    assert sitl.popen.poll() is None
    ap.popen.send_signal(signal.SIGKILL)
    ap.wait(10)
    code = sitl.wait(15.0)
    err = sitl.stderr()
    assert code == 3, err
    assert "autopilot disconnected" in err
    assert "giving up" in err
    done = sitl.sitl_done()
    assert done["exit"] == 3 and done["ticks"] > 0 and done["connections"] == 1


# 6 -----------------------------------------------------------------------------------------

def test_restarted_autopilot_resyncs(procs):
    sitl = procs.start("sitl.main", "--scenario", "helix", "--duration", "4", "--speedup", "1",
                       "--give-up", "10", "--port", "0", name="sitl")
    port = sitl.sitl_port()
    ap_args = ("--scenario", "helix", "--sitl", f"127.0.0.1:{port}", "--no-gcs",
               "--connect-timeout", "30")
    first = procs.start("autopilot.main", *ap_args, name="autopilot1")
    first.wait_for("flying")
    time.sleep(1.0)
    assert sitl.popen.poll() is None, "the SITL finished before the autopilot was killed"
    first.popen.send_signal(signal.SIGKILL)
    first.wait(10)
    second = procs.start("autopilot.main", *ap_args, name="autopilot2")
    code = sitl.wait(60.0)
    err = sitl.stderr()
    assert code == 0, err
    assert "re-syncing" in err
    done = sitl.sitl_done()
    assert done["connections"] == 2, done
    assert done["ticks"] == 800, done                   # 200 Hz x 4 s, none lost or doubled
    assert done["exit"] == 0
    # the new autopilot flew the rest, and stops cleanly on SIGINT
    second.wait_for("flying")
    second.popen.send_signal(signal.SIGINT)
    assert second.wait(15.0) == 0, second.stderr()
    assert "stopped after" in second.stderr()


# 7 -----------------------------------------------------------------------------------------

def _corrupted(mav, time_usec: int) -> bytes:
    """A HIL_ACTUATOR_CONTROLS for the right tick, full thrust, one payload byte flipped:
    only the CRC tells it from a good one."""
    packet = bytearray(mav.hil_actuator_controls_encode(time_usec, [1.0] * 16, 128, 1).pack(mav))
    packet[10 + 16 + 1] ^= 0x01          # header (10), time_usec + flags (16), controls[0]
    return bytes(packet)


def _garbage(rng: random.Random, n: int) -> bytes:
    """Random bytes without the MAVLink start markers 0xFD / 0xFE: a stray marker opens a
    false frame that swallows what follows (see the report on this test file)."""
    return bytes(rng.choice([b for b in range(256) if b not in (0xFD, 0xFE)]) for _ in range(n))


def test_malformed_bytes_and_wrong_time_are_ignored(procs, tmp_path):
    log_dir = tmp_path / "logs"
    sitl = procs.start("sitl.main", "--scenario", "paper_helix", "--duration", "0.01",
                       "--give-up", "5", "--port", "0", "--log", log_dir, name="sitl")
    port = sitl.sitl_port()
    mav = mavlink.MAVLink(None, 1, 1)
    mav.robust_parsing = True
    rng = random.Random(7)
    sensor_times = []
    wrong_time_sent = False
    sock = socket.create_connection(("127.0.0.1", port), timeout=30.0)
    try:
        while True:
            data = sock.recv(65536)
            if not data:
                break                                    # the SITL finished and closed
            for m in mav.parse_buffer(data) or []:
                if m.get_type() != "HIL_SENSOR":
                    continue
                t_us = m.time_usec
                sensor_times.append(t_us)
                if len(sensor_times) == 4 and not wrong_time_sent:
                    wrong_time_sent = True
                    wrong = mav.hil_actuator_controls_encode(t_us + 1000, [1.0] * 16, 128, 1)
                    sock.sendall(wrong.pack(mav))
                    sock.settimeout(0.5)                 # the SITL must keep waiting
                    try:
                        extra = sock.recv(65536)
                    except socket.timeout:
                        extra = b""
                    finally:
                        sock.settimeout(30.0)
                    assert extra == b"", "the SITL moved on after a reply for another tick"
                good = mav.hil_actuator_controls_encode(t_us, [0.0] * 16, 128, 1).pack(mav)
                sock.sendall(_garbage(rng, rng.randint(1, 64)) + _corrupted(mav, t_us)
                             + _garbage(rng, 7) + good)
    finally:
        sock.close()
    code = sitl.wait(30.0)
    assert code == 0, sitl.stderr()
    done = sitl.sitl_done()
    assert done["ticks"] == 10 and done["exit"] == 0, done
    assert wrong_time_sent
    assert sensor_times == [1000 * k for k in range(10)]    # each tick once, in order
    data, cols = npz_data(log_dir / "sitl.npz")
    cmds = data[:, [i for i, c in enumerate(cols) if c.startswith("cmd")]]
    assert cmds.shape == (10, 4)
    assert np.all(cmds == 0.0), "a corrupted or wrong-time reply was applied"


# 8 -----------------------------------------------------------------------------------------

def test_unknown_scenario_is_a_clean_configuration_error(procs):
    ap = procs.start("autopilot.main", "--scenario", "no_such_scenario", "--no-gcs",
                     name="autopilot")
    assert ap.wait(30.0) == 2
    err = ap.stderr()
    assert "configuration error" in err
    assert "no_such_scenario.yaml" in err               # names the file it looked for
    assert "Traceback" not in err

    launcher = procs.start("sitl.launcher", "--scenario", "no_such_scenario", name="launcher")
    assert launcher.wait(30.0) != 0
    err = launcher.stderr()
    assert "[rov-sitl] error:" in err and "no_such_scenario" in err
    assert "Traceback" not in err


def test_a_control_rate_that_does_not_divide_the_physics_rate_is_refused(procs):
    """``--rate`` is checked like the scenario's control_rate_hz: exit 2, no traceback."""
    sim = procs.start("sitl.main", "--scenario", "helix", "--port", "0", "--rate", "300",
                      name="sim")
    assert sim.wait(30.0) == 2
    err = sim.stderr()
    assert "control_rate_hz must divide the physics rate" in err and "Traceback" not in err
