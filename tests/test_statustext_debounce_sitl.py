"""Issue 12, acceptance of the STATUSTEXT debounce on a full ``rov-sitl`` run: the helix fighting
a current beyond the thrust limit (config/scenarios/faults/current_beyond_thrust.yaml), where the
allocator saturates and recovers several times a second. No STATUSTEXT text repeats within 5 s
in gcs.tlog (stamped on the vehicle's clock), and the saturation is there as a number instead
(NAMED_VALUE_FLOAT SATURATN, 1 Hz). Before the fix this run logged "Thrust saturated" /
"Thrust back within limits" 4 times each, 3 of them within 5 s of the one before."""
from __future__ import annotations

import json

from autopilot.protocol.mavlink_dialect import mavlink  # noqa: F401  (MAVLink 2 before mavutil)
from pymavlink import mavutil

from sitl_helpers import Procs  # noqa: F401  (the procs fixture's type)

WINDOW_S = 5.0


def _tlog(path) -> list:
    conn = mavutil.mavlink_connection(str(path))
    out = []
    try:
        while True:
            m = conn.recv_match(type=["STATUSTEXT", "NAMED_VALUE_FLOAT"], blocking=False)
            if m is None:
                break
            out.append(m)
    finally:
        conn.close()
    return out


def test_no_statustext_repeats_within_5_s_fighting_a_current(procs, tmp_path):
    log_dir = tmp_path / "log"
    procs.mark(str(log_dir))
    proc = procs.start("sitl.launcher", "--scenario", "faults/current_beyond_thrust",
                       "--json", "--log", log_dir, "--port", "0", "--can-port", "0",
                       name="launcher")
    code = proc.wait(240.0)
    assert code == 0, f"launcher exited {code}\n{proc.stdout()}\n{proc.stderr()}"
    json.loads(proc.stdout())
    msgs = _tlog(log_dir / "gcs.tlog")
    last: dict = {}
    repeats = []
    for m in (m for m in msgs if m.get_type() == "STATUSTEXT"):
        t = m._timestamp
        if m.text in last and t - last[m.text] < WINDOW_S:
            repeats.append((m.text, round(t - last[m.text], 2)))
        last[m.text] = t
    assert not repeats, repeats
    assert any(t.startswith("Thrust saturated") for t in last), "saturation never announced"
    sat = [m.value for m in msgs if m.get_type() == "NAMED_VALUE_FLOAT" and m.name == "SATURATN"]
    assert len(sat) >= 10 and max(sat) > 0.0 and all(0.0 <= v <= 1.0 for v in sat)
