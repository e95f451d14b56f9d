"""autopilot/messages.py: each message's hand-written ``__init__`` (compiled to native code)
takes its dataclass fields, in their order and with their defaults, and stores each of them,
in the form this install runs and in the plain sources."""
import ast
import json
import os
import subprocess
import sys

from sitl_helpers import ROOT

SOURCE = ROOT / "autopilot" / "messages.py"

CHILD = r"""
import json, sys
from autopilot import messages

def value(kind, k):
    # a value of the field's type, different for each field k
    kind = kind.replace(" | None", "")
    if kind == "VehicleState":
        return messages.VehicleState((k, k, k, k), (0.0,) * 4, (0.0,) * 4)
    if kind in ("Vec3", "Vec4"):
        return tuple(k + 0.5 * i for i in range(3 if kind == "Vec3" else 4))
    return {"float": k + 0.25, "int": k, "bool": k % 2 == 1, "str": f"s{k}"}[kind]

out = {}
for name, fields in json.loads(sys.argv[1]).items():
    values = [value(kind, k) for k, (_, kind, _) in enumerate(fields)]
    obj = getattr(messages, name)(*values)
    out[name] = [getattr(obj, field) for field, _, _ in fields] == values
print(json.dumps(out))
"""


def _dataclasses() -> dict[str, ast.ClassDef]:
    tree = ast.parse(SOURCE.read_text())
    return {node.name: node for node in tree.body if isinstance(node, ast.ClassDef)
            and any("dataclass" in ast.unparse(d) for d in node.decorator_list)}


def _fields(cls: ast.ClassDef) -> list[tuple[str, str, str | None]]:
    """(name, annotation, default) of each field, in order."""
    return [(n.target.id, ast.unparse(n.annotation), n.value and ast.unparse(n.value))
            for n in cls.body if isinstance(n, ast.AnnAssign)]


def test_every_init_takes_the_fields_in_order_with_their_defaults():
    classes = _dataclasses()
    assert len(classes) >= 12
    for name, cls in classes.items():
        init, = [n for n in cls.body if isinstance(n, ast.FunctionDef) and n.name == "__init__"]
        args = init.args.args[1:]
        defaults = [None] * (len(args) - len(init.args.defaults)) + \
            [ast.unparse(d) for d in init.args.defaults]
        assert [(a.arg, ast.unparse(a.annotation), d) for a, d in zip(args, defaults)] == \
            _fields(cls), name


def test_every_init_stores_each_field_compiled_and_plain():
    kinds = json.dumps({name: _fields(cls) for name, cls in _dataclasses().items()})
    for pure in ("", "1"):
        env = {**os.environ, "OSMC_ROV_PURE_PYTHON": pure}
        out = subprocess.run([sys.executable, "-c", CHILD, kinds], cwd=ROOT, env=env,
                             check=True, capture_output=True, text=True, timeout=120).stdout
        stored = json.loads(out)
        assert len(stored) >= 12 and all(stored.values()), (pure, stored)
