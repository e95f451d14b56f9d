"""``rov-campaign``: seeded runs by the thousand on Dask, streamed to a SQLite file, resumable.

    rov-campaign run CAMPAIGN --out DIR [--scheduler tcp://HOST:8786] [--workers N] [--json]
    rov-campaign report DIR [--json]
    rov-campaign list

CAMPAIGN is ``config/campaigns/NAME.yaml`` or a path. ``run`` starts a Dask ``LocalCluster`` on
127.0.0.1 (one single-threaded worker process per core, or ``--workers``) unless
``--scheduler`` names an existing cluster's scheduler; runs whose key is already in
``DIR/runs.sqlite`` are skipped, so the same command after an interruption (Ctrl-C, a killed
worker, a lost scheduler) does only what is left. Rows are written by this client alone, as
each run finishes. See docs/campaigns.md.
"""
from __future__ import annotations

import argparse
import json
import logging
import os
import signal
import sys
import time
from pathlib import Path

from campaign.spec import RunSpec, load_campaign
from campaign.store import CampaignMismatch, RunStore
from config.loader import CONFIG_DIR, ConfigError

NEEDS_DASK = ("rov-campaign run needs Dask's distributed scheduler, an optional part of "
              "osmc-rov: pip install 'osmc-rov[campaign]' (or pip install 'dask[distributed]')")


class Progress:
    """runs done / total, rate, ETA and failures on stderr: rewritten in place on a terminal,
    a line every 5 % otherwise (a CI log)."""

    def __init__(self, total: int, skipped: int, quiet: bool):
        self.total, self.skipped, self.quiet = total, skipped, quiet
        self.done = self.errors = 0
        self.start = time.monotonic()
        self.tty = sys.stderr.isatty()
        self.every = max(1, total // 20)

    def update(self, ok: bool) -> None:
        self.done += 1
        self.errors += not ok
        if self.quiet or not (self.tty or self.done % self.every == 0 or
                              self.done == self.total):
            return
        elapsed = time.monotonic() - self.start
        rate = self.done / elapsed if elapsed > 0 else 0.0
        eta = (self.total - self.done) / rate if rate > 0 else float("inf")
        line = (f"[rov-campaign] {self.done + self.skipped}/{self.total + self.skipped} runs "
                f"{rate * 60:.1f}/min ETA {_clock(eta)} failures {self.errors}")
        print(("\r" + line) if self.tty else line, end="" if self.tty else "\n",
              file=sys.stderr, flush=True)

    def close(self) -> None:
        if self.tty and not self.quiet:
            print(file=sys.stderr)


def _clock(seconds: float) -> str:
    if seconds == float("inf"):
        return "--:--"
    m, s = divmod(int(seconds), 60)
    return f"{m // 60}:{m % 60:02d}:{s:02d}"


def open_client(scheduler: str | None, workers: int | None):
    """A Dask client on the named scheduler, or on a LocalCluster of worker processes bound to
    127.0.0.1 (one thread each: a run is CPU-bound Python, threads would share the GIL)."""
    try:
        from distributed import Client, LocalCluster
    except ImportError as exc:
        raise SystemExit(f"[rov-campaign] error: {NEEDS_DASK}") from exc
    if scheduler:
        return Client(scheduler, timeout="30s")
    cluster = LocalCluster(n_workers=workers or os.cpu_count() or 1, threads_per_worker=1,
                           processes=True, host="127.0.0.1", dashboard_address="127.0.0.1:0",
                           worker_dashboard_address="127.0.0.1:0")
    return Client(cluster)


def run_campaign(name: str, out: Path, scheduler: str | None = None,
                 workers: int | None = None, quiet: bool = False, client=None) -> dict:
    """Run what ``out`` does not hold yet; the summary (runs computed, skipped, failed).
    ``client``: a Dask client to use (and leave open) instead of one opened here."""
    campaign = load_campaign(name)
    runs = campaign.runs()
    store = RunStore(out)
    try:
        store.begin(campaign.data | {"name": campaign.name}, campaign.varied,
                    campaign.fingerprint)
        done = store.done_keys()
        todo = [r for r in runs if r.key not in done]
        summary = {"campaign": campaign.name, "out": str(out), "runs": len(runs),
                   "skipped": len(runs) - len(todo)}
        start = time.perf_counter()
        progress = Progress(len(todo), summary["skipped"], quiet)
        if todo and client is None:
            client = open_client(scheduler, workers)
            try:
                summary.update(_execute(todo, store, client, progress))
            finally:
                _close(client)
        else:
            summary.update(_execute(todo, store, client, progress))
        summary["wall_s"] = time.perf_counter() - start
        summary["runs_per_min"] = 60.0 * summary["computed"] / summary["wall_s"] \
            if summary["wall_s"] > 0 else 0.0
        summary["complete"] = len(store.done_keys()) == len(runs)
        return summary
    finally:
        store.close()


def _execute(todo: list[RunSpec], store: RunStore, client, progress) -> dict:
    """Submit every run (its key the Dask key: one computation per run even if submitted
    twice), store the rows as they come; a run lost to the cluster itself (a worker killed
    more often than Dask retries) is left out, to be run by the next invocation."""
    from campaign.task import execute
    counts = {"computed": 0, "errors": 0, "lost": 0, "workers": 0}
    if not todo:
        return counts
    from distributed import as_completed
    try:
        counts["workers"] = len(client.scheduler_info()["workers"])
        futures = [client.submit(execute, run, key=f"osmc-run-{run.key}", pure=False,
                                 priority=-rank)
                   for rank, run in enumerate(seeds_first(todo))]
        for fut in as_completed(futures):
            try:
                row = fut.result()
            except Exception:                  # KilledWorker, a lost scheduler: not the run's
                counts["lost"] += 1
                continue
            finally:
                fut.release()
            if store.add(row):
                counts["computed"] += 1
                counts["errors"] += not row.ok
            progress.update(row.ok)
    finally:
        progress.close()
    return counts


def seeds_first(runs: list[RunSpec]) -> list[RunSpec]:
    """Every point's first seed before any point's second: a campaign cut short is still a
    whole grid, over fewer seeds."""
    return sorted(runs, key=lambda r: r.point.get("seed", 0))


def _close(client) -> None:
    logging.getLogger("distributed").setLevel(logging.ERROR)   # its shutdown chatter
    cluster = getattr(client, "cluster", None)        # ours (a LocalCluster) or None
    client.close()
    if cluster is not None:
        cluster.close()


# ---------------------------------------------------------------------- the commands
def _stop_on_sigterm() -> None:
    """SIGTERM (kill, systemd, a batch job's end) stops as Ctrl-C does: the cluster closed,
    the rows kept, the message printed."""
    def stop(_signum, _frame):
        raise KeyboardInterrupt
    signal.signal(signal.SIGTERM, stop)


def cmd_run(args) -> int:
    _stop_on_sigterm()
    try:
        summary = run_campaign(args.campaign, args.out, args.scheduler, args.workers,
                               quiet=args.json)
    except (ConfigError, CampaignMismatch) as exc:
        print(f"[rov-campaign] error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        held = len(RunStore(args.out).done_keys())
        print(f"\n[rov-campaign] interrupted: {held} runs are in {args.out}/runs.sqlite; "
              "the same command resumes", file=sys.stderr)
        return 130
    if args.json:
        print(json.dumps(summary, indent=1))
    else:
        print(f"[rov-campaign] {summary['campaign']}: {summary['computed']} runs computed "
              f"({summary['errors']} failed, {summary['lost']} lost to the cluster), "
              f"{summary['skipped']} already done, {summary['runs_per_min']:.1f} runs/min on "
              f"{summary['workers']} workers; rows in {args.out}/runs.sqlite", file=sys.stderr)
    if not summary["complete"]:
        print("[rov-campaign] not complete (a worker or the scheduler was lost): the same "
              "command runs what is left", file=sys.stderr)
    return 0 if summary["complete"] else 1


def cmd_report(args) -> int:
    from campaign.report import report_command
    return report_command(str(args.out_dir), args.json)


def cmd_list(_args) -> int:
    for path in sorted((CONFIG_DIR / "campaigns").glob("*.yaml")):
        try:
            c = load_campaign(str(path))
            print(f"{c.name:<12} {len(c.points()) * c.seeds:>6} runs  {c.scenario} "
                  f"({c.runner}) varying {', '.join(c.varied)}")
        except ConfigError as exc:
            print(f"{path.stem:<12} invalid: {exc}")
    return 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="rov-campaign", description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="run a campaign (resumes what DIR already holds)")
    run.add_argument("campaign", help="config/campaigns/NAME.yaml, or a path")
    run.add_argument("--out", type=Path, required=True, help="the folder of runs.sqlite")
    run.add_argument("--scheduler", default=None,
                     help="an existing Dask scheduler (tcp://HOST:8786); default: a "
                          "LocalCluster on this machine")
    run.add_argument("--workers", type=int, default=None,
                     help="LocalCluster worker processes (default: one per core)")
    run.add_argument("--json", action="store_true", help="no progress; the summary as JSON")
    run.set_defaults(func=cmd_run)
    rep = sub.add_parser("report", help="summary table, figures and an HTML page of DIR")
    rep.add_argument("out_dir", type=Path)
    rep.add_argument("--json", action="store_true")
    rep.set_defaults(func=cmd_report)
    sub.add_parser("list", help="the shipped campaigns").set_defaults(func=cmd_list)
    args = ap.parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
