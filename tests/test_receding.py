"""The receding-horizon solver: its horizon rule, its neighbourhood, and its targets
against the GA (docs/solvers.md, "receding") on the paper scenario and on paper-k50."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from helpers_solvers import paper_k6, paper_k6_enumerated

from optimizers import get_solver
from optimizers.benchmark.branch_and_bound import sequences_within
from optimizers.solvers.receding import RecedingHorizon, neighbours
from ua_env import load_scenario

#: The best E of the paper's GA (population 100, 300 generations) over seeds 0-5.
GA_BEST = {"paper": 6680334.13, "paper-k50": 4767480.95}


@pytest.mark.parametrize(
    ("settings", "k", "expected"),
    [
        ({}, 20, 2),  # paper: 2 * 3 * 20 * 9 = 1 080 <= 1 250
        ({}, 50, 1),  # paper-k50: 2 * 3 * 50 * 9 = 2 700 > 1 250
        ({}, 6, 3),  # paper-k6: 2 * 3 * 6 * 27 = 972
        ({"pass_budget": 100_000}, 6, 6),  # never longer than the sequence
        ({"horizon": 4}, 50, 4),  # an explicit horizon wins
    ],
)
def test_horizon_rule(settings, k, expected):
    assert RecedingHorizon(**settings).horizon_for(k, 3) == expected


def test_horizon_rule_ends_with_one_controller():
    assert RecedingHorizon().horizon_for(5, 1) == 5


@pytest.mark.parametrize(
    "settings",
    [{"shift": -1}, {"batch_size": 0}, {"horizon": 0}, {"pass_budget": 0}, {"kick": True}],
)
def test_bad_settings_are_refused(settings):
    with pytest.raises(ValueError, match=next(iter(settings))):
        RecedingHorizon(**settings)


def test_neighbourhood_holds_changes_blocks_and_shifts():
    current = np.array([0, 1, 2, 0, 1, 2])  # paper_k6: K = 6, P = 3
    moves = {tuple(row) for row in neighbours(current, 3, block=2, shift=2)}
    assert (2, 1, 2, 0, 1, 2) in moves  # a single gene
    assert (0, 0, 0, 0, 1, 2) in moves  # a block of two
    assert (0, 2, 2, 0, 1, 2) in moves  # gene 2 one interval earlier
    assert (0, 0, 1, 0, 1, 2) in moves  # genes 0-1 one interval later
    assert (0, 2, 0, 0, 1, 2) in moves  # genes 2-3 one interval earlier
    assert tuple(current) not in moves
    singles = {tuple(r) for r in neighbours(current, 3, block=1, shift=0)}
    assert len(singles) == 6 * 2


def test_finds_the_optimum_of_the_enumerated_scenario():
    sequences, scores = paper_k6_enumerated()
    result = get_solver("receding").solve(paper_k6(), budget=300, seed=0)
    assert result.evaluations <= 300
    assert result.score == pytest.approx(scores.min())


def lenient(name):
    """The scenario with every completed rollout counted as reaching the goal: the score
    the targets below were set on (before 2026-12), so they still measure the search."""
    return dataclasses.replace(load_scenario(name), goal_tolerance=math.inf)


def test_reaches_the_certified_optimum_of_the_paper_scenario():
    """Exact branch and bound just above the GA's best E on paper: one sequence is within,
    so it is the optimum, and receding finds exactly it (in 525 evaluations when every
    completed rollout counts). It reaches the goal (0.0058 rad), so it is also the
    optimum of the goal-reaching plans; with the goal required, the search ranks every
    goal-reaching plan above the cheaper misses it used to pass through, and needs more
    evaluations: at 5 000 every seed ends at a goal-reaching plan within 1.5 % of it."""
    certified = sequences_within("paper", GA_BEST["paper"] + 1.0)
    assert certified.sequences.shape == (1, 20)
    assert certified.energies[0] == pytest.approx(GA_BEST["paper"], abs=5e-3)
    result = get_solver("receding").solve(lenient("paper"), budget=600, seed=0)
    assert np.array_equal(result.sequence, certified.sequences[0])
    assert result.score == certified.energies[0]
    for seed in range(3):
        strict = get_solver("receding").solve("paper", budget=5_000, seed=seed)
        assert strict.rollout.reached_goal
        assert certified.energies[0] <= strict.score <= 1.015 * certified.energies[0]


def test_spends_the_whole_budget_and_repeats_exactly():
    first = get_solver("receding").solve("paper", budget=1_500, seed=3)
    again = get_solver("receding").solve("paper", budget=1_500, seed=3)
    assert first.evaluations == 1_500
    assert np.array_equal(first.sequence, again.sequence)
    assert first.history == again.history


@pytest.mark.slow  # ~1 min: 5 runs of 5 000 evaluations on K = 50
def test_paper_targets_against_the_ga():
    """On paper, the GA's best within a fifth of the GA's 4 300 evaluations; on
    paper-k50, below the GA's best with the default budget, every seed (the targets were
    set when every completed rollout counted: :func:`lenient`)."""
    for seed in range(3):
        result = get_solver("receding").solve(lenient("paper"), seed=seed)
        reached = next(e for e, best in result.history if best <= GA_BEST["paper"] + 1e-2)
        assert reached <= 4_300 // 5
    for seed in range(5):
        result = get_solver("receding").solve(lenient("paper-k50"), seed=seed)
        assert result.evaluations <= 5_000
        assert result.score < GA_BEST["paper-k50"]
