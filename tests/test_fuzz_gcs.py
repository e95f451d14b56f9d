"""The fuzz test of the acceptance list, short form: 5,000 random and mutated MAVLink 2 messages
(every message type of the common dialect, random fields with NaN / inf, random system ids)
into the surface of a real core flying AUTO with SYSID_ENFORCE=1 (benchmarks/fuzz_gcs.py makes
them; its long form runs against a real autopilot process). No exception, every answer packs,
and mode, arming, parameters and mission stay as they were. Seeded: no wall clock."""
from __future__ import annotations

import pytest

from benchmarks.fuzz_gcs import CLASSES, Fuzzer
from gcs_rig import Rig, Station, mission_items

COUNT = 5000


@pytest.mark.parametrize("seed", [1, 2])
def test_fuzz_leaves_an_auto_flight_alone(seed):
    rig = Rig(enforce=1)
    rig.fly_auto(mission_items(rig.core.home))
    before = rig.state()
    fuzz = Fuzzer(seed)
    stranger = Station(77, 1, ("127.0.0.1", 40000 + seed))
    kinds = set()
    for k in range(COUNT):
        data = fuzz.packet()
        kinds.add(data[7] | data[8] << 8 | data[9] << 16 if len(data) > 9 else None)
        rig.send_bytes(stranger, data)         # answers are packed and parsed back
        if k % 100 == 0:
            rig.step()
    rig.step(n=20)
    assert rig.state() == before
    assert rig.surface.mission.internal_errors == 0
    assert rig.surface.commands.last_error is None
    assert sum(rig.surface.gate.refused.values()) > COUNT // 5
    assert len(kinds) > 0.8 * len(CLASSES)     # most message types of the dialect were sent


def test_fuzzer_covers_every_message_type():
    fuzz = Fuzzer(0)
    seen = {type(fuzz.message()).__name__ for _ in range(20000)}
    assert len(seen) == len(CLASSES)
