"""The short form of benchmarks/kill_restart.py: a real SITL, the autopilot kill -9ed mid
mission upload and mid parameter setting, restarted on the same --state: nothing that was
acknowledged is lost, and it comes back disarmed."""
from __future__ import annotations

from benchmarks.kill_restart import campaign


def test_kill_9_mid_upload_and_mid_parameter_set_loses_nothing_acknowledged(tmp_path):
    out = campaign(3, seed=7, workdir=tmp_path)
    assert [r["problems"] for r in out["results"]] == [[], [], []], out
    assert out["uploads"] == 2 and out["param_trials"] == 1
    assert out["params_acknowledged"] >= 1
