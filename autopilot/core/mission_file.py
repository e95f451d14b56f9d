"""The held mission and home across restarts: ``--state``/mission.json, as ArduSub keeps its
mission and home in storage and loads them at boot.

``MissionFile.save`` writes atomically (autopilot/core/persist.py) and is called before a new
mission is acknowledged (autopilot/mavlink/mission.py) and before a new home is accepted; an
OSError propagates, so the caller refuses what it could not keep. ``load`` returns what the
last save held; a corrupt file is ignored with a warning and moved aside to
``mission.json.corrupt`` before the next write, as the parameter store does."""
from __future__ import annotations

import dataclasses
import json
import logging
import math
import os
from pathlib import Path

from autopilot.core.mission_items import MissionItem
from autopilot.core.persist import write_atomic

log = logging.getLogger(__name__)

MISSION_FILE_NAME = "mission.json"
MISSION_FORMAT = "osmc-rov-mission"
MISSION_VERSION = 1
_FIELDS = {f.name: f.type for f in dataclasses.fields(MissionItem)}


@dataclasses.dataclass
class Saved:
    """What a mission file held: the items (item 0 home) and HOME_POSITION's (lat, lon)."""
    items: tuple = ()
    home_lat_lon: tuple[float, float] | None = None


def _item(seq: int, raw) -> MissionItem:
    if not isinstance(raw, dict) or set(raw) != set(_FIELDS):
        raise ValueError(f"item {seq}: not a mission item")
    for name, kind in _FIELDS.items():
        value = raw[name]
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(f"item {seq}: {name} is not a number")
        if kind == "int" and not isinstance(value, int):
            raise ValueError(f"item {seq}: {name} is not an integer")
    if raw["seq"] != seq:
        raise ValueError(f"item {seq}: seq {raw['seq']}")
    return MissionItem(**raw)


def _home(raw) -> tuple[float, float] | None:
    if raw is None:
        return None
    if (not isinstance(raw, list) or len(raw) != 2
            or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in raw)
            or not (math.isfinite(raw[0]) and math.isfinite(raw[1]))
            or abs(raw[0]) > 90 or abs(raw[1]) > 180):
        raise ValueError("home is not a latitude and longitude")
    return float(raw[0]), float(raw[1])


def parse(text: str) -> Saved:
    """A mission file's text -> Saved; ValueError names what is wrong."""
    data = json.loads(text)
    if (not isinstance(data, dict) or data.get("format") != MISSION_FORMAT
            or data.get("version") != MISSION_VERSION or not isinstance(data.get("items"), list)):
        raise ValueError(f"not a version-{MISSION_VERSION} {MISSION_FORMAT} file")
    items = tuple(_item(seq, raw) for seq, raw in enumerate(data["items"]))
    return Saved(items, _home(data.get("home")))


class MissionFile:
    def __init__(self, path: Path):
        self.path = Path(path)
        self._corrupt = False

    def load(self) -> tuple[Saved, list[str]]:
        """(what the file holds, warnings). No file: the first start, nothing and no warning."""
        if not self.path.exists():
            return Saved(), []
        try:
            return parse(self.path.read_text()), []
        except (OSError, UnicodeDecodeError, ValueError, TypeError) as exc:
            self._corrupt = True
            text = f"{self.path}: unreadable or corrupt ({exc}); starting without a mission"
            log.warning("%s", text)
            return Saved(), [text]

    def save(self, items, home_lat_lon) -> None:
        """Write the mission and home atomically; OSError propagates (nothing changed then)."""
        if self._corrupt and self.path.exists():
            os.replace(self.path, self.path.with_name(self.path.name + ".corrupt"))
        self._corrupt = False
        data = {"format": MISSION_FORMAT, "version": MISSION_VERSION,
                "home": list(home_lat_lon) if home_lat_lon is not None else None,
                "items": [dataclasses.asdict(item) for item in items]}
        write_atomic(self.path, json.dumps(data, indent=1) + "\n")
