"""Nothing lost across a restart (issue 11, item 4): the mission, home and every acknowledged
parameter come back from ``--state``; a failed save is reported and never acknowledged."""
from __future__ import annotations

import json

from autopilot.core.mission_file import MISSION_FILE_NAME
from autopilot.protocol.mavlink_dialect import mavlink
from tests.gcs_rig import Rig, mission_items


def _set_param(rig: Rig, name: str, value: float) -> list:
    return rig.send(rig.gcs, rig.gcs.mav.param_set_encode(
        1, 1, name.encode(), value, mavlink.MAV_PARAM_TYPE_REAL32))


def test_mission_parameters_and_home_come_back_disarmed(tmp_path):
    rig = Rig(state_dir=tmp_path)
    rig.fly_auto(mission_items(rig.core.home, 4))
    _set_param(rig, "WP_RADIUS_M", 2.5)
    rig.command(rig.gcs, mavlink.MAV_CMD_DO_SET_HOME, 0, 0, 0, 0, 12.5, 45.25, 0)
    items, home = rig.core.missions.items, rig.core.home_lat_lon
    assert home == (12.5, 45.25)
    again = Rig(state_dir=tmp_path)                     # the restart (no shutdown: a kill)
    assert repr(again.core.missions.items) == repr(items) and len(items) == 4   # NaN yaw
    assert again.core.home_lat_lon == home
    assert again.core.params.get("WP_RADIUS_M") == 2.5
    assert not again.core.vehicle.armed and again.core.warnings == []


def test_a_clear_is_saved(tmp_path):
    rig = Rig(state_dir=tmp_path)
    rig.upload(rig.gcs, mission_items(rig.core.home, 3))
    rig.send(rig.gcs, rig.gcs.mav.mission_clear_all_encode(1, 1, 0))
    assert Rig(state_dir=tmp_path).core.missions.items == ()


def test_a_corrupt_mission_file_is_ignored_then_moved_aside(tmp_path):
    (tmp_path / MISSION_FILE_NAME).write_text('{"format": "osmc-rov-mission", "ver')
    rig = Rig(state_dir=tmp_path)
    assert rig.core.missions.items == ()
    assert len(rig.core.warnings) == 1 and "corrupt" in rig.core.warnings[0]
    ack = rig.upload(rig.gcs, mission_items(rig.core.home, 3))
    assert ack[-1].type == mavlink.MAV_MISSION_ACCEPTED
    assert (tmp_path / (MISSION_FILE_NAME + ".corrupt")).read_text().endswith('"ver')
    saved = json.loads((tmp_path / MISSION_FILE_NAME).read_text())
    assert len(saved["items"]) == 3


def test_a_bad_item_in_the_file_is_a_corrupt_file(tmp_path):
    rig = Rig(state_dir=tmp_path)
    rig.upload(rig.gcs, mission_items(rig.core.home, 3))
    path = tmp_path / MISSION_FILE_NAME
    data = json.loads(path.read_text())
    data["items"][1]["x"] = "north"
    path.write_text(json.dumps(data))
    again = Rig(state_dir=tmp_path)
    assert again.core.missions.items == () and "x is not a number" in again.core.warnings[0]


def test_an_item_the_codec_refuses_is_not_loaded_and_the_gcs_told(tmp_path):
    """A well-formed file whose item an upload would refuse (hand-edited, or written by an older
    version with other rules): the restored mission goes through the codec's checks again."""
    rig = Rig(state_dir=tmp_path)
    rig.upload(rig.gcs, mission_items(rig.core.home, 3))
    path = tmp_path / MISSION_FILE_NAME
    data = json.loads(path.read_text())
    data["items"][2]["z"] = 50.0                             # 50 m above the surface
    path.write_text(json.dumps(data))
    again = Rig(state_dir=tmp_path)
    assert again.core.missions.items == ()
    assert again.core.warnings == [
        "saved mission item 2: 50 m above the surface; mission not loaded"]
    texts = [m for m in again.surface._drain() if m.get_type() == "STATUSTEXT"]
    assert texts and texts[0].text.startswith("saved mission item 2") and texts[0].severity == 4
    data["items"][2]["command"] = 31000                      # no command this vehicle flies
    path.write_text(json.dumps(data))
    assert "command 31000 not supported" in Rig(state_dir=tmp_path).core.warnings[0]


def test_a_failed_save_is_reported_and_not_acknowledged(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("")
    rig = Rig(state_dir=blocker / "state")              # every write fails (ENOTDIR)
    before = rig.core.params.get("WP_RADIUS_M")
    out = _set_param(rig, "WP_RADIUS_M", 2.5)
    (value,) = [m for m in out if m.get_type() == "PARAM_VALUE"]
    (text,) = [m for m in out if m.get_type() == "STATUSTEXT"]
    assert value.param_value == before == rig.core.params.get("WP_RADIUS_M")
    assert text.severity == mavlink.MAV_SEVERITY_ERROR and "not saved" in text.text
    ack = rig.upload(rig.gcs, mission_items(rig.core.home, 3))
    assert [m.get_type() for m in ack] == ["MISSION_ACK", "STATUSTEXT"]
    assert ack[0].type == mavlink.MAV_MISSION_ERROR and ack[1].severity == 3
    assert rig.core.missions.items == ()                 # the old (empty) mission stands
    res = rig.command(rig.gcs, mavlink.MAV_CMD_DO_SET_HOME, 0, 0, 0, 0, 12.5, 45.25, 0)
    assert [m.result for m in res if m.get_type() == "COMMAND_ACK"] == [
        mavlink.MAV_RESULT_FAILED]
