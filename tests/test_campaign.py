"""rov-campaign on real Dask: a LocalCluster, a real ``dask scheduler`` with two ``dask worker``
processes on 127.0.0.1 (one killed mid-way), Ctrl-C and resume, error rows, the SQLite rows."""
from __future__ import annotations

import json
import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

from campaign.cli import run_campaign
from campaign.spec import load_campaign
from campaign.store import RunStore
from campaign.task import execute
from tests.sitl_helpers import _default_signals, free_tcp_port

pytest.importorskip("distributed")


def campaign_file(tmp_path: Path, name: str, body: str) -> Path:
    path = tmp_path / f"{name}.yaml"
    path.write_text(f"name: {name}\nscenario: helix\n{body}")
    return path


def row_count(out: Path) -> int:
    try:
        with sqlite3.connect(out / "runs.sqlite") as db:
            return db.execute("SELECT count(*) FROM runs").fetchone()[0]
    except sqlite3.OperationalError:
        return 0


def wait_rows(out: Path, n: int, proc: subprocess.Popen, timeout_s: float = 120.0) -> None:
    deadline = time.monotonic() + timeout_s
    while row_count(out) < n:
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, f"fewer than {n} rows after {timeout_s} s"
        time.sleep(0.1)


def rov_campaign(*args, **kw) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "campaign.cli", *map(str, args)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True, preexec_fn=_default_signals, **kw)


def test_twelve_runs_on_a_local_cluster_with_error_rows_and_a_resume(tmp_path):
    path = campaign_file(tmp_path, "twelve", """duration_s: 1.0
seeds: 2
grid:
  controller: [OSMC, PID]
  current.speed_mps: [0.0, 0.5, 25.0]      # 25 m/s: refused by the scenario, an error row
""")
    out = tmp_path / "out"
    summary = run_campaign(str(path), out, workers=2, quiet=True)
    assert summary["runs"] == 12 and summary["computed"] == 12 and summary["complete"]
    assert summary["errors"] == 4 and summary["lost"] == 0 and summary["workers"] == 2
    rows = {r.key: r for r in RunStore(out).rows()}
    assert len(rows) == 12
    for row in rows.values():
        fails = row.point["current.speed_mps"] == 25.0
        assert (row.error is not None) == fails, row
        if fails:
            assert "beyond what the plant integrates" in row.error and row.metrics is None
        else:
            assert row.metrics["controller"] == row.point["controller"]
            assert row.worker.startswith("tcp://127.0.0.1:")
    # the same computation as the in-process runner, bit for bit
    spec = next(r for r in load_campaign(str(path)).runs()
                if r.point["current.speed_mps"] == 0.5 and r.point["controller"] == "PID")
    assert execute(spec).metrics["rmse_m"] == rows[spec.key].metrics["rmse_m"]
    with sqlite3.connect(out / "runs.sqlite") as db:
        cols = [c[1] for c in db.execute("PRAGMA table_info(runs)")]
        assert {"controller", "current.speed_mps", "rmse_after_5s_m", "error"} <= set(cols)
    again = run_campaign(str(path), out, workers=1, quiet=True)
    assert again["skipped"] == 12 and again["computed"] == 0 and again["complete"]


def _dask(*args) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "distributed.cli." + args[0], *args[1:]],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)


def _stop(*procs) -> None:
    for proc in procs:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(10)


def _cluster(address: str, port: int, workers: int) -> list[subprocess.Popen]:
    loopback = ("--host", "127.0.0.1", "--dashboard-address", "127.0.0.1:0")   # no other
    return [_dask("dask_scheduler", *loopback, "--port", str(port))] + [
        _dask("dask_worker", address, "--nthreads", "1", *loopback, "--name", f"w{i}")
        for i in range(workers)]


def test_a_real_dask_cluster_losing_a_worker_then_its_scheduler_loses_and_repeats_nothing(
        tmp_path):
    """A scheduler and two workers (``dask scheduler`` / ``dask worker`` on 127.0.0.1): one
    worker kill -9ed mid-way (its tasks go to the other), then the scheduler (the client exits
    1, rows kept); a new cluster and the same command finish it: every run there once."""
    port = free_tcp_port()
    address = f"tcp://127.0.0.1:{port}"
    path = campaign_file(tmp_path, "killed", """duration_s: 3.0
seeds: 6
grid:
  current.speed_mps: [0.0, 0.3, 0.6, 0.9]
""")
    out = tmp_path / "out"
    procs = _cluster(address, port, 2)
    try:
        client = rov_campaign("run", path, "--out", out, "--scheduler", address, "--json")
        wait_rows(out, 3, client)
        _stop(procs[1])                                   # a worker and its nanny, kill -9
        wait_rows(out, 8, client)
        _stop(procs[0])                                   # the scheduler
        _, stderr = client.communicate(timeout=300)
        assert client.returncode == 1, stderr
        assert "the same command runs what is left" in stderr
        kept = {r.key: r.finished_unix for r in RunStore(out).rows()}
        assert 8 <= len(kept) < 24
        _stop(*procs)
        procs = _cluster(address, port, 1)
        again = rov_campaign("run", path, "--out", out, "--scheduler", address, "--json")
        stdout, stderr = again.communicate(timeout=300)
        assert again.returncode == 0, stderr
        summary = json.loads(stdout)
        assert summary["skipped"] == len(kept) and summary["computed"] == 24 - len(kept)
        rows = RunStore(out).rows()
        assert len(rows) == len({r.key for r in rows}) == 24 and all(r.ok for r in rows)
        assert {r.key for r in load_campaign(str(path)).runs()} == {r.key for r in rows}
        assert all(r.finished_unix == kept[r.key] for r in rows if r.key in kept)
    finally:
        _stop(*procs)


def test_ctrl_c_keeps_the_rows_and_the_same_command_resumes_without_recomputing(tmp_path):
    path = campaign_file(tmp_path, "interrupted", """duration_s: 2.0
seeds: 3
grid:
  current.speed_mps: [0.0, 0.2, 0.4, 0.6]
""")
    out = tmp_path / "out"
    first = rov_campaign("run", path, "--out", out, "--workers", "1")
    wait_rows(out, 2, first)
    os.killpg(first.pid, signal.SIGINT)                   # Ctrl-C: the whole process group
    _, stderr = first.communicate(timeout=60)
    assert first.returncode == 130, stderr
    assert "the same command resumes" in stderr
    before = {r.key: r.finished_unix for r in RunStore(out).rows()}
    assert 2 <= len(before) < 12
    second = rov_campaign("run", path, "--out", out, "--workers", "2", "--json")
    stdout, stderr = second.communicate(timeout=300)
    assert second.returncode == 0, stderr
    summary = json.loads(stdout)
    assert summary["skipped"] == len(before) and summary["computed"] == 12 - len(before)
    after = {r.key: r.finished_unix for r in RunStore(out).rows()}
    assert len(after) == 12 and all(after[k] == t for k, t in before.items())


def test_without_dask_rov_campaign_says_how_to_get_it(tmp_path):
    path = campaign_file(tmp_path, "nodask", "duration_s: 1.0\n")
    code = ("import sys; sys.modules['distributed'] = None\n"
            "from campaign.cli import main\n"
            f"sys.exit(main(['run', {str(path)!r}, '--out', {str(tmp_path / 'o')!r}]))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode != 0
    assert "pip install 'osmc-rov[campaign]'" in proc.stderr + proc.stdout
