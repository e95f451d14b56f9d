"""Issue 11, the simulator's side: sensor dropout / freeze / bias, DVL bottom-lock loss, current
and disturbance steps and a stuck thruster, applied by the SITL (sitl/sensor_faults.py,
sitl/world_faults.py, ThrusterArray.stick).

The sensor faults leave the physics and every noise stream alone, so a faulty world and a clean
one of the same seed give the same samples outside the fault and comparable ones inside it.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import math

import numpy as np
import pytest

from autopilot.hydrostatics import depth_from_pressure
from autopilot.messages import DepthSample, DvlVelocity, ImuSample, PositionFix, PressureSample
from autopilot.model import load_frame
from autopilot.protocol.mavlink_dialect import mavlink
from autopilot.protocol.sitl_link import SensorDecoder, SensorEncoder, encode_bundle
from config.loader import ConfigError
from sitl.link import LockstepServer
from sitl.main import Lockstep, World, make_port
from sitl.scenario import Fault, ThrusterFault, load_scenario
from sitl_helpers import ROOT, Procs

HELIX = load_scenario("helix")
# every sensor on, GPS at any depth: each fault kind has something to act on
OVERRIDES = {"usbl": {"enabled": True, "rate_hz": 5.0, "sigma_m": 0.05},
             "gps": {"at_depth": True}}
AT_S, FOR_S, RUN_S = 0.5, 0.5, 1.5
# the channels each sensor fault acts on (compass: the magnetometer inside the IMU samples)
CHANNELS = {"imu": ("imu",), "compass": ("compass",), "depth": ("pressure", "depth"),
            "dvl": ("bottom", "water"), "usbl": ("usbl",), "gps": ("gps",)}


def make_world(*faults, thruster_faults=()) -> World:
    scenario = dataclasses.replace(HELIX, faults=tuple(sorted(faults, key=lambda f: f.at_s)),
                                   thruster_faults=tuple(thruster_faults),
                                   sensor_overrides=OVERRIDES)
    return World(scenario, scenario.control_rate_hz)


def fly(world: World, seconds: float = RUN_S, commands=None) -> list:
    """All samples from t = 0 to ``seconds`` under constant ``commands`` (default neutral)."""
    commands = commands or [0.0] * world.thrusters.count
    out = world.sample()
    while world.time_s < seconds - 1e-9:
        out += world.advance(commands)
    return out


def channel(s) -> str:
    if isinstance(s, PressureSample):
        return "pressure"
    if isinstance(s, DepthSample):
        return "depth"
    if isinstance(s, DvlVelocity):
        return "bottom" if s.bottom_track else "water"
    if isinstance(s, PositionFix):
        return s.source
    raise TypeError(s)


def channels(samples: list) -> dict[str, list[tuple]]:
    """(time, values) per channel: the IMU sample split into its IMU part and its compass."""
    out: dict[str, list[tuple]] = {name: [] for names in CHANNELS.values() for name in names}
    for s in samples:
        if isinstance(s, ImuSample):
            out["imu"].append((s.time_s, (s.gyro_radps, s.accel_mps2, s.fresh)))
            if s.mag_gauss is not None:
                out["compass"].append((s.time_s, s.mag_gauss))
            continue
        values = {"pressure": lambda: (s.abs_pressure_pa, s.temperature_c),
                  "depth": lambda: s.depth_m, "bottom": lambda: s.velocity_mps,
                  "water": lambda: s.velocity_mps,
                  "usbl": lambda: (s.north_m, s.east_m), "gps": lambda: (s.north_m, s.east_m)}
        out[channel(s)].append((s.time_s, values[channel(s)]()))
    return out


def inside(t: float) -> bool:
    return AT_S - 1e-9 <= t < AT_S + FOR_S - 1e-9


@pytest.fixture(scope="module")
def clean() -> dict[str, list[tuple]]:
    return channels(fly(make_world()))


def faulty(*faults) -> dict[str, list[tuple]]:
    return channels(fly(make_world(*faults)))


def assert_rest_untouched(clean, got, touched) -> None:
    """Every channel the fault does not act on, and all of them outside its window, as clean."""
    for name in clean:
        want = clean[name] if name not in touched else [x for x in clean[name]
                                                        if not inside(x[0])]
        have = got[name] if name not in touched else [x for x in got[name] if not inside(x[0])]
        assert have == want, name


def test_the_clean_world_has_every_channel(clean):
    for name, samples in clean.items():
        assert len([x for x in samples if inside(x[0])]) >= 2, name


@pytest.mark.parametrize("sensor", ["compass", "depth", "dvl", "usbl", "gps"])
def test_dropout_stops_the_sensor_while_active_only(clean, sensor):
    got = faulty(Fault("sensor_dropout", AT_S, FOR_S, sensor=sensor))
    for name in CHANNELS[sensor]:
        assert not [x for x in got[name] if inside(x[0])], name
        assert [x for x in got[name] if x[0] >= AT_S + FOR_S], f"{name} not back"
    assert_rest_untouched(clean, got, CHANNELS[sensor])


def test_imu_dropout_keeps_the_tick_with_a_stale_sample(clean):
    got = faulty(Fault("sensor_dropout", AT_S, FOR_S, sensor="imu"))
    assert [t for t, _ in got["imu"]] == [t for t, _ in clean["imu"]]      # every tick there
    during = [v for t, v in got["imu"] if inside(t)]
    assert during and all(v == ((0.0,) * 3, (0.0,) * 3, False) for v in during)
    assert got["compass"] == clean["compass"]                 # the magnetometer goes on
    assert_rest_untouched(clean, got, ("imu",))


def _decoded_imu(world: World, samples: list) -> ImuSample:
    """The tick's bundle through the wire: the ImuSample the autopilot decodes."""
    mav = mavlink.MAVLink(None, 1, 200)
    enc = SensorEncoder(mav, HELIX.home_lat_deg, HELIX.home_lon_deg)
    bundle, _ = encode_bundle(enc, samples, world.plant.x[2])
    dec = SensorDecoder(HELIX.home_lat_deg, HELIX.home_lon_deg)
    imus = [s for m in mav.parse_buffer(bundle) for s in dec.decode(m)
            if isinstance(s, ImuSample)]
    assert len(imus) == 1 and dec.rejected == 0
    return imus[0]


def test_imu_dropout_goes_on_the_wire_as_not_fresh_with_its_tick_time():
    world = make_world(Fault("sensor_dropout", AT_S, FOR_S, sensor="imu"))
    fly(world, AT_S - 2 * world.dt * world.steps_per_tick)
    before = world.advance([0.0] * world.thrusters.count)      # samples of the tick before at_s
    imu = _decoded_imu(world, before)
    assert imu.fresh and imu.accel_mps2[2] < -9.0              # a real reading: gravity in it
    during = world.advance([0.0] * world.thrusters.count)      # the tick at at_s
    imu = _decoded_imu(world, during)
    assert not imu.fresh and imu.gyro_radps == imu.accel_mps2 == (0.0, 0.0, 0.0)
    assert imu.time_s == pytest.approx(AT_S, abs=1e-6)         # the tick marker intact


@pytest.mark.parametrize("sensor", ["imu", "compass", "depth", "dvl", "usbl", "gps"])
def test_freeze_repeats_the_last_values_with_new_times(clean, sensor):
    got = faulty(Fault("sensor_freeze", AT_S, FOR_S, sensor=sensor))
    for name in CHANNELS[sensor]:
        last = [v for t, v in clean[name] if t < AT_S - 1e-9][-1]
        during = [(t, v) for t, v in got[name] if inside(t)]
        assert [t for t, _ in during] == [t for t, _ in clean[name] if inside(t)], name
        assert all(v == last for _, v in during), name
        assert len({v for t, v in clean[name] if inside(t)}) > 1, name   # unfrozen it varies
    assert_rest_untouched(clean, got, CHANNELS[sensor])


def _heading_deg(mag) -> float:
    return math.degrees(math.atan2(-mag[1], mag[0]))


def _bias_offsets(sensor: str, clean, got) -> list:
    """What the bias added, per sample inside the window, in the bias's own units."""
    pairs = [(c, g) for (t, c), (_, g) in zip(clean[CHANNELS[sensor][0]],
                                              got[CHANNELS[sensor][0]]) if inside(t)]
    offset = {"imu": lambda c, g: math.degrees(g[0][2] - c[0][2]),
              "compass": lambda c, g: (_heading_deg(g) - _heading_deg(c) + 180.0) % 360 - 180,
              "depth": lambda c, g: g[0] - c[0],
              "dvl": lambda c, g: g[0] - c[0],
              "usbl": lambda c, g: g[0] - c[0], "gps": lambda c, g: g[0] - c[0]}[sensor]
    return [offset(c, g) for c, g in pairs]


@pytest.mark.parametrize("sensor,value", [("imu", 2.0), ("compass", 15.0), ("depth", 0.4),
                                          ("dvl", 0.1), ("usbl", 1.5), ("gps", -2.0)])
def test_bias_adds_its_value_while_active_only(clean, sensor, value):
    got = faulty(Fault("sensor_bias", AT_S, FOR_S, sensor=sensor, value=value))
    offsets = _bias_offsets(sensor, clean, got)
    scale = 1025.0 * 9.81 if sensor == "depth" else 1.0       # the pressure's Pa per m
    assert offsets and all(o == pytest.approx(value * scale, rel=1e-9) for o in offsets)
    assert_rest_untouched(clean, got, CHANNELS[sensor])


def test_depth_bias_moves_pressure_and_depth_alike(clean):
    got = faulty(Fault("sensor_bias", AT_S, FOR_S, sensor="depth", value=0.4))
    depths = [(c, g) for (t, c), (_, g) in zip(clean["depth"], got["depth"]) if inside(t)]
    assert depths and all(g - c == pytest.approx(0.4, abs=1e-9) for c, g in depths)
    for (t, p), (_, d) in zip(got["pressure"], got["depth"]):   # the wire's depth is the same
        assert depth_from_pressure(p[0]) == pytest.approx(d, abs=1e-6)


def test_dvl_and_fix_biases_touch_only_their_axis(clean):
    got = faulty(Fault("sensor_bias", AT_S, FOR_S, sensor="dvl", value=0.1),
                 Fault("sensor_bias", AT_S, FOR_S, sensor="usbl", value=1.5))
    for name in ("bottom", "water"):
        for (t, c), (_, g) in zip(clean[name], got[name]):
            assert g[1:] == c[1:] and g[0] - c[0] == pytest.approx(0.1 if inside(t) else 0.0)
    assert all(g[1] == c[1] for (_, c), (_, g) in zip(clean["usbl"], got["usbl"]))


def test_bottom_lock_loss_stops_the_bottom_track_only(clean):
    got = faulty(Fault("dvl_bottom_lock_loss", AT_S, FOR_S))
    assert not [x for x in got["bottom"] if inside(x[0])]
    assert [x for x in got["bottom"] if x[0] >= AT_S + FOR_S]
    assert got["water"] == clean["water"]
    assert_rest_untouched(clean, got, ("bottom",))


def _trace(world: World, seconds: float = RUN_S) -> list[tuple]:
    """(t, current NED, tau_d, eta) after each tick."""
    zeros = [0.0] * world.thrusters.count
    out = []
    while world.time_s < seconds - 1e-9:
        world.advance(zeros)
        t = world.time_s
        out.append((t, world.current.velocity_ned, world.tau_d(t), world.plant.x[0:4]))
    return out


def test_current_step_holds_while_active_then_the_schedule_resumes():
    step = Fault("current_step", AT_S, FOR_S, speed_mps=0.3, direction_deg=90.0)
    world = make_world(step)
    got, want = _trace(world), _trace(make_world())
    for (t, vc, _, eta), (_, vc0, _, eta0) in zip(got, want):
        if t < AT_S - 1e-9:
            assert (vc, eta) == (vc0, eta0)
        elif inside(t):
            assert vc[0] == pytest.approx(0.0, abs=1e-3) and vc[1] == pytest.approx(0.3, abs=1e-2)
        else:
            assert vc == vc0            # the schedule (and its Gauss-Markov part) again
    assert got[-1][3] != want[-1][3]    # and the vehicle was carried off meanwhile


def test_disturbance_step_adds_its_tau_while_active_only():
    tau = (50.0, -20.0, 10.0, 5.0)
    got = _trace(make_world(Fault("disturbance_step", AT_S, FOR_S, tau=tau)))
    want = _trace(make_world())
    for (t, _, td, eta), (_, _, td0, eta0) in zip(got, want):
        extra = tau if inside(t) else (0.0,) * 4
        assert td == pytest.approx(tuple(a + b for a, b in zip(td0, extra)), abs=1e-12)
        if t < AT_S - 1e-9:
            assert eta == eta0
    assert got[-1][3] != want[-1][3]


@pytest.mark.parametrize("thrusters, serial_link",
                         [("hil", "local"), ("can", "local"), ("serial", "local"),
                          ("serial", "pty")])
def test_a_stuck_thruster_drives_its_command_on_every_path(thrusters, serial_link):
    world = make_world(thruster_faults=[ThrusterFault(2, 0.2, "stuck", 0.6)])
    args = argparse.Namespace(thrusters=thrusters, can_config="can", can_port=0,
                              serial_link=serial_link)
    port = make_port(args, world)
    server = LockstepServer(port=0)
    try:
        loop = Lockstep(world, server, None, 1.0, RUN_S, port)
        zeros = [0.0] * world.thrusters.count
        for _ in range(80):                                   # 0.4 s of ticks
            loop._apply_faults(world.time_s)
            world.advance(zeros)
    finally:
        server.close()
        port.close()
    assert world.thrusters.commands[2] == 0.6
    assert world.thrusters.thrust_n[2] > 1.0
    assert all(f == 0.0 for i, f in enumerate(world.thrusters.thrust_n) if i != 2)


def test_faults_of_the_launcher_pass_through_the_sitl():
    world = make_world(Fault("gcs_silent", 0.1, 0.2), Fault("pilot_silent", 0.1))
    server = LockstepServer(port=0)
    try:
        loop = Lockstep(world, server, None, 1.0, RUN_S)
        loop._apply_faults(0.2)                               # no raise, nothing to do
    finally:
        server.close()
    assert loop.scenario_faults == []


def _scenario_file(tmp_path, faults: str, name: str = "s.yaml"):
    base = (ROOT / "config" / "scenarios" / "helix.yaml").read_text()
    path = tmp_path / name
    path.write_text(base + "\n" + faults)
    return path


def test_the_loader_refuses_a_sensor_fault_without_sensor(tmp_path):
    path = _scenario_file(tmp_path, "faults:\n  - {kind: sensor_freeze, at_s: 1.0}\n")
    with pytest.raises(ConfigError, match="sensor"):
        load_scenario(str(path))


def test_the_loader_refuses_an_unknown_fault_key(tmp_path):
    path = _scenario_file(tmp_path, "faults:\n  - {kind: leak, at_s: 1.0, sensr: imu}\n")
    with pytest.raises(ConfigError, match="sensr"):
        load_scenario(str(path))


FULL_RUN_FAULTS = """\
thruster_faults:
  - {thruster: 0, at_s: 1.5, kind: stuck, command: 0.3}
faults:
  - {kind: sensor_dropout, sensor: imu, at_s: 1.0, for_s: 0.2}
  - {kind: dvl_bottom_lock_loss, at_s: 1.0, for_s: 1.0}
  - {kind: sensor_bias, sensor: depth, at_s: 1.2, value: 0.2}
  - {kind: current_step, at_s: 2.0, for_s: 0.5, speed_mps: 0.5, direction_deg: 90.0}
  - {kind: disturbance_step, at_s: 2.0, for_s: 0.5, tau: [20.0, 0.0, 0.0, 0.0]}
"""


def test_a_full_run_applies_the_faults_without_a_crash(tmp_path):
    path = _scenario_file(tmp_path, FULL_RUN_FAULTS, "faulty_helix.yaml")
    log_dir = tmp_path / "logs"
    procs = Procs(tmp_path)
    procs.mark(str(log_dir))
    try:
        proc = procs.start("sitl.launcher", "--scenario", path, "--duration", "3", "--json",
                           "--log", log_dir, name="launcher")
        code = proc.wait(120)
    finally:
        procs.cleanup()
    err = proc.stderr()
    assert code == 0, err[-3000:]
    result = json.loads(proc.stdout())
    assert result["sitl_exit"] == 0 and result["autopilot_exit"] == 0
    assert "Traceback" not in err
    for line in ("t = 1.000 s: imu drops out for 0.2 s", "DVL loses bottom lock for 1 s",
                 "depth biased by 0.2 to the end", "stuck at 0.3",
                 "current 0.5 m/s towards 90 deg for 0.5 s"):
        assert line in err, line
    with np.load(log_dir / "sitl.npz") as f:
        data, cols = f["data"], [str(c) for c in f["columns"]]
    t, f0 = data[:, cols.index("t")], data[:, cols.index("f0")]
    steady_n = load_frame(HELIX.frame).thrusters[0].curve.thrust_n(0.3)
    assert np.abs(f0[t > 2.8] - steady_n).max() < 0.01 * steady_n    # settled on its command
