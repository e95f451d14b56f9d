"""Mode guidance and mission plans: what each ArduSub mode asks of the controller."""
import math
from dataclasses import dataclass

import pytest

from autopilot.geodesy import HomeFrame
from autopilot.guidance.mission import MissionPlan, PlanSettings
from autopilot.guidance.modes import (ALT_HOLD, AUTO, GUIDED, MANUAL, POSHOLD, STABILIZE,
                                      SURFACE, GuidanceSettings, ModeGuidance, PilotInput)
from autopilot.guidance.trajectory import Helix

HOME = HomeFrame(36.07, 120.38)
NAN = float("nan")


@dataclass
class Item:
    seq: int
    command: int
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = NAN
    x: int = 0
    y: int = 0
    z: float = 0.0


def _wp(seq, north, east, depth, command=16, **kw):
    lat, lon, _ = HOME.to_geodetic(north, east)
    return Item(seq, command, x=int(round(lat * 1e7)), y=int(round(lon * 1e7)), z=-depth, **kw)


def test_pilot_input_scaling_follows_ardusub():
    p = PilotInput.from_manual_control(1000, -500, 500, 0, 1.0)
    assert (p.x, p.y, p.z, p.r) == (1.0, -0.5, 0.0, 0.0)       # z 500 is neutral
    assert PilotInput.from_manual_control(0, 0, 1000, 0, 1.0).z == -1.0   # stick up: ascend
    assert PilotInput.from_manual_control(32767, 0, -32768, 0, 1.0).x == 1.0   # clamped


def test_manual_gives_the_sticks_every_axis_and_times_out():
    g = ModeGuidance(GuidanceSettings())
    g.enter(MANUAL, 0.0, (0, 0, 1, 0))
    out = g.guidance(0.5, (0, 0, 1, 0), PilotInput(0.5, 0, 0, 0, time_s=0.4))
    assert out.reference is None and all(out.pilot_axes)
    assert out.pilot_tau[0] == pytest.approx(0.5 * GuidanceSettings().tau_max[0])
    stale = g.guidance(5.0, (0, 0, 1, 0), PilotInput(0.5, 0, 0, 0, time_s=0.4))
    assert stale.pilot_tau == (0.0, 0.0, 0.0, 0.0)              # lost sticks count as centred


def test_alt_hold_keeps_depth_and_heading_and_the_stick_moves_them():
    g = ModeGuidance(GuidanceSettings(pilot_speed_mps=0.5))
    g.enter(ALT_HOLD, 0.0, (1.0, 2.0, 3.0, 0.4))
    held = g.guidance(1.0, (1.5, 2.5, 3.2, 0.5), PilotInput())
    assert held.reference.eta_d == pytest.approx((1.5, 2.5, 3.0, 0.4))
    assert held.pilot_axes == (True, True, False, False)
    down = g.guidance(3.0, (1.5, 2.5, 3.2, 0.5), PilotInput(0, 0, 1.0, 0, time_s=3.0))
    assert down.reference.eta_d[2] == pytest.approx(3.0 + 0.5 * 2.0)


def test_stabilize_holds_heading_only():
    g = ModeGuidance(GuidanceSettings())
    g.enter(STABILIZE, 0.0, (0, 0, 2.0, 1.0))
    out = g.guidance(0.1, (0.3, 0.1, 2.5, 0.9), PilotInput())
    assert out.pilot_axes == (True, True, True, False)
    assert out.reference.eta_d[3] == pytest.approx(1.0)


def test_poshold_holds_the_entry_pose():
    g = ModeGuidance(GuidanceSettings())
    g.enter(POSHOLD, 0.0, (1.0, -1.0, 4.0, 0.2))
    out = g.guidance(10.0, (1.3, -0.8, 4.1, 0.25), PilotInput())
    assert out.reference.eta_d == pytest.approx((1.0, -1.0, 4.0, 0.2))
    assert out.reference.deta_d == (0.0, 0.0, 0.0, 0.0)


def test_surface_climbs_at_the_climb_rate_then_stays():
    g = ModeGuidance(GuidanceSettings(climb_mps=0.5))
    g.enter(SURFACE, 10.0, (2.0, 3.0, 4.0, 0.0))
    assert g.guidance(12.0, (2, 3, 4, 0), PilotInput()).reference.eta_d[2] == pytest.approx(3.0)
    top = g.guidance(30.0, (2, 3, 0.1, 0), PilotInput()).reference
    assert top.eta_d[2] == 0.0 and top.eta_d[:2] == (2.0, 3.0)


def test_guided_flies_a_dubins_leg_to_the_target():
    g = ModeGuidance(GuidanceSettings(speed_mps=0.5))
    g.enter(GUIDED, 0.0, (0, 0, 2.0, 0.0))
    assert g.guidance(1.0, (0, 0, 2, 0), PilotInput()).reference.eta_d == (0, 0, 2.0, 0.0)
    g.fly_to(1.0, (0, 0, 2.0, 0.0), (5.0, 0.0, 2.0, NAN))
    end = g.guidance(1000.0, (0, 0, 2, 0), PilotInput()).reference
    assert end.eta_d[:3] == pytest.approx((5.0, 0.0, 2.0), abs=1e-6)


def test_auto_flies_the_scenario_trajectory_without_a_mission():
    helix = Helix()
    g = ModeGuidance(GuidanceSettings(), helix)
    g.enter(AUTO, 0.0, (0, 0, 0, 0))
    assert g.guidance(7.0, (0, 0, 0, 0), PilotInput()).reference.eta_d == helix(7.0).eta_d


def test_mission_plan_sequence_holds_and_surface():
    items = [Item(0, 16), _wp(1, 4, 0, 2), _wp(2, 4, 4, 2),
             _wp(3, 4, 4, 2, command=19, param1=5.0),                      # loiter 5 s
             Item(4, 178, param2=0.25),                                     # slower after
             _wp(5, 0, 4, 2), Item(6, 21)]                                  # then surface
    plan = MissionPlan(items, HOME, (0, 0, 0, 0), PlanSettings(speed_mps=0.5))
    ends = dict((seq, t) for t, seq in plan.item_ends)
    assert ends[1] < ends[2] < ends[3] <= ends[4] < ends[5] < ends[6] == plan.duration_s
    assert ends[3] - ends[2] == pytest.approx(5.0, abs=1e-6)               # the loiter hold
    # (lat/lon in degE7 carry about 1 cm)
    assert plan(ends[2] + 2.5).eta_d[:3] == pytest.approx((4.0, 4.0, 2.0), abs=0.012)
    assert plan.ends_at_surface and plan(plan.duration_s).eta_d[2] == pytest.approx(0.0, abs=1e-9)
    assert plan.item_at(0.0) == 1 and plan.item_at(ends[2] + 1.0) == 3
    assert plan.reached(0.0, ends[2]) == [1, 2]
    slow = MissionPlan(items, HOME, (0, 0, 0, 0), PlanSettings(speed_mps=0.5))
    assert slow.duration_s == plan.duration_s                             # deterministic
    fast = [it if it.command != 178 else Item(4, 178, param2=1.0) for it in items]
    assert MissionPlan(fast, HOME, (0, 0, 0, 0), PlanSettings(0.5)).duration_s < plan.duration_s
    assert math.isfinite(plan.duration_s)
