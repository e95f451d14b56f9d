"""Same seed, same result; another seed, another current realisation."""
import dataclasses

import numpy as np

from benchmarks.closed_loop import simulate
from sitl.scenario import load_scenario


def test_same_seed_same_run_and_seed_matters():
    base = dataclasses.replace(load_scenario("paper_helix"), duration_s=3.0)
    a = simulate(base, "OSMC").data
    b = simulate(base, "OSMC").data
    c = simulate(dataclasses.replace(base, seed=base.seed + 1), "OSMC").data
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a[:, 17], c[:, 17])   # vc_n: the Gauss-Markov part differs
