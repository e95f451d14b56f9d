"""Logs stream to disk in chunks and reassemble to the arrays an in-memory log saved
(autopilot/protocol/row_log.py); nothing grows in memory with the run's length."""
from __future__ import annotations

import numpy as np
import pytest

from autopilot.protocol import row_log
from autopilot.protocol.row_log import RowWriter, assemble, npz_chunks, stream_rows
from autopilot.runtime import Pipeline, RunLog
from autopilot.settings import settings_from_scenario
from sitl.metrics import RecentSamples
from sitl.scenario import load_scenario
from sitl.world import TickLog, World


def _rows(n: int, width: int, seed: int = 0) -> list[tuple]:
    rng = np.random.default_rng(seed)
    data = rng.normal(size=(n, width))
    data[::7, 3] = np.nan                       # a MANUAL tick: no reference
    return [tuple(float(v) for v in row) for row in data]


@pytest.mark.parametrize("n", [0, 1, 1023, 1024, 1025, 5000])
def test_chunks_reassemble_to_what_savez_compressed_writes(tmp_path, n):
    names = [f"c{i}" for i in range(5)]
    rows = _rows(n, 5)
    w = RowWriter(tmp_path / "x.rows", names, chunk_rows=1024)
    for r in rows:
        w.add(r)
        assert w.held < 1024                    # at most one chunk in memory
    w.save(tmp_path / "x.npz")
    assert not (tmp_path / "x.rows").exists()
    expected = np.array(rows, dtype=float).reshape(n, 5)
    np.savez_compressed(tmp_path / "ref.npz", data=expected, columns=np.array(names))
    with np.load(tmp_path / "x.npz") as got, np.load(tmp_path / "ref.npz") as ref:
        assert sorted(got.files) == sorted(ref.files) == ["columns", "data"]
        assert got["data"].dtype == ref["data"].dtype and got["data"].shape == (n, 5)
        np.testing.assert_array_equal(got["data"], ref["data"])     # NaN == NaN here
        assert got["data"].tobytes() == ref["data"].tobytes()       # bit for bit
        assert list(got["columns"]) == list(ref["columns"])


def test_a_row_with_a_value_not_known_yet_holds_nan_there(tmp_path):
    w = RowWriter(tmp_path / "n.rows", ["t", "v", "ok"], chunk_rows=4)
    for row in [(0.0, 1.5, True), (0.005, None, False), (0.01, 2, 1)]:
        w.add(row)
    with pytest.raises(ValueError, match="2 values for 3 columns"):
        w.add((0.015, 1.0))
    w.save(tmp_path / "n.npz")
    with np.load(tmp_path / "n.npz") as f:
        np.testing.assert_array_equal(f["data"], [[0.0, 1.5, 1.0], [0.005, np.nan, 0.0],
                                                  [0.01, 2.0, 1.0]])


def test_npz_chunks_read_back_the_same_rows(tmp_path, monkeypatch):
    rows = _rows(3000, 4, seed=1)
    w = RowWriter(tmp_path / "y.rows", list("abcd"), chunk_rows=100)
    for r in rows:
        w.add(r)
    w.save(tmp_path / "y.npz")
    columns, total, chunks = npz_chunks(tmp_path / "y.npz", chunk_rows=512)
    parts = list(chunks)
    assert columns == list("abcd") and total == 3000
    assert max(len(p) for p in parts) == 512
    assert np.concatenate(parts).tobytes() == np.array(rows).tobytes()


def test_a_killed_writer_leaves_a_readable_stream(tmp_path):
    """What a SIGKILL leaves: the chunks written so far; a torn last row is left out."""
    w = RowWriter(tmp_path / "z.rows", ["t", "v"], chunk_rows=10)
    for i in range(25):
        w.add((i * 0.005, float(i)))
    w._file.flush()                              # no close: the process died here
    with open(tmp_path / "z.rows", "ab") as f:
        f.write(b"\x00" * 5)                     # half a value
    columns, rows = stream_rows(tmp_path / "z.rows")
    assert columns == ["t", "v"] and rows == 20
    assert row_log.last_value(tmp_path / "z.rows", 1) == 19.0
    assemble(tmp_path / "z.rows", tmp_path / "z.npz")
    with np.load(tmp_path / "z.npz") as f:
        assert f["data"][:, 1].tolist() == [float(i) for i in range(20)]


def test_without_a_folder_the_logs_keep_no_row():
    """Not logging: the per-tick logs count, and hold nothing."""
    log = RunLog(6)
    pipeline = Pipeline(settings_from_scenario("helix"))   # before its first tick: no estimate
    for _ in range(10_000):
        log.add(0.0, pipeline, 1.0)               # never looked at without a writer
    assert log.count == 10_000 and log.writer is None
    tick = TickLog(6)
    world = World(load_scenario("helix"), 200.0)
    for _ in range(10_000):
        tick.add(world, (0.0,) * 6)
    assert tick.count == 10_000 and tick.writer is None


def test_recent_samples_are_a_fixed_ring():
    s = RecentSamples(capacity=100)
    for i in range(1000):
        s.append(float(i))
    assert len(s) == 100 and s.count == 1000
    assert sorted(s.values().tolist()) == [float(i) for i in range(900, 1000)]
    short = RecentSamples(capacity=100)
    for v in (3.0, 1.0, 2.0):
        short.append(v)
    assert np.median(short.values()) == 2.0     # a short run: every sample, as before


def test_the_soak_compares_the_first_minute_with_the_last_running_sample():
    """benchmarks/soak.py: the end sample is the last one while vehicle time advanced (not the
    transient .npz assembly after the loop), the first one at >= 60 s of vehicle time."""
    import os
    from benchmarks.soak import Samples
    pids = {os.getpid(): "launcher", os.getppid(): "sitl", 1: "autopilot"}
    s = Samples(end_s=899.98)
    for t in (30.0, 61.0, 500.0, 800.0, 800.0, 899.995):
        s.take(pids, t)
    r = s.report()
    assert (r["first_sample_vehicle_s"], r["last_sample_vehicle_s"]) == (61.0, 800.0)
    assert all(p["growth_mb"] is not None and p["peak_rss_mb"] > 0
               for p in r["processes"].values())
