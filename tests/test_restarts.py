"""Restarts of ``annealing`` and ``mcts`` (:mod:`optimizers.solvers.restarts`), and the
resolved settings every leaderboard row stores.

A run with ``restarts`` = R shares its budget between R + 1 rounds, each a fresh search of
its own share; with ``stall_restart`` = S a round also ends once its best has not improved
for S evaluations (nevergrad's ``restart_after``, tests/test_nevergrad_solver.py).
Checked: a seed repeats a run and another seed gives another; the budget is
spent and never exceeded, whatever R; the first round of a run with restarts *is* a run
without them at that round's share (so ``restarts = 0`` is one round of the whole budget,
the search as it was before restarts existed); later rounds start elsewhere. Rows of
``ua-leaderboard`` store ``resolved_settings`` (defaults included), and rows written before
it (``settings: {}`` alone) still load.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from optimizers import get_solver
from optimizers.benchmark.leaderboard.jobs import Job, run_job
from optimizers.benchmark.leaderboard.row_checks import forged_rows, row_problem
from optimizers.benchmark.leaderboard.store import ResultsLog
from optimizers.benchmark.suite import load_suite
from optimizers.benchmark.suite_v2 import SUITE_V2

SUITE = load_suite(SUITE_V2)
PASSAGE = SUITE["last-passage"]
SOLVERS = ["annealing", "mcts"]


def rounds_only(name, **settings):
    """The solver ``name`` with ``settings``, its rounds alone: ``mcts`` without the polish
    it runs after its trees by default (tests/test_polish.py)."""
    return get_solver(name, **({"polish": 0} if name == "mcts" else {}), **settings)


@pytest.mark.parametrize("name", SOLVERS)
def test_the_first_round_is_a_run_without_restarts_at_its_share(name):
    """Round 0 of R = 2 over 360 evaluations is, step for step, a run with R = 0 over
    its share of 120: the same rng draws, the same batches, the same history."""
    alone = rounds_only(name, restarts=0).solve(PASSAGE.scenario, budget=120, seed=5)
    shared = rounds_only(name, restarts=2).solve(PASSAGE.scenario, budget=360, seed=5)
    assert alone.evaluations == 120 and shared.evaluations == 360
    assert shared.history[: len(alone.history)] == alone.history
    assert shared.history[len(alone.history)][0] > 120  # then the next round's batches
    rounds = "chains" if name == "annealing" else "trees"
    assert alone.extra[rounds] == 1 and shared.extra[rounds] == 3


@pytest.mark.parametrize("name", SOLVERS)
def test_a_seed_repeats_a_run_with_restarts_and_another_seed_diverges(name):
    first = rounds_only(name, restarts=2).solve(PASSAGE.scenario, budget=240, seed=3)
    again = rounds_only(name, restarts=2).solve(PASSAGE.scenario, budget=240, seed=3)
    np.testing.assert_array_equal(first.sequence, again.sequence)
    assert first.history == again.history and first.extra == again.extra
    other = rounds_only(name, restarts=2).solve(PASSAGE.scenario, budget=240, seed=4)
    assert other.history != first.history


@pytest.mark.parametrize("name", SOLVERS)
@pytest.mark.parametrize(("budget", "restarts"), [(1, 3), (7, 3), (101, 4), (300, 1)])
def test_the_budget_is_spent_and_never_exceeded(name, budget, restarts):
    seen = []
    result = rounds_only(name, restarts=restarts).solve(
        PASSAGE.scenario, budget=budget, seed=0, callback=lambda p: seen.append(p.evaluations)
    )
    assert result.evaluations == budget and max(seen) == budget
    assert result.stopped_by == "budget"
    assert result.score == result.history[-1][1] == min(s for _, s in result.history)


def test_a_round_that_stalls_ends_and_the_next_has_all_that_is_left():
    """With ``stall_after`` (nevergrad's restarts) a round is over once that many
    evaluations in a row did not better its best; a round that stalls is followed by one of
    everything left, and the budget is spent exactly. Random sequences, two at a time; the
    stall is tracked here independently of the round."""
    import random

    from optimizers.solvers.base import Problem
    from optimizers.solvers.restarts import rounds

    problem = Problem(PASSAGE.scenario, 150, True, np.random.default_rng(0), random.Random(0))
    draws = np.random.default_rng(1)
    stalled_rounds = 0
    for run in rounds(problem, 0, stall_after=12):
        assert run.remaining == problem.remaining  # each round has all that is left
        best, stale = float("inf"), 0
        while run.remaining > 0:
            before = problem.evaluations
            pair = draws.integers(0, problem.n_controllers, size=(2, problem.n_intervals))
            scores = run.evaluate(pair)
            best, stale = (
                (float(scores.min()), 0) if scores.min() < best
                else (best, stale + problem.evaluations - before)
            )  # fmt: skip
            assert run.best_score == best and run.stale == stale
            assert run.stalled == (stale >= 12)
        stalled_rounds += run.stalled
    assert problem.evaluations == 150 and stalled_rounds >= 2
    # Without stall_after: one round of the whole budget, as before.
    problem = Problem(PASSAGE.scenario, 30, True, np.random.default_rng(0), random.Random(0))
    assert [r.remaining for r in rounds(problem, 0)] == [30]


@pytest.mark.parametrize("name", SOLVERS)
def test_a_restart_starts_elsewhere(name):
    """The later rounds are not pulled back to the first one's best: with R = 3 each
    round ends at a best of its own, and the result is the best of them."""
    result = rounds_only(name, restarts=3).solve(PASSAGE.scenario, budget=400, seed=1)
    bests = result.extra["round_bests"]
    assert len(bests) == 4 and min(bests) == result.score
    assert len(set(bests)) > 1, bests


@pytest.mark.parametrize("name", SOLVERS)
def test_stall_restart_starts_a_new_round_once_the_best_stalls(name):
    """``stall_restart`` = S: a chain or tree whose best has not improved for S
    evaluations ends and another starts on what is left; seeded, the budget spent exactly;
    the run is the plain one until the first stall (off, None, is the default search)."""
    key = "chains" if name == "annealing" else "trees"
    plain = rounds_only(name).solve(PASSAGE.scenario, budget=300, seed=1)
    stall = rounds_only(name, stall_restart=30).solve(PASSAGE.scenario, budget=300, seed=1)
    again = rounds_only(name, stall_restart=30).solve(PASSAGE.scenario, budget=300, seed=1)
    assert rounds_only(name).stall_restart is None and plain.extra[key] == 1
    assert stall.extra[key] >= 2 and stall.evaluations == 300 and stall.stopped_by == "budget"
    np.testing.assert_array_equal(stall.sequence, again.sequence)
    assert stall.history == again.history and stall.extra == again.extra
    assert stall.history[0] == plain.history[0] and stall.history != plain.history
    assert stall.score == min(stall.extra["round_bests"]) == stall.history[-1][1]


def test_bad_restarts_are_one_line_errors():
    for name in SOLVERS:
        for setting in ("restarts", "stall_restart"):
            for bad in (-1, 1.5, "2", True) if setting == "restarts" else (0, 2.5, "9"):
                with pytest.raises(ValueError, match=setting) as info:
                    get_solver(name, **{setting: bad})
                assert "\n" not in str(info.value)


def _job(solver, settings, budget=40):
    return Job(
        solver=solver, scenario_id="last-passage", scenario=PASSAGE.scenario, seed=0,
        budget=budget, settings=settings, suite=SUITE.name, suite_version=SUITE.version,
    )  # fmt: skip


def test_a_row_stores_the_resolved_settings_and_an_old_row_still_loads(tmp_path):
    defaults = run_job(_job("annealing", {}))
    chosen = run_job(_job("annealing", {"restarts": 2, "block": 3}))
    assert defaults["settings"] == {} and chosen["settings"] == {"restarts": 2, "block": 3}
    resolved = get_solver("annealing")
    assert defaults["resolved_settings"]["restarts"] == resolved.restarts
    assert defaults["resolved_settings"]["move_weights"] == list(resolved.move_weights)
    assert chosen["resolved_settings"] == {**defaults["resolved_settings"], "restarts": 2,
                                           "block": 3}  # fmt: skip
    ga = run_job(_job("ga", {}, budget=60))
    assert ga["resolved_settings"] == get_solver("ga").settings()
    old = {k: v for k, v in defaults.items() if k != "resolved_settings"}
    path = tmp_path / "results.jsonl"
    path.write_text("".join(json.dumps(r) + "\n" for r in (old, chosen, ga)))
    log = ResultsLog(path)
    read = list(log.read().values())
    assert log.skipped == [] and len(read) == 3
    assert all(row_problem(r) is None for r in read)
    digests = {"last-passage": (defaults["scenario_digest"], PASSAGE.scenario)}
    assert forged_rows(read, digests) == []
    assert "resolved_settings" in row_problem(dict(chosen, resolved_settings="defaults"))
