"""The baselines ``annealing``, ``mcts`` and ``optuna-tpe`` (docs/solvers.md).

Each is checked for what every solver promises (a seed repeats a run; the budget is never
exceeded and the result is the replay of the best sequence scored; bad settings are
one-line ValueErrors), and for behaviour against known optima: the exhaustively enumerated
paper scenario at K = 6 (helpers_solvers.paper_k6) and ua-bench-v2's ``last-passage``
(K = 20, certified optimum stored as its lower bound, random search 6-10 % above it at
5 000 evaluations, its ``random_search`` record).
"""

from __future__ import annotations

import numpy as np
import pytest
from helpers_solvers import paper_k6, paper_k6_enumerated

from optimizers import get_solver
from optimizers.benchmark.suite import load_suite
from optimizers.benchmark.suite_v2 import SUITE_V2
from ua_env import simulate

NEW = ["annealing", "mcts", "optuna-tpe"]
SUITE = load_suite(SUITE_V2)
PASSAGE = SUITE["last-passage"]


def solver(name, **settings):
    if name == "optuna-tpe":
        pytest.importorskip("optuna", reason="optuna-tpe needs the `blackbox` extra")
    return get_solver(name, **settings)


def test_the_new_baselines_are_registered():
    from optimizers import available_solvers

    assert set(NEW) <= set(available_solvers())


@pytest.mark.parametrize("name", NEW)
def test_a_seed_repeats_the_run(name):
    first = solver(name).solve(PASSAGE.scenario, budget=150, seed=3)
    again = solver(name).solve(PASSAGE.scenario, budget=150, seed=3)
    np.testing.assert_array_equal(first.sequence, again.sequence)
    assert first.history == again.history and first.extra == again.extra
    other = solver(name).solve(PASSAGE.scenario, budget=150, seed=4)
    assert other.history != first.history  # the seed matters


@pytest.mark.parametrize("name", NEW)
@pytest.mark.parametrize("budget", [1, 7, 101])
def test_the_budget_is_respected_and_the_best_is_the_replay(name, budget):
    seen = []
    result = solver(name).solve(
        PASSAGE.scenario, budget=budget, seed=0, callback=lambda p: seen.append(p.evaluations)
    )
    assert 1 <= result.evaluations <= budget and max(seen) == result.evaluations
    replay = simulate(PASSAGE.scenario, result.sequence)
    assert result.score == replay.score == result.history[-1][1]


@pytest.mark.parametrize(
    ("name", "settings"),
    [
        ("annealing", {"initial_acceptance": 1.0}),
        ("annealing", {"final_ratio": 0}),
        ("annealing", {"block": 1}),
        ("annealing", {"move_weights": (1, -1, 0)}),
        ("annealing", {"batch_size": 0}),
        ("mcts", {"exploration": -1}),
        ("mcts", {"rollouts": 0}),
        ("mcts", {"random_tails": "yes"}),
        ("optuna-tpe", {"n_startup_trials": -1}),
        ("optuna-tpe", {"multivariate": 1}),
        ("optuna-tpe", {"max_repeats": 0}),
    ],
)
def test_bad_settings_are_one_line_errors(name, settings):
    if name == "optuna-tpe":
        pytest.importorskip("optuna")
    with pytest.raises(ValueError) as info:
        get_solver(name, **settings)
    message = str(info.value)
    assert "\n" not in message and next(iter(settings)) in message


@pytest.mark.parametrize("name", ["annealing", "mcts"])
def test_the_optimum_of_a_small_space_is_found(name):
    """paper-k6 has 3**6 = 729 sequences: with a budget of all of them the exact optimum."""
    _, scores = paper_k6_enumerated()
    result = solver(name).solve(paper_k6(), budget=729, seed=0)
    assert result.score == pytest.approx(scores.min(), rel=1e-12)


#: (solver, budget, seeds, tolerance): the best of the seeds' runs ends within the
#: tolerance of last-passage's certified optimum (measured 2026-12-22 under load ~6 on 2
#: cores: annealing 1.067 / 1.001 at 5 000 but 1.43 / 1.03 at 2 000, mcts 1.025-1.054 at
#: 2 000, optuna-tpe 1.05-1.28 at 800-1 000). The slow ones take 1-3 minutes under load.
NEAR_OPTIMUM = [
    pytest.param("annealing", 5_000, (0, 1), 0.03, marks=pytest.mark.slow),
    ("mcts", 2_000, (0, 1), 0.04),
    pytest.param("optuna-tpe", 800, (0, 1), 0.08, marks=pytest.mark.slow),
]


@pytest.mark.parametrize(("name", "budget", "seeds", "tolerance"), NEAR_OPTIMUM)
def test_near_the_certified_optimum_and_better_than_random(name, budget, seeds, tolerance):
    optimum = PASSAGE.lower_bound.energy
    assert PASSAGE.lower_bound.optimal and optimum == PASSAGE.best_known_energy
    assert min(PASSAGE.random_search.scores) >= 1.05 * optimum  # random is >= 5 % off
    ours = [solver(name).solve(PASSAGE.scenario, budget=budget, seed=s).score for s in seeds]
    theirs = [get_solver("random").solve(PASSAGE.scenario, budget=budget, seed=s).score
              for s in seeds]  # fmt: skip
    assert min(ours) <= (1 + tolerance) * optimum, [x / optimum for x in ours]
    assert np.mean(ours) < np.mean(theirs), ([x / optimum for x in ours],
                                             [x / optimum for x in theirs])  # fmt: skip
