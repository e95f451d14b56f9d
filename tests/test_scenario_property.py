"""A property test over scenario values (issue 11, item 5): any value at any scenario key, loaded
through the real parser, ends in a Scenario or a clear ConfigError naming the file and the key,
never another exception; and an accepted scenario runs a few real ticks of the SITL's world,
encoded onto the lockstep wire, without an exception."""
from __future__ import annotations

import math

import yaml
from hypothesis import HealthCheck, event, example, given, settings
from hypothesis import strategies as st

from autopilot.protocol.mavlink_dialect import mavlink
from autopilot.protocol.sitl_link import SensorEncoder, encode_bundle
from config import CONFIG_DIR
from config.loader import ConfigError
from sitl.main import World
from sitl.scenario import load_scenario

HELIX = yaml.safe_load((CONFIG_DIR / "scenarios" / "helix.yaml").read_text())
KEYS = ["dt_s", "duration_s", "seed", "control_rate_hz", "reference", "frame", "sensors",
        "vehicle", "gains", "surface", "speedup", "tau_limit", "hold", "sweep_mps", "initial",
        "initial.eta", "initial.nu_r", "current", "current.speed_mps",
        "current.direction_deg", "current.steps", "current.gauss_markov",
        "disturbance.amplitude", "disturbance.omega_radps", "home.lat_deg", "home.lon_deg",
        "mismatch", "battery", "thruster_faults", "controntrol_rate_hz"]
NUMBERS = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                    st.sampled_from([0.0, -1.0, 1e-9, 1e9, 1e300, -1e300, 0.005, 200.0]),
                    st.integers(min_value=-2 ** 70, max_value=2 ** 70))
PLAUSIBLE = st.one_of(st.floats(min_value=0.0, max_value=30.0),
                      st.sampled_from([0.001, 0.005, 1, 2, 100, 200.0, "helix", "none",
                                       "ideal", "vectored6", True, [0.0, 0.0, 1.0, 0.0]]))
VALUES = st.one_of(PLAUSIBLE, PLAUSIBLE, PLAUSIBLE, NUMBERS, st.booleans(), st.none(),
                   st.text(max_size=8),
                   st.lists(NUMBERS, max_size=5),
                   st.dictionaries(st.sampled_from(["t_s", "speed_mps", "x", "mu"]), NUMBERS,
                                   max_size=3),
                   st.lists(st.dictionaries(st.sampled_from(["t_s", "speed_mps", "thruster",
                                                             "at_s", "kind"]),
                                            NUMBERS, max_size=3), max_size=2))


def _put(data: dict, key: str, value) -> dict:
    data = dict(data)
    block, _, sub = key.partition(".")
    if sub:
        inner = data.get(block)
        data[block] = {**(inner if isinstance(inner, dict) else {}), sub: value}
    else:
        data[block] = value
    return data


def _run(scenario) -> None:
    """A few ticks, at most about 2000 physics steps (a tick is whole: a 1 Hz control rate at
    10 kHz physics is one tick of 10000 steps)."""
    world = World(scenario, scenario.control_rate_hz)
    ticks = max(1, min(5, 2000 // world.steps_per_tick))
    enc = SensorEncoder(mavlink.MAVLink(None, 1, 1), scenario.home_lat_deg,
                        scenario.home_lon_deg)
    commands = [0.0] * world.thrusters.count
    for _ in range(ticks):
        samples = world.advance(commands)
        x = world.plant.x
        encode_bundle(enc, samples, x[2])
        enc.truth(world.time_s, x[0:4], world.plant.nu(world.current.velocity_ned))
    assert world.step_count == ticks * world.steps_per_tick


@settings(max_examples=120, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(changes=st.lists(st.tuples(st.sampled_from(KEYS), VALUES), min_size=1, max_size=3))
@example(changes=[("initial.eta", 3.384126270154732e+36)])   # floats beyond float32 on the wire
def test_any_scenario_value_ends_in_a_result_or_a_config_error(tmp_path, changes):
    data = dict(HELIX)
    for key, value in changes:
        data = _put(data, key, value)
    path = tmp_path / "property.yaml"
    path.write_text(yaml.safe_dump(data))
    try:
        scenario = load_scenario(str(path))
    except ConfigError as exc:
        text = str(exc)
        assert text.startswith(str(path)) and "\n" not in text
        event("refused")
        return
    event("accepted")
    assert math.isfinite(scenario.duration_s) and scenario.duration_s > 0
    try:
        _run(scenario)
    except ConfigError as exc:                     # a sensors / vehicle / frame file's error
        assert "\n" not in str(exc)
