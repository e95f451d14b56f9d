"""``rov-campaign report DIR``: what a campaign's rows (``DIR/runs.sqlite``) say, as a summary
table, PNG figures in ``DIR/report/`` and one self-contained HTML page, ``DIR/report/report.html``
(figures inlined as base64, no script, nothing fetched).

The tolerance metric is the campaign file's (``tolerance: {metric, max}``, by default
``rmse_after_5s_m`` <= 0.05 m); a run that lacks it (one shorter than 5 s has
``rmse_after_5s_m: null``) is judged on ``rmse_m`` instead, and the table says how many were.
A run succeeds when it raised nothing and its metric is at or under the tolerance.

The envelope: for each controller and current direction, the largest current speed held, held
meaning every run at that speed and at every lower speed of that direction succeeded (one
failing seed at 0.3 m/s caps the direction at 0.2, even if 0.4 happens to pass).
"""
from __future__ import annotations

import base64
import html
import json
import math
import sys
from collections import defaultdict
from pathlib import Path
from typing import Any, Callable

import numpy as np

from campaign.store import Row, RunStore

DEFAULT_TOLERANCE = {"metric": "rmse_after_5s_m", "max": 0.05}
FALLBACK_METRIC = "rmse_m"
SATURATED = "saturated_fraction"
SPEED = "current.speed_mps"
DIRECTION = "current.direction_deg"
CONTROLLER = "controller"
SEED = "seed"


class ReportError(Exception):
    """DIR is not a campaign's output folder (the message says why, in one line)."""


# ---------------------------------------------------------------------- reading and judging
def load(out_dir: Path) -> tuple[dict, list[Row]]:
    """The campaign record and the rows of DIR; checks first, since RunStore creates a file."""
    path = Path(out_dir) / "runs.sqlite"
    if not path.is_file():
        raise ReportError(f"{path}: no such file (is {out_dir} a campaign's --out folder?)")
    store = RunStore(out_dir)
    try:
        campaign, rows = store.campaign(), store.rows()
    finally:
        store.close()
    if campaign is None:
        raise ReportError(f"{path} holds no campaign (was `rov-campaign run` started on it?)")
    return campaign, rows


def tolerance_of(spec: dict) -> dict:
    return {**DEFAULT_TOLERANCE, **(spec.get("tolerance") or {})}


def metric_of(row: Row, metric: str) -> tuple[float | None, str | None]:
    """(value, the metric it is): the tolerance metric, else rmse_m, else (None, None)."""
    for name in (metric, FALLBACK_METRIC):
        value = (row.metrics or {}).get(name)
        if isinstance(value, (int, float)) and not isinstance(value, bool) \
                and math.isfinite(value):
            return float(value), name
    return None, None


def succeeded(row: Row, tolerance: dict) -> bool:
    value, _ = metric_of(row, tolerance["metric"])
    return row.ok and value is not None and value <= tolerance["max"]


def controller_namer(rows: list[Row]) -> Callable[[Row], str]:
    """A row's controller: its varied value, else the scenario's one (from any run's metrics;
    an error row has none of its own)."""
    single = next((str(r.metrics[CONTROLLER]) for r in rows
                   if r.metrics and r.metrics.get(CONTROLLER)), "controller")
    return lambda row: str(row.point.get(CONTROLLER, single))


def label(value: Any) -> str:
    """A varied value for the page: compact JSON for lists and mappings."""
    if isinstance(value, str):
        return value
    return json.dumps(value, sort_keys=True, separators=(",", ":"))


def _order(value: Any) -> tuple:
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return (0, float(value), "")
    return (1, 0.0, label(value))


def varies(rows: list[Row], key: str) -> bool:
    return len({label(r.point.get(key)) for r in rows if key in r.point}) > 1


# ---------------------------------------------------------------------- the table
def _stats(values: list[float]) -> dict:
    if not values:
        return {"median": None, "p95": None, "max": None}
    arr = np.asarray(values)
    return {"median": float(np.median(arr)), "p95": float(np.percentile(arr, 95)),
            "max": float(arr.max())}


def metric_names(rows: list[Row], tolerance: dict) -> str:
    """The metric(s) the runs were judged on: the tolerance's, rmse_m, or both."""
    used = {metric_of(r, tolerance["metric"])[1] for r in rows if r.ok} - {None}
    return " / ".join(sorted(used)) or tolerance["metric"]


def summary_row(key: str, value: Any, rows: list[Row], tolerance: dict) -> dict:
    judged = [metric_of(r, tolerance["metric"]) for r in rows if r.ok]
    values = [v for v, _ in judged if v is not None]
    saturated = [float(r.metrics[SATURATED]) for r in rows
                 if r.ok and isinstance((r.metrics or {}).get(SATURATED), (int, float))]
    sat = _stats(saturated)
    fallback = FALLBACK_METRIC if tolerance["metric"] != FALLBACK_METRIC else None
    return {"key": key, "value": value, "label": "every run" if key == "all" else label(value),
            "runs": len(rows), "errors": sum(not r.ok for r in rows),
            "metric": metric_names(rows, tolerance),
            "fallback_runs": sum(name == fallback for _, name in judged),
            **_stats(values),
            "saturated_median": sat["median"], "saturated_p95": sat["p95"],
            "saturated_max": sat["max"],
            "success_rate": sum(succeeded(r, tolerance) for r in rows) / len(rows)}


def summary_table(rows: list[Row], varied: list[str], tolerance: dict) -> list[dict]:
    """One row per value of each varied key (the seed aside), then the overall row."""
    table = []
    for key in (k for k in varied if k != SEED):
        groups: dict[str, list[Row]] = defaultdict(list)
        values: dict[str, Any] = {}
        for r in rows:
            if key in r.point:
                groups[label(r.point[key])].append(r)
                values[label(r.point[key])] = r.point[key]
        for name in sorted(groups, key=lambda n: _order(values[n])):
            table.append(summary_row(key, values[name], groups[name], tolerance))
    if rows:
        table.append(summary_row("all", None, rows, tolerance))
    return table


# ---------------------------------------------------------------------- the envelope
def envelope(rows: list[Row], tolerance: dict,
             controller: Callable[[Row], str]) -> dict[str, dict[Any, float | None]]:
    """{controller: {direction: the largest speed held, or None if even the lowest fails}}."""
    cells: dict[str, dict[Any, dict[float, bool]]] = defaultdict(lambda: defaultdict(dict))
    for r in rows:
        if SPEED in r.point and DIRECTION in r.point:
            speeds = cells[controller(r)][r.point[DIRECTION]]
            speed = float(r.point[SPEED])
            speeds[speed] = speeds.get(speed, True) and succeeded(r, tolerance)
    return {c: {d: _held(speeds) for d, speeds in sorted(by_dir.items(),
                                                          key=lambda kv: _order(kv[0]))}
            for c, by_dir in sorted(cells.items())}


def _held(speeds: dict[float, bool]) -> float | None:
    held = None
    for speed in sorted(speeds):
        if not speeds[speed]:
            break
        held = speed
    return held


# ---------------------------------------------------------------------- the figures
def _figure(height: float = 4.5):
    # The Figure class without pyplot: no global backend state, and PNG output is Agg's.
    from matplotlib.figure import Figure
    return Figure(figsize=(7, height), dpi=100, layout="constrained")


def _by_controller(rows: list[Row], controller: Callable[[Row], str]) -> dict[str, list[Row]]:
    out: dict[str, list[Row]] = defaultdict(list)
    for r in rows:
        out[controller(r)].append(r)
    return dict(sorted(out.items()))


def figure_metric_vs_speed(rows, tolerance, controller, metric_name, path: Path) -> None:
    fig = _figure()
    ax = fig.add_subplot()
    for name, group in _by_controller(rows, controller).items():
        by_speed: dict[float, list[float]] = defaultdict(list)
        for r in group:
            value, _ = metric_of(r, tolerance["metric"])
            if r.ok and value is not None and SPEED in r.point:
                by_speed[float(r.point[SPEED])].append(value)
        speeds = sorted(by_speed)
        if not speeds:
            continue
        lo, med, hi = (np.array([np.percentile(by_speed[s], q) for s in speeds])
                       for q in (5, 50, 95))
        line, = ax.plot(speeds, med, marker="o", label=f"{name} (median)")
        ax.fill_between(speeds, lo, hi, color=line.get_color(), alpha=0.2)
    ax.axhline(tolerance["max"], color="k", linestyle="--",
               label=f"tolerance {tolerance['max']:g}")
    ax.set_xlabel("current speed (m/s)")
    ax.set_ylabel(f"{metric_name} (m)")
    ax.set_title(f"{metric_name} against current speed (band: p5 to p95, errors left out)")
    ax.grid(True, alpha=0.3)
    ax.legend()
    fig.savefig(path)


def figure_envelope(env: dict, top_speed: float, path: Path) -> None:
    fig = _figure()
    ax = fig.add_subplot(projection="polar")
    ax.set_theta_zero_location("N")       # direction_deg: from north towards east, a compass
    ax.set_theta_direction(-1)
    styles = ("-", "--", ":", "-.")       # controllers that hold alike stay told apart
    for i, (name, by_dir) in enumerate(env.items()):
        dirs = list(by_dir)
        theta = np.radians([float(d) for d in dirs] + [float(dirs[0])])
        speed = [0.0 if by_dir[d] is None else by_dir[d] for d in dirs + dirs[:1]]
        ax.plot(theta, speed, marker="o", linestyle=styles[i % len(styles)], label=name)
    ax.set_ylim(0.0, top_speed)
    ax.set_title("largest current speed held within tolerance (m/s), by direction")
    ax.legend(loc="upper left", bbox_to_anchor=(1.05, 1.0))
    fig.savefig(path)


def figure_histograms(rows, tolerance, controller, metric_name, path: Path) -> None:
    groups = {name: [v for v, _ in (metric_of(r, tolerance["metric"]) for r in g if r.ok)
                     if v is not None]
              for name, g in _by_controller(rows, controller).items()}
    every = [v for vs in groups.values() for v in vs]
    bins = np.histogram_bin_edges(every or [0.0], bins=min(30, max(5, len(every) // 4)))
    fig = _figure(1.0 + 2.2 * len(groups))
    axes = fig.subplots(len(groups), 1, sharex=True, squeeze=False)[:, 0]
    for ax, (name, values) in zip(axes, groups.items()):
        ax.hist(values, bins=bins, color="tab:blue", alpha=0.8)
        ax.axvline(tolerance["max"], color="k", linestyle="--",
                   label=f"tolerance {tolerance['max']:g}")
        ax.set_ylabel(f"{name}: runs")
        ax.legend()
    axes[-1].set_xlabel(f"{metric_name} (m)")
    axes[0].set_title(f"{metric_name} over seeds and the other varied keys")
    fig.savefig(path)


def draw_figures(rows, tolerance, controller, folder: Path) -> tuple[list[tuple], dict | None]:
    """[(title, path or None, note)] for each figure, and the envelope if it was computed."""
    metric_name = metric_names(rows, tolerance)
    out, env = [], None
    title = "Metric against current speed"
    if varies(rows, SPEED):
        path = folder / "metric_vs_speed.png"
        figure_metric_vs_speed(rows, tolerance, controller, metric_name, path)
        out.append((title, path, ""))
    else:
        out.append((title, None, f"skipped: {SPEED} does not vary"))
    title = "Envelope (polar)"
    if varies(rows, SPEED) and varies(rows, DIRECTION):
        env = envelope(rows, tolerance, controller)
        path = folder / "envelope.png"
        # the rim: the fastest current flown (a refused 99 m/s would squash the curves)
        flown = [float(r.point[SPEED]) for r in rows if r.ok and SPEED in r.point]
        figure_envelope(env, max(flown, default=1.0), path)
        out.append((title, path, "a direction with no speed held is drawn at 0"))
    else:
        out.append((title, None, f"skipped: {SPEED} and {DIRECTION} do not both vary"))
    title = "Histograms over seeds"
    if varies(rows, SEED):
        path = folder / "histograms.png"
        figure_histograms(rows, tolerance, controller, metric_name, path)
        out.append((title, path, ""))
    else:
        out.append((title, None, "skipped: one seed per point"))
    return out, env


# ---------------------------------------------------------------------- the page
CSS = ("body{font-family:sans-serif;margin:2em;max-width:70em}"
       "table{border-collapse:collapse;margin:1em 0}"
       "td,th{border:1px solid #bbb;padding:.25em .6em;text-align:right}"
       "th{background:#eee}td.l{text-align:left}img{max-width:100%}"
       "pre{white-space:pre-wrap;margin:0}")
TABLE_COLUMNS = (("key", "key"), ("label", "value"), ("runs", "runs"), ("errors", "errors"),
                 ("metric", "metric"), ("fallback_runs", "on rmse_m"), ("median", "median"),
                 ("p95", "p95"), ("max", "max"), ("saturated_median", "sat. median"),
                 ("saturated_p95", "sat. p95"), ("saturated_max", "sat. max"),
                 ("success_rate", "success"))


def _cell(value: Any, name: str) -> str:
    if value is None:
        return "<td>&ndash;</td>"
    if name == "success_rate":
        return f"<td>{100 * value:.1f}%</td>"
    if isinstance(value, float):
        return f"<td>{value:.4g}</td>"
    if isinstance(value, int):
        return f"<td>{value}</td>"
    return f'<td class="l">{html.escape(str(value))}</td>'


def _table_html(table: list[dict]) -> str:
    head = "".join(f"<th>{html.escape(title)}</th>" for _, title in TABLE_COLUMNS)
    body = "".join("<tr>" + "".join(_cell(row[name], name) for name, _ in TABLE_COLUMNS)
                   + "</tr>" for row in table)
    return f"<table><tr>{head}</tr>{body}</table>"


def _envelope_html(env: dict) -> str:
    controllers = list(env)
    dirs = sorted({d for by_dir in env.values() for d in by_dir}, key=_order)
    head = "<th>direction (deg)</th>" + "".join(f"<th>{html.escape(c)}</th>"
                                                for c in controllers)
    body = "".join(f"<tr><td>{html.escape(label(d))}</td>"
                   + "".join(_cell(env[c].get(d), "speed") for c in controllers) + "</tr>"
                   for d in dirs)
    return ("<p>Largest current speed (m/s) held within tolerance; &ndash;: even the lowest "
            f"speed failed.</p><table><tr>{head}</tr>{body}</table>")


def _errors_html(rows: list[Row]) -> str:
    failed = [r for r in rows if not r.ok]
    if not failed:
        return "<p>No run raised.</p>"
    items = "".join(f"<tr><td class='l'>{html.escape(r.key)}</td>"
                    f"<td class='l'>{html.escape(label(r.point))}</td>"
                    f"<td class='l'><pre>{html.escape(r.error.splitlines()[0])}</pre></td></tr>"
                    for r in failed)
    return f"<table><tr><th>key</th><th>point</th><th>error</th></tr>{items}</table>"


def _figures_html(figures: list[tuple]) -> str:
    parts = []
    for title, path, note in figures:
        parts.append(f"<h3>{html.escape(title)}</h3>")
        if path is not None:
            data = base64.b64encode(path.read_bytes()).decode("ascii")
            parts.append(f'<img alt="{html.escape(title)}" src="data:image/png;base64,{data}">')
        if note:
            parts.append(f"<p><i>{html.escape(note)}</i></p>")
    return "".join(parts)


def page(summary: dict, spec: dict, rows: list[Row], figures: list[tuple],
         env: dict | None) -> str:
    tol = summary["tolerance"]
    facts = [("campaign", summary["campaign"]), ("base scenario", spec.get("scenario")),
             ("runner", spec.get("runner", "inprocess")),
             ("duration (s)", spec.get("duration_s", "the scenario's")),
             ("seeds per point", spec.get("seeds", 1)),
             ("tolerance", f"{tol['metric']} <= {tol['max']:g} (rmse_m where a run lacks it)"),
             ("runs in DIR", summary["runs"]), ("ok", summary["ok"]),
             ("errors", summary["errors"])]
    info = "".join(f"<tr><th>{html.escape(k)}</th><td class='l'>{html.escape(str(v))}</td></tr>"
                   for k, v in facts)
    name = html.escape(str(summary["campaign"]))
    return ("<!DOCTYPE html><html><head><meta charset='utf-8'>"
            f"<title>Campaign report: {name}</title><style>{CSS}</style></head><body>"
            f"<h1>Campaign report: {name}</h1><table>{info}</table>"
            "<h2>Summary</h2><p>Per value of each varied key (over the seeds and the other "
            "keys); metric figures over the runs that did not raise; success: no error and the "
            "metric within tolerance, over all runs.</p>"
            f"{_table_html(summary['table'])}"
            f"<h2>Figures</h2>{_figures_html(figures)}"
            + (f"<h2>Envelope</h2>{_envelope_html(env)}" if env is not None else "")
            + f"<h2>Runs that raised</h2>{_errors_html(rows)}</body></html>")


# ---------------------------------------------------------------------- the entry points
def report(out_dir: Path) -> dict:
    """Write DIR/report/ (PNGs and report.html) and return the summary (``--json``'s)."""
    out_dir = Path(out_dir)
    campaign, rows = load(out_dir)
    spec = campaign["spec"]
    tolerance = tolerance_of(spec)
    folder = out_dir / "report"
    folder.mkdir(exist_ok=True)
    controller = controller_namer(rows)
    figures, env = draw_figures(rows, tolerance, controller, folder)
    summary = {"campaign": spec.get("name", out_dir.name), "runs": len(rows),
               "ok": sum(r.ok for r in rows), "errors": sum(not r.ok for r in rows),
               "tolerance": tolerance,
               "table": summary_table(rows, campaign["varied"], tolerance)}
    if env is not None:
        summary["envelope"] = env
    summary["figures"] = [str(p) for _, p, _ in figures if p is not None]
    html_path = folder / "report.html"
    html_path.write_text(page(summary, spec, rows, figures, env), encoding="utf-8")
    summary["html"] = str(html_path)
    return summary


def report_command(out_dir: str, as_json: bool) -> int:
    """``rov-campaign report DIR [--json]``: 0, or 2 with one line when DIR is no campaign's."""
    try:
        summary = report(Path(out_dir))
    except ReportError as exc:
        print(f"rov-campaign report: {exc}", file=sys.stderr)
        return 2
    if as_json:
        print(json.dumps(summary, indent=1))
        return 0
    print(text_summary(summary))
    return 0


def text_summary(summary: dict) -> str:
    tol = summary["tolerance"]
    lines = [f"campaign {summary['campaign']}: {summary['runs']} runs, {summary['ok']} ok, "
             f"{summary['errors']} errors; tolerance {tol['metric']} <= {tol['max']:g}"]
    overall = next((r for r in summary["table"] if r["key"] == "all"), None)
    if overall is not None and overall["median"] is not None:
        lines.append(f"  {overall['metric']}: median {overall['median']:.4g}, p95 "
                     f"{overall['p95']:.4g}, max {overall['max']:.4g}; success "
                     f"{100 * overall['success_rate']:.1f}%")
    for name, by_dir in summary.get("envelope", {}).items():
        held = ", ".join(f"{label(d)}: {'-' if s is None else f'{s:g}'}"
                         for d, s in by_dir.items())
        lines.append(f"  envelope {name} (direction deg: m/s held): {held}")
    lines.append(f"  report: {summary['html']}")
    return "\n".join(lines)
