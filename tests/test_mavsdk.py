"""MAVSDK 3 (mavsdk-python and its mavsdk_server) against a real rov-sitl at a modest speedup:
connect, parameters, a mission through the `mission` plugin (with a speed) and through
`mission_raw` (home at item 0, as ArduPilot), download and compare, arm, MISSION_START as a raw
COMMAND_LONG (MAVSDK 3's start_mission cannot translate flight modes for MAV_TYPE_SUBMARINE),
follow the mission to its end, read the telemetry, disarm.

Skipped without the `interop` extra (``pip install -e '.[interop]'``). Every MAVSDK await has a
timeout and the mavsdk_server runs in a process group of its own, killed in a ``finally``: the
test cannot hang.
"""
from __future__ import annotations

import asyncio
import gc
import json
import math
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

mavsdk = pytest.importorskip("mavsdk")
from mavsdk import System  # noqa: E402
from mavsdk.mavlink_direct import MavlinkMessage  # noqa: E402
from mavsdk.mission import MissionItem as PlanItem, MissionPlan  # noqa: E402
from mavsdk.mission_raw import MissionItem as RawItem  # noqa: E402

HOME = (36.07, 120.38)                 # config/scenarios/default.yaml
M_PER_DEG_LAT = 111_000.0
SPEEDUP = 2
STEP_S = 15.0                          # any single MAVSDK call
SPEED_MPS = 0.6
# north, east (m), 2 m deep. MAVSDK's mission plugin adds no home item: its item 0 is the
# first waypoint, which an ArduPilot vehicle takes as home; so the plan starts at home.
LEGS = [(3.0, 0.0), (3.0, 3.0), (0.0, 3.0), (0.0, 0.0)]
DEPTH_M = 2.0
MISSION_START, MAV_RESULT_ACCEPTED, MISSION_STATE_COMPLETE = 300, 0, 5


def _free_port(kind=socket.SOCK_DGRAM) -> int:
    s = socket.socket(socket.AF_INET, kind)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def _latlon(north: float, east: float) -> tuple[float, float]:
    return (HOME[0] + north / M_PER_DEG_LAT,
            HOME[1] + east / (M_PER_DEG_LAT * math.cos(math.radians(HOME[0]))))


def _killpg(proc: subprocess.Popen, sig=signal.SIGKILL) -> None:
    try:
        os.killpg(proc.pid, sig)
    except ProcessLookupError:
        pass


def _stop(proc: subprocess.Popen) -> None:
    _killpg(proc, signal.SIGINT)
    try:
        proc.wait(20)
    except subprocess.TimeoutExpired:
        _killpg(proc)
        proc.wait()


def _server_binary() -> str:
    return str(Path(mavsdk.__file__).parent / "bin" / "mavsdk_server")


@pytest.fixture
def rig(tmp_path):
    """rov-sitl sending to a free UDP port, a mavsdk_server (sysid 255, as QGroundControl)
    listening on it; both in their own process groups, killed whatever happens."""
    udp, grpc = _free_port(), _free_port(socket.SOCK_STREAM)
    server = subprocess.Popen([_server_binary(), "-p", str(grpc), "--sysid", "255",
                               "--compid", "190", f"udpin://127.0.0.1:{udp}"],
                              stdout=open(tmp_path / "mavsdk_server.log", "w"),
                              stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                              start_new_session=True)
    sitl = subprocess.Popen([sys.executable, "-m", "sitl.launcher", "--scenario", "default",
                             "--speedup", str(SPEEDUP), "--duration", "900", "--log",
                             str(tmp_path), "--gcs-peer", f"127.0.0.1:{udp}"],
                            stdout=subprocess.DEVNULL, stderr=open(tmp_path / "sitl.err", "w"),
                            stdin=subprocess.DEVNULL, start_new_session=True)
    try:
        yield grpc
    finally:
        _killpg(server)
        server.wait(10)
        _stop(sitl)


async def _call(aw, what: str, timeout: float = STEP_S):
    try:
        return await asyncio.wait_for(aw, timeout)
    except asyncio.TimeoutError:
        raise AssertionError(f"MAVSDK {what}: no answer within {timeout:g} s") from None


async def _first(gen, what: str, cond=lambda v: True, timeout: float = STEP_S):
    async def run():
        async for value in gen:
            if cond(value):
                return value
    try:
        return await _call(run(), what, timeout)
    finally:
        await asyncio.wait_for(gen.aclose(), 5)


def _plan_items() -> list[PlanItem]:
    """Home (as item 0), then the four waypoints; a speed on the first."""
    out = []
    for north, east in [(0.0, 0.0), *LEGS]:
        lat, lon = _latlon(north, east)
        depth, speed = (0.0, SPEED_MPS) if not out else (DEPTH_M, float("nan"))
        out.append(PlanItem(lat, lon, -depth, speed, True, float("nan"),
                            float("nan"), PlanItem.CameraAction.NONE, float("nan"),
                            float("nan"), 0.5, float("nan"), float("nan"),
                            PlanItem.VehicleAction.NONE))
    return out


def _raw_items() -> list[RawItem]:
    """Home (seq 0, as ArduPilot), DO_CHANGE_SPEED, then the four waypoints."""
    items = [RawItem(0, 0, 16, 1, 1, 0, 0, 0, 0, int(HOME[0] * 1e7), int(HOME[1] * 1e7), 0, 0),
             RawItem(1, 2, 178, 0, 1, 1, SPEED_MPS, -1, 0, 0, 0, 0, 0)]
    for north, east in LEGS:
        lat, lon = _latlon(north, east)
        items.append(RawItem(len(items), 6, 16, 0, 1, 0, 0.5, 0, float("nan"),
                             int(round(lat * 1e7)), int(round(lon * 1e7)), -DEPTH_M, 0))
    return items


def _same(up: RawItem, down: RawItem) -> bool:
    def eq(a, b):
        return (math.isnan(a) and math.isnan(b)) if isinstance(a, float) and math.isnan(a) \
            else a == pytest.approx(b, abs=1e-4)
    return all(eq(getattr(up, f), getattr(down, f)) for f in
               ("seq", "frame", "command", "autocontinue", "param1", "param2", "param3",
                "param4", "x", "y", "z", "mission_type"))


async def _connect(grpc: int) -> System:
    drone = System(mavsdk_server_address="127.0.0.1", port=grpc)
    await _call(drone.connect(), "connect")
    await _first(drone.core.connection_state(), "connection_state",
                 lambda s: s.is_connected, 60)
    return drone


async def _params(drone: System) -> None:
    speed = await _call(drone.param.get_param_float("WPNAV_SPEED"), "get_param_float")
    assert speed > 0
    await _call(drone.param.set_param_float("WPNAV_SPEED", SPEED_MPS * 100), "set_param_float")
    got = await _call(drone.param.get_param_float("WPNAV_SPEED"), "get_param_float")
    assert got == pytest.approx(SPEED_MPS * 100)


async def _missions(drone: System, log: list) -> None:
    plan = MissionPlan(_plan_items())
    try:
        await _call(drone.mission.upload_mission(plan), "mission.upload_mission")
        log.append("mission.upload_mission: ok")
    except Exception as exc:           # reported, and the test fails at the end
        log.append(f"mission.upload_mission FAILED: {exc}")
    raw = _raw_items()
    await _call(drone.mission_raw.upload_mission(raw), "mission_raw.upload_mission")
    down = await _call(drone.mission_raw.download_mission(), "mission_raw.download_mission")
    assert len(down) == len(raw), (down, raw)
    # Item 0 is home: the vehicle answers with its own home (ArduPilot does the same).
    assert down[0].seq == 0 and down[0].command == 16
    bad = [f"up {u}\ndown {d}" for u, d in zip(raw[1:], down[1:]) if not _same(u, d)]
    assert not bad, "\n".join(bad)
    log.append(f"mission_raw download item 0 (home): {down[0]}")


async def _plugin_download(drone: System, log: list) -> None:
    """Last: MAVSDK 3's mission plugin refuses a NAV_WAYPOINT outside GLOBAL_RELATIVE_ALT_INT,
    so ArduPilot's home (item 0, a global frame) makes the download UNSUPPORTED, and a failed
    download also empties the plugin's item map (mission_progress then reports nothing)."""
    try:
        got = await _call(drone.mission.download_mission(), "mission.download_mission")
        log.append(f"mission.download_mission: {len(got.mission_items)} items")
    except mavsdk.mission.MissionError as exc:
        log.append(f"mission.download_mission FAILED (client side): {exc}")


async def _arm(drone: System) -> None:
    deadline = time.monotonic() + 60
    while True:                          # the estimator needs its first fix
        try:
            await _call(drone.action.arm(), "action.arm")
            return
        except mavsdk.action.ActionError as exc:
            assert time.monotonic() < deadline, f"arming refused: {exc}"
            await asyncio.sleep(1.0)


async def _mission_start(drone: System) -> None:
    """MAV_CMD_MISSION_START as a raw COMMAND_LONG through mavlink_direct."""
    acks = drone.mavlink_direct.message("COMMAND_ACK")
    waiting = asyncio.ensure_future(_first(
        acks, "COMMAND_ACK(MISSION_START)",
        lambda m: json.loads(m.fields_json)["command"] == MISSION_START))
    await asyncio.sleep(0.5)             # the subscription is in place
    fields = {"target_system": 1, "target_component": 1, "command": MISSION_START,
              "confirmation": 0, **{f"param{i}": 0.0 for i in range(1, 8)}}
    await _call(drone.mavlink_direct.send_message(
        MavlinkMessage("COMMAND_LONG", 255, 190, 1, 1, json.dumps(fields))), "send_message")
    ack = await waiting
    assert json.loads(ack.fields_json)["result"] == MAV_RESULT_ACCEPTED, ack.fields_json


async def _follow(drone: System, log: list) -> None:
    async def to_end():
        async for p in drone.mission.mission_progress():
            log.append(f"mission_progress {p.current}/{p.total}")
            if p.total and p.current >= p.total:
                return
    await _call(to_end(), "mission_progress to the end", 120)
    assert await _call(drone.mission.is_mission_finished(), "mission.is_mission_finished")
    log.append("mission_raw.is_mission_finished: "
               f"{await _call(drone.mission_raw.is_mission_finished(), 'raw finished')}")
    state = await _first(drone.mavlink_direct.message("MISSION_CURRENT"), "MISSION_CURRENT",
                         lambda m: json.loads(m.fields_json).get("mission_state") ==
                         MISSION_STATE_COMPLETE, 10)
    log.append(f"MISSION_CURRENT {state.fields_json}")


async def _telemetry(drone: System, log: list) -> None:
    """Every read is tried; the ones that fail are listed together."""
    t, failed = drone.telemetry, []
    checks = [
        ("position", t.position, lambda p: abs(p.latitude_deg - HOME[0]) < 1e-3
         and abs(p.longitude_deg - HOME[1]) < 1e-3),
        ("attitude_euler", t.attitude_euler, lambda e: -180.0 <= e.yaw_deg <= 360.0),
        ("attitude_quaternion", t.attitude_quaternion,
         lambda q: abs(math.sqrt(q.w ** 2 + q.x ** 2 + q.y ** 2 + q.z ** 2) - 1.0) < 1e-3),
        ("raw_gps", t.raw_gps, lambda g: abs(g.latitude_deg - HOME[0]) < 1e-3),
        ("battery", t.battery, lambda b: b.voltage_v > 0),
        ("flight_mode", t.flight_mode, lambda m: True),
    ]
    for name, stream, ok in checks:
        try:
            value = await _first(stream(), f"telemetry.{name}", timeout=10)
        except AssertionError as exc:
            failed.append(str(exc))
            continue
        log.append(f"telemetry.{name}: {value}")
        if not ok(value):
            failed.append(f"telemetry.{name}: {value}")
    assert not failed, failed


async def _scenario(grpc: int, log: list) -> None:
    drone = await _connect(grpc)
    await _params(drone)
    await _missions(drone, log)
    await _arm(drone)
    await _mission_start(drone)
    await _telemetry(drone, log)         # armed, in the mission
    await _follow(drone, log)
    await _call(drone.action.disarm(), "action.disarm")
    await _plugin_download(drone, log)
    await _first(drone.telemetry.armed(), "telemetry.armed False", lambda a: not a)


def test_mavsdk_flies_a_mission(rig):
    log: list[str] = []
    start = time.monotonic()
    try:
        asyncio.run(asyncio.wait_for(_scenario(rig, log), 170))
    finally:
        gc.collect()          # System.__del__ must not run at interpreter shutdown
        print("\n".join(log), f"\ntook {time.monotonic() - start:.1f} s")
    assert "mission.upload_mission: ok" in log, log
