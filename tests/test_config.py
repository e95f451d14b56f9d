"""Configuration errors name the file and the key, and nothing half-loads."""
import pytest
import yaml

from autopilot.control import load_gains
from autopilot.model import load_vehicle
from config import CONFIG_DIR
from config.loader import ConfigError
from sitl.scenario import load_scenario


def _copy_without(tmp_path, kind, name, drop, replace=None):
    data = yaml.safe_load((CONFIG_DIR / kind / f"{name}.yaml").read_text())
    node = data
    for key in drop[:-1]:
        node = node[key]
    if replace is None:
        del node[drop[-1]]
    else:
        node[drop[-1]] = replace
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def test_shipped_configs_load(vehicle, gains):
    assert vehicle.name == "lingrui"
    assert gains.dsmc.Gamma == (1000.0,) * 4
    for scenario in ("paper_helix", "paper_comb"):
        assert load_scenario(scenario).dt_s == 0.001


def test_missing_vehicle_key_names_key_and_file(tmp_path):
    path = _copy_without(tmp_path, "vehicles", "lingrui", ["mass_kg"])
    with pytest.raises(ConfigError) as err:
        load_vehicle(str(path))
    assert "mass_kg" in str(err.value) and str(path) in str(err.value)


def test_missing_nested_key_names_its_path(tmp_path):
    path = _copy_without(tmp_path, "vehicles", "lingrui", ["linear_damping", "Z_w"])
    with pytest.raises(ConfigError, match=r"linear_damping\.Z_w' is missing"):
        load_vehicle(str(path))


def test_non_numeric_value_is_refused(tmp_path):
    path = _copy_without(tmp_path, "vehicles", "lingrui", ["added_mass", "X_udot"], "heavy")
    with pytest.raises(ConfigError, match=r"added_mass\.X_udot' must be a number"):
        load_vehicle(str(path))


def test_gain_out_of_range_is_refused(tmp_path):
    path = _copy_without(tmp_path, "gains", "paper", ["dsmc", "Gamma"], [1000, 1000, -1, 1000])
    with pytest.raises(ConfigError, match=r"dsmc\.Gamma\[2\]' must be > 0"):
        load_gains(str(path))


def test_missing_gain_section_is_named(tmp_path):
    path = _copy_without(tmp_path, "gains", "paper", ["observer"])
    with pytest.raises(ConfigError, match="'observer' is missing"):
        load_gains(str(path))


def test_scenario_errors(tmp_path):
    path = _copy_without(tmp_path, "scenarios", "paper_helix", ["reference"], "spiral")
    with pytest.raises(ConfigError, match="reference' must be one of"):
        load_scenario(str(path))
    path = _copy_without(tmp_path, "scenarios", "paper_helix", ["mismatch"], {"X_q": 2.0})
    with pytest.raises(ConfigError, match="X_q"):
        load_scenario(str(path))


def test_unknown_name_lists_the_known_ones():
    with pytest.raises(ConfigError, match="known: lingrui"):
        load_vehicle("nemo")


def test_malformed_yaml(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text("mass_kg: [1, 2\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_vehicle(str(path))
