"""``python -m optimizers.benchmark.suite_v3 --solvers``: new pool runs merged into the file.

The pool runs here are real searches at small budgets (``POOL`` set to them for the test):
the merge must replace the named solvers' runs, keep every other run with its date, move
the best known only when a new run beats it, and refuse what it cannot do.
"""

from __future__ import annotations

import dataclasses
import datetime

import pytest

import optimizers.benchmark.suite_v3 as suite_v3
from optimizers.benchmark.suite import BestKnown, load_suite
from optimizers.benchmark.suite_v2 import CheckFailed
from ua_env.rollouts.simulate import simulate

TODAY = datetime.date.today().isoformat()


def one_entry(sid: str):
    suite = load_suite(suite_v3.SUITE_V3)
    return dataclasses.replace(suite, entries=(suite[sid],))


def test_the_named_solvers_runs_are_replaced_and_the_others_kept(monkeypatch):
    monkeypatch.setattr(suite_v3, "POOL", (("ga", 300, (0, 1)), ("annealing", 5_000, (0,))))
    suite = one_entry("last-polygon")
    old = suite.entries[0].reference_pool
    merged, moved = suite_v3.merge_pool_runs(suite, ["ga"], log=lambda _: None, workers=1)
    assert moved == []
    entry = merged.entries[0]
    pool = entry.reference_pool
    runs = list(zip(pool.solvers, pool.budgets, pool.seeds, pool.run_dates(), strict=True))
    assert [r for r in runs if r[0] == "ga"] == [("ga", 300, 0, TODAY), ("ga", 300, 1, TODAY)]
    kept = [r for r in zip(old.solvers, old.budgets, old.seeds, old.run_dates(), strict=True)
            if r[0] != "ga"]  # fmt: skip
    assert [r for r in runs if r[0] != "ga"] == kept  # no other run was rerun: same dates
    # 300 evaluations do not beat mcts's certified plan: the best known and bound stay.
    assert entry.best_known == suite.entries[0].best_known
    assert entry.lower_bound == suite.entries[0].lower_bound
    assert suite_v3.failed_checks(entry) == []


def test_a_new_run_below_the_best_known_becomes_it(monkeypatch):
    monkeypatch.setattr(suite_v3, "POOL", (("receding", 1_000, (0,)),))
    suite = one_entry("last-crossing")
    entry = suite.entries[0]
    # The stored best known made worse than any goal-reaching plan, so the run beats it.
    worse = dataclasses.replace(entry.best_known, energy=entry.best_known.energy * 10)
    suite = dataclasses.replace(suite, entries=(dataclasses.replace(entry, best_known=worse),))
    merged, moved = suite_v3.merge_pool_runs(suite, ["receding"], log=lambda _: None, workers=1)
    assert moved == ["last-crossing"]  # the CLI computes its bound anew
    best = merged.entries[0].best_known
    assert (best.solver, best.budget, best.seed, best.date) == ("receding", 1_000, 0, TODAY)
    played = simulate(entry.scenario, best.sequence)
    assert played.reached_goal and played.energy == pytest.approx(best.energy, rel=1e-12)
    assert best.energy < worse.energy
    assert best.seeds == (0,)


def test_refused_merges_name_the_problem(monkeypatch):
    monkeypatch.setattr(suite_v3, "POOL", (("ga", 300, (0,)),))
    with pytest.raises(CheckFailed, match="not in POOL or not installed here: mcts"):
        suite_v3.merge_pool_runs(one_entry("last-polygon"), ["mcts"], workers=1)
    suite = one_entry("last-polygon")
    by_ga = dataclasses.replace(suite.entries[0].best_known, solver="ga")
    assert isinstance(by_ga, BestKnown)
    suite = dataclasses.replace(
        suite, entries=(dataclasses.replace(suite.entries[0], best_known=by_ga),)
    )
    with pytest.raises(CheckFailed, match="last-polygon: its best known is ga's"):
        suite_v3.merge_pool_runs(suite, ["ga"], workers=1)


def test_keep_stored_makes_only_the_runs_a_pool_lacks_on_the_named_scenarios(monkeypatch):
    """first-polygon-physical's best known is annealing's (5 000, seed 0): a merge that
    keeps the stored runs may add annealing seeds there, one that replaces them may not."""
    monkeypatch.setattr(suite_v3, "POOL", (("annealing", 5_000, (0,)),))
    monkeypatch.setattr(suite_v3, "EXTRA_POOL",
                        {"first-polygon-physical": (("annealing", 300, (1,)),)})  # fmt: skip
    full = load_suite(suite_v3.SUITE_V3)
    suite = dataclasses.replace(
        full, entries=(full["first-polygon-physical"], full["last-crossing"])
    )
    made = []
    merged, moved = suite_v3.merge_pool_runs(
        suite, ["annealing"], ids=["first-polygon-physical"], keep_stored=True,
        log=made.append, workers=1,
    )  # fmt: skip
    assert moved == [] and sum(" 300 seed 1:" in line for line in made) == 1
    assert not any(" 5000 seed 0:" in line for line in made)  # the stored run is not made again
    old, entry = full["first-polygon-physical"], merged["first-polygon-physical"]
    runs = list(zip(entry.reference_pool.solvers, entry.reference_pool.budgets,
                    entry.reference_pool.seeds, entry.reference_pool.run_dates(), strict=True))
    stored = list(zip(old.reference_pool.solvers, old.reference_pool.budgets,
                      old.reference_pool.seeds, old.reference_pool.run_dates(), strict=True))
    assert sorted(runs) == sorted(stored + [("annealing", 300, 1, TODAY)])  # fmt: skip
    assert entry.best_known.energy == old.best_known.energy  # certified: cannot move
    assert entry.best_known.seeds == (0, 1)  # the finder's seeds in the merged pool
    assert merged["last-crossing"] == full["last-crossing"]  # not named: untouched
    assert suite_v3.failed_checks(entry) == []
    with pytest.raises(CheckFailed, match="first-polygon-physical: its best known is annealing"):
        suite_v3.merge_pool_runs(suite, ["annealing"], ids=["first-polygon-physical"], workers=1)


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--bounds", "nosuch"], "--bounds: no scenario nosuch in ua-bench-v3.toml"),
        (["--solvers", ","], "--solvers: expected comma-separated names, got ','"),
        (["--solvers", "mcts", "--table"], "not allowed with argument"),
        (["--solvers", "optuna-tpe"], "not in POOL or not installed here: optuna-tpe"),
        (["--scenarios", "four-segment"], "--scenarios and --keep-stored go with --solvers"),
        (["--keep-stored"], "--scenarios and --keep-stored go with --solvers"),
        (["--solvers", "ga", "--scenarios", "nosuch"], "--scenarios: no scenario nosuch in"),
    ],
)
def test_bad_arguments_are_one_line_errors(argv, message, capsys):
    with pytest.raises(SystemExit) as stop:
        suite_v3.main(argv)
    err = capsys.readouterr().err
    assert stop.value.code == 2 and message in err and len(err.strip().splitlines()) == 1
