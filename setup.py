"""The build's one step beyond pyproject.toml: the modules that run every tick compiled with
mypyc.

The modules ``config.compiled.COMPILED`` run at the physics rate (the simulator's plant,
thrusters, current, sensors: 1 kHz) or at the control rate (the estimator, controller, link
codec: 200 Hz) in every SITL run, campaign run and test. mypyc (part of mypy) compiles the
same Python source, its type hints making the floats native; the arithmetic is the same IEEE
double operations in the same order, and ``-ffp-contract=off`` keeps the C compiler from fusing
a multiply and an add (which an FMA-capable target such as the Raspberry Pi's would otherwise
do), so a compiled run gives the interpreted run's numbers to the last bit
(tests/test_compiled.py).

Nothing is lost without a compiler: every extension is optional, a failed mypyc step falls back
to the plain modules with a warning, and ``OSMC_ROV_PURE_PYTHON=1`` skips compiling (the
Raspberry Pi's install, deploy/install.sh) and, at run time, the compiled modules
(config/compiled.py).
"""
import os
import sys
from pathlib import Path

from setuptools import setup

sys.path.insert(0, str(Path(__file__).resolve().parent))
from config.compiled import COMPILED, PURE_ENV  # noqa: E402 (beside what picks the form)


def compiled_modules() -> list:
    if os.environ.get(PURE_ENV):
        return []
    try:
        from mypyc.build import mypycify
        extensions = mypycify(["--ignore-missing-imports", "--follow-imports=silent",
                               *COMPILED], opt_level="3")
    except (Exception, SystemExit) as exc:   # mypyc exits on a type error: build plain modules
        print(f"osmc-rov: not compiling ({exc}); the plain modules are used",
              file=sys.stderr)
        return []
    for ext in extensions:
        if "-ffp-contract=off" not in ext.extra_compile_args:   # mypyc shares one list
            ext.extra_compile_args.append("-ffp-contract=off")
        ext.optional = True                  # no compiler: the plain module is imported
    return extensions


setup(ext_modules=compiled_modules())
