"""gcs_scripts: mission files, the survey builder and its preview, rov-plot. The GCS side of
the mission / command protocols is in test_gcs_client.py."""
import json
import math

import numpy as np
import pytest

from gcs_scripts import mission as cli
from gcs_scripts import plot as rov_plot
from gcs_scripts import survey as sv
from gcs_scripts.mission_files import (
    MissionFileError, MissionItem, format_wpl, parse_plan, parse_wpl, read_mission, read_wpl,
    write_plan, write_wpl)
from autopilot.geodesy import HomeFrame
from autopilot.guidance.mission import MissionPlan, PlanSettings

PNG = b"\x89PNG\r\n\x1a\n"
NAN = float("nan")


def same(a, b):
    return (isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b)) \
        or a == b


# ------------------------------------------------------------------------ files and builder

def test_build_comb_writes_valid_wpl_and_plan(tmp_path):
    wpl, plan, png = tmp_path / "comb.waypoints", tmp_path / "comb.plan", tmp_path / "comb.png"
    assert cli.main(["build", "--preset", "comb", "--wpl", str(wpl), "--plan", str(plan),
                     "--preview", str(png)]) == 0
    lines = wpl.read_text().splitlines()
    assert lines[0] == "QGC WPL 110"
    rows = [ln.split("\t") for ln in lines[1:]]
    assert all(len(r) == 12 for r in rows)
    assert [int(r[0]) for r in rows] == list(range(len(rows)))
    home = rows[0]
    assert home[1] == "1" and int(home[3]) == 16                         # item 0 = home
    assert (float(home[8]), float(home[9])) == (36.07, 120.38)
    cmds = [int(r[3]) for r in rows]
    assert cmds[1] == 178 and float(rows[1][5]) == 0.2                   # DO_CHANGE_SPEED
    assert cmds[-1] == 21                                                # NAV_LAND: surface
    for r in rows[1:]:
        if int(r[3]) == 16:
            assert int(r[2]) == 3                                        # GLOBAL_RELATIVE_ALT
            assert float(r[10]) <= 0.0                                   # -depth
    # parse back
    items = read_wpl(wpl)
    assert len(items) == len(rows) and items[0].seq == 0
    # .plan: the keys QGroundControl needs
    p = json.loads(plan.read_text())
    assert (p["fileType"], p["version"], p["groundStation"]) == ("Plan", 1, "QGroundControl")
    m = p["mission"]
    assert (m["version"], m["firmwareType"], m["vehicleType"]) == (2, 3, 12)
    assert {"cruiseSpeed", "hoverSpeed", "plannedHomePosition", "items"} <= set(m)
    assert m["plannedHomePosition"] == [36.07, 120.38, 0.0]
    assert len(m["items"]) == len(rows) - 1                              # home is not an item
    assert {"geoFence", "rallyPoints"} <= set(p)
    for k, it in enumerate(m["items"], start=1):
        assert it["type"] == "SimpleItem" and it["doJumpId"] == k
        assert {"autoContinue", "command", "frame", "params"} <= set(it)
        assert len(it["params"]) == 7
        if it["command"] == 16:
            assert {"AMSLAltAboveTerrain", "Altitude", "AltitudeMode"} <= set(it)
            assert it["AltitudeMode"] == 1 and it["Altitude"] == it["params"][6] <= 0
    assert png.read_bytes()[:8] == PNG
    # the .plan reads back to the same items
    back = read_mission(plan)
    assert len(back) == len(items)
    for a, b in zip(items[1:], back[1:]):
        assert all(same(getattr(a, f), getattr(b, f)) for f in
                   ("command", "frame", "param1", "param2", "param3", "param4", "x", "y", "z"))


def test_comb_preset_covers_the_rectangle_and_follows_eq45():
    s = sv.comb_preset()
    home = HomeFrame(*sv.HOME)
    items = s.items()
    wps = [it for it in items[1:] if it.command == 16]
    ned = [home.to_ned(it.x, it.y) for it in wps]
    xs, ys = [n for n, _, _ in ned], [e for _, e, _ in ned]
    # Eq. 45: passes x 0..4 at y = 1, 3, 5 (1 cm: the 1e-7 deg resolution of MISSION_ITEM_INT)
    assert min(xs) == pytest.approx(0.0, abs=0.01) and max(xs) == pytest.approx(4.0, abs=0.01)
    assert sorted({round(y) for y in ys}) == [1, 3, 5]
    for y in (1, 3, 5):
        on = sorted(x for x, yy in zip(xs, ys) if abs(yy - y) < 0.05)
        assert on[0] == pytest.approx(0, abs=0.01) and on[-1] == pytest.approx(4, abs=0.01)
        assert max(np.diff(on)) <= 0.5 + 0.01                           # sampled every 0.5 m
    # the first waypoint is the dive target: Eq. 45's 6 m at (0, 1); the depths follow Eq. 45
    assert -wps[0].z == pytest.approx(6.0, abs=1e-9)
    for it, (x, y, _) in zip(wps, ned):
        assert -it.z == pytest.approx(sv.terrain_depth(x, y), abs=0.01)
    # headings: north on passes 1 and 3, south on pass 2
    assert {it.param4 for it, y in zip(wps, ys) if abs(y - 3) < 0.05} == {180.0}
    assert {it.param4 for it, y in zip(wps, ys) if abs(y - 3) >= 0.05} == {0.0}
    assert items[-1].command == 21


def test_terrain_profile_values():
    k = 0.1 * math.pi
    off = 6 - 4 * math.cos(k)
    assert sv.terrain_depth(0, 1) == pytest.approx(6.0)                  # continuous at 30 s
    assert sv.terrain_depth(4, 5) == pytest.approx(off + 5 * math.sin(0.4 * math.pi))
    assert sv.terrain_depth(2.5, 3.0) == pytest.approx(
        off + 5 * math.sin(k * 2.5) + 4 * math.cos(k * 3.0))
    # a lawnmower with the profile: clamped to min_depth where the profile nears the surface
    s = sv.Survey(width_m=20, height_m=20, spacing_m=10, offset_ned=(10, 5), depth_m=None,
                  terrain_step_m=2, min_depth_m=0.5)
    d = [w[2] for w in s.waypoints()]
    assert min(d) == 0.5 and max(d) <= off + 9
    for x, y, depth, _ in s.waypoints():
        assert depth == pytest.approx(max(0.5, sv.terrain_depth(x, y)))


def test_lawnmower_geometry_and_options(tmp_path):
    s = sv.Survey(width_m=25, height_m=40, spacing_m=10, heading_deg=90, depth_m=8,
                  turn_radius_m=5, speed_mps=0.4, surface_at_end=False)
    assert s.cross_offsets() == [0, 10, 20, 25]                          # last pass on the edge
    p = s.passes()
    assert len(p) == 4
    # heading 90: passes run east, stepping south (starboard of east)
    (a0, a1, h0), (b0, _, h1) = p[0], p[1]
    assert a1[1] - a0[1] == pytest.approx(40) and abs(a1[0] - a0[0]) < 1e-9
    assert b0[0] == pytest.approx(-10) and h1 == pytest.approx(h0 + math.pi)
    items = s.items()
    assert [it.command for it in items] == [16, 178] + [16] * 8          # no NAV_LAND
    assert all(it.z == -8.0 for it in items[2:])
    out = tmp_path / "lawn.png"
    assert cli.main(["build", "--width", "25", "--height", "40", "--spacing", "10",
                     "--heading", "90", "--depth", "8", "--turn-radius", "5",
                     "--preview", str(out), "--wpl", str(tmp_path / "l.txt")]) == 0
    assert out.read_bytes()[:8] == PNG
    assert cli.main(["build", "--width", "25"]) == 2                     # missing sides
    assert cli.main(["build", "--preset", "comb", "--width", "3"]) == 2  # preset fixes it


def test_preview_follows_the_dubins_path(tmp_path):
    s = sv.comb_preset()
    tr = sv.preview(s.items(), tmp_path / "p.png", turn_radius_m=1.0, speed_mps=0.2,
                    rectangle=s.corners())
    assert (tmp_path / "p.png").read_bytes()[:8] == PNG
    x, y, z = map(np.asarray, (tr.x, tr.y, tr.z))
    # the U-turn between passes 1 and 2 is the semicircle of Eq. 45 (centre (4, 2), r = 1)
    turn = (x > 4.0 + 1e-3) & (y > 1.0) & (y < 3.0)
    assert turn.any()
    assert np.allclose(np.hypot(x[turn] - 4.0, y[turn] - 2.0), 1.0, atol=0.02)
    # surfaced at the end; deepest at Eq. 45's 10.755 m less the DubinsLegs blend at the joint
    assert z[-1] == 0.0 and z.max() == pytest.approx(10.755, abs=0.05)
    assert tr.speeds_mps == [0.2]


def test_preview_is_the_vehicles_plan():
    """plan_track walks the vehicle's own MissionPlan, built from the items as it holds them."""
    items = sv.comb_preset().items()
    tr = sv.plan_track(items, speed_mps=0.2)
    plan = MissionPlan(sv.held_items(items), HomeFrame(*sv.HOME, 0.0), (0.0, 0.0, 0.0, 0.0),
                       PlanSettings(0.2, 1.0, 0.3, 0.2))
    assert tr.duration_s == plan.duration_s and plan.ends_at_surface
    assert (tr.x[-1], tr.y[-1], tr.z[-1]) == tuple(plan(plan.duration_s).eta_d[:3])
    assert [seq for seq, *_ in tr.waypoints] == list(range(2, len(items)))
    local = MissionItem(2, 0, 1, 16, 0, 0, 0, NAN, 3.0, 4.0, -2.0, 1)      # MAV_FRAME_LOCAL_NED
    with pytest.raises(ValueError, match="item 2: frame 1 has no latitude"):
        sv.plan_track(items[:2] + [local])


def test_wpl_round_trip_and_errors(tmp_path):
    items = [MissionItem(0, 1, 0, 16, 0, 0, 0, 0, 36.07, 120.38, 0.0, 1),
             MissionItem(1, 0, 3, 16, 0.5, 1.25, 0, NAN, 36.0700123, 120.3800456, -7.3, 1),
             MissionItem(2, 0, 2, 178, 1, 0.3, -1, 0, 0, 0, 0, 1),
             MissionItem(3, 0, 3, 21, 0, 0, 0, NAN, 36.07001, 120.38002, 0.0, 0)]
    f = tmp_path / "m.waypoints"
    write_wpl(f, items)
    back = read_wpl(f)
    assert len(back) == len(items)
    for a, b in zip(items, back):
        assert all(same(float(getattr(a, k)), float(getattr(b, k))) for k in a.__dataclass_fields__)
    assert format_wpl(back) == f.read_text()
    # spaces instead of tabs (old files) are read too
    assert len(parse_wpl(f.read_text().replace("\t", "  "))) == 4
    # .plan round trip through write_plan / parse_plan
    write_plan(tmp_path / "m.plan", items, 0.3)
    obj = json.loads((tmp_path / "m.plan").read_text())
    assert obj["mission"]["items"][0]["params"][3] is None               # NaN -> null
    again = parse_plan(obj)
    assert all(same(float(getattr(a, k)), float(getattr(b, k)))
               for a, b in zip(items[1:], again[1:]) for k in ("param4", "x", "y", "z"))
    with pytest.raises(MissionFileError, match="header"):
        parse_wpl("QGC WPL 999\n")
    with pytest.raises(MissionFileError, match="line 2: 3 fields"):
        parse_wpl("QGC WPL 110\n0\t1\t0\n")
    with pytest.raises(MissionFileError, match="INDEX"):
        parse_wpl("QGC WPL 110\n1\t0\t3\t16\t0\t0\t0\t0\t1\t2\t-3\t1\n")


# ------------------------------------------------------------------------ rov-plot

def _fake_run(path, n=400, thrusters=4, with_run=False):
    path.mkdir()
    t = np.arange(n) * 0.005
    truth_cols = (["t", "x", "y", "z", "psi", "u", "v", "w", "r", "u_r", "v_r", "w_r", "r_r",
                   "vc_n", "vc_e", "vc_d", "X", "Y", "Z", "N"]
                  + [f"f{i}" for i in range(thrusters)] + [f"cmd{i}" for i in range(thrusters)])
    truth = np.zeros((n, len(truth_cols)))
    truth[:, 0] = t
    truth[:, 1], truth[:, 2], truth[:, 3] = np.sin(0.1 * t), np.cos(0.1 * t), 0.1 * t
    truth[:, 4] = 0.1 * t
    truth[:, 13] = 0.5
    truth[:, 20:20 + thrusters] = np.sin(t)[:, None] * np.arange(1, thrusters + 1)
    np.savez_compressed(path / "sitl.npz", data=truth, columns=np.array(truth_cols))
    ap_cols = (["t", "x", "y", "z", "psi", "u", "v", "w", "r", "u_r", "v_r", "w_r", "r_r",
                "x_d", "y_d", "z_d", "psi_d", "X", "Y", "Z", "N", "Xa", "Ya", "Za", "Na",
                "vch_n", "vch_e", "vch_d", "pos_sigma", "saturated", "iter_us"]
               + [f"f{i}" for i in range(thrusters)])
    ap = np.zeros((n, len(ap_cols)))
    ap[:, 0] = t
    ap[:, 1:5] = truth[:, 1:5] + 0.01
    ap[:, 13:17] = truth[:, 1:5] + 0.02
    ap[:, 25] = 0.45
    # columns in another order than the SITL writes them: read by name
    order = np.random.default_rng(0).permutation(len(ap_cols))
    np.savez_compressed(path / "autopilot.npz", data=ap[:, order],
                        columns=np.array(ap_cols)[order])
    if with_run:
        np.savez_compressed(path / "run.npz", t=t, truth=truth[:, 1:4], reference=ap[:, 13:16],
                            estimate=ap[:, 1:4], current=truth[:, 13:15],
                            current_estimate=ap[:, 25:27], tau=ap[:, 17:21])
    return path


def test_rov_plot_writes_png(tmp_path):
    run = _fake_run(tmp_path / "run")
    assert rov_plot.main([str(run), "--out", str(tmp_path / "a.png")]) == 0
    assert (tmp_path / "a.png").read_bytes()[:8] == PNG
    d = rov_plot.load_run(run)
    assert np.allclose(d["ref"] - d["truth"], 0.02) and np.allclose(d["current_est"][:, 0], 0.45)
    # run.npz alone
    run2 = _fake_run(tmp_path / "run2", with_run=True)
    (run2 / "sitl.npz").unlink()
    assert rov_plot.main([str(run2)]) == 0
    assert (run2 / "run.png").read_bytes()[:8] == PNG


def test_rov_plot_clear_errors(tmp_path, capsys):
    assert rov_plot.main([str(tmp_path / "nope")]) == 2
    assert "no such run folder" in capsys.readouterr().err
    run = _fake_run(tmp_path / "run")
    (run / "autopilot.npz").unlink()
    assert rov_plot.main([str(run)]) == 2
    assert "missing autopilot.npz" in capsys.readouterr().err
    np.savez_compressed(run / "autopilot.npz", data=np.zeros((3, 2)), columns=np.array(["t", "x"]))
    assert rov_plot.main([str(run)]) == 2
    assert "no column 'x_d'" in capsys.readouterr().err
