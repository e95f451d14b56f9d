"""Simulated sensors: physics of each reading, noise figures, rates, availability, seeds, config."""
import math

import numpy as np
import pytest
import yaml

from autopilot.messages import DepthSample, DvlVelocity, ImuSample, PositionFix
from config import CONFIG_DIR
from config.loader import ConfigError, Section, open_config
from autopilot.hydrostatics import depth_from_pressure, pressure_from_depth
from sitl.sensors import PressureSample, SensorSuite, Truth

REALISTIC = CONFIG_DIR / "sensors" / "realistic.yaml"
G = 9.81


def _realistic_data():
    return yaml.safe_load(REALISTIC.read_text())


def _suite(data=None, seed=0, imu_rate_hz=None):
    return SensorSuite.from_config(Section(data or _realistic_data(), REALISTIC), seed, imu_rate_hz)


def _truth(t, eta=(0.0, 0.0, 5.0, 0.0), nu=(0.0,) * 4, nu_r=None, accel=(0.0, 0.0, 0.0)):
    return Truth(t, eta, nu, nu if nu_r is None else nu_r, accel, (0.0, 0.0, 0.0))


def _of(samples, kind, **match):
    return [s for s in samples if isinstance(s, kind)
            and all(getattr(s, k) == v for k, v in match.items())]


def _run(suite, times, **truth):
    out = []
    for t in times:
        out.extend(suite.sample(_truth(t, **truth)))
    return out


def test_pressure_depth_pair():
    assert pressure_from_depth(10.0) == pytest.approx(101325.0 + 1025.0 * 9.81 * 10.0)
    assert pressure_from_depth(0.0) == 101325.0
    for z in (-0.5, 0.0, 0.3, 42.0, 100.0):
        assert depth_from_pressure(pressure_from_depth(z)) == pytest.approx(z, abs=1e-12)
    assert depth_from_pressure(pressure_from_depth(3.0, 1000.0, 9.8, 9e4), 1000.0, 9.8, 9e4) \
        == pytest.approx(3.0)


def test_imu_at_rest_and_heading_from_the_magnetometer():
    ideal = SensorSuite.load("ideal")
    for k, psi in enumerate((0.0, 0.7, -2.5, 3.1)):
        imu = _of(ideal.sample(_truth(k * 0.01, eta=(0.0, 0.0, 2.0, psi))), ImuSample)[0]
        assert imu.accel_mps2 == (0.0, 0.0, -G) and imu.gyro_radps == (0.0, 0.0, 0.0)
        m = imu.mag_gauss
        assert math.atan2(-m[1], m[0]) == pytest.approx(psi, abs=1e-12)
        assert m[2] == 0.4 and math.hypot(m[0], m[1]) == pytest.approx(0.2)
    # Realistic: the same on average, within bias and noise.
    imus = _of(_run(_suite(seed=4), np.arange(0.0, 1.0, 0.005), eta=(0.0, 0.0, 2.0, 0.7)),
               ImuSample)
    accel = np.mean([s.accel_mps2 for s in imus], axis=0)
    np.testing.assert_allclose(accel, (0.0, 0.0, -G), atol=0.05)
    heading = [math.atan2(-s.mag_gauss[1], s.mag_gauss[0]) for s in imus if s.mag_gauss]
    assert len(heading) == 50
    assert np.mean(heading) == pytest.approx(0.7, abs=0.03)


def test_accel_and_gyro_in_a_steady_turn():
    u, r, psi = 1.2, 0.4, 1.0
    # Circle at speed u, yaw rate r: ground acceleration u r towards the centre (to starboard).
    accel_ned = (-u * r * math.sin(psi), u * r * math.cos(psi), 0.0)
    imu = _of(SensorSuite.load("ideal").sample(
        _truth(0.0, eta=(3.0, 4.0, 2.0, psi), nu=(u, 0.0, 0.0, r), accel=accel_ned)), ImuSample)[0]
    assert imu.accel_mps2 == pytest.approx((0.0, u * r, -G), abs=1e-12)
    assert imu.gyro_radps == (0.0, 0.0, r)
    # Diving while accelerating forward: the body sees both.
    accel_ned = (0.3 * math.cos(psi), 0.3 * math.sin(psi), 0.2)
    imu = _of(SensorSuite.load("ideal").sample(
        _truth(0.0, eta=(3.0, 4.0, 2.0, psi), accel=accel_ned)), ImuSample)[0]
    assert imu.accel_mps2 == pytest.approx((0.3, 0.0, 0.2 - G), abs=1e-12)


def test_noise_statistics_match_the_config():
    # 400 s at the surface, called at the IMU rate (200 Hz): >= 2000 samples per sensor.
    suite = _suite(seed=11)
    biases, samples = [], []
    for t in np.arange(0.0, 400.0, 0.005).tolist():
        samples.extend(suite.sample(_truth(t, eta=(5.0, -3.0, 0.1, 0.2), nu=(0.5, 0.1, 0.0, 0.05),
                                           nu_r=(0.3, 0.2, 0.0, 0.05))))
        if len(biases) < 2000:
            biases.append(suite.imu.bias[0][0])
    imu = _of(samples, ImuSample)[:2000]           # first 10 s: the bias walk is negligible
    gyro = np.array([s.gyro_radps for s in imu])
    accel = np.array([s.accel_mps2 for s in imu])
    assert np.std(gyro, axis=0) == pytest.approx([3.4e-4 * math.sqrt(200.0)] * 3, rel=0.1)
    assert np.std(accel, axis=0) == pytest.approx([4e-3 * math.sqrt(200.0)] * 3, rel=0.1)
    assert np.std(np.diff(biases)) == pytest.approx(2e-5 * math.sqrt(0.005), rel=0.1)
    mag = np.array([s.mag_gauss for s in _of(samples, ImuSample) if s.mag_gauss][:2000])
    assert np.std(mag, axis=0) == pytest.approx([0.01] * 3, rel=0.1)
    pressure = np.array([s.abs_pressure_pa for s in _of(samples, PressureSample)])
    assert np.std(pressure) == pytest.approx(20.0, rel=0.1)
    assert np.mean(pressure) == pytest.approx(pressure_from_depth(0.1), abs=2.0)
    gps = np.array([(s.north_m, s.east_m) for s in _of(samples, PositionFix)])
    assert len(gps) == 2000
    assert np.std(gps, axis=0) == pytest.approx([0.5, 0.5], rel=0.1)
    assert np.mean(gps, axis=0) == pytest.approx([5.0, -3.0], abs=0.05)
    for bottom, sigma, mean in ((True, 0.02, (0.5, 0.1, 0.0)), (False, 0.03, (0.3, 0.2, 0.0))):
        v = np.array([s.velocity_mps for s in _of(samples, DvlVelocity, bottom_track=bottom)])
        assert len(v) >= 2000
        assert np.std(v, axis=0) == pytest.approx([sigma] * 3, rel=0.1)
        assert np.mean(v, axis=0) == pytest.approx(mean, abs=0.005)


def test_rates_from_1khz_physics():
    suite = _suite(seed=1)
    per_step = [suite.sample(_truth(k * 0.001, eta=(0.0, 0.0, 0.1, 0.0))) for k in range(1000)]
    imu_steps = [k for k, s in enumerate(per_step) if _of(s, ImuSample)]
    assert imu_steps == list(range(0, 1000, 5))            # 200 Hz: exactly every 5th step
    samples = [x for s in per_step for x in s]
    assert sum(1 for s in _of(samples, ImuSample) if s.mag_gauss) == 50
    assert len(_of(samples, PressureSample)) == len(_of(samples, DepthSample)) == 50
    assert len(_of(samples, PositionFix, source="gps")) == 5
    assert len(_of(samples, DvlVelocity, bottom_track=True)) == 10
    assert len(_of(samples, DvlVelocity, bottom_track=False)) == 5
    # Time accumulated step by step drifts in the last bits: the grid still holds.
    suite, t, count = _suite(seed=1), 0.0, 0
    for _ in range(10000):
        count += len(_of(suite.sample(_truth(t)), ImuSample))
        t += 0.001
    assert count == 2000
    # The SITL's override: the IMU at the control rate.
    fast = _suite(imu_rate_hz=100.0)
    assert len(_of(_run(fast, [k * 0.001 for k in range(1000)]), ImuSample)) == 100
    # A gap: one sample, then back on the grid (no burst of catch-up samples).
    gap = _suite()
    assert len(_of(gap.sample(_truth(0.0)), ImuSample)) == 1
    assert len(_of(gap.sample(_truth(1.0012)), ImuSample)) == 1
    assert len(_of(gap.sample(_truth(1.0013)), ImuSample)) == 0
    assert len(_of(gap.sample(_truth(1.005)), ImuSample)) == 1


def test_gps_only_near_the_surface_usbl_at_depth():
    times = [k * 0.001 for k in range(1000)]
    assert _of(_run(_suite(), times, eta=(0.0, 0.0, 2.0, 0.0)), PositionFix) == []
    assert len(_of(_run(_suite(), times, eta=(0.0, 0.0, 0.29, 0.0)), PositionFix)) == 5
    data = _realistic_data()
    data["gps"]["at_depth"] = True
    assert len(_of(_run(_suite(data), times, eta=(0.0, 0.0, 2.0, 0.0)), PositionFix)) == 5
    data = _realistic_data()
    data["usbl"]["enabled"] = True
    fixes = _of(_run(_suite(data), times, eta=(1.0, 2.0, 30.0, 0.0)), PositionFix)
    assert [f.source for f in fixes] == ["usbl"] * 5 and fixes[0].sigma_m == 0.05
    # Switching the USBL on leaves every other sensor's noise unchanged.
    plain = _run(_suite(), times, eta=(1.0, 2.0, 30.0, 0.0))
    with_usbl = _run(_suite(data), times, eta=(1.0, 2.0, 30.0, 0.0))
    assert [s for s in with_usbl if not isinstance(s, PositionFix)] == plain


def test_dvl_bottom_lock_needs_a_close_enough_seabed():
    data = _realistic_data()
    data["dvl"]["bottom_track"].update(max_altitude_m=10.0, seabed_depth_m=20.0)
    times = [k * 0.001 for k in range(1000)]
    high = _run(_suite(data), times, eta=(0.0, 0.0, 5.0, 0.0))
    assert _of(high, DvlVelocity, bottom_track=True) == []
    assert len(_of(high, DvlVelocity, bottom_track=False)) == 5
    low = _run(_suite(data), times, eta=(0.0, 0.0, 15.0, 0.0))
    assert len(_of(low, DvlVelocity, bottom_track=True)) == 10


def test_ideal_suite_is_exact_on_every_call():
    suite = SensorSuite.load("ideal", seed=5)
    assert suite.cfg.ideal
    for k in range(20):
        t = k * 0.001
        eta, nu, nu_r = (1.0 + t, -2.0, 37.25 + t, 0.3), (0.4, -0.1, 0.05, 0.02), \
            (0.1, 0.2, 0.05, 0.02)
        out = suite.sample(Truth(t, eta, nu, nu_r, (0.01, -0.02, 0.03), (0.3, -0.3, 0.0)))
        kinds = [type(s).__name__ for s in out]
        assert kinds == ["ImuSample", "PressureSample", "DepthSample", "PositionFix",
                         "DvlVelocity", "DvlVelocity"]
        imu, pressure, depth, fix, bottom, water = out
        assert imu.gyro_radps == (0.0, 0.0, 0.02) and imu.mag_gauss is not None
        assert depth.depth_m == eta[2]
        assert pressure.abs_pressure_pa == pytest.approx(pressure_from_depth(eta[2]), abs=1e-9)
        assert (fix.north_m, fix.east_m, fix.sigma_m, fix.source) == (eta[0], eta[1], 0.0, "gps")
        assert bottom.velocity_mps == nu[0:3] and bottom.bottom_track
        assert water.velocity_mps == nu_r[0:3] and not water.bottom_track
        assert all(s.time_s == t for s in out)
    # The control-rate override applies to the ideal IMU too.
    slow = SensorSuite.load("ideal", imu_rate_hz=200.0)
    assert len(_of(_run(slow, [k * 0.001 for k in range(100)]), ImuSample)) == 20


def test_same_seed_same_samples():
    times = [k * 0.001 for k in range(500)]
    kw = dict(eta=(0.0, 0.0, 0.1, 0.5), nu=(0.3, 0.0, 0.0, 0.1))
    a, b, c = (_run(_suite(seed=s), times, **kw) for s in (7, 7, 8))
    assert a == b
    assert a != c and len(a) == len(c)


def _write(tmp_path, data):
    path = tmp_path / "sensors.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def test_config_errors_name_the_key_and_the_file(tmp_path):
    data = _realistic_data()
    del data["imu"]["gyro"]["noise_density_radps_rthz"]
    path = _write(tmp_path, data)
    with pytest.raises(ConfigError) as err:
        SensorSuite.from_config(open_config("sensors", str(path)), 0)
    assert "'imu.gyro.noise_density_radps_rthz' is missing" in str(err.value)
    assert str(path) in str(err.value)
    cases = [
        (("depth", "noise_pa"), -1.0, r"'depth.noise_pa' must be >= 0"),
        (("gps", "rate_hz"), 0, r"'gps.rate_hz' must be > 0"),
        (("usbl", "enabled"), "yes", r"'usbl.enabled' must be true or false"),
        (("dvl", "water_track", "sigma_mps"), "low",
         r"'dvl.water_track.sigma_mps' must be a number"),
        (("imu", "gyro", "noise_densty_radps_rthz"), 1e-4,      # a typo is refused
         r"'imu.gyro.noise_densty_radps_rthz' is not"),
        (("dvl", "bottom_track", "seabed_depth_m"), 20.0, r"seabed_depth_m go together"),
        (("environment", "magnetic_field_ned_gauss"), [0.0, 0.0, 0.4], r"horizontal part"),
    ]
    for keys, value, message in cases:
        data = _realistic_data()
        node = data
        for key in keys[:-1]:
            node = node[key]
        node[keys[-1]] = value
        with pytest.raises(ConfigError, match=message):
            SensorSuite.from_config(open_config("sensors", str(_write(tmp_path, data))), 0)
    ideal = yaml.safe_load((CONFIG_DIR / "sensors" / "ideal.yaml").read_text())
    ideal["gps"] = {"sigma_m": 1.0}
    with pytest.raises(ConfigError, match="'gps' is not a sensor setting in an ideal suite"):
        SensorSuite.from_config(open_config("sensors", str(_write(tmp_path, ideal))), 0)
    with pytest.raises(ValueError, match="seed"):
        _suite(seed=-1)
