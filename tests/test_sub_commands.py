"""ArduSub's command set on a vehicle core behind its surface (tests/gcs_rig.py), the answers
the full-SITL tests (tests/test_sub_commands_sitl.py) do not reach: the refusals of
DO_REPOSITION and CONDITION_YAW, NAV_LOITER_UNLIM's mode, GUIDED's entry holding where it is."""
from __future__ import annotations

import math

import pytest

from autopilot.mavlink.commands import UNSUPPORTED_FRAME
from autopilot.messages import Mode
from autopilot.protocol.mavlink_dialect import mavlink as C
from gcs_rig import Rig, estimate

LAT, LON = 36.07, 120.38


def ack(out):
    return [m.result for m in out if m.get_type() == "COMMAND_ACK"]


def armed_rig(mode=Mode.GUIDED) -> Rig:
    rig = Rig()
    rig.core.pipeline.estimate = estimate(0.0)      # the rig runs the core, not the pipeline
    rig.step(n=5)
    assert ack(rig.command(rig.gcs, C.MAV_CMD_COMPONENT_ARM_DISARM, 1)) == [C.MAV_RESULT_ACCEPTED]
    assert rig.core.vehicle.set_mode(mode, rig.t).ok
    rig.step(n=2)
    return rig


def test_loiter_unlim_is_poshold():
    rig = armed_rig(Mode.ALT_HOLD)
    assert ack(rig.command(rig.gcs, C.MAV_CMD_NAV_LOITER_UNLIM, 0, 0, 0, math.nan, math.nan,
                           math.nan, math.nan)) == [C.MAV_RESULT_ACCEPTED]
    assert rig.core.vehicle.mode == Mode.POSHOLD


def test_reposition_outside_guided_needs_the_change_mode_flag():
    rig = armed_rig(Mode.ALT_HOLD)
    out = rig.command(rig.gcs, C.MAV_CMD_DO_REPOSITION, -1, 0, 0, math.nan, LAT, LON, -1)
    assert ack(out) == [C.MAV_RESULT_DENIED] and rig.core.vehicle.mode == Mode.ALT_HOLD
    out = rig.command(rig.gcs, C.MAV_CMD_DO_REPOSITION, -1, 1, 0, math.nan, LAT, LON, -1)
    assert ack(out) == [C.MAV_RESULT_ACCEPTED] and rig.core.vehicle.mode == Mode.GUIDED
    rig.step(n=2)                                   # the entry keeps the target just set
    assert rig.core.guidance.target is not None


def test_reposition_refuses_bad_locations():
    rig = armed_rig()
    for lat, lon in ((91.0, 0.0), (0.0, 181.0), (0.0, 0.0), (math.nan, LON)):
        out = rig.command(rig.gcs, C.MAV_CMD_DO_REPOSITION, -1, 0, 0, 0, lat, lon, -1)
        assert ack(out) == [C.MAV_RESULT_DENIED], (lat, lon)
    s = rig.gcs
    out = rig.send(s, s.mav.command_int_encode(1, 1, C.MAV_FRAME_LOCAL_NED,
                                               C.MAV_CMD_DO_REPOSITION, 0, 0, -1, 0, 0, 0,
                                               int(LAT * 1e7), int(LON * 1e7), -1))
    assert ack(out) == [UNSUPPORTED_FRAME]


def test_guided_entry_holds_instead_of_an_old_target():
    rig = armed_rig()
    rig.core.guided_target(rig.t, 5.0, 0.0, 2.0, 0.0, 0xDF8)
    assert rig.core.guidance.target is not None
    rig.core.vehicle.set_mode(Mode.ALT_HOLD, rig.t)
    rig.step(n=2)
    rig.core.vehicle.set_mode(Mode.GUIDED, rig.t)
    rig.step(n=2)
    assert rig.core.guidance.target is None


def test_condition_yaw_parameters_and_mode():
    rig = armed_rig()
    for p in ((361, 10, 0, 0), (-1, 10, 0, 0), (90, 10, 0, 2), (90, -1, 0, 0), (90, 10, 2, 0)):
        assert ack(rig.command(rig.gcs, C.MAV_CMD_CONDITION_YAW, *p)) == [C.MAV_RESULT_DENIED], p
    assert ack(rig.command(rig.gcs, C.MAV_CMD_CONDITION_YAW, 90, 10, 0, 0)) == [
        C.MAV_RESULT_ACCEPTED]
    goal = rig.core.guidance.yaw_goal
    assert goal is not None and goal[2] == math.radians(90) and goal[3] == math.radians(10)
    rig.core.vehicle.set_mode(Mode.ALT_HOLD, rig.t)
    rig.step(n=2)
    out = rig.command(rig.gcs, C.MAV_CMD_CONDITION_YAW, 90, 10, 0, 0)
    assert ack(out) == [C.MAV_RESULT_FAILED]


def test_condition_yaw_slews_at_its_rate():
    rig = armed_rig()
    rig.command(rig.gcs, C.MAV_CMD_CONDITION_YAW, 30, 10, -1, 1)   # 30 deg counter-clockwise
    t0 = rig.t
    rig.step(dt=0.5, n=2)
    ref = rig.core.guidance.guidance(rig.t, (0.0, 0.0, 2.0, 0.0), rig.core.rc.pilot(rig.t))
    psi, rate = ref.reference.eta_d[3], ref.reference.deta_d[3]
    assert math.degrees(psi) == pytest.approx(-10.0 * (rig.t - t0), abs=0.2)
    assert math.degrees(rate) == pytest.approx(-10.0)
    rig.step(dt=0.5, n=8)
    ref = rig.core.guidance.guidance(rig.t, (0.0, 0.0, 2.0, 0.0), rig.core.rc.pilot(rig.t))
    assert math.degrees(ref.reference.eta_d[3]) == pytest.approx(-30.0)
    assert ref.reference.deta_d[3] == 0.0
