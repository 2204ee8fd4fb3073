"""``benchmarks/goal_landscape.py``: misses re-ranked by another distance keep the score's
bands and leave every other score as it was (the rollouts counted by outcome), a
prefix-fixed descent changes only the tail within its budget, and bad arguments are one
error line, exit 2."""

from __future__ import annotations

import os
import random
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from optimizers.benchmark.suite import load_suite
from optimizers.solvers.base import Problem
from optimizers.solvers.ga_memetic import descend
from ua_env.rollouts.batch import simulate_batch
from ua_env.scenarios.bounds import step_cost_bound

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "benchmarks" / "goal_landscape.py"
sys.path.insert(0, str(ROOT / "benchmarks"))
import goal_landscape  # noqa: E402 (the benchmark script, imported from its folder)


@pytest.fixture(scope="module")
def four_segment():
    entry = load_suite("ua-bench-v3").select(["four-segment"]).entries[0]
    # the best-known plan reaches the goal; the constant 4 completes 1.64 rad off it
    plans = np.array([entry.best_known.sequence, [4] * entry.scenario.n_intervals])
    return entry.scenario, plans


def problem(scenario, budget=1_000, seed=0):
    return Problem(scenario, budget, True, np.random.default_rng(seed), random.Random(seed))


def test_a_miss_ranked_by_l2_stays_in_the_miss_band_and_the_rest_is_unchanged(four_segment):
    scenario, plans = four_segment
    plain = simulate_batch(scenario, plans)
    assert plain.reached_goal.tolist() == [True, False]
    tally = {}
    with goal_landscape.rescored_misses("l2", tally):
        scores = problem(scenario).evaluate(plans)
    assert tally == {"failed": 0, "missed": 1, "reached": 1}
    c, n = step_cost_bound(scenario), scenario.n_steps
    d = goal_landscape.miss_distance("l2", scenario, plain.final_state[1:])[0]
    assert scores[0] == plain.score[0]  # a reaching plan's score is its E, as before
    assert scores[1] == pytest.approx(n * c + c * d / (1 + d), rel=1e-12)
    assert n * c <= scores[1] < (n + 1) * c
    assert scores[1] != plain.score[1]  # ranked by another distance than the largest error
    with goal_landscape.rescored_misses("max"):
        assert problem(scenario).evaluate(plans).tolist() == plain.score.tolist()
    assert problem(scenario).evaluate(plans).tolist() == plain.score.tolist()  # restored


def test_a_descent_over_a_fixed_prefix_changes_only_the_tail_within_its_budget(four_segment):
    scenario, plans = four_segment
    whole = problem(scenario, budget=120, seed=3)
    space = goal_landscape.FixedPrefix(whole, plans[1, :12])
    (score,) = space.evaluate(plans[1:, 12:])
    descend(space, plans[1, 12:].tolist(), float(score), whole.py_random)
    assert 0 < whole.evaluations <= 120
    scored = [np.array(row) for row, _ in whole.snapshot()["memo"]]  # every sequence scored
    assert len(scored) == whole.evaluations
    assert all((row[:12] == plans[1, :12]).all() for row in scored)
    assert any((row[12:] != plans[1, 12:]).any() for row in scored)


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (["--first-seed", "0"], "--first-seed must be >= 5"),
        (["--parts", "nosuch"], "unknown part or distance: nosuch"),
        (["--scenario", "nosuch"], "--rows / --scenario: "),
    ],
)
def test_bad_arguments_are_one_error_line_and_exit_2(tmp_path, args, words):
    rows = tmp_path / "results.jsonl"
    rows.write_text("")
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    done = subprocess.run([sys.executable, str(SCRIPT), "--rows", str(rows), *args], env=env,
                          capture_output=True, text=True, timeout=600)  # fmt: skip
    assert done.returncode == 2 and done.stdout == ""
    last = done.stderr.strip().splitlines()[-1]
    assert last.startswith(f"goal_landscape.py: error: {words}"), last
