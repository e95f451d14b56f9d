"""A vehicle core behind its MAVLink surface, flown without sockets: ground stations are pymavlink
packers whose bytes the vehicle parses (as the link does), so every message is a real MAVLink 2
frame. Used by the SYSID_ENFORCE, command and fuzz tests."""
from __future__ import annotations

import math

from autopilot.core.vehicle_core import VehicleCore
from autopilot.messages import Estimate, Mode, VehicleState
from autopilot.mavlink.surface import GcsSurface
from autopilot.protocol.mavlink_dialect import mavlink
from autopilot.runtime import Pipeline
from autopilot.settings import settings_from_scenario

MY_GCS = (255, 190)
ADDR = ("127.0.0.1", 14550)


def estimate(t: float, eta=(0.0, 0.0, 2.0, 0.0)) -> Estimate:
    return Estimate(t, VehicleState(eta, (0.0,) * 4, (0.0,) * 4), (0.0, 0.0, 0.0), 0.05, 0.01,
                    True)


class Station:
    """One ground station: its packer, and the vehicle's answers it parsed."""

    def __init__(self, sysid: int, compid: int = 190, addr=ADDR):
        self.mav = mavlink.MAVLink(None, sysid, compid)
        self.parser = mavlink.MAVLink(None, 1, 1)
        self.addr = addr
        self.inbox: list = []


class Rig:
    def __init__(self, scenario: str = "default", enforce: int = 0, state_dir=None):
        settings = settings_from_scenario(scenario)
        self.core = VehicleCore(Pipeline(settings), settings, state_dir)
        self.vehicle_mav = mavlink.MAVLink(None, 1, 1)
        self.vehicle_mav.robust_parsing = True
        self.surface = GcsSurface(self.vehicle_mav, self.core)
        self.core.params.set("SYSID_ENFORCE", enforce)
        self.t = 0.0
        self.gcs = Station(*MY_GCS)

    # ------------------------------------------------------------------ wire
    def send(self, station: Station, msg) -> list:
        return self.send_bytes(station, msg.pack(station.mav))

    def send_bytes(self, station: Station, data: bytes) -> list:
        replies = []
        for m in self.vehicle_mav.parse_buffer(data) or []:
            if m.get_type() == "BAD_DATA":
                continue
            m.source_addr = station.addr
            replies += self.surface.handle(m, self.t, self.t)
        return self._deliver(station, replies)

    def _deliver(self, station: Station, replies: list) -> list:
        got = []
        for r in replies:
            got += station.parser.parse_buffer(r.pack(self.vehicle_mav)) or []
        station.inbox += got
        return got

    def step(self, dt: float = 0.005, n: int = 1) -> list:
        events = []
        for _ in range(n):
            self.t += dt
            out = self.core.step(self.t, estimate(self.t), None,
                                 self.surface.ground_input(self.t))
            events += out.events
            self.surface.poll(self.t)
        return events

    # ------------------------------------------------------------------ as the real GCS
    def command(self, station: Station, command: int, *params):
        p = list(params) + [0.0] * (7 - len(params))
        return self.send(station, station.mav.command_long_encode(1, 1, command, 0, *p))

    def upload(self, station: Station, items: list) -> list:
        """items: MISSION_ITEM_INT fields after the targets (seq first)."""
        out = self.send(station, station.mav.mission_count_encode(1, 1, len(items), 0))
        for fields in items:
            out = self.send(station, station.mav.mission_item_int_encode(1, 1, *fields))
        return out

    def fly_auto(self, items: list) -> None:
        self.step(n=5)
        ack = self.upload(self.gcs, items)
        assert ack and ack[-1].get_type() == "MISSION_ACK" and ack[-1].type == 0
        self.command(self.gcs, mavlink.MAV_CMD_DO_SET_MODE,
                     mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, Mode.AUTO)
        self.command(self.gcs, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        self.step(n=5)
        assert self.core.vehicle.mode == Mode.AUTO and self.core.vehicle.armed

    # ------------------------------------------------------------------ what must not change
    def state(self) -> tuple:
        store = self.core.params
        values = tuple(store.value_at(i) for i in range(len(store)))
        items = tuple(self.core.missions.items)
        v = self.core.vehicle
        return (v.mode, v.armed, values, items, self.core.missions.current,
                self.core.speed_override, self.core.home_lat_lon)


def mission_items(home, n: int = 5) -> list:
    """Home, then n - 1 waypoints 5 m deep, 10 m apart."""
    lat0, lon0 = int(round(home.lat0 * 1e7)), int(round(home.lon0 * 1e7))
    items = [[0, 0, 16, 0, 1, 0.0, 0.0, 0.0, 0.0, lat0, lon0, 0.0, 0]]
    for seq in range(1, n):
        lat, lon, _ = home.to_geodetic(10.0 * seq, 5.0 * (seq % 2))
        items.append([seq, 6, 16, 0, 1, 0.0, 0.5, 0.0, math.nan, int(round(lat * 1e7)),
                      int(round(lon * 1e7)), -5.0, 0])
    return items
