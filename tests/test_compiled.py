"""The modules compiled with mypyc (setup.py, config/compiled.py) give the plain sources'
numbers to the last bit: whole runs, and random states far outside a run's through the plant,
thrusters, current, battery and EKF, each computed in a child process with the compiled modules
and in one with ``OSMC_ROV_PURE_PYTHON=1`` (the sources)."""
import importlib.machinery
import json
import os
import subprocess
import sys

import pytest

from config import compiled

from sitl_helpers import ROOT

WALL_KEYS = ("wall_s", "real_time_factor", "iteration_us_median", "iteration_us_p99")

CHILD = r"""
import json, sys
import numpy as np
from config import compiled
from autopilot.estimation.ekf import Estimator
from autopilot.messages import DepthSample, DvlVelocity, ImuSample, PositionFix
from autopilot.model import load_frame, load_vehicle
from sitl.battery import thruster_current_a
from sitl.environment import CurrentConfig, CurrentStep, OceanCurrent
from sitl.plant import Plant
from sitl.thrusters import ThrusterArray

rng = np.random.default_rng(7)
plant = Plant(load_vehicle("lingrui"), 0.001, tau_limit=(60.0, 60.0, 60.0, 20.0), surface=True)
thrusters = ThrusterArray(load_frame("vectored6"))
current = OceanCurrent(CurrentConfig(0.4, 1.0, (CurrentStep(0.5, 1.5, -2.0),), 0.3, 1e-2), 3)
out = []
for k in range(2000):
    plant.x = tuple((rng.standard_normal(8) * [50, 50, 5, 9, 4, 4, 3, 5]).tolist())
    commands = (rng.uniform(-1.3, 1.3, thrusters.count)).tolist()
    tau = thrusters.step(commands, float(rng.choice([0.001, 0.002, 0.0005])))
    x = plant.step(tau, tuple(rng.standard_normal(4).tolist()), current.advance(k * 1e-3))
    amps = thruster_current_a(float(rng.normal(0, 40)), 50.0, 40.0, float(rng.uniform(5, 17)))
    out.append([v.hex() for v in (*x, *plant.nu_r_dot, *tau, *thrusters.thrust_n, amps)])
ekf = Estimator()
for k in range(1, 1001):
    t = k * 0.005 + float(rng.uniform(0, 0.004))
    g, a, m = (rng.standard_normal(3) * s for s in (0.5, 3.0, 0.3))
    ekf.predict(ImuSample(t, tuple(g.tolist()), tuple((a - [0, 0, 9.81]).tolist()),
                          tuple(m.tolist()) if k % 4 == 0 else None))
    n, e, d = (rng.standard_normal(3) * 20).tolist()
    if k % 10 == 0:
        ekf.update_position(PositionFix(t, n, e, float(rng.uniform(0.1, 3.0))))
    if k % 5 == 0:
        ekf.update_depth(DepthSample(t, abs(d)))
    if k % 7 == 0:
        ekf.update_dvl(DvlVelocity(t, tuple(rng.standard_normal(3).tolist()), k % 14 == 0, 0.02))
    est = ekf.estimate()
    out.append([v.hex() for v in (*est.state.eta, *est.state.nu, *est.current_ned,
                                  est.position_sigma_m)])
print(json.dumps({"compiled": compiled.in_use(), "values": out}))
"""

RUN = r"""
import json, sys
from config import compiled
from campaign.runner import run
print(json.dumps({"compiled": compiled.in_use(), "figures": run(sys.argv[1], 10.0)}))
"""


def child(script: str, *args: str, plain: bool) -> dict:
    env = dict(os.environ)
    env.pop(compiled.PURE_ENV, None)
    if plain:
        env[compiled.PURE_ENV] = "1"
    proc = subprocess.run([sys.executable, "-c", script, *args], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=300, check=True)
    return json.loads(proc.stdout)


@pytest.fixture(scope="module")
def compiled_install():
    if not compiled.in_use():
        pytest.skip("nothing is compiled in this install (no compiler, or "
                    "OSMC_ROV_PURE_PYTHON set): nothing to compare")


@pytest.mark.usefixtures("compiled_install")
def test_random_states_give_the_same_bits():
    built, source = child(CHILD, plain=False), child(CHILD, plain=True)
    assert len(built["compiled"]) == len(compiled.COMPILED) and source["compiled"] == []
    assert len(built["values"]) == 3000
    assert built["values"] == source["values"]


@pytest.mark.usefixtures("compiled_install")
@pytest.mark.parametrize("scenario", ["helix", "faults/thruster_stuck", "comb"])
def test_a_run_gives_the_same_figures(scenario):
    built, source = child(RUN, scenario, plain=False), child(RUN, scenario, plain=True)
    assert built["compiled"] and source["compiled"] == []
    a, b = built["figures"], source["figures"]
    assert a["rmse_m"] is not None
    assert {k: v for k, v in a.items() if k not in WALL_KEYS} == \
        {k: v for k, v in b.items() if k not in WALL_KEYS}


def _tree(tmp_path, checkout: bool):
    """A fake install: one compiled module's source and its build (the build newer) beside the
    shared library mypyc puts at the top."""
    (tmp_path / "sitl").mkdir()
    source = tmp_path / "sitl" / "plant.py"
    built = tmp_path / "sitl" / f"plant{importlib.machinery.EXTENSION_SUFFIXES[0]}"
    source.write_text("")
    built.write_bytes(b"")
    (tmp_path / f"0123__mypyc{importlib.machinery.EXTENSION_SUFFIXES[0]}").write_bytes(b"")
    os.utime(source, (1000.0, 1000.0))
    os.utime(built, (2000.0, 2000.0))
    if checkout:
        (tmp_path / "setup.py").write_text("")
    return source


@pytest.fixture
def fake_install(monkeypatch, tmp_path):
    def make(checkout: bool):
        source = _tree(tmp_path, checkout)
        monkeypatch.setattr(compiled, "_ROOT", tmp_path)
        monkeypatch.setattr(compiled, "_SOURCES", {"sitl.plant": source})
        monkeypatch.delenv(compiled.PURE_ENV, raising=False)
        return source
    return make


def test_a_source_edited_after_its_build_runs_from_source_in_a_checkout(fake_install, capsys):
    source = fake_install(checkout=True)
    assert compiled._use_sources() is False
    os.utime(source, (3000.0, 3000.0))                 # edited after the build
    assert compiled._use_sources() is True
    assert "sitl.plant" in capsys.readouterr().err


def test_an_installed_wheel_keeps_its_build_whatever_the_mtimes(fake_install, monkeypatch):
    source = fake_install(checkout=False)
    os.utime(source, (3000.0, 3000.0))
    assert compiled._use_sources() is False
    monkeypatch.setenv(compiled.PURE_ENV, "1")
    assert compiled._use_sources() is True


def test_a_build_without_its_shared_library_runs_from_source(fake_install, tmp_path, capsys):
    fake_install(checkout=False)
    next(tmp_path.glob("*__mypyc.*")).unlink()         # a partial build: the stubs alone
    assert compiled._use_sources() is True
    assert "shared library is missing" in capsys.readouterr().err


def test_no_compiled_module_declares_a_final_tuple_of_floats():
    """mypyc (2.5 here) never sets a module-level ``Final`` whose value is a tuple of floats:
    the first use raises NameError ("value for final name ... was not set"). Such constants
    stay plain names in the compiled modules (checked on a scratch build)."""
    import re
    offending = []
    for path in compiled.COMPILED:
        for n, line in enumerate((ROOT / path).read_text().splitlines(), 1):
            if re.match(r"[A-Za-z_]\w*\s*:\s*Final\b[^=]*=\s*\(.*\d\.\d", line):
                offending.append(f"{path}:{n}: {line.strip()}")
    assert offending == []
