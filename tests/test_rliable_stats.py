"""The suite statistics (optimizers.benchmark.rliable_stats) against values worked out by hand and
against rliable's own functions."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("rliable", reason='the statistics need rliable: pip install "ua-env[stats]"')

from rliable import library, metrics  # noqa: E402

from optimizers.benchmark import rliable_stats  # noqa: E402
from optimizers.benchmark.rliable_stats import (  # noqa: E402
    best_known_energies,
    normalised_score,
    probability_of_improvement,
    score_distribution,
    score_matrices,
    suite_statistics,
)

REPS = 300  # enough for the properties tested; the default is for reports


def row(scenario, seed, energy, outcome="completed", solver="a", reached_goal=None):
    """A board row; a completed one reaches the goal unless told otherwise."""
    reached = outcome == "completed" if reached_goal is None else reached_goal
    return {"scenario": scenario, "seed": seed, "energy": energy, "outcome": outcome,
            "solver": solver, "reached_goal": reached}  # fmt: skip


def contains(interval):
    return interval["low"] - 1e-12 <= interval["value"] <= interval["high"] + 1e-12


def test_normalised_score_is_best_known_over_e_and_zero_for_a_failure():
    assert normalised_score(row("s", 0, 4.0), 2.0) == 0.5
    assert normalised_score(row("s", 0, 2.0), 2.0) == 1.0
    assert normalised_score(row("s", 0, 1.0, "collision"), 2.0) == 0.0
    # a completed run that misses the goal earns nothing either (docs/outcomes.md)
    assert normalised_score(row("s", 0, 2.0, reached_goal=False), 2.0) == 0.0
    assert normalised_score(row("s", 0, 1.0), None) == 0.0  # nothing known: nothing earned


def test_best_known_is_the_stored_value_else_the_best_completed_row():
    rows = [row("s", 0, 5.0), row("s", 1, 3.0), row("s", 2, 1.0, "singular"), row("t", 0, 9.0)]
    assert best_known_energies(rows, ["s", "t", "u"]) == {"s": 3.0, "t": 9.0, "u": None}
    assert best_known_energies(rows, ["s", "t"], {"s": 2.5, "t": None}) == {"s": 2.5, "t": 9.0}


def test_score_matrix_has_a_row_per_seed_and_zero_for_a_missing_run():
    rows = [row("s", 0, 2.0), row("s", 1, 4.0), row("t", 1, 3.0), row("s", 0, 8.0, solver="b")]
    labels = [r["solver"] for r in rows]
    matrices, columns = score_matrices(rows, labels, ["s", "t", "u"], {"s": 2.0, "t": 3.0})
    assert columns == ["s", "t"]  # u has no row
    # a: seeds 0 and 1; seed 0 never ran t
    np.testing.assert_array_equal(matrices["a"], [[1.0, 0.0], [0.5, 1.0]])
    np.testing.assert_array_equal(matrices["b"], [[0.25, 0.0]])  # b never ran t


def test_aggregates_match_a_hand_computation():
    scores = np.array([[0.0, 0.2, 0.4, 0.6], [0.8, 1.0, 0.3, 0.5]])
    # sorted: 0 .2 .3 .4 .5 .6 .8 1; the middle half .3 .4 .5 .6
    # per-scenario means: .4 .6 .35 .55 -> median (.4 + .55) / 2, mean .475
    # optimality gap: 1 - mean(scores) (none above 1) = 1 - 3.8 / 8
    stats = suite_statistics({"x": scores, "y": scores / 2}, reps=REPS)
    x = stats["entries"]["x"]
    assert x["IQM"]["value"] == pytest.approx(0.45)
    assert x["median"]["value"] == pytest.approx(0.475)
    assert x["mean"]["value"] == pytest.approx(0.475)
    assert x["optimality gap"]["value"] == pytest.approx(0.525)
    assert (x["runs"], x["scenarios"]) == (2, 4)
    for entry in stats["entries"].values():
        for name in rliable_stats.METRICS:
            assert contains(entry[name]), (name, entry[name])
    assert stats["order"] == ["x", "y"]  # by IQM


def test_a_dominating_solver_improves_with_probability_one():
    rng = np.random.default_rng(1)
    better = rng.uniform(0.8, 1.0, size=(3, 5))
    worse = rng.uniform(0.1, 0.7, size=(3, 5))
    stats = suite_statistics({"better": better, "worse": worse}, reps=REPS)
    by_pair = {(r["x"], r["y"]): r for r in stats["improvement"]}
    assert by_pair["better", "worse"]["probability"] == 1.0
    assert (by_pair["better", "worse"]["low"], by_pair["better", "worse"]["high"]) == (1.0, 1.0)
    assert by_pair["worse", "better"]["probability"] == 0.0
    assert len(stats["improvement"]) == 2  # each ordered pair once


def test_vectorised_functions_equal_rliables_own():
    rng = np.random.default_rng(2)
    for _ in range(20):
        # few distinct values: plenty of ties, which count half
        x = rng.integers(0, 4, size=(rng.integers(1, 5), 6)) / 3
        y = rng.integers(0, 4, size=(rng.integers(1, 5), 6)) / 3
        assert probability_of_improvement(x, y) == pytest.approx(
            metrics.probability_of_improvement(x, y), abs=1e-12
        )
        taus = np.linspace(0, 1, 11)
        np.testing.assert_allclose(score_distribution(x, taus),
                                   library.score_distributions(x, taus))  # fmt: skip


def test_bootstrap_is_seeded_and_leaves_the_global_random_state_alone():
    rng = np.random.default_rng(3)
    matrices = {"a": rng.uniform(size=(4, 3)), "b": rng.uniform(size=(4, 3))}
    np.random.seed(123)  # noqa: NPY002 - the state rliable uses; it must come back unchanged
    before = np.random.get_state()[1].copy()  # noqa: NPY002
    first = suite_statistics(matrices, reps=REPS, seed=7)
    assert np.array_equal(np.random.get_state()[1], before)  # noqa: NPY002
    assert suite_statistics(matrices, reps=REPS, seed=7) == first
    other = suite_statistics(matrices, reps=REPS, seed=8)
    assert other["entries"]["a"]["IQM"]["value"] == first["entries"]["a"]["IQM"]["value"]
    assert other["entries"]["a"]["IQM"] != first["entries"]["a"]["IQM"]  # other samples


def test_profiles_start_at_one_and_fall_to_the_share_above_each_threshold():
    scores = np.array([[0.2, 0.6], [0.9, 1.0]])
    stats = suite_statistics({"a": scores}, reps=REPS)
    taus = np.array(stats["profiles"]["taus"])
    fraction = np.array(stats["profiles"]["a"]["fraction"])
    assert taus[0] == 0.0 and taus[-1] == 1.0
    np.testing.assert_allclose(fraction, [(scores > t).mean() for t in taus])
    low, high = np.array(stats["profiles"]["a"]["low"]), np.array(stats["profiles"]["a"]["high"])
    assert np.all(low <= fraction + 1e-12) and np.all(fraction <= high + 1e-12)


def test_markdown_names_every_entry_and_pair():
    rng = np.random.default_rng(4)
    stats = suite_statistics({"a": rng.uniform(size=(2, 2)), "b": rng.uniform(size=(2, 2))},
                             reps=REPS)  # fmt: skip
    text = rliable_stats.render_markdown(stats, {"s": 1.5, "t": None})
    assert "## Suite statistics (rliable)" in text
    assert "| a | 2 × 2 |" in text and "| b | 2 × 2 |" in text
    assert "| P(row > column) |" in text and "- s: 1.5" in text and "- t: —" in text

