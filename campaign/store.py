"""A campaign's results: one SQLite file, ``DIR/runs.sqlite``, one row per finished run.

SQLite rather than Parquet: it is in Python's standard library (nothing more for the client to
install), each finished run is committed as its own transaction the moment it arrives (an
interrupted campaign keeps every row written, no file is ever rewritten, and no heap of small
Parquet parts builds up as rows stream in), and the run key is the primary key, so a run can
never be recorded twice. ``pandas.read_sql`` or ``sqlite3`` read it for any analysis.

Table ``runs``: the key, the seed, one column per varied key (named as in the campaign file,
``"current.speed_mps"``; a list or mapping value as JSON text), the headline metrics as REAL
columns (``METRIC_COLUMNS``), the whole metrics JSON, the run's wall time, its worker, and the
error text of a run that raised (its metrics NULL). Table ``campaign``: the campaign file as
loaded (JSON), its varied keys and its fingerprint, so a DIR holds one campaign.
"""
from __future__ import annotations

import json
import sqlite3
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

METRIC_COLUMNS = ("rmse_m", "rmse_after_5s_m", "mae_m", "max_err_m", "est_rmse_m",
                  "saturated_fraction", "overshoot_m", "transient_s", "real_time_factor")
FIXED_COLUMNS = ("key", "seed", "error", "wall_s", "worker", "finished_unix", "point",
                 "metrics")


@dataclass
class Row:
    """One finished run: its metrics (``rov-sitl --json``'s keys) or the error it raised."""

    key: str
    point: dict[str, Any]               # varied key -> value, ``seed`` included
    metrics: dict[str, Any] | None
    error: str | None
    wall_s: float
    worker: str
    finished_unix: float = field(default_factory=time.time)

    @property
    def ok(self) -> bool:
        return self.error is None


class CampaignMismatch(ValueError):
    """The output folder holds another campaign's rows."""


def _quoted(name: str) -> str:
    return '"' + name.replace('"', '""') + '"'


def _cell(value: Any) -> Any:
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    return json.dumps(value, sort_keys=True)


class RunStore:
    """``DIR/runs.sqlite``, opened by the client alone (workers return rows, never write)."""

    def __init__(self, out_dir: str | Path):
        self.dir = Path(out_dir)
        self.dir.mkdir(parents=True, exist_ok=True)
        self.path = self.dir / "runs.sqlite"
        self.db = sqlite3.connect(self.path)
        self.db.execute("PRAGMA journal_mode=WAL")       # a reader (report) beside the writer
        self.varied: list[str] = []

    # ------------------------------------------------------------------ the campaign
    def begin(self, spec: dict, varied: list[str], fingerprint: str) -> None:
        """Create the tables for this campaign, or check that DIR holds this same one."""
        held = self.campaign()
        if held is not None and held["fingerprint"] != fingerprint:
            raise CampaignMismatch(
                f"{self.dir} holds the rows of campaign '{held['spec'].get('name')}' as another "
                "file described it: give another --out (or delete that folder)")
        self.varied = list(varied)
        with self.db:
            self.db.execute("CREATE TABLE IF NOT EXISTS campaign (name TEXT, spec TEXT, "
                            "varied TEXT, fingerprint TEXT, created_unix REAL)")
            if held is None:
                self.db.execute("INSERT INTO campaign VALUES (?, ?, ?, ?, ?)",
                                (spec.get("name"), json.dumps(spec), json.dumps(varied),
                                 fingerprint, time.time()))
            columns = ["key TEXT PRIMARY KEY", "seed INTEGER", "error TEXT", "wall_s REAL",
                       "worker TEXT", "finished_unix REAL", "point TEXT", "metrics TEXT",
                       *(f"{_quoted(m)} REAL" for m in METRIC_COLUMNS),
                       *(_quoted(v) for v in varied if v != "seed")]
            self.db.execute(f"CREATE TABLE IF NOT EXISTS runs ({', '.join(columns)})")

    def campaign(self) -> dict | None:
        """``{"spec", "varied", "fingerprint"}`` of the campaign held, or None (a new DIR)."""
        try:
            row = self.db.execute("SELECT spec, varied, fingerprint FROM campaign").fetchone()
        except sqlite3.OperationalError:
            return None
        if row is None:
            return None
        return {"spec": json.loads(row[0]), "varied": json.loads(row[1]), "fingerprint": row[2]}

    # ------------------------------------------------------------------ the rows
    def done_keys(self) -> set[str]:
        try:
            return {k for (k,) in self.db.execute("SELECT key FROM runs")}
        except sqlite3.OperationalError:
            return set()

    def add(self, row: Row) -> bool:
        """Commit one row; False if its key was already there (never a second row)."""
        metrics = row.metrics or {}
        values = {"key": row.key, "seed": row.point.get("seed"), "error": row.error,
                  "wall_s": row.wall_s, "worker": row.worker,
                  "finished_unix": row.finished_unix,
                  "point": json.dumps(row.point, sort_keys=True),
                  "metrics": None if row.metrics is None else json.dumps(metrics),
                  **{m: _number(metrics.get(m)) for m in METRIC_COLUMNS},
                  **{v: _cell(row.point.get(v)) for v in self.varied if v != "seed"}}
        names = ", ".join(_quoted(n) for n in values)
        marks = ", ".join("?" for _ in values)
        with self.db:
            cur = self.db.execute(f"INSERT OR IGNORE INTO runs ({names}) VALUES ({marks})",
                                  list(values.values()))
        return cur.rowcount == 1

    def rows(self) -> list[Row]:
        """Every row, in the order they finished."""
        try:
            found = self.db.execute("SELECT key, point, metrics, error, wall_s, worker, "
                                    "finished_unix FROM runs ORDER BY finished_unix").fetchall()
        except sqlite3.OperationalError:
            return []
        return [Row(k, json.loads(p), None if m is None else json.loads(m), e, w, wk, f)
                for k, p, m, e, w, wk, f in found]

    def close(self) -> None:
        self.db.close()


def _number(value: Any) -> float | None:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return None
    return float(value)
