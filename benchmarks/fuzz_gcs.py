"""Fuzzing the ground-station surface: random and mutated MAVLink 2 messages from random system
ids (never SYSID_MYGCS) against a vehicle flying AUTO with SYSID_ENFORCE=1.

``Fuzzer`` makes the packets: every message type of the common dialect with random fields
(NaN, +-inf, extremes, random text), mutated copies of the messages that change a vehicle
(COMMAND_LONG / COMMAND_INT of every handled command, SET_MODE, PARAM_SET of real names,
mission writes, MANUAL_CONTROL, SET_POSITION_TARGET_*), mostly addressed to system 1, and a few
frames with flipped bytes. tests/test_fuzz_gcs.py feeds 5,000 of them to the surface of a real
core; this script's long form sends 100,000 over UDP to a real autopilot process flying the
SITL helix:

    python -m benchmarks.fuzz_gcs --json [--count 100000] [--rate 2500] [--scenario helix]

and reports the rate achieved, whether mode, arming, parameters and mission stayed as they were,
and the run's figures (RMSE, real-time factor, the autopilot's iteration cost) from
``rov-sitl --json`` at real time.
"""
from __future__ import annotations

import argparse
import json
import math
import random
import struct

from autopilot.protocol.mavlink_dialect import mavlink

INT_RANGES = {"int8_t": (-128, 127), "uint8_t": (0, 255), "int16_t": (-32768, 32767),
              "uint16_t": (0, 65535), "int32_t": (-2**31, 2**31 - 1), "uint32_t": (0, 2**32 - 1),
              "int64_t": (-2**63, 2**63 - 1), "uint64_t": (0, 2**64 - 1)}
FLOATS = (math.nan, math.inf, -math.inf, 0.0, -0.0, 1.0, -1.0, 1e38, -1e38, 3.4e38, 1e-45,
          21196.0, 255.0, 65535.0)
COMMANDS = (400, 176, 300, 512, 511, 510, 520, 179, 178, 224, 20, 21, 192, 0, 65535)
PARAM_NAMES = (b"SYSID_ENFORCE", b"SYSID_MYGCS", b"FS_GCS_ENABLE", b"MOT_6_DIRECTION",
               b"WPNAV_SPEED", b"CTRL_TYPE", b"OSMC_K_ETA_X", b"FS_GCS_TIMEOUT")
TEMPLATES = ("COMMAND_LONG", "COMMAND_INT", "SET_MODE", "PARAM_SET", "MISSION_COUNT",
             "MISSION_ITEM_INT", "MISSION_ITEM", "MISSION_CLEAR_ALL", "MISSION_SET_CURRENT",
             "MANUAL_CONTROL", "SET_POSITION_TARGET_LOCAL_NED", "SET_POSITION_TARGET_GLOBAL_INT",
             "REQUEST_DATA_STREAM", "MISSION_ACK", "HEARTBEAT")
CLASSES = sorted(mavlink.mavlink_map.values(), key=lambda c: c.id)
BY_NAME = {c.msgname: c for c in CLASSES}


class Fuzzer:
    def __init__(self, seed: int = 0, my_gcs: int = 255):
        self.rng = random.Random(seed)
        self.my_gcs = my_gcs
        self.mav = mavlink.MAVLink(None, 1, 1)

    # ------------------------------------------------------------------ field values
    def _scalar(self, kind: str, name: str):
        rng = self.rng
        if kind in ("float", "double"):
            return rng.choice(FLOATS) if rng.random() < 0.4 else rng.uniform(-1e4, 1e4)
        if kind == "char":
            return bytes(rng.randrange(32, 127) for _ in range(rng.randint(0, 3)))
        lo, hi = INT_RANGES[kind]
        if name in ("target_system", "target") and rng.random() < 0.8:
            return rng.choice((0, 1))
        if name == "target_component" and rng.random() < 0.8:
            return rng.choice((0, 1))
        if name == "command" and rng.random() < 0.8:
            return rng.choice(COMMANDS)
        return rng.choice((lo, hi, 0, 1, rng.randint(lo, hi)))

    def _value(self, cls, name: str):
        i = cls.fieldnames.index(name)
        kind = cls.fieldtypes[i]
        length = cls.array_lengths[cls.ordered_fieldnames.index(name)]
        if kind == "char":
            if name == "param_id" and self.rng.random() < 0.7:
                return self.rng.choice(PARAM_NAMES)
            return bytes(self.rng.randrange(0, 256) for _ in range(self.rng.randint(0, length)))
        if length:
            return [self._scalar(kind, name) for _ in range(length)]
        return self._scalar(kind, name)

    def message(self):
        """One message object: a random type, or (half the time) one of the templates."""
        if self.rng.random() < 0.5:
            cls = BY_NAME[self.rng.choice(TEMPLATES)]
        else:
            cls = self.rng.choice(CLASSES)
        return cls(*[self._value(cls, n) for n in cls.fieldnames])

    def sysid(self) -> int:
        while True:
            s = self.rng.choice((1, 2, 77, 245, 254, self.rng.randint(0, 255)))
            if s != self.my_gcs:
                return s

    def packet(self) -> bytes:
        """One MAVLink 2 frame from a random sender (1 in 20 with a byte flipped)."""
        self.mav.srcSystem, self.mav.srcComponent = self.sysid(), self.rng.randint(0, 255)
        while True:
            try:
                data = bytearray(self.message().pack(self.mav))
                break
            except (struct.error, OverflowError, ValueError, TypeError):
                continue          # a field pymavlink cannot pack: draw again
        if self.rng.random() < 0.05:
            k = self.rng.randrange(len(data))
            data[k] ^= 1 << self.rng.randrange(8)
        return bytes(data)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--count", type=int, default=100_000)
    ap.add_argument("--rate", type=float, default=2500.0, help="messages per second")
    ap.add_argument("--scenario", default="helix")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    from benchmarks.fuzz_gcs_run import run      # the process side (sockets, the launcher)
    result = run(args)
    print(json.dumps(result, indent=None if args.json else 2))
    return 0 if result["unchanged"] and result["rate_msg_s"] >= 2000 else 1


if __name__ == "__main__":
    raise SystemExit(main())
