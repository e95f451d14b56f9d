"""No orphans, no litter: the launcher's children die with it however it dies, and no run
leaves a temporary folder (autopilot/protocol/lifeline.py, benchmarks/kill_campaign.py)."""
from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import time

import pytest

from autopilot.protocol.lifeline import Lifeline, sweep_scratch
from benchmarks import kill_campaign
from benchmarks.run_procs import alive, run_pids, start_launcher, wait_gone


@pytest.fixture
def run(tmp_path):
    """Start launchers with TMPDIR = tmp_path/tmp; whatever of their runs is left is killed."""
    tmpdir = tmp_path / "tmp"
    tmpdir.mkdir()
    started = []

    def start(*args):
        proc = start_launcher(["--port", "0", "--can-port", "0", *args], tmpdir, tmp_path,
                              f"launcher{len(started)}")
        started.append(proc)
        return proc

    start.tmpdir, start.out = tmpdir, tmp_path
    yield start
    for proc in started:
        for pid in run_pids(proc.pid):
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        proc.wait(10)


def _wait_flying(run, proc, name: str, timeout: float = 90.0) -> dict[int, str]:
    err = run.out / f"{name}.err"
    deadline = time.monotonic() + timeout
    while "flying" not in err.read_text():
        assert proc.poll() is None, err.read_text()
        assert time.monotonic() < deadline, err.read_text()
        time.sleep(0.05)
    pids = run_pids(proc.pid)
    assert sorted(pids.values()) == ["autopilot", "launcher", "sitl"], pids
    return pids


def _litter(tmpdir, timeout: float = 2.0) -> list[str]:
    deadline = time.monotonic() + timeout
    while True:
        left = sorted(str(p.relative_to(tmpdir)) for p in tmpdir.rglob("*"))
        if not left or time.monotonic() > deadline:
            return left
        time.sleep(0.05)


def test_a_launcher_killed_with_sigkill_leaves_no_child_and_no_folder(run):
    proc = run("--scenario", "helix", "--duration", "120", "--speedup", "1")
    pids = _wait_flying(run, proc, "launcher0")
    assert len(list(run.tmpdir.iterdir())) == 1           # its scratch folder, logs streaming
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(5)
    left, _ = wait_gone(pids, 2.0)
    assert left == [], f"still running 2 s after the launcher died: {left}"
    assert _litter(run.tmpdir) == []


def test_sigterm_stops_both_children_and_removes_the_folder(run):
    proc = run("--scenario", "helix", "--duration", "120", "--speedup", "1")
    pids = _wait_flying(run, proc, "launcher0")
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(30) == 130
    assert [p for p in pids if alive(p)] == []
    assert _litter(run.tmpdir, 0.0) == []
    err = (run.out / "launcher0.err").read_text()
    assert "stopped after" in err                          # the autopilot's orderly exit


def test_runs_that_end_or_fail_leave_no_folder(run):
    ok = run("--scenario", "helix", "--duration", "1")
    assert ok.wait(90) == 0
    assert _litter(run.tmpdir, 0.0) == []
    failing = run("--scenario", "helix", "--duration", "120", "--speedup", "1")
    pids = _wait_flying(run, failing, "launcher1")
    os.kill(next(p for p, r in pids.items() if r == "autopilot"), signal.SIGKILL)
    assert failing.wait(30) == 1                           # no usable logs: an error, cleaned
    assert _litter(run.tmpdir, 0.0) == []


def test_the_next_launcher_sweeps_the_folders_of_dead_launchers(tmp_path):
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    stale = tmp_path / f"rov-sitl-{dead.pid}-abcd"
    live = tmp_path / f"rov-sitl-{os.getppid()}-efgh"
    other = tmp_path / "rov-sitl-k2j3h4"                  # not ours (the old naming): kept
    for d in (stale, live, other):
        (d / "sub").mkdir(parents=True)
    assert sweep_scratch(str(tmp_path)) == [stale]
    assert not stale.exists() and live.exists() and other.exists()


def test_the_last_child_to_leave_removes_the_scratch_folder(tmp_path):
    scratch = tmp_path / "rov-sitl-1-x"
    scratch.mkdir()
    for name in ("sitl.rows", "autopilot.rows", "gcs.tlog"):
        (scratch / name).write_bytes(b"x")
    sitl, ap = Lifeline(1, scratch), Lifeline(1, scratch)
    sitl.leave(("sitl.rows", "sitl.npz"))
    assert scratch.exists()                               # the autopilot's files are there
    ap.leave(("autopilot.rows", "gcs.tlog"))
    assert not scratch.exists()
    assert Lifeline(os.getppid()).gone is False and Lifeline(1).gone is True
    assert Lifeline().gone is False                      # not started by a launcher


def test_a_short_kill_campaign(tmp_path):
    """benchmarks/kill_campaign.py, one trial per target (the report runs 20 each)."""
    args = argparse.Namespace(trials=1, targets="launcher,sitl,autopilot", scenario="helix",
                              duration=30.0, max_delay_s=4.0, state=tmp_path / "state",
                              seed=3)
    out = kill_campaign.campaign(args)
    assert out["ok"], out["trials"]
    assert all(s["killed"] == 1 for s in out["summary"].values()), out["trials"]
