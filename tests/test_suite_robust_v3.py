"""The sweep track ``ua-robust-v3``: v2's entries and levels with ten repeats of every noisy
level, its stored file what the builder makes, and its first three repeats v2's runs (the
same noise streams: v3 adds streams, it does not redraw them). Its ``--table`` is tested
beside v2's in ``test_suite_robust_v2.py``."""

from __future__ import annotations

import numpy as np

from optimizers.benchmark import suite_robust_v2 as v2
from optimizers.benchmark import suite_robust_v3 as v3
from optimizers.benchmark.suite import load_suite
from ua_env.rollouts.robustness_sweep import CRITERIA

V2 = load_suite(v2.SUITE_SWEEP)
V3 = load_suite(v3.SUITE_SWEEP)
NOISY = ("velocity_noise", "torque_noise", "perturbation")
#: The plan of the nominal ga and receding on middle-circle-physical (docs/robustness.md).
NOMINAL_PLAN = [int(c) for c in "21222222222221221221"]


def test_the_file_is_v2_with_ten_repeats_of_each_noisy_level():
    assert V3.name == "ua-robust-v3" and v2.is_sweep(V3)
    assert v3.build_sweep_suite() == V3  # the stored file is what the builder makes
    assert V3.ids() == V2.ids()
    for old, new in zip(V2.entries, V3.entries, strict=True):
        assert new.scenario == old.scenario and new.best_known == old.best_known
        assert new.sweep.seed == old.sweep.seed and new.sweep.levels == old.sweep.levels
        assert new.sweep.criteria == CRITERIA
        for c in CRITERIA:
            expected = 10 if c in NOISY else 1
            assert new.sweep.repeats[c] == expected, c
            assert old.sweep.repeats[c] == (3 if c in NOISY else 1)


def test_the_first_three_repeats_are_v2s_runs():
    entry_v2, entry_v3 = V2["middle-circle-physical"], V3["middle-circle-physical"]
    old = v2.run_sweep(entry_v2.scenario, entry_v2.sweep, NOMINAL_PLAN)
    new = v2.run_sweep(entry_v3.scenario, entry_v3.sweep, NOMINAL_PLAN)
    for c in CRITERIA:
        a, b = old.criteria[c].success, new.criteria[c].success
        assert b.shape[2] == entry_v3.sweep.repeats[c]
        np.testing.assert_array_equal(b[..., : a.shape[2]], a, err_msg=c)
    # Seven more streams a level change what a level says: on v2's three streams this
    # plan passes every pulse level, on ten it passes one (8, 5 and 4 of 10 reach the goal).
    assert old.scores["perturbation"] == 1.0
    assert new.criteria["perturbation"].success.sum(axis=2).tolist() == [[8, 5, 4]]
    assert new.scores["perturbation"] == 1 / 3
