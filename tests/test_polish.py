"""``polish`` (:func:`optimizers.solvers.restarts.polish_best`): a share of the budget kept
from the search for ``receding``'s iterated local search from the best sequence at the end.
``mcts`` has it on by default (0.2, docs/solvers.md), ``nevergrad`` as an option
(tests/test_nevergrad_solver.py); 0 is the search without it."""

from __future__ import annotations

import pytest

from optimizers.benchmark.suite import load_suite
from optimizers.solvers.registry import get_solver
from optimizers.solvers.restarts import check_polish


@pytest.fixture(scope="module")
def polygon():
    return load_suite("ua-bench-v3")["last-polygon"].scenario


def test_mcts_keeps_a_fifth_of_its_budget_for_the_polish_by_default(polygon):
    assert get_solver("mcts").polish == 0.2
    tree = get_solver("mcts", polish=0).solve(polygon, budget=400, seed=4)
    runs = [get_solver("mcts").solve(polygon, budget=400, seed=4) for _ in range(2)]
    assert runs[0].history == runs[1].history  # a seed repeats a run
    assert runs[0].sequence.tolist() == runs[1].sequence.tolist()
    assert all(r.evaluations == 400 and r.stopped_by == "budget" for r in [tree, *runs])
    # the tree's part is the tree alone, cut at 320 evaluations; the polish takes the rest
    head = [h for h in tree.history if h[0] <= 320]
    assert runs[0].history[: len(head)] == head
    assert "polish_improvements" in runs[0].extra and "polish_improvements" not in tree.extra
    assert runs[0].score <= min(score for _, score in head)


def test_the_polish_finishes_the_plan_the_tree_found(polygon):
    """Half the budget to the tree, half to the descent from its best: on seed 2 (of 0-3,
    budget 400, 2026-12-24) the descent takes the tree's best, which misses the goal, to a
    plan that reaches it; on seeds 0 and 3 it ends closer, on seed 1 where it began."""
    tree = get_solver("mcts", polish=0).solve(polygon, budget=200, seed=2)
    run = get_solver("mcts", polish=0.5).solve(polygon, budget=400, seed=2)
    assert run.history[: len(tree.history)] == tree.history  # the same tree, to 200
    assert not tree.rollout.reached_goal and run.rollout.reached_goal


@pytest.mark.parametrize("bad", [1, 1.0, -0.1, True, "0.2", None])
def test_a_bad_polish_is_a_one_line_error(bad):
    with pytest.raises(ValueError, match="polish must be a number in") as info:
        check_polish(bad)
    assert "\n" not in str(info.value)
    with pytest.raises(ValueError, match="polish"):
        get_solver("mcts", polish=bad)
