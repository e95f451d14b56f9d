"""Sensor health (autopilot/estimation/sensor_health.py) and the navigation failsafes it feeds
(autopilot/core/nav_failsafes.py, through the vehicle state machine), and the EKF's innovation
gates and test ratios (FS_EKF_*): pure, on sample streams."""
from __future__ import annotations

import math

import numpy as np

from autopilot.core.vehicle import Vehicle, VehicleSettings
from autopilot.estimation import Estimator
from autopilot.estimation.sensor_health import SensorHealth
from autopilot.messages import (DepthSample, DvlVelocity, Estimate, ImuSample, Mode, PositionFix,
                                VehicleState)

DT = 0.005
G = 9.81


def imu(t, rng, fresh=True, mag=True):
    n = rng.normal(0.0, 1e-3, 9)
    return ImuSample(t, (n[0], n[1], n[2]), (n[3], n[4], -G + n[5]),
                     (0.2 + n[6], n[7], 0.4 + n[8]) if mag else None, fresh)


def feed(health, t0, t1, rng, depth=True, dvl=True, fix=True, imu_fresh=True, frozen=None):
    """Ticks at 200 Hz from t0 to t1: IMU with compass every tick, depth at 50 Hz, DVL at 10 Hz,
    USBL at 5 Hz; ``frozen``: a sensor whose values repeat. Returns the last screened output."""
    out = None
    for k in range(round(t0 / DT), round(t1 / DT)):
        t = k * DT
        pending = []
        if depth and k % 4 == 0:
            pending.append(DepthSample(t, 5.0 if frozen == "depth" else 5.0 + rng.normal(0, 0.01)))
        if dvl and k % 20 == 0:
            v = (0.5, 0.0, 0.0) if frozen == "dvl" else tuple(rng.normal(0, 0.02, 3))
            pending.append(DvlVelocity(t, v, True, 0.02))
        if fix and k % 40 == 0:
            pending.append(PositionFix(t, rng.normal(0, 0.05), rng.normal(0, 0.05), 0.05, "usbl"))
        sample = imu(t, rng, imu_fresh)
        if frozen == "imu":
            sample = ImuSample(t, (0.0, 0.0, 0.01), (0.0, 0.0, -G), sample.mag_gauss)
        out = health.screen(sample, pending)
    return out


def test_healthy_sensors_are_ok_and_all_samples_pass():
    rng = np.random.default_rng(1)
    h = SensorHealth()
    assert set(h.states().values()) == {"absent"}
    feed(h, 0.0, 2.0, rng)
    fix = PositionFix(2.0, 0.0, 0.0, 0.05, "usbl")
    _, kept = h.screen(imu(2.0, rng), [fix, DepthSample(2.0, 5.0)])
    st = h.states()
    assert {k: st[k] for k in ("imu", "compass", "depth", "dvl_bottom", "usbl")} == dict.fromkeys(
        ("imu", "compass", "depth", "dvl_bottom", "usbl"), "ok")
    assert st["gps"] == st["dvl_water"] == "absent"
    assert kept == [fix, DepthSample(2.0, 5.0)]


def test_a_dropout_is_lost_after_its_own_rate_and_ok_when_it_returns():
    rng = np.random.default_rng(2)
    h = SensorHealth()
    feed(h, 0.0, 2.0, rng)
    feed(h, 2.0, 2.45, rng, fix=False)
    assert h.states()["usbl"] == "ok"                # 5 Hz: lost only after 5 periods (1 s)
    feed(h, 2.45, 3.3, rng, fix=False, depth=False)
    st = h.states()
    assert st["usbl"] == "lost" and st["depth"] == "lost" and st["imu"] == "ok"
    feed(h, 3.3, 3.5, rng)
    assert h.states()["usbl"] == h.states()["depth"] == "ok"


def test_an_imu_dropout_holds_the_last_reading_and_is_lost_after_half_a_second():
    rng = np.random.default_rng(3)
    h = SensorHealth()
    feed(h, 0.0, 1.0, rng)
    last = h._last_imu
    used, _ = feed(h, 1.0, 1.4, rng, imu_fresh=False)
    assert used.gyro_radps == last.gyro_radps and used.time_s == 1.395
    assert h.states()["imu"] == "ok"
    feed(h, 1.4, 1.6, rng, imu_fresh=False)
    assert h.states()["imu"] == "lost"


def test_a_frozen_sensor_is_named_and_not_fused():
    rng = np.random.default_rng(4)
    h = SensorHealth()
    feed(h, 0.0, 3.0, rng)
    _, kept = feed(h, 3.0, 6.0, rng, frozen="dvl")
    assert h.states()["dvl_bottom"] == "frozen"
    assert not any(isinstance(s, DvlVelocity) for s in kept)
    feed(h, 6.0, 6.2, rng, frozen="depth")
    assert h.states()["depth"] == "ok"                           # 0.2 s: not yet
    feed(h, 6.2, 7.0, rng, frozen="depth")
    assert h.states()["depth"] == "frozen"


def test_an_exact_sensor_at_rest_is_never_called_frozen():
    """Ideal (simulated) sensors repeat themselves at rest: the freeze check is for noisy ones."""
    h = SensorHealth()
    for k in range(2000):
        t = k * DT
        h.screen(ImuSample(t, (0.0, 0.0, 0.0), (0.0, 0.0, -G), (0.2, 0.0, 0.4)),
                 [DepthSample(t, 0.0)] if k % 4 == 0 else [])
    assert h.states()["imu"] == h.states()["compass"] == h.states()["depth"] == "ok"


def est(velocity_ratio=0.0, compass_ratio=0.0):
    return Estimate(0.0, VehicleState((0.0, 0.0, 5.0, 0.0), (0.0,) * 4, (0.0,) * 4),
                    (0.0, 0.0, 0.0), 0.1, 0.01, True, velocity_ratio, compass_ratio)


OK = dict.fromkeys(("imu", "compass", "depth", "dvl_bottom", "usbl"), "ok")


def armed(mode=Mode.ALT_HOLD, **kw):
    v = Vehicle(VehicleSettings(**kw), has_mission=lambda: True)
    v.update(0.0, est(), None, sensors=OK)
    assert v.set_mode(mode, 0.0).ok and v.arm(0.0).ok
    return v


def texts(events):
    return [(str(e), e.severity) for e in events]


def test_depth_sensor_error_goes_to_manual_as_ardusub():
    v = armed(Mode.POSHOLD)
    evs = v.update(1.0, est(), None, sensors={**OK, "depth": "lost"})
    assert texts(evs) == [("Depth sensor error!", 2)]
    assert v.mode is Mode.MANUAL and v.armed and "depth_sensor" in v.failsafes
    assert not v.set_mode(Mode.ALT_HOLD, 1.1).ok                   # needs depth
    assert v.update(1.2, est(), None, sensors={**OK, "depth": "lost"}) == []   # once
    assert texts(v.update(2.0, est(), None, sensors=OK)) == [("Depth sensor back", 6)]
    assert v.mode is Mode.MANUAL and not v.failsafes               # the mode stays


def test_a_lost_or_frozen_imu_disarms_and_stays_disarmed():
    v = armed()
    assert texts(v.update(1.0, est(), None, sensors={**OK, "imu": "frozen"})) == [
        ("IMU frozen: disarmed", 2)]
    assert not v.armed and v.system_status == 5
    assert not v.arm(1.1).ok                                       # Arm: IMU frozen
    assert texts(v.update(2.0, est(), None, sensors=OK)) == [
        ("IMU data back: disarmed until armed", 5)]
    assert not v.armed and v.arm(2.1).ok


def test_compass_dvl_usbl_warn_and_come_back():
    v = armed()
    bad = {**OK, "compass": "lost", "dvl_bottom": "frozen", "usbl": "lost"}
    assert texts(v.update(1.0, est(), None, sensors=bad)) == [
        ("Compass data lost", 4), ("DVL bottom track frozen", 4), ("USBL data lost", 4)]
    assert v.armed and v.mode is Mode.ALT_HOLD and not v.failsafes
    assert [t for t, _ in texts(v.update(2.0, est(), None, sensors=OK))] == [
        "Compass back", "DVL bottom track back", "USBL back"]


def test_ekf_failsafe_after_2_s_over_fs_ekf_thresh():
    v = armed(fs_ekf_action=2)
    assert v.update(1.0, est(compass_ratio=0.9), None) == []       # good last at 0 s
    assert v.update(1.9, est(compass_ratio=0.9), None) == []
    assert texts(v.update(2.0, est(compass_ratio=0.9), None)) == [("EKF bad", 4)]
    assert not v.armed and v.failsafes == {"ekf"}
    assert v.update(3.1, est(compass_ratio=0.9), None) == []
    v.update(4.0, est(), None)
    assert not v.failsafes
    w = armed(fs_ekf_action=1, fs_ekf_thresh=1.0)
    assert w.update(1.0, est(velocity_ratio=0.9), None) == []
    assert w.update(4.0, est(velocity_ratio=0.9), None) == []      # below a relaxed threshold
    w.update(5.0, est(velocity_ratio=1.5), None)
    assert w.update(5.9, est(velocity_ratio=1.5), None) == []      # good last at 4 s
    assert texts(w.update(6.0, est(velocity_ratio=1.5), None)) == [("EKF bad", 4)]
    assert w.armed                                                  # 1: warn only
    d = armed()                                                     # ArduSub: disabled
    d.update(1.0, est(velocity_ratio=5.0), None)
    assert d.update(9.0, est(velocity_ratio=5.0), None) == [] and not d.failsafes


def test_crash_check_on_the_heading_error():
    v = armed(fs_crash_check=2)
    off = math.radians(35.0)
    assert v.update(1.0, est(), None, heading_error_rad=off) == []   # passed last at 0 s
    assert v.update(1.9, est(), None, heading_error_rad=off) == []
    assert texts(v.update(2.0, est(), None, heading_error_rad=off)) == [("Crash detected", 4)]
    assert not v.armed and v.failsafes == {"crash"}
    v.update(2.1, est(), None, heading_error_rad=off)
    assert not v.failsafes                                          # disarmed: cleared
    m = armed(Mode.MANUAL, fs_crash_check=2)                        # MANUAL: not checked
    m.update(1.0, est(), None, heading_error_rad=off)
    assert m.update(5.0, est(), None, heading_error_rad=off) == [] and m.armed
    d = armed()                                                     # ArduSub: disabled
    d.update(1.0, est(), None, heading_error_rad=off)
    assert d.update(5.0, est(), None, heading_error_rad=off) == [] and d.armed


def _settled_ekf():
    """The EKF after 3 s at rest with compass, depth and DVL."""
    rng = np.random.default_rng(5)
    e = Estimator.from_config("default")
    for k in range(600):
        t = k * DT
        e.predict(imu(t, rng))
        if k % 20 == 0:
            e.update_dvl(DvlVelocity(t, tuple(rng.normal(0, 0.02, 3)), True, 0.02))
    return e, rng


def test_ekf_gates_a_compass_beyond_its_gate_and_reports_the_ratio():
    e, rng = _settled_ekf()
    assert e.compass_ratio < 0.8 and e.velocity_ratio < 0.8 and e.gated == 0
    psi = e.state_vector[3]
    c, s = math.cos(math.radians(-60.0)), math.sin(math.radians(-60.0))
    for k in range(600, 800):                      # a compass turned by 60 deg
        m = imu(k * DT, rng).mag_gauss
        e.predict(ImuSample(k * DT, (0.0, 0.0, 0.0), (0.0, 0.0, -G),
                            (c * m[0] - s * m[1], s * m[0] + c * m[1], m[2])))
    assert e.compass_ratio > 1.0 and e.gated >= 200
    assert abs(e.state_vector[3] - psi) < math.radians(2.0)        # not pulled along
    assert e.estimate().compass_ratio == e.compass_ratio


def test_ekf_gates_a_dvl_beyond_its_gate():
    e, rng = _settled_ekf()
    e.update_dvl(DvlVelocity(3.0, (2.0, 0.0, 0.0), True, 0.02))
    assert e.velocity_ratio > 1.0 and e.gated == 1
    assert abs(e.state_vector[4]) < 0.05
    e.update_dvl(DvlVelocity(3.05, (0.01, 0.0, 0.0), True, 0.02))
    assert e.velocity_ratio < 0.8
