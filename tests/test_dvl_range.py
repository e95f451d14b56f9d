"""The DVL's range to the bottom, end to end short of a ground station: the SITL's altitude over
a seabed (value, noise stream of its own, only with bottom lock, config), the lockstep link's
DISTANCE_SENSOR round trip, the rangefinder's sensor health, and the telemetry ArduSub sends for
it (DISTANCE_SENSOR, RANGEFINDER in EXTRA3, SYS_STATUS LASER_POSITION)."""
from __future__ import annotations

import numpy as np
import pytest
import yaml

from autopilot.estimation.sensor_health import SensorHealth
from autopilot.mavlink.telemetry import (DISTANCE_SENSOR, RANGEFINDER, STREAMS, SYS_STATUS,
                                         SensorStatus, Snapshot, Telemetry)
from autopilot.messages import DvlVelocity, ImuSample, RangeSample
from autopilot.protocol.mavlink_dialect import mavlink
from autopilot.protocol.sitl_link import SensorDecoder, SensorEncoder, encode_bundle
from config import CONFIG_DIR
from config.loader import ConfigError, Section, open_config
from sitl.scenario import Fault
from sitl.sensor_faults import SensorFaults
from sitl.sensors import SensorSuite, Truth

REALISTIC = CONFIG_DIR / "sensors" / "realistic.yaml"
SEABED_M, MAX_ALT_M = 20.0, 10.0
LASER = mavlink.MAV_SYS_STATUS_SENSOR_LASER_POSITION


def _data(seabed: bool = True, sigma_m: float = 0.05) -> dict:
    data = yaml.safe_load(REALISTIC.read_text())
    bottom = data["dvl"]["bottom_track"]
    bottom["altitude_sigma_m"] = sigma_m
    if seabed:
        bottom.update(max_altitude_m=MAX_ALT_M, seabed_depth_m=SEABED_M)
    return data


def _run(data: dict, depth_m: float, seconds: float = 10.0, seed: int = 3) -> list:
    suite = SensorSuite.from_config(Section(data, REALISTIC), seed)
    out = []
    for k in range(int(seconds * 1000)):
        eta = (0.0, 0.0, depth_m, 0.0)
        out.extend(suite.sample(Truth(k * 0.001, eta, (0.1, 0.0, 0.0, 0.0), (0.1, 0.0, 0.0, 0.0),
                                      (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))))
    return out


def _ranges(samples: list) -> list[RangeSample]:
    return [s for s in samples if isinstance(s, RangeSample)]


def test_the_range_is_the_altitude_over_the_seabed_at_the_bottom_track_rate():
    samples = _run(_data(), 15.0)
    ranges = _ranges(samples)
    bottom = [s for s in samples if isinstance(s, DvlVelocity) and s.bottom_track]
    assert len(ranges) == len(bottom) == 100                       # 10 Hz for 10 s
    assert [r.time_s for r in ranges] == [b.time_s for b in bottom]
    d = np.array([r.distance_m for r in ranges])
    assert d.mean() == pytest.approx(SEABED_M - 15.0, abs=0.02)
    assert d.std() == pytest.approx(0.05, rel=0.2)
    assert {(r.min_distance_m, r.max_distance_m, r.sigma_m) for r in ranges} == {
        (0.0, MAX_ALT_M, 0.05)}
    exact = _ranges(_run(_data(sigma_m=0.0), 12.5, seconds=1.0))
    assert {r.distance_m for r in exact} == {SEABED_M - 12.5}


def test_no_lock_no_range_and_no_seabed_no_range():
    assert _ranges(_run(_data(), SEABED_M - MAX_ALT_M - 0.5, seconds=2.0)) == []
    assert _ranges(_run(_data(seabed=False), 15.0, seconds=2.0)) == []


def test_the_range_goes_with_the_bottom_lock_and_the_dvl_faults():
    samples = _run(_data(), 15.0, seconds=3.0)
    for kind, sensor in (("dvl_bottom_lock_loss", ""), ("sensor_dropout", "dvl")):
        faults = SensorFaults([Fault(kind, 1.0, 1.0, sensor=sensor)], 1025.0 * 9.81)
        times = [r.time_s for r in _ranges(faults.apply(samples))]
        assert times and not [t for t in times if 1.0 <= t < 2.0], kind
        assert [t for t in times if t >= 2.0]


def test_the_range_noise_is_a_stream_of_its_own():
    """Every other sample is the same, bit for bit, with and without the range: nothing else's
    noise moved (the existing scenarios' figures stay identical)."""
    with_range = _run(_data(), 15.0, seconds=3.0)
    data = _data()
    del data["dvl"]["bottom_track"]["seabed_depth_m"], data["dvl"]["bottom_track"]["max_altitude_m"]
    without = _run(data, 15.0, seconds=3.0)
    assert [s for s in with_range if not isinstance(s, RangeSample)] == without
    noisier = _data(sigma_m=0.5)
    others = [s for s in _run(noisier, 15.0, seconds=3.0) if not isinstance(s, RangeSample)]
    assert others == without


def test_altitude_sigma_is_validated_and_required(tmp_path):
    path = tmp_path / "sensors.yaml"
    data = _data()
    del data["dvl"]["bottom_track"]["altitude_sigma_m"]
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ConfigError) as err:
        SensorSuite.from_config(open_config("sensors", str(path)), 0)
    assert "'dvl.bottom_track.altitude_sigma_m' is missing" in str(err.value)
    assert str(path) in str(err.value)
    path.write_text(yaml.safe_dump(_data(sigma_m=-0.1)))
    with pytest.raises(ConfigError, match=r"'dvl.bottom_track.altitude_sigma_m' must be >= 0"):
        SensorSuite.from_config(open_config("sensors", str(path)), 0)
    water = _data()
    water["dvl"]["water_track"]["altitude_sigma_m"] = 0.05       # the water track has no range
    path.write_text(yaml.safe_dump(water))
    with pytest.raises(ConfigError, match=r"'dvl.water_track.altitude_sigma_m' is not"):
        SensorSuite.from_config(open_config("sensors", str(path)), 0)


def test_distance_sensor_round_trip_on_the_lockstep_link():
    mav = mavlink.MAVLink(None, 1, 200)
    enc, dec = SensorEncoder(mav, 36.07, 120.38), SensorDecoder(36.07, 120.38)
    imu = ImuSample(1.5, (0.0, 0.0, 0.0), (0.0, 0.0, -9.81))
    sample = RangeSample(1.5, 7.4321, 0.0, 50.0, 0.05)
    wire, _ = encode_bundle(enc, [imu, sample], 12.0)
    parser = mavlink.MAVLink(None)
    msgs = parser.parse_buffer(wire)
    assert [m.get_type() for m in msgs] == ["DISTANCE_SENSOR", "HIL_SENSOR"]   # before the tick
    m = msgs[0]
    assert (m.orientation, m.id, m.type, m.covariance) == (
        mavlink.MAV_SENSOR_ROTATION_PITCH_270, 0, mavlink.MAV_DISTANCE_SENSOR_ULTRASOUND, 25)
    (back,) = dec.decode(m)
    assert back == RangeSample(1.5, 7.43, 0.0, 50.0, 0.05)        # cm on the wire
    unknown = parser.parse_buffer(enc.distance(RangeSample(2.0, 3.0, 0.1, 50.0, None)))[0]
    assert unknown.covariance == 255 and dec.decode(unknown)[0].sigma_m is None
    sideways = mav.distance_sensor_encode(0, 10, 5000, 300, 1, 0,
                                          mavlink.MAV_SENSOR_ROTATION_NONE, 25)
    assert dec.decode(sideways) == [] and dec.rejected == 1


def _tick(health: SensorHealth, t: float, ranges: list):
    return health.screen(ImuSample(t, (0.0, 0.0, 0.0), (0.0, 0.0, -9.81)), ranges)[1]


def test_rangefinder_health_absent_ok_lost():
    health = SensorHealth()
    _tick(health, 0.0, [])
    assert health.states()["rangefinder"] == "absent"
    for k in range(20):                        # 10 Hz for 2 s
        t = k * 0.1
        kept = _tick(health, t, [RangeSample(t, 5.0 + 0.01 * k, 0.0, 50.0, 0.05)])
        assert kept and isinstance(kept[0], RangeSample)
    assert health.states()["rangefinder"] == "ok"
    _tick(health, 3.0, [])                     # 1.1 s of silence: lost
    assert health.states()["rangefinder"] == "lost"


class _Vehicle:
    mode, armed, base_mode, custom_mode, system_status = 19, False, 0, 19, 3
    failsafes: set = set()
    thrust_allowed = False

    def arming_checks(self):
        return type("Checks", (), {"ok": True})()


def test_distance_sensor_rangefinder_and_the_laser_position_bit():
    assert STREAMS[DISTANCE_SENSOR] == STREAMS[RANGEFINDER] == (
        1.0, mavlink.MAV_DATA_STREAM_EXTRA3)
    tel = Telemetry(mavlink.MAVLink(None, 1, 1))
    r = RangeSample(4.0, 8.25, 0.0, 50.0, 0.05)
    snap = Snapshot(time_s=4.0, estimate=None, vehicle=_Vehicle(), rangefinder=r,
                    sensors=SensorStatus(rangefinder=True))
    ds, rf, status = (tel.build(m, snap) for m in (DISTANCE_SENSOR, RANGEFINDER, SYS_STATUS))
    assert (ds.current_distance, ds.min_distance, ds.max_distance, ds.orientation, ds.id,
            ds.covariance, ds.time_boot_ms) == (825, 0, 5000, 25, 0, 25, 4000)
    assert (rf.distance, rf.voltage) == (8.25, 0.0)
    assert status.onboard_control_sensors_present & LASER
    assert status.onboard_control_sensors_enabled & LASER
    assert status.onboard_control_sensors_health & LASER
    lost = Snapshot(time_s=5.0, estimate=None, vehicle=_Vehicle(),
                    sensors=SensorStatus(rangefinder=False))
    assert tel.build(DISTANCE_SENSOR, lost) is None and tel.build(RANGEFINDER, lost) is None
    status = tel.build(SYS_STATUS, lost)
    assert status.onboard_control_sensors_present & LASER
    assert not status.onboard_control_sensors_health & LASER
    none = tel.build(SYS_STATUS, Snapshot(time_s=5.0, estimate=None, vehicle=_Vehicle()))
    assert not none.onboard_control_sensors_present & LASER
