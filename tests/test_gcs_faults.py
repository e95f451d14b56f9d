"""Issue 11: the GCS and pilot-input failsafes from their fault scenarios
(config/scenarios/faults/gcs_silent.yaml, pilot_silent.yaml), each run in the full two-process
SITL by benchmarks/failsafes.py with the launcher's scripted ground station
(sitl/scripted_gcs.py) falling silent. Both run in real time (the GCS failsafe's timeout is wall
time), so the delays are asserted with coarse bounds only."""
from __future__ import annotations

import argparse
import re

import numpy as np

from benchmarks.failsafes import row, run_fault, sim_time_s
from sitl.launcher import AUTOPILOT_GCS_PEERS, _gcs_peers
from sitl.scenario import load_scenario
from sitl.scripted_gcs import ScriptedGcs

ARMED_BIT = 128
GCS_SYSID = 255
FAULT_AT_S = 3.0                   # both scenarios


def first_text(msgs, prefix: str):
    found = [m for m in msgs if m.get_type() == "STATUSTEXT" and m.text.startswith(prefix)]
    assert found, f"no STATUSTEXT {prefix!r}"
    return found[0]


def vehicle_beats(msgs) -> list:
    return [m for m in msgs if m.get_type() == "HEARTBEAT" and m.get_srcSystem() == 1]


def gcs_times(msgs, kind: str) -> np.ndarray:
    """Sim times of what the scripted ground station sent (the tlog holds both directions)."""
    return np.array([sim_time_s(msgs, m) for m in msgs
                     if m.get_type() == kind and m.get_srcSystem() == GCS_SYSID])


def assert_silent(times: np.ndarray, start: float, end: float) -> None:
    """Sent before ``start`` and after ``end``, nothing in between (a tick's slack each way)."""
    assert (times < start).any() and (times > end).any(), times
    assert not ((times > start + 0.15) & (times < end - 0.15)).any(), times


def assert_disarmed_from(run, msgs, lost) -> None:
    """Armed in AUTO before the failsafe, disarmed after it, the thrusters at zero."""
    t_lost = sim_time_s(msgs, lost)
    beats = vehicle_beats(msgs)
    before = [m for m in beats if sim_time_s(msgs, m) < t_lost]
    after = [m for m in beats if sim_time_s(msgs, m) > t_lost]
    assert before[-1].base_mode & ARMED_BIT and before[-1].custom_mode == 3, "armed in AUTO"
    assert after and not any(m.base_mode & ARMED_BIT for m in after), "re-armed by itself"
    sitl, cols = run.sitl_log()
    t = sitl[:, cols.index("t")]
    cmds = sitl[:, [i for i, c in enumerate(cols) if c.startswith("cmd")]]
    assert np.abs(cmds[t < FAULT_AT_S]).max() > 0.0, "the thrusters flew before the fault"
    assert np.all(cmds[t > t_lost + 0.2] == 0.0), "thrust after the disarm"


def gcs_line(stderr: str, what: str) -> float:
    m = re.search(r"\[gcs\] t = (\d+\.\d+) s: " + what, stderr)
    assert m, stderr[-3000:]
    return float(m.group(1))


def test_gcs_silent_disarms_after_the_timeout_and_reports_the_heartbeat_back(tmp_path):
    run = run_fault("gcs_silent", tmp_path / "logs")
    assert run.code == 0 and run.result["sitl_exit"] == 0, run.stderr[-3000:]
    assert FAULT_AT_S <= gcs_line(run.stderr, "heartbeat silent for 8 s") < FAULT_AT_S + 0.3
    r = row(run)
    assert 3.5 < r["detected_after_s"] < 6.5, r       # FS_GCS_TIMEOUT 5 s, 1 Hz heartbeats
    msgs = run.tlog()
    lost = first_text(msgs, "GCS heartbeat lost")
    assert lost.text == "GCS heartbeat lost: disarmed" and lost.severity == 2
    back = first_text(msgs, "GCS heartbeat regained")
    assert back.severity == 6 and 11.0 <= sim_time_s(msgs, back) < 12.5
    assert_silent(gcs_times(msgs, "HEARTBEAT"), FAULT_AT_S, 11.0)
    assert_disarmed_from(run, msgs, lost)
    assert "Traceback" not in run.stderr


def test_pilot_silent_lost_manual_control_disarms_and_stays_disarmed(tmp_path):
    run = run_fault("pilot_silent", tmp_path / "logs")
    assert run.code == 0 and run.result["sitl_exit"] == 0, run.stderr[-3000:]
    assert FAULT_AT_S <= gcs_line(run.stderr, "manual control silent for 5 s") < FAULT_AT_S + 0.3
    r = row(run)
    assert 2.5 < r["detected_after_s"] < 4.0, r       # FS_PILOT_TIMEOUT 3 s of sim time
    msgs = run.tlog()
    lost = first_text(msgs, "Lost manual control")
    assert lost.text == "Lost manual control" and lost.severity == 2
    assert not any(m.get_type() == "STATUSTEXT" and m.text.startswith("GCS heartbeat")
                   for m in msgs), "the heartbeat went on: no GCS failsafe"
    assert_silent(gcs_times(msgs, "MANUAL_CONTROL"), FAULT_AT_S, 8.0)
    beats = gcs_times(msgs, "HEARTBEAT")
    beats = beats[(beats > 2.0) & (beats < 9.0)]
    assert np.diff(beats).max() < 1.5, "the GCS heartbeat stopped with the sticks"
    assert_disarmed_from(run, msgs, lost)
    assert "Traceback" not in run.stderr


def test_no_scripted_gcs_and_the_same_peers_without_these_faults():
    assert ScriptedGcs.for_scenario(load_scenario("helix")) is None
    assert ScriptedGcs.for_scenario(load_scenario("faults/leak")) is None
    for peers in (None, ["127.0.0.1:15000"]):
        assert _gcs_peers(argparse.Namespace(gcs_peer=peers), None) == list(peers or [])


def test_the_scripted_gcs_joins_the_default_peers():
    gcs = ScriptedGcs.for_scenario(load_scenario("faults/gcs_silent"))
    try:
        assert gcs is not None and not gcs.sticks            # heartbeat only
        peers = _gcs_peers(argparse.Namespace(gcs_peer=None), gcs)
        assert peers == [*AUTOPILOT_GCS_PEERS, gcs.peer]
    finally:
        gcs.stop()
