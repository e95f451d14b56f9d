"""The modules that run every tick, compiled with mypyc when the package is installed
(setup.py), and which form of them a process uses (``install``, at the first import of
``autopilot`` or ``sitl``):

- the compiled ones, unless in a source checkout (``pip install -e .``) a source file is newer
  than its build (edited since: then the sources, all of them, with a warning to rebuild;
  compiled modules call each other inside one library, so one stale module cannot be swapped
  alone);
- the sources with ``OSMC_ROV_PURE_PYTHON=1`` in the environment (slower, for pdb or a
  profiler; the same numbers to the last bit, tests/test_compiled.py).

An install without them (no compiler, or the Raspberry Pi's, deploy/install.sh) has only the
sources, and this does nothing.
"""
from __future__ import annotations

import importlib.machinery
import importlib.util
import os
import sys
from pathlib import Path

COMPILED = ("sitl/plant.py", "sitl/thrusters.py", "sitl/environment.py", "sitl/battery.py",
            "sitl/power.py", "sitl/world.py", "sitl/sensors.py", "sitl/hil_port.py",
            "autopilot/scalars.py", "autopilot/messages.py", "autopilot/thruster_curve.py",
            "autopilot/allocation.py", "autopilot/thruster_health.py",
            "autopilot/core/motor_test.py", "autopilot/guidance/modes.py",
            "autopilot/guidance/trajectory.py", "autopilot/runtime.py", "autopilot/outputs/hil.py",
            "autopilot/estimation/state.py", "autopilot/estimation/ekf.py",
            "autopilot/estimation/sensor_health.py",
            "autopilot/control/base.py", "autopilot/control/dsmc.py",
            "autopilot/control/observer.py",
            "autopilot/core/battery.py", "autopilot/core/enclosure.py",
            "autopilot/core/nav_failsafes.py", "autopilot/core/vehicle.py",
            "autopilot/core/vehicle_core.py", "autopilot/core/ground_commands.py",
            "autopilot/protocol/frames.py",
            "autopilot/protocol/sitl_link.py", "campaign/lockstep.py",
            "autopilot/protocol/dronecan_fast.py", "autopilot/protocol/dronecan_codec.py",
            "autopilot/outputs/can.py", "autopilot/outputs/socketcand.py",
            "sitl/socketcand_hub.py", "sitl/esc_nodes.py",
            "autopilot/protocol/serial_frames.py", "autopilot/outputs/serial_link.py",
            "sitl/thruster_board.py", "sitl/thruster_ports.py", "sitl/lockstep.py",
            "autopilot/protocol/transport.py", "autopilot/links/sim_link.py",
            "autopilot/links/serial_sensor_link.py", "sitl/link.py")
PURE_ENV = "OSMC_ROV_PURE_PYTHON"
_ROOT = Path(__file__).resolve().parents[1]      # the folder holding autopilot/ and sitl/
_SOURCES = {path[:-3].replace("/", "."): _ROOT / path for path in COMPILED}


class _Sources:
    """A meta-path finder that imports the compiled modules from their .py files."""

    def find_spec(self, fullname: str, path=None, target=None):
        source = _SOURCES.get(fullname)
        return importlib.util.spec_from_file_location(fullname, source) if source else None


def _built(source: Path) -> Path | None:
    for suffix in importlib.machinery.EXTENSION_SUFFIXES:
        path = source.with_suffix(suffix)
        if path.exists():
            return path
    return None


def _use_sources() -> bool:
    if os.environ.get(PURE_ENV):
        return True
    built = {name: path for name, source in _SOURCES.items()
             if (path := _built(source)) is not None}
    if built and not any(_ROOT.glob("*__mypyc.*")):
        print("[osmc-rov] the compiled modules' shared library is missing (a partial build): "
              "the sources run", file=sys.stderr)
        return True           # the modules' small stubs import it: they cannot run without it
    if not (_ROOT / "setup.py").exists():
        return False          # an installed wheel: its files are not edited (nor their mtimes kept)
    stale = [name for name, path in built.items()
             if _SOURCES[name].stat().st_mtime > path.stat().st_mtime]
    if stale:
        print(f"[osmc-rov] {', '.join(stale)}: edited since compiled, so every compiled "
              f"module runs from its source (rebuild: pip install -e .)", file=sys.stderr)
    return bool(stale)


_finder: _Sources | None = None


def install() -> None:
    """Pick the form once per process, before any of the modules is imported."""
    global _finder
    if _finder is None and _use_sources():
        _finder = _Sources()
        sys.meta_path.insert(0, _finder)


def in_use() -> list[str]:
    """The modules this process runs compiled (empty: all from source)."""
    install()
    if _finder is not None:
        return []
    return [name for name, source in _SOURCES.items() if _built(source) is not None]
