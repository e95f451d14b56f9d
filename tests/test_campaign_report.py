"""rov-campaign report (campaign/report.py): its table and envelope checked against the rows of
a real (small) campaign computed here independently, its page self-contained, and the envelope
rule on hand-made rows."""
import base64
import dataclasses
import json
import re
import statistics

import matplotlib.image
import pytest

from campaign import report
from campaign.spec import load_campaign
from campaign.store import Row, RunStore
from campaign.task import execute

TOL = 0.3          # the 1 s helix's rmse_m: ~0.2 m in still water, ~0.6 m in a 1.5 m/s current
CAMPAIGN = f"""
name: tiny
scenario: helix
duration_s: 1.0
seeds: 2
tolerance: {{metric: rmse_after_5s_m, max: {TOL}}}
grid:
  current.speed_mps: [0.0, 0.5, 1.5]
  current.direction_deg: [0, 90]
  controller: [OSMC, PID]
"""


@pytest.fixture(scope="module")
def campaign_dir(tmp_path_factory):
    """24 real in-process runs of 1 s (no Dask) and one real failure, stored as the CLI does."""
    tmp = tmp_path_factory.mktemp("campaign")
    (tmp / "tiny.yaml").write_text(CAMPAIGN)
    campaign = load_campaign(str(tmp / "tiny.yaml"))
    store = RunStore(tmp / "out")
    store.begin(campaign.data, campaign.varied, campaign.fingerprint)
    runs = campaign.runs()
    for run in runs:
        assert store.add(execute(run))
    bad = dataclasses.replace(runs[0], key="bad-speed",
                              point={**runs[0].point, "current.speed_mps": 99},
                              overrides={**runs[0].overrides, "current.speed_mps": 99})
    failed = execute(bad)
    assert failed.error is not None
    store.add(failed)
    rows = store.rows()
    store.close()
    return tmp / "out", rows, report.report(tmp / "out")


def _succeeds(row):
    # duration 1 s: no rmse_after_5s_m, so rmse_m judges
    return row.error is None and row.metrics["rmse_m"] <= TOL


def test_the_table_matches_the_rows(campaign_dir):
    _, rows, summary = campaign_dir
    assert (summary["runs"], summary["ok"], summary["errors"]) == (25, 24, 1)
    at = [r for r in rows if r.point["current.speed_mps"] == 0.5]
    values = [r.metrics["rmse_m"] for r in at]
    line = next(t for t in summary["table"]
                if t["key"] == "current.speed_mps" and t["value"] == 0.5)
    assert line["runs"] == len(at) == 8 and line["errors"] == 0
    assert line["metric"] == "rmse_m" and line["fallback_runs"] == 8
    assert line["median"] == pytest.approx(statistics.median(values))
    assert line["max"] == pytest.approx(max(values))
    assert line["saturated_max"] == pytest.approx(max(r.metrics["saturated_fraction"]
                                                      for r in at))
    assert line["success_rate"] == pytest.approx(sum(map(_succeeds, at)) / len(at))
    overall = summary["table"][-1]
    assert overall["key"] == "all" and overall["runs"] == 25 and overall["errors"] == 1
    assert overall["success_rate"] == pytest.approx(sum(map(_succeeds, rows)) / 25)
    keys = {t["key"] for t in summary["table"]}
    assert keys == {"current.speed_mps", "current.direction_deg", "controller", "all"}


def test_the_envelope_matches_the_rows(campaign_dir):
    _, rows, summary = campaign_dir
    expected = {}
    for c in ("OSMC", "PID"):
        for d in (0, 90):
            cell = [r for r in rows if r.point["controller"] == c
                    and r.point["current.direction_deg"] == d]
            held = [s for s in sorted({r.point["current.speed_mps"] for r in cell})
                    if all(_succeeds(r) for r in cell if r.point["current.speed_mps"] <= s)]
            expected.setdefault(c, {})[d] = max(held) if held else None
    assert summary["envelope"] == expected
    json.dumps(summary)                      # --json prints it


def test_the_page_is_self_contained(campaign_dir):
    out, _, summary = campaign_dir
    page = (out / "report" / "report.html").read_text()
    assert summary["html"] == str(out / "report" / "report.html")
    images = re.findall(r'src="data:image/png;base64,([A-Za-z0-9+/=]+)"', page)
    assert len(images) == len(summary["figures"]) == 3
    for path, data in zip(summary["figures"], images):
        png = open(path, "rb").read()
        assert base64.b64decode(data) == png
        assert matplotlib.image.imread(path).ndim == 3
    assert "<script" not in page and "http" not in page
    assert "bad-speed" in page and "99 m/s" in page
    assert "helix" in page and "inprocess" in page


def test_a_folder_without_a_campaign_is_refused(tmp_path, capsys):
    assert report.report_command(str(tmp_path / "none"), False) == 2
    assert not (tmp_path / "none").exists()
    RunStore(tmp_path / "empty").close()               # runs.sqlite, but no campaign in it
    assert report.report_command(str(tmp_path / "empty"), True) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and all(line.startswith("rov-campaign report: ") for line in err)


def test_report_command_prints_the_summary(campaign_dir, capsys):
    out, _, summary = campaign_dir
    assert report.report_command(str(out), True) == 0
    assert json.loads(capsys.readouterr().out)["runs"] == 25
    text = report.text_summary(summary)              # the command's output without --json
    assert "25 runs, 24 ok, 1 errors" in text and "envelope OSMC" in text


# ---------------------------------------------------------------------- the envelope rule
def _row(speed, direction, rmse, controller="OSMC", error=None, seed=1):
    point = {"current.speed_mps": speed, "current.direction_deg": direction, "seed": seed,
             "controller": controller}
    metrics = None if error else {"rmse_after_5s_m": rmse, "controller": controller}
    return Row(f"{controller}-{speed}-{direction}-{seed}", point, metrics, error, 0.1, "w")


def test_the_envelope_rule():
    tol = {"metric": "rmse_after_5s_m", "max": 0.05}
    rows = [
        # 0 deg: 0.2 passes, one seed fails at 0.3, 0.4 passes anyway: held 0.2
        _row(0.1, 0, 0.01), _row(0.2, 0, 0.02), _row(0.3, 0, 0.03),
        _row(0.3, 0, 0.06, seed=2), _row(0.4, 0, 0.04),
        # 90 deg: the lowest speed fails: nothing held
        _row(0.1, 90, 0.07), _row(0.2, 90, 0.01),
        # 180 deg: an error row at 0.2 counts as a failure; exactly the tolerance is held
        _row(0.1, 180, 0.05), _row(0.2, 180, None, error="RuntimeError: diverged"),
        # PID: all within tolerance
        _row(0.1, 0, 0.01, "PID"), _row(0.4, 0, 0.02, "PID")]
    env = report.envelope(rows, tol, report.controller_namer(rows))
    assert env == {"OSMC": {0: 0.2, 90: None, 180: 0.1}, "PID": {0: 0.4}}


def test_the_metric_falls_back_and_the_controller_comes_from_the_metrics():
    tol = {"metric": "rmse_after_5s_m", "max": 0.05}
    short = Row("k", {"current.speed_mps": 0.1, "current.direction_deg": 0, "seed": 1},
                {"rmse_after_5s_m": None, "rmse_m": 0.04, "controller": "DSMC"}, None, 0.1, "w")
    broken = Row("e", {"current.speed_mps": 0.2, "current.direction_deg": 0, "seed": 1},
                 None, "ValueError: no", 0.1, "w")
    assert report.metric_of(short, tol["metric"]) == (0.04, "rmse_m")
    assert report.succeeded(short, tol) and not report.succeeded(broken, tol)
    namer = report.controller_namer([broken, short])
    assert namer(broken) == namer(short) == "DSMC"
    assert report.envelope([short, broken], tol, namer) == {"DSMC": {0: 0.1}}
