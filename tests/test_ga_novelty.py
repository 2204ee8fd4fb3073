"""The GA's ``novel_offspring`` setting: a generation's children are sequences not scored
before, so a converged population still spends a generation's worth of new evaluations."""

from __future__ import annotations

import random

import numpy as np
import pytest
from helpers_solvers import paper_k6

from optimizers.solvers.base import Problem
from optimizers.solvers.ga import PAPER_SETTINGS, GeneticAlgorithm
from optimizers.solvers.ga_operators import make_novel

#: A plain GA (no descents, no restarts, no failed prefixes answered from memory), so that
#: a generation's cost is its new children's.
PLAIN = dict(population=10, generations=12, local_search=False, restart_after=None,
             failed_prefixes=False)  # fmt: skip


def _spent_per_generation(result) -> list[int]:
    book = result.extra["logbook"]
    return [b["evaluations"] - a["evaluations"] for a, b in zip(book, book[1:], strict=False)]


def test_every_generation_scores_only_new_sequences():
    """K = 6, P = 3 (729 sequences): without the setting the population converges and a
    generation repeats sequences scored before (free); with it every child is new, so each
    generation costs exactly ``population - elites`` evaluations."""
    plain = GeneticAlgorithm(**PLAIN, novel_offspring=False).solve(paper_k6(), seed=4)
    novel = GeneticAlgorithm(**PLAIN, novel_offspring=True).solve(paper_k6(), seed=4)
    children = PLAIN["population"] - 2
    assert min(_spent_per_generation(plain)) < children
    assert _spent_per_generation(novel) == [children] * PLAIN["generations"]


def test_make_novel_leaves_no_scored_or_repeated_child():
    ga = GeneticAlgorithm(**PLAIN, novel_offspring=True)
    rng = random.Random(0)
    problem = Problem(paper_k6(), 729, True, np.random.default_rng(0), rng)
    toolbox = ga._toolbox(problem, rng)
    parents = ga._fresh(toolbox, problem, rng, 10)
    ga._evaluate(problem, parents)
    children = [toolbox.clone(parents[0]) for _ in range(8)]  # all eight a scored sequence
    make_novel(toolbox.mutate, problem, children)
    keys = {tuple(child) for child in children}
    assert len(keys) == 8
    assert not any(problem.is_scored(child) for child in children)
    assert not any(child.fitness.valid for child in children)


def test_novel_offspring_is_deterministic_per_seed_and_within_budget():
    settings = dict(population=20, generations=30, restart_after=2, novel_offspring=True)
    first = GeneticAlgorithm(**settings).solve("paper", seed=5, budget=900)
    second = GeneticAlgorithm(**settings).solve("paper", seed=5, budget=900)
    np.testing.assert_array_equal(first.sequence, second.sequence)
    assert first.history == second.history and first.extra == second.extra
    assert first.evaluations <= 900
    assert first.extra["settings"]["novel_offspring"] is True


def test_off_and_on_are_different_runs_each_repeatable():
    """The setting changes the run; each is a pure function of its seed. The paper's GA
    keeps it off (off draws nothing: checked against the GA before the setting, once)."""
    assert PAPER_SETTINGS["novel_offspring"] is False
    off = GeneticAlgorithm(**PLAIN, novel_offspring=False).solve(paper_k6(), seed=4)
    on = GeneticAlgorithm(**PLAIN, novel_offspring=True).solve(paper_k6(), seed=4)
    assert off.history != on.history
    again = GeneticAlgorithm(**PLAIN, novel_offspring=False).solve(paper_k6(), seed=4)
    assert off.history == again.history and off.extra == again.extra


def test_mutated_genes_sets_the_per_gene_rate():
    """``mutated_genes`` m is the rate m / K: on the paper scenario (K = 20) m = 4 runs as
    ``gene_mutation_rate=0.2`` does, and differs from the paper's m = 2."""
    settings = dict(population=10, generations=8, local_search=False)
    four = GeneticAlgorithm(**settings, mutated_genes=4).solve("paper", seed=2, budget=400)
    rate = GeneticAlgorithm(**settings, gene_mutation_rate=0.2).solve("paper", seed=2, budget=400)
    two = GeneticAlgorithm(**settings, mutated_genes=2).solve("paper", seed=2, budget=400)
    assert four.history == rate.history
    assert four.history != two.history
    for bad in (0, -1.0, "4", float("nan")):
        with pytest.raises(ValueError, match="mutated_genes"):
            GeneticAlgorithm(mutated_genes=bad)


def test_new_children_and_four_genes_reach_the_goal_of_four_segment_where_two_do_not():
    """``four-segment`` of ``ua-bench-v3`` at the board's budget, validation seed 110 (not a
    board seed): with 2 genes a mutation and repeats allowed the population converges in
    the miss band (0.18 rad off); with 4 genes and only new children it reaches the goal.
    About 10-20 s on a quiet machine."""
    from optimizers.benchmark.suite import load_suite

    scenario = load_suite("ua-bench-v3")["four-segment"].scenario
    before = GeneticAlgorithm(mutated_genes=2, novel_offspring=False)
    old = before.solve(scenario, seed=110, budget=5_000)
    assert old.rollout.completed and not old.rollout.reached_goal
    new = GeneticAlgorithm(mutated_genes=4, novel_offspring=True)
    ours = new.solve(scenario, seed=110, budget=5_000)
    assert ours.rollout.reached_goal and ours.evaluations <= 5_000
