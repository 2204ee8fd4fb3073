"""The GA's defaults (docs/solvers.md, "ga"): structured plans in the initial population,
the memetic descent and restarts on stagnation; the paper's GA kept as
:data:`PAPER_SETTINGS`."""

from __future__ import annotations

import json
import random

import numpy as np
import pytest
from helpers_solvers import paper_k6

from optimizers.solvers.base import Problem
from optimizers.solvers.ga import (
    MAX_SEEDED_SWITCHES,
    PAPER_SETTINGS,
    CheckpointMismatch,
    GeneticAlgorithm,
    structured_plan,
)
from optimizers.solvers.receding import neighbours


def test_structured_plans_hold_few_psc_blocks():
    rng = random.Random(0)
    switch_counts = set()
    for _ in range(500):
        plan = structured_plan(rng, 20, 6)
        assert len(plan) == 20 and all(0 <= g < 6 for g in plan)
        switches = sum(a != b for a, b in zip(plan, plan[1:], strict=False))
        assert switches <= MAX_SEEDED_SWITCHES
        switch_counts.add(switches)
    assert switch_counts == set(range(MAX_SEEDED_SWITCHES + 1))  # constants included
    assert structured_plan(random.Random(1), 1, 3) in ([0], [1], [2])


def test_initial_population_is_seeded_as_asked():
    scenario = paper_k6()
    for fraction in (0.0, 0.25, 1.0):
        ga = GeneticAlgorithm(population=40, seeded_fraction=fraction)
        rng = random.Random(3)
        problem = Problem(scenario, 100, True, np.random.default_rng(0), rng)
        population = ga._fresh(ga._toolbox(problem, rng), problem, rng, 40)
        assert len(population) == 40
        few = [sum(a != b for a, b in zip(p, p[1:], strict=False)) <= 3 for p in population]
        assert all(few[: round(fraction * 40)])
    # The paper's settings draw the initial population as before: gene by gene.
    rng = random.Random(3)
    paper = GeneticAlgorithm(**PAPER_SETTINGS | {"population": 40})
    problem = Problem(scenario, 100, True, np.random.default_rng(0), rng)
    ours = paper._fresh(paper._toolbox(problem, rng), problem, rng, 40)
    other = random.Random(3)
    assert [list(p) for p in ours] == [[other.randint(0, 2) for _ in range(6)] for _ in range(40)]


def test_defaults_are_deterministic_per_seed_and_within_budget():
    # A budget the memetic descent and a restart (restart_after 2) both get to spend.
    settings = dict(population=20, generations=30, restart_after=2)
    first = GeneticAlgorithm(**settings).solve("paper", seed=5, budget=900)
    second = GeneticAlgorithm(**settings).solve("paper", seed=5, budget=900)
    np.testing.assert_array_equal(first.sequence, second.sequence)
    assert first.history == second.history and first.extra == second.extra
    assert first.evaluations <= 900
    other = GeneticAlgorithm(**settings).solve("paper", seed=6, budget=900)
    assert other.history != first.history


@pytest.mark.parametrize("budget", [25, 130, 777])
def test_budget_is_never_exceeded(budget):
    result = GeneticAlgorithm(population=20).solve("paper", seed=0, budget=budget)
    assert result.evaluations <= budget
    # The run stops only when another generation does not fit.
    assert budget - result.evaluations < 20


def test_local_search_ends_on_a_local_optimum_of_its_moves():
    """With budget to spare the best is a local optimum of the memetic descent's
    neighbourhood: no single-gene change or shift of it scores lower."""
    scenario = paper_k6()
    result = GeneticAlgorithm(population=10, generations=15).solve(scenario, seed=2)
    from ua_env import simulate_batch

    batch = neighbours(result.sequence, 3, block=1, shift=3)
    assert simulate_batch(scenario, batch).score.min() >= result.score


def test_restart_redraws_the_population_after_stagnation():
    """A run that stagnates at once (a tiny K = 6 case, the optimum found early) restarts
    every ``restart_after`` generations: those generations evaluate mostly new sequences
    (repeats allowed: new children only make every generation cost the same)."""
    # failed_prefixes off: every new sequence costs a rollout, so a generation's cost
    # counts its new sequences
    ga = GeneticAlgorithm(population=30, generations=12, restart_after=3, local_search=0,
                          novel_offspring=False, failed_prefixes=False)  # fmt: skip
    result = ga.solve(paper_k6(), seed=0)
    book = result.extra["logbook"]
    spent = [b["evaluations"] - a["evaluations"] for a, b in zip(book, book[1:], strict=False)]
    bests = [row["best"] for row in book]
    last = bests.index(min(bests))
    restarts = [g for g in range(last + 1, 13) if (g - 1 - last) % 3 == 0 and g - 1 > last]
    assert restarts, "the run never stagnated long enough to restart"
    # Converged generations cost little (repeats are free); a redrawn one costs more.
    assert min(spent[g - 1] for g in restarts) > max(
        spent[g - 1] for g in range(last + 2, 13) if g not in restarts
    )


def test_bad_new_settings_are_refused():
    with pytest.raises(ValueError, match="seeded_fraction"):
        GeneticAlgorithm(seeded_fraction=1.5)
    with pytest.raises(ValueError, match="restart_after"):
        GeneticAlgorithm(restart_after=0)
    with pytest.raises(ValueError, match="descents"):
        GeneticAlgorithm(descents=-1)


class _Stop(Exception):
    pass


def test_resume_with_descents_and_restarts_continues_exactly(tmp_path):
    """Interrupted after generation 7 (last checkpoint: 6), the resumed run ends where an
    uninterrupted one does: the descents' draws and the restart rule come back too."""
    checkpoint = tmp_path / "checkpoint.json"
    settings = dict(population=12, generations=10, restart_after=2)

    def stop_at_7(row):
        if row["gen"] == 7:
            raise _Stop

    with pytest.raises(_Stop):
        GeneticAlgorithm(**settings, checkpoint_path=checkpoint, checkpoint_every=3,
                         on_generation=stop_at_7).solve("paper", seed=1)  # fmt: skip
    resumed = GeneticAlgorithm(**settings, checkpoint_path=checkpoint, resume=True)
    result = resumed.solve("paper", seed=1)
    reference = GeneticAlgorithm(**settings).solve("paper", seed=1)
    np.testing.assert_array_equal(result.sequence, reference.sequence)
    assert result.history == reference.history
    assert result.extra["logbook"] == reference.extra["logbook"]


def test_a_checkpoint_from_before_the_memetic_settings_resumes(tmp_path):
    """A checkpoint of an older ua-env has no memetic settings: it was the paper's GA's,
    and resumes as one."""
    path = tmp_path / "checkpoint.json"
    paper = PAPER_SETTINGS | {"population": 10, "generations": 3}
    GeneticAlgorithm(**paper, checkpoint_path=path, checkpoint_every=1).solve(paper_k6(), seed=3)
    payload = json.loads(path.read_text())
    for key in ("seeded_fraction", "local_search", "descents", "restart_after",
                "novel_offspring", "mutated_genes"):  # fmt: skip
        del payload["settings"][key]
    path.write_text(json.dumps(payload))
    longer = paper | {"generations": 5}
    resumed = GeneticAlgorithm(**longer, checkpoint_path=path, resume=True).solve(
        paper_k6(), seed=3
    )
    fresh = GeneticAlgorithm(**longer).solve(paper_k6(), seed=3)
    assert resumed.history == fresh.history
    assert resumed.extra["logbook"] == fresh.extra["logbook"]
    memetic = GeneticAlgorithm(population=10, generations=5, checkpoint_path=path, resume=True)
    with pytest.raises(CheckpointMismatch, match="settings"):
        memetic.solve(paper_k6(), seed=3)


def test_defaults_reach_the_goal_where_the_papers_ga_does_not():
    """``middle-circle`` of ``ua-bench-v3`` at the board's budget, seed 3: the paper's GA
    ends short of the goal (as on the default board), the defaults reach it. About 10-20 s
    on a quiet machine."""
    from optimizers.benchmark.suite import load_suite

    scenario = load_suite("ua-bench-v3")["middle-circle"].scenario
    paper = GeneticAlgorithm(**PAPER_SETTINGS).solve(scenario, seed=3, budget=5_000)
    assert paper.rollout.completed and not paper.rollout.reached_goal
    ours = GeneticAlgorithm().solve(scenario, seed=3, budget=5_000)
    assert ours.rollout.reached_goal
    assert ours.evaluations <= 5_000


def test_one_descent_reaches_the_goal_of_four_segment_where_three_do_not():
    """``four-segment`` of ``ua-bench-v3`` at the board's budget, validation seed 100 (not a
    board seed): with 3 descents a generation (the first memetic defaults) the GA ends in
    the miss band, where nearly every descent lands near one 0.26 rad local optimum; with
    a single descent (the default) it has the generations to recombine, and reaches the
    goal. Both with the mutation of then (2 genes, repeats allowed), failed prefixes off."""
    from optimizers.benchmark.suite import load_suite

    scenario = load_suite("ua-bench-v3")["four-segment"].scenario
    then = dict(mutated_genes=2, novel_offspring=False, failed_prefixes=False)
    three = GeneticAlgorithm(descents=3, **then).solve(scenario, seed=100, budget=5_000)
    assert three.rollout.completed and not three.rollout.reached_goal
    ours = GeneticAlgorithm(**then).solve(scenario, seed=100, budget=5_000)
    assert GeneticAlgorithm().descents == 1 and ours.rollout.reached_goal


def test_failed_prefixes_by_default_runs_the_same_search_further():
    """``failed_prefixes`` is on by default: a child whose first genes are those of a failed
    rollout takes that rollout's score from memory, at no cost, so the run scores every
    sequence as the run without it does, generation for generation, and only spends its
    budget later. At one seed and budget its best is never worse (docs/solvers.md,
    "More distinct early prefixes"). A stored row that lacks the setting ran it off."""
    from optimizers.benchmark.suite import load_suite

    assert GeneticAlgorithm().failed_prefixes is True
    assert GeneticAlgorithm.ADDED_SETTINGS == {"failed_prefixes": False}
    scenario = load_suite("ua-bench-v3")["four-segment"].scenario  # many rollouts fail
    off = GeneticAlgorithm(failed_prefixes=False).solve(scenario, seed=101, budget=700)
    on = GeneticAlgorithm().solve(scenario, seed=101, budget=700)
    short, long = off.extra["logbook"], on.extra["logbook"]
    assert len(long) > len(short)  # the same budget paid for more generations

    def scores(rows):
        return [{k: v for k, v in row.items() if k != "evaluations"} for row in rows]

    # The same generations up to the off run's last, which its budget cut short.
    assert scores(long[: len(short) - 1]) == scores(short[:-1])
    assert all(a["evaluations"] <= b["evaluations"] for a, b in zip(long, short, strict=False))
    assert long[len(short) - 2]["evaluations"] < short[-2]["evaluations"]
    assert on.score <= off.score
