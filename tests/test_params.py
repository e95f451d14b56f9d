"""The parameters (autopilot/core/parameters.py, control/parameters.py) and their protocol
(autopilot/mavlink/params.py): no sockets, messages built with pymavlink and round-tripped through pack / parse_buffer as a GCS would send them."""
from __future__ import annotations

import json
import math
import os
import struct

import pytest

from autopilot.protocol.mavlink_dialect import mavlink  # noqa: E402

from autopilot.control import load_gains, make_controller  # noqa: E402
from autopilot.control.parameters import (  # noqa: E402
    CTRL_TYPES, apply_gains, controller_name, gain_parameter_names, gains_from_parameters)
from autopilot.core.parameters import (  # noqa: E402
    MAV_PARAM_TYPE_INT32, MAV_PARAM_TYPE_REAL32, Param, ParameterStore, build_parameters,
    load_autopilot_config)
from autopilot.mavlink.params import ParamProtocol, decode_param_id  # noqa: E402
from config.loader import ConfigError  # noqa: E402

GCS = mavlink.MAVLink(None, 255, 190)        # the ground station's encoder


def f32(x):
    return struct.unpack("<f", struct.pack("<f", x))[0]


def wire(msg):
    """``msg`` as the other side sees it: packed, then parsed by a fresh parser."""
    parsed = mavlink.MAVLink(None, 1, 1).parse_buffer(msg.pack(GCS))
    assert parsed and len(parsed) == 1
    return parsed[0]


def values_only(out):
    return [wire(m) for m in out if m.get_type() == "PARAM_VALUE"]


@pytest.fixture(scope="module")
def ap_cfg():
    return load_autopilot_config()


@pytest.fixture(scope="module")
def sitl_gains():
    return load_gains("sitl")


@pytest.fixture()
def table(sitl_gains, ap_cfg):
    return build_parameters(sitl_gains, ap_cfg)


@pytest.fixture()
def proto(table):
    changes = []
    store = ParameterStore(table, on_change=lambda n, v: changes.append((n, v)))
    p = ParamProtocol(mavlink.MAVLink(None, 1, 1), store)
    p.changes = changes
    return p


def set_msg(name, value, ptype=MAV_PARAM_TYPE_REAL32, ts=1, tc=1):
    return wire(GCS.param_set_encode(ts, tc, name.encode(), value, ptype))


def read_msg(name="", index=-1, ts=1, tc=1):
    return wire(GCS.param_request_read_encode(ts, tc, name.encode(), index))


def drain(proto, t0=0.0, dt=0.01, limit=1000):
    """Poll at 100 Hz until the list stream ends; the PARAM_VALUEs received and the calls."""
    got, t, calls = [], t0, 0
    while True:
        got += values_only(proto.poll(t))
        calls += 1
        t += dt
        if not proto.streaming or calls > limit:
            return got, calls


# ------------------------------------------------------------------ the table
def test_names_short_unique_and_in_stable_order(table, sitl_gains, ap_cfg):
    names = [p.name for p in table]
    assert all(0 < len(n) <= 16 for n in names)
    assert len(set(names)) == len(names)
    assert names[:len(gain_parameter_names())] == gain_parameter_names()
    assert names == [p.name for p in build_parameters(load_gains("paper"), ap_cfg)]
    for n in ("OSMC_KETA_X", "OSMC_RHO_N", "OSMC_GAMMA_Z", "OSMC_SIGMA", "OSMC_THETA",
              "OBS_ALPHA", "SMC_K_Y", "SMC_SIGMA", "PID_POS_P_X", "PID_VEL_IMAX_N",
              "FS_GCS_ENABLE", "FS_GCS_TIMEOUT", "FRAME_CONFIG", "WPNAV_SPEED", "WPNAV_ACCEL",
              "WPNAV_SPEED_UP", "WPNAV_SPEED_DN", "WP_RADIUS_M", "CTRL_TYPE", "FENCE_ALT_MIN",
              "SYSID_THISMAV"):
        assert n in names, n
    by = {p.name: p for p in table}
    assert by["OSMC_GAMMA_N"].value == sitl_gains.dsmc.Gamma[3]
    assert by["OBS_ALPHA"].value == sitl_gains.observer.alpha
    for n in ("FS_GCS_ENABLE", "FRAME_CONFIG", "CTRL_TYPE", "SYSID_THISMAV"):
        assert by[n].type == MAV_PARAM_TYPE_INT32
    assert by["SYSID_THISMAV"].value == 1 and CTRL_TYPES[int(by["CTRL_TYPE"].value)] == "OSMC"


def test_param_definitions_are_checked():
    with pytest.raises(ValueError):
        Param("A" * 17, 1.0, MAV_PARAM_TYPE_REAL32, 0, 2)
    with pytest.raises(ValueError):
        Param("HAS SPACE", 1.0)
    with pytest.raises(ValueError):
        Param("I", 0.5, MAV_PARAM_TYPE_INT32, 0, 2)
    with pytest.raises(ValueError):
        Param("OUT", 3.0, MAV_PARAM_TYPE_REAL32, 0, 2)
    with pytest.raises(ValueError):
        ParameterStore([Param("A", 1.0), Param("A", 2.0)])


def test_overrides_and_bad_gains_fail_at_build(sitl_gains, ap_cfg):
    by = {p.name: p for p in build_parameters(sitl_gains, ap_cfg,
                                              overrides={"CTRL_TYPE": 3, "FRAME_CONFIG": 7})}
    assert by["CTRL_TYPE"].value == 3 and by["FRAME_CONFIG"].value == 7
    with pytest.raises(ConfigError):
        build_parameters(sitl_gains, ap_cfg, overrides={"FRAME_CONFIG": 3})   # not allowed
    with pytest.raises(ConfigError):
        build_parameters(sitl_gains, ap_cfg, overrides={"NOPE": 1})
    from dataclasses import replace
    wild = replace(sitl_gains, dsmc=replace(sitl_gains.dsmc, Gamma=(1e6, 40.0, 40.0, 5.0)))
    with pytest.raises(ConfigError, match="OSMC_GAMMA_X"):
        build_parameters(wild, ap_cfg)


def test_autopilot_yaml_errors_name_the_key(tmp_path):
    text = (load_autopilot_config().path.read_text()
            .replace("max: 255", "max: many"))
    bad = tmp_path / "autopilot.yaml"
    bad.write_text(text)
    with pytest.raises(ConfigError, match="settings.SYSID_THISMAV.max"):
        load_autopilot_config(bad)


# ------------------------------------------------------------------ store
def test_store_set_refusals(table):
    s = ParameterStore(table)
    assert s.set("OSMC_RHO_X", 0.5) and s.get("OSMC_RHO_X") == 0.5
    for bad in (500.0, -1.0, math.nan, math.inf, "1", None, True):
        assert not s.set("OSMC_RHO_X", bad)
        assert s.get("OSMC_RHO_X") == 0.5
    assert not s.set("NO_SUCH", 1.0)
    assert not s.set("FS_GCS_ENABLE", 1.5)              # INT32 needs an integral value
    assert not s.set("FRAME_CONFIG", 3)                 # in range, not an allowed value
    assert s.set("FS_GCS_ENABLE", 4.0) and s.get("FS_GCS_ENABLE") == 4.0
    assert s.index_of("OSMC_KETA_X") == 0 and len(s) == len(table)
    assert s.names() == [p.name for p in table]


def test_float32_writes_snap_to_bounds_and_current_value(table):
    s = ParameterStore(table)
    lo = s.param("OSMC_KETA_X").min                      # 0.01: float32 0.00999999977...
    assert f32(lo) < lo and s.set("OSMC_KETA_X", f32(lo)) and s.get("OSMC_KETA_X") == lo
    s.set("OSMC_SIGMA", 0.1)
    s.dirty = False
    assert s.set("OSMC_SIGMA", f32(0.1)) and s.get("OSMC_SIGMA") == 0.1 and not s.dirty


def test_decode_param_id_str_and_bytes():
    assert decode_param_id("OSMC_RHO_X\0\0\0") == "OSMC_RHO_X"
    assert decode_param_id(b"OSMC_RHO_X\0\0\0\0\0\0") == "OSMC_RHO_X"
    assert decode_param_id(b"ABCDEFGHIJKLMNOP") == "ABCDEFGHIJKLMNOP"


# ------------------------------------------------------------------ protocol
def test_request_list_streams_every_param_once_paced(proto):
    n = len(proto.store)
    assert proto.handle(wire(GCS.param_request_list_encode(1, 0)), 0.0) == []
    got, calls = drain(proto)
    assert [m.param_index for m in got] == list(range(n))
    assert {m.param_count for m in got} == {n}
    assert [m.param_id for m in got] == proto.store.names()
    assert calls == math.ceil(n / proto.batch)           # 20 per poll at 100 Hz
    for m in got:
        p = proto.store.param(m.param_index)
        assert m.param_type == p.type
        assert m.param_value == f32(proto.store.get(p.name))   # C cast, also for INT32
    assert proto.poll(10.0) == []


def test_list_restarts_and_is_paced_in_time(proto):
    proto.handle(wire(GCS.param_request_list_encode(1, 1)), 0.0)
    first = values_only(proto.poll(0.0))
    assert len(first) == 20 and values_only(proto.poll(0.001)) == []   # 1 kHz loop: waits
    proto.handle(wire(GCS.param_request_list_encode(0, 0)), 0.002)     # a second GCS asks
    again, _ = drain(proto, 0.002)
    assert [m.param_index for m in again] == list(range(len(proto.store)))


def test_read_by_name_and_by_index(proto):
    i = proto.store.index_of("OSMC_GAMMA_Z")
    (m,) = values_only(proto.handle(read_msg("OSMC_GAMMA_Z"), 0.0))
    assert (m.param_id, m.param_index, m.param_count) == ("OSMC_GAMMA_Z", i, len(proto.store))
    assert m.param_value == pytest.approx(40.0)
    (m,) = values_only(proto.handle(read_msg("ignored", index=i), 0.0))
    assert m.param_id == "OSMC_GAMMA_Z" and m.param_index == i
    (m,) = values_only(proto.handle(read_msg("FS_GCS_ENABLE"), 0.0))
    assert m.param_type == MAV_PARAM_TYPE_INT32 and m.param_value == 2.0


def test_read_unknown_gets_no_param_value_but_is_counted(proto):
    out = proto.handle(read_msg("NO_SUCH_PARAM"), 0.0)
    assert values_only(out) == [] and [m.get_type() for m in out] == ["STATUSTEXT"]
    out = proto.handle(read_msg(index=len(proto.store)), 0.1)   # STATUSTEXT rate-limited
    assert out == []
    assert proto.counters["read_unknown"] == 2


def test_set_accepted_echoes_new_value_and_calls_on_change(proto):
    (m,) = values_only(proto.handle(set_msg("OSMC_RHO_X", 0.75), 0.0))
    assert (m.param_id, m.param_value) == ("OSMC_RHO_X", 0.75)
    assert m.param_index == proto.store.index_of("OSMC_RHO_X")
    assert proto.store.get("OSMC_RHO_X") == 0.75
    assert proto.changes == [("OSMC_RHO_X", 0.75)]
    # INT32 sent C-cast by QGC's APM plugin: 4.0 with param_type INT32
    (m,) = values_only(proto.handle(set_msg("FS_GCS_ENABLE", 4.0, MAV_PARAM_TYPE_INT32), 0.0))
    assert m.param_value == 4.0 and m.param_type == MAV_PARAM_TYPE_INT32
    assert proto.changes[-1] == ("FS_GCS_ENABLE", 4.0)


@pytest.mark.parametrize("name,value", [("OSMC_RHO_X", 1e4), ("OSMC_RHO_X", -1.0),
                                        ("OSMC_RHO_X", math.nan), ("OSMC_RHO_X", math.inf),
                                        ("FS_GCS_ENABLE", 2.5), ("FRAME_CONFIG", 2.0)])
def test_set_refused_echoes_old_value(proto, name, value):
    old = proto.store.get(name)
    out = proto.handle(set_msg(name, value), 0.0)
    (m,) = values_only(out)
    assert m.param_id == name and m.param_value == f32(old)
    assert proto.store.get(name) == old and proto.changes == [] and not proto.store.dirty
    assert "STATUSTEXT" in [x.get_type() for x in out]
    assert proto.counters["set_refused"] == 1


def test_set_unknown_gets_no_param_value(proto):
    before = proto.store.items()
    out = proto.handle(set_msg("NO_SUCH_PARAM", 1.0), 0.0)
    assert values_only(out) == [] and proto.store.items() == before
    assert proto.counters["set_unknown"] == 1


def test_other_targets_are_ignored(proto):
    assert proto.handle(set_msg("OSMC_RHO_X", 0.75, ts=2), 0.0) == []
    assert proto.handle(set_msg("OSMC_RHO_X", 0.75, tc=190), 0.0) == []
    assert proto.handle(read_msg("OSMC_RHO_X", ts=7), 0.0) == []
    proto.handle(wire(GCS.param_request_list_encode(1, 42)), 0.0)
    assert not proto.streaming and proto.poll(0.0) == []
    assert proto.store.get("OSMC_RHO_X") == 0.3 and proto.counters["ignored_target"] == 4
    assert proto.handle(wire(GCS.heartbeat_encode(6, 8, 0, 0, 0)), 0.0) == []
    # broadcast (0, 0) is for us
    assert values_only(proto.handle(set_msg("OSMC_RHO_X", 0.75, ts=0, tc=0), 0.0))


def test_bytes_param_id_unparsed_message(proto):
    msg = GCS.param_set_encode(1, 1, b"OSMC_SIGMA", 0.2, MAV_PARAM_TYPE_REAL32)
    msg.param_id = b"OSMC_SIGMA\0\0\0\0\0\0"                  # as older pymavlink gives it
    (m,) = values_only(proto.handle(msg, 0.0))
    assert m.param_id == "OSMC_SIGMA" and proto.store.get("OSMC_SIGMA") == pytest.approx(0.2)


def test_local_change_is_announced(proto):
    proto.store.set("CTRL_TYPE", 3)
    (m,) = values_only(proto.poll(0.0))
    assert (m.param_id, m.param_value) == ("CTRL_TYPE", 3.0)
    assert controller_name(proto.store) == "PID"
    proto.handle(set_msg("CTRL_TYPE", 0.0, MAV_PARAM_TYPE_INT32), 0.0)   # echoed once only
    assert values_only(proto.poll(1.0)) == []


# ------------------------------------------------------------------ persistence
def test_persistence_round_trip_through_protocol(table, tmp_path):
    path = tmp_path / "state" / "params.json"
    proto = ParamProtocol(mavlink.MAVLink(None, 1, 1), ParameterStore(table, path),
                          save_delay_s=0.5)
    proto.handle(set_msg("OSMC_GAMMA_X", 55.5), 0.0)
    assert json.loads(path.read_text())["params"] == {"OSMC_GAMMA_X": f32(55.5)}  # before ack
    proto.handle(set_msg("FS_GCS_ENABLE", 3.0, MAV_PARAM_TYPE_INT32), 0.1)
    assert path.exists() and not proto.store.dirty
    assert [p.name for p in tmp_path.joinpath("state").iterdir()] == ["params.json"]  # no tmp
    saved = json.loads(path.read_text())["params"]
    assert saved == {"OSMC_GAMMA_X": f32(55.5), "FS_GCS_ENABLE": 3}

    changes = []
    fresh = ParameterStore(table, path, on_change=lambda n, v: changes.append(n))
    assert fresh.load_persisted() == []
    assert fresh.get("OSMC_GAMMA_X") == f32(55.5) and fresh.get("FS_GCS_ENABLE") == 3.0
    assert changes == [] and not fresh.dirty


def test_save_is_atomic_and_leaves_no_tmp(table, tmp_path):
    path = tmp_path / "params.json"
    s = ParameterStore(table, path)
    s.set("WP_RADIUS_M", 2.5)
    s.save()
    s.set("WP_RADIUS_M", 3.5)
    s.save()
    assert os.listdir(tmp_path) == ["params.json"]
    assert json.loads(path.read_text())["params"] == {"WP_RADIUS_M": 3.5}
    s.set("WP_RADIUS_M", 1.0)                                   # back to the default
    s.save()
    assert json.loads(path.read_text())["params"] == {}


def test_corrupt_file_keeps_defaults_and_is_kept_for_inspection(table, tmp_path):
    path = tmp_path / "params.json"
    path.write_text('{"format": "osmc-rov-params", "version": 1, "params": {"OSMC_RH')
    s = ParameterStore(table, path)
    warnings = s.load_persisted()
    assert len(warnings) == 1 and "corrupt" in warnings[0]
    assert s.items() == ParameterStore(table).items()
    assert path.read_text().endswith('"OSMC_RH')             # untouched
    s.set("OSMC_THETA", 0.3)
    s.save()
    assert (tmp_path / "params.json.corrupt").read_text().endswith('"OSMC_RH')
    assert json.loads(path.read_text())["params"] == {"OSMC_THETA": 0.3}


def test_unknown_and_invalid_persisted_entries_are_skipped(table, tmp_path):
    path = tmp_path / "params.json"
    path.write_text(json.dumps({"format": "osmc-rov-params", "version": 1, "params": {
        "OSMC_KV_Y": 2.0, "GONE_PARAM": 1.0, "OSMC_RHO_X": 1e9, "FS_GCS_ENABLE": 1.5,
        "OSMC_SIGMA": "x", "FRAME_CONFIG": 7}}))
    s = ParameterStore(table, path)
    warnings = s.load_persisted()
    assert len(warnings) == 4
    assert s.get("OSMC_KV_Y") == 2.0 and s.get("FRAME_CONFIG") == 7.0
    assert s.get("OSMC_RHO_X") == 0.3 and s.get("FS_GCS_ENABLE") == 2.0
    for text in ("not json at all", "[1, 2]", '{"params": {}}'):
        path.write_text(text)
        assert len(ParameterStore(table, path).load_persisted()) == 1
    assert ParameterStore(table, tmp_path / "missing.json").load_persisted() == []


def test_save_failure_does_not_crash_the_protocol(table, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("")
    proto = ParamProtocol(mavlink.MAVLink(None, 1, 1),
                          ParameterStore(table, blocker / "params.json"), save_delay_s=0.0)
    before = proto.store.get("OSMC_THETA")
    out = proto.handle(set_msg("OSMC_THETA", 0.3), 0.0)
    (value,) = values_only(out)
    assert value.param_value == f32(before) and proto.store.get("OSMC_THETA") == before
    (text,) = [m for m in out if m.get_type() == "STATUSTEXT"]
    assert text.severity == 3 and text.text == "Param OSMC_THETA not saved"
    assert proto.counters["save_error"] == 1 and proto.counters["set"] == 0
    proto.poll(0.0)                                  # nothing to keep: no new error
    assert proto.counters["save_error"] <= 2


def test_a_local_change_is_still_saved_debounced(table, tmp_path):
    path = tmp_path / "params.json"
    proto = ParamProtocol(mavlink.MAVLink(None, 1, 1), ParameterStore(table, path),
                          save_delay_s=0.5)
    proto.store.set("WP_RADIUS_M", 2.5)
    proto.poll(0.0)
    assert not path.exists()
    proto.poll(0.6)
    assert json.loads(path.read_text())["params"] == {"WP_RADIUS_M": 2.5}


# ------------------------------------------------------------------ gains
def test_gains_from_parameters_reflects_a_change(table, sitl_gains, vehicle):
    store = ParameterStore(table)
    assert gains_from_parameters(store, sitl_gains) == sitl_gains
    store.set("OSMC_GAMMA_Z", 60.0)
    store.set("OSMC_THETA", 0.25)
    store.set("OBS_ALPHA", 2.0)
    store.set("SMC_K_N", 2.0)
    store.set("PID_VEL_IMAX_X", 3.0)
    g = gains_from_parameters(store, sitl_gains)
    assert g.dsmc.Gamma == (40.0, 40.0, 60.0, 5.0) and g.dsmc.theta == 0.25
    assert g.observer.alpha == 2.0 and g.smc.K == (1.0, 1.0, 1.0, 2.0)
    assert g.pid.vel_IMAX == (3.0, 2.0, 2.0, 2.0)
    assert g.name == sitl_gains.name and g.smc.eta_dot == sitl_gains.smc.eta_dot

    osmc = make_controller("OSMC", vehicle, sitl_gains)
    apply_gains(osmc, g)
    assert osmc.gains is g.dsmc and osmc.observer.alpha == 2.0
    smc_water = make_controller("SMC-water", vehicle, sitl_gains)
    apply_gains(smc_water, g)
    assert smc_water.gains.K == g.smc.K and smc_water.gains.eta_dot == "water"
    pid = make_controller("PID", vehicle, sitl_gains)
    apply_gains(pid, g)
    assert pid.gains is g.pid
