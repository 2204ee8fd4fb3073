"""The held-out and validation layouts of the random-layout env: every one has a stored plan
that reaches the goal, the sets are exactly the seeds the feasibility check found so, and
the check gives the stored records again."""

from __future__ import annotations

import numpy as np
import pytest

from optimizers.benchmark.layout_feasibility import (
    FIRST_SEED,
    SEARCHES,
    check_layout,
    feasibility_path,
    load_feasibility,
    main,
)
from optimizers.benchmark.suite import HELDOUT_SUITE, load_suite
from optimizers.solvers.ppo.settings import VALIDATION_LAYOUT_SEEDS
from ua_env.rollouts.batch import simulate_batch
from ua_env.scenarios.layouts import HELDOUT_LAYOUT_SEEDS_V2, seeded_layout
from ua_env.scenarios.scenario import load_scenario

PAPER = load_scenario("paper")
SETS = {"heldout": HELDOUT_LAYOUT_SEEDS_V2, "validation": VALIDATION_LAYOUT_SEEDS}


def _replay(seeds, check):
    layouts = [seeded_layout(PAPER, s) for s in seeds]
    return simulate_batch(layouts, np.array([check[s].sequence for s in seeds]))


@pytest.mark.parametrize("set_name", sorted(SETS))
def test_every_layout_of_the_set_has_a_stored_plan_that_reaches_the_goal(set_name):
    check = load_feasibility(set_name)
    seeds = SETS[set_name]
    assert len(seeds) == check.size == 100
    result = _replay(seeds, check)
    missed = [s for s, ok in zip(seeds, result.reached_goal, strict=True) if not ok]
    assert not missed
    np.testing.assert_allclose(result.energy, [check[s].energy for s in seeds], rtol=1e-9)
    np.testing.assert_allclose(result.final_error, [check[s].final_error for s in seeds],
                               rtol=1e-9)  # fmt: skip
    assert (result.final_error <= PAPER.goal_tolerance).all()


@pytest.mark.parametrize("set_name", sorted(SETS))
def test_the_set_is_exactly_the_seeds_the_check_found_feasible(set_name):
    """The check ran from the set's first seed upward, without a gap, until 100 were
    feasible; the set is those 100, and every seed it skips is one the check marked
    infeasible after trying every search, whose best plan indeed misses the goal."""
    check = load_feasibility(set_name)
    seeds = SETS[set_name]
    checked = [r.seed for r in check.records]
    assert checked == list(range(FIRST_SEED[set_name], checked[-1] + 1))
    assert seeds == check.feasible_seeds() == tuple(r.seed for r in check.records if r.reached)
    assert checked[-1] == seeds[-1]  # the check stopped at the 100th feasible seed
    skipped = sorted(set(checked) - set(seeds))
    assert skipped == [r.seed for r in check.records if not r.reached]
    for seed in skipped:
        assert check[seed].tried == tuple(solver for solver, _, _ in SEARCHES)
    if skipped:
        assert not _replay(skipped, check).reached_goal.any()
    for record in check.records:
        if record.reached:  # the search stopped at the first solver that reached the goal
            assert record.tried[-1] == record.solver


def test_the_heldout_suite_holds_the_set():
    suite = load_suite(HELDOUT_SUITE)
    assert HELDOUT_SUITE == "ua-heldout-v2"
    assert tuple(e.seed for e in suite.entries) == HELDOUT_LAYOUT_SEEDS_V2


def test_the_check_gives_the_stored_record_again(tmp_path):
    """One layout checked afresh by the command: the packaged record, plan and all (the
    searches are seeded); a second run keeps the file's record and searches nothing."""
    out = tmp_path / "check.json"
    assert main(["--set", "heldout", "--size", "1", "--out", str(out)]) == 0
    fresh = load_feasibility(out)
    stored = load_feasibility("heldout")[FIRST_SEED["heldout"]]
    assert fresh.feasible_seeds() == (FIRST_SEED["heldout"],)
    record = fresh.records[0]
    assert record.reached and record.solver == stored.solver == "receding"
    assert record.sequence == stored.sequence
    assert record.energy == pytest.approx(stored.energy, rel=1e-12)
    assert fresh.made["searches"] == [list(s) for s in SEARCHES]
    again = load_feasibility(out)
    main(["--set", "heldout", "--size", "1", "--out", str(out)])
    assert load_feasibility(out).records == again.records


def test_a_layout_no_search_reaches_is_recorded_with_its_best_plan():
    seed = FIRST_SEED["heldout"]
    record = check_layout(seeded_layout(PAPER, seed), seed, searches=(("constant", 3, 0),))
    assert not record.reached and record.tried == ("constant",)
    assert record.final_error > PAPER.goal_tolerance
    replay = simulate_batch(seeded_layout(PAPER, seed), np.array([record.sequence]))
    assert replay.energy[0] == pytest.approx(record.energy, rel=1e-12)


def test_the_packaged_files_are_where_the_loader_looks():
    for set_name in SETS:
        assert feasibility_path(set_name).is_file()
        assert load_feasibility(set_name).set_name == set_name
