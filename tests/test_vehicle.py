"""The vehicle state machine: arming checks, modes, failsafes, HEARTBEAT fields."""
import math

from autopilot.messages import Estimate, VehicleState
from autopilot.core.vehicle import (FS_GCS_DISABLED, FS_GCS_DISARM, FS_GCS_HOLD, FS_GCS_SURFACE,
                               FS_GCS_WARN_ONLY, MAV_STATE_ACTIVE, MAV_STATE_CRITICAL,
                               MAV_STATE_STANDBY, Mode, Vehicle, VehicleSettings)


def est(valid=True, depth=2.0, t=0.0):
    return Estimate(t, VehicleState((1.0, 2.0, depth, 0.3), (0.2, 0.0, 0.0, 0.0),
                                    (0.1, 0.0, 0.0, 0.0)), (0.5, 0.0, 0.0), 0.1, 0.01, valid)


def armed_vehicle(mode=Mode.MANUAL, fs=FS_GCS_HOLD, valid=True, mission=False, **kw):
    v = Vehicle(VehicleSettings(fs_gcs_enable=fs, fs_gcs_timeout_s=5.0, **kw),
                has_mission=lambda: mission)
    v.update(0.0, est(valid), None)
    assert v.set_mode(mode, 0.0).ok
    assert v.arm(0.0).ok
    return v


def test_ardusub_mode_numbers():
    assert {m.name: m.value for m in Mode} == {
        "STABILIZE": 0, "ALT_HOLD": 2, "AUTO": 3, "GUIDED": 4, "SURFACE": 9, "POSHOLD": 16,
        "MANUAL": 19}


def test_arming_refused_without_estimate():
    v = Vehicle()
    ok, reason = v.arm(0.0)
    assert not ok and reason.startswith("Arm:") and "estimate" in reason
    assert v.arm(0.0).kind == "temporary"
    assert not v.armed and not v.thrust_allowed


def test_arming_needs_position_for_auto_but_not_for_manual():
    v = Vehicle(has_mission=lambda: True, mode=Mode.AUTO)
    v.update(0.0, est(valid=False), None)
    ok, reason = v.arm(0.0)
    assert not ok and reason.startswith("Arm:") and "position" in reason
    for mode in (Mode.MANUAL, Mode.STABILIZE, Mode.ALT_HOLD):
        assert v.arming_checks(mode).ok
    assert v.set_mode(Mode.MANUAL, 0.0).ok
    assert v.arm(0.0) == (True, "")
    assert v.armed and v.thrust_allowed
    assert v.arm(1.0).ok                                  # already armed is fine


def test_arming_refused_while_a_thruster_is_out():
    v = Vehicle()
    v.update(0.0, est(), None)
    v.thrusters_out = "1 (front_right) silent"
    ok, reason = v.arm(0.0)
    assert not ok and reason == "Arm: thruster 1 (front_right) silent"
    v.thrusters_out = ""
    assert v.arm(0.0).ok


def test_force_arm_skips_checks():
    v = Vehicle()
    ok, reason = v.arm(0.0, force=True)
    assert ok and "forced" in reason and v.armed


def test_auto_needs_a_mission_and_a_position():
    mission = [False]
    v = Vehicle(has_mission=lambda: mission[0])
    v.update(0.0, est(valid=True), None)
    outcome = v.set_mode(Mode.AUTO, 0.0)
    assert not outcome.ok and "mission" in outcome.reason and outcome.kind == "failed"
    assert v.mode is Mode.MANUAL
    mission[0] = True
    assert v.set_mode(Mode.AUTO, 0.0).ok and v.mode is Mode.AUTO
    v.update(1.0, est(valid=False), None)         # disarmed: no failsafe, but no re-entry
    assert v.mode is Mode.AUTO
    assert not v.set_mode(Mode.POSHOLD, 1.0).ok
    assert v.set_mode(Mode.POSHOLD, 1.0).kind == "temporary"
    assert v.set_mode(7, 1.0).kind == "invalid"   # CIRCLE is not offered


def test_disarm_means_no_thrust():
    v = armed_vehicle()
    assert v.thrust_allowed
    assert v.disarm(1.0).ok
    assert not v.armed and not v.thrust_allowed


def test_base_mode_and_system_status_as_ardusub():
    v = Vehicle()
    assert v.base_mode == 16 | 64 | 1 and v.custom_mode == 19           # STAB|MANUAL_IN|CUSTOM
    assert v.system_status == MAV_STATE_STANDBY
    v = armed_vehicle(Mode.POSHOLD)
    assert v.base_mode == 16 | 64 | 1 | 8 | 128 and v.custom_mode == 16  # + GUIDED, ARMED
    assert v.system_status == MAV_STATE_ACTIVE
    assert not v.base_mode & 4                                          # never AUTO_ENABLED


def test_gcs_failsafe_after_the_timeout_and_not_before():
    v = armed_vehicle(Mode.MANUAL, fs=FS_GCS_HOLD)
    assert v.update(1.0, est(), None) == []           # never heard a GCS: no failsafe
    assert v.update(2.0, est(), 0.0) == []
    assert v.update(6.9, est(), 4.9) == [] and v.mode is Mode.MANUAL
    events = v.update(7.0, est(), 5.0)
    assert events == ["GCS heartbeat lost: POSHOLD"] and events[0].severity == 2
    assert v.mode is Mode.POSHOLD and v.armed and v.system_status == MAV_STATE_CRITICAL
    assert v.set_mode(Mode.MANUAL, 8.0).ok            # the pilot may take over...
    assert v.update(9.0, est(), 7.0) == []            # ...the failsafe acts once per loss
    assert v.mode is Mode.MANUAL
    assert v.update(38.0, est(), 36.0) == ["GCS heartbeat lost"]      # reminder every 30 s
    assert v.update(39.0, est(), 0.1) == ["GCS heartbeat regained"]
    assert v.system_status == MAV_STATE_ACTIVE
    assert v.update(45.0, est(), 6.0) == ["GCS heartbeat lost: POSHOLD"]   # a new loss


def test_gcs_failsafe_actions():
    v = armed_vehicle(fs=FS_GCS_HOLD, valid=False)
    assert v.update(6.0, est(valid=False), 6.0) == ["GCS heartbeat lost: ALT_HOLD"]
    v = armed_vehicle(fs=FS_GCS_SURFACE)
    assert v.update(6.0, est(), 6.0) == ["GCS heartbeat lost: SURFACE"]
    assert v.mode is Mode.SURFACE
    v = armed_vehicle(fs=FS_GCS_DISARM)
    assert v.update(6.0, est(), 6.0) == ["GCS heartbeat lost: disarmed"] and not v.armed
    v = armed_vehicle(fs=FS_GCS_WARN_ONLY)
    assert v.update(6.0, est(), 6.0) == ["GCS heartbeat lost"] and v.mode is Mode.MANUAL
    assert v.system_status == MAV_STATE_CRITICAL
    v = armed_vehicle(fs=FS_GCS_DISABLED)
    assert v.update(60.0, est(), 60.0) == [] and v.system_status == MAV_STATE_ACTIVE
    v = Vehicle(VehicleSettings(fs_gcs_enable=FS_GCS_HOLD))       # disarmed: warn, no action
    assert v.update(6.0, est(), 6.0) == ["GCS heartbeat lost"] and v.mode is Mode.MANUAL


def test_position_loss_falls_back_to_alt_hold():
    v = armed_vehicle(Mode.POSHOLD)
    assert v.update(1.0, est(valid=True), None) == []
    events = v.update(2.0, est(valid=False), None)
    assert events == ["Position estimate lost: ALT_HOLD"]
    assert v.mode is Mode.ALT_HOLD and v.armed and v.system_status == MAV_STATE_CRITICAL
    assert v.update(3.0, est(valid=True), None) == ["Position estimate regained"]
    assert v.mode is Mode.ALT_HOLD and v.system_status == MAV_STATE_ACTIVE
    v = armed_vehicle(Mode.MANUAL)
    assert v.update(2.0, est(valid=False), None) == []   # MANUAL does not need a position


def test_estimator_gone_in_a_position_mode_disarms():
    v = armed_vehicle(Mode.POSHOLD)
    events = v.update(2.0, None, None)
    assert len(events) == 1 and "disarmed" in events[0] and not v.armed


def test_mission_end_holds_or_surfaces():
    v = armed_vehicle(Mode.AUTO, mission=True)
    assert v.update(1.0, est(), None, mission_ended=False) == []
    assert v.update(2.0, est(), None, mission_ended=True) == ["Mission complete: POSHOLD"]
    assert v.mode is Mode.POSHOLD
    assert v.update(3.0, est(), None, mission_ended=True) == []    # acts only in AUTO
    v = armed_vehicle(Mode.AUTO, mission=True)
    assert v.update(2.0, est(), None, True, surface_at_end=True) == ["Mission complete: SURFACE"]
    assert v.mode is Mode.SURFACE


def test_depth_limit_surfaces():
    v = armed_vehicle(Mode.MANUAL, depth_max_m=10.0)
    assert v.update(1.0, est(depth=9.9), None) == []
    events = v.update(2.0, est(depth=10.5), None)
    assert events == ["Depth limit 10.0 m exceeded: SURFACE"] and v.mode is Mode.SURFACE
    assert v.update(3.0, est(depth=10.4), None) == []
    assert v.system_status == MAV_STATE_CRITICAL
    v.update(4.0, est(depth=9.0), None)
    assert v.system_status == MAV_STATE_ACTIVE


def test_settings_from_params_and_live_settings():
    params = {"FS_GCS_ENABLE": 4, "FS_GCS_TIMEOUT": 3.0, "FENCE_ENABLE": 1, "FENCE_ALT_MIN": -50}
    s = VehicleSettings.from_params(params.__getitem__)
    assert s == VehicleSettings(fs_gcs_enable=4, fs_gcs_timeout_s=3.0, depth_max_m=50.0)
    assert VehicleSettings.from_params({}.__getitem__) == VehicleSettings()
    assert VehicleSettings.from_params({"FENCE_ALT_MIN": -100.0}.get).depth_max_m == 100.0
    assert VehicleSettings.from_params({"FENCE_ENABLE": 0, "FENCE_ALT_MIN": -9}.get).depth_max_m == 0
    assert VehicleSettings().fs_gcs_enable == FS_GCS_DISARM          # ArduSub's default
    v = Vehicle(lambda: VehicleSettings.from_params(params.get))     # read at every update
    v.update(0.0, est(), None)
    v.arm(0.0)
    assert v.update(3.1, est(), 3.1) == ["GCS heartbeat lost: SURFACE"]
    assert math.isclose(v.settings.fs_gcs_timeout_s, 3.0)


def test_sensor_loss_disarms_reports_and_stays_disarmed_when_sensing_returns():
    v = armed_vehicle(Mode.AUTO, mission=True)
    evs = v.sensors_lost(3.0)
    assert [str(e) for e in evs] == ["Sensor data lost: disarmed"] and evs[0].severity == 2
    assert not v.armed and v.failsafes == {"sensors"} and v.system_status == MAV_STATE_CRITICAL
    assert v.sensors_lost(3.5) == []                       # once per loss
    evs = v.sensors_back(4.0)
    assert [str(e) for e in evs] == ["Sensor data back: disarmed until armed"]
    assert evs[0].severity == 5
    v.update(4.1, est(), None)
    assert not v.armed and v.system_status == MAV_STATE_STANDBY and v.sensors_back(4.2) == []


def test_battery_failsafe_timer_mah_actions_latched():
    from autopilot.core.battery import BatterySettings
    from autopilot.messages import PowerSample
    low = PowerSample(10.0, 20.0, 100.0)
    v = armed_vehicle(Mode.ALT_HOLD, battery=BatterySettings(low_action=3, crt_mah=500.0,
                                                             crt_action=2))
    assert v.update(1.0, est(), None, power=low) == []            # BATT_LOW_TIMER 10 s
    assert v.update(10.9, est(), None, power=low) == []
    evs = v.update(11.0, est(), None, power=low)
    assert [str(e) for e in evs] == ["Battery 1 is low 10.00V used 100 mAh"]
    assert evs[0].severity == 2 and v.mode is Mode.SURFACE and v.armed        # 3: surface
    assert v.failsafes == {"battery"} and v.system_status == MAV_STATE_CRITICAL
    ok = PowerSample(16.0, 1.0, 100.0)
    assert v.update(12.0, est(), None, power=ok) == [] and v.failsafes == {"battery"}  # latched
    evs = v.update(13.0, est(), None, power=PowerSample(16.0, 1.0, 17600.0))   # mAh: at once
    assert [str(e) for e in evs] == ["Battery 1 is critical 16.00V used 17600 mAh"]
    assert not v.armed                                                        # 2: disarm


def test_battery_failsafe_only_while_armed_and_none_by_default():
    from autopilot.messages import PowerSample
    v = Vehicle()
    for t in range(0, 30):
        assert v.update(float(t), est(), None, power=PowerSample(9.0, 0.0, 0.0)) == []
    v = armed_vehicle(Mode.MANUAL)
    evs = [e for t in range(0, 12) for e in v.update(float(t), est(), None,
                                                      power=PowerSample(9.0, 0.0, 0.0))]
    assert [str(e) for e in evs] == ["Battery 1 is low 9.00V used 0 mAh"]
    assert v.armed and v.mode is Mode.MANUAL                     # BATT_FS_LOW_ACT 0: none


def test_leak_failsafe_as_ardusub():
    v = armed_vehicle(Mode.ALT_HOLD, fs_leak_enable=2)
    evs = v.update(1.0, est(), None, leak=True)
    assert [(str(e), e.severity) for e in evs] == [("Leak Detected", 2)]
    assert v.mode is Mode.SURFACE and v.failsafes == {"leak"}           # 2: surface
    assert v.update(5.0, est(), None, leak=True) == []                  # every 20 s
    assert [str(e) for e in v.update(21.0, est(), None, leak=True)] == ["Leak Detected"]
    assert v.update(22.0, est(), None, leak=False) == [] and v.failsafes == frozenset()
    w = armed_vehicle(Mode.ALT_HOLD)                                    # default 1: warn only
    assert [str(e) for e in w.update(1.0, est(), None, leak=True)] == ["Leak Detected"]
    assert w.mode is Mode.ALT_HOLD and w.system_status == MAV_STATE_CRITICAL


def test_enclosure_failsafes_after_2_s_warn_only():
    from autopilot.messages import EnclosureSample
    v = armed_vehicle(Mode.MANUAL, fs_temp_enable=1, fs_press_enable=1)
    hot = EnclosureSample(101325.0, 70.0)
    assert v.update(1.0, est(), None, enclosure=hot) == [] and not v.failsafes
    evs = v.update(3.0, est(), None, enclosure=hot)
    assert [(str(e), e.severity) for e in evs] == [("Internal temperature critical!", 4)]
    assert v.failsafes == {"temperature"} and v.armed
    assert v.update(4.0, est(), None, enclosure=hot) == []            # every 30 s
    assert v.update(5.0, est(), None, enclosure=EnclosureSample(101325.0, 30.0)) == []
    assert not v.failsafes                                             # cleared at once
    w = armed_vehicle(Mode.MANUAL)                                     # ArduSub: disabled
    assert w.update(9.0, est(), None, enclosure=EnclosureSample(2e5, 99.0)) == []
    assert w.update(19.0, est(), None, enclosure=EnclosureSample(2e5, 99.0)) == []
    assert not w.failsafes


def test_pilot_input_failsafe_as_ardusub():
    v = armed_vehicle(Mode.MANUAL)                                       # default 2: disarm
    assert v.settings.fs_pilot_input == 2                               # ArduSub's default
    assert v.update(1.0, est(), None, pilot_age_s=None) == []          # no pilot ever
    assert v.update(2.0, est(), None, pilot_age_s=2.9) == []
    evs = v.update(3.0, est(), None, pilot_age_s=3.0)
    assert [(str(e), e.severity) for e in evs] == [("Lost manual control", 2)]
    assert not v.armed and v.failsafes == {"pilot"}                      # 2: disarm
    assert v.update(3.5, est(), None, pilot_age_s=3.5) == []            # once
    assert v.update(4.0, est(), None, pilot_age_s=0.0) == [] and not v.failsafes
    w = armed_vehicle(Mode.MANUAL, fs_pilot_input=1)                     # 1: warn only
    assert [str(e) for e in w.update(1.0, est(), None, pilot_age_s=5.0)] == [
        "Lost manual control"]
    assert w.armed and w.system_status == MAV_STATE_CRITICAL
