"""docs/architecture.md's rules, checked on the source: which folder may import which, where
MAVLink 2 is switched on, and the size limits (a module at most 500 lines, a function at most
80 outside the controllers' equations)."""
from __future__ import annotations

import ast
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PRODUCT = ("autopilot", "sitl", "gcs_scripts", "benchmarks", "config", "campaign")

SHARED_MODEL = ("autopilot.messages", "autopilot.model", "autopilot.thruster_curve",
                "autopilot.scalars", "autopilot.geodesy", "autopilot.hydrostatics")
STAGES = ("autopilot/estimation", "autopilot/guidance", "autopilot/control",
          "autopilot/allocation.py", "autopilot/thruster_health.py")
IO_LIBRARIES = ("pymavlink", "dronecan", "can", "serial", "socket", "select")
ABOVE_THE_CORE = ("autopilot.mavlink", "autopilot.outputs", "autopilot.protocol",
                  "autopilot.links", "autopilot.runtime", "autopilot.main", "autopilot.settings",
                  "autopilot.vehicle_config", "autopilot.tools")
# The controllers' equations, written as the paper writes them (one step of Eq. 25-38).
LONG_FUNCTIONS_ALLOWED = {("autopilot/control/dsmc.py", "step")}


def _sources(*where: str) -> list[Path]:
    out: list[Path] = []
    for w in where:
        p = ROOT / w
        out += [p] if p.suffix == ".py" else sorted(p.rglob("*.py"))
    return out


def _imports(path: Path) -> set[str]:
    """Every module ``path`` imports, absolute (``from . import x`` resolved against it)."""
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                package = path.relative_to(ROOT).with_suffix("").parts[:-node.level]
                base = ".".join(package + ((node.module,) if node.module else ()))
            else:
                base = node.module or ""
            names.add(base)
            names.update(f"{base}.{a.name}" for a in node.names)
    return names


def _within(name: str, prefixes) -> bool:
    return any(name == p or name.startswith(p + ".") for p in prefixes)


def _offending(where, forbidden, allowed=()) -> list[str]:
    return [f"{path.relative_to(ROOT)} imports {name}"
            for path in _sources(*where) for name in sorted(_imports(path))
            if _within(name, forbidden) and not _within(name, allowed)]


def test_sitl_takes_only_the_protocol_layer_and_the_shared_model_from_the_autopilot():
    allowed = ("autopilot.protocol",) + SHARED_MODEL
    assert _offending(["sitl"], ["autopilot"], allowed) == []


def test_nothing_of_the_product_below_it_imports_the_in_process_runner():
    assert _offending(["autopilot", "sitl", "gcs_scripts", "config"], ["campaign"]) == []


def test_ground_scripts_take_only_what_a_ground_station_shares_with_the_vehicle():
    allowed = SHARED_MODEL + ("autopilot.guidance", "autopilot.core.mission_items",
                              "autopilot.protocol.mavlink_dialect", "autopilot.protocol.signing")
    assert _offending(["gcs_scripts"], ["autopilot"], allowed) == []


@pytest.mark.parametrize("where", ["autopilot/core", *STAGES, *(
    m.replace(".", "/") + ".py" for m in SHARED_MODEL)])
def test_the_core_the_stages_and_the_shared_model_do_no_io(where):
    assert _offending([where], IO_LIBRARIES + ABOVE_THE_CORE) == []


@pytest.mark.parametrize("where", STAGES)
def test_pipeline_stages_do_not_reach_up_into_the_core(where):
    assert _offending([where], ["autopilot.core"]) == []


def test_the_mavlink_surface_knows_no_pipeline_stage_or_output():
    forbidden = ("autopilot.control", "autopilot.estimation", "autopilot.allocation",
                 "autopilot.outputs", "autopilot.runtime")
    assert _offending(["autopilot/mavlink"], forbidden) == []


def test_the_protocol_layer_and_the_shared_model_stand_alone():
    above = ("autopilot",)
    assert _offending(["autopilot/protocol"], above, ("autopilot.protocol",) + SHARED_MODEL) == []
    model_files = [m.replace(".", "/") + ".py" for m in SHARED_MODEL]
    assert _offending(model_files, above, SHARED_MODEL) == []


def test_mavlink2_is_switched_on_in_one_place():
    setters = [str(p.relative_to(ROOT)) for p in _sources(*PRODUCT)
               if "MAVLINK20" in p.read_text()]
    assert setters == ["autopilot/protocol/mavlink_dialect.py"]


def test_no_module_over_500_lines_and_no_function_over_80():
    too_long = []
    for path in _sources(*PRODUCT):
        rel = str(path.relative_to(ROOT))
        text = path.read_text()
        if text.count("\n") > 500:
            too_long.append(f"{rel}: {text.count(chr(10))} lines")
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                n = node.end_lineno - node.lineno + 1
                if n > 80 and (rel, node.name) not in LONG_FUNCTIONS_ALLOWED:
                    too_long.append(f"{rel}:{node.lineno} {node.name}(): {n} lines")
    assert too_long == []


def test_the_checks_see_a_broken_rule(tmp_path, monkeypatch):
    """The rules above would fail on a module that breaks them (they are not vacuous)."""
    bad = tmp_path / "sitl"
    bad.mkdir()
    (bad / "x.py").write_text("from autopilot.control import make_controller\nimport socket\n")
    monkeypatch.setattr(sys.modules[__name__], "ROOT", tmp_path)
    assert _offending(["sitl"], ["autopilot"], SHARED_MODEL) == [
        "sitl/x.py imports autopilot.control", "sitl/x.py imports autopilot.control.make_controller"]
    assert _offending(["sitl"], IO_LIBRARIES) == ["sitl/x.py imports socket"]
