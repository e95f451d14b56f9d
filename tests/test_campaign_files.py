"""Campaign files: the shipped ones load, expansion and run keys, errors that name the file and
the key, the noise scale, and the runners: paper_fig9's closed loop gives benchmarks/paper.py's
numbers, the sitl runner (two processes) the in-process runner's."""
from __future__ import annotations

import dataclasses

import pytest

from benchmarks.paper import run_case2
from campaign.spec import load_campaign
from campaign.task import execute
from config import CONFIG_DIR
from config.loader import ConfigError
from sitl.scenario import load_scenario

SHIPPED = {"envelope": 3780, "noise": 60, "esc_loss": 12, "paper_fig9": 44}


@pytest.mark.parametrize("name", sorted(SHIPPED))
def test_shipped_campaigns_load_with_one_key_a_run(name):
    runs = load_campaign(name).runs()
    assert len(runs) == SHIPPED[name] == len({r.key for r in runs})


def test_the_shipped_folder_holds_just_those():
    assert {p.stem for p in (CONFIG_DIR / "campaigns").glob("*.yaml")} == set(SHIPPED)


def write(tmp_path, text: str):
    path = tmp_path / "c.yaml"
    path.write_text(text)
    return str(path)


def test_grid_random_draws_and_seeds_expand_to_pure_keys(tmp_path):
    text = """scenario: helix
seeds: 3
grid:
  current.speed_mps: {from: 0.0, to: 0.3, step: 0.1}
random:
  draws: 2
  seed: 5
  keys:
    disturbance.omega_radps: {uniform: [0.1, 0.5]}
"""
    first, again = load_campaign(write(tmp_path, text)), load_campaign(write(tmp_path, text))
    runs = first.runs()
    assert len(runs) == 4 * 2 * 3
    assert [r.key for r in runs] == [r.key for r in again.runs()]          # a pure function
    assert sorted({r.point["current.speed_mps"] for r in runs}) == [0.0, 0.1, 0.2, 0.3]
    assert sorted({r.point["seed"] for r in runs}) == [11, 12, 13]          # helix seed 11
    assert len({r.point["disturbance.omega_radps"] for r in runs}) == 2
    assert first.varied == ["current.speed_mps", "disturbance.omega_radps", "seed"]
    scenario = load_scenario("helix", runs[5].overrides)
    assert scenario.seed == runs[5].point["seed"]
    assert scenario.disturbance.omega_radps == runs[5].point["disturbance.omega_radps"]


@pytest.mark.parametrize("text, words", [
    ("scenario: helix\ngrids: {}\n", ["'grids'", "did you mean 'grid'"]),
    ("scenario: helix\ngrid:\n  current.sped_mps: [1.0]\n", ["current.sped_mps"]),
    ("scenario: helix\ngrid:\n  seed: []\n", ["grid.seed", "empty"]),
    ("scenario: nowhere\n", ["scenario", "nowhere"]),
    ("scenario: helix\nthrusters: can\n", ["thrusters", "runner: sitl"]),
    ("scenario: helix\nrandom: {draws: 2, keys: {seed: {poisson: [1]}}}\n", ["poisson"]),
])
def test_a_bad_campaign_file_names_the_file_and_the_key(tmp_path, text, words):
    with pytest.raises(ConfigError) as err:
        load_campaign(write(tmp_path, text))
    assert "c.yaml" in str(err.value)
    for word in words:
        assert word in str(err.value)


def test_sensor_noise_scale_multiplies_every_noise_figure_and_nothing_else():
    run = next(r for r in load_campaign("noise").runs() if r.point["sensor_noise_scale"] == 4.0)
    sensors = run.overrides["sensor_overrides"]
    assert sensors["dvl"]["bottom_track"]["sigma_mps"] == pytest.approx(4 * 0.02)
    assert sensors["usbl"]["sigma_m"] == pytest.approx(4 * 0.05)       # the scenario's USBL
    assert sensors["imu"]["gyro"]["bias_walk_radps_rts"] == pytest.approx(4 * 2.0e-5)
    assert sensors["dvl"]["bottom_track"]["rate_hz"] == 10.0
    assert sensors["environment"]["water_density_kgm3"] == 1025.0
    assert load_scenario("helix", run.overrides).sensor_overrides["depth"]["noise_pa"] == 80.0


def test_paper_fig9_gives_the_paper_benchmarks_case_2_numbers():
    """One point, shortened to 40 s (the step at 30 s) to stay quick: the campaign's closed
    loop and benchmarks/paper.py's run_case2 are the same computation."""
    spec = next(r for r in load_campaign("paper_fig9").runs()
                if r.point == {"controller": "OSMC", "current.steps.0.speed_mps": 1.5,
                               "seed": 2})
    row = execute(dataclasses.replace(spec, duration_s=40.0))
    comb = dataclasses.replace(load_scenario("paper_comb"), duration_s=40.0)
    assert row.error is None, row.error
    assert row.metrics["rmse_m"] == run_case2(comb, "OSMC", 1.5)[2]


def test_the_sitl_runner_flies_the_overrides_in_both_processes(tmp_path):
    path = write(tmp_path, """scenario: helix
duration_s: 2.0
grid:
  current.speed_mps: [0.6]
  controller: [PID]
""")
    spec = load_campaign(path).runs()[0]
    two = execute(dataclasses.replace(spec, runner="sitl"))
    one = execute(spec)
    assert two.error is None, two.error
    assert two.metrics["controller"] == "PID" and two.metrics["thrusters"] == "hil"
    assert two.metrics["rmse_m"] == one.metrics["rmse_m"]
